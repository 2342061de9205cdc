"""Why a verdict failed: the causes, each with what it means and what to change, and the
direct measurement that tells a soft closure from integration error.

Compliance is measured, not inferred from the order of convergence alone: at a paired
sample the simulated velocity v splits into a part the loop constraints admit and a part
normal to them, v_n = J+ (J v) (J the equality rows of efc_J at the paired configuration).
The admissible part moves exactly as the analytic chain says, so the rate error that the
soft closure explains for an output o is (v_n[o] - ratio_o v_n[input]) / peak |v_o|. Its
maximum over the judged samples against the verdict's error is the compliance share.
"""

from __future__ import annotations

import mujoco
import numpy as np

from analytic.chain import Chain
from mjcf.build.builder import SOLIMP, SOLREF
from mjcf.metadata import ModelMetadata
from mjcf.model.constraints import effective_inertia, equality_jacobian, nonzero_rows
from sim_validate.harness.compare import Comparison, Paired, analytic_ratio, joint_columns
from sim_validate.verdicts.verdict import MIN_CONVERGENCE_ORDER

# The causes a failed verdict names, and what each asks the author to change.
CAUSES: dict[str, str] = {
    "geometry": "the model's links, offsets or branch are not the declared chain's: make "
    "the model's geometry and its metadata agree",
    "kinematics": "the model's loop constraints admit another velocity ratio than the "
    "analytic chain (a wrong joint axis or mapping, or a wrong formula)",
    "compliance": "the loop closures are too soft for the mechanism's weight and speed: "
    "the simulated motion leaves the constraint manifold",
    "integration": "the timestep is too large for the rates the mechanism reaches: the "
    "error shrinks with the step",
    "coverage": "the input did not sweep enough of the planned stroke, or too few samples "
    "were judged (a gear, ctrlrange, servo gain or joint limit that stops the input)",
    "divergence": "the simulation left the rails (NaN, a bad-acceleration reset, or a "
    "velocity beyond any mechanism's)",
    "branch-change": "the mechanism passed a singular configuration and carried on in the "
    "other assembly mode",
    "tracking": "the output did not follow the planned motion (a servo too soft for the "
    "load it holds, or a drive that cannot command the plan): the verdict would judge "
    "another motion than planned",
}

# Of the rate error, the share the soft closure explains above which compliance is the
# cause. Measured (bundled cylinder crank, stroke scenario): a correct model 0.02-0.1, its
# closure softened in solref only, solimp only, or both: 0.9-1.0.
COMPLIANCE_SHARE = 0.5

# A closure-borne error (share >= COMPLIANCE_SHARE) that halving the step shrinks at up to
# this order is the closure's softness at this step: MuJoCo's default solref "0.02 1" on the
# bundled cylinder crank fell at order 1.06 (1.9e-4 -> 9.3e-5, share 1.0); faster is
# integration, the step too large for something it resolves at dt / 2 (Euler with midpoint
# pairing converges at order ~2; a refsafe-clamped closure at 8 ms, 1.95; the error
# falling from 1.03e-2 to 3.05e-5 at dt / 2, order 8.4).
COMPLIANCE_MAX_ORDER = 1.5

# Judged samples at which the normal velocity is evaluated (evenly spread, plus the worst).
DIAGNOSIS_SAMPLES = 200

STIFF_CLOSURE = (
    f'solref="{SOLREF[0]:g} {SOLREF[1]:g}" solimp="{" ".join(f"{v:g}" for v in SOLIMP)}"'
)


def compliance_share(
    model: mujoco.MjModel,
    meta: ModelMetadata,
    chain: Chain[object],
    paired: Paired,
    comparison: Comparison,
) -> float:
    """The share of the comparison's error that the constraint-normal velocity explains
    (module docstring); 0 when there is no error."""
    judged = np.flatnonzero(comparison.judged)
    if comparison.error <= 0 or judged.size == 0:
        return 0.0
    worst = max(comparison.rates, key=lambda r: float(np.max(np.abs(r.error[judged]))))
    k_worst = int(judged[np.argmax(np.abs(worst.error[judged]))])
    picks = np.unique(
        np.concatenate(
            [judged[np.linspace(0, judged.size - 1, DIAGNOSIS_SAMPLES).astype(int)], [k_worst]]
        )
    )
    data = mujoco.MjData(model)
    _, d_in = joint_columns(model, meta.input_joint)
    jac = chain.jacobian(comparison.x[picks], branch=meta.branch)
    explained = 0.0
    for i, k in enumerate(picks):
        data.qpos[:] = paired.qpos[k]
        mujoco.mj_fwdPosition(model, data)
        rows = nonzero_rows(equality_jacobian(model, data))
        v = paired.qvel[k]
        normal = np.linalg.lstsq(rows, rows @ v, rcond=None)[0] if rows.size else 0 * v
        for rate in comparison.rates:
            peak = float(np.max(np.abs(rate.simulated[judged])))
            if peak <= 0:
                continue
            ratio = float(np.asarray(analytic_ratio(chain, jac, meta.joint(rate.joint)))[i])
            _, d_out = joint_columns(model, rate.joint)
            n_out = meta.joint(rate.joint).sign * normal[d_out]
            n_in = meta.joint(meta.input_joint).sign * normal[d_in]
            explained = max(explained, abs(n_out - ratio * n_in) / peak)
    return min(1.0, explained / comparison.error)


