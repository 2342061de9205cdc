"""Where on its input range a chain can be driven: intervals free of singularities, and the
stroke a model's actuator is given by default.

Pure analytic (numpy, no MuJoCo): the builder asks for a default stroke, the sweep's design
draws for the singularity-free interval a stroke is placed in, the recogniser of foreign
models for a stroke when the model states none.
"""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np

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


# Samples of J per interval, and the share of the largest |J| over the input range below
# which an interval's output is still. A kite four-bar (l1 = l4, l2 = l3) has a piece where
# the coupler folds onto the crank and the rocker stands: J is 0 to round-off (1e-16) over
# all of it, a singularity at every input, between no two singular inputs.
STILL_SAMPLES = 33
STILL_SHARE = 1e-6


def output_moves(chain: Chain[Any], branch: Any, interval: tuple[float, float]) -> bool:
    """Whether the chain's primary output moves with the input inside `interval`: its
    largest |J| there is above STILL_SHARE of its largest over the whole input range."""

    def peak(a: float, b: float) -> float:
        x = np.linspace(a, b, STILL_SAMPLES + 2)[1:-1]  # inside: J may be infinite at the ends
        j = np.abs(np.asarray(chain.jacobian(x, branch=branch)[chain.output_name]))
        return float(np.max(j[np.isfinite(j)], initial=0.0))

    overall = max(peak(a, b) for a, b in free_intervals(chain, branch))
    return peak(*interval) > STILL_SHARE * overall


def free_interval(chain: Chain[Any], branch: Any) -> tuple[float, float]:
    """The widest interval of the chain's input range with no singular input inside and
    its output moving (`output_moves`)."""
    moving = [ab for ab in free_intervals(chain, branch) if output_moves(chain, branch, ab)]
    return max(moving, key=lambda ab: ab[1] - ab[0])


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
