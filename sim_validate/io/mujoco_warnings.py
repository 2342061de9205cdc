"""MuJoCo's warnings, routed into the suite's own messages.

Left to itself MuJoCo prints `WARNING: ...` on stdout/stderr before the suite's own line
and appends it to `MUJOCO_LOG.TXT` in the current directory (measured: an `<include>` of
a directory wrote both). With a user warning handler installed (`mujoco.
set_mju_user_warning`) it does neither: the text comes here, and the CLI adds it to its
own one-line error, or prints it as one `sim-validate: MuJoCo warned: ...` line.
"""

from __future__ import annotations

import threading

# Longest warning text kept [characters]; MuJoCo's own are < 200, a file name in one
# can be anything.
MAX_WARNING = 300
# Distinct warnings kept per command: the first ones say what went wrong.
MAX_KEPT = 5

_lock = threading.Lock()
_kept: list[str] = []


def _record(message: str) -> None:
    text = " ".join(str(message).split())
    if len(text) > MAX_WARNING:
        text = text[: MAX_WARNING - 3] + "..."
    with _lock:
        if text not in _kept and len(_kept) < MAX_KEPT:
            _kept.append(text)


def capture() -> None:
    """Send this process's MuJoCo warnings here from now on (forked workers inherit it)."""
    import mujoco

    mujoco.set_mju_user_warning(_record)


def take() -> list[str]:
    """The warnings recorded since the last call, oldest first."""
    with _lock:
        out = list(_kept)
        _kept.clear()
    return out


def suffix(warnings: list[str]) -> str:
    """`warnings` as the tail of a one-line message ('' when there are none)."""
    return f" (MuJoCo warned: {'; '.join(warnings)})" if warnings else ""
