"""Reading the suite's input files without hanging or exhausting memory.

Every file the suite reads may be hostile: a FIFO (an `open` that blocks until a writer
comes), a device (`/dev/zero`, endless), a 12 GB sparse file, JSON nested 100,000 deep
(RecursionError in `json.loads`) or holding a 10,000-digit integer (ValueError). Here a
file is opened non-blocking, must be a regular file, and is read up to a cap; JSON is
parsed only when its nesting stays under a depth cap, with NaN and Infinity refused.
Every failure is a `BoundedReadError` (a `SimValidateError`: one line, exit 2) whose
message names the file; callers wrap it into their own error class for the fix.
"""

from __future__ import annotations

import json
import os
import stat
from pathlib import Path
from typing import Any

from analytic.errors import SimValidateError

# Caps [bytes]. The largest real inputs: a summary of the four bundled models ~60 kB, the
# bundled baseline ~10 kB, Menagerie's largest MJCF files ~1 MB; 64x that is room enough.
MAX_JSON_BYTES = 64 * 1024 * 1024
MAX_MODEL_BYTES = 64 * 1024 * 1024
# Nesting of a summary or a baseline: 6 levels are used; json's recursion fails past ~1000.
MAX_JSON_DEPTH = 64


class BoundedReadError(SimValidateError):
    """An input file that is not a regular file, is larger than its cap, or is not
    JSON the suite can read."""


def file_kind(mode: int) -> str:
    if stat.S_ISDIR(mode):
        return "a directory"
    if stat.S_ISFIFO(mode):
        return "a FIFO (named pipe)"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a regular file"


def read_bytes(path: str | os.PathLike[str], *, cap: int, what: str = "file") -> bytes:
    """The bytes of the regular file `path` (symbolic links followed), at most `cap` of
    them; BoundedReadError for anything else. Never blocks on a FIFO or a device."""
    p = os.fspath(path)
    try:
        fd = os.open(p, os.O_RDONLY | os.O_NONBLOCK | os.O_CLOEXEC | os.O_NOCTTY)
    except OSError as exc:
        raise BoundedReadError(f"cannot read {what} '{p}': {exc.strerror}") from None
    try:
        _require_regular(os.fstat(fd), p, cap=cap, what=what)
        chunks, left = [], cap + 1
        while left > 0:
            chunk = os.read(fd, min(left, 1 << 20))
            if not chunk:
                break
            chunks.append(chunk)
            left -= len(chunk)
    except OSError as exc:  # EIO, EISDIR on a read
        raise BoundedReadError(f"cannot read {what} '{p}': {exc.strerror}") from None
    finally:
        os.close(fd)
    data = b"".join(chunks)
    if len(data) > cap:  # the file grew while it was read
        raise BoundedReadError(f"{what} '{p}' is over the {cap:,} bytes the suite reads")
    return data


def check_regular(path: str | os.PathLike[str], *, cap: int, what: str) -> None:
    """BoundedReadError if `path` exists and is a FIFO, socket or device, or a regular file
    over `cap` bytes (for files another library opens: MuJoCo's `<include>`s). A missing
    path or a directory is left to that library's own message."""
    try:
        st = os.stat(path)
    except OSError:
        return
    if stat.S_ISDIR(st.st_mode):
        return
    _require_regular(st, os.fspath(path), cap=cap, what=what)


def _require_regular(st: os.stat_result, p: str, *, cap: int, what: str) -> None:
    if not stat.S_ISREG(st.st_mode):
        raise BoundedReadError(f"cannot read {what} '{p}': it is {file_kind(st.st_mode)}")
    if st.st_size > cap:
        raise BoundedReadError(
            f"{what} '{p}' is {st.st_size:,} bytes, over the {cap:,} bytes the suite reads"
        )


def _depth(text: str) -> int:
    """The deepest nesting of arrays and objects in JSON `text` (strings skipped)."""
    depth = deepest = 0
    in_string = escaped = False
    for ch in text:
        if in_string:
            if escaped:
                escaped = False
            elif ch == "\\":
                escaped = True
            elif ch == '"':
                in_string = False
        elif ch == '"':
            in_string = True
        elif ch in "[{":
            depth += 1
            deepest = max(deepest, depth)
        elif ch in "]}":
            depth -= 1
    return deepest


def _no_constant(name: str) -> Any:
    raise ValueError(f"{name} is not a JSON number")


def parse_json(text: str, *, source: str, max_depth: int = MAX_JSON_DEPTH) -> Any:
    """`text` parsed as strict JSON (no NaN or Infinity, nesting at most `max_depth`,
    integers of at most Python's digit limit); BoundedReadError naming `source`."""
    if _depth(text) > max_depth:
        raise BoundedReadError(f"'{source}' nests deeper than {max_depth} levels")
    try:
        return json.loads(text, parse_constant=_no_constant)
    except (ValueError, RecursionError) as exc:  # JSONDecodeError, digit limit, NaN
        raise BoundedReadError(f"'{source}' is not JSON the suite reads ({exc})") from None


def read_json(path: str | os.PathLike[str], *, cap: int = MAX_JSON_BYTES, what: str) -> Any:
    """The JSON document in the regular file `path`, read under the caps above."""
    data = read_bytes(path, cap=cap, what=what)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise BoundedReadError(f"{what} '{Path(path)}' is not UTF-8 ({exc.reason})") from None
    return parse_json(text, source=os.fspath(path))
