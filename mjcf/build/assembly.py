"""A spec under construction: the bodies of a chain's model placed at the analytic initial
pose, with the helpers the topologies (`mjcf.build.topologies`) add bodies, joints, sites, geoms
and loop closures through, and the colours and density the models are drawn and weighed
with.
"""

from __future__ import annotations

import math
from typing import Any

import mujoco
import numpy as np

from analytic.chain import Chain
from mjcf.metadata import JointMap, Loop

# Geoms that carry mass but are not drawn (MuJoCo's viewer shows groups 0-2 by default).
BALLAST_GROUP = 3
DENSITY = 7850.0  # steel [kg/m^3]: link masses from their capsules

# Below this characteristic length [m] the links are made denser as 1 / size^5, so that
# their rotational inertia (~ density size^5) stays that of a chain of this size: MuJoCo
# refuses a moving body whose mass or inertia is below mjMINVAL = 1e-15 (a steel cylinder
# crank of 1 mm has links of ~3e-17 kg m^2). Mass scales every force the chain feels
# (gravity, the servo's gains from the effective inertia, the closures' direct-form
# solref is an acceleration), so the motion does not depend on it.
DENSE_BELOW = 0.1


def density(scale: float) -> float:
    """The links' density [kg/m^3] for a chain of characteristic length `scale` [m]."""
    return DENSITY * max(1.0, (DENSE_BELOW / scale) ** 5)


# Colours, in values exact in float32 so the XML stays readable.
COLOURS: dict[str, tuple[float, float, float, float]] = {
    "ground": (0.4375, 0.4375, 0.5, 1.0),
    "crank": (0.875, 0.5, 0.125, 1.0),
    "cylinder": (0.25, 0.375, 0.75, 1.0),
    "rod": (0.75, 0.75, 0.8125, 1.0),
    "link": (0.875, 0.75, 0.25, 1.0),
    "output": (0.25, 0.625, 0.25, 1.0),
    "pin": (0.125, 0.125, 0.125, 1.0),
}


def _plane(p: np.ndarray) -> np.ndarray:
    """Chain plane point (x, y) -> world point (x, 0, y)."""
    return np.array([p[0], 0.0, p[1]], dtype=np.float64)


class Assembly:
    """A spec under construction: bodies placed at the analytic initial pose, frames parallel
    to the world, so a body's local coordinates are world coordinates minus its origin."""

    def __init__(
        self, spec: mujoco.MjSpec, chain: Chain[Any], branch: Any, x0: float, scale: float
    ) -> None:
        self.spec = spec
        self.pose = {k: float(v) for k, v in chain.pose(x0, branch=branch).items()}
        self.points = {k: _plane(np.asarray(v)) for k, v in chain.points(x0, branch=branch).items()}
        self.scale = scale  # characteristic length [m]: link radii, site sizes, camera
        self.radius = 0.025 * scale
        self.bodies: dict[str, mujoco.MjsBody] = {"world": spec.worldbody}
        self.origins: dict[str, np.ndarray] = {"world": np.zeros(3)}
        self.joints: list[JointMap] = []
        self.sites: dict[str, str] = {}
        self.loops: list[Loop] = []
        self.comments: dict[tuple[str, str], str] = {}

    def cls(self, name: str) -> mujoco.MjsDefault:
        return self.spec.find_default(name)

    def p(self, point: str) -> np.ndarray:
        return self.points[point]

    def local(self, body: str, world: np.ndarray) -> list[float]:
        return [float(v) for v in world - self.origins[body]]

    def body(self, name: str, parent: str, at: str) -> str:
        """A body named `name`, child of `parent`, with its origin at point `at`."""
        origin = self.p(at)
        self.bodies[name] = self.bodies[parent].add_body(name=name, pos=self.local(parent, origin))
        self.origins[name] = origin
        return name

    def hinge(
        self, body: str, name: str, *, role: str, coordinate: str, rel: str = "", at: str = ""
    ) -> None:
        """A hinge at point `at` (default: the body's origin); qpos0 = the analytic value
        (pose[coordinate] - pose[rel]), so the offset is 0."""
        ref = self.pose[coordinate] - (self.pose[rel] if rel else 0.0)
        pos = self.local(body, self.p(at)) if at else [0.0, 0.0, 0.0]
        self.bodies[body].add_joint(default=self.cls("hinge"), name=name, ref=ref, pos=pos)
        self.joints.append(JointMap(name, role, coordinate, rel, 0.0))

    def slide(self, body: str, name: str, *, role: str, coordinate: str, axis: np.ndarray) -> None:
        """A slide along `axis` (world, unit) with qpos0 = pose[coordinate]."""
        self.bodies[body].add_joint(
            default=self.cls("slide"),
            name=name,
            type=mujoco.mjtJoint.mjJNT_SLIDE,
            axis=[float(v) for v in axis],
            ref=self.pose[coordinate],
        )
        self.joints.append(JointMap(name, role, coordinate, "", 0.0))

    def site(self, body: str, name: str, point: str, *, points: tuple[str, ...] = ()) -> str:
        """A site at analytic point `point`; recorded in metadata.sites for `point` (and the
        aliases `points`) unless one is recorded already (the other side of a cut)."""
        self.bodies[body].add_site(
            default=self.cls("pin"), name=name, pos=self.local(body, self.p(point))
        )
        for key in (point, *points):
            self.sites.setdefault(key, name)
        return name

    def capsule(
        self, body: str, name: str, a: np.ndarray, b: np.ndarray, cls: str, radius: float = 1.0
    ) -> mujoco.MjsGeom:
        """A capsule from world point a to b (radius in units of self.radius); its mass
        follows from the steel density."""
        geom: mujoco.MjsGeom = self.bodies[body].add_geom(
            default=self.cls(cls),
            name=name,
            type=mujoco.mjtGeom.mjGEOM_CAPSULE,
            fromto=[*self.local(body, a), *self.local(body, b)],
            size=[radius * self.radius, 0.0, 0.0],
        )
        return geom

    def shape_only(self, geom: mujoco.MjsGeom) -> None:
        """Make a geom drawn but massless: its body's mass comes from a ballast geom."""
        geom.density = 0.0
        geom.mass = 0.0

    def ballast(self, geom: mujoco.MjsGeom) -> None:
        """Make a geom mass only: in group BALLAST_GROUP, transparent (not drawn by MuJoCo's
        default visualisation nor by the suite's recordings)."""
        geom.group = BALLAST_GROUP
        geom.rgba = [0.0, 0.0, 0.0, 0.0]

    def connect(self, name: str, point: str, site1: str, site2: str, why: str) -> None:
        """Close a loop: pull site1 and site2 (the two sides of the cut at `point`) together."""
        self.spec.add_equality(
            default=self.cls("loop"),
            name=name,
            type=mujoco.mjtEq.mjEQ_CONNECT,
            objtype=mujoco.mjtObj.mjOBJ_SITE,
            name1=site1,
            name2=site2,
        )
        self.loops.append(Loop(name, point, site1, site2))
        self.comments[("connect", name)] = why


def unit(angle: float) -> np.ndarray:
    """World unit vector of a plane angle [rad]."""
    return np.array([math.cos(angle), 0.0, math.sin(angle)])
