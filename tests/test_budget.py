"""The memory budget (issue 22, item 6) counts every process of the command, and its
estimate is checked against the peak measured over the whole process tree."""

from __future__ import annotations

import subprocess
import time
from pathlib import Path

import pytest
from conftest import CLI, cli_env, descendants, run_main

from sim_validate.harness.scenario import Scenario
from sim_validate.runtime.budget import OUTPUT_WRITERS, check_budget

# The measured run: one model (two held with the writers' copy) for 100 s at 1 ms.
DURATION = 100.0
# The estimate may sit above the measured peak, but not by more than this factor: an
# estimate that covers any run by being huge would refuse runs that fit (measured here:
# 763 MB against an estimate of 900 MB at 150 s, x1.18).
MAX_OVERESTIMATE = 2.0


def _peak(pid: int) -> int | None:
    """VmHWM of process `pid` [bytes] (None once it has gone)."""
    try:
        text = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return None
    line = next((x for x in text.splitlines() if x.startswith("VmHWM:")), None)
    return int(line.split()[1]) * 1024 if line else None


def test_a_run_whose_processes_would_exceed_the_cap_is_refused(
    tmp_path: Path, capfd: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """`run cylinder-crank --duration 740` was accepted and used 1,978 MB in all."""
    monkeypatch.chdir(tmp_path)
    r = run_main(["run", "cylinder-crank", "--duration", "740", "--out", "out"], capfd)
    assert r.returncode == 2 and "over the cap" in r.stderr, r.stderr
    assert not (tmp_path / "out").exists()


@pytest.mark.slow
def test_the_estimate_covers_the_peak_of_every_process(tmp_path: Path) -> None:
    cmd = [*CLI, "run", "cylinder-crank", "--duration", f"{DURATION:g}", "--out", "out"]
    proc = subprocess.Popen(
        cmd, cwd=tmp_path, env=cli_env(tmp_path), stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    peaks: dict[int, int] = {}
    while proc.poll() is None:  # sampling a measurement, not waiting for an event
        for pid in [proc.pid, *descendants(proc.pid)]:
            peak = _peak(pid)
            if peak is not None:
                peaks[pid] = max(peaks.get(pid, 0), peak)
        time.sleep(0.02)
    _, err = proc.communicate()
    assert proc.returncode == 0, err
    assert len(peaks) == 2 + OUTPUT_WRITERS, peaks  # supervisor, work process, writers
    measured = sum(peaks.values())
    estimate = check_budget(
        Scenario(duration=DURATION), held=2, processes=OUTPUT_WRITERS, timestep=1e-3
    ).memory
    print(f"measured {measured / 1e6:.0f} MB over {len(peaks)} processes, "
          f"estimated {estimate / 1e6:.0f} MB")  # fmt: skip
    assert measured <= estimate <= MAX_OVERESTIMATE * measured
