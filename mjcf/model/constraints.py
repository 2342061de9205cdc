"""The loop-closure constraint as MuJoCo sees it: the equality rows of `efc_J`, their
residual, and the null space (the mechanism's admissible velocities)."""

from __future__ import annotations

import mujoco
import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

# A row of the equality Jacobian whose largest entry is below this is identically zero
# (in a planar chain with hinge axes along y, the y row of every connect is 0 exactly:
# entries are sums of products of exact zeros). Relative to the largest entry of J.
ZERO_ROW_TOL = 1e-12

# Singular values below this, relative to the largest, span the null space. The kinematic
# floor measured on exact poses is ~1e-14; a genuine constraint has sigma / sigma_max far
# above 1e-6 away from singular configurations (the bundled models: >= 1e-2).
RANK_TOL = 1e-9


def equality_jacobian(model: mujoco.MjModel, data: mujoco.MjData) -> FloatArray:
    """Dense equality rows of efc_J, shape (ne, nv), after mj_forward (or mj_fwdPosition).
    Handles MuJoCo's sparse layout (mj_isSparse) by scattering the row segments."""
    ne, nv = int(data.ne), model.nv
    jac = np.zeros((ne, nv))
    if mujoco.mj_isSparse(model):
        for i in range(ne):
            adr, nnz = int(data.efc_J_rowadr[i]), int(data.efc_J_rownnz[i])
            cols = data.efc_J_colind[adr : adr + nnz]
            jac[i, cols] = data.efc_J[adr : adr + nnz]
    else:
        jac[:] = np.asarray(data.efc_J[: ne * nv]).reshape(ne, nv)
    return jac


def nonzero_rows(jac: FloatArray) -> FloatArray:
    """`jac` without its identically zero rows (ZERO_ROW_TOL relative to max |jac|)."""
    scale = float(np.max(np.abs(jac))) if jac.size else 0.0
    if scale == 0.0:
        return jac[:0]
    keep = np.max(np.abs(jac), axis=1) > ZERO_ROW_TOL * scale
    return np.asarray(jac[keep], dtype=np.float64)


def mobilities_and_null_vectors(jacs: FloatArray) -> tuple[NDArray[np.intp], FloatArray]:
    """For equality Jacobians stacked over poses, shape (n, ne, nv): the mobility at each
    pose, shape (n,), and the right singular vector of its smallest singular value, shape
    (n, nv) (unit norm: for a mobility-one mechanism it spans the admissible velocities).
    One batched SVD; rows zero at every pose (ZERO_ROW_TOL) are dropped, and a row zero at
    some poses only adds nothing to their rank."""
    n, _, nv = jacs.shape
    scale = float(np.max(np.abs(jacs))) if jacs.size else 0.0
    keep = np.max(np.abs(jacs), axis=(0, 2)) > ZERO_ROW_TOL * scale if scale else []
    rows = jacs[:, keep, :]
    if rows.shape[1] == 0:  # unconstrained: any unit vector (none for a model with no dof)
        null = np.zeros((n, nv))
        null[:, :1] = 1.0
        return np.full(n, nv, dtype=np.intp), null
    _, sigma, vt = np.linalg.svd(rows, full_matrices=True)
    rank = np.sum(sigma > RANK_TOL * sigma[:, :1], axis=1)
    return np.asarray(nv - rank, dtype=np.intp), np.asarray(vt[:, -1, :], dtype=np.float64)


def mobility_and_null_vector(model: mujoco.MjModel, data: mujoco.MjData) -> tuple[int, FloatArray]:
    """(mobility, null vector) at the pose in `data` (see mobilities_and_null_vectors)."""
    mob, null = mobilities_and_null_vectors(equality_jacobian(model, data)[None])
    return int(mob[0]), null[0]


def mobility(model: mujoco.MjModel, data: mujoco.MjData) -> int:
    """Degrees of freedom the loop constraints leave at the pose in `data`: nv - rank."""
    return mobility_and_null_vector(model, data)[0]


def null_vector(model: mujoco.MjModel, data: mujoco.MjData) -> FloatArray:
    """The admissible velocity direction of a mobility-one mechanism, shape (nv,): the right
    singular vector of the smallest singular value of the equality rows (unit norm)."""
    return mobility_and_null_vector(model, data)[1]


