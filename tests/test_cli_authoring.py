"""The authoring sequence of the README as a newcomer types it: `run`, then `new` and
`check` of a model of one's own, then the recording `run` named is still there; and `new`
writes nothing `check` would refuse."""

from __future__ import annotations

from pathlib import Path

import pytest
from conftest import RunCli, run_main

from sim_validate.cli.commands import check_folder


@pytest.mark.slow
def test_check_keeps_the_recordings_of_run(run_cli: RunCli, tmp_path: Path) -> None:
    assert run_cli("run", "cylinder-crank", "four-bar", "--duration", "0.5").returncode == 0
    before = sorted(p.name for p in (tmp_path / "logs").iterdir())
    new = run_cli("new", "four-bar", "--l1", "0.5", "--l2", "0.2", "--l3", "0.6", "--l4", "0.4",
                  "-o", "my_four_bar.xml")  # fmt: skip
    assert new.returncode == 0, new.stderr
    check = run_cli("check", "my_four_bar.xml", "--duration", "0.5")
    assert check.returncode == 0, check.stdout + check.stderr
    own = tmp_path / "logs" / "check" / "my-four-bar"
    assert sorted(p.name for p in own.iterdir()) == ["my-four-bar.png", "my-four-bar.rrd",
                                                     "summary.json"]  # fmt: skip
    assert f"rerun {Path('logs', 'check', 'my-four-bar', 'my-four-bar.rrd')}" in check.stdout
    after = sorted(p.name for p in (tmp_path / "logs").iterdir())
    assert after == sorted([*before, "check"])  # cylinder-crank.rrd and the rest kept


def test_check_folder_is_one_safe_component_per_model() -> None:
    assert check_folder("models/my_four_bar.xml") == Path("logs/check/my-four-bar")
    hostile = check_folder("../../x/..hidden model.xml")
    assert hostile.parent == Path("logs/check") and ".." not in hostile.name


def test_new_refuses_what_check_would_refuse(
    tmp_path: Path, capfd: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    from mjcf.errors import MetadataError
    from sim_validate.harness import found

    def refuse(*args: object, **kwargs: object) -> None:
        raise MetadataError("mobility is 0, not 1")

    monkeypatch.setattr(found, "prepare", refuse)  # check's pre-checks, as found.py calls them
    out = tmp_path / "fb.xml"
    result = run_main(["new", "four-bar", "--l1", "0.5", "--l2", "0.2", "--l3", "0.6",
                       "--l4", "0.4", "-o", str(out)], capfd)  # fmt: skip
    assert result.returncode == 2
    assert "check would refuse this four-bar (mobility is 0, not 1)" in result.stderr
    assert "--l2 0.2" in result.stderr  # the parameters to change, as given
    assert not out.exists()
