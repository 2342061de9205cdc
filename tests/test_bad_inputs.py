"""Every bad input gets one specific message on stderr, exit code 2, no traceback, and
nothing is written: not over the previous run's outputs, not anywhere else.

The table is `(id, files, args, fragments)`: `files` are written into a fresh working
directory that also holds `out/`, an output directory full of a previous run's outputs;
the command `sim-validate ARGS` runs there as a subprocess; its stderr must contain every
fragment (case-insensitively) and the working directory must be byte-identical afterwards.

Hand-broken copies of every bundled model are derived from the bundled XML text below
(`BREAKAGES`), so the table follows the models as they are regenerated. A copy keeps the
bundled file name: its outputs would land exactly on the good outputs already in `out/`.

The whole table runs through `main()` in the test process (a real process costs ~0.7 s
of CPU, mostly importing MuJoCo); one case of each family of error runs again as a real
`python -m sim_validate.cli` process, exit code and stderr as CI sees them.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import pytest
from conftest import (
    FAST,
    PNG_SIGNATURE,
    RunCli,
    bundled_names,
    bundled_xml,
    custom_field,
    drop_element,
    drop_field,
    field_value,
    replace_once,
    run_main,
    set_field,
    snapshot,
)


@dataclass(frozen=True)
class Case:
    id: str
    args: tuple[str, ...]
    fragments: tuple[str, ...]
    files: dict[str, str] = field(default_factory=dict)


def _file(name: str) -> str:
    """A bundled model's file name, as a broken copy keeps it: four-bar -> four_bar.xml."""
    return name.replace("-", "_") + ".xml"


# --- breaking a bundled model ------------------------------------------------------------


def _move_site(text: str, site: str, dx: float) -> str:
    """Move site `site` by dx metres along x (opens a loop the site closes)."""
    m = re.search(rf'<site name="{re.escape(site)}"[^>]*/>', text)
    assert m, f"no site {site!r} in the model text"
    old = m.group(0)
    pos = re.search(r'pos="([^"]*)"', old)
    if pos:
        x, y, z = (float(v) for v in pos.group(1).split())
        new = old.replace(pos.group(0), f'pos="{x + dx!r} {y!r} {z!r}"')
    else:
        new = old.replace("/>", f' pos="{dx!r} 0 0"/>')
    return text[: m.start()] + new + text[m.end() :]


def _loop_sites(text: str) -> tuple[str, str, str]:
    """(equality, site1, site2) of the model's first loop-closing connect."""
    m = re.search(r'<connect name="([^"]+)"[^>]*site1="([^"]+)" site2="([^"]+)"', text)
    assert m, "no site-form <connect> in the model text"
    return m.group(1), m.group(2), m.group(3)


def _joint_names(text: str) -> list[str]:
    return re.findall(r'<joint name="([^"]+)"', text)


def _retarget_actuator(text: str) -> tuple[str, str, str]:
    """Point the input's actuator at another joint; returns (text, input joint, other)."""
    act, inp = field_value(text, "actuator"), field_value(text, "input_joint")
    other = next(j for j in _joint_names(text) if j != inp)
    m = re.search(rf'<general name="{re.escape(act)}" joint="{re.escape(inp)}"', text)
    assert m, f"no actuator {act!r} on joint {inp!r} in the model text"
    new = m.group(0).replace(f'joint="{inp}"', f'joint="{other}"')
    return text[: m.start()] + new + text[m.end() :], inp, other


def _first_parameter(text: str) -> str:
    m = re.search(r'name="sim_validate:parameter:([^"]+)"', text)
    assert m
    return m.group(1)


# Each breakage: (short id, function of the bundled text -> (broken text, fragments)).
Breakage = Callable[[str], tuple[str, tuple[str, ...]]]


def _no_metadata(t: str) -> tuple[str, tuple[str, ...]]:
    # No metadata is no longer bad input (the chain is recognised, tests/test_recognise*):
    # no metadata and no closed loop is.
    bare = drop_element(drop_element(t, "custom"), "equality")
    return bare, ("no chain the suite can recognise", "carries no sim_validate metadata")


