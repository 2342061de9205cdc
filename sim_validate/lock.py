"""One run at a time per output folder.

Two runs writing one folder at once would each rewrite `summary.json` describing its own
models while the other's files appear beside them. A run therefore holds an exclusive
`flock` on `OUT/.sim-validate.lock` while it writes; a second run refuses at once (exit 2)
naming the holder's process id and command. The lock file is removed when the run ends;
one left by a killed run is free (the kernel drops a dead process's locks) and is taken
over and removed by the next run.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
from collections.abc import Iterator
from pathlib import Path

from mjcf.atomic import os_error_hint
from mjcf.errors import OutputError

LOCK_NAME = ".sim-validate.lock"


def _holder(path: Path) -> str:
    try:
        text = path.read_text(errors="replace").strip()
    except OSError:
        return "another process"
    return text[:200] or "another process"


@contextlib.contextmanager
def folder_lock(directory: Path) -> Iterator[Path]:
    """Hold the lock of output folder `directory` for the block; OutputError if another
    run holds it (naming it) or the lock file cannot be created."""
    path = directory / LOCK_NAME
    while True:
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC | os.O_NOFOLLOW, 0o644)
        except OSError as exc:
            raise OutputError(
                f"cannot lock output directory '{directory}': {os_error_hint(exc, directory)}"
            ) from exc
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise OutputError(
                f"output directory '{directory}' is being written by another sim-validate "
                f"run ({_holder(path)}); wait for it to finish or choose another --out"
            ) from None
        # The file may have been removed (by the holder ending) between open and flock:
        # then this lock guards nothing; take the lock of the file now at that name.
        try:
            same = os.path.samestat(os.fstat(fd), os.stat(path, follow_symlinks=False))
        except FileNotFoundError:
            same = False
        if same:
            break
        os.close(fd)
    try:
        os.ftruncate(fd, 0)
        os.write(fd, f"pid {os.getpid()}: {' '.join(_argv())}".encode()[:400])
    except OSError:
        pass  # the holder's name is a courtesy; the lock itself is held
    try:
        yield path
    finally:
        with contextlib.suppress(OSError):
            os.unlink(path)  # removed while still locked: no one can hold a stale inode
        os.close(fd)


def _argv() -> list[str]:
    import sys

    return ["sim-validate", *sys.argv[1:]][:12]
