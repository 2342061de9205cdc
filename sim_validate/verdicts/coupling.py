"""The coupling verdict: do chains coupled through their inputs move as one mechanism?

A subject whose input leads other chains through joint couplings (a gripper's mimic,
`sim_validate.harness.subject.Follower`) is run with them as one mechanism of mobility one.
At the analytic poses sampled over its stroke, each follower is posed where the coupling
puts its input (q_b - q_b0 = p(q_a - q_a0), `analytic.coupling`), and the null space of the
whole model's equality rows (every loop and the coupling) gives each follower joint's rate
per unit rate of the leader's input. It must equal the prediction composed from the
follower's analytic J and the coupling's rate:

    dq_j / dq_a = sign_j (J_b[coordinate] - J_b[relative_to]) sign_b p'(q_a - q_a0).
"""

from __future__ import annotations

import mujoco
import numpy as np

from analytic.errors import SimValidateError
from mjcf.model.constraints import equality_jacobian, mobilities_and_null_vectors
from mjcf.model.measure import pose_qpos
from sim_validate.harness.compare import analytic_ratio, joint_columns
from sim_validate.harness.singular import sample_inputs
from sim_validate.harness.subject import Follower, Subject
from sim_validate.harness.trace import FloatArray
from sim_validate.verdicts.kinematics import mobility_error
from sim_validate.verdicts.verdict import KINEMATICS_TOL, Verdict


def _follower_poses(
    subject: Subject, follower: Follower, d: FloatArray
) -> tuple[FloatArray, dict[str, FloatArray]]:
    """The follower's analytic inputs where the coupling puts it at leader offsets d, and
    each of its joints' predicted rate per unit rate of the leader's input qpos."""
    model, meta, chain = subject.model, follower.meta, follower.chain
    own = meta.joint(meta.input_joint)
    q_b0 = float(model.qpos0[joint_columns(model, meta.input_joint)[0]])
    x_b = own.analytic(q_b0 + follower.coupling.follower(d))
    dx_b = own.sign * follower.coupling.rate(d)  # dx_b / dq_a
    jac = chain.jacobian(x_b, branch=meta.branch)
    rates = {
        j.joint: analytic_ratio(chain, jac, j) * j.sign * dx_b
        for j in meta.joints
        if j.joint != meta.input_joint
    }
    rates[meta.input_joint] = np.asarray(follower.coupling.rate(d), dtype=np.float64)
    return np.asarray(x_b, dtype=np.float64), rates


def coupling_verdict(subject: Subject) -> Verdict:
    """Null-space rates of every follower joint vs the composed prediction (module
    docstring), relative to each joint's peak predicted rate."""
    model, meta, chain = subject.model, subject.meta, subject.chain
    data = mujoco.MjData(model)
    xs = sample_inputs(meta, chain)
    q_col, d_in = joint_columns(model, meta.input_joint)
    d = meta.joint(meta.input_joint).qpos_of(xs) - float(model.qpos0[q_col])
    adr, qpos = pose_qpos(model, meta, chain, xs)
    findings: list[str] = []
    worst: dict[str, float] = {}
    posed: list[tuple[np.ndarray, FloatArray]] = []  # per follower: addresses, qpos (n, k)
    predicted: dict[str, FloatArray] = {}
    for f in subject.followers:
        try:
            x_b, rates = _follower_poses(subject, f, d)
            posed.append(pose_qpos(model, f.meta, f.chain, x_b))
        except SimValidateError as exc:
            findings.append(
                f"the coupling {f.equality!r} carries {f.meta.input_joint!r} where its chain "
                f"cannot be evaluated over the stroke of {meta.input_joint!r}: {exc}"
            )
            worst[f.meta.input_joint] = np.inf
            continue
        predicted.update(rates)
    jacs = []
    for i in range(len(xs)):
        data.qpos[:] = model.qpos0
        data.qpos[adr] = qpos[i]
        for f_adr, f_qpos in posed:
            data.qpos[f_adr] = f_qpos[i]
        mujoco.mj_fwdPosition(model, data)
        jacs.append(equality_jacobian(model, data))
    mob, null = mobilities_and_null_vectors(np.stack(jacs))
    if np.any(mob != 1):
        i = int(np.flatnonzero(mob != 1)[0])
        raise mobility_error(
            int(mob[i]), model.nv, where=f"input {xs[i]:.6g} of the coupled chains"
        )
    per_input = null / null[:, d_in : d_in + 1]  # rates per unit rate of the leader's qpos
    for joint, rate in predicted.items():
        scale = float(np.max(np.abs(rate)))
        err = np.abs(per_input[:, joint_columns(model, joint)[1]] - rate)
        worst[joint] = float(np.max(err)) / (scale if scale > 0 else 1.0)
    error = max(worst.values(), default=0.0)
    passed = error <= KINEMATICS_TOL and bool(predicted)
    if not passed and predicted:
        joint = max(worst, key=lambda k: worst[k])
        findings.append(
            f"joint {joint!r}'s rate (null space of the coupled chains' constraints) differs "
            f"from its chain's J composed with the coupling by {error:.3g} of its peak "
            f"(tolerance {KINEMATICS_TOL:g}): the coupling or the follower's geometry is not "
            "what the chains say"
        )
    return Verdict(
        "coupling",
        passed,
        error,
        KINEMATICS_TOL,
        "relative",
        tuple(findings),
        {
            "poses": len(xs),
            "per_joint": worst,
            "couplings": [f.equality for f in subject.followers],
        },
        None if passed else "kinematics",
        {"judged_samples": len(xs) if predicted else 0},
    )
