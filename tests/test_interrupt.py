"""Nothing lost: SIGTERM or SIGINT in the middle of `sim-validate run` leaves every output
already written complete and readable, no partial file under a final name and no
temporary file, and the run exits 128 + the signal number (143, 130).

The run validates every bundled model and a copy of each (so that it is still simulating
when the first model's outputs are complete: outputs are written in parallel with the
simulation) into a temporary --out; the signal comes when the first file of a chosen kind
appears under its final name: the first model's recording (its plot and the summary are
being written or about to be) or the first summary (the first model is complete, later
ones are simulating).
"""

from __future__ import annotations

import json
import signal
import subprocess
import time
from pathlib import Path

import pytest
from conftest import CLI_TIMEOUT, CheckOutputs, bundled_names, popen_cli

from mjcf.bundled import bundled_path

# Long enough that the run is still simulating when the first model's outputs are complete
# (they are written in parallel): ~0.3 s of simulation per model here, against ~1.5 s until
# the first recording and plot are on disk (rerun and matplotlib imports included).
DURATION = ("--duration", "4.0")
POLL = 0.005  # [s]


def _wait_for(path: Path, proc: subprocess.Popen[str], timeout: float = CLI_TIMEOUT) -> None:
    deadline = time.monotonic() + timeout
    while not path.exists():
        if proc.poll() is not None:
            _, err = proc.communicate()
            pytest.fail(f"the run ended (code {proc.returncode}) before {path.name}:\n{err}")
        if time.monotonic() > deadline:
            proc.kill()
            pytest.fail(f"no {path.name} after {timeout} s")
        time.sleep(POLL)


@pytest.mark.parametrize(
    ("signum", "trigger"),
    [
        (signal.SIGTERM, "summary.json"),
        (signal.SIGTERM, "{first}.rrd"),
        (signal.SIGINT, "summary.json"),
    ],
    ids=["SIGTERM-between-models", "SIGTERM-while-writing-outputs", "SIGINT-between-models"],
)
@pytest.mark.slow
def test_interrupted_run_leaves_only_complete_outputs(
    tmp_path: Path, signum: signal.Signals, trigger: str, check_outputs: CheckOutputs
) -> None:
    bundled = bundled_names()
    assert len(bundled) >= 2
    copies = []
    for name in bundled:
        copy = tmp_path / f"copy_of_{name.replace('-', '_')}.xml"
        copy.write_text(bundled_path(name).read_text())
        copies.append(copy)
    names = (*bundled, *(f"copy-of-{n}" for n in bundled))
    out = tmp_path / "out"
    proc = popen_cli(["run", *bundled, *copies, "--out", out, *DURATION], cwd=tmp_path)
    _wait_for(out / trigger.format(first=names[0]), proc)
    assert proc.poll() is None, "the run finished before it could be interrupted"
    proc.send_signal(signum)
    try:
        _, err = proc.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        proc.kill()
        pytest.fail("the run did not stop within 60 s of the signal")

    assert "Traceback" not in err, err
    assert proc.returncode == 128 + signum, err
    assert "interrupted" in err

    files = check_outputs(out)
    # A model is complete when both of its files are on disk (they are written in parallel,
    # so an interrupted run can leave one without the other: each complete and valid).
    complete = {p.stem for p in files[".rrd"]} & {p.stem for p in files[".png"]}
    assert names[0] in complete
    assert complete < set(names), "the run should have been interrupted before the last model"
    if files[".json"]:
        summary = json.loads((out / "summary.json").read_text())
        finished = [m["name"] for m in summary["models"]]
        assert finished == list(names[: len(finished)])
        for m in summary["models"]:
            # A model in the summary has all of its outputs on disk.
            assert Path(m["outputs"]["recording"]).is_file()
            assert Path(m["outputs"]["plot"]).is_file()
    if trigger == "summary.json":
        assert files[".json"], "the summary written after the first model must survive"
