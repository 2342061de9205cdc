"""The hostile battery of issue 22: names from a model that try to leave the output folder,
files of the user's that look like the suite's, names the suite's outputs share, inputs
that block or never end, and what must be refused before anything is written.

Each case reproduces a defect the battery found; what the suite must do is in the
README's "Exit codes" and "Guarantees on paths".
"""

from __future__ import annotations

import fcntl
import json
import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest
from conftest import CLI, CLI_TIMEOUT, FAST, RunCli, cli_env, run_main, snapshot

from mjcf.bundled import bundled_path
from mjcf.errors import OutputError
from mjcf.io.atomic import is_temp_name, remove_stale_temps, reserve_temp
from sim_validate.errors import UsageError
from sim_validate.io.lock import LOCK_NAME, folder_lock
from sim_validate.runtime.safe_names import MAX_NAME, distinct_output_names, output_name

HAND = Path(__file__).parent / "models" / "excavator_hand.xml"
# A user's files that look like the suite's temporary names, outputs or lock.
USER_FILES = {
    ".notes.tmp-2024.txt": b"my notes\n",
    ".x.tmp-1.png": b"my picture\n",
    ".four-bar.tmp-0badcafe.rrd": b"not the suite's\n",
    "holiday.png": b"my holiday\n",
}
HOSTILE_NAMES = (
    "x/../../../../sentinel/pwn",
    "bo/om",
    "..",
    ".",
    ".hidden",
    ".x.tmp-1",
    "a" * 300,
    "nul%00\u2400",
    "tab\tnew\nline",
    "\x1b[31mred",
    "",
    "é" * 300,
    "right\u202eleft",
)


def _one_line_error(err: str, *fragments: str) -> None:
    assert "Traceback" not in err, err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and re.match(r"sim-validate( \w+)?: error: ", lines[0]), err
    for fragment in fragments:
        assert fragment.lower() in err.lower(), f"missing {fragment!r} in {err!r}"


# --- names ------------------------------------------------------------------------------


@pytest.mark.parametrize("name", HOSTILE_NAMES)
def test_an_output_name_is_one_visible_path_component(name: str) -> None:
    safe = output_name(name)
    assert safe and "/" not in safe and "\0" not in safe and ".." not in safe
    assert not safe.startswith(".") and len(safe.encode()) <= MAX_NAME
    assert all(c.isalnum() or c in "._+-" for c in safe), safe
    assert output_name(safe) == safe  # a summary's names read back are output names


def test_two_subjects_never_share_a_file() -> None:
    with pytest.raises(UsageError, match=re.escape("same outputs 'a_b.rrd'")):
        distinct_output_names(["a/b", "a_b"])
    with pytest.raises(UsageError, match="same outputs"):
        distinct_output_names(["Boom", "boom"])  # one file on a case-insensitive disk
    long = ["a" * 300 + "1", "a" * 300 + "2"]
    assert len(set(distinct_output_names(long))) == 2


@pytest.mark.slow
def test_hostile_chain_names_stay_inside_out_and_leave_the_users_files(
    tmp_path: Path, run_cli: RunCli
) -> None:
    """Three chains named after bodies `x/../../../../sentinel/pwn`, 300 characters and
    `.x.tmp-1 %00 <symbol for null>`, in a model file named `.x.tmp-1.xml`: nothing written
    or removed outside `--out`, the user's files in it untouched, every output listed."""
    text = HAND.read_text()
    for old, new in (("boom", HOSTILE_NAMES[0]), ("arm", "a" * 300), ("bucket", ".x.tmp-1 \u2400")):
        text = re.sub(rf'"{old}"', f'"{new}"', text)
    work = tmp_path / "a" / "b" / "c"
    out = work / "out"
    out.mkdir(parents=True)
    (work / ".x.tmp-1.xml").write_text(text)
    for name, data in USER_FILES.items():
        (out / name).write_bytes(data)

    # Outside --out: all of tmp_path, the run's XDG_CONFIG_HOME (conftest.cli_env) too.
    def outside(tree: dict[str, bytes | None]) -> dict[str, bytes | None]:
        return {k: v for k, v in tree.items() if not k.startswith("a/b/c/out")}

    before = outside(snapshot(tmp_path))
    r = run_cli("run", ".x.tmp-1.xml", "--out", "out", "--duration", "0.6", cwd=work)
    assert r.returncode in (0, 1) and "Traceback" not in r.stderr, r.stderr
    assert outside(snapshot(tmp_path)) == before
    for name, data in USER_FILES.items():
        assert (out / name).read_bytes() == data, f"the user's {name} was changed"
    summary = json.loads((out / "summary.json").read_text())
    listed = {Path(f).name for m in summary["models"] for f in m["outputs"].values()}
    assert len(summary["models"]) == 3 and len(listed) == 6
    present = {p.name for p in out.iterdir()}
    assert present == {"summary.json", *listed, *USER_FILES}, present


