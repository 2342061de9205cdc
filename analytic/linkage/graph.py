"""A planar linkage as a graph: links (ground included) joined by revolute and prismatic joints.

The linkage is described at one known pose: every revolute joint by its centre there, every
prismatic joint by a point of its line of sliding and the sliding direction there. Each
link's geometry follows from the joints it carries, so any such description closes its
loops at the known pose by construction. Every link's frame is taken to coincide with the
plane frame at the known pose; a joint's coordinate is

- revolute: the angle of its second link relative to its first [rad], equal to `value` at
  the known pose (give the relative angle the closed form would have, e.g. a ground
  pivot's crank angle);
- prismatic: the displacement of its second link relative to its first along `direction`
  (fixed in the first link) [m], equal to `value` at the known pose.

An independent set of loops is a cycle basis of the graph: a spanning tree of the links
from the ground, and one loop per joint not in the tree (L = J - N + 1 loops).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, replace
from functools import cached_property
from typing import NamedTuple

import numpy as np

from analytic.errors import ParameterError


@dataclass(frozen=True)
class Revolute:
    """A hinge joining `links[0]` and `links[1]` at the point `at` [m] of the known pose."""

    name: str
    links: tuple[str, str]
    at: tuple[float, float]
    value: float = 0.0  # angle of links[1] relative to links[0] at the known pose [rad]

    def __post_init__(self) -> None:
        _check_joint(self.name, self.links, self.at)


@dataclass(frozen=True)
class Prismatic:
    """A slide joining `links[0]` and `links[1]`: `at` [m] is a point of the line of sliding
    at the known pose, `direction` the sliding direction (fixed in links[0]), normalised."""

    name: str
    links: tuple[str, str]
    at: tuple[float, float]
    direction: tuple[float, float]
    value: float = 0.0  # displacement of links[1] relative to links[0] at the known pose [m]

    def __post_init__(self) -> None:
        _check_joint(self.name, self.links, self.at)
        d = np.asarray(self.direction, dtype=np.float64)
        norm = float(np.hypot(*d)) if d.shape == (2,) and np.all(np.isfinite(d)) else 0.0
        if norm == 0.0:
            raise ParameterError(
                f"prismatic joint {self.name!r}: direction must be a finite nonzero 2-vector, "
                f"got {self.direction!r}"
            )
        object.__setattr__(self, "direction", (float(d[0] / norm), float(d[1] / norm)))


Joint = Revolute | Prismatic


def _check_joint(name: str, links: tuple[str, str], at: tuple[float, float]) -> None:
    if not (isinstance(name, str) and name):
        raise ParameterError(f"a joint needs a non-empty name, got {name!r}")
    if len(links) != 2 or links[0] == links[1]:
        raise ParameterError(f"joint {name!r} must join two different links, got links={links!r}")
    p = np.asarray(at, dtype=np.float64)
    if p.shape != (2,) or not np.all(np.isfinite(p)):
        raise ParameterError(f"joint {name!r}: 'at' must be a finite point (x, y) [m], got {at!r}")


class Loop(NamedTuple):
    """One independent loop: links[m] is joined to links[m+1 mod k] by joints[m]; sense[m]
    is +1 when that joint's links are (links[m], links[m+1]) in that order, -1 otherwise."""

    links: tuple[str, ...]
    joints: tuple[int, ...]  # indices into LinkageGraph.joints
    sense: tuple[int, ...]


class TreeEdge(NamedTuple):
    """How a link hangs from the ground in the spanning tree: its parent and the joint."""

    parent: str
    joint: int
    sense: int  # +1 when the joint's links are (parent, child)


