"""A model rewritten so that its initial pose (qpos0) is another pose: one of its
keyframes, or any qpos.

Recognition and the harness start from qpos0. Some real models are written in a pose
their mechanism only passes through: Cassie's zero pose folds each foot linkage onto its
limit angle, a singular configuration, while its `home` keyframe stands in the working
range. `at_keyframe(spec, key)` returns a copy whose every body is written at its pose in
that keyframe and whose every hinge and slide has its `ref` (qpos0) at the keyframe's
value: the kinematics are unchanged (a joint still turns its body about the same anchor
and axis by qpos - ref), only where qpos0 lies. A body-form connect is then closed where
the keyframe puts it, as MuJoCo defines that form.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from mjcf.model.compile import compile_spec


def keyframe_names(model: mujoco.MjModel) -> list[str]:
    """The model's keyframes, by name (`#k` for an unnamed one)."""
    return [
        mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_KEY, k) or f"#{k}" for k in range(model.nkey)
    ]


def at_keyframe(spec: mujoco.MjSpec, key: int) -> mujoco.MjSpec:
    """A copy of `spec` whose qpos0 is keyframe `key`'s pose (module docstring); every body
    and joint is named first (unnamed ones get the names `mjcf.recognition.recognise` gives
    them)."""
    model = _compiled(spec)
    return at_qpos(spec, np.array(model.key_qpos[key]))


def _compiled(spec: mujoco.MjSpec) -> mujoco.MjModel:
    return compile_spec(spec, "the model")


def at_qpos(spec: mujoco.MjSpec, qpos: np.ndarray) -> mujoco.MjSpec:
    """A copy of `spec` whose qpos0 is the pose `qpos` (module docstring)."""
    from mjcf.recognition.recognise import name_unnamed

    spec = spec.copy()
    name_unnamed(spec)
    model = _compiled(spec)
    data = mujoco.MjData(model)
    data.qpos[:] = qpos
    mujoco.mj_kinematics(model, data)
    for b in range(1, model.nbody):
        parent = int(model.body_parentid[b])
        turn = data.xmat[parent].reshape(3, 3).T
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, (turn @ data.xmat[b].reshape(3, 3)).reshape(9))
        body = spec.body(mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b))
        body.pos = turn @ (data.xpos[b] - data.xpos[parent])
        body.quat = quat
        body.alt.type = mujoco.mjtOrientation.mjORIENTATION_QUAT
    degree = bool(spec.compiler.degree)
    for j in range(model.njnt):
        jtype = int(model.jnt_type[j])
        if jtype not in (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)):
            continue  # a free or ball joint's qpos0 is its body's written pose
        q = float(data.qpos[model.jnt_qposadr[j]])
        hinge = jtype == int(mujoco.mjtJoint.mjJNT_HINGE)
        joint = spec.joint(mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j))
        joint.ref = math.degrees(q) if hinge and degree else q
    return spec
