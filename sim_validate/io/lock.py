"""One run at a time per output folder.

Two runs writing one folder at once would each rewrite `summary.json` describing its own
models while the other's files appear beside them. A run therefore holds an exclusive
`flock` on `OUT/.sim-validate.lock` while it writes; a second run refuses at once (exit 2)
naming the holder's process id and command (control characters shown as '?'). The lock
file is created exclusively (`O_EXCL | O_NOFOLLOW`: never a link followed, never a FIFO
opened) and removed when the run ends; one left by a killed run is free (the kernel drops
a dead process's locks): the next run locks it, checks it is a regular file of one link
holding what the suite writes, removes it and creates its own. Anything else at that name
is refused (exit 2), never written or removed.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import os
import stat
import time
from collections.abc import Iterator
from pathlib import Path

from mjcf.errors import OutputError
from mjcf.io.atomic import os_error_hint
from sim_validate.io.supervisor import command_pid

LOCK_NAME = ".sim-validate.lock"


# What the suite writes into its lock: "pid N: sim-validate ..." (a file of that name not
# starting so is someone else's, and is refused rather than taken over).
_HOLDER_PREFIX = b"pid "
_HOLDER_MAX = 400
_OPEN_FLAGS = os.O_RDWR | os.O_CLOEXEC | os.O_NOFOLLOW | os.O_NONBLOCK | os.O_NOCTTY


def _printable(text: str) -> str:
    """`text` with control characters (a terminal's escape sequences) shown as '?'."""
    return "".join(c if c.isprintable() else "?" for c in text)


def _holder(fd: int) -> str:
    try:
        text = os.pread(fd, _HOLDER_MAX, 0).decode(errors="replace").strip()
    except OSError:
        return "another process"
    return _printable(text[:200]) or "another process"


def _refuse(directory: Path, path: Path, what: str) -> OutputError:
    return OutputError(
        f"'{path}' is {what}, not the lock sim-validate creates; remove it or choose another "
        f"--out than '{directory}'"
    )


def _open_existing(directory: Path, path: Path) -> int | None:
    """A descriptor of the lock file a run created at `path` (None: it vanished). Refused
    unless a regular file of one link whose content the suite wrote: never a FIFO, a
    device, a symbolic link or a hard link to a file elsewhere."""
    try:
        fd = os.open(path, _OPEN_FLAGS)
    except FileNotFoundError:
        return None
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise _refuse(directory, path, "a symbolic link") from None
        raise OutputError(
            f"cannot lock output directory '{directory}': {os_error_hint(exc, directory)}"
        ) from exc
    st = os.fstat(fd)
    problem = None
    if not stat.S_ISREG(st.st_mode):
        problem = "a FIFO, device or socket"
    elif st.st_nlink != 1:
        problem = f"a file with {st.st_nlink} hard links"
    elif st.st_size and os.pread(fd, len(_HOLDER_PREFIX), 0) != _HOLDER_PREFIX:
        problem = "a file sim-validate did not write"
    if problem is not None:
        os.close(fd)
        raise _refuse(directory, path, problem)
    return fd


def _acquire(directory: Path, path: Path, patience: float) -> int:
    """Create the lock file exclusively and lock it; a stale one a killed run left is
    checked (as `_open_existing`), locked, removed and created afresh. A lock held by
    another process is waited for up to `patience` seconds."""
    deadline = time.monotonic() + patience
    while True:
        try:
            fd = os.open(path, _OPEN_FLAGS | os.O_CREAT | os.O_EXCL, 0o644)
        except FileExistsError:
            fd = None
        except OSError as exc:
            raise OutputError(
                f"cannot lock output directory '{directory}': {os_error_hint(exc, directory)}"
            ) from exc
        fresh = fd is not None
        fd = fd if fd is not None else _open_existing(directory, path)
        if fd is None:
            continue
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = _holder(fd)
            os.close(fd)
            if time.monotonic() < deadline:
                time.sleep(0.01)
                continue
            raise OutputError(
                f"output directory '{directory}' is being written by another sim-validate "
                f"run ({holder}); wait for it to finish or choose another --out"
            ) from None
        if fresh:
            return fd
        # A killed run's lock, now held here: remove it (if it is still the file at that
        # name) and create a fresh one exclusively.
        with contextlib.suppress(OSError):
            if os.path.samestat(os.fstat(fd), os.stat(path, follow_symlinks=False)):
                os.unlink(path)
        os.close(fd)


@contextlib.contextmanager
def folder_lock(directory: Path, *, patience: float = 0.0) -> Iterator[Path]:
    """Hold the lock of output folder `directory` for the block; OutputError if another
    run holds it (naming it) for more than `patience` seconds, or the lock's name is taken
    by anything the suite did not create, or the lock file cannot be created."""
    path = directory / LOCK_NAME
    fd = _acquire(directory, path, patience)
    with contextlib.suppress(OSError):  # the holder's name is a courtesy; the lock is held
        os.write(fd, f"pid {command_pid()}: {' '.join(_argv())}".encode()[:_HOLDER_MAX])
    try:
        yield path
    finally:
        with contextlib.suppress(OSError):
            if os.path.samestat(os.fstat(fd), os.stat(path, follow_symlinks=False)):
                os.unlink(path)  # removed while still locked: no one can hold a stale inode
        os.close(fd)


def _argv() -> list[str]:
    import sys

    return ["sim-validate", *sys.argv[1:]][:12]
