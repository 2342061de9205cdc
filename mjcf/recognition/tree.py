"""The kinematic tree of a compiled model, and the loops its connect equalities close.

A `<connect>` joins two bodies (site form: the sites' bodies; body form: body1 and body2,
the world if absent). The loop it closes is the tree path between them: up from one body
to their common ancestor (the loop's ground, which may itself move) and down to the other.
Along that path the joints delimit the loop's rigid links; the connect itself is one more
pin (the cut). Everything here is read at qpos0 (`mj_forward` on fresh data).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import mujoco
import numpy as np

from mjcf.model.constraints import FloatArray

JOINT_TYPES = {
    int(mujoco.mjtJoint.mjJNT_FREE): "free",
    int(mujoco.mjtJoint.mjJNT_BALL): "ball",
    int(mujoco.mjtJoint.mjJNT_SLIDE): "slide",
    int(mujoco.mjtJoint.mjJNT_HINGE): "hinge",
}
JOINT_DOFS = {"free": 6, "ball": 3, "slide": 1, "hinge": 1}


def name_of(model: mujoco.MjModel, obj: mujoco.mjtObj, i: int) -> str:
    """The object's name, or `#i` for an unnamed one."""
    return mujoco.mj_id2name(model, obj, i) or f"#{i}"


def ancestors(model: mujoco.MjModel, body: int) -> list[int]:
    """`body`, its parent, ..., the world (0)."""
    out = [body]
    while out[-1] != 0:
        out.append(int(model.body_parentid[out[-1]]))
    return out


def common_ancestor(model: mujoco.MjModel, a: int, b: int) -> int:
    """The deepest body that is an ancestor of both (a body is its own ancestor)."""
    up = set(ancestors(model, a))
    return next(x for x in ancestors(model, b) if x in up)


def path_down(model: mujoco.MjModel, top: int, body: int) -> list[int]:
    """The bodies below `top` down to `body`, top first (empty when body is top)."""
    chain = ancestors(model, body)
    return list(reversed(chain[: chain.index(top)]))


def body_joints(model: mujoco.MjModel, body: int) -> list[int]:
    """The joints of `body` (those between it and its parent)."""
    adr, num = int(model.body_jntadr[body]), int(model.body_jntnum[body])
    return list(range(adr, adr + num)) if adr >= 0 else []


def path_joints(model: mujoco.MjModel, a: int, b: int) -> list[int]:
    """Every joint on the tree path between bodies a and b."""
    top = common_ancestor(model, a, b)
    return [
        j
        for side in (a, b)
        for body in path_down(model, top, side)
        for j in body_joints(model, body)
    ]


def equality_bodies(model: mujoco.MjModel, eq: int) -> tuple[int, int]:
    """The two bodies an equality joins (its sites' bodies for the site form)."""
    a, b = int(model.eq_obj1id[eq]), int(model.eq_obj2id[eq])
    if int(model.eq_objtype[eq]) == int(mujoco.mjtObj.mjOBJ_SITE):
        return int(model.site_bodyid[a]), int(model.site_bodyid[b])
    return a, max(b, 0)


@dataclass(frozen=True)
class Pin:
    """One joint of a loop in cycle order, or its cut (the connect, joint = -1)."""

    joint: int  # joint id, -1 for the cut
    type: str  # "hinge", "slide", "ball", "free", or "cut"
    before: FloatArray  # the pin's point on the link before it in the cycle, world [m]
    after: FloatArray  # ... on the link after it (the same point for a joint)
    axis: FloatArray  # world unit axis (hinge, slide); zeros for the cut
    forward: bool = True  # the joint's child lies after it in the cycle (its parent before)


@dataclass(frozen=True)
class LoopPath:
    """The loop a connect closes: pins[0..k-1] in cycle order starting from the ground;
    links[i] (a set of body ids) lies between pins[i] and pins[i+1]; the ground link
    (the common ancestor and the bodies welded rigidly to it on the path) closes the cycle
    between pins[k-1] and pins[0]."""

    equality: int
    ground: int  # the common ancestor's body id
    pins: tuple[Pin, ...]
    links: tuple[frozenset[int], ...]
    ground_link: frozenset[int]
    gap: float  # distance between the connect's two points at qpos0 [m]
    multi_joint_bodies: tuple[int, ...]  # bodies on the path carrying more than one joint

    def link_of(self, body: int) -> int:
        """Index of the link holding `body` into links, -1 for the ground link (ValueError
        for a body off the loop)."""
        if body in self.ground_link:
            return -1
        for i, link in enumerate(self.links):
            if body in link:
                return i
        raise ValueError(f"body {body} is not on loop {self.equality}")

    def joints(self) -> list[int]:
        return [p.joint for p in self.pins if p.joint >= 0]


