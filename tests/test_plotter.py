"""The PNG plotter writes a real PNG per model, atomically, whatever the layout."""

from __future__ import annotations

import dataclasses
import subprocess
import sys
from pathlib import Path

import pytest
from test_recorder import no_temp_files, synthetic_trace, two_scenarios

from mjcf.io.atomic import OutputError
from sim_validate.report import plotter
from sim_validate.report.plotter import write_plot

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def assert_png(path: Path) -> None:
    data = path.read_bytes()
    assert len(data) > 1000
    assert data.startswith(PNG_SIGNATURE)


def test_writes_a_png(tmp_path: Path) -> None:
    path = tmp_path / "cylinder-crank.png"
    assert write_plot(path, two_scenarios()) == path
    assert_png(path)
    assert no_temp_files(tmp_path)


def test_layouts_change_between_calls(tmp_path: Path) -> None:
    """The figure reused for a layout takes any later traces: fewer outputs in one scenario,
    no excluded samples, one scenario only."""
    one = synthetic_trace(outputs=1, scenario="dead-centre")
    calm = dataclasses.replace(synthetic_trace(outputs=3), excluded=one.excluded & False)
    for i, traces in enumerate([[calm, one], [synthetic_trace(outputs=1)], two_scenarios()]):
        write_plot(tmp_path / f"p{i}.png", traces)
        assert_png(tmp_path / f"p{i}.png")
    assert no_temp_files(tmp_path)


def test_failure_midway_keeps_the_old_png(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    path = tmp_path / "p.png"
    path.write_bytes(b"previous run")
    traces = two_scenarios()
    write_plot(tmp_path / "warm.png", traces)  # build the canvas for this layout
    canvas = plotter._cache.canvases[len(traces)]  # the cache key: scenarios per plot

    def broken(*args: object, **kw: object) -> None:
        Path(str(args[0])).write_bytes(b"half a png")
        raise KeyboardInterrupt

    monkeypatch.setattr(canvas.fig, "savefig", broken)
    with pytest.raises(KeyboardInterrupt):
        write_plot(path, traces)
    assert path.read_bytes() == b"previous run"
    assert no_temp_files(tmp_path)


def test_missing_directory(tmp_path: Path) -> None:
    with pytest.raises(OutputError, match="does not exist"):
        write_plot(tmp_path / "nope" / "p.png", two_scenarios())


@pytest.mark.parametrize(
    ("traces", "match"),
    [
        ([], "at least one trace"),
        ([synthetic_trace(), dataclasses.replace(synthetic_trace(), name="x")], "one plot"),
        ([synthetic_trace(outputs=0)], "no output rates"),
    ],
    ids=["empty", "two-models", "no-outputs"],
)
def test_bad_traces_are_refused(tmp_path: Path, traces: list[object], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        write_plot(tmp_path / "p.png", traces)  # type: ignore[arg-type]


def test_importing_the_plotter_does_not_import_matplotlib() -> None:
    code = (
        "import sys, sim_validate.report.plotter, sim_validate.report.recorder; "
        "print('matplotlib' in sys.modules, 'rerun' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "False"]


def test_headline_and_tolerance_follow_the_report(tmp_path: Path) -> None:
    """PASS in green with each verdict's line; no report: no tolerance line, says so."""
    traces = two_scenarios()
    report = {
        "passed": True,
        "verdicts": {
            "dynamics": {"passed": True, "error": 6e-6, "tolerance": 1e-4, "unit": "relative"},
            "dead-centre": {"passed": True, "error": 3e-6, "tolerance": 2e-4, "unit": "relative"},
        },
    }
    write_plot(tmp_path / "p.png", traces, report=report)
    canvas = plotter._cache.canvases[2]
    assert canvas.title.get_text() == "cylinder-crank: PASS"
    assert canvas.title.get_color() == plotter.PASS_GREEN
    header = [t.get_text() for t in canvas.header]
    assert header[0].startswith("PASS  dynamics") and "6e-06 <= tolerance 0.0001" in header[0]
    assert [list(t.get_ydata()) for t in canvas.tolerance] == [[1e-4, 1e-4], [2e-4, 2e-4]]
    write_plot(tmp_path / "q.png", traces)
    assert canvas.title.get_text() == "cylinder-crank: no verdicts given"
    assert not any(t.get_visible() for t in canvas.tolerance)
    assert_png(tmp_path / "q.png")


def test_error_axis_rescales_for_each_model(tmp_path: Path) -> None:
    """The figure is reused: a model whose errors are a thousand times larger than the
    previous one's must still have all of them inside the log axis."""
    small = synthetic_trace()
    big = dataclasses.replace(
        small,
        rates=tuple(dataclasses.replace(r, error=r.error * 0 + 5e-3) for r in small.rates),
    )
    report = {
        "passed": True,
        "verdicts": {
            "dynamics": {"passed": True, "error": 1e-6, "tolerance": 1e-4, "unit": "relative"}
        },
    }
    write_plot(tmp_path / "a.png", [small], report=report)
    write_plot(tmp_path / "b.png", [big], report=report)
    lo, hi = plotter._cache.canvases[1].axes[1, 0].get_ylim()
    assert lo < 1e-4 and hi >= 5e-3
