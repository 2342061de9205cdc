"""Measure, from a compiled model at its initial pose, the chain the model really is.

The model's geometry is where its joints turn and where its loops close: the hinge anchors
and slide axes (`data.xanchor`, `data.xaxis`) and the sites the loop-closing connects pull
together, each projected onto the mechanism's plane: normal to its hinge axes, oriented so
that the mapped hinges turn counter-clockwise (`JointMap.sign` times the axis; for the
builder's models, axes (0, -1, 0), that is the world x-z plane). From them come the chain's
parameters (link lengths, the signed offset e, the angle alpha of a series chain), its
input value and branch at the initial pose, and the loop residual. `compare_geometry`
holds these against the metadata, parameter by parameter.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, NamedTuple

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from analytic.chain import Chain, wrap
from analytic.errors import SimValidateError
from analytic.series import SECOND_PREFIX
from mjcf.constraints import FloatArray, loop_residual
from mjcf.errors import ModelGeometryError, names_list
from mjcf.kinds import kind_record, make_chain
from mjcf.loader import LoadedModel
from mjcf.metadata import ModelMetadata

# Geometry agreement [m] (and [rad] for angles): measured link lengths vs declared ones,
# and the loop residual at analytic poses over the stroke. Correct models (builder output,
# full-precision XML): <= 7e-16 m residual and <= 2e-16 m length mismatch, round-off of sums
# of a few lengths of order 1 m. Faults to catch: a link 1 % too long is >= 2e-3 m on the
# bundled models. 1e-9 m leaves six decades below the fault and accepts hand-written models
# whose numbers carry ten significant digits.
GEOMETRY_TOL = 1e-9


@dataclass(frozen=True)
class MeasuredGeometry:
    """What the model really has at qpos0, in the chain's own terms."""

    parameters: dict[str, float]  # measured chain parameters [m, rad], metadata's names
    initial_input: float  # the input coordinate at qpos0 [m or rad]
    branch: Any  # the branch whose analytic points match the model's (None if none does)
    branch_error: float  # max distance of the model's points from that branch's [m]
    loop_residual: float  # max |efc_pos| of the equality rows at qpos0 [m]
    off_plane: float  # largest distance of a used anchor or site from the plane [m]
    axis_tilt: float  # largest sine of a hinge axis off the normal, or a slide off the plane
    input_unit: str  # unit of initial_input: "m" or "rad"
    points: dict[str, FloatArray]  # measured points in the chain's frame, shape (2,) [m]


class Mismatch(NamedTuple):
    """One quantity on which the metadata and the model disagree."""

    parameter: str
    declared: Any
    measured: Any
    unit: str

    def __str__(self) -> str:
        if isinstance(self.declared, float) and isinstance(self.measured, float):
            diff = self.measured - self.declared
            return (
                f"{self.parameter}: declared {self.declared:.9g} {self.unit}, measured "
                f"{self.measured:.9g} {self.unit} (off by {diff:+.3g} {self.unit})"
            )
        return f"{self.parameter}: declared {self.declared!r}, measured {self.measured!r}"


def _angle(v: FloatArray) -> float:
    return math.atan2(float(v[1]), float(v[0]))


def _cross(a: FloatArray, b: FloatArray) -> float:
    return float(a[0] * b[1] - a[1] * b[0])


def plane_basis(normal: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Unit vectors (e1, e2) spanning the plane normal to `normal` (unit), with
    e1 x e2 = normal, so that counter-clockwise about the normal is e1 -> e2: e1 is world
    x projected onto the plane (world y where x is the normal). For normal (0, -1, 0),
    e1 = x and e2 = z exactly: the builder's x-z plane."""
    n = np.asarray(normal, dtype=np.float64)
    ref = np.eye(3)[0] if abs(float(n[0])) < 0.9 else np.eye(3)[1]
    e1 = ref - float(ref @ n) * n
    e1 = e1 / np.linalg.norm(e1)
    return np.asarray(e1, dtype=np.float64), np.asarray(np.cross(n, e1), dtype=np.float64)


def plane_normal(model: mujoco.MjModel, data: mujoco.MjData, md: ModelMetadata) -> FloatArray:
    """The mechanism's plane normal: the sum of sign * axis over the mapped hinges,
    normalised ((0, -1, 0) if none). A hinge turns its child counter-clockwise about it."""
    total = np.zeros(3)
    for j in md.joints:
        jid = int(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j.joint))
        if jid >= 0 and int(model.jnt_type[jid]) == int(mujoco.mjtJoint.mjJNT_HINGE):
            total += j.sign * np.asarray(data.xaxis[jid])
    norm = float(np.linalg.norm(total))
    return total / norm if norm > 0 else np.array([0.0, -1.0, 0.0])


