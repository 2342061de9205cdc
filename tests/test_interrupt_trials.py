"""Repeated interruption trials (issue 22, item 5): a killed sweep leaves no worker, a
signalled sweep stops within a second every time, and a second Ctrl-C 5-50 ms after the
first is handled like the first (exit 130, a clean folder), every time.

The strikes land at seeded random moments; the seed is printed so a failure replays
(SIM_VALIDATE_TRIAL_SEED).
"""

from __future__ import annotations

import os
import random
import signal
import subprocess
import time
from pathlib import Path

import pytest
from conftest import CheckOutputs, alive, descendants, popen_cli, wait_until, workers

HONOURED_WITHIN = 1.0  # [s]: the README's "within a second"
SWEEP = ("sweep", "cylinder-crank", "--n", "400", "--seed", "1")
SWEEP_TRIALS = 10
DOUBLE_CTRL_C_TRIALS = 20
# A run far longer than the strikes' window, so that the first strike always lands while
# it runs (a trial costs only the time to its strikes): every bundled model at an eighth of
# the default step, 16,000 steps each at dt and as many again at dt/2, 8x the default run
# (which takes longer than STRIKE_WINDOW on its own); the second strike lands in the
# clean-up when the first has not ended the run yet.
DOUBLE_CTRL_C_RUN = ("run", "--dt", "0.000125")
# First strike: from just after Python's own start-up (a Ctrl-C before the supervisor's
# module runs, measured up to ~0.1 s on this loaded machine, is Python's KeyboardInterrupt)
# through the imports, the first models' simulation and the output workers' start (the
# first rows come after ~2 s idle); the second 5-50 ms later.
STRIKE_WINDOW = (0.2, 3.0)  # [s]
SECOND_STRIKE = (0.005, 0.05)  # [s]


def _seed() -> random.Random:
    seed = int(os.environ.get("SIM_VALIDATE_TRIAL_SEED", random.SystemRandom().randrange(10**6)))
    print(f"trial seed {seed} (replay: SIM_VALIDATE_TRIAL_SEED={seed})")
    return random.Random(seed)


def _all_gone(pids: list[int], within: float) -> bool:
    deadline = time.monotonic() + within
    while any(alive(p) for p in pids) and time.monotonic() < deadline:
        time.sleep(0.01)
    return not any(alive(p) for p in pids)


def _sweep_started(tmp_path: Path) -> tuple[subprocess.Popen[str], list[int]]:
    proc = popen_cli(SWEEP, cwd=tmp_path, new_session=True)
    wait_until(lambda: len(workers(proc.pid)) >= 2, proc, "the sweep's workers")
    return proc, descendants(proc.pid)


@pytest.mark.slow
def test_sigkill_of_a_sweep_leaves_no_worker_a_second_later(tmp_path: Path) -> None:
    proc, below = _sweep_started(tmp_path)
    proc.kill()
    proc.communicate()
    assert _all_gone(below, HONOURED_WITHIN), "the sweep's processes outlived it"


@pytest.mark.slow
def test_sigint_and_sigterm_end_a_sweep_within_a_second_every_time(tmp_path: Path) -> None:
    took_all = []
    for trial in range(SWEEP_TRIALS):
        signum = signal.SIGINT if trial % 2 else signal.SIGTERM
        proc, below = _sweep_started(tmp_path)
        t0 = time.monotonic()
        if signum == signal.SIGINT:  # Ctrl-C: the terminal signals the whole group
            os.killpg(proc.pid, signum)
        else:
            proc.send_signal(signum)
        _, err = proc.communicate(timeout=60)
        took = time.monotonic() - t0
        took_all.append(took)
        where = f"trial {trial} ({signum.name}): took {took:.2f} s\n{err}"
        assert proc.returncode == 128 + signum and "Traceback" not in err, where
        assert took < HONOURED_WITHIN, where
        assert _all_gone(below, HONOURED_WITHIN), where
    print("sweep stop times [s]:", " ".join(f"{t:.2f}" for t in took_all))


@pytest.mark.slow
def test_a_second_ctrl_c_is_handled_like_the_first(
    tmp_path: Path, check_outputs: CheckOutputs
) -> None:
    rng = _seed()
    out, temp = tmp_path / "out", tmp_path / "tmp"
    temp.mkdir()
    strikes, landed = [], 0
    for trial in range(DOUBLE_CTRL_C_TRIALS):
        proc = popen_cli([*DOUBLE_CTRL_C_RUN, "--out", out], cwd=tmp_path, new_session=True,
                         env={"TMPDIR": str(temp)})  # fmt: skip
        first, second = rng.uniform(*STRIKE_WINDOW), rng.uniform(*SECOND_STRIKE)
        time.sleep(first)
        below = descendants(proc.pid)
        where = f"trial {trial}: Ctrl-C at {first:.2f} s and {second * 1e3:.0f} ms later"
        assert proc.poll() is None, f"{where}: the run ended before the first strike"
        os.killpg(proc.pid, signal.SIGINT)
        time.sleep(second)
        if proc.poll() is None:  # the first one's clean-up still going: it lands there
            os.killpg(proc.pid, signal.SIGINT)
            landed += 1
        _, err = proc.communicate(timeout=60)
        where += f"\n{err}"
        assert "Traceback" not in err and "Exception ignored" not in err, where
        assert proc.returncode == 130, where
        assert _all_gone(below, HONOURED_WITHIN), where
        if out.exists():
            check_outputs(out)  # no temporary file, no lock, every file complete
        assert list(temp.iterdir()) == [], where  # the run's scratch directory removed
        strikes.append(f"{first:.2f}+{second * 1e3:.0f}ms")
    print(f"double Ctrl-C: {DOUBLE_CTRL_C_TRIALS} of {DOUBLE_CTRL_C_TRIALS} exited 130, the "
          f"second strike landing before the end in {landed}:", " ".join(strikes))  # fmt: skip
