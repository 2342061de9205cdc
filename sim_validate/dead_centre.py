"""The dead-centre scenario: the cylinder crank driven by its crank through theta2 = pi.

The lecture's claim: at a dead centre J^-1 = 0, so whatever the crank's rate the throw's
rate s_dot passes through zero and reverses, and s is extremal there. The model's slide
actuator is removed (the cylinder becomes passive), a position servo is put on the crank,
and the crank is driven monotonically from its initial angle theta0 to the mirror angle
2 pi - theta0 (branch +1; -2 pi - theta0 on branch -1), crossing pi at half time at its
peak speed. The verdict checks that s_dot has exactly one sign change, at the moment the
crank crosses pi, that s peaks there at the analytic maximum throw, and that s_dot agrees
with ds/d theta2 * theta2_dot throughout.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import cast

import mujoco
import numpy as np

from analytic.cylinder_crank import CylinderCrank
from mjcf.constraints import effective_inertia
from mjcf.metadata import ModelMetadata
from sim_validate import drawing
from sim_validate.compare import SETTLE_TIME, joint_columns, pair, pairing_rule
from sim_validate.instrument import instrument
from sim_validate.plan import rate_bound
from sim_validate.scenario import Scenario
from sim_validate.simulate import configured, simulate_batch
from sim_validate.subject import Subject
from sim_validate.trace import BoolArray, FloatArray, RateTrace, Trace, true_runs
from sim_validate.verdict import Verdict

# Natural frequency [Hz] and damping ratio of the crank servo, from the effective inertia
# of the whole mechanism about the crank at its initial pose: stiff enough to follow the
# profile, soft enough for explicit Euler at dt = 1 ms (kp dt^2 / I ~ 6e-4).
CRANK_SERVO_HZ = 4.0
CRANK_SERVO_DAMPING = 0.7

# Relative error of s_dot against ds/d theta2 * theta2_dot (normalised by the peak |s_dot|):
# the same floor and faults as the dynamics verdict (bundled cylinder crank: see README).
DEAD_CENTRE_RATE_TOL = 1e-4

# Multiple of the stroke's rate bound (sim_validate.plan) the crank may reach at its peak.
# The crank-driven run tolerates more than the stroke: measured on the bundled cylinder crank
# at dt = 1 ms, peak crank rate 2.7 / 5.5 / 11 / 22 rad/s gave rate errors 1.5e-6 / 2.9e-6 /
# 1.2e-5 / 4.7e-5 and the throw's peak 22 rad/s short of the dead-centre throw by 2.8e-5 m
# (> EXTREMUM_TOL): 2x the bound (5.2 rad/s at 1 ms) keeps both a decade inside.
RATE_BOUND_USE = 2.0

# The reversal of s_dot must fall within this many timesteps of the crank crossing pi;
# measured on the bundled cylinder crank: 1.2e-7 s apart (1e-4 dt) at dt = 1 ms.
REVERSAL_TOL_STEPS = 1.0

# |s_max(simulated) - s(theta2 = pi)| [m]: the closure's compliance under load. Measured on
# the bundled cylinder crank: 1.7e-6 m. A link 1 % too long moves s_max by >= 3e-3 m.
EXTREMUM_TOL = 1e-5

# Sign changes of s_dot are searched over the crank's main sweep only: the longest run of
# samples where |theta2_dot| is above this fraction of its peak (at rest, at the start and
# end of the drive, s_dot is round-off and the crank may sag before the servo holds it).
MOVING_FRACTION = 0.1


def crank_profile(theta0: float, theta1: float, scenario: Scenario) -> FloatArray:
    """Monotone smooth ramp theta0 -> theta1 with zero velocity at both ends, shape (nstep,):
    theta(t) = theta0 + (theta1 - theta0) (tau - sin(2 pi tau) / (2 pi)), tau the time after
    SETTLE_TIME (at rest before) over the rest of the duration. Its peak rate is
    2 |theta1 - theta0| / (duration - SETTLE_TIME)."""
    moving = scenario.duration - SETTLE_TIME  # at rest first, as every scenario
    t = (np.arange(scenario.nstep) + 0.5) * scenario.dt - SETTLE_TIME
    tau = np.clip(t / moving, 0.0, 1.0)
    ramp = theta0 + (theta1 - theta0) * (tau - np.sin(2 * np.pi * tau) / (2 * np.pi))
    return np.asarray(ramp, dtype=np.float64)


def unreachable(subject: Subject) -> str:
    """Why the dead centre cannot be driven to in this model ("" when it can): a joint range
    of the crank or the slide that stops the crank short of theta2 = pi (a machine's
    cylinder is built not to reach it)."""
    meta, model = subject.meta, subject.model
    chain = cast(CylinderCrank, subject.chain)
    dead = meta.branch * math.pi
    theta0 = float(chain.theta2(meta.initial_input, branch=meta.branch))
    crank = meta.joint_for(chain.output_name)
    if crank.relative_to:  # a tree cut at the crank's ground pivot: no joint turns it alone
        return (
            f"no joint turns the crank on the ground (joint {crank.joint!r} measures "
            f"{chain.output_name} - {crank.relative_to}), so the crank cannot be driven alone"
        )
    need = {
        meta.joint_for(chain.output_name).joint: sorted((theta0, 2 * dead - theta0)),
        meta.input_joint: sorted((meta.initial_input, float(chain.throw(dead)))),
    }
    for joint, (lo, hi) in need.items():
        jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, joint)
        if not model.jnt_limited[jid]:
            continue
        jmap = meta.joint(joint)
        r_lo, r_hi = sorted(float(jmap.analytic(v)) for v in model.jnt_range[jid])
        if lo < r_lo or hi > r_hi:
            return (
                f"joint {joint!r}'s range [{r_lo:.6g}, {r_hi:.6g}] keeps the crank from its "
                f"dead centre (the run needs [{lo:.6g}, {hi:.6g}])"
            )
    return ""


def crank_scenario(scenario: Scenario, model: mujoco.MjModel, travel: float) -> Scenario:
    """`scenario`, lengthened where its duration would drive the crank faster than the
    integrator resolves (`plan.rate_bound`): the crank's peak rate is 2 travel / duration."""
    needed = SETTLE_TIME + 2 * abs(travel) / (RATE_BOUND_USE * rate_bound(model))
    return scenario if needed <= scenario.duration else replace(scenario, duration=needed)