def _unknown_joint(t: str) -> tuple[str, tuple[str, ...]]:
    inp = field_value(t, "input_joint")
    return set_field(t, "input_joint", "no_such_joint"), ("'no_such_joint'", repr(inp))


def _unknown_actuator(t: str) -> tuple[str, tuple[str, ...]]:
    act = field_value(t, "actuator")
    return set_field(t, "actuator", "no_such_actuator"), ("'no_such_actuator'", repr(act))


def _unknown_site(t: str) -> tuple[str, tuple[str, ...]]:
    m = re.search(r'<text name="sim_validate:site:([^"]+)" data="([^"]+)"/>', t)
    assert m
    point, site = m.group(1), m.group(2)
    return set_field(t, f"site:{point}", "no_such_site"), ("'no_such_site'", repr(site))


def _open_loop(t: str) -> tuple[str, tuple[str, ...]]:
    eq, _, site2 = _loop_sites(t)
    return _move_site(t, site2, 0.01), (eq, "0.01", " m")


def _weld_loop(t: str) -> tuple[str, tuple[str, ...]]:
    eq, _, _ = _loop_sites(t)
    old = f'<connect name="{eq}"'
    return replace_once(t, old, f'<weld name="{eq}"'), (repr(eq), "site-form <connect")


def _first_body(t: str) -> str:
    m = re.search(r'<body name="([^"]+)"', t)
    assert m
    return m.group(1)


def _mobility_zero(t: str) -> tuple[str, tuple[str, ...]]:
    """Weld the first moving body to the world where it stands: the loop still closes,
    nothing can move."""
    weld = f'\n    <weld name="stuck" body1="{_first_body(t)}"/>'
    return replace_once(t, "<equality>", "<equality>" + weld), ("mobility is 0, not 1", "rank")


def _mobility_two(t: str) -> tuple[str, tuple[str, ...]]:
    """An extra slide (vertical, in the plane) in the first moving body: two freedoms."""
    m = re.search(r'<body name="[^"]+"[^>]*>', t)
    assert m
    extra = '\n      <joint name="extra_slide" type="slide" axis="0 0 1"/>'
    return t[: m.end()] + extra + t[m.end() :], ("mobility is 2, not 1", "rank")


def _actuator_elsewhere(t: str) -> tuple[str, tuple[str, ...]]:
    broken, inp, other = _retarget_actuator(t)
    return broken, (repr(other), repr(inp))


def _compile_error(t: str) -> tuple[str, tuple[str, ...]]:
    broken = replace_once(t, "<worldbody>", "<worldbody>\n    <bogus/>")
    line = broken[: broken.index("<bogus/>")].count("\n") + 1
    return broken, ("bogus", f"line {line}")


def _missing_field(t: str) -> tuple[str, tuple[str, ...]]:
    return drop_field(t, "input_joint"), ("sim_validate:input_joint", "missing")


def _wrong_type(t: str) -> tuple[str, tuple[str, ...]]:
    m = custom_field(t, "initial_input")
    broken = t[: m.start()] + '<text name="sim_validate:initial_input" data="low"/>' + t[m.end() :]
    return broken, ("sim_validate:initial_input", "<numeric>", "'low'")


def _negative_length(t: str) -> tuple[str, tuple[str, ...]]:
    p = _first_parameter(t)
    value = field_value(t, f"parameter:{p}")
    return set_field(t, f"parameter:{p}", f"-{value}"), (f"{p}=-", "> 0")


def _zero_length(t: str) -> tuple[str, tuple[str, ...]]:
    p = _first_parameter(t)
    return set_field(t, f"parameter:{p}", "0"), (f"{p}=0", "> 0")


def _unknown_kind(t: str) -> tuple[str, tuple[str, ...]]:
    known = "known kinds: 'cylinder-crank', 'four-bar'"
    return set_field(t, "kind", "scissor-lift"), ("'scissor-lift'", known)


def _bad_branch(t: str) -> tuple[str, tuple[str, ...]]:
    n = len(field_value(t, "branch").split())
    return set_field(t, "branch", " ".join(["2"] * n)), ("sim_validate:branch", "+1 or -1")


