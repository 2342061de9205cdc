"""The supervisor's clean-up after a killed work process (sim_validate.runtime.recovery): it removes
exactly what the folder rule says a killed run leaves, and nothing of the user's."""

from __future__ import annotations

import json
from pathlib import Path

from mjcf.io.atomic import reserve_temp
from sim_validate.io.lock import LOCK_NAME
from sim_validate.runtime.recovery import recover_folder, remove_temps_of

USER_FILES = {".notes.tmp-2024.txt": b"mine\n", "holiday.png": b"mine\n", "x.rrd": b"mine\n"}


def _killed_run(out: Path) -> None:
    """A folder as a run killed after listing `a` and while writing `b` leaves it."""
    out.mkdir()
    summary = {
        "schema": 1,
        "versions": {"sim_validate": "0", "mujoco": "4"},
        "passed": True,
        "models": [{"name": "a", "passed": True}],
        "unfinished": ["b", "c/../d"],
    }
    (out / "summary.json").write_text(json.dumps(summary))
    for name in ("a.rrd", "a.png", "b.rrd"):
        (out / name).write_bytes(b"output\n")
    reserve_temp(out / "b.png")
    (out / LOCK_NAME).write_text("pid 999999: sim-validate run")
    for name, data in USER_FILES.items():
        (out / name).write_bytes(data)


def test_recovery_leaves_the_listed_models_and_the_users_files(tmp_path: Path) -> None:
    out = tmp_path / "out"
    _killed_run(out)
    recover_folder(out)
    assert {p.name for p in out.iterdir()} == {"summary.json", "a.rrd", "a.png", *USER_FILES}
    doc = json.loads((out / "summary.json").read_text())
    assert "unfinished" not in doc and [m["name"] for m in doc["models"]] == ["a"]
    assert doc["passed"] is True
    for name, data in USER_FILES.items():
        assert (out / name).read_bytes() == data


def test_recovery_does_nothing_where_no_run_took_the_folder(tmp_path: Path) -> None:
    out = tmp_path / "out"
    _killed_run(out)
    (out / LOCK_NAME).unlink()
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    recover_folder(out)
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    recover_folder(tmp_path / "missing")  # never created: nothing to do, no error


def test_the_temporary_files_of_one_output_only(tmp_path: Path) -> None:
    ours, other = reserve_temp(tmp_path / "m.xml"), reserve_temp(tmp_path / "n.xml")
    (tmp_path / ".m.tmp-svdeadbeefdeadbeef.xml").write_text("a forged name")
    remove_temps_of(tmp_path / "m.xml")
    assert not ours.exists() and other.exists()
    assert (tmp_path / ".m.tmp-svdeadbeefdeadbeef.xml").exists()