def crank_driven(spec: mujoco.MjSpec, meta: ModelMetadata, crank_joint: str) -> mujoco.MjSpec:
    """`spec` (changed: pass a copy) with the input actuator removed and a position servo on
    the crank, its gains set from the mechanism's effective inertia about the crank."""
    spec.delete(spec.actuator(meta.actuator))
    probe = spec.compile()
    data = mujoco.MjData(probe)
    mujoco.mj_forward(probe, data)
    inertia = effective_inertia(probe, data, joint_columns(probe, crank_joint)[1])
    omega = 2 * np.pi * CRANK_SERVO_HZ
    act = spec.add_actuator(
        name="sim_validate:crank_servo", target=crank_joint, trntype=mujoco.mjtTrn.mjTRN_JOINT
    )
    act.set_to_position(kp=inertia * omega**2, kv=2 * CRANK_SERVO_DAMPING * inertia * omega)
    return spec


def dead_centre_run(
    subject: Subject, scenario: Scenario, upstream: str | None = None
) -> tuple[Verdict, Trace]:
    """Drive the crank through theta2 = branch * pi and judge the reversal of s_dot.
    `scenario` is resolved (its timestep set); `upstream`: the cause of an earlier failed
    verdict, which a failure here then shares."""
    meta, name = subject.meta, subject.name
    chain = cast(CylinderCrank, subject.chain)  # the scenario of the cylinder crank's record
    crank = meta.joint_for(chain.output_name)
    slide = meta.joint(meta.input_joint)
    instrumented = instrument(crank_driven(subject.spec.copy(), meta, crank.joint))
    model = configured(instrumented.model, timestep=scenario.dt, gravity=scenario.gravity)
    theta0 = float(chain.theta2(meta.initial_input, branch=meta.branch))
    dead = meta.branch * math.pi
    scenario = crank_scenario(scenario, model, 2 * (dead - theta0))
    reference = crank_profile(theta0, 2 * dead - theta0, scenario)
    aid = model.nu - 1  # the servo just added
    ctrl = np.zeros((scenario.nstep, model.nu))
    ctrl[:, aid] = crank.qpos_of(reference)
    (traj,) = simulate_batch([model], [ctrl])
    paired = pair(traj.time, traj.qpos, traj.qvel, pairing_rule(model))
    qc, dc = joint_columns(model, crank.joint)
    qs, ds = joint_columns(model, slide.joint)
    theta2 = crank.analytic(paired.qpos[:, qc])
    theta2dot = crank.sign * paired.qvel[:, dc]
    s = slide.analytic(paired.qpos[:, qs])
    sdot = slide.sign * paired.qvel[:, ds]
    predicted = chain.throw_rate(theta2) * theta2dot
    t = paired.time
    judged = t >= SETTLE_TIME  # the start-up transient, as in every scenario
    peak = float(np.max(np.abs(sdot[judged]), initial=0.0))
    err = (sdot - predicted) / (peak if peak > 0 else 1.0)
    error = float(np.max(np.abs(err[judged]), initial=0.0))
    dt = scenario.dt

    t_cross = _crossing_time(t, theta2 - dead)
    moving = _main_run(np.abs(theta2dot) >= MOVING_FRACTION * np.max(np.abs(theta2dot)))
    sign = np.sign(sdot[moving])
    reversals = int(np.count_nonzero(np.diff(sign) != 0))
    t_rev = _crossing_time(t[moving], sdot[moving])
    s_dead = float(chain.throw(dead))
    findings: list[str] = []
    crossed = math.isfinite(t_cross)
    if reversals != 1:
        findings.append(
            f"s_dot changed sign {reversals} times while the crank moved; expected "
            "exactly once, at the dead centre"
        )
    if not crossed:
        findings.append(
            f"the crank never crossed theta2 = {dead:+.4f} rad (it reached "
            f"{float(np.max(np.abs(theta2))):.4f} rad): nothing was judged at the dead centre; "
            "check the crank joint's range"
        )
    elif abs(t_rev - t_cross) > REVERSAL_TOL_STEPS * dt:
        findings.append(
            f"s_dot reversed at t = {t_rev:.6g} s but the crank crossed theta2 = "
            f"{dead:+.4f} rad at t = {t_cross:.6g} s (tolerance "
            f"{REVERSAL_TOL_STEPS:g} dt)"
        )
    extremum = abs(float(np.max(s)) - s_dead)
    if extremum > EXTREMUM_TOL:
        findings.append(
            f"s peaked at {np.max(s):.9g} m, the dead-centre throw is {s_dead:.9g} m "
            f"(|difference| {extremum:.3g} m > {EXTREMUM_TOL:g} m)"
        )
    if error > DEAD_CENTRE_RATE_TOL:
        findings.append(
            f"s_dot disagrees with ds/dtheta2 * theta2_dot by {error:.3g} of its "
            f"peak (tolerance {DEAD_CENTRE_RATE_TOL:g})"
        )
    cause = None if not findings else ("coverage" if not crossed else upstream or "integration")
    if cause == "integration" and upstream is None:
        findings.append(
            "the closures and the analytic chain agreed on the stroke; the crank passing the "
            f"dead centre at {float(np.max(np.abs(theta2dot))):.3g} rad/s is what the "
            "integrator does not resolve: reduce the timestep"
        )
    verdict = Verdict(
        "dead-centre",
        not findings,
        error,
        DEAD_CENTRE_RATE_TOL,
        "relative",
        tuple(findings),
        {
            "crossing_time": t_cross,
            "reversal_time": t_rev,
            "reversals": reversals,
            "s_max_simulated": float(np.max(s)),
            "s_dead_centre": s_dead,
            "extremum_error_m": extremum,
            "timestep": dt,
            "duration": scenario.duration,
        },
        cause,
        {"judged_samples": int(judged.sum()), "crossed": crossed},
    )
    positions = instrumented.positions(traj.sensordata)  # row k sensed at state k
    residual = instrumented.loop_residual(positions)
    drawn = drawing.draw(instrumented, traj.time[:-1], traj.qpos[:-1])
    trace = Trace(
        name=name,
        scenario="dead-centre",
        time=t,
        input_name=chain.output_name,
        input_unit="rad",
        x=theta2,
        xdot=theta2dot,
        rates=(RateTrace(chain.input_name, slide.joint, "m/s", sdot, predicted, err),),
        residual=residual,
        excluded=np.zeros(len(t), dtype=bool),
        frame_time=drawn.frame_time,
        points=drawn.points,
        links=drawn.links,
        link_colours=drawn.link_colours,
        shapes=drawn.shapes,
        pins=drawn.pins,
    )
    return verdict, trace


def _main_run(mask: BoolArray) -> BoolArray:
    """The longest run of consecutive True samples of `mask` (the crank's main sweep;
    a start-up sag under gravity, before the servo takes hold, is not part of it)."""
    out = np.zeros_like(mask)
    runs = true_runs(mask)
    if runs:
        a, b = max(runs, key=lambda r: r[1] - r[0])
        out[a:b] = True
    return out


def _crossing_time(t: FloatArray, f: FloatArray) -> float:
    """Time of the first sign change of f, linearly interpolated; nan if none."""
    idx = np.flatnonzero(np.sign(f[:-1]) * np.sign(f[1:]) < 0)
    if idx.size == 0:
        return math.nan
    k = int(idx[0])
    return float(t[k] - f[k] * (t[k + 1] - t[k]) / (f[k + 1] - f[k]))
