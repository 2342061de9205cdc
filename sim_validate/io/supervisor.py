"""The command's process design: a small supervisor owns the signals and the clean-up, and
the work runs in a child process.

The work process keeps the default action of SIGINT and SIGTERM: a signal ends it at
once, wherever it is (inside an import, a C extension, a finaliser), with no exception to
unwind and nothing for the interpreter to swallow. Its files stay consistent by
construction (every file is written under a temporary name and renamed into place;
`sim_validate.runtime.folder` keeps the summary true at every instant), so what a killed work
process leaves is only leftovers, which the supervisor removes (`sim_validate.runtime.recovery`)
before it exits 128 + the signal number. The supervisor's own handlers only record the
signal and pass it on to the work process, so a second Ctrl-C, or one during the
clean-up, is handled like the first.

Everything dies together: the work process reads a pipe only the supervisor can write
(its "lifeline"), and kills itself when that pipe closes (the supervisor is gone,
SIGKILL included); the work process's own workers watch it the same way
(`multiprocessing.parent_process().sentinel`, see `sim_validate.runtime.outputs`).

The work process tells the supervisor, once the command line is parsed, which folder or
file it may write (`note`), so the supervisor never parses anything itself.

Light on purpose: imported before anything else of the command, so that the handlers are
in place within milliseconds of the process start.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys

from sim_validate.io import resources

TYPE_CHECKING = False  # nothing else is imported before the handlers are in place
if TYPE_CHECKING:
    from collections.abc import Callable
    from typing import Any

    Note = Callable[[dict[str, str]], None]

_HANDLED = (signal.SIGINT, signal.SIGTERM)
INTERRUPTED = "sim-validate: interrupted; outputs of finished models are intact"
_command_pid: list[int] = []  # in the work process: the supervisor's pid


def command_pid() -> int:
    """The process id a user sees for this command: the supervisor's in the work process,
    else this process's own."""
    return _command_pid[0] if _command_pid else os.getpid()


def _die_with_supervisor(lifeline: int) -> None:
    """Block until the supervisor's end of the lifeline closes, then end this process."""
    try:
        while os.read(lifeline, 1):
            pass
    except OSError:
        pass
    os.kill(os.getpid(), signal.SIGKILL)


def _end_with(sentinel: int) -> None:
    from multiprocessing.connection import wait

    wait([sentinel])
    os.kill(os.getpid(), signal.SIGKILL)


def end_with_parent() -> None:
    """In a `multiprocessing` worker: end this process as soon as its parent ends (its
    sentinel, a pipe only the parent holds open, becomes readable), SIGKILL included."""
    import multiprocessing
    import threading

    parent = multiprocessing.parent_process()
    if parent is not None:
        threading.Thread(target=_end_with, args=(parent.sentinel,), daemon=True).start()


def _exit_code(exc: SystemExit) -> int:
    if exc.code is None or isinstance(exc.code, int):
        return int(exc.code or 0)
    print(exc.code, file=sys.stderr)
    return 1


def _work_process(work: Callable[[Note], int], lifeline: int, notes: int) -> None:
    """The child's side: default signal actions, the lifeline watched, the work run; never
    returns."""
    import json
    import threading
    import traceback

    code = 1
    _command_pid.append(os.getppid())
    try:
        resources.quiet_unraisable()
        for s in _HANDLED:
            signal.signal(s, signal.SIG_DFL)
        signal.pthread_sigmask(signal.SIG_UNBLOCK, _HANDLED)
        try:
            threading.Thread(target=_die_with_supervisor, args=(lifeline,), daemon=True).start()
        except RuntimeError as exc:  # a thread limit (ulimit): nothing has been written yet
            print(f"sim-validate: error: cannot start a thread ({exc}); raise the limit "
                  "(ulimit -u, ulimit -v)", file=sys.stderr)  # fmt: skip
            code = 3
            return

        def note(info: dict[str, str]) -> None:
            os.write(notes, (json.dumps(info) + "\n").encode())

        code = work(note)
    except SystemExit as exc:
        code = _exit_code(exc)
    except BaseException as exc:
        if resources.exhausted(exc):  # a limit met before the command could say so itself
            with contextlib.suppress(Exception):
                print(f"sim-validate: error: {resources.message(exc)}", file=sys.stderr)
            code = 3
        else:  # a bug: its traceback, as an unsupervised Python would print it
            traceback.print_exc()
    finally:
        flush_streams()
        os._exit(code)


def flush_streams() -> None:
    """Flush stdout and stderr, whatever state they are in (closed: None)."""
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):  # a closed or broken stream
            stream.flush()


def _read_notes(fd: int) -> list[dict[str, Any]]:
    """What the work process noted (non-blocking: its own children may hold the pipe)."""
    import json

    os.set_blocking(fd, False)
    data = b""
    try:
        while chunk := os.read(fd, 65536):
            data += chunk
    except OSError:  # BlockingIOError: nothing more
        pass
    found = []
    for line in data.decode(errors="replace").splitlines():
        try:
            found.append(json.loads(line))
        except ValueError:
            continue
    return [n for n in found if isinstance(n, dict)]


def supervise(
    work: Callable[[Note], int],
    *,
    recover: Callable[[list[dict[str, Any]]], None],
    prepare: Callable[[], None] = lambda: None,
) -> int:
    """Run `work(note)` in a child process and return its exit code; if the child dies by a
    signal, call `recover(notes)` and return 128 + the signal number (printing the
    interruption). `prepare()` runs here while the child works (importing what `recover`
    needs, so that the clean-up takes milliseconds)."""
    received: list[int] = []
    child: list[int] = []

    def handler(signum: int, frame: object) -> None:
        received.append(signum)
        for pid in child:
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, signum)

    blocked = signal.pthread_sigmask(signal.SIG_BLOCK, _HANDLED)
    for s in _HANDLED:
        signal.signal(s, handler)
    life_r, life_w = os.pipe()
    notes_r, notes_w = os.pipe()
    flush_streams()
    try:
        pid = os.fork()
    except OSError as exc:  # a process limit (ulimit -u) or no memory: nothing written yet
        print(f"sim-validate: error: cannot start the work process ({exc.strerror}); raise "
              "the limit (ulimit -u, ulimit -v)", file=sys.stderr)  # fmt: skip
        return 3
    if pid == 0:
        os.close(life_w)
        os.close(notes_r)
        _work_process(work, life_r, notes_w)
    os.close(life_r)
    os.close(notes_w)
    child.append(pid)
    signal.pthread_sigmask(signal.SIG_SETMASK, blocked)
    with contextlib.suppress(Exception):  # a head start for the clean-up only
        prepare()
    return _wait(pid, received, notes_r, recover)


def _wait(
    pid: int,
    received: list[int],
    notes: int,
    recover: Callable[[list[dict[str, Any]]], None],
) -> int:
    _, status = os.waitpid(pid, 0)  # retried by Python when a handler interrupts it
    if os.WIFEXITED(status):
        return os.WEXITSTATUS(status)
    signum = os.WTERMSIG(status)
    with contextlib.suppress(Exception):  # best effort: the next run's clean-up is the same
        recover(_read_notes(notes))
    if sys.stderr.isatty():  # the line of a progress bar the work process was drawing
        sys.stderr.write("\r\x1b[K")
    if received or signum in _HANDLED:
        print(INTERRUPTED, file=sys.stderr)
        return 128 + (received[0] if received else signum)
    print(f"sim-validate: error: the run was killed by signal {signum}", file=sys.stderr)
    return 128 + signum
