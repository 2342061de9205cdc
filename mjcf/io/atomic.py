"""The one place files are written: a temporary file beside the target, then a rename.

Models (`mjcf.build.builder`), summaries, recordings and plots (`sim_validate`) all go through it.

A reader (a CI step, a viewer, a person) never sees half a file under the final name: the
bytes go to a temporary file in the same directory (same file system, so the rename is
atomic), are flushed and fsynced, and `os.replace` puts them in place. On any exception,
KeyboardInterrupt included, the temporary file is removed and whatever file already had
the final name is left untouched.

Temporary names are `.{stem}.tmp-sv{random}{check}{suffix}`: hidden, never equal to a
final name, and ending in the target's suffix so that libraries choosing a format from the
file name (matplotlib's `savefig`) still see `.png`. `check` is a keyed hash of the rest of
the name, a marker only this module writes: clean-up (`remove_stale_temps`, after a run
killed outright) removes only names that carry it, never a user's `.notes.tmp-2024.txt`.

Only regular files are ever replaced: a final name taken by a directory, a device node, a
FIFO, a socket or a symbolic link (dangling or not), or a directory under /proc, /sys or
/dev, is refused with an OutputError before anything is written (`check_target`).
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import os
import re
import secrets
import stat
from collections.abc import Iterator
from pathlib import Path

from mjcf.errors import OutputError

__all__ = [
    "OutputError",
    "RunOutputError",
    "atomic_path",
    "check_output_dir",
    "check_target",
    "commit",
    "free_space_hint",
    "remove_stale_temps",
    "reserve_temp",
    "stage_bytes",
    "temp_name_glob",
    "write_bytes",
    "write_text",
]


class RunOutputError(OutputError):
    """An output that could not be written once a run had started writing its folder (a
    full disk, a file system gone read-only, an immutable file): exit 3, the folder left
    consistent (see sim_validate.runtime.folder)."""


# Trees of kernel interfaces and device nodes: a file written there is not an output.
_SPECIAL_TREES = ("/proc", "/sys", "/dev")
# Ordinary file systems mounted under those trees (POSIX shared memory is a plain tmpfs).
_ORDINARY_UNDER_SPECIAL = ("/dev/shm",)


def _under(real: str, tree: str) -> bool:
    return real == tree or real.startswith(tree + "/")


def _special_tree(directory: Path) -> str | None:
    real = os.path.realpath(directory)
    if any(_under(real, t) for t in _ORDINARY_UNDER_SPECIAL):
        return None
    return next((t for t in _SPECIAL_TREES if _under(real, t)), None)


def _read_only(directory: Path) -> bool:
    try:
        return bool(os.statvfs(directory).f_flag & os.ST_RDONLY)
    except OSError:
        return False


def os_error_hint(exc: OSError, directory: Path) -> str:
    """The cause of a failed write in words, with the fix that matches it."""
    code = exc.errno
    if code == errno.EROFS or (code in (errno.EACCES, errno.EPERM) and _read_only(directory)):
        return (
            f"'{directory}' is on a read-only file system; choose an output directory on a "
            "writable one"
        )
    if code in (errno.ENOSPC, errno.EDQUOT):
        return f"the file system of '{directory}' is full; free space or choose another one"
    if code == errno.EPERM:
        return (
            "the operation is not permitted (an immutable or append-only file? see lsattr); "
            "make it writable or choose another output directory"
        )
    if code == errno.EACCES:
        return f"permission denied; fix the permissions of '{directory}' or choose another one"
    return f"{exc.strerror or exc}; choose another output directory"


def free_space_hint(directory: Path, exc: BaseException) -> str:
    """For a writer that failed without an OSError (rerun raises RuntimeError when its
    file sink hits a full disk): the full or read-only file system if it is one, else the
    writer's own words."""
    try:
        st = os.statvfs(directory)
    except OSError:
        return str(exc)
    if st.f_flag & os.ST_RDONLY:
        return f"'{directory}' is on a read-only file system; choose a writable one"
    if st.f_bavail * st.f_frsize < 1_000_000:  # under 1 MB left: a recording does not fit
        return f"the file system of '{directory}' is full; free space or choose another one"
    return f"{type(exc).__name__}: {exc}"