def loop_residual(data: mujoco.MjData) -> float:
    """Largest loop-closure residual |efc_pos| over the equality rows [m] (0 if none)."""
    ne = int(data.ne)
    return float(np.max(np.abs(data.efc_pos[:ne]))) if ne else 0.0


def effective_inertia(model: mujoco.MjModel, data: mujoco.MjData, dof: int) -> float:
    """Inertia of a mobility-one mechanism seen from its coordinate `dof` [kg or kg m^2]:
    n' M n with n the constraint null vector scaled to 1 on `dof` (the kinetic energy is
    1/2 m_eff qdot_dof^2). `data` after mj_forward at the pose of interest."""
    n = null_vector(model, data)
    n = n / n[dof]
    mn = np.zeros(model.nv)
    mujoco.mj_mulM(model, data, mn, n)
    return float(n @ mn)


def friction_load(model: mujoco.MjModel, data: mujoco.MjData, dof: int) -> float:
    """The dry friction a mobility-one mechanism opposes to motion, seen from its
    coordinate `dof` [N or N m]: sum over the dofs of frictionloss_v |n_v|, n the null
    vector scaled to 1 on `dof` (virtual work: each joint's friction resists its own
    motion). MuJoCo's frictionloss is a soft constraint: at low speed it gives less."""
    n = null_vector(model, data)
    return float(np.abs(n / n[dof]) @ model.dof_frictionloss)


# Hinge axes further apart than this [rad] are not parallel: a planar chain's loop closure
# then constrains the out-of-plane row too, and the mobility count goes wrong (a hinge
# tilted 1 degree leaves the bundled cylinder crank mobility 0). Models written by MjSpec
# carry 6 significant digits (axes within ~1e-6 rad of each other).
PARALLEL_TOL = 1e-4


def inactive_equalities(model: mujoco.MjModel) -> list[str]:
    """Names (or '#k') of the equalities that start inactive (`active="false"`): their loops
    are open at the start, whatever their geometry."""
    return [
        mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_EQUALITY, k) or f"#{k}"
        for k in range(model.neq)
        if not model.eq_active0[k]
    ]


def hinge_tilts(model: mujoco.MjModel, data: mujoco.MjData) -> list[tuple[str, str, float]]:
    """(hinge, reference hinge, angle [rad]) for every hinge whose axis is more than
    PARALLEL_TOL from the axis most hinges share, at the pose in `data` (after mj_forward
    or mj_fwdPosition)."""
    hinges = [j for j in range(model.njnt) if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE]
    if len(hinges) < 2:
        return []
    axes = np.array([data.xaxis[j] / np.linalg.norm(data.xaxis[j]) for j in hinges])
    angles = np.arccos(np.clip(np.abs(axes @ axes.T), 0.0, 1.0))
    # Ties (two hinges, one tilted) go to the hinge nearest the normal of the plane the
    # mechanism's pins lie in (the hinge anchors and the sites).
    pins = np.concatenate([data.xanchor[hinges], data.site_xpos[: model.nsite]])
    normal = np.linalg.svd(pins - pins.mean(axis=0))[2][-1] if len(pins) >= 3 else axes[0]
    off_normal = np.arccos(np.clip(np.abs(axes @ normal), 0.0, 1.0)) / np.pi
    ref = int(np.argmax(np.sum(angles <= PARALLEL_TOL, axis=1) - off_normal))

    def name(j: int) -> str:
        return mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) or f"#{j}"

    return [
        (name(j), name(hinges[ref]), float(angles[ref, i]))
        for i, j in enumerate(hinges)
        if angles[ref, i] > PARALLEL_TOL
    ]


def mobility_causes(model: mujoco.MjModel, data: mujoco.MjData) -> list[str]:
    """What in the model makes a planar chain's mobility count wrong, in words: inactive
    equalities and hinges not parallel to the others (empty when neither)."""
    causes = [
        f'equality {name!r} is inactive (active="false"): its loop is open; make it active'
        for name in inactive_equalities(model)
    ]
    causes += [
        f"hinge {hinge!r} is tilted {np.degrees(angle):.3g} deg from the axis of hinge "
        f"{ref!r} (and the other hinges): a planar chain needs every hinge axis parallel"
        for hinge, ref, angle in hinge_tilts(model, data)
    ]
    return causes