class _Probe:
    """Plane positions of a model's anchors, axes and sites at qpos0."""

    def __init__(self, model: mujoco.MjModel, md: ModelMetadata) -> None:
        self.model, self.md = model, md
        self.data = mujoco.MjData(model)
        mujoco.mj_forward(model, self.data)
        self.off_plane = 0.0
        self.normal = plane_normal(model, self.data, md)
        self.e1, self.e2 = plane_basis(self.normal)
        hinges = [
            int(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j.joint)) for j in md.joints
        ]
        hinges = [i for i in hinges if i >= 0]
        # The plane passes through the first mapped joint's anchor (the builder's: y = 0).
        self.level = float(self.data.xanchor[hinges[0]] @ self.normal) if hinges else 0.0

    def _plane(self, v: FloatArray, *, direction: bool = False) -> FloatArray:
        """A point (or, with `direction`, a vector) in plane coordinates (e1, e2)."""
        if not direction:
            self.off_plane = max(self.off_plane, abs(float(v @ self.normal) - self.level))
        return np.array([v @ self.e1, v @ self.e2], dtype=np.float64)

    def _joint(self, coordinate: str) -> int:
        try:
            name = self.md.joint_for(coordinate).joint
        except KeyError:
            mapped = [j.coordinate for j in self.md.joints]
            raise ModelGeometryError(
                f"no joint is mapped to coordinate {coordinate!r}, which measuring a "
                f"{self.md.kind} needs; mapped coordinates: {names_list(mapped)}"
            ) from None
        return int(mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, name))

    def anchor(self, coordinate: str) -> FloatArray:
        """Where the joint of `coordinate` turns (a hinge's anchor)."""
        return self._plane(self.data.xanchor[self._joint(coordinate)])

    def axis(self, coordinate: str) -> FloatArray:
        """Unit direction of the slide of `coordinate`, in the plane."""
        axis = self._plane(self.data.xaxis[self._joint(coordinate)], direction=True)
        return np.asarray(axis / np.linalg.norm(axis), dtype=np.float64)

    def site(self, point: str, *, on: str | None = None) -> FloatArray:
        """The site standing for `point`: of the sites naming it (metadata.sites and the
        loops' two sides), the one on the body of the joint of coordinate `on`, if any."""
        names = [self.md.sites[point]] if point in self.md.sites else []
        names += [s for lp in self.md.loops if lp.point == point for s in (lp.site1, lp.site2)]
        if not names:
            raise ModelGeometryError(
                f"the metadata names no site for point {point!r}, which measuring a "
                f"{self.md.kind} needs; points with sites: {names_list(self.md.sites)}"
            )
        ids = [int(mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, n)) for n in names]
        if on is not None:
            body = int(self.model.jnt_bodyid[self._joint(on)])
            ids = [i for i in ids if int(self.model.site_bodyid[i]) == body] or ids
        return self._plane(self.data.site_xpos[ids[0]])


# --- per kind: (parameters, input, frame origin, frame angle) ----------------------

Measured = tuple[dict[str, float], float, FloatArray, float]


def measure_cylinder_crank(p: _Probe, prefix: str = "") -> Measured:
    """l1 = |RP|, l2 = |RQ| (Q on the crank), e = (Q - P) . m and s = (Q - P) . u
    (Q on the piston), u the slide axis, m = u turned by -90 deg (analytic.cylinder_crank)."""
    r, pp = p.anchor("theta2"), p.anchor("theta4")
    q_crank, q_piston = p.site("Q", on="theta2"), p.site("Q", on="s")
    params, s, _ = cylinder_crank_parameters(r, pp, q_crank, q_piston, p.axis("s"))
    return params, s, r, _angle(pp - r)


