"""A classified loop (or series of two) measured in its plane: the chain's parameters,
its input at qpos0 and its branch, and each joint's coordinate, role and sign.

Plane: normal n (chosen by `mjcf.classify`), in-plane coordinates (e1, e2) from
`mjcf.measure.plane_basis`, so that a hinge turning its child counter-clockwise about n
has sign +1. Link angles are the chain's coordinates: a hinge between parent link a and
child link b measures angle(b) - angle(a), which is `pose[coordinate] - pose[relative_to]`
with the links' coordinates in LINK_COORDINATES (a link that does not turn, a slider,
has none). Measured as in `mjcf.measure`, so that the harness's geometry verdict and the
recognition agree on every model.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from analytic.chain import Chain, wrap
from analytic.cylinder_crank import CylinderCrank
from analytic.errors import SimValidateError
from analytic.four_bar import FourBar
from analytic.series import SECOND_PREFIX as OUT
from analytic.slider_crank import SliderCrank
from mjcf.constraints import FloatArray
from mjcf.kinds import KINDS, make_chain
from mjcf.measure import cylinder_crank_parameters, nearest_branch, plane_basis
from mjcf.tree import Cycle

# A guide link whose four-bar pin lies off the line from its pivot to its cylinder pin by
# more than this angle [rad] is bent, which the series chain cannot represent.
BEND_TOL = 1e-6

# Coordinates of the links of each normalised cycle: links[i] between pins[i] and [i+1].
LINK_COORDINATES = {
    CylinderCrank.kind: ("theta2", "theta4", "theta4"),  # [R, Q, S, P]: crank, piston, barrel
    FourBar.kind: ("theta2", "theta3", "theta4"),  # [O2, A, B, O4]: crank, coupler, rocker
    SliderCrank.kind: ("theta2", "theta3", ""),  # [O, A, B, S]: crank, rod, slider (no turn)
}
POINTS = {
    CylinderCrank.kind: ("R", "Q", "", "P"),
    FourBar.kind: ("O2", "A", "B", "O4"),
    SliderCrank.kind: ("O", "A", "B", ""),
}
ROLES = {
    "s": "input",
    "x": "input",
    "theta3": "coupler",
    "out.theta3": "coupler",
    "out.theta4": "output",
}
ROLE_BY_KIND = {  # coordinates whose role depends on the kind
    (FourBar.kind, "theta2"): "input",
    (FourBar.kind, "theta4"): "output",
    (CylinderCrank.kind, "theta4"): "cylinder_pivot",
}


@dataclass(frozen=True)
class JointRole:
    """One joint's place in the chain (names resolved by the caller)."""

    joint: int
    role: str
    coordinate: str
    relative_to: str
    sign: int


@dataclass(frozen=True)
class Classified:
    """A recognised chain: kind, parameters, pose at qpos0, and the role of each joint."""

    kind: str
    chain: Chain[Any]
    parameters: dict[str, float]
    branch: Any
    branch_error: float  # distance of the measured points from that branch's [m]
    initial_input: float
    input_joint: int
    joints: tuple[JointRole, ...]
    points: dict[str, tuple[int, FloatArray]]  # point -> (joint id or -1 for a cut, world)
    cuts: dict[int, str]  # equality id -> the point where it cuts its loop
    ground: int
    output_joint: int
    normal: FloatArray


class Plane:
    def __init__(self, n: FloatArray) -> None:
        self.n = n
        self.e1, self.e2 = plane_basis(n)

    def p(self, v: FloatArray) -> FloatArray:
        return np.array([v @ self.e1, v @ self.e2], dtype=np.float64)

    def world(self, v: FloatArray) -> FloatArray:
        return np.asarray(v[0] * self.e1 + v[1] * self.e2, dtype=np.float64)


def _angle(v: FloatArray) -> float:
    return math.atan2(float(v[1]), float(v[0]))


def _roles(
    kind: str, cycle: Cycle, coords: tuple[str, ...], n: FloatArray, model: mujoco.MjModel
) -> dict[int, JointRole]:
    """Role, coordinate, relative_to and sign of each joint of a cycle (hinges only; the
    slide's sign needs the geometry and is set by the caller)."""
    out = {}
    for p in cycle.pins:
        if p.joint < 0:
            continue
        child = int(model.jnt_bodyid[p.joint])
        c_link, p_link = cycle.link_of(child), cycle.link_of(int(model.body_parentid[child]))
        if p.type == "slide":
            out[p.joint] = JointRole(p.joint, "input", "", "", 1)
            continue
        c = coords[c_link] if c_link >= 0 else ""
        r = coords[p_link] if p_link >= 0 else ""
        sign = 1 if float(p.axis @ n) > 0 else -1
        if not c:  # the child does not turn (a slider): the parent's angle, negated
            c, r, sign = r, "", -sign
        role = ROLE_BY_KIND.get((kind, c), ROLES.get(c, "crank"))
        out[p.joint] = JointRole(p.joint, role, c, r, sign)
    return out