# Applied to every bundled model.
EVERY_MODEL: tuple[tuple[str, Breakage], ...] = (
    ("no-metadata", _no_metadata),
    ("unknown-input-joint", _unknown_joint),
    ("open-loop", _open_loop),
)
# Each applied to one bundled model, in turn (keeps the table ~40 processes).
ROUND_ROBIN: tuple[tuple[str, Breakage], ...] = (
    ("compile-error", _compile_error),
    ("unknown-actuator", _unknown_actuator),
    ("unknown-site", _unknown_site),
    ("loop-not-a-connect", _weld_loop),
    ("mobility-zero", _mobility_zero),
    ("mobility-two", _mobility_two),
    ("actuator-not-on-input", _actuator_elsewhere),
    ("missing-field", _missing_field),
    ("wrong-type", _wrong_type),
    ("negative-length", _negative_length),
    ("zero-length", _zero_length),
    ("unknown-kind", _unknown_kind),
    ("bad-branch", _bad_branch),
)


def _model_cases() -> list[Case]:
    names = bundled_names()
    cases = []
    plan = [(n, b) for n in names for b in EVERY_MODEL]
    plan += [(names[i % len(names)], b) for i, b in enumerate(ROUND_ROBIN)] if names else []
    for name, (bid, breakage) in plan:
        broken, fragments = breakage(bundled_xml(name))
        f = _file(name)
        cases.append(Case(f"{name}:{bid}", ("run", f, "--out", "out"), fragments, {f: broken}))
    for i, name in enumerate(names):
        # A stroke target beyond the far end of the actuator's stroke.
        cases.append(
            Case(
                f"{name}:target-outside-stroke",
                ("run", name, "--out", "out", "--target", "99"),
                ("stroke target 99", "outside the actuator's stroke"),
            )
        )
        if i == 0:
            # check, not run: the authoring command gets the same answers.
            broken, fragments = _no_metadata(bundled_xml(name))
            cases.append(
                Case(f"{name}:check-no-metadata", ("check", "m.xml", "--out", "out"), fragments,
                     {"m.xml": broken})
            )  # fmt: skip
    return cases


