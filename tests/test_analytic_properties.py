"""Property tests: any parameters build a chain or raise ParameterError; any evaluation
returns finite numbers or raises one of the project's errors (never NaN, inf or another
exception)."""

from __future__ import annotations

import contextlib
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from analytic import ParameterError, Series, SimValidateError
from mjcf.kinds import KINDS, make_chain, parameter_units

# Examples per property: enough to hit each validation rule and each chain kind many
# times while keeping the whole analytic suite under ~20 s.
EXAMPLES = 150

SPECIAL = [0.0, -0.0, -1.0, 1e-300, 1e-12, 1e12, 1e300, float("nan"), float("inf"), -float("inf")]
number = st.one_of(
    st.floats(0.05, 5.0),
    st.floats(-5.0, 5.0),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from(SPECIAL),
)


@st.composite
def parameters(draw: st.DrawFn) -> tuple[str, dict[str, float]]:
    kind = draw(st.sampled_from(list(KINDS)))
    names = list(parameter_units(kind))
    return kind, {n: draw(number) for n in names}


def _finite(values: dict[str, np.ndarray]) -> None:
    for name, v in values.items():
        assert np.all(np.isfinite(v)), (name, v)


def _exercise(chain: Any, u: list[float], raw: list[float]) -> None:
    for b in chain.branches():
        try:
            if isinstance(chain, Series):
                lo, hi = chain.input_range(branch=b)
            else:
                lo, hi = chain.input_range()
            assert np.isfinite(lo) and np.isfinite(hi) and lo <= hi
            for sing in chain.singularities(branch=b):
                assert np.isfinite(sing.input)
                if not np.isfinite(sing.output):  # only where no output value exists
                    with pytest.raises(SimValidateError, match="indeterminate"):
                        chain.pose(sing.input, branch=b)
        except SimValidateError:
            continue
        inside = lo + np.asarray(u) * (hi - lo)
        for x in (inside, np.asarray(raw), inside[:1].reshape(())):
            for method in (chain.pose, chain.jacobian, chain.points):
                with contextlib.suppress(SimValidateError):
                    _finite(method(x, branch=b))


@settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    parameters(),
    st.lists(st.floats(0.0, 1.0), min_size=1, max_size=5),
    st.lists(number, min_size=1, max_size=3),
)
def test_any_parameters_build_or_raise_parameter_error_and_evaluate_finite(
    case: tuple[str, dict[str, float]], u: list[float], raw: list[float]
) -> None:
    kind, params = case
    try:
        chain = make_chain(kind, params)
    except ParameterError:
        return
    _exercise(chain, u, raw)


@settings(max_examples=EXAMPLES, deadline=None)
@given(
    st.sampled_from(["four-bar", "slider-crank", "cylinder-crank"]),
    st.lists(st.floats(0.05, 5.0), min_size=4, max_size=4),
    st.floats(-5.0, 5.0),
    st.lists(st.floats(0.0, 1.0), min_size=1, max_size=5),
)
def test_plausible_geometries_evaluate_finite(
    kind: str, lengths: list[float], e: float, u: list[float]
) -> None:
    """Mostly valid chains (the generic test above is mostly rejected parameters)."""
    names = list(parameter_units(kind))
    params = dict(zip(names, lengths, strict=False))
    if "e" in params:
        params["e"] = e
    try:
        chain = make_chain(kind, params)
    except ParameterError:
        return
    _exercise(chain, u, [0.0, 1.0, -2.0])