@dataclass(frozen=True)
class LinkageGraph:
    """Links and joints of a planar linkage; `ground` is the fixed link."""

    joints: tuple[Joint, ...]
    ground: str = "ground"

    def __post_init__(self) -> None:
        object.__setattr__(self, "joints", tuple(self.joints))
        names = [j.name for j in self.joints]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ParameterError(f"joint names must be unique; repeated: {', '.join(dup)}")
        if self.ground not in self.links:
            raise ParameterError(
                f"ground link {self.ground!r} carries no joint; links: {', '.join(self.links)}"
            )
        unreached = [n for n in self.links if n not in self.tree and n != self.ground]
        if unreached:
            raise ParameterError(
                f"links not connected to the ground {self.ground!r}: {', '.join(unreached)}; "
                f"join them to the rest of the linkage"
            )
        if not self.loops:
            raise ParameterError(
                "the linkage has no closed loop (an open chain); this module solves closed chains"
            )

    @cached_property
    def links(self) -> tuple[str, ...]:
        """Every link, in order of first appearance in the joints."""
        seen: dict[str, None] = {}
        for j in self.joints:
            seen.update(dict.fromkeys(j.links))
        return tuple(seen)

    def joint_names(self) -> tuple[str, ...]:
        return tuple(j.name for j in self.joints)

    def index(self, name: str) -> int:
        """Index of the joint called `name`; ParameterError naming the joints otherwise."""
        for i, j in enumerate(self.joints):
            if j.name == name:
                return i
        raise ParameterError(f"joint {name!r} not found; joints: {', '.join(self.joint_names())}")

    @cached_property
    def tree(self) -> dict[str, TreeEdge]:
        """Breadth-first spanning tree from the ground: each other link's TreeEdge."""
        adjacent: dict[str, list[tuple[int, str, int]]] = {n: [] for n in self.links}
        for i, j in enumerate(self.joints):
            a, b = j.links
            adjacent[a].append((i, b, 1))
            adjacent[b].append((i, a, -1))
        tree: dict[str, TreeEdge] = {}
        queue = deque([self.ground])
        while queue:
            link = queue.popleft()
            for i, other, sense in adjacent[link]:
                if other != self.ground and other not in tree:
                    tree[other] = TreeEdge(link, i, sense)
                    queue.append(other)
        return tree

    def _ancestors(self, link: str) -> list[str]:
        """[link, its parent, ..., ground] along the spanning tree."""
        tree, out = self.tree, [link]
        while out[-1] != self.ground:
            out.append(tree[out[-1]].parent)
        return out

    @cached_property
    def loops(self) -> tuple[Loop, ...]:
        """A cycle basis: for each joint c = (a, b) outside the tree, the loop that crosses
        c from a to b and returns to a through the tree (via the links' common ancestor)."""
        in_tree = {e.joint for e in self.tree.values()}
        loops = []
        for c, joint in enumerate(self.joints):
            if c in in_tree:
                continue
            a, b = joint.links
            up_a, up_b = self._ancestors(a), self._ancestors(b)
            common = next(n for n in up_b if n in up_a)
            ia, ib = up_a.index(common), up_b.index(common)
            links = [a, *up_b[:ib]]
            if ia > 0:  # down from the common ancestor to a's parent
                links += [common, *up_a[1:ia][::-1]]
            loops.append(self._loop(links, c))
        return tuple(loops)

    def _loop(self, links: list[str], chord: int) -> Loop:
        """The Loop through `links` (links[0] -> links[1] by the chord, then by tree edges)."""
        tree, joints, sense = self.tree, [chord], [1]
        for m in range(1, len(links)):
            here, nxt = links[m], links[(m + 1) % len(links)]
            if nxt != self.ground and nxt in tree and tree[nxt].parent == here:
                edge = tree[nxt]
                joints.append(edge.joint)
                sense.append(edge.sense)
            else:  # going up the tree: `here` hangs from `nxt`
                edge = tree[here]
                joints.append(edge.joint)
                sense.append(-edge.sense)
        return Loop(tuple(links), tuple(joints), tuple(sense))

    def held(self, names: tuple[str, ...]) -> LinkageGraph:
        """The linkage with the joints `names` held at their known-pose values: each such
        joint removed and its two links merged into one rigid link (every link's frame is
        the plane frame at the known pose, so the merged link carries both links' joints
        unchanged). ParameterError when holding one leaves a joint joining a link to itself
        (the held joints close a loop of their own)."""
        rename: dict[str, str] = {}

        def root(link: str) -> str:
            while link in rename:
                link = rename[link]
            return link

        for name in names:
            a, b = (root(x) for x in self.joints[self.index(name)].links)
            if a == b:
                raise ParameterError(f"holding {', '.join(names)} locks a loop of the linkage")
            keep, gone = (b, a) if a != self.ground and b == self.ground else (a, b)
            rename[gone] = keep
        joints = []
        for j in self.joints:
            if j.name in names:
                continue
            links = (root(j.links[0]), root(j.links[1]))
            if links[0] == links[1]:
                raise ParameterError(
                    f"holding {', '.join(names)} leaves joint {j.name!r} joining link "
                    f"{links[0]!r} to itself"
                )
            joints.append(replace(j, links=links))
        return LinkageGraph(tuple(joints), ground=self.ground)

    def gruebler_mobility(self) -> int:
        """Gruebler/Kutzbach count 3 (N - 1) - 2 J for 1-dof joints; the rank of the
        constraint Jacobian (`PlanarLinkage.mobility`) corrects it for special geometry."""
        return 3 * (len(self.links) - 1) - 2 * len(self.joints)