def connect_points(
    model: mujoco.MjModel, data: mujoco.MjData, eq: int
) -> tuple[FloatArray, FloatArray]:
    """World points of a connect's two sides at the pose in `data`: its two sites, or (body
    form) the anchor on body1 and MuJoCo's own matching point on body2 (eq_data[3:6], in
    body2's frame, computed by the compiler at qpos0)."""
    a, b = int(model.eq_obj1id[eq]), int(model.eq_obj2id[eq])
    if int(model.eq_objtype[eq]) == int(mujoco.mjtObj.mjOBJ_SITE):
        return np.array(data.site_xpos[a]), np.array(data.site_xpos[b])
    b = max(b, 0)
    d = model.eq_data[eq]
    p1 = data.xpos[a] + data.xmat[a].reshape(3, 3) @ d[0:3]
    p2 = data.xpos[b] + data.xmat[b].reshape(3, 3) @ d[3:6]
    return np.asarray(p1, dtype=np.float64), np.asarray(p2, dtype=np.float64)


def loop_path(model: mujoco.MjModel, data: mujoco.MjData, eq: int) -> LoopPath:
    """The loop closed by connect `eq` (module docstring), at the pose in `data`."""
    b1, b2 = equality_bodies(model, eq)
    top = common_ancestor(model, b1, b2)
    p1, p2 = connect_points(model, data, eq)
    pins: list[Pin] = []
    links: list[frozenset[int]] = []
    ground = {top}
    multi: list[int] = []

    def pin(j: int, forward: bool) -> Pin:
        point = np.array(data.xanchor[j])
        jtype = JOINT_TYPES[int(model.jnt_type[j])]
        return Pin(j, jtype, point, point, np.array(data.xaxis[j]), forward)

    current: set[int] = ground  # side 1, from the ground down to body1
    for body in path_down(model, top, b1):
        js = body_joints(model, body)
        if len(js) > 1:
            multi.append(body)
        if not js:
            current.add(body)
            continue
        if current is not ground:
            links.append(frozenset(current))
        pins.extend(pin(j, True) for j in js)
        current = {body}
    if current is not ground:
        links.append(frozenset(current))
    pins.append(Pin(-1, "cut", p1, p2, np.zeros(3)))
    current = set()  # side 2, from body2 up to the ground
    for body in reversed(path_down(model, top, b2)):
        current.add(body)
        js = body_joints(model, body)
        if len(js) > 1:
            multi.append(body)
        if js:
            links.append(frozenset(current))
            pins.extend(pin(j, False) for j in reversed(js))
            current = set()
    ground |= current  # (body1 or body2 the ground itself: the cut is next to the ground)
    return LoopPath(
        equality=eq,
        ground=top,
        pins=tuple(pins),
        links=tuple(links),
        ground_link=frozenset(ground),
        gap=float(np.linalg.norm(p1 - p2)),
        multi_joint_bodies=tuple(multi),
    )


@dataclass(frozen=True)
class Cycle:
    """A loop's pins in cycle order from the ground, normalised for its kind."""

    pins: tuple[Pin, ...]
    links: tuple[frozenset[int], ...]
    path: LoopPath

    def reversed(self) -> Cycle:
        pins = tuple(
            replace(p, before=p.after, after=p.before, forward=not p.forward)
            for p in reversed(self.pins)
        )
        return Cycle(pins, tuple(reversed(self.links)), self.path)

    def link_of(self, body: int) -> int:
        if body in self.path.ground_link:
            return -1
        return next(i for i, link in enumerate(self.links) if body in link)

    def sides(self, i: int) -> tuple[int, int]:
        """(parent link, child link) of joint pin i: indices into links, -1 the ground."""
        before, after = i - 1, i if i < len(self.links) else -1
        return (before, after) if self.pins[i].forward else (after, before)
