"""Verdicts that hold at every size: the bundled models of every kind scaled to a longest
length of 1 mm .. 100 m (every length, and a linear stroke, scaled; angles kept; masses as
the builder gives them) pass every verdict, the dead-centre run included, and sweeps over
sizes drawn log-uniformly pass too."""

from __future__ import annotations

import mujoco
import pytest

from mjcf.build.builder import build_spec
from mjcf.bundled import BUNDLED
from mjcf.kinds import KINDS
from sim_validate.errors import SweepError
from sim_validate.harness.scenario import Scenario
from sim_validate.harness.subject import prepare
from sim_validate.studies.designs import Design, draw_designs, parse_sizes, sized
from sim_validate.studies.sweep import run_sweep
from sim_validate.verdicts import pipeline
from sim_validate.verdicts.dynamics import MIN_COVERAGE, TRACKING_TOL

SIZES = (1e-3, 3e-3, 1e-2, 0.1, 1.0, 10.0, 30.0, 100.0)  # [m] the longest length
QUICK_SIZES = (1e-3, 1.0, 100.0)  # the ends and the bundled size; the rest are `slow`


def _bundled_design(name: str) -> Design:
    b = BUNDLED[name]
    return Design(b.kind, 0, tuple(b.parameters.items()), b.branch, b.stroke, b.initial_input)


def _cases() -> list[object]:
    return [
        pytest.param(
            name,
            size,
            id=f"{name}-{size:g}m",
            marks=() if size in QUICK_SIZES else pytest.mark.slow,
        )
        for name in BUNDLED
        for size in SIZES
    ]


@pytest.mark.parametrize(("name", "size"), _cases())
def test_every_kind_passes_every_verdict_at_every_size(name: str, size: float) -> None:
    d = sized(_bundled_design(name), size)
    built = build_spec(
        KINDS[d.kind].make(d.parameter_dict()),
        branch=d.branch,
        initial_input=d.initial_input,
        stroke=d.stroke,
        name=name,
    )
    scenario = Scenario()
    subject = prepare(built.spec, name=name, where=f"<{name} at {size:g} m>", scenario=scenario)
    (judgement,) = pipeline.judge([subject], scenario)
    expected = {"geometry", "kinematics", "dynamics", *subject.record.scenarios}
    assert set(judgement.verdicts) == expected
    for v in judgement.verdicts.values():
        assert v.passed, (v.name, v.cause, v.error, v.findings)
    dyn = judgement.verdicts["dynamics"]
    assert dyn.coverage["usable_fraction"] >= MIN_COVERAGE
    assert dyn.details["tracking"]["relative"] <= TRACKING_TOL


def test_sized_scales_lengths_and_a_linear_stroke_only() -> None:
    d = sized(_bundled_design("excavator"), 100.0)
    params = d.parameter_dict()
    assert params["l1"] == pytest.approx(100.0)  # the longest length
    assert params["out.l4"] == pytest.approx(0.46 * 50)
    assert params["alpha"] == 3.0  # an angle is kept
    assert d.stroke == pytest.approx((1.55 * 50, 2.45 * 50)) and d.size == 100.0
    four_bar = sized(_bundled_design("four-bar"), 1e-3)
    assert four_bar.stroke == BUNDLED["four-bar"].stroke  # its input is an angle


def test_sized_designs_are_drawn_log_uniformly_and_reproducibly() -> None:
    a = list(draw_designs("four-bar", 200, 3, sizes=(1e-3, 1e2)))
    b = list(draw_designs("four-bar", 200, 3, sizes=(1e-3, 1e2)))
    assert a == b
    sizes = sorted(d.size or 0.0 for d in a)
    assert 1e-3 <= sizes[0] < 1e-2 and 10 < sizes[-1] <= 1e2
    below_1m = sum(s < 1.0 for s in sizes)  # log-uniform: 3 of the 5 decades
    assert 90 <= below_1m <= 150
    plain = next(draw_designs("four-bar", 1, 3))
    assert plain.size is None


@pytest.mark.parametrize(
    ("text", "match"),
    [("1e-3", "LO:HI"), ("a:b", "LO:HI"), ("1:0.1", "0 < LO <= HI"), ("0:1", "0 < LO"),
     ("1:inf", "LO:HI")],
)  # fmt: skip
def test_bad_sizes_are_refused_naming_the_form(text: str, match: str) -> None:
    with pytest.raises(SweepError, match=match):
        parse_sizes(text)


@pytest.mark.parametrize(
    "kind", [k if k == "slider-crank" else pytest.param(k, marks=pytest.mark.slow) for k in KINDS]
)
def test_a_sweep_over_sizes_passes_every_design(kind: str) -> None:
    summary = run_sweep(
        kind, 6, 5, scenario=Scenario(), executor="threads", jobs=1, sizes=(1e-3, 1e2)
    )
    assert summary.passed == summary.done == 6, summary.failures


def test_a_chain_of_a_millimetre_gets_a_timestep_its_servo_can_hold() -> None:
    """At 1 mm gravity's pull off the plan (~g / size) asks for a servo faster than dt = 1 ms
    can integrate (mjcf.build.servo.OMEGA_DT_MAX): the builder reduces the timestep instead."""
    d = sized(_bundled_design("slider-crank"), 1e-3)
    built = build_spec(
        KINDS[d.kind].make(d.parameter_dict()),
        branch=d.branch,
        initial_input=d.initial_input,
        stroke=d.stroke,
    )
    model = built.spec.compile()
    assert model.opt.timestep < 1e-3
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_EULER
