"""The rerun recorder writes one valid .rrd per model with every expected entity, cheaply;
and the atomic writer it relies on never leaves half a file under the final name.

Recordings are read back with the `rerun` CLI that ships with rerun-sdk (next to
sys.executable): `rerun rrd verify FILE` and `rerun rrd stats FILE` / `rerun rrd print`.
The CLI runs with XDG_CONFIG_HOME in a temporary directory where `rerun analytics disable`
was run first: no first-use notice, and the user's own rerun configuration is untouched.
"""

from __future__ import annotations

import dataclasses
import os
import re
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from conftest import read_recording

from analytic.errors import SimValidateError
from mjcf.io.atomic import (
    OutputError,
    atomic_path,
    check_output_dir,
    temp_name_glob,
    write_bytes,
    write_text,
)
from sim_validate.harness.trace import RateTrace, Trace
from sim_validate.report import recorder
from sim_validate.report.recorder import write_recording

RERUN = Path(sys.executable).parent / "rerun"
# Positions are sent as float32: 6e-8 relative, metre-scale synthetic mechanisms.
FLOAT32 = 1e-6  # [m]


def synthetic_trace(
    n: int = 300, *, scenario: str = "stroke", outputs: int = 2, frames: int = 30, seed: int = 0
) -> Trace:
    """A slider-crank-like trace: crank O-A (r = 0.2 m), rod A-B (0.5 m), two outputs,
    samples excluded where the crank rate passes through zero."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 2.0, n)
    theta = 0.3 + 2.5 * np.sin(np.pi * t)
    r, rod = 0.2, 0.5
    xb = r * np.cos(theta) + np.sqrt(rod**2 - (r * np.sin(theta)) ** 2)
    w = np.gradient(theta, t)
    rates = []
    for k in range(outputs):
        sim = w * (k + 1)
        pred = sim + 1e-6 * rng.standard_normal(n)
        err = (sim - pred) / np.abs(sim).max()
        rates.append(RateTrace(f"theta{k + 2}", f"joint{k}", "rad/s", sim, pred, err))
    excluded = np.abs(np.cos(np.pi * t)) < 0.05
    fi = np.linspace(0, n - 1, frames).astype(int)
    points = {
        "O": np.zeros((frames, 2)),
        "A": np.column_stack([r * np.cos(theta[fi]), r * np.sin(theta[fi])]),
        "B": np.column_stack([xb[fi], np.zeros(frames)]),
    }
    return Trace(
        name="cylinder-crank",
        scenario=scenario,
        time=t,
        input_name="s",
        input_unit="m",
        x=xb,
        xdot=np.gradient(xb, t),
        rates=tuple(rates),
        residual=1e-7 * rng.random(n),
        excluded=excluded,
        frame_time=t[fi],
        points=points,
        links=(("O", "A"), ("A", "B")),
    )


def two_scenarios(n: int = 300, outputs: int = 2, frames: int = 30) -> list[Trace]:
    return [
        synthetic_trace(n, outputs=outputs, frames=frames),
        synthetic_trace(n, scenario="dead-centre", outputs=outputs, frames=frames, seed=1),
    ]


def expected_entities(t: Trace, singular: int, *, tolerance: bool = False) -> set[str]:
    s = f"/{t.scenario}"
    out = {f"{s}/input/x", f"{s}/input/xdot", f"{s}/residual", f"{s}/verdicts"}
    out |= {f"{s}/mechanism/links", f"{s}/mechanism/pins"}
    out |= {f"{s}/input/singular/{i}" for i in range(singular)}
    for r in t.rates:
        out |= {f"{s}/rate/{r.coordinate}", f"{s}/error/{r.coordinate}"}
    if tolerance:  # only with a report: the line and the bars of unjudged samples on it
        out.add(f"{s}/error/tolerance")
        if t.excluded.any():
            out.add(f"{s}/error/singular")
        if t.settling is not None and t.settling.any():
            out.add(f"{s}/error/settling")
    return out


@pytest.fixture(scope="module")
def rerun_cli(tmp_path_factory: pytest.TempPathFactory) -> Callable[..., str]:
    """Run `rerun ARGS...`, assert exit 0, return stdout."""
    assert RERUN.exists(), f"rerun CLI not found next to {sys.executable}"
    env = dict(os.environ, XDG_CONFIG_HOME=str(tmp_path_factory.mktemp("rerun-config")))
    subprocess.run([RERUN, "analytics", "disable"], env=env, capture_output=True, check=True)

    def run(*args: str | Path) -> str:
        out = subprocess.run([RERUN, *args], env=env, capture_output=True, text=True)
        assert out.returncode == 0, f"rerun {args} exited {out.returncode}: {out.stderr}"
        return out.stdout

    return run


def stats_entities(stats: str) -> set[str]:
    """Entity paths of the 'Num chunks per entity' section of `rerun rrd stats`."""
    section = stats.split("Num chunks per entity", 1)[1].split("\n\n", 1)[0]
    return set(re.findall(r"^(/\S*): \d+", section, flags=re.MULTILINE))


def no_temp_files(directory: Path) -> bool:
    return not [p for p in directory.iterdir() if ".tmp-" in p.name]


# --- the recording ------------------------------------------------------------------------


def test_recording_verifies_and_holds_every_entity(
    tmp_path: Path, rerun_cli: Callable[..., str]
) -> None:
    stroke, dead = two_scenarios()
    # The dead-centre run is driven in another coordinate: no singular-input lines there.
    traces = [stroke, dataclasses.replace(dead, input_name="theta2", input_unit="rad")]
    path = tmp_path / "cylinder-crank.rrd"
    info = write_recording(path, traces, singular_inputs={"dead centre": 0.3, "limit": 0.7})
    assert info.path == path and info.values > 0
    assert path.stat().st_size > 0
    assert no_temp_files(tmp_path)

    rerun_cli("rrd", "verify", path)
    entities = stats_entities(rerun_cli("rrd", "stats", path))
    data = {e for e in entities if e.startswith(("/stroke/", "/dead-centre/"))}
    assert data == expected_entities(traces[0], 2) | expected_entities(traces[1], 0)
    # The default blueprint went in with the data.
    assert {"/viewport", "/time_panel"} <= entities


def test_report_adds_the_tolerance_line_and_unjudged_bars(
    tmp_path: Path, rerun_cli: Callable[..., str]
) -> None:
    """With a report, each scenario's error plot gets its verdict's tolerance line and the
    settling / singular bars; the panel lists that scenario's verdicts only."""
    stroke, dead = two_scenarios()
    stroke = dataclasses.replace(stroke, settling=stroke.time < 0.02)
    report = {
        "name": "cylinder-crank",
        "passed": False,
        "verdicts": {
            "geometry": {"passed": True, "error": 1e-16, "tolerance": 1e-9, "unit": "m"},
            "dynamics": {
                "passed": False,
                "error": 5.4e-2,
                "tolerance": 1e-4,
                "unit": "relative",
                "findings": ["too soft"],
                "cause": "compliance",
                "coverage": {"stroke_fraction": 0.97, "judged_samples": 1960},
            },
            "dead-centre": {"passed": True, "error": 3e-6, "tolerance": 2e-4, "unit": "relative"},
        },
    }
    path = tmp_path / "r.rrd"
    write_recording(path, [stroke, dead], report=report)
    entities = stats_entities(rerun_cli("rrd", "stats", path))
    data = {e for e in entities if e.startswith(("/stroke/", "/dead-centre/"))}
    expected = expected_entities(stroke, 0, tolerance=True)
    assert data == expected | expected_entities(dead, 0, tolerance=True)
    rec = read_recording(path)
    (text,) = rec["/stroke/verdicts"]["TextDocument:text"]
    assert "# cylinder-crank: FAIL (dynamics)" in text[0]
    assert "| dynamics | **FAIL** | 0.054 | 0.0001 | relative | compliance | " in text[0]
    assert "stroke_fraction 0.97, judged_samples 1960" in text[0] and "- too soft" in text[0]
    assert "dead-centre" not in text[0].split("\n", 1)[1]  # not a verdict of this scenario
    dead_tol = np.ravel(rec["/dead-centre/error/tolerance"]["Scalars:scalars"])
    assert np.allclose(dead_tol, np.log10(2e-4))  # the dead-centre's own tolerance
    bar = np.ravel(np.array(rec["/stroke/error/settling"]["Scalars:scalars"], dtype=float))
    assert np.array_equal(np.isfinite(bar), stroke.time < 0.02)


