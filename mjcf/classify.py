"""Which analytic chain a loop (or two loops sharing a link) is, by topology alone, and its
parameters measured in the chain's plane.

A loop's pins in cycle order from the ground (`mjcf.tree.LoopPath`), the cut counted as a
pin, give its kind: four hinges a four-bar (input: the actuated grounded hinge); three
hinges and a slide between two of them a cylinder crank (3R1P type II); a slide on the
ground and three hinges a slider-crank (3R1P type I); a cylinder crank and a four-bar
sharing the cylinder crank's output link and its ground pivot a series (the excavator's
bucket linkage). Anything else is refused with what was found: a kind is never guessed.

Plane: normal to the hinge axes (the direction most of them point along), in-plane
coordinates (e1, e2) from `mjcf.measure.plane_basis`, so a hinge turning its child
counter-clockwise about the normal has sign +1. Link angles are the chain's coordinates:
a hinge between parent link a and child link b measures angle(b) - angle(a), which is
`pose[coordinate] - pose[relative_to]` with the links' coordinates below.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from analytic.chain import Chain
from analytic.errors import SimValidateError
from analytic.kinds import make_chain
from analytic.series import PREFIX as OUT, branches
from mjcf.constraints import FloatArray
from mjcf.measure import plane_basis
from mjcf.tree import LoopPath, Pin

# Hand-written models carry 4-6 digits: an axis off the plane normal by up to ~1e-6 (sine)
# is taken as parallel; beyond this the chain is spatial and refused.
AXIS_TOL = 1e-6
# A guide link whose four-bar pin lies off the line from its pivot to its cylinder pin by
# more than this angle [rad] is bent, which the series chain cannot represent.
BEND_TOL = 1e-6

# The measured points of a recognised chain lie on its branch's analytic points to
# round-off, or (site form, hand-written digits) to the loop's gap, ~1e-6 of its size; a
# wrong branch or a chain the analytic form cannot hold is off by a link length.
POINT_TOL = 1e-4  # relative to the chain's largest length

# Coordinates of the links of each normalised cycle: links[i] between pins[i] and [i+1].
LINK_COORDINATES = {
    "cylinder-crank": ("theta2", "theta4", "theta4"),  # [R, Q, S, P]: crank, piston, barrel
    "four-bar": ("theta2", "theta3", "theta4"),  # [O2, A, B, O4]: crank, coupler, rocker
    "slider-crank": ("theta2", "theta3", ""),  # [O, A, B, S]: crank, rod, slider (no turn)
}
POINTS = {
    "cylinder-crank": ("R", "Q", "", "P"),
    "four-bar": ("O2", "A", "B", "O4"),
    "slider-crank": ("O", "A", "B", ""),
}
ROLES = {
    "s": "input",
    "x": "input",
    "theta3": "coupler",
    "out.theta3": "coupler",
    "out.theta4": "output",
}
ROLE_BY_KIND = {  # coordinates whose role depends on the kind
    ("four-bar", "theta2"): "input",
    ("four-bar", "theta4"): "output",
    ("cylinder-crank", "theta4"): "cylinder_pivot",
}


@dataclass(frozen=True)
class Cycle:
    """A loop's pins in cycle order from the ground, normalised for its kind."""

    pins: tuple[Pin, ...]
    links: tuple[frozenset[int], ...]
    path: LoopPath

    def reversed(self) -> Cycle:
        pins = tuple(replace(p, before=p.after, after=p.before) for p in reversed(self.pins))
        return Cycle(pins, tuple(reversed(self.links)), self.path)

    def link_of(self, body: int) -> int:
        if body in self.path.ground_link:
            return -1
        return next(i for i, link in enumerate(self.links) if body in link)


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


def describe_loop(path: LoopPath, joint_name: Any, body_name: Any) -> str:
    """The loop in words: its ground and its pins in cycle order."""
    words = []
    for p in path.pins:
        if p.joint < 0:
            words.append("the connect")
        else:
            words.append(f"{p.type} {joint_name(p.joint)!r}")
    return f"on {body_name(path.ground)!r}: " + " - ".join(words)


def _normal(pins: list[Pin]) -> FloatArray | str:
    hinges = [p.axis for p in pins if p.type == "hinge"]
    if not hinges:
        return "no hinge"
    n0 = hinges[0] / np.linalg.norm(hinges[0])
    votes = sum(1 if float(a @ n0) > 0 else -1 for a in hinges)
    n = n0 if votes >= 0 else -n0
    for a in hinges:
        if float(np.linalg.norm(np.cross(a, n))) > AXIS_TOL:
            return "hinge axes that are not parallel (a spatial chain)"
    for p in pins:
        if p.type == "slide" and abs(float(p.axis @ n)) > AXIS_TOL:
            return "a slide axis off the plane of the hinges"
    return np.asarray(n, dtype=np.float64)


