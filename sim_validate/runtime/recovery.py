"""Putting an output folder right after the process that wrote it was killed.

The folder rule (`sim_validate.runtime.folder`) keeps a folder consistent at every instant: each
model `summary.json` lists has both files complete, and every other output of the suite
there belongs to a name in the summary's `unfinished` field. A run killed at any point
therefore leaves only leftovers: temporary files (carrying `mjcf.io.atomic`'s marker), the
outputs of `unfinished` names, that field itself, and the lock. `recover_folder` removes
them as the next run would, so that an interrupted run exits with a clean folder;
`sim_validate.io.supervisor` calls it once the work process has died.

Light on purpose (no numpy, no MuJoCo): it runs in the supervisor within the second an
interruption is allowed to take.
"""

from __future__ import annotations

import contextlib
import fnmatch
import json
import os
import stat
from pathlib import Path
from typing import Any

from mjcf.errors import OutputError
from mjcf.io.atomic import is_temp_name, remove_stale_temps, temp_name_glob, write_text
from mjcf.io.bounded_read import BoundedReadError, read_json
from sim_validate.io.lock import folder_lock
from sim_validate.runtime.safe_names import output_name
from sim_validate.runtime.summary_file import (
    MAX_SUMMARY_BYTES,
    OUTPUT_SUFFIXES,
    SUMMARY,
    is_own_summary,
)

# How long recovery waits for the killed run's output workers to end and drop the lock
# they share with it [s]: each ends within milliseconds of its parent (outputs.py).
LOCK_PATIENCE = 0.5


def _summary(out: Path) -> dict[str, Any] | None:
    path = out / SUMMARY
    try:
        if not stat.S_ISREG(os.lstat(path).st_mode):
            return None
        doc = read_json(path, cap=MAX_SUMMARY_BYTES, what="summary")
    except (OSError, BoundedReadError):
        return None
    return dict(doc) if is_own_summary(doc) else None


def _finished(doc: dict[str, Any]) -> dict[str, Any]:
    """The summary without its `unfinished` field: what a run that ends writes."""
    listed = [m for m in doc["models"] if isinstance(m, dict)]
    result = {k: v for k, v in doc.items() if k != "unfinished"}
    result["passed"] = all(m.get("passed") is True for m in listed)
    return result


def _remove_unlisted(out: Path, names: list[object], listed: set[str]) -> None:
    """Remove OUT/NAME.rrd and .png (regular files only) of each output name in `names`
    that the summary does not list."""
    for name in names:
        if not isinstance(name, str) or output_name(name) != name or name in listed:
            continue
        for suffix in OUTPUT_SUFFIXES:
            p = out / f"{name}{suffix}"
            with contextlib.suppress(OSError):
                if stat.S_ISREG(os.lstat(p).st_mode):
                    p.unlink()


def recover_folder(out: Path) -> None:
    """Remove what a killed run left in output folder `out` (see the module docstring).
    Does nothing if the folder is missing, its summary is not the suite's, or another run
    holds its lock; OutputError if the summary cannot be rewritten."""
    if not out.is_dir() or not os.path.lexists(out / ".sim-validate.lock"):
        return  # the killed run never took the folder: it changed nothing in it
    try:
        with folder_lock(out, patience=LOCK_PATIENCE):
            remove_stale_temps(out)
            doc = _summary(out)
            if doc is None or "unfinished" not in doc:
                return
            listed = {m.get("name") for m in doc["models"] if isinstance(m, dict)}
            unfinished = doc["unfinished"] if isinstance(doc["unfinished"], list) else []
            _remove_unlisted(out, unfinished, {n for n in listed if isinstance(n, str)})
            write_text(out / SUMMARY, json.dumps(_finished(doc), indent=2) + "\n")
    except OutputError:
        return  # another run holds the folder (it cleans up), or the lock is not ours


def remove_temps_of(target: Path) -> None:
    """Remove the temporary files of the single output `target` (`new -o`, `annotate
    -o`) that a killed writer left: names with the suite's marker for that target only."""
    pattern = temp_name_glob(target)
    with contextlib.suppress(OSError):
        for p in target.parent.iterdir():
            if fnmatch.fnmatchcase(p.name, pattern) and is_temp_name(p.name):
                with contextlib.suppress(OSError):
                    if stat.S_ISREG(os.lstat(p).st_mode):
                        p.unlink()
