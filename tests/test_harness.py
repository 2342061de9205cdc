"""The harness end to end: correct models pass every verdict, broken copies fail the
right one, and the outputs (summary, recording, PNG) are what the issue promises."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from analytic.cylinder_crank import CylinderCrank
from analytic.four_bar import FourBar
from mjcf.build.builder import new_model
from mjcf.bundled import BUNDLED, bundled_path
from sim_validate.cli import main as cli
from sim_validate.errors import UsageError
from sim_validate.harness import subject
from sim_validate.validate import validate_model

RERUN = Path(sys.executable).parent / "rerun"

# Floors measured on the bundled models (`sim-validate run`, dt = 1 ms, gravity on); the
# tests hold the models to these, a decade under the verdict tolerances, so that a change
# that erodes the resolving power shows before a verdict flips.
FLOOR = {"geometry": 1e-14, "kinematics": 1e-13, "dynamics": 1e-5, "dead-centre": 1e-5}


@pytest.fixture(scope="module")
def bundled_reports(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    out = tmp_path_factory.mktemp("out")
    return {name: validate_model(bundled_path(name), out=out, name=name) for name in BUNDLED}


@pytest.mark.parametrize("name", list(BUNDLED))
def test_bundled_model_passes_every_verdict_at_its_floor(
    name: str, bundled_reports: dict[str, Any]
) -> None:
    report = bundled_reports[name]
    assert report.passed, report.explain()
    for key, verdict in report.verdicts.items():
        assert verdict.error <= FLOOR[key], (key, verdict.error)
        assert FLOOR[key] < verdict.tolerance


def test_cylinder_crank_runs_the_dead_centre_scenario(bundled_reports: dict[str, Any]) -> None:
    dc = bundled_reports["cylinder-crank"].verdicts["dead-centre"]
    assert dc.passed and dc.details["reversals"] == 1
    assert abs(dc.details["reversal_time"] - dc.details["crossing_time"]) < 1e-3


@pytest.mark.parametrize("name", list(BUNDLED))
def test_outputs_are_written_and_recordings_verify(
    name: str, bundled_reports: dict[str, Any]
) -> None:
    report = bundled_reports[name]
    png = Path(report.outputs["plot"]).read_bytes()
    assert png.startswith(b"\x89PNG\r\n\x1a\n") and len(png) > 1000
    rrd = report.outputs["recording"]
    assert subprocess.run([str(RERUN), "rrd", "verify", rrd], capture_output=True).returncode == 0
    stats = subprocess.run([str(RERUN), "rrd", "stats", rrd], capture_output=True, text=True).stdout
    for entity in (
        "/stroke/input/x",
        "/stroke/input/xdot",
        "/stroke/residual",
        "/stroke/mechanism/links",
    ):
        assert entity in stats
    primary = report.traces[0].rates[0].coordinate
    assert f"/stroke/rate/{primary}" in stats and f"/stroke/error/{primary}" in stats


# --- broken copies --------------------------------------------------------------------


def _set_numeric(xml: str, field: str, value: str) -> str:
    pattern = rf'(<numeric name="sim_validate:{re.escape(field)}" size="\d+" data=")[^"]*(")'
    new, n = re.subn(pattern, rf"\g<1>{value}\g<2>", xml)
    assert n == 1, field
    return new


def _crank_copy(tmp_path: Path, xml: str, name: str) -> Path:
    path = tmp_path / f"{name}.xml"
    path.write_text(xml)
    return path


def _built_crank(**changes: Any) -> str:
    b = BUNDLED["cylinder-crank"]
    params = {**b.parameters, **changes.pop("parameters", {})}
    return new_model(
        "cylinder-crank", params, branch=changes.get("branch", b.branch), stroke=b.stroke
    ).xml()


def _failed(report: Any) -> set[str]:
    return {v.name for v in report.failed()}


def test_link_one_percent_too_long_fails_geometry(tmp_path: Path) -> None:
    xml = _set_numeric(_built_crank(parameters={"l2": 0.303}), "parameter:l2", "0.3")
    report = validate_model(_crank_copy(tmp_path, xml, "long_crank"))
    assert "geometry" in _failed(report)
    assert any(
        "l2: declared 0.3 m, the model has 0.303" in f for f in report.verdicts["geometry"].findings
    )


def test_offset_sign_flipped_fails_geometry(tmp_path: Path) -> None:
    xml = _set_numeric(_built_crank(parameters={"e": -0.05}), "parameter:e", "0.05")
    report = validate_model(_crank_copy(tmp_path, xml, "flipped_offset"))
    assert "geometry" in _failed(report)
    assert any(
        f.startswith("e: declared 0.05 m, the model has -0.05")
        for f in report.verdicts["geometry"].findings
    )


def test_model_on_the_other_branch_fails_geometry_and_dynamics(tmp_path: Path) -> None:
    xml = _set_numeric(_built_crank(branch=-1), "branch", "1")
    report = validate_model(_crank_copy(tmp_path, xml, "other_branch"))
    assert {"geometry", "dynamics"} <= _failed(report)
    assert any("assembled on branch -1" in f for f in report.verdicts["geometry"].findings)


class SlippedCylinderCrank(CylinderCrank):
    """The transcript's differentiation slip carried through: a stray factor s, so
    J = 1 / (l1 l2 sin theta2) instead of s / (l1 l2 sin theta2)."""

    def jacobian(self, x: Any, *, branch: int) -> dict[str, Any]:
        jac = super().jacobian(x, branch=branch)
        return {**jac, "theta2": jac["theta2"] / np.asarray(x)}


def test_jacobian_with_a_slip_fails_kinematics_and_dynamics_not_geometry() -> None:
    b = BUNDLED["cylinder-crank"]
    slipped = SlippedCylinderCrank(**b.parameters)
    report = validate_model(bundled_path("cylinder-crank"), chain=slipped)
    assert _failed(report) >= {"kinematics", "dynamics"}
    assert report.verdicts["geometry"].passed


def test_every_kind_of_analytic_chain_is_taken_as_the_chain_argument() -> None:
    # The API once asked for a `J` method, which only the cylinder crank has: a FourBar passed
    # as `chain=` was refused as "not an analytic chain".
    b = BUNDLED["four-bar"]
    report = validate_model(bundled_path("four-bar"), chain=FourBar(**b.parameters))
    assert report.passed, report.explain()
    with pytest.raises(UsageError, match="chain must be an analytic chain"):
        validate_model(bundled_path("four-bar"), chain="four-bar")  # type: ignore[arg-type]


def test_check_exits_1_on_a_jacobian_slip(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setattr(subject, "make_chain", lambda kind, p: SlippedCylinderCrank(**p))
    code = cli.main(["check", str(bundled_path("cylinder-crank")), "--out", str(tmp_path)])
    assert code == 1


def test_default_softness_fails_dynamics_only_and_does_not_converge(tmp_path: Path) -> None:
    xml = bundled_path("cylinder-crank").read_text()
    soft, n = re.subn(r"<equality solref=\"[^\"]*\" solimp=\"[^\"]*\"/>", "<equality/>", xml)
    assert n == 1
    report = validate_model(_crank_copy(tmp_path, soft, "soft_loop"))
    assert _failed(report) == {"dynamics", "dead-centre"} or _failed(report) == {"dynamics"}
    assert report.verdicts["kinematics"].passed and report.verdicts["geometry"].passed
    dyn = report.verdicts["dynamics"]
    assert dyn.details["order"] < 0.5
    assert dyn.cause == "compliance"
    assert any("constraint compliance" in f for f in dyn.findings)


@pytest.mark.parametrize(
    "broken",
    [
        pytest.param(
            lambda: _set_numeric(_built_crank(parameters={"l2": 0.303}), "parameter:l2", "0.3"),
            id="long-link",
        ),
        pytest.param(
            lambda: _set_numeric(_built_crank(branch=-1), "branch", "1"), id="other-branch"
        ),
    ],
)
def test_check_cli_says_what_is_wrong_and_exits_1(broken: Any, tmp_path: Path) -> None:
    path = _crank_copy(tmp_path, broken(), "broken")
    out = subprocess.run(
        [sys.executable, "-m", "sim_validate.cli.main", "check", str(path), "--out", str(tmp_path)],
        capture_output=True,
        text=True,
    )
    assert out.returncode == 1, out.stderr
    assert "does NOT reproduce" in out.stdout and "geometry failed" in out.stdout
    assert "Traceback" not in out.stderr


def test_run_json_matches_the_schema(tmp_path: Path) -> None:
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "sim_validate.cli.main",
            "run",
            "four-bar",
            "--json",
            "--out",
            str(tmp_path),
        ],
        capture_output=True,
        text=True,
    )
    assert out.returncode == 0, out.stderr
    doc = json.loads(out.stdout)
    assert doc == json.loads((tmp_path / "summary.json").read_text())
    (model,) = doc["models"]
    assert {"name", "path", "passed", "verdicts", "order", "excluded_singular_samples"} <= set(
        model
    )
    for key in ("geometry", "kinematics", "dynamics"):
        assert {"passed", "error", "tolerance"} <= set(model["verdicts"][key])
    assert doc["scenario"] == {"duration": 2.0, "timestep": None, "target": None, "gravity": True}
    for v in model["verdicts"].values():
        assert {"cause", "coverage"} <= set(v) and v["coverage"]["judged_samples"] > 0
    assert model["verdicts"]["dynamics"]["timestep"] == 0.001  # the model's own
    assert model["verdicts"]["dynamics"]["tracking"]["relative"] < 0.05