class _Plane:
    def __init__(self, n: FloatArray) -> None:
        self.n = n
        self.e1, self.e2 = plane_basis(n)

    def p(self, v: FloatArray) -> FloatArray:
        return np.array([v @ self.e1, v @ self.e2], dtype=np.float64)

    def world(self, v: FloatArray) -> FloatArray:
        return np.asarray(v[0] * self.e1 + v[1] * self.e2, dtype=np.float64)


def _angle(v: FloatArray) -> float:
    return math.atan2(float(v[1]), float(v[0]))


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def _shape(path: LoopPath, actuated: set[int], *, series: bool) -> tuple[str, Cycle] | str:
    """The kind of one loop and its cycle normalised for that kind, or why not. In a
    `series` a four-bar's crank is the pivot it shares, oriented by the caller."""
    types = [p.type for p in path.pins]
    bad = [t for t in types if t not in ("hinge", "slide", "cut")]
    if bad:
        return f"a {bad[0]} joint on the loop (only hinges and slides make a planar chain)"
    if path.multi_joint_bodies:
        return "a body carrying more than one joint of the loop"
    if len(types) != 4:
        return f"{len(types)} pins and slides (the cut included); the chains known have 4"
    cycle = Cycle(path.pins, path.links, path)
    slides = [i for i, t in enumerate(types) if t == "slide"]
    if not slides and series:
        return "four-bar", cycle
    if not slides:
        grounded = [p.joint for p in (path.pins[0], path.pins[3]) if p.joint in actuated]
        if len(grounded) != 1:
            return (
                "four hinges, but not exactly one actuated hinge on the ground to tell the "
                "crank (the input) from the rocker"
            )
        return "four-bar", cycle if path.pins[0].joint in actuated else cycle.reversed()
    if len(slides) > 1:
        return f"{len(slides)} slides on one loop"
    if slides[0] in (1, 2):  # between two hinges, neither on the ground
        return "cylinder-crank", cycle if slides[0] == 2 else cycle.reversed()
    return "slider-crank", cycle if slides[0] == 3 else cycle.reversed()


def _roles(kind: str, cycle: Cycle, coords: tuple[str, ...], n: FloatArray, model: Any) -> dict[int, JointRole]:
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


def _branch(chain: Chain[Any], x: float, measured: dict[str, FloatArray]) -> tuple[Any, float]:
    best: tuple[Any, float] = (None, math.inf)
    for b in branches(chain):
        try:
            pts = chain.points(x, branch=b)
        except SimValidateError:
            continue
        err = max(float(np.linalg.norm(pts[k] - v)) for k, v in measured.items() if k in pts)
        if err < best[1]:
            best = (b, err)
    return best


def classify(paths: list[LoopPath], actuated: set[int], model: Any) -> Classified | str:
    """The chain formed by `paths` (one loop, or two sharing a link), or why it is none.
    `actuated`: the joints an actuator drives (to find a four-bar's crank)."""
    pins = [p for path in paths for p in path.pins]
    n = _normal(pins)
    if isinstance(n, str):
        return n
    shapes = []
    for path in paths:
        shape = _shape(path, actuated, series=len(paths) > 1)
        if isinstance(shape, str):
            return shape
        shapes.append(shape)
    if len(paths) > 2:
        return f"{len(paths)} loops sharing joints; the series known is two loops"
    # Seen from the side the hinges point to first; a chain whose analytic description
    # exists only mirrored (a four-bar crank below its ground line, which FourBar's one
    # input interval does not cover) is seen from the other side.
    tried: list[Classified | str] = []
    for normal in (n, -n):
        plane = _Plane(normal)
        found = (
            _simple(*shapes[0], plane, model) if len(paths) == 1 else _series(shapes, plane, model)
        )
        if isinstance(found, Classified):
            scale = max(abs(v) for k, v in found.parameters.items() if k != "alpha")
            if found.branch_error <= POINT_TOL * scale:
                return found
        tried.append(found)
    if isinstance(tried[0], str):
        return tried[0]
    best = min((t for t in tried if isinstance(t, Classified)), key=lambda t: t.branch_error)
    gap = max(p.gap for p in paths)
    return (
        f"a {best.kind} {best.parameters} whose points match neither branch (nearest "
        f"{best.branch_error:.3g} m off) seen from either side"
        + (f"; its loop is open by {gap:.3g} m at qpos0" if gap > POINT_TOL * 1e-3 else "")
    )