def cylinder_crank_parameters(
    r: FloatArray, pp: FloatArray, q_crank: FloatArray, q_piston: FloatArray, u: FloatArray
) -> tuple[dict[str, float], float, FloatArray]:
    """(l1, l2, e), the throw s and the oriented slide direction from the plane points:
    crank pivot R, cylinder pivot P, the pin Q on the crank and on the piston, the slide's
    unit direction u (also `mjcf.loop_geometry`'s measurement of a recognised chain)."""
    # The throw s >= 0 runs from P's side towards Q: the axis as written may point either
    # way (a slide on the barrel instead of the rod, or axis reversed), u is oriented.
    u = -u if float((q_piston - pp) @ u) < 0 else u
    m = np.array([u[1], -u[0]])
    params = {
        "l1": float(np.linalg.norm(pp - r)),
        "l2": float(np.linalg.norm(q_crank - r)),
        "e": float((q_piston - pp) @ m),
    }
    return params, float((q_piston - pp) @ u), u


def measure_four_bar(p: _Probe, prefix: str = "", o2: FloatArray | None = None) -> Measured:
    """l1 = |O2 O4|, l2 = |O2 A|, l3 = |AB| (B on the coupler), l4 = |O4 B| (B on the
    rocker); theta2 from the ground line O2 -> O4."""
    o2 = p.anchor(prefix + "theta2") if o2 is None else o2
    o4, a = p.anchor(prefix + "theta4"), p.anchor(prefix + "theta3")
    b_c = p.site(prefix + "B", on=prefix + "theta3")
    b_r = p.site(prefix + "B", on=prefix + "theta4")
    params = {
        prefix + "l1": float(np.linalg.norm(o4 - o2)),
        prefix + "l2": float(np.linalg.norm(a - o2)),
        prefix + "l3": float(np.linalg.norm(b_c - a)),
        prefix + "l4": float(np.linalg.norm(b_r - o4)),
    }
    ground = _angle(o4 - o2)
    return params, wrap(_angle(a - o2) - ground), o2, ground


def measure_slider_crank(p: _Probe) -> Measured:
    """l2 = |OA|, l3 = |AB| (B on the rod); with u the slide axis, x = (B - O) . u and the
    signed e = u x (B - O) (B on the slider)."""
    o, a = p.anchor("theta2"), p.anchor("theta3")
    b_rod, b_slider = p.site("B", on="theta3"), p.site("B", on="x")
    u = p.axis("x") * p.md.joint_for("x").sign  # x = sign * qpos + offset runs along u
    params = {
        "l2": float(np.linalg.norm(a - o)),
        "l3": float(np.linalg.norm(b_rod - a)),
        "e": _cross(u, b_slider - o),
    }
    return params, float((b_slider - o) @ u), o, _angle(u)


def measure_excavator(p: _Probe) -> Measured:
    """The cylinder crank, then the four-bar about the same pivot R; alpha = the angle
    from R -> P to R -> O4."""
    first, s, r, ground = measure_cylinder_crank(p)
    second, _, _, ground2 = measure_four_bar(p, SECOND_PREFIX, o2=r)
    return {**first, **second, "alpha": wrap(ground2 - ground)}, s, r, ground


def nearest_branch(
    chain: Chain[Any], x: float, measured: dict[str, FloatArray]
) -> tuple[Any, float]:
    """The branch whose analytic points at input x lie nearest the measured points."""
    best: tuple[Any, float] = (None, math.inf)
    for b in chain.branches():
        try:
            pts = chain.points(x, branch=b)
        except SimValidateError:
            continue
        err = max(float(np.linalg.norm(pts[k] - v)) for k, v in measured.items() if k in pts)
        if err < best[1]:
            best = (b, err)
    return best


