"""`sim-validate sweep --executor ray`: the same per-design results as the process pool for
the same seed; a local cluster that leaves no process, no file of its own behind, and no
state outside the temporary directory; a dead worker and a missing extra in one line.

The comparisons need the ray extra (`pip install -e '.[ray]'`, installed by `.ci/run`) and
are skipped only where it is not installed. No test asserts a time."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from conftest import CLI_TIMEOUT, RunCli, alive, children, popen_cli, wait_until

from sim_validate.cli.main import main
from sim_validate.errors import SweepError
from sim_validate.harness.scenario import Scenario
from sim_validate.studies import ray_cluster
from sim_validate.studies.sweep import DesignResult, run_sweep

# Per-design errors of the two executors agree to this relative bound: the same code on the
# same designs, differing at most in the last bits of a float (tests must pass on another CPU).
SAME_ERROR = 1e-12
# Designs per seed of the comparison (issue 23: seeds 1-3, 100 designs each).
DESIGNS = 100


def _results(executor: str, seed: int) -> dict[int, DesignResult]:
    found: dict[int, DesignResult] = {}
    run_sweep(
        "cylinder-crank",
        DESIGNS,
        seed,
        scenario=Scenario(),
        executor=executor,
        each=lambda r: found.__setitem__(r.design.index, r),
    )
    assert sorted(found) == list(range(DESIGNS))
    return found


@pytest.fixture(scope="module")
def local_cluster() -> Iterator[ray_cluster.Cluster]:
    """One local cluster for the module (starting one takes 5-20 s here); the sweeps use
    the connection they find."""
    pytest.importorskip("ray")
    with ray_cluster.connected() as cluster:
        yield cluster


@pytest.mark.slow
@pytest.mark.parametrize("seed", [1, 2, 3])
def test_ray_gives_the_pools_verdicts(local_cluster: ray_cluster.Cluster, seed: int) -> None:
    on_ray, on_pool = _results("ray", seed), _results("processes", seed)
    for i, r in on_ray.items():
        p = on_pool[i]
        assert r.design == p.design
        assert (r.passed, r.steps, r.failure) == (p.passed, p.steps, p.failure), i
        assert [(n, ok) for n, _, ok in r.errors] == [(n, ok) for n, _, ok in p.errors], i
        for (_, a, _), (_, b, _) in zip(r.errors, p.errors, strict=True):
            assert math.isclose(a, b, rel_tol=SAME_ERROR, abs_tol=0.0) or a == b, (i, a, b)


def test_executor_ray_without_ray_names_the_extra(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setitem(sys.modules, "ray", None)  # `import ray` raises ImportError
    code = main(["sweep", "cylinder-crank", "--n", "2", "--executor", "ray"])
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1 and "pip install -e '.[ray]'" in err, err


def test_address_needs_the_ray_executor() -> None:
    with pytest.raises(SweepError, match="--executor ray"):
        run_sweep("cylinder-crank", 2, 1, scenario=Scenario(), address="10.0.0.5:6379")


def test_stale_cluster_directories_are_removed(tmp_path: Path) -> None:
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True, check=True)  # fmt: skip
    stale = tmp_path / f"{ray_cluster.PREFIX}{dead.stdout.strip()}-abc"
    running = tmp_path / f"{ray_cluster.PREFIX}{os.getpid()}-def"
    other = tmp_path / f"{ray_cluster.PREFIX}notes"  # not an owner's pid: kept
    for d in (stale, running, other):
        (d / "logs").mkdir(parents=True)
    ray_cluster.remove_stale_directories(tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([running.name, other.name])


def _below(pid: int) -> list[int]:
    """Every process under `pid`, however deep (a Ray worker is the raylet's child)."""
    found, todo = [], [pid]
    while todo:
        kids = children(todo.pop())
        found += kids
        todo += kids
    return found


@pytest.fixture
def short_tmp() -> Iterator[Path]:
    """A temporary directory of a short path: a local cluster's sockets live under TMPDIR
    and a Unix socket's path is limited to 107 bytes."""
    path = Path(tempfile.mkdtemp(prefix="svt", dir="/tmp"))
    yield path
    subprocess.run(["rm", "-rf", str(path)], check=False)


@pytest.mark.slow
def test_sigterm_ends_a_ray_sweep_and_its_cluster(short_tmp: Path) -> None:
    pytest.importorskip("ray")
    home = short_tmp / "h"
    home.mkdir()
    argv = ["sweep", "cylinder-crank", "--n", "400", "--seed", "1", "--executor", "ray"]
    proc = popen_cli(argv, cwd=short_tmp, env={"HOME": str(home), "TMPDIR": str(short_tmp)})
    # Designs are being judged once a worker runs the chunk task (ray names its process).
    wait_until(lambda: any(_runs_a_chunk(p) for p in _below(proc.pid)), proc, "a Ray task")
    assert any(p.name.startswith(ray_cluster.PREFIX) for p in short_tmp.iterdir())
    below = _below(proc.pid)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=CLI_TIMEOUT)
    assert proc.returncode == 143, err
    assert "Traceback" not in err, err
    deadline = time.monotonic() + 10.0  # the kernel reaps what the parent-death signal ends
    while any(map(alive, below)) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not any(map(alive, below)), "a process of the local cluster outlived the sweep"
    assert list(home.iterdir()) == [], "ray wrote into the home directory"
    # The cluster's directory is gone; nothing else was written.
    assert [p.name for p in short_tmp.iterdir()] == ["h"]