def test_mechanism_is_drawn_with_up_up(tmp_path: Path, rerun_cli: Callable[..., str]) -> None:
    t = synthetic_trace(n=20, outputs=1, frames=2)
    a = np.array([[0.25, 0.375], [0.25, 0.375]])  # exact in float32
    t = dataclasses.replace(t, points={**t.points, "A": a})
    path = tmp_path / "m.rrd"
    write_recording(path, [t])
    printed = rerun_cli("rrd", "print", "-vvv", path)
    assert "[0.25, -0.375]" in printed  # rerun's 2-D y points down: the plane's y is negated
    assert "[0.25, 0.375]" not in printed


def test_every_frame_and_sample_is_the_traces_own(tmp_path: Path) -> None:
    """Read back, each drawn frame holds that frame's link ends and pins (not the first
    frame's), at its own time, and each series the trace's samples: a recording of a
    mechanism that does not move, or of other values, fails here."""
    t = synthetic_trace(n=300, outputs=2, frames=30)
    t = dataclasses.replace(t, pins={"O": "O", "A": "A", "B": "B"})
    path = tmp_path / "r.rrd"
    info = write_recording(path, [t])
    assert info.values > t.time.size * (2 * len(t.rates) + 3)  # every series at every sample
    rec = read_recording(path)
    flip = np.array([1.0, -1.0])  # rerun's 2-D y points down
    links = rec["/stroke/mechanism/links"]
    # Times are stored as whole nanoseconds (truncated): within 1 ns of the frame's.
    np.testing.assert_allclose(np.array(links["time"]) * 1e-9, t.frame_time, rtol=0, atol=1e-9)
    assert np.ptp(t.points["A"], axis=0).min() > 0.1  # the synthetic crank tip moves
    for f, frame in enumerate(links["LineStrips2D:strips"]):
        drawn = [np.array(strip, dtype=float) * flip for strip in frame]
        expected = [np.stack([t.points[p][f] for p in link]) for link in t.links]
        np.testing.assert_allclose(drawn, expected, atol=FLOAT32)
    pins = rec["/stroke/mechanism/pins"]
    for f, xy in enumerate(pins["Points2D:positions"]):
        expected = np.stack([t.points[p][f] for p in pins["Points2D:labels"][0]])
        np.testing.assert_allclose(np.array(xy, dtype=float) * flip, expected, atol=FLOAT32)
    series = {"input/x": t.x[:, None], "input/xdot": t.xdot[:, None]}
    series["residual"] = np.log10(t.residual)[:, None]  # drawn on a log axis
    series |= {f"rate/{r.coordinate}": np.column_stack([r.predicted, r.simulated]) for r in t.rates}
    for entity, values in series.items():
        got = np.array(rec[f"/stroke/{entity}"]["Scalars:scalars"], dtype=float)
        np.testing.assert_allclose(got, values, rtol=1e-12, err_msg=entity)