def rate_cause(order: float, share: float, *, clamped: bool, damped: bool) -> str:
    """ "compliance" or "integration" for a rate error above tolerance, from its order of
    convergence and the share the closure's violation explains: an error that does not
    shrink with the step (order < MIN_CONVERGENCE_ORDER, `sim_validate.verdicts.verdict`) is the
    model's; so is one the closure carries (share >= COMPLIANCE_SHARE) falling no faster
    than COMPLIANCE_MAX_ORDER, unless an implicit integrator meets damping (`damped`: that
    leaves the closure by itself); a refsafe clamp (`clamped`) is the timestep's."""
    if clamped:
        return "integration"
    closure_borne = share >= COMPLIANCE_SHARE and order < COMPLIANCE_MAX_ORDER and not damped
    return "compliance" if order < MIN_CONVERGENCE_ORDER or closure_borne else "integration"


def refsafe_clamp(model: mujoco.MjModel, dt: float) -> str:
    """A sentence when a loop closure's solref time constant is below 2 dt, which MuJoCo
    (refsafe) raises to 2 dt: the closure is then softer than written, by the timestep."""
    if model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_REFSAFE:
        return ""
    for k in range(model.neq):
        timeconst = float(model.eq_solref[k, 0])
        if 0 < timeconst < 2 * dt:
            name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_EQUALITY, k) or f"#{k}"
            return (
                f"equality {name!r} has solref time constant {timeconst:g} s, below 2 dt = "
                f"{2 * dt:g} s, so MuJoCo raises it to 2 dt: reduce the timestep below "
                f"{timeconst / 2:g} s"
            )
    return ""


def implicit_damping(model: mujoco.MjModel) -> str:
    """A sentence when an implicit integrator meets velocity-dependent forces on the chain:
    MuJoCo's implicit and implicitfast update the velocity with M + dt D (D the damping of
    the actuators and joints) but solve the loop constraints with M alone, so every step's
    velocity leaves the closure in proportion to the damping. Measured on the bundled
    excavator under implicitfast: 2.8e-4 of the peak rate with the servo's kv, 1.3e-4 with
    kv / 2, 2.0e-5 with kv / 10."""
    implicit = (mujoco.mjtIntegrator.mjINT_IMPLICIT, mujoco.mjtIntegrator.mjINT_IMPLICITFAST)
    if model.opt.integrator not in implicit:
        return ""
    kv = [
        -float(model.actuator_biasprm[a, 2]) * float(model.actuator_gear[a, 0]) ** 2
        for a in range(model.nu)
    ]
    worst = max(range(model.nu), key=lambda a: kv[a], default=None)
    if (worst is None or kv[worst] <= 0) and not np.any(model.dof_damping > 0):
        return ""
    named = (
        f"actuator '{mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, worst)}', kv = "
        f"{kv[worst]:.3g}"
        if worst is not None and kv[worst] > 0
        else f"joint damping up to {float(np.max(model.dof_damping)):.3g}"
    )
    return (
        "the implicit integrator updates the velocity with the damping of the actuators and "
        f"joints ({named}) but solves the loop closures without it, so each step leaves the "
        'closure in proportion to that damping: use integrator="Euler", less damping, or '
        "a smaller timestep"
    )


# Explicit Euler's stability bound for a servo on effective inertia m (kv explicit):
# m x'' = -kp x - kv x' is stable iff kv dt / m < 2 - kp dt^2 / (2 m) (mjcf.build.servo).
EULER_DAMPING_LIMIT = 2.0


def servo_instability(model: mujoco.MjModel, meta: ModelMetadata, actuator: str) -> str:
    """A sentence when the position servo `actuator` on the input breaks explicit Euler's
    stability bound at the model's timestep (a divergence it drives), "" otherwise (the
    implicit integrators take its damping implicitly; RK4's bound is wider)."""
    if model.opt.integrator != mujoco.mjtIntegrator.mjINT_EULER:
        return ""
    aid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, actuator)
    if aid < 0:
        return ""
    gear2 = float(model.actuator_gear[aid, 0]) ** 2
    kp = -float(model.actuator_biasprm[aid, 1]) * gear2
    kv = -float(model.actuator_biasprm[aid, 2]) * gear2
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    _, dof = joint_columns(model, meta.input_joint)
    mass = effective_inertia(model, data, dof)
    dt = float(model.opt.timestep)
    bound = EULER_DAMPING_LIMIT - kp * dt * dt / (2 * mass)
    if kv <= 0 or mass <= 0 or kv * dt / mass < bound:
        return ""
    return (
        f"actuator {actuator!r} has kv = {kv:.3g} at dt = {dt:g} s on an effective inertia of "
        f"{mass:.3g}: kv dt / m = {kv * dt / mass:.3g}, above explicit Euler's stability bound "
        f"{bound:.3g} (2 - kp dt^2 / (2 m), kp = {kp:.3g}); the servo drove the divergence: "
        f"lower kv below {bound * mass / dt:.3g}, reduce the timestep, or use "
        'integrator="implicitfast"'
    )