NEW = ("new", "cylinder-crank", "-o", "new.xml")
GENERIC: tuple[Case, ...] = (
    Case("missing-file", ("run", "missing.xml", "--out", "out"),
         ("'missing.xml'", "does not exist")),
    Case("missing-file-check", ("check", "nowhere/m.xml"), ("'nowhere/m.xml'", "does not exist")),
    Case("empty-file", ("run", "model.xml", "--out", "out"), ("model.xml", "empty"),
         {"model.xml": ""}),
    Case("not-xml", ("run", "model.xml", "--out", "out"), ("model.xml", "not xml"),
         {"model.xml": "l1 = 0.5\nl2 = 0.3\n"}),
    Case("xml-not-mjcf", ("run", "model.xml", "--out", "out"), ("model.xml", "<mujoco>"),
         {"model.xml": "<html><body><p>a crank</p></body></html>\n"}),
    Case("not-text", ("run", "model.xml", "--out", "out"), ("cannot read model file", "utf-8"),
         {"model.xml": "<mujoco>\udcff</mujoco>"}),
    Case("missing-include", ("run", "model.xml", "--out", "out"),
         ("error opening file 'parts.xml'", "element 'include', line 2"),
         {"model.xml": '<mujoco>\n  <include file="parts.xml"/>\n</mujoco>\n'}),
    Case("directory-as-model", ("run", "out", "--out", "out"), ("'out'", "directory")),
    Case("unknown-model-name", ("run", "cylinder-cranks", "--out", "out"),
         ("unknown model 'cylinder-cranks'", "cylinder-crank, four-bar")),
    Case("same-name-twice", ("run", "four-bar", "four-bar", "--out", "out"),
         ("same outputs", "four-bar")),
    Case("out-under-a-file", ("run", "four-bar", "--out", "notes.txt/out"),
         ("'notes.txt' is a file, not a directory",), {"notes.txt": "a regular file\n"}),
    Case("out-is-a-file", ("run", "four-bar", "--out", "notes.txt"),
         ("'notes.txt'", "not a directory"), {"notes.txt": "a regular file\n"}),
    Case("bad-model-creates-no-out-dir", ("run", "model.xml", "--out", "fresh/out"),
         ("'model.xml'", "empty"), {"model.xml": " \n"}),
    Case("output-name-taken-by-a-directory", ("run", "four-bar", "--out", "taken"),
         ("cannot write 'taken/four-bar.rrd'", "a directory has that name"),
         {"taken/four-bar.rrd/keep": "a directory where the recording would go\n"}),
    Case("unknown-option", ("run", "four-bar", "--frobnicate", "--out", "out"),
         ("unrecognized arguments: --frobnicate",)),
    Case("unknown-command", ("simulate", "four-bar"), ("invalid choice: 'simulate'",)),
    Case("non-numeric-option", ("run", "four-bar", "--duration", "long"),
         ("--duration", "must be a number", "'long'")),
    Case("negative-duration", ("run", "four-bar", "--out", "out", "--duration", "-1"),
         ("duration must be > 0",)),
    Case("timestep-longer-than-run", ("run", "four-bar", "--out", "out", "--duration", "0.5",
                                      "--dt", "0.1"), ("timestep must be", "duration / 10")),
    Case("target-in-two-units", ("run", "four-bar", "slider-crank", "--out", "out", "--target",
                                 "2"), ("slider_crank.xml", "stroke target 2 m", "outside")),
    Case("check-two-models", ("check", "a.xml", "b.xml"), ("unrecognized arguments: b.xml",)),
    Case("new-unknown-kind", ("new", "scissor-lift", "-o", "new.xml", "--l1", "1"),
         ("invalid choice: 'scissor-lift'", "cylinder-crank", "excavator")),
    Case("new-no-parameters", NEW, ("missing l1, l2, e",)),
    Case("new-missing-parameter", (*NEW, "--l1", "0.5", "--l2", "0.3"), ("missing e",)),
    Case("new-parameter-without-value", (*NEW, "--l1", "0.5", "--l2", "0.3", "--e"),
         ("--e", "expected one argument")),
    Case("new-non-numeric", (*NEW, "--l1", "0.5", "--l2", "abc", "--e", "0.05"),
         ("--l2", "must be a number", "'abc'")),
    Case("new-not-finite", (*NEW, "--l1", "0.5", "--l2", "nan", "--e", "0.05"),
         ("--l2", "finite", "'nan'")),
    Case("new-negative-length", (*NEW, "--l1", "0.5", "--l2", "-0.3", "--e", "0.05"),
         ("> 0", "l2=-0.3")),
    Case("new-zero-length", (*NEW, "--l1", "0", "--l2", "0.3", "--e", "0.05"), ("> 0", "l1=0")),
    Case("new-unknown-parameter", (*NEW, "--l1", "0.5", "--l2", "0.3", "--e", "0.05", "--l4",
                                   "1"), ("unrecognized arguments: --l4",)),
    Case("new-offset-too-large", (*NEW, "--l1", "0.5", "--l2", "0.3", "--e", "0.9"),
         ("cannot assemble", "e", "l1 + l2")),
    Case("new-four-bar-cannot-close", ("new", "four-bar", "-o", "new.xml", "--l1", "2", "--l2",
                                       "0.2", "--l3", "0.3", "--l4", "0.4"),
         ("four-bar cannot assemble", "l2 + l3 + l4")),
    Case("new-links-too-short", (*NEW, "--l1", "1e-9", "--l2", "1e-9", "--e", "0"),
         ("MuJoCo cannot compile", "fromto points too close", "metres")),
    Case("new-bad-branch", (*NEW, "--l1", "0.5", "--l2", "0.3", "--e", "0.05", "--branch", "3"),
         ("branch must be +1 or -1", "3")),
    Case("new-branch2-not-excavator", (*NEW, "--l1", "0.5", "--l2", "0.3", "--e", "0.05",
                                       "--branch2", "1"), ("--branch2", "chains in series only")),
    Case("new-would-overwrite", ("new", "cylinder-crank", "-o", "notes.txt", "--l1", "0.5",
                                 "--l2", "0.3", "--e", "0.05"), ("'notes.txt' exists", "--force"),
         {"notes.txt": "a regular file\n"}),
    Case("new-into-missing-dir", ("new", "cylinder-crank", "-o", "nowhere/new.xml", "--l1", "0.5",
                                  "--l2", "0.3", "--e", "0.05"), ("'nowhere'", "does not exist")),
    Case("new-output-is-a-directory", ("new", "cylinder-crank", "-o", "out", "--force", "--l1",
                                       "0.5", "--l2", "0.3", "--e", "0.05"),
         ("'out' is a directory",)),
    Case("new-without-output", ("new", "cylinder-crank", "--l1", "0.5"),
         ("-o/--output", "required")),
)  # fmt: skip

