"""Whether an error means the process ran out of memory or threads (a `ulimit -v` or
`ulimit -u` reached), however the library that hit the limit put it, and the one line
that says so.

Measured under `ulimit -v` 250-500 MB: MemoryError; `OSError: [Errno 12] Cannot allocate
memory`; "can't start new thread"; MuJoCo's `FatalError: Could not allocate memory`; an
import of MuJoCo's plugins or rerun's bindings failing with "failed to map segment from
shared object" (an OSError or ImportError); rerun's threads failing to spawn. Light on
purpose: the supervisor imports it.
"""

from __future__ import annotations

import errno

# How a failed allocation, mapping or thread start reads (Python's, MuJoCo's, the loader's).
_PHRASES = (
    "can't start new thread",
    "could not allocate memory",
    "cannot allocate memory",
    "out of memory",
    "failed to map segment",
    # rerun's Rust threads: "Failed to spawn background thread ...: Resource temporarily
    # unavailable (os error 11)", seen under ulimit -v 650 MB
    "failed to spawn",
    "resource temporarily unavailable (os error 11)",
)
HINT = "raise the limit (ulimit -v, ulimit -u) or ask for less (--duration, fewer models)"


def exhausted(exc: BaseException | None) -> bool:
    """Whether `exc`, or an error it was raised from, is a memory or thread limit reached."""
    seen = 0
    while exc is not None and seen < 20:  # a chain of causes, bounded
        if isinstance(exc, MemoryError):
            return True
        if isinstance(exc, OSError) and exc.errno == errno.ENOMEM:
            return True
        text = str(exc).lower()
        if any(p in text for p in _PHRASES):
            return True
        exc, seen = exc.__cause__ or exc.__context__, seen + 1
    return False


def message(exc: BaseException) -> str:
    """The one line of an error that is a limit reached."""
    text = " ".join(str(exc).split())[:300]
    what = f"{type(exc).__name__}: {text}" if text else type(exc).__name__
    return f"out of memory or threads ({what}); {HINT}"


def quiet_unraisable() -> None:
    """In this process (and those it forks), a MemoryError that escapes a helper thread or
    a finaliser is not printed as "Exception ignored ...": the main path meets the same
    limit and says so in one line; anything else is printed as before."""
    import sys
    import threading

    default, default_thread = sys.unraisablehook, threading.excepthook

    def hook(unraisable: sys.UnraisableHookArgs) -> None:
        if not (exhausted(unraisable.exc_value) or _half_built_stream(unraisable)):
            default(unraisable)

    def thread_hook(args: threading.ExceptHookArgs) -> None:
        if not exhausted(args.exc_value):
            default_thread(args)

    sys.unraisablehook, threading.excepthook = hook, thread_hook


def _half_built_stream(unraisable: object) -> bool:
    """rerun's RecordingStream whose constructor failed (a thread it could not start, under a
    memory limit) raises AttributeError ('inner') again in its finaliser; the constructor's
    own error is what the run reports, in one line."""
    where = getattr(getattr(unraisable, "object", None), "__qualname__", "")
    return where == "RecordingStream.__del__" and isinstance(
        getattr(unraisable, "exc_value", None), AttributeError
    )
