"""What one simulated scenario leaves behind for the outputs: paired samples, as arrays.

Produced by the comparison (`sim_validate.harness.compare`), consumed by the rerun recorder and
the PNG plotter. Pure data: numpy arrays, names and units, nothing of MuJoCo.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


@dataclass(frozen=True)
class RateTrace:
    """One output coordinate's simulated and predicted rate over a run."""

    coordinate: str  # analytic coordinate name, e.g. "theta2" or "out.theta4"
    joint: str  # the MuJoCo joint it is read from
    unit: str  # unit of the rate, e.g. "rad/s"
    simulated: FloatArray  # shape (n,): rate read from the simulation
    predicted: FloatArray  # shape (n,): J(x) * xdot with the simulated x and xdot
    error: FloatArray  # shape (n,): (simulated - predicted) / max |simulated| (dimensionless)


@dataclass(frozen=True)
class Shape:
    """One geom of the model as drawn in the plane, over the drawing frames."""

    name: str  # the geom's name (or "BODY#k" when it has none)
    kind: str  # "capsule" (a thick segment: outline = its two ends) or "outline" (a
    #            closed polygon: a box's edges in the plane, the first corner repeated)
    colour: tuple[int, int, int, int]  # RGBA 0-255, the geom's own rgba
    radius: float  # [m]: a capsule's radius; 0 for an outline
    outline: FloatArray  # shape (m, k, 2) [m]: the points per drawing frame


@dataclass(frozen=True)
class Trace:
    """A scenario's paired samples (sample k pairs a velocity with the configuration it is
    tangent to; see `sim_validate.harness.compare`) and a subsampled drawing of the mechanism."""

    name: str  # model name, e.g. "cylinder-crank"
    scenario: str  # scenario name, e.g. "stroke" or "dead-centre"
    time: FloatArray  # shape (n,) [s]: time of each paired sample
    input_name: str  # e.g. "s"
    input_unit: str  # e.g. "m"
    x: FloatArray  # shape (n,): input coordinate at the paired configuration
    xdot: FloatArray  # shape (n,): simulated input rate [input_unit/s]
    rates: tuple[RateTrace, ...]  # the compared outputs, primary output first
    residual: FloatArray  # shape (n,) [m]: largest loop-closure residual of the equalities
    excluded: BoolArray  # shape (n,): samples in a singular neighbourhood, not judged
    frame_time: FloatArray  # shape (m,) [s]: times of the mechanism drawing, m <= n
    points: dict[str, FloatArray]  # point name -> shape (m, 2) [m], positions in the plane
    links: tuple[tuple[str, ...], ...]  # polylines through point names, one per link
    # Added after the first release; defaults keep older producers working.
    settling: BoolArray | None = None  # shape (n,): start-up samples, drawn but not judged
    link_colours: tuple[tuple[int, int, int], ...] = ()  # RGB 0-255 per link (geom colours)
    shapes: tuple[Shape, ...] = ()  # the model's geoms, drawn under the links
    pins: dict[str, str] = field(default_factory=dict)  # label -> point: one per pin


def true_runs(mask: BoolArray) -> list[tuple[int, int]]:
    """(start, stop) index pairs, stop exclusive, of the runs of consecutive True in `mask`."""
    m = np.concatenate([[False], np.asarray(mask, dtype=bool), [False]])
    edges = np.flatnonzero(np.diff(m.astype(np.int8)))
    return [(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2], strict=True)]