@pytest.mark.slow
def test_a_run_writes_nothing_under_a_fresh_home_nor_leaves_temporary_files(
    tmp_path: Path,
) -> None:
    """Issue 22 item 8: a fresh HOME got ~/.cache/matplotlib and ~/.config/matplotlib.
    With HOME and the temporary directory both fresh and empty, and no XDG variables, a
    run leaves both empty (matplotlib cached into a scratch directory the run removed)."""
    home, temp, work = tmp_path / "home", tmp_path / "tmp", tmp_path / "work"
    for d in (home, temp, work):
        d.mkdir()
    env = {k: v for k, v in cli_env(work).items() if not k.startswith(("XDG_", "MPL"))}
    env.update(HOME=str(home), TMPDIR=str(temp))
    r = subprocess.run(
        [*CLI, "run", "four-bar", "--out", "out", *FAST],
        cwd=work, env=env, capture_output=True, text=True, timeout=CLI_TIMEOUT, check=False,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert r.stderr == "", r.stderr  # no "building the font cache" notice either
    assert snapshot(home) == {} and snapshot(temp) == {}
    assert sorted(p.name for p in work.iterdir()) == ["out"]


def test_outputs_shared_by_two_models_are_refused_before_simulating(
    tmp_path: Path, capfd: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """`excavator_hand.xml`'s boom chain and a model file `excavator_hand_boom.xml`."""
    shutil.copy(HAND, tmp_path / "excavator_hand.xml")
    shutil.copy(bundled_path("cylinder-crank"), tmp_path / "excavator_hand_boom.xml")
    monkeypatch.chdir(tmp_path)
    before = snapshot(tmp_path)
    r = run_main(["run", "excavator_hand.xml", "excavator_hand_boom.xml", "--out", "out"], capfd)
    assert r.returncode == 2
    _one_line_error(r.stderr, "excavator-hand-boom.rrd", "same outputs")
    assert snapshot(tmp_path) == before


# --- temporary names, the summary and the lock --------------------------------------------


def test_clean_up_removes_only_the_suites_temporary_files(tmp_path: Path) -> None:
    for name, data in USER_FILES.items():
        (tmp_path / name).write_bytes(data)
    ours = [reserve_temp(tmp_path / "four-bar.rrd"), reserve_temp(tmp_path / ("a" * 250 + ".png"))]
    assert all(is_temp_name(p.name) for p in ours)
    assert not any(is_temp_name(n) for n in USER_FILES)
    assert sorted(remove_stale_temps(tmp_path)) == sorted(ours)
    assert {p.name for p in tmp_path.iterdir()} == set(USER_FILES)


def _run_fast(out: Path, capfd: pytest.CaptureFixture[str], *extra: str) -> tuple[int, str]:
    r = run_main(["run", "cylinder-crank", "--out", str(out), *FAST, *extra], capfd)
    return r.returncode, r.stderr


def test_a_foreign_summary_and_the_files_it_lists_are_left_alone(
    tmp_path: Path, capfd: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "out"
    out.mkdir()
    (out / "summary.json").write_text(json.dumps({"models": [{"name": "holiday"}]}))
    (out / "holiday.png").write_bytes(b"my holiday\n")
    before = snapshot(tmp_path)
    code, err = _run_fast(out, capfd)
    assert code == 2
    _one_line_error(err, "summary.json", "not a summary sim-validate wrote")
    assert snapshot(tmp_path) == before


def test_a_huge_summary_in_out_is_refused_unread(
    tmp_path: Path, capfd: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "out"
    out.mkdir()
    with open(out / "summary.json", "wb") as f:
        f.truncate(12 * 1024**3)  # sparse: 12 GB that take no disk
    code, err = _run_fast(out, capfd)
    assert code == 2
    _one_line_error(err, "summary.json", "over the")
    assert (out / "summary.json").stat().st_size == 12 * 1024**3


@pytest.mark.parametrize("kind", ["fifo", "hard-link", "symlink", "foreign"])
def test_the_lock_name_taken_by_anything_else_is_refused_and_kept(
    tmp_path: Path, capfd: pytest.CaptureFixture[str], kind: str
) -> None:
    out, elsewhere = tmp_path / "out", tmp_path / "elsewhere.txt"
    out.mkdir()
    elsewhere.write_text("precious\n")
    lock = out / LOCK_NAME
    if kind == "fifo":
        os.mkfifo(lock)
    elif kind == "hard-link":
        os.link(elsewhere, lock)
    elif kind == "symlink":
        lock.symlink_to(elsewhere)
    else:
        lock.write_text("my own lock file\n")
    before = snapshot(tmp_path)
    code, err = _run_fast(out, capfd)
    assert code == 2
    _one_line_error(err, LOCK_NAME, "remove it")
    assert snapshot(tmp_path) == before
    assert os.path.lexists(lock)


def test_the_lock_holder_is_shown_without_control_characters(tmp_path: Path) -> None:
    lock = tmp_path / LOCK_NAME
    lock.write_bytes(b"pid 1: sim-validate run \x1b]0;owned\x07\x1b[31m")
    with open(lock, "rb") as held:
        fcntl.flock(held, fcntl.LOCK_EX)
        with (
            pytest.raises(OutputError, match="another sim-validate run") as info,
            folder_lock(tmp_path),
        ):
            pass
    assert "\x1b" not in str(info.value) and "\x07" not in str(info.value)
    assert lock.exists()


def test_a_killed_runs_lock_is_taken_over(tmp_path: Path) -> None:
    (tmp_path / LOCK_NAME).write_text("pid 999999: sim-validate run")
    with folder_lock(tmp_path) as path:
        assert path.read_text().startswith(f"pid {os.getpid()}: ")
    assert not path.exists()


# --- --write-baseline ---------------------------------------------------------------------


@pytest.mark.parametrize("target", ["out/summary.json", "out/cylinder-crank.rrd", "out/new.json",
                                    "a-directory", "a-symlink"])  # fmt: skip
def test_write_baseline_onto_outputs_or_special_files_is_refused_first(
    tmp_path: Path, capfd: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch,
    target: str,
) -> None:  # fmt: skip
    out = tmp_path / "out"
    out.mkdir()
    (tmp_path / "a-directory").mkdir()
    (tmp_path / "real.json").write_text("{}")
    (tmp_path / "a-symlink").symlink_to(tmp_path / "real.json")
    for name in ("cylinder-crank.rrd", "cylinder-crank.png"):
        (out / name).write_bytes(b"an earlier output\n")
    monkeypatch.chdir(tmp_path)
    before = snapshot(tmp_path)
    code, err = _run_fast(Path("out"), capfd, "--write-baseline", target)
    assert code == 2
    _one_line_error(err, target)
    assert snapshot(tmp_path) == before


# --- reads that block or never end --------------------------------------------------------


def _baseline_cases(tmp: Path) -> dict[str, tuple[Path, str]]:
    """Baseline files the battery used, and a fragment of the message each must give."""
    cases: dict[str, tuple[Path, str]] = {}
    fifo = tmp / "fifo.json"
    os.mkfifo(fifo)
    cases["fifo"] = (fifo, "FIFO")
    cases["dev-zero"] = (Path("/dev/zero"), "device")
    sparse = tmp / "sparse.json"
    with open(sparse, "wb") as f:
        f.truncate(12 * 1024**3)
    cases["12-GB"] = (sparse, "over the")
    deep = tmp / "deep.json"
    deep.write_text("[" * 100_000 + "]" * 100_000)
    cases["deep"] = (deep, "nests deeper")
    digits = tmp / "digits.json"
    digits.write_text('{"schema": 1' + "0" * 10_000 + "}")
    cases["huge-integer"] = (digits, "not JSON")

    def verdict(**v: object) -> str:
        dynamics = {"passed": True, **v}
        models = {"m": {"verdicts": {"dynamics": dynamics}}}
        return json.dumps({"schema": 1, "versions": {}, "scenario": {}, "models": models})

    for name, fields, fragment in (
        ("error-abc", {"error": "abc"}, "not a finite number"),
        ("error-list", {"error": [1]}, "not a finite number"),
        ("error-nan", {"error": "NaN-literal"}, "not JSON"),
        ("coverage-string", {"error": 1e-6, "coverage": "all"}, "coverage"),
        ("passed-string", {"passed": "yes", "error": 1e-6}, "boolean 'passed'"),
    ):
        p = tmp / f"{name}.json"
        text = verdict(**fields)
        p.write_text(text.replace('"NaN-literal"', "NaN"))
        cases[name] = (p, fragment)
    return cases


CASE_NAMES = ("fifo", "dev-zero", "12-GB", "deep", "huge-integer", "error-abc", "error-list",
              "error-nan", "coverage-string", "passed-string")  # fmt: skip


@pytest.mark.parametrize("case", CASE_NAMES)
def test_an_unusable_baseline_is_refused_before_anything_runs(
    tmp_path: Path, capfd: pytest.CaptureFixture[str], case: str
) -> None:
    path, fragment = _baseline_cases(tmp_path)[case]
    out = tmp_path / "out"
    code, err = _run_fast(out, capfd, "--baseline", str(path))
    assert code == 2
    _one_line_error(err, fragment)
    assert not out.exists(), "outputs were written before the baseline was checked"


# --- inputs that block or never end, and tracebacks that are one line now -----------------


def _sparse(path: Path, size: int) -> Path:
    with open(path, "wb") as f:
        f.truncate(size)
    return path


def _listing(directory: Path) -> dict[str, tuple[int, int, int]]:
    """Every path under `directory` with its mode, size and modification time, read with
    lstat only (a snapshot would read a 12 GB file, or block on a FIFO)."""
    return {
        str(p.relative_to(directory)): (st.st_mode, st.st_size, st.st_mtime_ns)
        for p in sorted(directory.rglob("*"))
        for st in [p.lstat()]
    }


def _files(tmp: Path) -> None:
    os.mkfifo(tmp / "fifo.xml")
    (tmp / "includes-fifo.xml").write_text('<mujoco>\n  <include file="fifo.xml"/>\n</mujoco>\n')
    _sparse(tmp / "huge.xml", 12 * 1024**3)
    (tmp / "empty-mujoco.xml").write_text("<mujoco/>")
    (tmp / "no-joints.xml").write_text(
        '<mujoco><worldbody><body><geom size="1"/></body></worldbody></mujoco>'
    )


# (id, args, stderr fragments); each exits 2 with one line and writes nothing.
READ_CASES = (
    ("model-fifo", ("run", "fifo.xml"), ("FIFO",)),
    ("include-fifo", ("run", "includes-fifo.xml"), ("included file", "FIFO")),
    ("model-12-GB", ("run", "huge.xml"), ("12,884,901,888 bytes", "over the")),
    ("empty-mujoco", ("run", "empty-mujoco.xml"), ("no chain",)),
    ("no-joints", ("run", "no-joints.xml"), ("no chain",)),
    ("dt-subnormal", ("run", "--dt", "1e-320"), ("over the cap",)),
    ("duration-1e308", ("run", "--duration", "1e308"), ("over the cap",)),
    ("sweep-dt-subnormal", ("sweep", "four-bar", "--n", "2", "--dt", "1e-320"), ("over the cap",)),
    ("out-empty", ("run", "four-bar", "--out", ""), ("--out", "empty")),
    ("out-5000", ("run", "four-bar", "--out", "a/" * 2500), ("--out", "longer than")),
    ("annotate-proc", ("annotate", str(HAND), "-o", "/proc/self/x.xml"), ("/proc",)),
)


@pytest.mark.parametrize(("args", "fragments"), [c[1:] for c in READ_CASES],
                         ids=[c[0] for c in READ_CASES])  # fmt: skip
def test_reads_are_bounded_and_failures_one_line(
    tmp_path: Path, capfd: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch,
    args: tuple[str, ...], fragments: tuple[str, ...],
) -> None:  # fmt: skip
    _files(tmp_path)
    monkeypatch.chdir(tmp_path)
    argv = [*args, "--out", "out"] if args[0] == "run" and "--out" not in args else list(args)
    before = _listing(tmp_path)
    r = run_main(argv, capfd)
    assert r.returncode == 2
    _one_line_error(r.stderr, *fragments)
    assert _listing(tmp_path) == before


def test_a_closed_stdout_and_a_bad_mujoco_gl_are_not_tracebacks(tmp_path: Path) -> None:
    env = {**cli_env(tmp_path), "MUJOCO_GL": "garbage"}
    cmd = [*CLI, "run", "four-bar", "--out", "out", *FAST]
    r = subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, text=True, check=False)
    assert r.returncode == 0 and "Traceback" not in r.stderr, r.stderr
    closed = subprocess.run(
        [*cmd, "--json"], cwd=tmp_path, env=cli_env(tmp_path), stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE, text=True, check=False, preexec_fn=lambda: os.close(1),
    )  # fmt: skip
    assert closed.returncode == 2
    _one_line_error(closed.stderr, "stdout is closed")


@pytest.mark.parametrize("kwargs", [{"scenario": "fast"}, {"chain": "four-bar"}], ids=str)
def test_the_api_names_an_argument_of_the_wrong_type(kwargs: dict[str, str]) -> None:
    from sim_validate import validate_model

    with pytest.raises(UsageError, match="must be"):
        validate_model(bundled_path("four-bar"), **kwargs)  # type: ignore[arg-type]