CASES: tuple[Case, ...] = (*GENERIC, *_model_cases())


def _prepare(root: Path, case: Case) -> Path:
    """A working directory for `case`: its files and `out/` holding a previous run's
    outputs under every name a run could write."""
    work = root / re.sub(r"[^A-Za-z0-9_.-]", "_", case.id)
    out = work / "out"
    out.mkdir(parents=True)
    (out / "summary.json").write_text(
        '{"schema": 1, "versions": {"sim_validate": "0"}, "passed": true, "models": []}\n'
    )
    for name in (*bundled_names(), "model", "m", "missing", "a"):
        (out / f"{name}.rrd").write_bytes(b"previous recording of " + name.encode())
        (out / f"{name}.png").write_bytes(PNG_SIGNATURE + b"previous plot of " + name.encode())
    for name, text in case.files.items():
        (work / name).parent.mkdir(parents=True, exist_ok=True)
        (work / name).write_bytes(text.encode("utf-8", "surrogateescape"))
    return work


def _argv(case: Case) -> list[str]:
    """The case's arguments, with a short scenario for `run` (figures do not matter here)."""
    short = case.args[0] == "run" and "--duration" not in case.args
    return [*case.args, *(FAST if short else ())]


def _check(case: Case, code: int, out: str, err: str, before: object, after: object) -> None:
    shown = f"\nargs: {case.args}\nstderr:\n{err}\nstdout:\n{out[-2000:]}"
    assert "Traceback" not in err, shown
    assert code == 2, shown
    lines = [line for line in err.splitlines() if line.strip()]
    assert lines and lines[0].startswith("sim-validate"), shown
    for fragment in case.fragments:
        assert fragment.lower() in err.lower(), f"missing {fragment!r} in the message" + shown
    assert before == after, "the failed run wrote or changed files" + shown


def test_table_is_large_and_covers_every_bundled_model() -> None:
    assert len({c.id for c in CASES}) == len(CASES), "case ids must be distinct"
    assert len({c.fragments for c in CASES}) >= 25
    assert bundled_names(), "mjcf.bundled.BUNDLED lists no model"
    for name in bundled_names():
        hand_broken = [c for c in CASES if c.id.startswith(f"{name}:") and c.files]
        assert len(hand_broken) >= len(EVERY_MODEL) + 1, name


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_bad_input(
    case: Case, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capfd: pytest.CaptureFixture[str]
) -> None:
    """The whole table through `main()` in this process (cheap)."""
    work = _prepare(tmp_path, case)
    monkeypatch.chdir(work)
    before = snapshot(work)
    r = run_main(_argv(case), capfd)
    _check(case, r.returncode, r.stdout, r.stderr, before, snapshot(work))


# One case per family of error, run as a real process: what CI sees.
AS_PROCESS = (
    "missing-file",
    "not-xml",
    "unknown-option",
    "new-into-missing-dir",
    "target-in-two-units",
    *(f"{n}:{b}" for n, b in zip(bundled_names(), ("compile-error", "open-loop", "no-metadata",
                                                   "unknown-input-joint"), strict=False)),
)  # fmt: skip


@pytest.mark.parametrize("case", [c for c in CASES if c.id in AS_PROCESS], ids=lambda c: c.id)
def test_bad_input_as_a_process(case: Case, tmp_path: Path, run_cli: RunCli) -> None:
    work = _prepare(tmp_path, case)
    before = snapshot(work)
    r = run_cli(*_argv(case), cwd=work)
    _check(case, r.returncode, r.stdout, r.stderr, before, snapshot(work))