def test_failure_midway_leaves_the_existing_recording(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = tmp_path / "r.rrd"
    path.write_bytes(b"previous run")
    real = recorder._send_scenario
    calls = 0

    def flaky(rec: object, t: Trace, *args: object) -> int:
        nonlocal calls
        calls += 1
        if calls == 2:  # after one scenario was sent in full
            raise KeyboardInterrupt
        return real(rec, t, *args)  # type: ignore[arg-type]

    monkeypatch.setattr(recorder, "_send_scenario", flaky)
    with pytest.raises(KeyboardInterrupt):
        write_recording(path, two_scenarios())
    assert path.read_bytes() == b"previous run"
    assert no_temp_files(tmp_path)


def _bad(**changes: object) -> list[Trace]:
    return [dataclasses.replace(synthetic_trace(), **changes)]  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("traces", "match"),
    [
        ([], "at least one trace"),
        ([synthetic_trace(), dataclasses.replace(synthetic_trace(), name="x")], "one recording"),
        ([synthetic_trace(), synthetic_trace()], "unique"),
        (_bad(x=np.zeros(3)), r"x has shape \(3,\)"),
        (_bad(links=(("O", "Z"),)), "link point 'Z' not in points"),
        (_bad(links=(("O",),)), "at least two points"),
    ],
    ids=["empty", "two-models", "same-scenario", "short-x", "unknown-point", "one-point-link"],
)
def test_bad_traces_are_refused(tmp_path: Path, traces: list[Trace], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        write_recording(tmp_path / "r.rrd", traces)
    assert list(tmp_path.iterdir()) == []


def test_missing_directory_is_an_output_error(tmp_path: Path) -> None:
    missing = tmp_path / "nope"
    with pytest.raises(OutputError, match=r"'.*nope' does not exist; create it \(mkdir -p"):
        write_recording(missing / "r.rrd", [synthetic_trace()])


# --- atomic writes --------------------------------------------------------------------------


def test_write_text_and_bytes(tmp_path: Path) -> None:
    assert write_text(tmp_path / "a.txt", "héllo\n").read_text(encoding="utf-8") == "héllo\n"
    assert write_bytes(tmp_path / "b.bin", b"\x00\x01").read_bytes() == b"\x00\x01"
    write_text(tmp_path / "a.txt", "again")  # replaces
    assert (tmp_path / "a.txt").read_text() == "again"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.txt", "b.bin"]


def test_files_get_the_usual_mode(tmp_path: Path) -> None:
    old = os.umask(0o022)
    try:
        write_text(tmp_path / "a.txt", "x")
        with atomic_path(tmp_path / "b.png") as tmp:
            tmp.write_bytes(b"x")
    finally:
        os.umask(old)
    assert (tmp_path / "a.txt").stat().st_mode & 0o777 == 0o644
    assert (tmp_path / "b.png").stat().st_mode & 0o777 == 0o644


def test_temp_name_differs_and_keeps_suffix(tmp_path: Path) -> None:
    target = tmp_path / "plot.png"
    with atomic_path(target) as tmp:
        assert tmp.parent == tmp_path
        assert tmp.name != target.name and tmp.name.startswith(".plot.tmp-")
        assert tmp.suffix == ".png" and tmp.match(temp_name_glob(target))
        assert not target.exists()
        tmp.write_bytes(b"png")
    assert target.read_bytes() == b"png"
    assert no_temp_files(tmp_path)


@pytest.mark.parametrize("exc", [RuntimeError, KeyboardInterrupt])
def test_exception_midway_keeps_the_old_file(tmp_path: Path, exc: type[BaseException]) -> None:
    target = tmp_path / "out.txt"
    with pytest.raises(exc), atomic_path(target) as tmp:
        tmp.write_text("half")
        raise exc
    assert not target.exists()
    assert no_temp_files(tmp_path)

    target.write_text("old")
    with pytest.raises(exc), atomic_path(target) as tmp:
        tmp.write_text("half")
        raise exc
    assert target.read_text() == "old"
    assert no_temp_files(tmp_path)


def test_write_bytes_failing_midway_keeps_the_old_file(tmp_path: Path) -> None:
    target = tmp_path / "out.bin"
    target.write_bytes(b"old")
    with pytest.raises(TypeError):
        write_bytes(target, "not bytes")  # type: ignore[arg-type]
    assert target.read_bytes() == b"old"
    assert no_temp_files(tmp_path)


def test_writer_that_leaves_no_file(tmp_path: Path) -> None:
    target = tmp_path / "out.rrd"
    with pytest.raises(OutputError, match="nothing was written"), atomic_path(target) as tmp:
        tmp.unlink()
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda d: d / "missing", r"does not exist; create it \(mkdir -p '.*missing'\)"),
        (lambda d: (d / "f").touch() or d / "f", "is not a directory"),
    ],
    ids=["missing", "a-file"],
)
def test_check_output_dir(tmp_path: Path, make: Callable[[Path], Path], match: str) -> None:
    bad = make(tmp_path)
    with pytest.raises(OutputError, match=match) as info:
        check_output_dir(bad)
    assert str(bad) in str(info.value)
    assert isinstance(info.value, SimValidateError)
    with pytest.raises(OutputError, match=match):
        write_text(bad / "x.txt", "x")
    assert check_output_dir(tmp_path) == tmp_path


def test_target_that_is_a_directory(tmp_path: Path) -> None:
    (tmp_path / "out.png").mkdir()
    with pytest.raises(OutputError, match="a directory has that name"):
        write_bytes(tmp_path / "out.png", b"x")
    assert no_temp_files(tmp_path)


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write anywhere")
def test_unwritable_directory(tmp_path: Path) -> None:
    ro = tmp_path / "ro"
    ro.mkdir(mode=0o555)
    with pytest.raises(OutputError, match=r"is not writable; fix its permissions"):
        check_output_dir(ro)