def _finish(
    kind: str,
    params: dict[str, float],
    *,
    x0: float,
    origin: FloatArray,
    ground: float,
    points: dict[str, tuple[int, FloatArray]],
    roles: dict[int, JointRole],
    plane: Plane,
    cuts: dict[int, str],
    input_joint: int,
    ground_body: int,
) -> Classified | str:
    try:
        chain = make_chain(kind, params)
    except SimValidateError as exc:
        return f"it measures as no {kind}: {exc}"
    c, s = math.cos(-ground), math.sin(-ground)
    local = {}
    for name, (_, w) in points.items():
        v = plane.p(w) - origin
        local[name] = np.array([c * v[0] - s * v[1], s * v[0] + c * v[1]])
    branch, err = nearest_branch(chain, x0, local)
    if branch is None:
        return f"the {kind} {params} does not assemble at its measured input {x0:.9g}"
    output = next(
        (j for j, r in sorted(roles.items()) if r.coordinate == chain.output_name), input_joint
    )
    return Classified(
        kind,
        chain,
        params,
        branch,
        err,
        x0,
        input_joint,
        tuple(roles[j] for j in sorted(roles)),
        points,
        cuts,
        ground_body,
        output,
        plane.n,
    )


def _cylinder_crank_measure(cycle: Cycle, plane: Plane, model: mujoco.MjModel) -> tuple[Any, ...]:
    """[R, Q, S, P]: l1 = |RP|, l2 = |RQ| (Q on the crank), u the slide axis oriented
    from P's side to Q, e = (Q - P) . m (Q on the piston), m = u turned by -90 deg,
    s = (Q - P) . u. The slide's sign: + when its child is the piston (Q moves along the
    axis), - when the child is the barrel."""
    r_pin, q_pin, s_pin, p_pin = cycle.pins
    r, pp = plane.p(r_pin.after), plane.p(p_pin.before)
    q_crank, q_piston = plane.p(q_pin.before), plane.p(q_pin.after)
    u = plane.p(s_pin.axis)
    params, s, u = cylinder_crank_parameters(r, pp, q_crank, q_piston, u / np.linalg.norm(u))
    child = cycle.link_of(int(model.jnt_bodyid[s_pin.joint]))
    along = 1 if float(plane.world(u) @ s_pin.axis) > 0 else -1
    sign = along if child == 1 else -along
    return params, s, r, _angle(pp - r), sign, q_crank


def series_kind() -> str:
    """The kind record of a cylinder crank driving a four-bar (the excavator's bucket),
    found by its parameters: the first's, the second's prefixed, and alpha."""
    want = {
        *KINDS[CylinderCrank.kind].parameters,
        *(OUT + k for k in KINDS[FourBar.kind].parameters),
        "alpha",
    }
    return next(name for name, record in KINDS.items() if set(record.parameters) == want)


def _named_points(
    names: tuple[str, ...], cycle: Cycle, *, prefix: str = "", skip_first: bool = False
) -> tuple[dict[str, tuple[int, FloatArray]], dict[int, str]]:
    """(analytic point -> (joint id or -1, world point on the link before it in the cycle;
    the first pin's on the link after it), equality -> the point where it cuts)."""
    points: dict[str, tuple[int, FloatArray]] = {}
    cuts: dict[int, str] = {}
    for i, (name, pin) in enumerate(zip(names, cycle.pins, strict=True)):
        if not name or (skip_first and i == 0):
            continue
        points[prefix + name] = (pin.joint, pin.after if i == 0 else pin.before)
        if pin.joint < 0:
            cuts[cycle.path.equality] = prefix + name
    return points, cuts