def measure_geometry(loaded: LoadedModel) -> MeasuredGeometry:
    """The chain `loaded` really is at qpos0 (module docstring). ModelGeometryError when
    the model lacks a joint or site the measurement needs or measures as no chain."""
    md = loaded.metadata
    probe = _Probe(loaded.model, md)
    params, x0, origin, ground = kind_record(md.kind).measure(probe)
    c, s = math.cos(-ground), math.sin(-ground)
    points = {}
    for point in md.sites:
        v = probe.site(point) - origin
        points[point] = np.array([c * v[0] - s * v[1], s * v[0] + c * v[1]])
    declared = md.parameters
    same = set(params) == set(declared) and all(
        abs(params[k] - declared[k]) <= GEOMETRY_TOL for k in params
    )
    try:
        # The declared chain where the model measures as it (to GEOMETRY_TOL): the same
        # branch answer, and no second construction of a series chain (~30 ms each).
        chain = make_chain(md.kind, declared if same else params)
    except SimValidateError as exc:
        raise ModelGeometryError(
            f"the model measures as no {md.kind}: {exc} (measured {params})"
        ) from exc
    branch, branch_err = nearest_branch(chain, x0, points)
    tilt = 0.0  # hinge axes must be normal to the plane, slide axes in it
    for j in md.joints:
        jid = int(mujoco.mj_name2id(loaded.model, mujoco.mjtObj.mjOBJ_JOINT, j.joint))
        axis = probe.data.xaxis[jid]
        if int(loaded.model.jnt_type[jid]) == int(mujoco.mjtJoint.mjJNT_HINGE):
            tilt = max(tilt, float(np.linalg.norm(np.cross(axis, probe.normal))))
        else:
            tilt = max(tilt, abs(float(axis @ probe.normal)))
    return MeasuredGeometry(
        parameters=params,
        initial_input=x0,
        branch=branch,
        branch_error=branch_err,
        loop_residual=loop_residual(probe.data),
        off_plane=probe.off_plane,
        axis_tilt=tilt,
        input_unit=chain.input_unit,
        points=points,
    )


def compare_geometry(
    metadata: ModelMetadata, measured: MeasuredGeometry, *, tol: float = GEOMETRY_TOL
) -> list[Mismatch]:
    """Every disagreement beyond `tol` ([m] for lengths, [rad] for angles) between the
    metadata and the measured model: each parameter, the initial input, the branch, and
    the model's own consistency (loop residual, points off the branch, off the plane)."""
    out: list[Mismatch] = []
    for name, declared in metadata.parameters.items():
        unit = metadata.units.get(name, "m")
        got = measured.parameters.get(name, math.nan)
        diff = wrap(got - declared) if unit == "rad" else got - declared
        if not abs(diff) <= tol:
            out.append(Mismatch(name, float(declared), float(got), unit))
    x_unit = measured.input_unit
    dx = measured.initial_input - metadata.initial_input
    if not abs(wrap(dx) if x_unit == "rad" else dx) <= tol:
        out.append(
            Mismatch("initial_input", metadata.initial_input, measured.initial_input, x_unit)
        )
    if measured.branch != metadata.branch:
        out.append(Mismatch("branch", metadata.branch, measured.branch, ""))
    for name, value in (
        ("loop_residual", measured.loop_residual),
        ("branch_error", measured.branch_error),
        ("off_plane", measured.off_plane),
        ("axis_tilt", measured.axis_tilt),
    ):
        if not value <= tol:
            out.append(Mismatch(name, 0.0, float(value), "" if name == "axis_tilt" else "m"))
    return out


def pose_qpos(
    model: mujoco.MjModel, metadata: ModelMetadata, chain: Chain[Any], x: ArrayLike
) -> tuple[NDArray[np.intp], FloatArray]:
    """The analytic poses at inputs `x` as qpos: (addresses of the mapped joints, shape
    (nj,); their values, shape x.shape + (nj,)), with qpos = sign * (pose[coordinate]
    - pose[relative_to] - offset). One vectorised evaluation of the chain for all inputs."""
    pose = chain.pose(x, branch=metadata.branch)
    adr = np.array(
        [
            model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j.joint)]
            for j in metadata.joints
        ],
        dtype=np.intp,
    )
    values = [  # sign is +-1, so qpos = (analytic - offset) / sign = sign * (analytic - offset)
        j.sign * (pose[j.coordinate] - (pose[j.relative_to] if j.relative_to else 0.0) - j.offset)
        for j in metadata.joints
    ]
    return adr, np.stack(values, axis=-1)


def set_pose(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    metadata: ModelMetadata,
    chain: Chain[Any],
    x: ArrayLike,
    *,
    forward: bool = True,
) -> None:
    """Write the analytic pose at input `x` into data.qpos for every mapped joint
    (see pose_qpos) and, with `forward`, run mj_fwdPosition so efc_pos / efc_J (loop
    residual, constraint Jacobian) are current. Velocities are left alone."""
    adr, values = pose_qpos(model, metadata, chain, float(np.asarray(x)))
    data.qpos[adr] = values
    if forward:
        mujoco.mj_fwdPosition(model, data)
