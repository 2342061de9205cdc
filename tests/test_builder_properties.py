"""Property: `new_model` with any parameters either builds a model that the harness
accepts (it loads, its loops close at the initial pose, mobility one, the default stroke
target fits) or raises the project's SimValidateError; never another exception, never a
model that only fails later.

Parameters are drawn from plausible lengths mixed with the values that break things:
zero, negative, tiny, huge, NaN and infinity.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import hypothesis.strategies as st
from hypothesis import HealthCheck, given, settings

from analytic.errors import SimValidateError
from mjcf.build.builder import new_model
from mjcf.bundled import BUNDLED
from mjcf.kinds import KINDS
from sim_validate.harness.scenario import Scenario
from sim_validate.validate import prepare_file

EXAMPLES_PER_KIND = 15  # a build costs ~50 ms; the seeded random tests of mjcf go deeper

_BAD = st.sampled_from([0.0, -0.3, 1e-9, 1e6, math.nan, math.inf, -math.inf])
_value = st.one_of(st.floats(min_value=0.01, max_value=3.0), _BAD)
_angle = st.floats(min_value=-4.0, max_value=4.0)
_sign = st.sampled_from([1, -1])


@st.composite
def _design(draw: st.DrawFn, kind: str) -> tuple[dict[str, float], Any]:
    """Parameters of `kind`: anywhere (most do not assemble), or near the bundled model's
    (most do; the excavator assembles nowhere else), maybe with one value broken."""
    units = KINDS[kind].units
    if draw(st.booleans()):
        params = {k: draw(_angle if u == "rad" else _value) for k, u in units.items()}
    else:
        near = BUNDLED[kind].parameters
        params = {k: v * draw(st.floats(min_value=0.7, max_value=1.3)) for k, v in near.items()}
        broken = draw(st.one_of(st.none(), st.sampled_from(sorted(params))))
        if broken is not None:
            params[broken] = draw(_BAD)
    if "e" in params and draw(st.booleans()):
        params["e"] = -params["e"]  # offsets may be negative
    branch: Any = (draw(_sign), draw(_sign)) if kind == "excavator" else draw(_sign)
    return params, branch


def _property(kind: str, params: dict[str, float], branch: Any, path: Path) -> None:
    try:
        new_model(kind, params, branch=branch, path=path)
    except SimValidateError:
        assert not path.exists(), "a refused model must not be written"
        return
    prepare_file(path, scenario=Scenario(duration=0.5))


def _test(kind: str) -> Any:
    @settings(
        max_examples=EXAMPLES_PER_KIND,
        deadline=None,
        suppress_health_check=[HealthCheck.function_scoped_fixture],
    )
    @given(design=_design(kind))
    def test(design: tuple[dict[str, float], Any], tmp_path: Path) -> None:
        params, branch = design
        path = tmp_path / "model.xml"
        path.unlink(missing_ok=True)
        _property(kind, params, branch, path)

    test.__name__ = f"test_new_model_{kind.replace('-', '_')}_builds_or_refuses"
    return test


test_new_model_cylinder_crank = _test("cylinder-crank")
test_new_model_four_bar = _test("four-bar")
test_new_model_slider_crank = _test("slider-crank")
test_new_model_excavator = _test("excavator")