@pytest.mark.slow
def test_a_dead_ray_worker_is_one_line(short_tmp: Path) -> None:
    """Killed in a task, a worker is not retried: one line naming the designs, exit 3, and
    the cluster shut down as on every other way out."""
    pytest.importorskip("ray")
    argv = ["sweep", "cylinder-crank", "--n", "400", "--seed", "1", "--executor", "ray"]
    proc = popen_cli(argv, cwd=short_tmp, env={"TMPDIR": str(short_tmp)})
    wait_until(lambda: any(_runs_a_chunk(p) for p in _below(proc.pid)), proc, "a Ray task")
    below = _below(proc.pid)
    os.kill(next(p for p in below if _runs_a_chunk(p)), signal.SIGKILL)
    out, err = proc.communicate(timeout=CLI_TIMEOUT)
    assert proc.returncode == 3, err
    assert err.count("\n") == 1 and "a Ray worker died while judging designs #" in err, err
    assert out == ""
    deadline = time.monotonic() + 10.0
    while any(map(alive, below)) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not any(map(alive, below)), "a process of the local cluster outlived the sweep"
    assert [p.name for p in short_tmp.iterdir()] == []


def _runs_a_chunk(pid: int) -> bool:
    try:
        return "_evaluate_remote_chunk" in Path(f"/proc/{pid}/cmdline").read_text()
    except OSError:
        return False


@pytest.mark.slow
def test_a_dead_pool_worker_is_one_line(tmp_path: Path) -> None:
    proc = popen_cli(["sweep", "cylinder-crank", "--n", "400", "--seed", "1"], cwd=tmp_path)
    wait_until(lambda: len(_below(proc.pid)) >= 3, proc, "the sweep's workers")
    os.kill(_below(proc.pid)[-1], signal.SIGKILL)
    out, err = proc.communicate(timeout=CLI_TIMEOUT)
    assert proc.returncode == 3, err
    assert err.count("\n") == 1 and "worker process died" in err, err
    assert out == ""


@pytest.mark.slow
def test_ray_summary_is_the_pools(local_cluster: ray_cluster.Cluster) -> None:
    """The summary (counts, worst designs, failures) as JSON, timing fields aside."""
    a = run_sweep("slider-crank", 12, 4, scenario=Scenario(), executor="ray").to_json()
    b = run_sweep("slider-crank", 12, 4, scenario=Scenario(), executor="processes").to_json()
    for key in ("wall_seconds", "steps_per_second", "executor", "jobs"):
        del a[key], b[key]
    assert json.dumps(a, sort_keys=True) == json.dumps(b, sort_keys=True)


@pytest.mark.parametrize(
    ("address", "match"),
    [("127.0.0.1:1", "no Ray cluster answers at '127.0.0.1:1'"), ("nonsense", "HOST:PORT")],
)
def test_a_bad_address_is_one_line(address: str, match: str, run_cli: RunCli) -> None:
    """In a process of its own: this module's tests share one connection, which an
    in-process sweep would use whatever its --address."""
    pytest.importorskip("ray")
    r = run_cli("sweep", "cylinder-crank", "--n", "2", "--executor", "ray", "--address", address)
    assert r.returncode == 2, r.stderr
    assert r.stderr.count("\n") == 1 and match in r.stderr, r.stderr


def test_a_local_cluster_counts_in_the_memory_budget(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """The cluster's own processes (~500 MB measured) are counted before anything starts:
    under a cap the pool's sweep fits in, the local Ray sweep is refused in one line."""
    pytest.importorskip("ray")
    monkeypatch.setenv("SIM_VALIDATE_MEMORY_CAP_MB", "600")
    assert main(["sweep", "cylinder-crank", "--n", "2", "--executor", "ray"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "local Ray cluster's own processes" in err, err
