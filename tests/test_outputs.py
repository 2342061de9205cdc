"""The parallel output writer of `sim-validate run`: files written beside the simulation,
the summary naming only complete files, and no output lost when a worker dies."""

from __future__ import annotations

import json
import os
import signal
from pathlib import Path

from mjcf.bundled import bundled_path
from sim_validate.harness.scenario import Scenario
from sim_validate.runtime.outputs import OutputWriter
from sim_validate.runtime.runner import ModelRef, run_models

SHORT = Scenario(duration=0.5)


def _refs() -> list[ModelRef]:
    return [ModelRef(n, bundled_path(n)) for n in ("four-bar", "slider-crank")]


def test_run_writes_every_output_and_the_summary_names_them(tmp_path: Path) -> None:
    reports = run_models(_refs(), scenario=SHORT, out=tmp_path, writer=OutputWriter())
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert [m["name"] for m in summary["models"]] == ["four-bar", "slider-crank"]
    for report, entry in zip(reports, summary["models"], strict=True):
        assert report.outputs == entry["outputs"]
        for path in report.outputs.values():
            assert Path(path).stat().st_size > 0


def test_a_dead_worker_loses_no_output(tmp_path: Path) -> None:
    writer = OutputWriter()
    for worker in (writer._rrd, writer._png):
        worker.pool.submit(int).result()  # the worker is up
        for pid in list(worker.pool._processes):  # type: ignore[union-attr]
            os.kill(pid, signal.SIGKILL)
    reports = run_models(_refs(), scenario=SHORT, out=tmp_path, writer=writer)
    for report in reports:
        assert Path(report.outputs["recording"]).read_bytes()
        assert Path(report.outputs["plot"]).read_bytes().startswith(b"\x89PNG")
