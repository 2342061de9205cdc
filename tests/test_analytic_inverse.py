"""The inverse problem (`analytic.inverse`): the input that puts a chain's output at a value,
for every kind, round trips exact to round-off, outputs that cross +-pi included."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from analytic import AssemblyError, CylinderCrank, FourBar, Series, SliderCrank
from analytic.chain import Chain, wrap_angle
from analytic.inverse import output_map
from mjcf.build.strokes import free_interval

# Round trip x -> output -> x: Newton from a 1025-point interpolation converges to round-off
# of the input's scale; measured <= 4e-15 relative on these chains.
ROUND_TRIP_RTOL = 1e-12
# The map's output against the chain's own angle, modulo a turn: interpolation corrected
# by the wrapped difference, exact to round-off of a ~3 rad angle (~1e-15 rad).
SAME_ANGLE = 1e-12  # [rad]

CHAINS: list[tuple[Chain[Any], Any]] = [
    (CylinderCrank(0.5, 0.3, 0.05), 1),
    (CylinderCrank(0.5, 0.3, -0.05), -1),
    (FourBar(0.5, 0.2, 0.6, 0.4), 1),
    (SliderCrank(0.15, 0.45, 0.05), -1),
    (Series(CylinderCrank(2.0, 0.6, 0.0), FourBar(0.42, 0.6, 0.62, 0.46), 3.0), (1, -1)),
    # An excavator design (sweep seed 2, design 2) whose bucket angle passes through +-pi.
    (
        Series(
            CylinderCrank(1.976727908332606, 0.638751768440446, -0.07764442755688733),
            FourBar(0.3656815337649412, 0.638751768440446, 0.5504768618823626, 0.5303564445270099),
            3.0719245845938334,
        ),
        (-1, -1),
    ),
]


@pytest.mark.parametrize(("chain", "branch"), CHAINS, ids=lambda c: getattr(c, "kind", str(c)))
def test_input_of_output_round_trips(chain: Chain[Any], branch: Any) -> None:
    lo, hi = free_interval(chain, branch)
    inner = (lo + 0.01 * (hi - lo), hi - 0.01 * (hi - lo))
    omap = output_map(chain, branch=branch, interval=inner)
    x = np.linspace(*inner, 301)
    theta = omap.output(x)
    assert np.all(np.diff(theta) > 0) or np.all(np.diff(theta) < 0)  # continuous, monotone
    back = omap.input(theta)
    assert np.max(np.abs(back - x)) <= ROUND_TRIP_RTOL * (hi - lo)


def test_an_output_crossing_pi_keeps_counting() -> None:
    """The bucket angle of the last case passes +-pi: the map's output is the chain's own
    angle (to a whole turn), continuous through pi instead of jumping by 2 pi, and inputs
    of outputs beyond pi round trip."""
    chain, branch = CHAINS[-1]
    lo, hi = free_interval(chain, branch)
    inner = (lo + 0.01 * (hi - lo), hi - 0.01 * (hi - lo))
    omap = output_map(chain, branch=branch, interval=inner)
    x = np.linspace(*inner, 301)
    wrapped = chain.pose(x, branch=branch)[chain.output_name]
    assert np.any(np.abs(np.diff(wrapped)) > np.pi)  # the chain's own angle jumps at pi
    theta = omap.output(x)
    np.testing.assert_allclose(wrap_angle(theta - wrapped), 0.0, atol=SAME_ANGLE)
    # 301 inputs: the output moves <= 0.06 rad between neighbours, a wrap would be ~2 pi.
    assert np.max(np.abs(np.diff(theta))) < 0.5, "the output jumps where it crosses pi"
    beyond = theta[np.abs(theta) > np.pi]
    assert beyond.size > 10
    back = omap.input(beyond)
    np.testing.assert_allclose(back, x[np.abs(theta) > np.pi], rtol=0, atol=ROUND_TRIP_RTOL)


def test_output_beyond_the_interval_is_refused() -> None:
    chain = CylinderCrank(0.5, 0.3, 0.05)
    omap = output_map(chain, branch=1, interval=(0.3, 0.6))
    top = float(np.max(omap.table))
    with pytest.raises(AssemblyError, match=r"theta2 outside \[.*what the s interval"):
        omap.input(top + 0.1)
