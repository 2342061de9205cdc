"""Issue 22 item 4: under an address-space limit (`ulimit -v`) a run hung (>120 s, "can't
start new thread") or printed tracebacks (`mujoco.FatalError`, `ValueError`, a thread's
MemoryError). Whatever the limit, a run now ends in time with exit 0 or 1 (the limit was
enough) or one line on stderr and exit 3, the folder consistent (no temporary file, no
lock) and nothing left in the temporary directory.
"""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest
from conftest import CLI, CheckOutputs, cli_env

resource = pytest.importorskip("resource")

# Limits of the address space [MB], each meeting the run at another point; where depends
# on the machine's libraries and the load. Seen here with `ulimit -v`: 250, the imports
# (MemoryError, or "failed to map segment" loading MuJoCo's plugins); 350, MuJoCo's
# allocation of a model's data ("Could not allocate memory"); 450, a thread's MemoryError
# and ENOMEM, or rerun's bindings failing to load in the writers; 650, pyarrow's libraries.
LIMITS_MB = (250, 350, 450, 650)
# A run at a limit that stops it ends within this [s]: 6-50 s measured here under load 9.
ENDS_WITHIN = 170.0
RUN = ("run", "four-bar", "cylinder-crank", "--duration", "0.5", "--out", "out")


def _limited(megabytes: int) -> None:
    limit = megabytes * 1024 * 1024
    resource.setrlimit(resource.RLIMIT_AS, (limit, resource.getrlimit(resource.RLIMIT_AS)[1]))


@pytest.mark.slow
@pytest.mark.parametrize("megabytes", LIMITS_MB)
def test_a_memory_limit_is_one_line_and_a_consistent_folder(
    megabytes: int, tmp_path: Path, check_outputs: CheckOutputs
) -> None:
    hard = resource.getrlimit(resource.RLIMIT_AS)[1]
    if hard != resource.RLIM_INFINITY and hard < megabytes * 1024 * 1024:
        pytest.skip(f"the address space is already limited to {hard} bytes")
    temp = tmp_path / "tmp"
    temp.mkdir()
    env = {**cli_env(tmp_path), "TMPDIR": str(temp)}
    try:
        r = subprocess.run(
            [*CLI, *RUN], cwd=tmp_path, env=env, capture_output=True, text=True,
            timeout=ENDS_WITHIN, check=False, preexec_fn=lambda: _limited(megabytes),
        )  # fmt: skip
    except subprocess.SubprocessError as exc:  # the limit could not be set in the child
        if isinstance(exc, subprocess.TimeoutExpired):
            raise
        pytest.skip(f"cannot limit the address space here: {exc}")
    where = f"at {megabytes} MB: exit {r.returncode}\n{r.stderr[-3000:]}"
    print(where.splitlines()[0], r.stderr.strip()[:200])
    assert "Traceback" not in r.stderr and "Exception ignored" not in r.stderr, where
    if r.returncode not in (0, 1):
        assert r.returncode == 3, where
        lines = [line for line in r.stderr.splitlines() if line.strip()]
        assert len(lines) == 1 and lines[0].startswith("sim-validate: error: "), where
        assert "ulimit" in lines[0], where
    if (tmp_path / "out").exists():
        check_outputs(tmp_path / "out")  # no temporary file, no lock, every file complete
    assert list(temp.iterdir()) == [], where
