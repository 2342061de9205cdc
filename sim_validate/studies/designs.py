"""What a design of a sweep is, and how designs are drawn: pure data from a seeded RNG.

A design (`Design`: kind, parameters, branch, stroke, initial input) is drawn over the
ranges its kind's record states (`mjcf.kinds`, `mjcf.build.design_ranges`), with its stroke
inside the widest singularity-free interval of the input range; rejected draws are drawn
again from the same RNG, so the designs depend on (kind, n, seed) only. Nothing here touches MuJoCo.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from analytic.errors import SimValidateError
from mjcf.build.strokes import clamp_rotary, free_interval
from mjcf.kinds import KINDS, kind_record, make_chain
from sim_validate.errors import SweepError

# --- what a design is -----------------------------------------------------------------


@dataclass(frozen=True)
class Design:
    """One design of a chain kind: everything needed to build its model, as plain data."""

    kind: str  # chain kind, e.g. "cylinder-crank"
    index: int  # position in the sweep (0-based): names the design in reports
    parameters: tuple[tuple[str, float], ...]  # (name, value) in SI units [m, rad]
    branch: Any  # assembly branch: +1 or -1, a pair for a series chain (the excavator)
    stroke: tuple[float, float]  # the actuator's input limits [m or rad]
    initial_input: float  # input of the initial pose, within the stroke
    size: float | None = None  # [m] its longest length, when drawn (sized); else as ranged

    def parameter_dict(self) -> dict[str, float]:
        return dict(self.parameters)

    def to_json(self) -> dict[str, Any]:
        return {
            "index": self.index,
            "kind": self.kind,
            "parameters": self.parameter_dict(),
            "branch": self.branch,
            "stroke": list(self.stroke),
            "initial_input": self.initial_input,
            "size": self.size,
        }


# Stroke: within the widest interval [a, b] of the input range free of singular inputs
# (for the cylinder and slider cranks the whole range, between its dead centres), its ends
# at fractions of b - a from a and b. With probability `near_singular` (of the kind's
# ParameterRanges) an end is put within NEAR_GAP of the singularity (log-uniform), else
# within FAR_GAP. An angular stroke is clamped as the builder's default (mjcf.build.strokes).
NEAR_GAP = (0.003, 0.03)  # fraction of the input range
FAR_GAP = (0.03, 0.25)
MIN_STROKE = 0.3  # the stroke spans at least this fraction of its free interval
# The free interval spans at least this fraction of the input range (of the first chain, for
# chains in series): a design that assembles over a sliver of its stroke is no mechanism
# anyone builds (excavator design 73 of seed 3 assembled over 5 mm of a 1.2 m stroke and,
# at both ends singular, rang above tolerance).
MIN_FREE = 0.2
# The initial pose, as a fraction of the stroke. Not near its ends: the builder sets the
# servo's gains from the input's effective inertia AT the initial pose, which grows as
# 1 / (distance to a dead centre); a start within ~1 % of a dead centre gave gains that
# made explicit Euler diverge once the mechanism moved off it (designs 768 and 853 of
# `--seed 1` when drawn over the whole stroke: a builder limitation, not a model fault).
INITIAL_AT = (0.25, 0.75)


def _gap(rng: np.random.Generator, near_singular: float) -> float:
    lo, hi = NEAR_GAP if rng.uniform() < near_singular else FAR_GAP
    return float(math.exp(rng.uniform(math.log(lo), math.log(hi))))


def _draw_one(kind: str, index: int, rng: np.random.Generator) -> Design | None:
    """One draw, or None when it is rejected (the caller draws again from the same RNG)."""
    ranges = KINDS[kind].ranges
    params = ranges.draw(rng)
    branch = ranges.branch(rng)
    gap_lo, gap_hi = _gap(rng, ranges.near_singular), _gap(rng, ranges.near_singular)
    where = rng.uniform(*INITIAL_AT)  # initial input, as a fraction of the stroke
    try:
        chain = make_chain(kind, params)
        if not ranges.accept(chain):
            return None
        lo, hi = free_interval(chain, branch)
    except SimValidateError:
        return None
    span = hi - lo
    whole = ranges.reference_range(chain)
    if span < MIN_FREE * (whole[1] - whole[0]):
        return None  # e.g. an excavator whose bucket linkage assembles over 5 mm of stroke
    stroke = (lo + gap_lo * span, hi - gap_hi * span)
    if not stroke[1] - stroke[0] >= MIN_STROKE * span:
        return None
    stroke = clamp_rotary(chain, stroke)
    x0 = stroke[0] + where * (stroke[1] - stroke[0])
    return Design(
        kind,
        index,
        tuple((k, float(v)) for k, v in params.items()),
        branch,
        (float(stroke[0]), float(stroke[1])),
        float(x0),
    )


def draw_designs(
    kind: str, n: int, seed: int, *, sizes: tuple[float, float] | None = None
) -> Iterator[Design]:
    """The sweep's n designs, in order; the same for the same (kind, n, seed, sizes) on
    every machine and thread count. Rejected draws are drawn again from the same RNG.
    `sizes`: each design then scaled to a size (its longest length [m]) drawn log-uniformly
    from that interval, after it is drawn (`sized`)."""
    check_request(kind, n)
    rng = np.random.default_rng(seed)
    for index in range(n):
        for _attempt in range(1000):
            design = _draw_one(kind, index, rng)
            if design is not None:
                if sizes is not None:
                    size = math.exp(rng.uniform(math.log(sizes[0]), math.log(sizes[1])))
                    design = sized(design, size)
                yield design
                break
        else:
            raise SweepError(f"{kind}: 1000 draws in a row were rejected; check its design ranges")


def sized(design: Design, size: float) -> Design:
    """`design` with every length scaled so that its longest is `size` [m] (angles kept;
    the stroke and initial input scaled too when the input is a length): the same
    mechanism at another size, its masses as the builder gives them."""
    units = kind_record(design.kind).units
    lengths = [v for k, v in design.parameters if units[k] == "m"]
    factor = size / max(abs(v) for v in lengths)
    params = tuple((k, v * factor if units[k] == "m" else v) for k, v in design.parameters)
    linear = make_chain(design.kind, dict(params)).input_unit == "m"
    g = factor if linear else 1.0
    lo, hi = design.stroke
    return replace(
        design,
        parameters=params,
        stroke=(lo * g, hi * g),
        initial_input=design.initial_input * g,
        size=size,
    )


def parse_sizes(text: str) -> tuple[float, float]:
    """`LO:HI` [m] -> (lo, hi), 0 < lo <= hi; SweepError naming the problem otherwise."""
    parts = text.split(":")
    try:
        lo, hi = (float(p) for p in parts) if len(parts) == 2 else (math.nan, math.nan)
    except ValueError:
        lo = hi = math.nan
    if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo <= hi):
        raise SweepError(
            f"--scale must be LO:HI, the sizes [m] to draw from with 0 < LO <= HI (e.g. "
            f"1e-3:1e2 for 1 mm .. 100 m), got {text!r}"
        )
    return lo, hi


def check_request(kind: str, n: int) -> None:
    """SweepError for a kind without stated ranges or a non-positive n."""
    if kind not in KINDS:
        shown = kind if len(kind) <= 40 else kind[:40] + "..."
        raise SweepError(f"unknown kind {shown!r} for a sweep; known kinds: {', '.join(KINDS)}")
    if n <= 0:
        raise SweepError(f"--n must be a positive number of designs, got {n}")
