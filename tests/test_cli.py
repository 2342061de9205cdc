"""The command line without surprises: one style of arguments, strict numbers, `--opt=value`
everywhere, bounded messages, the real file names at the end of a run, usage errors as
exit 2, and output that survives an ASCII-only terminal.

Parsing cases run through `main()` in this process (an argument error is raised before
anything imports MuJoCo); the few that simulate use the short FAST scenario.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import CLI, CLI_TIMEOUT, FAST, RunCli, bundled_xml, cli_env, run_main

from mjcf.kinds import KINDS
from sim_validate.cli.arguments import MAX_MESSAGE, MAX_SHOWN, bounded, finite_float, integer
from sim_validate.cli.main import DEFAULT_SEED, build_parser, parameter_help

# The arguments each command needs before an option can be added (what it acts on).
BASES: dict[str, list[str]] = {
    "run": ["run"],
    "check": ["check", "m.xml"],
    "sweep": ["sweep", "four-bar", "--n", "2"],
    "bench": ["bench"],
    **{f"new {k}": ["new", k, "-o", "x.xml"] for k in KINDS},
}


def _subparser(parser: argparse.ArgumentParser, name: str) -> argparse.ArgumentParser:
    (sub,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    chosen: argparse.ArgumentParser = sub.choices[name]
    return chosen


def _command_parser(command: str) -> argparse.ArgumentParser:
    parser = build_parser()
    for word in command.split():
        parser = _subparser(parser, word)
    return parser


def _sample(action: argparse.Action) -> str:
    """A valid value for `action`."""
    if action.choices:
        return str(next(iter(action.choices)))
    if action.type is finite_float:
        return "0.25"
    if action.type is integer:
        return "3"
    return "some.json"


def _value_options() -> list[tuple[str, str]]:
    cases = []
    for command in BASES:
        for action in _command_parser(command)._actions:
            long = [o for o in action.option_strings if o.startswith("--")]
            if long and action.nargs is None and action.help != argparse.SUPPRESS:
                cases.append((command, long[0]))
    return cases


VALUE_OPTIONS = _value_options()


def test_every_command_has_value_options_to_check() -> None:
    seen = {c for c, _ in VALUE_OPTIONS}
    assert seen == set(BASES)
    assert ("new excavator", "--out.l1") in VALUE_OPTIONS and ("run", "--baseline") in VALUE_OPTIONS


@pytest.mark.parametrize(("command", "option"), VALUE_OPTIONS, ids=lambda x: str(x))
def test_opt_equals_value_is_opt_space_value(command: str, option: str) -> None:
    (action,) = [a for a in _command_parser(command)._actions if option in a.option_strings]
    value = _sample(action)
    parser = build_parser()
    spaced = parser.parse_args([*BASES[command], option, value])
    joined = parser.parse_args([*BASES[command], f"{option}={value}"])
    assert spaced == joined
    assert getattr(joined, action.dest) not in (None, action.default) or value == str(
        action.default
    )


@pytest.mark.parametrize(
    "text", ["0_5", "1_000.0", "inf", "-inf", "nan", "NaN", "infinity", "1e999", " 0.5", "0.5 ",
             "0x10", "\u0663", "1/2", "", "e3", "--"],
)  # fmt: skip
def test_numbers_are_read_strictly(text: str) -> None:
    with pytest.raises(argparse.ArgumentTypeError, match="number"):
        finite_float(text)


@pytest.mark.parametrize("text", ["0.5", "-4e-2", ".5", "5.", "1E-3", "+2", "12", "-0", "-.5"])
def test_plain_decimal_numbers_are_accepted(text: str) -> None:
    assert finite_float(text) == float(text)
    # as the value of an option, spaced or joined (argparse alone takes "-4e-2" for an option)
    for argv in (["run", "--target", text], ["run", f"--target={text}"]):
        assert build_parser().parse_args(argv).target == float(text)


@pytest.mark.parametrize("text", ["1_0", "1.0", "\u0663", " 3", "3 ", "1e3", ""])
def test_integers_are_read_strictly(text: str) -> None:
    with pytest.raises(argparse.ArgumentTypeError, match="whole number"):
        integer(text)


@pytest.mark.parametrize(
    ("argv", "fragments"),
    [
        (["run", "--dt", "0_5"], ["--dt", "decimal notation", "'0_5'"]),
        (["run", "--duration=inf"], ["--duration", "finite", "'inf'"]),
        (["new", "four-bar", "-o", "x.xml", "--l1=0_5"], ["--l1", "'0_5'"]),
        (["new", "four-bar", "-o", "x.xml", "--l1", "nan"], ["--l1", "finite"]),
        (["sweep", "four-bar", "--n", "1_0"], ["--n", "whole number", "'1_0'"]),
        (["bench", "--repeat", "2.0"], ["--repeat", "whole number"]),
        (["run", "--dur", "0.5"], ["unrecognized arguments: --dur"]),  # no abbreviations
        (["bench", "--model", "four-bar"], ["unrecognized arguments: --model"]),
        (["new"], ["give a kind", "four-bar"]),
        (["run", "--baseline", "a.json", "--write-baseline", "b.json"], ["not allowed with"]),
    ],
)
def test_usage_errors_exit_2_with_one_line(
    argv: list[str], fragments: list[str], capfd: pytest.CaptureFixture[str]
) -> None:
    r = run_main(argv, capfd)
    assert r.returncode == 2, r
    assert "Traceback" not in r.stderr
    for f in fragments:
        assert f in r.stderr, (f, r.stderr)


@pytest.mark.parametrize(
    "argv",
    [
        ["run", "--dt", "9" * 5_000_000],
        ["check", "x" * 5_000_000 + ".xml"],
        ["run", "y" * 5_000_000],
        ["new", "z" * 5_000_000, "-o", "x.xml"],
        ["new", "four-bar", "-o", "x.xml", "--" + "w" * 5_000_000],
    ],
    ids=["number", "missing-file", "unknown-name", "unknown-kind", "unknown-option"],
)
def test_messages_are_bounded(
    argv: list[str],
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capfd: pytest.CaptureFixture[str],
) -> None:
    monkeypatch.chdir(tmp_path)
    r = run_main(argv, capfd)
    assert r.returncode == 2
    assert 20 < len(r.stderr) <= MAX_MESSAGE + 200, len(r.stderr)
    assert "5,000,0" in r.stderr  # the length of what was cut is said


def test_bounded_keeps_short_messages_and_cuts_long_words() -> None:
    assert bounded("model 'a.xml' does not exist") == "model 'a.xml' does not exist"
    cut = bounded("file " + "p" * 1000 + " missing")
    assert cut.endswith(" missing") and "(1,000 characters)" in cut and len(cut) < MAX_SHOWN + 40


def test_bare_command_prints_usage_and_exits_2(tmp_path: Path) -> None:
    r = subprocess.run(
        CLI, cwd=tmp_path, env=cli_env(tmp_path), capture_output=True, text=True,
        timeout=CLI_TIMEOUT, check=False,
    )  # fmt: skip
    assert r.returncode == 2
    assert r.stderr.startswith("usage: sim-validate") and "give a command" in r.stderr
    assert r.stdout == ""


def test_parameter_help_names_every_parameter_with_its_link_and_unit() -> None:
    for kind, record in KINDS.items():
        texts = parameter_help(kind)
        assert list(texts) == list(record.units), kind
        for name, text in texts.items():
            assert text.endswith(f"[{record.units[name]}]"), (kind, name)
            assert len(text.split()) >= 3, (kind, name, text)  # words, not just the name
    assert "R-P" in parameter_help("cylinder-crank")["l1"]


def test_new_help_lists_each_kind_parameter_with_link_and_unit(
    capsys: pytest.CaptureFixture[str],
) -> None:
    with pytest.raises(SystemExit) as info:
        build_parser().parse_args(["new", "--help"])
    assert info.value.code == 0
    out = capsys.readouterr().out
    for kind in KINDS:
        for name, text in parameter_help(kind).items():
            assert f"--{name}" in out and text in out, (kind, name)
    with pytest.raises(SystemExit):
        build_parser().parse_args(["new", "excavator", "--help"])
    out = capsys.readouterr().out
    assert "--out.l3 M" in out and "H-link" in out and "--alpha RAD" in out and "--branch2" in out


def test_sweep_seed_has_a_default_that_is_printed(capfd: pytest.CaptureFixture[str]) -> None:
    argv = ["sweep", "slider-crank", "--n", "1", "--duration", "0.5"]
    r = run_main([*argv, "--executor", "threads", "--jobs", "1"], capfd)
    assert r.returncode == 0, r.stderr
    assert f"seed {DEFAULT_SEED}" in r.stdout.splitlines()[0]


def test_check_given_a_bundled_name_suggests_run(capfd: pytest.CaptureFixture[str]) -> None:
    r = run_main(["check", "four-bar"], capfd)
    assert r.returncode == 2
    assert "sim-validate run four-bar" in r.stderr and "four_bar.xml" in r.stderr


def test_run_given_a_missing_bundled_file_suggests_the_name(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capfd: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.chdir(tmp_path)
    r = run_main(["run", "four_bar.xml"], capfd)
    assert r.returncode == 2
    assert "'four_bar.xml' does not exist" in r.stderr and "sim-validate run four-bar" in r.stderr
    assert list(tmp_path.iterdir()) == []


def test_check_says_where_it_wrote_by_real_names(tmp_path: Path, run_cli: RunCli) -> None:
    (tmp_path / "my_bar.xml").write_text(bundled_xml("four-bar"))
    r = run_cli("check", "my_bar.xml", "--out", "o", *FAST, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    assert lines[-2] == "wrote o/summary.json, o/my-bar.rrd, o/my-bar.png"
    assert lines[-1] == "open a recording with: rerun o/my-bar.rrd"
    assert all((tmp_path / "o" / f).is_file() for f in ("summary.json", "my-bar.rrd", "my-bar.png"))
    assert "(order p): the dynamics error's order of convergence" in r.stdout


def test_ascii_terminal_and_a_non_ascii_model_name(tmp_path: Path) -> None:
    (tmp_path / "mod\u00e8le.xml").write_text(bundled_xml("slider-crank"))
    env = {**cli_env(tmp_path), "PYTHONIOENCODING": "ascii"}
    r = subprocess.run(
        [*CLI, "run", "mod\u00e8le.xml", "--out", "o", *FAST], cwd=tmp_path, env=env,
        capture_output=True, timeout=CLI_TIMEOUT, check=False,
    )  # fmt: skip
    out = r.stdout.decode("ascii")  # only ASCII reached stdout
    # stderr may hold a notice of rerun's own (Rust) logger, written past Python's streams
    err = r.stderr.decode("utf-8", "replace")
    assert r.returncode == 0, err
    assert "Traceback" not in err
    assert "mod\\xe8le" in out
    assert (tmp_path / "o" / "mod\u00e8le.rrd").is_file()


# numpy's SIMD groups whose sin/cos/arccos differ in the last bit (numpy.show_runtime()
# lists them); disabling a group the CPU lacks (or a name of another architecture) is a
# no-op, so the check runs as on an AVX2 and on an SSE4 machine wherever it runs.
CPU_FEATURES_DISABLED = ("", "X86_V4", "X86_V4 X86_V3")


@pytest.mark.parametrize("disabled", CPU_FEATURES_DISABLED, ids=["as-found", "no-V4", "no-V3"])
def test_bundled_check_says_the_models_are_current(tmp_path: Path, disabled: str) -> None:
    r = subprocess.run(
        [sys.executable, "-m", "mjcf.bundled", "--check"], cwd=tmp_path,
        env={**os.environ, "NPY_DISABLE_CPU_FEATURES": disabled},
        capture_output=True, text=True, timeout=CLI_TIMEOUT, check=False,
    )  # fmt: skip
    assert r.returncode == 0, r.stdout + r.stderr
    assert r.stdout.startswith("the bundled models are current:")
