"""Fault injection: `sim-validate run` killed at random points, many times, into one folder.

Each round starts a run of three bundled models, waits a random time, then strikes: the
main process with SIGKILL, SIGTERM or SIGINT, or one of the output workers with SIGKILL.
After each strike:

- every file under its final name is complete (recordings pass `rerun rrd verify`, JSON
  parses, PNGs carry the PNG signature);
- `summary.json` lists only complete models, in run order, and every complete model it
  does not list is named in its `unfinished` field (the folder rule, sim_validate.folder:
  the window between removing an earlier run's files and the summary is the only place
  where that happens, and the next run removes them);
- a signalled run exits 128 + signum within a second, leaving no temporary file; a run
  whose worker was killed completes (exit 0) with every model listed;
- then a clean run in the same folder leaves exactly its own files: no temporary file or
  lock of the killed run remains.

The seed is printed (and can be set with SIM_VALIDATE_FAULT_SEED) so a failure replays.
"""

from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import time
from pathlib import Path

import pytest
from conftest import (
    CheckOutputs,
    RunCli,
    alive,
    complete_models,
    descendants,
    popen_cli,
    workers,
)

ROUNDS = 20  # strikes that land while the run is alive
MODELS = ("four-bar", "slider-crank", "cylinder-crank")
SCENARIO = ("--duration", "0.5")
# A run of MODELS takes ~1.5-2.5 s here (process start, checks, simulation, outputs):
# strikes fall anywhere from the first line of the suite (sim_validate.supervisor) to the
# last rename. Not earlier: Python's own start-up (the first ~20-40 ms, before any line
# of the suite runs) prints a KeyboardInterrupt traceback of its own.
STRIKE_WINDOW = (0.1, 2.0)  # [s]
HONOURED_WITHIN = 1.0  # [s], as tests/test_interrupt.py
# A run that completes exits 0 or 1 (at 0.5 s the cylinder crank's dead-centre verdict
# fails: the crank does not reach its dead centre; the verdicts do not matter here).
COMPLETED = (0, 1)
STRIKES = ("main-SIGKILL", "main-SIGTERM", "main-SIGINT", "worker-SIGKILL")


def _strike(proc: subprocess.Popen[str], how: str) -> str:
    """Deliver the fault; returns what was actually done (a worker strike before the
    workers exist falls back to killing the main process)."""
    if how == "worker-SIGKILL":
        pids = workers(proc.pid)
        if pids:
            os.kill(random.choice(pids), signal.SIGKILL)
            return how
        how = "main-SIGKILL"
    signum = {"main-SIGKILL": signal.SIGKILL, "main-SIGTERM": signal.SIGTERM}.get(
        how, signal.SIGINT
    )
    proc.send_signal(signum)
    return how


def _check_folder(out: Path, files: dict[str, list[Path]]) -> tuple[list[str], set[str]]:
    """The summary's listed models and the complete ones it does not list (asserting the
    invariants of the module docstring)."""
    complete = complete_models(files)
    if not (out / "summary.json").exists():
        assert not complete, f"complete models {complete} without any summary"
        return [], set()
    doc = json.loads((out / "summary.json").read_text())
    listed = [m["name"] for m in doc["models"]]
    assert set(listed) <= complete, f"listed {listed}, complete {complete}"
    assert listed == list(MODELS[: len(listed)]) or listed == ["four-bar"], listed
    unlisted = complete - set(listed)
    assert unlisted <= set(doc.get("unfinished", [])), (listed, complete, doc.get("unfinished"))
    for m in doc["models"]:
        assert Path(m["outputs"]["recording"]).is_file() and Path(m["outputs"]["plot"]).is_file()
    return listed, unlisted


@pytest.mark.slow
def test_runs_killed_at_random_points(
    tmp_path: Path, check_outputs: CheckOutputs, run_cli: RunCli
) -> None:
    seed = int(os.environ.get("SIM_VALIDATE_FAULT_SEED", random.SystemRandom().randrange(10**6)))
    print(f"fault-injection seed {seed} (replay: SIM_VALIDATE_FAULT_SEED={seed})")
    rng = random.Random(seed)
    random.seed(seed)
    out = tmp_path / "out"
    tally: dict[str, int] = {}
    windows = 0
    strikes = round_ = 0
    while strikes < ROUNDS:
        round_ += 1
        assert round_ <= 2 * ROUNDS, f"only {strikes} strikes landed in {round_} rounds"
        how = rng.choice(STRIKES)
        delay = rng.uniform(*STRIKE_WINDOW)
        where = f"round {round_}, {how} after {delay:.2f} s (seed {seed})"
        proc = popen_cli(["run", *MODELS, "--out", out, *SCENARIO], cwd=tmp_path)
        time.sleep(delay)
        if proc.poll() is not None:
            tally["finished-first"] = tally.get("finished-first", 0) + 1
            assert proc.returncode in COMPLETED, where
            continue
        below = descendants(proc.pid)
        done = _strike(proc, how)
        t0 = time.monotonic()
        try:
            _, err = proc.communicate(timeout=120)
        except subprocess.TimeoutExpired:
            proc.kill()
            pytest.fail(f"{where}: the run hung")
        took = time.monotonic() - t0
        tally[done] = tally.get(done, 0) + 1
        strikes += 1
        assert "Traceback" not in err, f"{where}:\n{err}"
        if done == "worker-SIGKILL":
            assert proc.returncode in COMPLETED, f"{where}: {err}"
        elif done == "main-SIGKILL":
            deadline = time.monotonic() + HONOURED_WITHIN
            while any(alive(w) for w in below) and time.monotonic() < deadline:
                time.sleep(0.01)
            assert not any(alive(w) for w in below), f"{where}: workers outlived the run"
        else:
            # A signal may land after the run has finished its work (exit 0 / 1), or in the
            # first ~20 ms, while Python itself starts and before the CLI's first line
            # runs (killed by the signal: -signum; nothing written yet).
            signum = signal.SIGTERM if done == "main-SIGTERM" else signal.SIGINT
            assert proc.returncode in (*COMPLETED, 128 + signum, -signum), f"{where}: {err}"
            assert took < HONOURED_WITHIN, f"{where}: took {took:.2f} s to stop"
        if out.exists():
            files = check_outputs(out, killed=done == "main-SIGKILL")
            listed, unlisted = _check_folder(out, files)
            windows += bool(unlisted)
            if done == "worker-SIGKILL":
                assert listed == list(MODELS), where

        # The next run in that folder removes whatever the struck one left.
        r = run_cli("run", "four-bar", "--out", out, *SCENARIO, cwd=tmp_path)
        assert r.returncode in COMPLETED, f"{where}: the next run failed:\n{r.stderr}"
        files = check_outputs(out)  # strict: no temporary file, no lock
        assert {p.name for p in out.iterdir()} == {"summary.json", "four-bar.rrd", "four-bar.png"}
    print(f"strikes: {tally}; complete but unlisted (named unfinished) after {windows}")
