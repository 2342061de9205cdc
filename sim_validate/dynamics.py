"""The dynamics verdict: do the simulated rates agree with J * xdot, and does the
disagreement shrink with the step?

The scenario runs at dt and again at dt / 2. The observed order of convergence
p = log2(error(dt) / error(dt/2)) separates the two causes of a disagreement: an error
that shrinks with the step is integration error; one that does not (p ~ 0) is a model
fault, typically constraint compliance (an equality too soft for the mechanism's weight).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from mjcf.metadata import ModelMetadata
from sim_validate import drawing
from sim_validate.compare import Comparison, Paired, compare, pair, pairing_rule
from sim_validate.scenario import Scenario, input_reference, resolve_target
from sim_validate.simulate import DIVERGED_QVEL, Trajectory, configured
from sim_validate.subject import Subject
from sim_validate.trace import FloatArray, Trace
from sim_validate.verdict import DYNAMICS_TOL, MIN_CONVERGENCE_ORDER, Verdict


@dataclass(frozen=True)
class ScenarioRun:
    """One simulated scenario, compared."""

    scenario: Scenario
    trajectory: Trajectory
    comparison: Comparison | None  # None when the run diverged before any judged sample
    trace: Trace


def control_sequence(
    model: mujoco.MjModel, meta: ModelMetadata, reference: FloatArray
) -> FloatArray:
    """Controls (nstep, nu): the position servo `meta.actuator` follows the input reference
    (converted to its joint's qpos and its gear); every other actuator gets zero."""
    aid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, meta.actuator)
    jid = int(model.actuator_trnid[aid, 0])
    joint = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, jid)
    offset = meta.joint(joint).offset if joint is not None else 0.0
    ctrl = np.zeros((len(reference), model.nu))
    ctrl[:, aid] = model.actuator_gear[aid, 0] * (reference - offset)
    return ctrl


def stroke_controls(subject: Subject, scenario: Scenario) -> tuple[mujoco.MjModel, FloatArray]:
    """The subject's model configured for `scenario` and the controls that drive its input
    out to the scenario's target and back."""
    meta = subject.meta
    target = resolve_target(scenario, meta.initial_input, meta.stroke, subject.chain.input_unit)
    model = configured(subject.model, timestep=scenario.timestep, gravity=scenario.gravity)
    reference = input_reference(scenario, meta.initial_input, target)
    return model, control_sequence(model, meta, reference)


def judge_run(
    subject: Subject,
    model: mujoco.MjModel,
    scenario: Scenario,
    traj: Trajectory,
    *,
    scenario_name: str = "stroke",
) -> ScenarioRun:
    """Pair, compare and package one simulated run (truncated where it diverged)."""
    stop = len(traj.time) if traj.diverged_at is None else traj.diverged_at
    paired = pair(traj.time[:stop], traj.qpos[:stop], traj.qvel[:stop], pairing_rule(model))
    comparison = compare(model, subject.meta, subject.chain, paired) if len(paired.time) else None
    positions = subject.instrumented.positions(traj.sensordata[: max(stop - 1, 0)])
    trace = _trace(
        subject,
        scenario_name=scenario_name,
        comparison=comparison,
        paired=paired,
        state_time=traj.time,
        positions=positions,
    )
    return ScenarioRun(scenario, traj, comparison, trace)


def _trace(
    subject: Subject,
    *,
    scenario_name: str,
    comparison: Comparison | None,
    paired: Paired,
    state_time: FloatArray,
    positions: FloatArray,
) -> Trace:
    instrumented, chain = subject.instrumented, subject.chain
    n = len(paired.time)  # = len(positions): sample k pairs states k, k+1; k is sensed
    frame_time, points = drawing.frames(instrumented, state_time[:n], positions)
    empty = np.zeros(n)
    return Trace(
        name=subject.name,
        scenario=scenario_name,
        time=paired.time,
        input_name=chain.input_name,
        input_unit=chain.input_unit,
        x=comparison.x if comparison else empty,
        xdot=comparison.xdot if comparison else empty,
        rates=comparison.rates if comparison else (),
        residual=instrumented.loop_residual(positions),
        excluded=comparison.excluded if comparison else np.zeros(n, dtype=bool),
        frame_time=frame_time,
        points=points,
        links=drawing.links(instrumented),
    )


def order_of_convergence(error_dt: float, error_half: float) -> float:
    """log2(error(dt) / error(dt/2)); 0 when either is zero (nothing to converge)."""
    if error_dt <= 0 or error_half <= 0:
        return 0.0
    return math.log2(error_dt / error_half)


def dynamics_verdict(run: ScenarioRun, half: ScenarioRun) -> Verdict:
    """Pass when the error at dt is within DYNAMICS_TOL; the order says whose fault a
    failure is. A diverged run fails, saying at what time and step."""
    for r in (run, half):
        if r.trajectory.diverged_at is not None:
            k = r.trajectory.diverged_at
            t = k * r.scenario.timestep
            return Verdict(
                "dynamics",
                False,
                math.inf,
                DYNAMICS_TOL,
                "relative",
                (
                    f"the simulation diverged at t = {t:.4g} s (step {k}, dt = "
                    f"{r.scenario.timestep:g} s): NaN, a bad acceleration reset or |qvel| > "
                    f"{DIVERGED_QVEL:g}; "
                    "stiffen or damp the servo less, or reduce the timestep",
                ),
                {"diverged_at_step": k, "diverged_at_time": t, "order": None},
            )
    assert run.comparison is not None and half.comparison is not None
    err, err_half = run.comparison.error, half.comparison.error
    order = order_of_convergence(err, err_half)
    findings: list[str] = []
    outside = int(run.comparison.outside.sum())
    if outside:
        k = int(np.flatnonzero(run.comparison.outside)[0])
        findings.append(
            f"the input left the range over which the chain assembles at t = "
            f"{run.trace.time[k]:.4g} s ({outside} samples): the model does not move like "
            "the declared chain"
        )
    passed = err <= DYNAMICS_TOL and not outside
    if err > DYNAMICS_TOL:
        worst = max(run.comparison.rates, key=lambda r: float(np.max(np.abs(r.error))))
        cause = (
            "the error does not shrink with the step (order "
            f"{order:.2f} < {MIN_CONVERGENCE_ORDER}): a model fault, not integration; "
            "typically constraint compliance: stiffen the loop equalities' solref/solimp "
            '(e.g. solref="0.002 0.5" solimp="0.9999 0.9999 0.001 0.5 2")'
            if order < MIN_CONVERGENCE_ORDER
            else f"the error shrinks with the step (order {order:.2f}): integration error; "
            "reduce the timestep"
        )
        findings.append(
            f"simulated {worst.coordinate} rate (joint '{worst.joint}') disagrees with J * "
            f"xdot by {err:.3g} of its peak (tolerance {DYNAMICS_TOL:g}); {cause}"
        )
    return Verdict(
        "dynamics",
        passed,
        err,
        DYNAMICS_TOL,
        "relative",
        tuple(findings),
        {
            "order": order,
            "error_half_dt": err_half,
            "timestep": run.scenario.timestep,
            "excluded_singular_samples": int(run.comparison.excluded.sum()),
            "excluded_settling_samples": int(run.comparison.settling.sum()),
            "per_output": {
                r.coordinate: float(np.max(np.abs(r.error))) for r in run.comparison.rates
            },
            "max_loop_residual": float(np.max(run.trace.residual, initial=0.0)),
        },
    )