def check_target(path: str | os.PathLike[str]) -> Path:
    """OutputError unless `path` may be replaced by a regular file: it does not exist or
    is a regular file (not a symlink, directory, device, FIFO or socket), and its directory
    is not under /proc, /sys or /dev. Returns the path."""
    target = Path(path)
    tree = _special_tree(target.parent)
    if tree is not None:
        raise OutputError(
            f"refusing to write '{target}': it is under {tree}, which holds kernel interfaces "
            "and devices, not files; choose an output path elsewhere"
        )
    try:
        st = os.lstat(target)
    except FileNotFoundError:
        return target
    except OSError as exc:
        raise OutputError(f"cannot write '{target}': {os_error_hint(exc, target.parent)}") from exc
    if stat.S_ISREG(st.st_mode):
        return target
    if stat.S_ISLNK(st.st_mode):
        raise OutputError(
            f"refusing to replace '{target}': it is a symbolic link (to "
            f"'{os.readlink(target)}'); outputs replace only regular files: give the real "
            "path or remove the link"
        )
    if stat.S_ISDIR(st.st_mode):
        raise OutputError(
            f"cannot write '{target}': a directory has that name; remove it or choose "
            "another output name"
        )
    what = _kind(st.st_mode)
    raise OutputError(
        f"refusing to replace '{target}': it is {what}, not a regular file; remove it or "
        "choose another output name"
    )


def _kind(mode: int) -> str:
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device node"
    if stat.S_ISFIFO(mode):
        return "a FIFO (named pipe)"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a regular file"


# The key of the marker in temporary names: not a secret, a signature that a name chosen
# by a person or another tool does not carry by chance (1 in 2**32).
_TEMP_KEY = b"sim-validate temporary file"
_TEMP_NAME = re.compile(
    r"\.(?P<stem>.*)\.tmp-sv(?P<random>[0-9a-f]{8})(?P<check>[0-9a-f]{8})(?P<suffix>.*)"
)
# Longest stem kept whole in a temporary name: NAME_MAX is 255 bytes, and the marker with a
# suffix such as ".png" takes ~30 of them.
_TEMP_STEM_BYTES = 200


def _temp_check(stem: str, random: str, suffix: str) -> str:
    data = f"{stem}\0{random}\0{suffix}".encode("utf-8", "surrogateescape")
    return hashlib.blake2b(data, key=_TEMP_KEY, digest_size=4).hexdigest()


def _temp_stem(target: Path) -> str:
    """The target's stem as kept in its temporary name (cut to fit NAME_MAX)."""
    raw = target.stem.encode("utf-8", "surrogateescape")[:_TEMP_STEM_BYTES]
    return raw.decode("utf-8", "ignore")


def temp_name(target: Path, random: str) -> str:
    """The temporary name of `target` for a random token of 8 hex digits."""
    stem = _temp_stem(target)
    return f".{stem}.tmp-sv{random}{_temp_check(stem, random, target.suffix)}{target.suffix}"


def temp_name_glob(path: str | os.PathLike[str]) -> str:
    """Glob pattern (relative to the target's directory) matching the temporary files that
    writing `path` may create; for tests and clean-up checks."""
    p = Path(path)
    return f".{_temp_stem(p)}.tmp-sv*{p.suffix}"


