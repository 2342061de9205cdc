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
from typing import NamedTuple, cast

import mujoco
import numpy as np

from analytic.cylinder_crank import CylinderCrank
from mjcf.build.servo import holding_gains, static_load
from mjcf.kinds import DEAD_CENTRE
from mjcf.metadata import JointMap, ModelMetadata
from sim_validate.harness.compare import SETTLE_TIME, joint_columns, pair, pairing_rule
from sim_validate.harness.instrument import Instrumented, instrument
from sim_validate.harness.plan import rate_bound
from sim_validate.harness.scenario import Scenario, free_of_contacts
from sim_validate.harness.simulate import Trajectory, configured, simulate_batch
from sim_validate.harness.subject import Subject
from sim_validate.harness.trace import BoolArray, FloatArray, RateTrace, Trace, true_runs
from sim_validate.report import drawing
from sim_validate.verdicts.verdict import Verdict

# Lowest natural frequency [Hz] and damping ratio of the crank servo, from the effective
# inertia of the whole mechanism about the crank at its initial pose (mjcf.build.servo: stiffer
# where the static load's gradient asks for it, within the stability bound on w dt). Fed
# the static load along the planned angles, as the stroke's drive: without it a 1 cm crank
# sagged 1.3 rad short of the dead centre and a 10 cm one reversed twice.
CRANK_SERVO_HZ = 4.0
CRANK_SERVO_DAMPING = 0.7

# Crank angles over the sweep at which the static load on the crank is evaluated (then
# interpolated): it varies smoothly, and stays finite through the dead centre (there the
# cylinder stands still: the crank carries its own weight).
CRANK_LOAD_POINTS = 33

# Relative error of s_dot against ds/d theta2 * theta2_dot (normalised by the peak |s_dot|):
# the same floor and faults as the dynamics verdict (bundled cylinder crank: see README).
DEAD_CENTRE_RATE_TOL = 1e-4

# Multiple of the stroke's rate bound (sim_validate.harness.plan) the crank may reach at its peak.
# The crank-driven run tolerates more than the stroke: measured on the bundled cylinder crank
# at dt = 1 ms, peak crank rate 2.7 / 5.5 / 11 / 22 rad/s gave rate errors 1.5e-6 / 2.9e-6 /
# 1.2e-5 / 4.7e-5 and the throw's peak 22 rad/s short of the dead-centre throw by 2.8e-5 m
# (4.6e-5 of its throw range): 2x the bound (5.2 rad/s at 1 ms) keeps both a decade inside.
RATE_BOUND_USE = 2.0

# The reversal of s_dot must fall within this many timesteps of the crank crossing pi;
# measured on the bundled cylinder crank: 1.2e-7 s apart (1e-4 dt) at dt = 1 ms.
REVERSAL_TOL_STEPS = 1.0

# |s_max(simulated) - s(theta2 = pi)| over the chain's throw range (between its dead
# centres): the closure's compliance under load, relative so that it holds at every size.
# Measured on the bundled cylinder crank scaled to a longest length of 1 mm .. 100 m:
# 5.9e-7 .. 1.1e-6 (an absolute 1e-5 m failed it from 15 m up: 1.5e-5 .. 9.8e-5 m). A link
# 1 % too long moves s_max by >= 3e-3 m of the bundled 0.6 m range (5e-3).
EXTREMUM_TOL = 1e-4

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


def crank_angles(theta0: float, dead: float) -> FloatArray:
    """CRANK_LOAD_POINTS crank angles over the sweep theta0 -> 2 dead - theta0, sorted."""
    lo, hi = sorted((theta0, 2 * dead - theta0))
    return np.linspace(lo, hi, CRANK_LOAD_POINTS)


