"""The suite's metadata: what a model claims to be, stored in the model itself.

A model carries it in `<custom>` fields (written and read by `mjcf.model.custom_fields`), so it
survives compile and save, and a harness reading the file alone knows which chain and
parameters the model stands for and which joint plays which role.

Coordinate convention: for every mapped joint,

    analytic value = sign * qpos + offset,   analytic value = pose[coordinate] - pose[relative_to]

where `pose` is the analytic chain's `pose(x, branch=...)` and `relative_to` is empty for
a joint measured from the ground (a hinge on the world or a slide in a grounded body).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class JointMap:
    """How one MuJoCo joint's qpos maps onto the analytic chain's coordinates."""

    joint: str  # MuJoCo joint name
    role: str  # what it is in the mechanism, e.g. "input", "crank", "cylinder_pivot"
    coordinate: str  # analytic coordinate, a key of chain.pose(), e.g. "theta2"
    relative_to: str  # "" for a grounded joint, else the coordinate it is measured from
    offset: float  # analytic value - sign * qpos [rad or m]
    sign: int = 1  # analytic value = sign * qpos + offset

    def analytic(self, qpos: Any) -> Any:
        """The analytic value of the joint at `qpos` (scalar or array)."""
        return self.sign * qpos + self.offset

    def qpos_of(self, value: Any) -> Any:
        """The qpos at which the joint has the analytic value `value`."""
        return self.sign * (value - self.offset)


@dataclass(frozen=True)
class Loop:
    """One loop of the chain, cut open at an analytic point and closed by a
    `<equality><connect>`: the two sites are the two sides of the cut. For a site-form
    connect they are its site1 and site2; for a body-form connect (body1, body2, anchor)
    they are sites on body1 and body2 at the connect point (`mjcf.recognition.recognise` adds
    them)."""

    equality: str  # name of the connect equality
    point: str  # the analytic point (a key of chain.points()) where the loop is cut
    site1: str  # site on one side of the cut (the side metadata.sites names for `point`)
    site2: str  # site on the other side


@dataclass(frozen=True)
class ModelMetadata:
    """Everything the harness needs to know about a model without reading its bodies."""

    kind: str  # chain kind, e.g. "cylinder-crank"; see mjcf.kinds
    parameters: dict[str, float]  # the analytic chain's parameters by name, SI units
    units: dict[str, str]  # unit of each parameter: "m" or "rad"
    branch: Any  # the branch argument of the analytic chain: +1/-1, or a pair in series
    joints: tuple[JointMap, ...]  # every joint of the mechanism
    input_joint: str  # the driven joint (its coordinate is chain.input_name)
    output_joints: tuple[str, ...]  # joints whose rates are compared, primary output first
    sites: dict[str, str]  # analytic point name (a key of chain.points()) -> site name
    actuator: str  # the actuator driving input_joint
    stroke: tuple[float, float]  # the actuator's input limits, analytic units [m or rad]
    initial_input: float  # input value of the initial pose (qpos0) [m or rad]
    loops: tuple[Loop, ...] = ()  # the equalities that close the chain, one per loop

    def joint(self, name: str) -> JointMap:
        """The map of joint `name` (KeyError if the metadata has none)."""
        for j in self.joints:
            if j.joint == name:
                return j
        raise KeyError(name)

    def joint_for(self, coordinate: str) -> JointMap:
        """The map of the joint whose analytic coordinate is `coordinate` (KeyError if none)."""
        for j in self.joints:
            if j.coordinate == coordinate:
                return j
        raise KeyError(coordinate)