def measure_simple(
    kind: str, cycle: Cycle, plane: Plane, model: mujoco.MjModel
) -> Classified | str:
    roles = _roles(kind, cycle, LINK_COORDINATES[kind], plane.n, model)
    points, cuts = _named_points(POINTS[kind], cycle)
    if kind == CylinderCrank.kind:
        params, x0, origin, ground, sign, _ = _cylinder_crank_measure(cycle, plane, model)
        s_joint = cycle.pins[2].joint
        roles[s_joint] = JointRole(s_joint, "input", "s", "", sign)
        return _finish(
            kind,
            params,
            x0=x0,
            origin=origin,
            ground=ground,
            points=points,
            roles=roles,
            plane=plane,
            cuts=cuts,
            input_joint=s_joint,
            ground_body=cycle.path.ground,
        )
    if kind == FourBar.kind:
        o2_pin, a_pin, b_pin, o4_pin = cycle.pins
        o2, o4 = plane.p(o2_pin.after), plane.p(o4_pin.before)
        a_crank, a_coupler = plane.p(a_pin.before), plane.p(a_pin.after)
        b_coupler, b_rocker = plane.p(b_pin.before), plane.p(b_pin.after)
        params = {
            "l1": float(np.linalg.norm(o4 - o2)),
            "l2": float(np.linalg.norm(a_crank - o2)),
            "l3": float(np.linalg.norm(b_coupler - a_coupler)),
            "l4": float(np.linalg.norm(b_rocker - o4)),
        }
        ground = _angle(o4 - o2)
        x0 = wrap(_angle(a_crank - o2) - ground)
        return _finish(
            kind,
            params,
            x0=x0,
            origin=o2,
            ground=ground,
            points=points,
            roles=roles,
            plane=plane,
            cuts=cuts,
            input_joint=o2_pin.joint,
            ground_body=cycle.path.ground,
        )
    o_pin, a_pin, b_pin, s_pin = cycle.pins  # slider-crank
    o = plane.p(o_pin.after)
    a_crank, a_rod = plane.p(a_pin.before), plane.p(a_pin.after)
    b_rod, b_slider = plane.p(b_pin.before), plane.p(b_pin.after)
    u = plane.p(s_pin.axis)
    u = u / np.linalg.norm(u)  # the slide's parent is the ground: x runs along its axis
    d = b_slider - o
    params = {
        "l2": float(np.linalg.norm(a_crank - o)),
        "l3": float(np.linalg.norm(b_rod - a_rod)),
        "e": float(u[0] * d[1] - u[1] * d[0]),
    }
    roles[s_pin.joint] = JointRole(s_pin.joint, "input", "x", "", 1)
    return _finish(
        kind,
        params,
        x0=float(d @ u),
        origin=o,
        ground=_angle(u),
        points=points,
        roles=roles,
        plane=plane,
        cuts=cuts,
        input_joint=s_pin.joint,
        ground_body=cycle.path.ground,
    )


def measure_series(
    shapes: list[tuple[str, Cycle]], plane: Plane, model: mujoco.MjModel
) -> Classified | str:
    kinds = sorted(k for k, _ in shapes)
    if kinds != sorted([CylinderCrank.kind, FourBar.kind]):
        return (
            f"two loops sharing a link, a {kinds[0]} and a {kinds[1]}; the series known is a "
            f"cylinder crank driving a four-bar"
        )
    cc = next(c for k, c in shapes if k == CylinderCrank.kind)
    fb = next(c for k, c in shapes if k == FourBar.kind)
    r_joint = cc.pins[0].joint
    shared = set(cc.path.joints()) & set(fb.path.joints())
    if shared != {r_joint} or r_joint < 0:
        return "a cylinder crank and a four-bar sharing joints other than the crank's ground pivot"
    if cc.path.ground != fb.path.ground:
        return "a cylinder crank and a four-bar on different grounds"
    if fb.pins[0].joint != r_joint:
        fb = fb.reversed()
    if fb.pins[0].joint != r_joint:
        return "a four-bar whose ground pivot shared with the cylinder crank is not its crank's"
    params, x0, r, ground, sign, q_crank = _cylinder_crank_measure(cc, plane, model)
    _, a_pin, b_pin, o4_pin = fb.pins
    o4 = plane.p(o4_pin.before)
    a_crank, a_coupler = plane.p(a_pin.before), plane.p(a_pin.after)
    b_coupler, b_rocker = plane.p(b_pin.before), plane.p(b_pin.after)
    bend = abs(wrap(_angle(a_crank - r) - _angle(q_crank - r)))
    if bend > BEND_TOL:
        return (
            f"a guide link bent by {bend:.3g} rad (its four-bar pin off the line from its pivot "
            f"to the cylinder pin); the series chain takes the guide link straight"
        )
    params.update(
        {
            OUT + "l1": float(np.linalg.norm(o4 - r)),
            OUT + "l2": float(np.linalg.norm(a_crank - r)),
            OUT + "l3": float(np.linalg.norm(b_coupler - a_coupler)),
            OUT + "l4": float(np.linalg.norm(b_rocker - o4)),
            "alpha": wrap(_angle(o4 - r) - ground),
        }
    )
    roles = _roles(CylinderCrank.kind, cc, LINK_COORDINATES[CylinderCrank.kind], plane.n, model)
    s_joint = cc.pins[2].joint
    roles[s_joint] = JointRole(s_joint, "input", "s", "", sign)
    out_coords = tuple(OUT + c for c in LINK_COORDINATES[FourBar.kind])
    for j, role in _roles(FourBar.kind, fb, out_coords, plane.n, model).items():
        roles.setdefault(j, role)
    points, cuts = _named_points(POINTS[CylinderCrank.kind], cc)
    more, more_cuts = _named_points(POINTS[FourBar.kind], fb, prefix=OUT, skip_first=True)
    points.update(more)  # the four-bar's O2 is the cylinder crank's R
    cuts.update(more_cuts)
    return _finish(
        series_kind(),
        params,
        x0=x0,
        origin=r,
        ground=ground,
        points=points,
        roles=roles,
        plane=plane,
        cuts=cuts,
        input_joint=s_joint,
        ground_body=cc.path.ground,
    )
