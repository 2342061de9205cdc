"""Every command of the README runs when pasted.

Each fenced ```bash, ```sh and ```python block of README.md runs, in the order of the
README, in a copy of the repository (a newcomer pastes them at its root): shell blocks with
`bash -e -o pipefail` (every command must succeed), Python blocks with the venv's
interpreter. State carries over, as it does for the reader (`crank.xml` written by one
block is checked by a later one). `sim-validate` and `python` are this venv's (a shim
directory first on PATH), importing the copy's code.

The one rule for blocks that must not run: a block directly preceded by the line
`<!-- readme-test: skip: REASON -->` is not run (the install lines, which create a venv and
reach a package index; the performance measurements, minutes of both cores). Each of its
`sim-validate` commands is still parsed by the real argument parser, so a command that
cannot be pasted (an option that does not exist, a placeholder such as `[--json]`) fails
here too. Blocks of
other languages (```yaml, the unlabelled example output) are text, not commands.
"""

from __future__ import annotations

import re
import shlex
import shutil
import subprocess
import sys
import time
from pathlib import Path
from typing import NamedTuple

import pytest
from conftest import cli_env

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
RUN = {"bash", "sh", "python"}
SKIP = re.compile(r"<!-- readme-test: skip: (?P<reason>\S.*?) -->")
# Wall-clock ceiling of one block [s]; the slowest (a full run) takes ~2-4 s here.
BLOCK_TIMEOUT = 120.0
# Not copied into the working copy: version control, caches, the venv, earlier outputs.
IGNORED = (".git", ".venv", "logs", "__pycache__", ".mypy_cache", ".ruff_cache", ".pytest_cache")


class Block(NamedTuple):
    line: int  # line of the opening fence
    language: str
    text: str
    skip: str  # the reason given, or "" for a block that runs


def readme_blocks() -> list[Block]:
    lines = README.read_text(encoding="utf-8").splitlines()
    blocks: list[Block] = []
    i = 0
    while i < len(lines):
        m = re.fullmatch(r"```(\w*)\s*", lines[i])
        if not m:
            i += 1
            continue
        end = next(j for j in range(i + 1, len(lines)) if lines[j].startswith("```"))
        before = lines[i - 1] if i > 0 else ""
        skip = SKIP.fullmatch(before.strip())
        text = "\n".join(lines[i + 1 : end]) + "\n"
        blocks.append(Block(i + 1, m.group(1), text, skip.group("reason") if skip else ""))
        i = end + 1
    return blocks


def _commands(text: str) -> list[list[str]]:
    """The argument lists of every `sim-validate` command in shell text."""
    found = []
    for line in text.splitlines():
        lexer = shlex.shlex(line, posix=True, punctuation_chars=True)
        lexer.whitespace_split = True
        lexer.commenters = "#"
        tokens = list(lexer)
        for k, tok in enumerate(tokens):
            if tok == "sim-validate":
                rest = tokens[k + 1 :]
                stop = next((j for j, t in enumerate(rest) if t in {";", "&&", "||", "|"}), None)
                found.append(rest[:stop])
    return found


def test_blocks_are_found_and_skips_say_why() -> None:
    blocks = readme_blocks()
    runnable = [b for b in blocks if b.language in RUN and not b.skip]
    assert len(runnable) >= 8, "the README lost its examples, or the parser broke"
    skipped = [b for b in blocks if b.skip]
    assert 1 <= len(skipped) <= 3, [b.line for b in skipped]
    text = README.read_text(encoding="utf-8")
    markers = text.count("<!-- readme-test:")
    assert markers == len(skipped), "a readme-test marker not directly above a fence"


@pytest.mark.parametrize(
    "block", [b for b in readme_blocks() if b.skip], ids=lambda b: f"line-{b.line}"
)
def test_skipped_blocks_parse(block: Block) -> None:
    from sim_validate.cli.main import build_parser

    for argv in _commands(block.text):
        placeholders = [a for a in argv if re.search(r"[\[\]<>]", a)]
        assert not placeholders, f"README line {block.line}: placeholders {placeholders}"
        try:
            build_parser().parse_args(argv)
        except SystemExit as exc:
            pytest.fail(f"README line {block.line}: 'sim-validate {shlex.join(argv)}' ({exc})")


def _workspace(tmp: Path) -> tuple[Path, dict[str, str]]:
    repo = tmp / "repo"
    shutil.copytree(ROOT, repo, ignore=shutil.ignore_patterns(*IGNORED))
    shim = tmp / "bin"
    shim.mkdir()
    (shim / "sim-validate").write_text(
        f'#!/bin/sh\nexec "{sys.executable}" -m sim_validate.cli.main "$@"\n'
    )
    (shim / "sim-validate").chmod(0o755)
    (shim / "python").symlink_to(sys.executable)
    env = cli_env(tmp)
    env["PATH"] = f"{shim}:{env.get('PATH', '')}"
    env["PYTHONPATH"] = str(repo)  # the copy's code, so nothing is written into this checkout
    env["MPLCONFIGDIR"] = str(tmp / "mpl")
    return repo, env


@pytest.mark.slow
def test_every_readme_block_runs_when_pasted(tmp_path: Path) -> None:
    repo, env = _workspace(tmp_path)
    timings = []
    for block in readme_blocks():
        if block.language not in RUN or block.skip:
            continue
        if block.language == "python":
            argv = [sys.executable, "-c", block.text]
        else:
            argv = ["bash", "-e", "-o", "pipefail", "-c", block.text]
        t = time.perf_counter()
        r = subprocess.run(
            argv, cwd=repo, env=env, capture_output=True, text=True, timeout=BLOCK_TIMEOUT,
            check=False,
        )  # fmt: skip
        timings.append((block.line, time.perf_counter() - t))
        assert r.returncode == 0, (
            f"README block at line {block.line} ({block.language}) exited {r.returncode}:\n"
            f"{block.text}\nstdout:\n{r.stdout[-3000:]}\nstderr:\n{r.stderr[-3000:]}"
        )
    print("README blocks (line, seconds):", [(line, round(s, 1)) for line, s in timings])
