"""The output-folder rule: `summary.json` describes exactly the suite's files in its folder.

Each `run` or `check` into a folder replaces that folder's earlier outputs. Once every
input is checked and the folder's lock is held (`sim_validate.io.lock`), the run:

1. removes the temporary files a killed run left (names carrying `mjcf.io.atomic`'s marker);
2. rewrites `summary.json` with no models, naming in `unfinished` this run's models and
   those of the earlier summary (listed or unfinished there): the files under those names
   are no longer described by any summary (a failure here, e.g. an immutable or read-only
   summary, stops the run before anything else is touched; a `summary.json` the suite did
   not write is refused before anything is simulated, and so left with every file it names);
3. removes the recordings and plots under those earlier names (regular files only;
   files the suite did not write are left alone);
4. as each model's two files are complete, renames them into place together with a
   summary that lists them (`runner`); at the end `unfinished` is gone.

So at every moment, a killed run included, each model listed in `summary.json` has both
files complete, and any other recording or plot of the suite in the folder belongs to a
name in `unfinished`, which the next run removes.
"""

from __future__ import annotations

import contextlib
import os
import signal
import stat
import threading
from collections.abc import Iterator, Sequence
from pathlib import Path
from types import FrameType
from typing import Any

from mjcf.errors import OutputError
from mjcf.io.atomic import remove_stale_temps, stage_bytes, write_text
from mjcf.io.bounded_read import BoundedReadError, read_json
from sim_validate.harness.scenario import Scenario
from sim_validate.runtime.safe_names import output_name
from sim_validate.runtime.summary import summary_document, to_json_text
from sim_validate.runtime.summary_file import (
    MAX_SUMMARY_BYTES,
    OUTPUT_SUFFIXES,
    SUMMARY,
    is_own_summary,
)
from sim_validate.validate import ModelReport


def document(
    reports: Sequence[ModelReport], scenario: Scenario, unfinished: Sequence[str]
) -> dict[str, Any]:
    """The summary of the complete `reports`, and the names whose files are not listed
    (the field is left out once nothing is unfinished: a finished run's summary is then
    the document `--json` prints)."""
    doc = summary_document(reports, scenario)
    return {**doc, "unfinished": list(unfinished)} if unfinished else doc


def write_summary_of(
    out: Path, reports: Sequence[ModelReport], scenario: Scenario, unfinished: Sequence[str]
) -> Path:
    """Write OUT/summary.json atomically."""
    return write_text(out / SUMMARY, to_json_text(document(reports, scenario, unfinished)))


def stage_summary(
    out: Path, reports: Sequence[ModelReport], scenario: Scenario, unfinished: Sequence[str]
) -> Path:
    """The summary written and fsynced under a temporary name, for `atomic.commit`."""
    return stage_bytes(
        out / SUMMARY, to_json_text(document(reports, scenario, unfinished)).encode()
    )


def _safe_name(name: object) -> str | None:
    """A model name read from an earlier summary, if it is an output name the suite makes
    (`sim_validate.runtime.safe_names`): only such names can be files of the suite's."""
    return name if isinstance(name, str) and name and output_name(name) == name else None


def earlier_summary(out: Path) -> dict[str, Any] | None:
    """The folder's current summary (None if there is none); OutputError if a file of
    that name is not a summary the suite wrote (it is then left as it is, and so is every
    file it lists)."""
    path = out / SUMMARY
    try:
        mode = os.lstat(path).st_mode
    except FileNotFoundError:
        return None
    except OSError as exc:
        raise OutputError(f"cannot read '{path}': {exc.strerror}") from None
    if not stat.S_ISREG(mode):
        return None  # refused by check_target before anything is written
    try:
        doc = read_json(path, cap=MAX_SUMMARY_BYTES, what="summary")
    except BoundedReadError as exc:
        doc, why = None, str(exc)
    else:
        why = "it is not a summary sim-validate wrote"
    if not is_own_summary(doc):
        raise OutputError(
            f"refusing to replace '{path}': {why}; move it away or choose another --out"
        )
    return dict(doc)


def earlier_names(out: Path) -> list[str]:
    """The model names the folder's current summary lists or calls unfinished."""
    doc = earlier_summary(out)
    if doc is None:
        return []
    names: list[object] = [m.get("name") for m in doc["models"] if isinstance(m, dict)]
    unfinished = doc.get("unfinished")
    if isinstance(unfinished, list):
        names += unfinished
    return [n for n in dict.fromkeys(_safe_name(x) for x in names) if n is not None]


@contextlib.contextmanager
def signals_deferred() -> Iterator[None]:
    """SIGINT and SIGTERM held back for the block (a few renames: milliseconds), so that
    a step that must be whole is; then handled as they would have been. A no-op off the
    main thread. (Python-level: blocking the signals with a mask would not do, the kernel
    then delivers them to another thread and Python still runs its handler here.)"""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught: list[int] = []

    def hold(signum: int, frame: FrameType | None) -> None:
        caught.append(signum)

    held = (signal.SIGINT, signal.SIGTERM)
    old = {s: signal.signal(s, hold) for s in held}
    try:
        yield
    finally:
        for s, handler in old.items():
            signal.signal(s, handler)
        if caught:
            handler = old[signal.Signals(caught[0])]
            if callable(handler):
                handler(caught[0], None)
            elif handler == signal.SIG_DFL:
                os.kill(os.getpid(), caught[0])


def remove_outputs(out: Path, name: str) -> None:
    """Remove OUT/NAME.rrd and OUT/NAME.png where they are regular files."""
    for suffix in OUTPUT_SUFFIXES:
        p = out / f"{name}{suffix}"
        with contextlib.suppress(FileNotFoundError):
            if stat.S_ISREG(os.lstat(p).st_mode):
                p.unlink()


def start_folder(out: Path, scenario: Scenario, names: Sequence[str], unlisted: list[str]) -> None:
    """Steps 1-3 of the rule above, for a run of models `names` (the lock held). Once the
    first summary is written, `unlisted` receives every name whose files no summary lists
    any more (this run's and the earlier summary's): what an interrupted run removes. If
    that first write fails, nothing of the earlier outputs has changed."""
    remove_stale_temps(out)
    earlier = [n for n in earlier_names(out) if n not in names]
    write_summary_of(out, [], scenario, [*names, *earlier])
    unlisted += [*names, *earlier]
    for name in [*names, *earlier]:
        remove_outputs(out, name)
    write_summary_of(out, [], scenario, names)
