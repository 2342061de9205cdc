"""Every validation error of the analytic chains, with its message; what every chain declares."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from analytic import (
    AssemblyError,
    CylinderCrank,
    FourBar,
    ParameterError,
    Series,
    SingularityError,
    SliderCrank,
)

EXCAVATOR = {
    "l1": 1.0,
    "l2": 0.4,
    "e": 0.1,
    "out.l1": 0.5,
    "out.l2": 0.15,
    "out.l3": 0.45,
    "out.l4": 0.3,
    "alpha": -0.5,
}

BAD_PARAMETERS: list[tuple[Callable[[], Any], str]] = [
    (lambda: FourBar(0.0, 1.0, 1.0, 1.0), r"link lengths must be finite and > 0.*l1=0\.0"),
    (lambda: FourBar(1.0, -1.0, 1.0, 1.0), r"> 0 \(metres\); got l2=-1\.0"),
    (lambda: FourBar(1.0, 1.0, float("nan"), 1.0), r"got l3=nan"),
    (lambda: FourBar(9.0, 1.0, 2.0, 3.0), r"l1 = 9 m must be shorter than l2 \+ l3 \+ l4 = 6 m"),
    (lambda: FourBar(1.0, 1.0, 1.0, 5.0), r"l4 = 5 m must be shorter than l1 \+ l2 \+ l3"),
    (lambda: FourBar(3.0, 1.0, 1.0, 1.0), r"shorten l1 or lengthen the others"),
    (lambda: FourBar(1e7, 1.0, 1e7, 1e7), r"l1 = 1e\+07 m is more than 1e\+06 times l2"),
    (lambda: CylinderCrank(1e300, 1e300, 0.0), r"l1 = 1e\+300 m is outside \[1e-50, 1e\+50\]"),
    (lambda: SliderCrank(1.0, 1e-7, 0.0), r"l2 = 1 m is more than 1e\+06 times l3"),
    (lambda: SliderCrank(0.0, 1.0, 0.0), r"> 0 \(metres\); got l2=0\.0"),
    (lambda: SliderCrank(1.0, 2.0, float("inf")), r"parameters must be finite.*e=inf"),
    (lambda: SliderCrank(1.0, 2.0, -3.0), r"\|e\| = 3 m must be less than l2 \+ l3 = 3 m"),
    (lambda: CylinderCrank(1.0, 1.0, 2.5), r"\|e\| = 2\.5 m must be less than l1 \+ l2"),
    (
        lambda: Series(FourBar(4, 1, 4, 3), SliderCrank(1, 3, 0.5), 0.0),
        r"must meet at an angle.*second's input 'x' in 'm'",
    ),
    (
        lambda: Series(CylinderCrank(1.0, 0.8, 0.9), FourBar(5.0, 1.0, 4.8, 0.5), -1.25),
        r"series chain cannot assemble: .* never reaches its input range",
    ),
    (
        lambda: Series(CylinderCrank(1.0, 0.4, 0.1), FourBar(4, 1, 4, 3), float("nan")),
        r"alpha=nan",
    ),
]


@pytest.mark.parametrize(
    ("build", "match"), BAD_PARAMETERS, ids=[m[:40] for _, m in BAD_PARAMETERS]
)
def test_bad_parameters_raise_parameter_error_with_message(
    build: Callable[[], Any], match: str
) -> None:
    with pytest.raises(ParameterError, match=match):
        build()


FB = FourBar(3.0, 2.0, 2.0, 2.0)  # triple rocker: theta2 in [-1.82, 1.82]
SC = SliderCrank(1.0, 3.0, 0.5)
EX = Series(
    CylinderCrank(EXCAVATOR["l1"], EXCAVATOR["l2"], EXCAVATOR["e"]),
    FourBar(EXCAVATOR["out.l1"], EXCAVATOR["out.l2"], EXCAVATOR["out.l3"], EXCAVATOR["out.l4"]),
    EXCAVATOR["alpha"],
)

BAD_CALLS: list[tuple[Callable[[], Any], type[Exception], str]] = [
    (lambda: FB.pose(0.0, branch=0), ParameterError, r"branch must be \+1 or -1, got 0"),
    (lambda: FB.pose(0.0, branch=True), ParameterError, r"got True"),
    (lambda: FB.pose(2.5, branch=1), AssemblyError, r"theta2 \(mod 2 pi\) = 2\.5 rad is outside"),
    (lambda: FB.pose(np.nan, branch=1), AssemblyError, r"theta2 must be finite, got nan"),
    (lambda: FB.jacobian(FB.input_range()[1], branch=1), SingularityError, r"limit angle"),
    (lambda: SC.pose(5.0, branch=1), AssemblyError, r"x = 5 m is outside the range \[1\.93"),
    (lambda: SC.jacobian(SC.input_range()[0], branch=-1), SingularityError, r"dead centre"),
    (
        lambda: SC.x_from_theta2(2.0, branch=-1),
        AssemblyError,
        r"theta2 = 2 rad is not reached on branch -1 .* use branch 1",
    ),
    (
        lambda: SliderCrank(1.0, 1.5, 0.6).x_from_theta2(-np.pi / 2, branch=1),
        AssemblyError,
        r"unreachable: the crank tip is farther than l3 = 1\.5 m from the line",
    ),
    (lambda: EX.pose(0.8, branch=1), ParameterError, r"must be a pair .* got 1"),
    (lambda: EX.pose(5.0, branch=(1, 1)), AssemblyError, r"s = 5 m is outside"),
    (
        lambda: Series(CylinderCrank(1.0, 0.4, 0.1), FourBar(3, 2, 2, 2), 0.3).pose(
            1.39, branch=(1, 1)
        ),
        AssemblyError,
        r"the second chain \(four-bar\) of the series does not assemble there: .*"
        r"keep s within input_range",
    ),
    (
        lambda: CylinderCrank(1.0, 0.8, 0.5).J_inv(0.0, branch=1),
        SingularityError,
        r"J\^-1 = ds/d theta2 is infinite at s = 0",
    ),
    (
        lambda: FourBar(2.0, 2.0, 1.0, 1.0).pose(0.0, branch=1),
        SingularityError,
        r"indeterminate at theta2 = 0",
    ),
]


@pytest.mark.parametrize(
    ("call", "error", "match"), BAD_CALLS, ids=[m[:40] for _, _, m in BAD_CALLS]
)
def test_bad_calls_raise_with_message(
    call: Callable[[], Any], error: type[Exception], match: str
) -> None:
    with pytest.raises(error, match=match):
        call()


def test_chains_declare_units_and_output_pivot() -> None:
    for chain in (CylinderCrank(1.0, 0.4, 0.1), FB, SC, EX):
        pts = chain.points(np.mean(_any_range(chain)), branch=_any_branch(chain))
        assert chain.output_pivot in pts
        assert chain.input_unit in ("m", "rad") and chain.output_unit in ("m", "rad")
    assert (EX.input_name, EX.output_name, EX.output_pivot) == ("s", "out.theta4", "out.O4")


def _any_branch(chain: Any) -> Any:
    return chain.branches()[0]


def _any_range(chain: Any) -> tuple[float, float]:
    lo, hi = chain.input_range(branch=_any_branch(chain))
    return lo, hi
