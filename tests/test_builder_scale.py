"""Correct models that failed: the builder's closures at a reduced timestep, an offset
below MuJoCo's resolution at millimetre scale, the kite four-bar's default stroke, and the
hand-written excavator's boom off its plan."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from analytic.errors import ParameterError
from analytic.four_bar import FourBar
from mjcf.build.builder import SOLREF, TIMESTEP, build_spec, new_model
from mjcf.build.strokes import default_stroke, free_intervals, output_moves
from mjcf.bundled import BUNDLED
from mjcf.kinds import KINDS
from sim_validate import validate_model
from sim_validate.harness.scenario import Scenario
from sim_validate.harness.subject import prepare
from sim_validate.studies.designs import Design, sized
from sim_validate.validate import validate_file
from sim_validate.verdicts import pipeline
from sim_validate.verdicts.dynamics import TRACKING_TOL

HAND_EXCAVATOR = Path(__file__).parent / "models" / "excavator_hand.xml"
KITE = {"l1": 1.0, "l2": 0.5, "l3": 0.5, "l4": 1.0}  # l1 = l4, l2 = l3: a folded piece


def test_a_reduced_timestep_scales_every_closure_with_it() -> None:
    """At 1 mm the builder reduces the timestep (its servo must hold the chain); every
    connect's solref follows (k by 1 / dt^2, b by 1 / dt), not only the default class."""
    b = BUNDLED["excavator"]
    d = sized(Design(b.kind, 0, tuple(b.parameters.items()), b.branch, b.stroke, b.stroke[0]), 1e-3)
    built = build_spec(
        KINDS[d.kind].make(d.parameter_dict()),
        branch=d.branch,
        initial_input=d.initial_input,
        stroke=d.stroke,
    )
    model = built.spec.compile()
    ratio = TIMESTEP / model.opt.timestep
    assert ratio > 1
    assert model.neq == 2
    for row in model.eq_solref:
        np.testing.assert_allclose(row, [SOLREF[0] * ratio**2, SOLREF[1] * ratio], rtol=1e-12)


def test_an_offset_below_mujocos_resolution_builds_and_measures() -> None:
    """A 1 mm excavator with e = -2e-8 m (design 191 of `sweep excavator --scale 1e-3:1e2
    --seed 1`): its offset arm is shorter than a fromto MuJoCo compiles, and its site F
    nearer P than MuJoCo keeps a site off its body's origin."""
    params = {
        "l1": 0.0010629626694975249, "l2": 0.00030729242326542696, "e": -2.0132704019128632e-08,
        "out.l1": 0.0002044894547855696, "out.l2": 0.00030729242326542696,
        "out.l3": 0.00033709625275388217, "out.l4": 0.00025239940729279286,
        "alpha": 2.9222663274964327,
    }  # fmt: skip
    built = build_spec(
        KINDS["excavator"].make(params),
        branch=(-1, -1),
        initial_input=0.0010675586507418733,
        stroke=(0.0008207176549917396, 0.0012518910935280627),
    )
    scenario = Scenario()
    subject = prepare(built.spec, name="tiny-offset", where="<design 191>", scenario=scenario)
    (judgement,) = pipeline.judge([subject], scenario)
    for v in judgement.verdicts.values():
        assert v.passed, (v.name, v.cause, v.findings)


def test_the_kite_stroke_avoids_the_piece_where_its_rocker_stands() -> None:
    kite = FourBar(**KITE)
    pieces = free_intervals(kite, 1)
    folded = [p for p in pieces if not output_moves(kite, 1, p)]
    assert folded == [(-math.pi, 0.0)]  # B on O2: the rocker stands, J = 0 to round-off
    lo, hi = default_stroke(kite, branch=1)
    assert 0.0 < lo < hi < math.pi
    j = kite.jacobian(np.linspace(lo, hi, 9), branch=1)["theta4"]
    assert np.min(np.abs(j)) > 1e-3


def test_a_kite_made_by_new_passes_every_verdict(tmp_path: Path) -> None:
    path = tmp_path / "kite.xml"
    new_model("four-bar", KITE, path=path)
    report = validate_model(path)
    assert report.passed, report.explain()


@pytest.mark.slow
def test_the_hand_written_excavators_boom_follows_its_plan() -> None:
    """Its boom (2e5 kg effective on the rod, a harness servo the rod's own 81 kg holds to
    0.6 Hz) left the plan by 0.058 of its excursion, then put the bucket on the floor: the
    drive now carries the inertial load and the scenario runs without contacts."""
    boom = validate_file(HAND_EXCAVATOR, drawing=False)[0]
    dyn = boom.verdicts["dynamics"]
    assert dyn.details["tracking"]["relative"] <= TRACKING_TOL / 10
    assert dyn.cause != "tracking", dyn.findings


@pytest.mark.parametrize(
    ("x0", "match"),
    [(-2.0, "theta4 does not move with theta2"), (0.5, "too short to keep 10%")],
)
def test_a_kite_started_where_no_stroke_fits_is_refused_naming_the_input(
    x0: float, match: str
) -> None:
    with pytest.raises(ParameterError, match=rf"theta2 = {x0:g} .*{match}"):
        new_model("four-bar", KITE, initial_input=x0)


def test_a_model_started_inside_a_piece_gets_its_stroke_there() -> None:
    meta = new_model("four-bar", KITE, initial_input=2.0).metadata
    assert meta.stroke[0] <= 2.0 <= meta.stroke[1] and meta.stroke[0] > math.pi / 3
    crank_rocker = {"l1": 0.5, "l2": 0.2, "l3": 0.6, "l4": 0.4}  # J = 0 at 0.421, -2.246
    meta = new_model("four-bar", crank_rocker, initial_input=-1.0).metadata
    assert -2.246 < meta.stroke[0] <= -1.0 <= meta.stroke[1] < 0.421
