"""The inverse problem (`analytic.inverse`): the input that puts a chain's output at a value,
for every kind, round trips exact to round-off, outputs that cross +-pi included."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from analytic import AssemblyError, CylinderCrank, FourBar, Series, SliderCrank
from analytic.chain import Chain
from analytic.inverse import output_map
from mjcf.strokes import free_interval

# Round trip x -> output -> x: Newton from a 1025-point interpolation converges to round-off
# of the input's scale; measured <= 4e-15 relative on these chains.
ROUND_TRIP_RTOL = 1e-12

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
    wrapped = chain.pose(np.linspace(*inner, 301), branch=branch)[chain.output_name]
    crosses_pi = bool(np.any(np.abs(np.diff(wrapped)) > np.pi))
    x = np.linspace(*inner, 301)
    theta = omap.output(x)
    assert np.all(np.diff(theta) > 0) or np.all(np.diff(theta) < 0)  # continuous, monotone
    back = omap.input(theta)
    assert np.max(np.abs(back - x)) <= ROUND_TRIP_RTOL * (hi - lo)
    if crosses_pi:
        assert np.ptp(theta) < 2 * np.pi  # counted on, not wrapped back


def test_one_case_crosses_pi() -> None:
    chain, branch = CHAINS[-1]
    lo, hi = free_interval(chain, branch)
    wrapped = chain.pose(np.linspace(lo, hi, 301), branch=branch)[chain.output_name]
    assert np.any(np.abs(np.diff(wrapped)) > np.pi)


def test_output_beyond_the_interval_is_refused() -> None:
    chain = CylinderCrank(0.5, 0.3, 0.05)
    omap = output_map(chain, branch=1, interval=(0.3, 0.6))
    top = float(np.max(omap.table))
    with pytest.raises(AssemblyError, match=r"theta2 outside \[.*what the s interval"):
        omap.input(top + 0.1)
