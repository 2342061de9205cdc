"""Where on its input range a chain can be driven: intervals free of singularities, and the
stroke a model's actuator is given by default.

Pure analytic (numpy, no MuJoCo): the builder asks for a default stroke, the sweep's design
draws for the singularity-free interval a stroke is placed in, the recogniser of foreign
models for a stroke when the model states none.
"""

from __future__ import annotations

import itertools
from typing import Any

from analytic.chain import Chain
from analytic.errors import ParameterError

# Clearance kept between a default stroke and every singularity and end of the input range,
# as a fraction of the range: a servo overshoots a little, and the rates must stay well
# conditioned (J and J^-1 both finite) over the whole stroke.
STROKE_CLEARANCE = 0.1

# [rad]: a crank stroke longer than this only makes explicit Euler work harder (its error
# grows with the square of the crank's speed; mujoco-rerun-facts.md, four-bar at 2 pi rad/s).
MAX_ROTARY_STROKE = 2.0


def free_intervals(chain: Chain[Any], branch: Any) -> list[tuple[float, float]]:
    """The pieces of the chain's input range on `branch` between consecutive singular
    inputs (and the range's ends), in order."""
    lo, hi = chain.input_range(branch=branch)
    inner = sorted(s.input for s in chain.singularities(branch=branch) if lo < s.input < hi)
    return list(itertools.pairwise([lo, *inner, hi]))


def free_interval(chain: Chain[Any], branch: Any) -> tuple[float, float]:
    """The widest interval of the chain's input range with no singular input inside."""
    return max(free_intervals(chain, branch), key=lambda ab: ab[1] - ab[0])


def clamp_rotary(chain: Chain[Any], stroke: tuple[float, float]) -> tuple[float, float]:
    """`stroke` shortened about its centre to MAX_ROTARY_STROKE when the input is an angle."""
    a, b = stroke
    if chain.input_unit == "rad" and b - a > MAX_ROTARY_STROKE:
        mid = 0.5 * (a + b)
        a, b = mid - MAX_ROTARY_STROKE / 2, mid + MAX_ROTARY_STROKE / 2
    return float(a), float(b)


def default_stroke(chain: Chain[Any], *, branch: Any) -> tuple[float, float]:
    """The widest singularity-free interval of `chain` on `branch`, kept STROKE_CLEARANCE of
    the input range away from its ends, then clamped (clamp_rotary). ParameterError if no
    interval is that wide."""
    lo, hi = chain.input_range(branch=branch)
    margin = STROKE_CLEARANCE * (hi - lo)
    a, b = free_interval(chain, branch)
    if not b - margin > a + margin:
        raise ParameterError(
            f"{chain.kind} {chain.parameters()} on branch {branch} has no stroke "
            f"{STROKE_CLEARANCE:.0%} of its input range [{lo:.6g}, {hi:.6g}] away from its "
            f"singularities {[round(s.input, 6) for s in chain.singularities(branch=branch)]}; "
            f"change the lengths"
        )
    return clamp_rotary(chain, (a + margin, b - margin))


def default_strokes(chain: Chain[Any], *, branch: Any) -> list[tuple[float, float]]:
    """`default_stroke` in every singularity-free interval wide enough, widest first (a
    chain of several inputs takes the first from which its other inputs can be driven)."""
    lo, hi = chain.input_range(branch=branch)
    margin = STROKE_CLEARANCE * (hi - lo)
    wide = [(a, b) for a, b in free_intervals(chain, branch) if b - margin > a + margin]
    wide.sort(key=lambda ab: ab[0] - ab[1])
    return [clamp_rotary(chain, (a + margin, b - margin)) for a, b in wide]


def stroke_around(chain: Chain[Any], *, branch: Any, x0: float) -> tuple[float, float]:
    """A stroke centred on `x0` (an input held there while another is driven: it must
    start where it is): within the singularity-free interval holding x0, kept
    STROKE_CLEARANCE of the input range from its ends, at most MAX_ROTARY_STROKE for an
    angle. ParameterError if x0 is not that far inside such an interval."""
    lo, hi = chain.input_range(branch=branch)
    margin = STROKE_CLEARANCE * (hi - lo)
    inside = [(a, b) for a, b in free_intervals(chain, branch) if a <= x0 <= b]
    half = min(x0 - inside[0][0] - margin, inside[0][1] - margin - x0) if inside else 0.0
    if chain.input_unit == "rad":
        half = min(half, MAX_ROTARY_STROKE / 2)
    if not half > 0.05 * margin:
        raise ParameterError(
            f"{chain.kind} input {chain.input_name} = {x0:.6g} on branch {branch} is within "
            f"{STROKE_CLEARANCE:.0%} of its input range [{lo:.6g}, {hi:.6g}] of a singularity "
            f"{[round(s.input, 6) for s in chain.singularities(branch=branch)]}; change it"
        )
    return float(x0 - half), float(x0 + half)