def check_output_dir(directory: str | os.PathLike[str]) -> Path:
    """Raise OutputError unless `directory` exists, is a directory and is writable.

    Advisory (a file system can still refuse the write; the writers below turn that into
    OutputError too), but it lets a run fail before minutes of simulation, not after.
    Returns the directory as a Path.
    """
    d = Path(directory)
    shown = str(d) or "."
    if not d.exists() and d.is_symlink():
        raise OutputError(
            f"output directory '{shown}' is a symbolic link to '{os.readlink(d)}', which does "
            "not exist; create that directory or choose another output directory"
        )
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
    tree = _special_tree(d)
    if tree is not None:
        raise OutputError(
            f"output directory '{shown}' is under {tree}, which holds kernel interfaces and "
            "devices, not files; choose another output directory"
        )
    if _read_only(d):
        raise OutputError(
            f"output directory '{shown}' is on a read-only file system; choose an output "
            "directory on a writable one"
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
    check_target(target)
    for _ in range(16):
        tmp = target.with_name(temp_name(target, secrets.token_hex(4)))
        try:
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_CLOEXEC, 0o666)
        except FileExistsError:
            continue
        except OSError as exc:
            raise OutputError(
                f"cannot create a file in output directory '{target.parent}': "
                f"{os_error_hint(exc, target.parent)}"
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
    check_target(target)  # a node may have appeared there while the file was written
    try:
        os.replace(tmp, target)
    except IsADirectoryError as exc:
        raise OutputError(
            f"cannot write '{target}': a directory has that name; remove it or choose "
            "another output name"
        ) from exc
    except OSError as exc:
        raise OutputError(f"cannot write '{target}': {os_error_hint(exc, target.parent)}") from exc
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
        try:
            yield tmp
            if not tmp.exists():
                raise OutputError(f"nothing was written for '{target}' (the writer left no file)")
            with open(tmp, "rb+") as f:
                os.fsync(f.fileno())
        except OSError as exc:  # a full disk, a quota, a file system gone read-only
            raise OutputError(
                f"cannot write '{target}': {os_error_hint(exc, target.parent)}"
            ) from exc
        _rename(tmp, target)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        raise


def reserve_temp(path: str | os.PathLike[str]) -> Path:
    """A fresh, empty temporary file beside `path` (checked as check_target), for a writer
    that fills it now and a `commit` that renames it into place later."""
    tmp, fd = _reserve_temp(Path(path))
    os.close(fd)
    return tmp


def stage_bytes(path: str | os.PathLike[str], data: bytes) -> Path:
    """`data` written and fsynced under a fresh temporary name beside `path`, for a
    `commit` later (the temporary file is removed if the write fails)."""
    tmp, fd = _reserve_temp(Path(path))
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
    except BaseException as exc:
        with contextlib.suppress(OSError):
            tmp.unlink()
        if isinstance(exc, OSError):
            raise OutputError(f"cannot write '{path}': {os_error_hint(exc, tmp.parent)}") from exc
        raise
    return tmp


def commit(tmp: Path, path: str | os.PathLike[str]) -> Path:
    """Rename the finished temporary file `tmp` to `path` (checked as check_target)."""
    _rename(tmp, Path(path))
    return Path(path)


def is_temp_name(name: str) -> bool:
    """Whether `name` is one of the temporary names this module makes (its marker checks)."""
    m = _TEMP_NAME.fullmatch(name)
    if m is None:
        return False
    return m["check"] == _temp_check(m["stem"], m["random"], m["suffix"])


def remove_stale_temps(directory: str | os.PathLike[str]) -> list[Path]:
    """Remove the temporary files a killed run left in `directory` (regular files with a
    temporary name; call it only while holding the directory's lock). Returns them."""
    removed = []
    for p in Path(directory).iterdir():
        if is_temp_name(p.name) and stat.S_ISREG(_lstat_mode(p)):
            with contextlib.suppress(FileNotFoundError):
                p.unlink()
                removed.append(p)
    return removed


def _lstat_mode(path: Path) -> int:
    try:
        return os.lstat(path).st_mode
    except OSError:
        return 0


def write_bytes(path: str | os.PathLike[str], data: bytes) -> Path:
    """Write `data` to `path` atomically; returns the path written."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def write_text(path: str | os.PathLike[str], text: str, *, encoding: str = "utf-8") -> Path:
    """Write `text` to `path` atomically (UTF-8 unless told); returns the path written."""
    return write_bytes(path, text.encode(encoding))
