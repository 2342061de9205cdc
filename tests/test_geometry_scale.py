"""The geometry verdict judges a chain against its own size: correct builder models of every
kind pass at 1 mm, 1 m and 100 m, and a pivot moved by 1e-6 of the size fails at each."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from mjcf.build.builder import build_spec
from mjcf.bundled import BUNDLED
from mjcf.kinds import KINDS
from mjcf.model.measure import GEOMETRY_TOL, POSITION_ULPS
from mjcf.recognition.annotate import compare_declared
from mjcf.recognition.recognise import recognise
from sim_validate.harness.scenario import Scenario
from sim_validate.harness.subject import prepare
from sim_validate.studies.designs import Design, sized
from sim_validate.verdicts.geometry import geometry_verdict

SIZES = (1e-3, 1.0, 100.0)  # [m] the chain's longest length
# A pivot moved by this share of the size: the fault every size must catch.
PIVOT_SHIFT = 1e-6
# Correct models' closure residual over the stroke, relative to the size: measured
# 3.7e-16 .. 9.0e-16 (every kind at SIZES); a hundred times that leaves room for another CPU.
ROUND_OFF = 1e-13


def _spec(name: str, size: float) -> mujoco.MjSpec:
    b = BUNDLED[name]
    d = sized(
        Design(b.kind, 0, tuple(b.parameters.items()), b.branch, b.stroke, b.initial_input), size
    )
    return build_spec(
        KINDS[d.kind].make(d.parameter_dict()),
        branch=d.branch,
        initial_input=d.initial_input,
        stroke=d.stroke,
        name=name,
    ).spec


CASES = [pytest.param(n, s, id=f"{n}-{s:g}m") for n in BUNDLED for s in SIZES]


@pytest.mark.parametrize(("name", "size"), CASES)
def test_a_correct_chain_passes_at_its_own_size(name: str, size: float) -> None:
    subject = prepare(_spec(name, size), name=name, where=name, scenario=Scenario())
    v = geometry_verdict(subject)
    assert v.passed, v.findings
    assert v.tolerance == pytest.approx(GEOMETRY_TOL * size)
    assert v.details["closure_residual"] <= ROUND_OFF * size


@pytest.mark.parametrize(("name", "size"), CASES)
def test_a_pivot_moved_by_a_millionth_of_the_size_fails_at_every_size(
    name: str, size: float
) -> None:
    spec = _spec(name, size)
    body = list(spec.worldbody.bodies)[-1]  # the output side's ground pivot
    body.pos = [body.pos[0] + PIVOT_SHIFT * size, body.pos[1], body.pos[2]]
    subject = prepare(spec, name=name, where=name, scenario=Scenario())
    v = geometry_verdict(subject)
    assert (v.passed, v.cause) == (False, "geometry")
    assert v.error >= 0.5 * PIVOT_SHIFT * size
    assert any("does not close" in f for f in v.findings), v.findings


@pytest.mark.parametrize("shift", [0.0, PIVOT_SHIFT])
def test_a_millimetre_chain_ten_kilometres_out_is_held_to_its_round_off(shift: float) -> None:
    """Its positions carry round-off of ~1 ulp of 10 km (measured 0.8 ulp: 1.8e-12 m, an
    initial angle 1.5e-9 rad off), above 1e-9 of its size: the floor of POSITION_ULPS ulps
    of its reach passes it, and still fails a pivot moved by 1e-6 of its size."""
    size, out = 1e-3, 1e4
    spec = _spec("four-bar", size)
    for element in (*spec.worldbody.bodies, *spec.worldbody.sites):
        element.pos = [element.pos[0] + out, element.pos[1], element.pos[2]]
    body = list(spec.worldbody.bodies)[-1]
    body.pos = [body.pos[0] + shift * size, body.pos[1], body.pos[2]]
    v = geometry_verdict(prepare(spec, name="far", where="far", scenario=Scenario()))
    assert v.passed == (shift == 0.0), v.findings
    assert v.tolerance == pytest.approx(POSITION_ULPS * np.finfo(float).eps * out, rel=1e-3)


@pytest.mark.parametrize(("name", "size"), CASES)
def test_declared_metadata_is_held_to_the_chain_size_as_geometry_is(name: str, size: float) -> None:
    """`compare_declared` (annotate's check of a model against its metadata) holds lengths to
    GEOMETRY_TOL of the size, as the geometry verdict does: a correct chain at 1 mm agrees with
    its metadata, a chain at 100 m is not flagged for its round-off, and a declared length off
    by PIVOT_SHIFT of the size is named at every size."""
    spec = _spec(name, size)
    model = spec.compile()
    rec = recognise(spec.copy())
    assert compare_declared(rec, model) == []
    first_length = next(k for k, u in KINDS[BUNDLED[name].kind].units.items() if u == "m")
    field = spec.numeric(f"sim_validate:parameter:{first_length}")
    field.data = [field.data[0] * (1 + PIVOT_SHIFT * size / abs(field.data[0]))]
    diffs = compare_declared(rec, spec.compile())
    assert any(f": {first_length}: declared" in d for d in diffs), diffs
