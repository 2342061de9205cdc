"""Every command of the README and of docs/*.md runs when pasted.

Each fenced ```bash, ```sh and ```python block of a page runs, in the page's order, in a
fresh copy of the repository per page (a newcomer pastes them at its root): shell blocks with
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
PAGES = [README, *sorted((ROOT / "docs").glob("*.md"))]
RUN = {"bash", "sh", "python"}
SKIP = re.compile(r"<!-- readme-test: skip: (?P<reason>\S.*?) -->")
# Wall-clock ceiling of one block [s]; the slowest (a full run) takes ~2-4 s here.
BLOCK_TIMEOUT = 120.0
# The README's first screen says what the suite is, the two commands, one picture and one
# failing example; the details live in docs/, where they can be as long as they need.
README_LINES = 250
# Not copied into the working copy: version control, caches, the venv, earlier outputs.
IGNORED = (".git", ".venv", "logs", "__pycache__", ".mypy_cache", ".ruff_cache", ".pytest_cache")


class Block(NamedTuple):
    line: int  # line of the opening fence
    language: str
    text: str
    skip: str  # the reason given, or "" for a block that runs


def readme_blocks(page: Path = README) -> list[Block]:
    lines = page.read_text(encoding="utf-8").splitlines()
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


def _page_id(page: Path) -> str:
    return str(page.relative_to(ROOT))


def test_blocks_are_found_and_skips_say_why() -> None:
    runnable = [
        b for page in PAGES for b in readme_blocks(page) if b.language in RUN and not b.skip
    ]
    assert len(runnable) >= 8, "the documentation lost its examples, or the parser broke"
    assert 1 <= sum(bool(b.skip) for b in readme_blocks(README)) <= 3
    for page in PAGES:
        skipped = [b for b in readme_blocks(page) if b.skip]
        markers = page.read_text(encoding="utf-8").count("<!-- readme-test:")
        assert markers == len(skipped), f"{_page_id(page)}: a marker not directly above a fence"


def test_the_readme_stays_short() -> None:
    assert len(README.read_text(encoding="utf-8").splitlines()) <= README_LINES


@pytest.mark.parametrize(
    ("page", "block"),
    [(p, b) for p in PAGES for b in readme_blocks(p) if b.skip],
    ids=lambda x: _page_id(x) if isinstance(x, Path) else f"line-{x.line}",
)
def test_skipped_blocks_parse(page: Path, block: Block) -> None:
    from sim_validate.cli.main import build_parser

    where = f"{_page_id(page)} line {block.line}"
    for argv in _commands(block.text):
        placeholders = [a for a in argv if re.search(r"[\[\]<>]", a)]
        assert not placeholders, f"{where}: placeholders {placeholders}"
        try:
            build_parser().parse_args(argv)
        except SystemExit as exc:
            pytest.fail(f"{where}: 'sim-validate {shlex.join(argv)}' ({exc})")


def _workspace(tmp: Path) -> tuple[Path, dict[str, str]]:
    repo = tmp / "repo"
    shutil.copytree(ROOT, repo, ignore=shutil.ignore_patterns(*IGNORED))
    (repo / "logs").mkdir()  # a clone has it (logs/README.md), without earlier outputs
    shim = tmp / "bin"
    shim.mkdir()
    (shim / "sim-validate").write_text(
        f'#!/bin/sh\nexec "{sys.executable}" -m sim_validate.cli.main "$@"\n'
    )
    (shim / "sim-validate").chmod(0o755)
    # A script, not a symlink: a venv's interpreter reached through a symlink elsewhere
    # does not find the venv's site-packages.
    (shim / "python").write_text(f'#!/bin/sh\nexec "{sys.executable}" "$@"\n')
    (shim / "python").chmod(0o755)
    env = cli_env(tmp)
    env["PATH"] = f"{shim}:{env.get('PATH', '')}"
    env["PYTHONPATH"] = str(repo)  # the copy's code, so nothing is written into this checkout
    env["MPLCONFIGDIR"] = str(tmp / "mpl")
    return repo, env


@pytest.mark.slow
@pytest.mark.parametrize("page", PAGES, ids=_page_id)
def test_every_block_runs_when_pasted(tmp_path: Path, page: Path) -> None:
    repo, env = _workspace(tmp_path)
    timings = []
    for block in readme_blocks(page):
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
            f"{_page_id(page)} block at line {block.line} ({block.language}) exited "
            f"{r.returncode}:\n"
            f"{block.text}\nstdout:\n{r.stdout[-3000:]}\nstderr:\n{r.stderr[-3000:]}"
        )
    print(f"{_page_id(page)} blocks (line, seconds):", [(ln, round(s, 1)) for ln, s in timings])
