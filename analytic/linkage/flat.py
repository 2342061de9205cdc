"""A planar linkage written as named numbers, and read back: how the suite's metadata (a
flat dict of parameters [m, rad]) carries any linkage, topology included.

Each joint contributes, under the key stem `NAME<A|B>` (NAME the joint, A and B its two
links in order, `<A|B|input>` for a driven joint and `<A|B|cut>` for a loop closure that
is no joint of the model), the parameters

- `STEM.x`, `STEM.y` [m]: its centre at the known pose (a slide: a point of its line);
- `STEM.value` [rad for a hinge, m for a slide]: its coordinate at the known pose;
- `STEM.angle` [rad], a slide only: the direction it slides along.

The link called "ground" is fixed. `chain` reads such a dict as a `LinkageChain` of
mobility one, its primary output chosen by rule (`primary_output`), so the same numbers
always give the same chain.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping

import numpy as np

from analytic.errors import ParameterError
from analytic.linkage.chain import LinkageChain
from analytic.linkage.graph import Joint, LinkageGraph, Prismatic, Revolute
from analytic.linkage.planar import PlanarLinkage

GROUND = "ground"
INPUT, CUT = "input", "cut"
_STEM = re.compile(r"^(?P<name>.+)<(?P<a>[^|<>]+)\|(?P<b>[^|<>]+)(?:\|(?P<flag>input|cut))?>$")
_FIELDS = ("x", "y", "value", "angle")


def stem(joint: Joint, flag: str = "") -> str:
    """The key stem of `joint` (module docstring); `flag`: "", INPUT or CUT."""
    a, b = joint.links
    for link in (a, b):
        if not link or any(c in link for c in "|<>"):
            raise ParameterError(f"link name {link!r} must be non-empty, without '|', '<', '>'")
    return f"{joint.name}<{a}|{b}{'|' + flag if flag else ''}>"


def to_parameters(
    graph: LinkageGraph, *, inputs: tuple[str, ...], cuts: tuple[str, ...] = ()
) -> dict[str, float]:
    """`graph` (ground "ground") as flat parameters, `inputs` and `cuts` flagged."""
    if graph.ground != GROUND:
        raise ParameterError(f"the ground link must be called {GROUND!r}, not {graph.ground!r}")
    out: dict[str, float] = {}
    for j in graph.joints:
        key = stem(j, INPUT if j.name in inputs else CUT if j.name in cuts else "")
        out[f"{key}.x"], out[f"{key}.y"] = float(j.at[0]), float(j.at[1])
        out[f"{key}.value"] = float(j.value)
        if isinstance(j, Prismatic):
            out[f"{key}.angle"] = math.atan2(j.direction[1], j.direction[0])
    return out


def _fields(parameters: Mapping[str, float]) -> dict[tuple[str, str, str, str], dict[str, float]]:
    joints: dict[tuple[str, str, str, str], dict[str, float]] = {}
    for key, value in parameters.items():
        head, _, field = key.rpartition(".")
        m = _STEM.match(head)
        if m is None or field not in _FIELDS:
            raise ParameterError(
                f"planar-linkage parameter {key!r} is not of the form 'JOINT<LINK_A|LINK_B>.x' "
                f"(fields {', '.join(_FIELDS)}; '<A|B|input>' marks an input, '<A|B|cut>' a cut)"
            )
        joints.setdefault((m["name"], m["a"], m["b"], m["flag"] or ""), {})[field] = float(value)
    return joints


def parameter_units(parameters: Mapping[str, float]) -> dict[str, str]:
    """The unit of each parameter, by name: positions [m], a slide's value [m], else [rad]."""
    units = {}
    for (name, a, b, flag), f in _fields(parameters).items():
        key = f"{name}<{a}|{b}{'|' + flag if flag else ''}>"
        slide = "angle" in f
        for field in f:
            metres = field in ("x", "y") or (slide and field == "value")
            units[f"{key}.{field}"] = "m" if metres else "rad"
    return units


def from_parameters(
    parameters: Mapping[str, float],
) -> tuple[LinkageGraph, tuple[str, ...], tuple[str, ...]]:
    """(graph, inputs, cuts) from flat parameters, joints in order of name."""
    joints: list[Joint] = []
    inputs, cuts = [], []
    for (name, a, b, flag), f in sorted(_fields(parameters).items()):
        missing = [k for k in ("x", "y", "value") if k not in f]
        if missing:
            raise ParameterError(f"planar-linkage joint {name!r} lacks {', '.join(missing)}")
        at = (f["x"], f["y"])
        if "angle" in f:
            d = (math.cos(f["angle"]), math.sin(f["angle"]))
            joints.append(Prismatic(name, (a, b), at, d, f["value"]))
        else:
            joints.append(Revolute(name, (a, b), at, f["value"]))
        if flag == INPUT:
            inputs.append(name)
        elif flag == CUT:
            cuts.append(name)
    return LinkageGraph(tuple(joints), ground=GROUND), tuple(inputs), tuple(cuts)


# A joint whose rate at the known pose is below this share of the fastest joint's does not
# move with the inputs there (a part of the linkage the held inputs lock): not an output.
STILL = 1e-9


def primary_output(linkage: PlanarLinkage, cuts: tuple[str, ...]) -> str:
    """The joint reported as the chain's output: of the joints that are neither inputs nor
    cuts and move with the inputs at the known pose, the first (by name) hinge on the
    ground, else the first hinge, else the first."""
    graph, inputs = linkage.graph, linkage.inputs
    rate = np.max(np.abs(linkage.jacobian(linkage.q0)), axis=1)
    moving = {n for n, r in zip(linkage.names, rate, strict=True) if r > STILL * rate.max()}
    free = [
        j
        for j in sorted(graph.joints, key=lambda j: j.name)
        if j.name not in (*inputs, *cuts) and j.name in moving
    ]
    if not free:
        raise ParameterError("the linkage has no joint besides its inputs and cuts to compare")
    hinges = [j for j in free if isinstance(j, Revolute)]
    grounded = [j for j in hinges if GROUND in j.links]
    return (grounded or hinges or free)[0].name


def chain(parameters: Mapping[str, float]) -> LinkageChain:
    """The mobility-one chain the flat parameters describe (module docstring)."""
    graph, inputs, cuts = from_parameters(parameters)
    linkage = PlanarLinkage(graph, inputs)
    output = primary_output(linkage, cuts)
    return LinkageChain(linkage, output, output)