def crank_load(
    model: mujoco.MjModel, meta: ModelMetadata, chain: CylinderCrank, angles: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """(static load, effective inertia) about the crank joint at crank angles `angles`
    (`mjcf.build.servo.static_load`): past the dead centre the pose is the other branch's at the
    same throw (the crank angle the same modulo 2 pi)."""
    crank = meta.joint_for(chain.output_name).joint
    dead = meta.branch * math.pi
    past = (angles - dead) * meta.branch > 0
    load, inertia = np.zeros_like(angles), np.zeros_like(angles)
    for mask, branch in ((~past, meta.branch), (past, -meta.branch)):
        if mask.any():
            pose_meta = replace(meta, branch=branch)
            load[mask], inertia[mask] = static_load(
                model, pose_meta, chain, chain.throw(angles[mask]), joint=crank
            )
    return load, inertia


def crank_driven(
    spec: mujoco.MjSpec, meta: ModelMetadata, chain: CylinderCrank, *, timestep: float
) -> tuple[mujoco.MjSpec, tuple[FloatArray, FloatArray]]:
    """`spec` (changed: pass a copy) with the input actuator removed and a position servo on
    the crank, its gains from the mechanism's effective inertia and static load about the
    crank over the sweep (`mjcf.build.servo.holding_gains`) at `timestep`; and the load (angles,
    load) for the feed-forward."""
    crank_joint = meta.joint_for(chain.output_name).joint
    spec.delete(spec.actuator(meta.actuator))
    probe = spec.compile()
    theta0 = float(chain.theta2(meta.initial_input, branch=meta.branch))
    angles = crank_angles(theta0, meta.branch * math.pi)
    load, inertia = crank_load(probe, meta, chain, angles)
    m_ref = float(inertia[int(np.argmin(np.abs(angles - theta0)))])
    gains = holding_gains(
        angles, load, inertia, m_ref, timestep, hz=CRANK_SERVO_HZ, zeta=CRANK_SERVO_DAMPING
    )
    act = spec.add_actuator(
        name="sim_validate:crank_servo", target=crank_joint, trntype=mujoco.mjtTrn.mjTRN_JOINT
    )
    act.set_to_position(kp=gains.kp, kv=gains.kv)
    return spec, (angles, load)


class CrankRun(NamedTuple):
    """The crank-driven run, its paired samples read as the chain's coordinates."""

    instrumented: Instrumented
    scenario: Scenario  # lengthened where the rate bound asked (crank_scenario)
    traj: Trajectory
    t: FloatArray  # paired sample times [s]
    theta2: FloatArray  # [rad]
    theta2dot: FloatArray  # [rad/s]
    s: FloatArray  # [m]
    sdot: FloatArray  # [m/s]
    predicted: FloatArray  # ds/dtheta2 * theta2_dot [m/s]
    err: FloatArray  # (sdot - predicted) / peak |sdot|


def crank_run(subject: Subject, scenario: Scenario) -> CrankRun:
    """Simulate the crank driven through its dead centre (module docstring)."""
    meta = subject.meta
    chain = cast(CylinderCrank, subject.chain)  # the scenario of the cylinder crank's record
    crank, slide = meta.joint_for(chain.output_name), meta.joint(meta.input_joint)
    driven, load = crank_driven(subject.spec.copy(), meta, chain, timestep=scenario.dt)
    instrumented = instrument(driven)
    model = configured(
        free_of_contacts(instrumented.model), timestep=scenario.dt, gravity=scenario.gravity
    )
    theta0 = float(chain.theta2(meta.initial_input, branch=meta.branch))
    dead = meta.branch * math.pi
    scenario = crank_scenario(scenario, model, 2 * (dead - theta0))
    ctrl = crank_controls(model, scenario, crank, (theta0, 2 * dead - theta0), load)
    (traj,) = simulate_batch([model], [ctrl])
    paired = pair(traj.time, traj.qpos, traj.qvel, pairing_rule(model))
    qc, dc = joint_columns(model, crank.joint)
    qs, ds = joint_columns(model, slide.joint)
    theta2 = crank.analytic(paired.qpos[:, qc])
    theta2dot = crank.sign * paired.qvel[:, dc]
    sdot = slide.sign * paired.qvel[:, ds]
    predicted = chain.throw_rate(theta2) * theta2dot
    peak = float(np.max(np.abs(sdot[paired.time >= SETTLE_TIME]), initial=0.0))
    err = (sdot - predicted) / (peak if peak > 0 else 1.0)
    s = slide.analytic(paired.qpos[:, qs])
    return CrankRun(
        instrumented, scenario, traj, paired.time, theta2, theta2dot, s, sdot, predicted, err
    )


def dead_centre_run(
    subject: Subject, scenario: Scenario, upstream: str | None = None
) -> tuple[Verdict, Trace]:
    """Drive the crank through theta2 = branch * pi and judge the reversal of s_dot.
    `scenario` is resolved (its timestep set); `upstream`: the cause of an earlier failed
    verdict, which a failure here then shares."""
    chain = cast(CylinderCrank, subject.chain)
    run = crank_run(subject, scenario)
    dead = subject.meta.branch * math.pi
    judged = run.t >= SETTLE_TIME  # the start-up transient, as in every scenario
    error = float(np.max(np.abs(run.err[judged]), initial=0.0))
    findings, figures = _findings(chain, run, dead)
    if error > DEAD_CENTRE_RATE_TOL:
        findings.append(
            f"s_dot disagrees with ds/dtheta2 * theta2_dot by {error:.3g} of its "
            f"peak (tolerance {DEAD_CENTRE_RATE_TOL:g})"
        )
    crossed = math.isfinite(figures["crossing_time"])
    cause = None if not findings else ("coverage" if not crossed else upstream or "integration")
    if cause == "integration" and upstream is None:
        findings.append(
            "the closures and the analytic chain agreed on the stroke; the crank passing the "
            f"dead centre at {float(np.max(np.abs(run.theta2dot))):.3g} rad/s is what the "
            "integrator does not resolve: reduce the timestep"
        )
    verdict = Verdict(
        DEAD_CENTRE,
        not findings,
        error,
        DEAD_CENTRE_RATE_TOL,
        "relative",
        tuple(findings),
        {**figures, "timestep": run.scenario.dt, "duration": run.scenario.duration},
        cause,
        {"judged_samples": int(judged.sum()), "crossed": crossed},
    )
    return verdict, _trace(subject, run)


def _findings(
    chain: CylinderCrank, run: CrankRun, dead: float
) -> tuple[list[str], dict[str, float]]:
    """What is wrong with the reversal and the peak of s (findings), and the figures."""
    t, theta2, s, sdot = run.t, run.theta2, run.s, run.sdot
    t_cross = _crossing_time(t, theta2 - dead)
    speed = np.abs(run.theta2dot)
    moving = _main_run(speed >= MOVING_FRACTION * np.max(speed))
    reversals = int(np.count_nonzero(np.diff(np.sign(sdot[moving])) != 0))
    t_rev = _crossing_time(t[moving], sdot[moving])
    s_dead = float(chain.throw(dead))
    findings: list[str] = []
    if reversals != 1:
        findings.append(
            f"s_dot changed sign {reversals} times while the crank moved; expected "
            "exactly once, at the dead centre"
        )
    if not math.isfinite(t_cross):
        findings.append(
            f"the crank never crossed theta2 = {dead:+.4f} rad (it reached "
            f"{float(np.max(np.abs(theta2))):.4f} rad, the plan {abs(2 * dead - theta2[0]):.4f} "
            "rad): nothing was judged at the dead centre; the crank servo did not carry the "
            "mechanism over it (its gains, or a load it cannot hold)"
        )
    elif abs(t_rev - t_cross) > REVERSAL_TOL_STEPS * run.scenario.dt:
        findings.append(
            f"s_dot reversed at t = {t_rev:.6g} s but the crank crossed theta2 = "
            f"{dead:+.4f} rad at t = {t_cross:.6g} s (tolerance {REVERSAL_TOL_STEPS:g} dt)"
        )
    throw_range = float(np.ptp(chain.input_range()))
    extremum = abs(float(np.max(s)) - s_dead) / throw_range
    if extremum > EXTREMUM_TOL:
        findings.append(
            f"s peaked at {np.max(s):.9g} m, the dead-centre throw is {s_dead:.9g} m "
            f"(|difference| {extremum * throw_range:.3g} m, {extremum:.3g} of the throw range "
            f"{throw_range:.6g} m > {EXTREMUM_TOL:g})"
        )
    figures = {
        "crossing_time": t_cross,
        "reversal_time": t_rev,
        "reversals": reversals,
        "s_max_simulated": float(np.max(s)),
        "s_dead_centre": s_dead,
        "extremum_error_m": extremum * throw_range,
        "extremum_error": extremum,
    }
    return findings, figures


def _trace(subject: Subject, run: CrankRun) -> Trace:
    chain, slide = subject.chain, subject.meta.joint(subject.meta.input_joint)
    instrumented, traj = run.instrumented, run.traj
    positions = instrumented.positions(traj.sensordata)  # row k sensed at state k
    drawn = drawing.draw(instrumented, traj.time[:-1], traj.qpos[:-1])
    return Trace(
        name=subject.name,
        scenario=DEAD_CENTRE,
        time=run.t,
        input_name=chain.output_name,
        input_unit="rad",
        x=run.theta2,
        xdot=run.theta2dot,
        rates=(RateTrace(chain.input_name, slide.joint, "m/s", run.sdot, run.predicted, run.err),),
        residual=instrumented.loop_residual(positions),
        excluded=np.zeros(len(run.t), dtype=bool),
        frame_time=drawn.frame_time,
        points=drawn.points,
        links=drawn.links,
        link_colours=drawn.link_colours,
        shapes=drawn.shapes,
        pins=drawn.pins,
    )


def crank_controls(
    model: mujoco.MjModel,
    scenario: Scenario,
    crank: JointMap,
    ends: tuple[float, float],
    load: tuple[FloatArray, FloatArray],
) -> FloatArray:
    """Controls (nstep, nu) of the crank servo (the last actuator), the rest zero: the
    planned angle, its rate through kv / kp, and the static load along the planned angles
    (`load`: angles, load about the crank joint) over kp, as the stroke's drive does."""
    aid = model.nu - 1
    kp, kv = float(model.actuator_gainprm[aid, 0]), -float(model.actuator_biasprm[aid, 2])
    reference = crank_profile(*ends, scenario)
    rate = np.gradient(reference, scenario.dt)
    held = np.interp(reference, *load) if scenario.gravity else 0.0 * reference
    ctrl = np.zeros((scenario.nstep, model.nu))
    ctrl[:, aid] = crank.qpos_of(reference) + (kv * crank.sign * rate + held) / kp
    return ctrl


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
