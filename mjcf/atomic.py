"""The one place files are written: a temporary file beside the target, then a rename.

Models (`mjcf.builder`), summaries, recordings and plots (`sim_validate`) all go through it.

A reader (a CI step, a viewer, a person) never sees half a file under the final name: the
bytes go to a temporary file in the same directory (same file system, so the rename is
atomic), are flushed and fsynced, and `os.replace` puts them in place. On any exception,
KeyboardInterrupt included, the temporary file is removed and whatever file already had
the final name is left untouched.

Temporary names are `.{stem}.tmp-{random}{suffix}`: hidden, never equal to a final name,
and ending in the target's suffix so that libraries choosing a format from the file name
(matplotlib's `savefig`) still see `.png`.
"""

from __future__ import annotations

import contextlib
import os
import secrets
from collections.abc import Iterator
from pathlib import Path

from mjcf.errors import OutputError

__all__ = [
    "OutputError",
    "atomic_path",
    "check_output_dir",
    "temp_name_glob",
    "write_bytes",
    "write_text",
]


def temp_name_glob(path: str | os.PathLike[str]) -> str:
    """Glob pattern (relative to the target's directory) matching the temporary files that
    writing `path` may create; for tests and clean-up checks."""
    p = Path(path)
    return f".{p.stem}.tmp-*{p.suffix}"


def check_output_dir(directory: str | os.PathLike[str]) -> Path:
    """Raise OutputError unless `directory` exists, is a directory and is writable.

    Advisory (a file system can still refuse the write; the writers below turn that into
    OutputError too), but it lets a run fail before minutes of simulation, not after.
    Returns the directory as a Path.
    """
    d = Path(directory)
    shown = str(d) or "."
    if not d.exists():
        blocker = next((p for p in d.parents if p.exists() and not p.is_dir()), None)
        if blocker is not None:
            raise OutputError(
                f"output directory '{shown}' cannot be created: '{blocker}' is a file, not a "
                "directory; choose another output directory"
            )
        raise OutputError(
            f"output directory '{shown}' does not exist; create it (mkdir -p '{shown}') "
            "or choose another output directory"
        )
    if not d.is_dir():
        raise OutputError(
            f"output directory '{shown}' is not a directory; choose a directory for the outputs"
        )
    if not os.access(d, os.W_OK | os.X_OK):
        raise OutputError(
            f"output directory '{shown}' is not writable; fix its permissions "
            f"(chmod u+w '{shown}') or choose another output directory"
        )
    return d


def _reserve_temp(target: Path) -> tuple[Path, int]:
    """Create a fresh temporary file beside `target` (O_EXCL: never someone else's) and
    return its path and an open descriptor. Mode 0o666 filtered by the umask, like any
    file the user creates (mkstemp's 0o600 would leak into the final file)."""
    check_output_dir(target.parent)
    for _ in range(16):
        tmp = target.with_name(f".{target.stem}.tmp-{secrets.token_hex(4)}{target.suffix}")
        try:
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_CLOEXEC, 0o666)
        except FileExistsError:
            continue
        except OSError as exc:
            raise OutputError(
                f"cannot create a file in output directory '{target.parent}': "
                f"{exc.strerror}; fix its permissions or choose another output directory"
            ) from exc
        return tmp, fd
    raise OutputError(f"could not find a free temporary name beside '{target}'")


def _fsync_dir(directory: Path) -> None:
    """Make the rename itself durable (POSIX); a no-op where directories cannot be opened."""
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _rename(tmp: Path, target: Path) -> None:
    """Rename the finished `tmp` to `target`, then fsync the directory."""
    try:
        os.replace(tmp, target)
    except IsADirectoryError as exc:
        raise OutputError(
            f"cannot write '{target}': a directory has that name; remove it or choose "
            "another output name"
        ) from exc
    except OSError as exc:
        raise OutputError(f"cannot write '{target}': {exc.strerror}") from exc
    _fsync_dir(target.parent)


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temporary path beside `path` for a library that writes files itself
    (rerun's `save`, matplotlib's `savefig`); when the block ends normally the file is
    fsynced and renamed to `path`. The temporary file exists (empty) when yielded; the
    library may truncate or replace it. If the block raises, or leaves no file behind,
    nothing appears under `path` and an existing file there is untouched."""
    target = Path(path)
    tmp, fd = _reserve_temp(target)
    os.close(fd)
    try:
        yield tmp
        if not tmp.exists():
            raise OutputError(f"nothing was written for '{target}' (the writer left no file)")
        with open(tmp, "rb+") as f:
            os.fsync(f.fileno())
        _rename(tmp, target)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        raise


def write_bytes(path: str | os.PathLike[str], data: bytes) -> Path:
    """Write `data` to `path` atomically; returns the path written."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def write_text(path: str | os.PathLike[str], text: str, *, encoding: str = "utf-8") -> Path:
    """Write `text` to `path` atomically (UTF-8 unless told); returns the path written."""
    return write_bytes(path, text.encode(encoding))
