"""One pipeline core: `validate_model`, the sweep and the bench all go through
`sim_validate.verdicts.pipeline.judge`, every path runs the pre-checks, and a model file is read
once."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import mujoco
import pytest

from mjcf.bundled import BUNDLED, bundled_path
from mjcf.errors import ModelGeometryError
from mjcf.model import loader
from sim_validate.harness import subject
from sim_validate.harness.scenario import Scenario
from sim_validate.studies.bench import run_bench
from sim_validate.studies.designs import draw_designs
from sim_validate.studies.sweep import evaluate_designs
from sim_validate.validate import validate_model
from sim_validate.verdicts import pipeline

SHORT = Scenario(duration=0.3)


@pytest.fixture
def judged(monkeypatch: pytest.MonkeyPatch) -> list[int]:
    """Counts the subjects `pipeline.judge` is called with, call by call."""
    calls: list[int] = []
    real = pipeline.judge

    def spy(subjects: Sequence[subject.Subject], *args: Any, **kwargs: Any) -> Any:
        calls.append(len(subjects))
        return real(subjects, *args, **kwargs)

    monkeypatch.setattr(pipeline, "judge", spy)
    return calls


def test_validate_model_goes_through_the_core(judged: list[int]) -> None:
    report = validate_model(bundled_path("four-bar"), scenario=SHORT)
    assert judged == [1]
    assert report.passed


def test_sweep_goes_through_the_core(judged: list[int]) -> None:
    designs = list(draw_designs("slider-crank", 3, seed=5))
    results = evaluate_designs(designs, SHORT)
    assert judged == [3]  # one batch
    assert all(r.passed for r in results)


def test_bench_times_the_core(judged: list[int]) -> None:
    run_bench("four-bar", repeat=1, scenario=SHORT)
    assert judged and set(judged) == {1}


def test_sweep_runs_the_pre_checks(monkeypatch: pytest.MonkeyPatch) -> None:
    def refuse(*args: Any, **kwargs: Any) -> None:
        raise ModelGeometryError("loop 'loop_B' does not close at the initial pose")

    monkeypatch.setattr(subject, "_check_assembled", refuse)
    (result,) = evaluate_designs(list(draw_designs("four-bar", 1, seed=5)), SHORT)
    assert not result.passed
    assert "does not close at the initial pose" in result.failure


def test_a_model_file_is_read_and_compiled_once(monkeypatch: pytest.MonkeyPatch) -> None:
    """One parse of the file (MjSpec.from_file) and one compile of it with the sensors;
    the dead-centre scenario compiles its own copy of the spec (a servo on the crank)."""
    parses: list[str] = []
    real = loader.mujoco.MjSpec.from_file

    def counting(path: str, *args: Any, **kwargs: Any) -> mujoco.MjSpec:
        parses.append(path)
        return real(path, *args, **kwargs)

    monkeypatch.setattr(loader.mujoco.MjSpec, "from_file", staticmethod(counting))
    monkeypatch.setattr(
        loader.mujoco.MjModel,
        "from_xml_path",
        staticmethod(lambda *a, **k: pytest.fail("the file was compiled a second time")),
    )
    validate_model(bundled_path("cylinder-crank"), scenario=SHORT)
    assert parses == [str(bundled_path("cylinder-crank"))]


def test_every_bundled_model_is_judged_by_its_record(tmp_path: Path) -> None:
    """The extra scenarios come from the kind's record: the cylinder crank's dead-centre
    run, and nothing more for the others."""
    for name, model in BUNDLED.items():
        report = validate_model(model.path, scenario=SHORT)
        extra = set(report.verdicts) - {"geometry", "kinematics", "dynamics"}
        assert extra == set(subject.kind_record(model.kind).scenarios), name
