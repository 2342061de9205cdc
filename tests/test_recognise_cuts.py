"""A four-bar, a slider-crank and a cylinder crank written with their loop cut at each of
their hinges in turn (all but the driven one, which the actuator needs as a joint), every
body frame moved off its joint and turned, closed by a site-form or a body-form connect
(tests/recut.py): each is recognised as the same chain, measured alike by the recogniser
and the geometry verdict, and judged by the whole pipeline."""

from __future__ import annotations

from pathlib import Path

import mujoco
import pytest

from mjcf.model.loader import validate
from mjcf.model.measure import compare_geometry, measure_geometry
from mjcf.recognition.recognise import recognise
from sim_validate.validate import validate_file
from tests import recut

# [m]: recognised parameters against the analytic chain the model was written from.
# Measured: at most 7.8e-16 m over the 18 variants (round-off of the body frames' sums).
SAME_TOL = 1e-12

LOOPS = {
    "four-bar": recut.four_bar(0.5, 0.2, 0.6, 0.4, 1.0),
    "slider-crank": recut.slider_crank(0.2, 0.6, 0.05, 0.55),
    "cylinder-crank": recut.cylinder_crank(0.5, 0.3, 0.05, 0.4),
}
CASES = [
    pytest.param(kind, cut, form, id=f"{kind}-cut-{loop.pins[cut].name}-{form}")
    for kind, loop in LOOPS.items()
    for cut in loop.hinge_cuts()
    for form in ("site", "body")
]
STROKE = (-0.05, 0.05)  # the servo's ctrlrange about qpos0 [rad or m]


def _xml(kind: str, cut: int, form: str) -> str:
    return recut.write(LOOPS[kind], cut, form=form, ctrlrange=STROKE)


@pytest.mark.parametrize(("kind", "cut", "form"), CASES)
def test_every_cut_is_measured_alike(kind: str, cut: int, form: str) -> None:
    loop = LOOPS[kind]
    rec = recognise(mujoco.MjSpec.from_string(_xml(kind, cut, form)))
    assert rec.unrecognised == () and (rec.mobility, rec.expected_mobility) == (1, 1)
    (chain,) = rec.chains
    assert chain.kind == kind
    for key, value in loop.chain.parameters().items():
        assert abs(chain.parameters[key] - value) <= SAME_TOL, key
    assert abs(chain.metadata.initial_input - loop.x0) <= SAME_TOL
    assert chain.metadata.loops[0].point == loop.pins[cut].name
    loaded = validate(rec.model, path=kind, metadata=chain.metadata)
    measured = measure_geometry(loaded)
    assert compare_geometry(chain.metadata, measured) == []
    for key, value in loop.chain.parameters().items():
        assert abs(measured.parameters[key] - value) <= SAME_TOL, key


@pytest.mark.parametrize(("kind", "cut", "form"), CASES)
def test_every_cut_is_judged(tmp_path: Path, kind: str, cut: int, form: str) -> None:
    path = tmp_path / "model.xml"
    path.write_text(_xml(kind, cut, form))
    (report,) = validate_file(path, drawing=False)
    failed = {k: v.findings for k, v in report.verdicts.items() if not v.passed}
    assert report.passed, failed
    if LOOPS[kind].pins[cut].name == "R":  # the crank hinged on the piston, cut at ground
        assert any("cannot be driven alone" in note for note in report.notes)