def _finish(
    kind: str,
    params: dict[str, float],
    x0: float,
    origin: FloatArray,
    ground: float,
    points: dict[str, tuple[int, FloatArray]],
    roles: dict[int, JointRole],
    plane: _Plane,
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
    branch, err = _branch(chain, x0, local)
    if branch is None:
        return f"the {kind} {params} does not assemble at its measured input {x0:.9g}"
    output = next(
        (j for j, r in sorted(roles.items()) if r.coordinate == chain.output_name), input_joint
    )
    return Classified(
        kind, chain, params, branch, err, x0, input_joint, tuple(roles[j] for j in sorted(roles)),
        points, cuts, ground_body, output, plane.n,
    )


def _pin_point(pin: Pin, side: str) -> FloatArray:
    return pin.before if side == "before" else pin.after


def _cylinder_crank_measure(cycle: Cycle, plane: _Plane, model: Any) -> tuple[Any, ...]:
    """[R, Q, S, P]: l1 = |RP|, l2 = |RQ| (Q on the crank), u the slide axis oriented
    from P's side to Q, e = (Q - P) . m (Q on the piston), m = u turned by -90 deg,
    s = (Q - P) . u. The slide's sign: + when its child is the piston (Q moves along the
    axis), - when the child is the barrel."""
    r_pin, q_pin, s_pin, p_pin = cycle.pins
    r, pp = plane.p(r_pin.after), plane.p(p_pin.before)
    q_crank, q_piston = plane.p(q_pin.before), plane.p(q_pin.after)
    u = plane.p(s_pin.axis)
    u = u / np.linalg.norm(u)
    u = -u if float((q_piston - pp) @ u) < 0 else u
    m = np.array([u[1], -u[0]])
    params = {
        "l1": float(np.linalg.norm(pp - r)),
        "l2": float(np.linalg.norm(q_crank - r)),
        "e": float((q_piston - pp) @ m),
    }
    child = cycle.link_of(int(model.jnt_bodyid[s_pin.joint]))
    along = 1 if float(plane.world(u) @ s_pin.axis) > 0 else -1
    sign = along if child == 1 else -along
    return params, float((q_piston - pp) @ u), r, _angle(pp - r), sign, q_crank


def _simple(kind: str, cycle: Cycle, plane: _Plane, model: Any) -> Classified | str:
    roles = _roles(kind, cycle, LINK_COORDINATES[kind], plane.n, model)
    names = POINTS[kind]
    points = {nm: (p.joint, p.after if i == 0 else p.before) for i, (nm, p) in enumerate(zip(names, cycle.pins)) if nm}
    cuts = {cycle.path.equality: nm for nm, p in zip(names, cycle.pins) if p.joint < 0 and nm}
    if kind == "cylinder-crank":
        params, x0, origin, ground, sign, _ = _cylinder_crank_measure(cycle, plane, model)
        s_joint = cycle.pins[2].joint
        roles[s_joint] = JointRole(s_joint, "input", "s", "", sign)
        return _finish(kind, params, x0, origin, ground, points, roles, plane, cuts, s_joint, cycle.path.ground)
    if kind == "four-bar":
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
        x0 = _wrap(_angle(a_crank - o2) - ground)
        return _finish(kind, params, x0, o2, ground, points, roles, plane, cuts, o2_pin.joint, cycle.path.ground)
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
    return _finish(kind, params, float(d @ u), o, _angle(u), points, roles, plane, cuts, s_pin.joint, cycle.path.ground)


def _series(shapes: list[tuple[str, Cycle]], plane: _Plane, model: Any) -> Classified | str:
    kinds = sorted(k for k, _ in shapes)
    if kinds != ["cylinder-crank", "four-bar"]:
        return f"two loops sharing a link, a {kinds[0]} and a {kinds[1]}; the series known is a cylinder crank driving a four-bar"
    cc = next(c for k, c in shapes if k == "cylinder-crank")
    fb = next(c for k, c in shapes if k == "four-bar")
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
    bend = abs(_wrap(_angle(a_crank - r) - _angle(q_crank - r)))
    if bend > BEND_TOL:
        return (
            f"a guide link bent by {bend:.3g} rad (its four-bar pin off the line from its pivot "
            f"to the cylinder pin); the series chain takes the guide link straight"
        )
    params.update({
        OUT + "l1": float(np.linalg.norm(o4 - r)),
        OUT + "l2": float(np.linalg.norm(a_crank - r)),
        OUT + "l3": float(np.linalg.norm(b_coupler - a_coupler)),
        OUT + "l4": float(np.linalg.norm(b_rocker - o4)),
        "alpha": _wrap(_angle(o4 - r) - ground),
    })
    roles = _roles("cylinder-crank", cc, LINK_COORDINATES["cylinder-crank"], plane.n, model)
    s_joint = cc.pins[2].joint
    roles[s_joint] = JointRole(s_joint, "input", "s", "", sign)
    out_coords = tuple(OUT + c for c in LINK_COORDINATES["four-bar"])
    for j, role in _roles("four-bar", fb, out_coords, plane.n, model).items():
        roles.setdefault(j, role)
    points = {nm: (p.joint, p.after if i == 0 else p.before) for i, (nm, p) in enumerate(zip(POINTS["cylinder-crank"], cc.pins)) if nm}
    points.update({OUT + nm: (p.joint, p.after if i == 0 else p.before) for i, (nm, p) in enumerate(zip(POINTS["four-bar"], fb.pins)) if nm and i > 0})
    cuts = {cc.path.equality: nm for nm, p in zip(POINTS["cylinder-crank"], cc.pins) if p.joint < 0 and nm}
    cuts.update({fb.path.equality: OUT + nm for nm, p in zip(POINTS["four-bar"], fb.pins) if p.joint < 0 and nm})
    return _finish("excavator", params, x0, r, ground, points, roles, plane, cuts, s_joint, cc.path.ground)
