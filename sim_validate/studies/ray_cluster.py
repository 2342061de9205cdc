"""Sweeps on Ray: chunks of designs as Ray tasks, on a local cluster or an existing one.

The optional extra (`pip install -e '.[ray]'`); nothing else of the suite imports ray.
`connected(address)` is the cluster's lifetime: with no address it starts a local cluster
of this machine's CPUs whose every file lives in a fresh temporary directory (logs,
sockets, spilled objects, its authentication token kept in this process's environment,
never `~/.ray`), and on every way out (the sweep's end, an error, SIGINT / SIGTERM) shuts it
down and removes that directory; with an address it connects to that cluster and only
disconnects. `map_chunks` feeds a pure function's results back as chunks finish.

Signals. `ray.init` installs its own SIGTERM handler and a blocking `ray.wait` does not
return to Python to run one, so while the cluster is up this process's SIGINT and SIGTERM
only record the signal (during `ray.init` they also abort it); the waiting loop polls for
it (every POLL_SECONDS), the cluster is shut down, and the signal is then raised again
under the handler it had before (the command's work process: the default action, so it
ends by that signal as a pool sweep does, and the supervisor reports it). A local
cluster's processes are started with the kernel's parent-death signal (Ray's own fate
sharing), so a SIGKILL of this process leaves none of them running; its directory, if
left behind, is removed by the next Ray sweep.
"""

from __future__ import annotations

import contextlib
import os
import re
import secrets
import shutil
import signal
import tempfile
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

from sim_validate.errors import SweepError

T = TypeVar("T")

INSTALL_HINT = "pip install -e '.[ray]'"
# How often the waiting loop looks for a recorded signal [s]: a Ctrl-C is honoured within
# this, plus the cluster's shutdown (1.2-1.7 s measured here for a local cluster).
POLL_SECONDS = 0.2
# A local cluster's directory: under the temporary directory, named after the process that
# owns it so that a later sweep can tell a dead owner's leftovers from a running sweep's.
# Short: Ray's sockets live 61 bytes below it (session_<date>_<pid>/sockets/plasma_store)
# and a Unix socket's path may not pass 107 bytes.
PREFIX = "sv-ray-"
_OWNED = re.compile(re.escape(PREFIX) + r"(\d+)-")
# The environment a local cluster is started with (each set only when the user has not):
# no usage statistics (the machines have no network; nothing is sent or written); no wait
# on SIGTERM for a node drain (it would hold the stop of a sweep for seconds); workers at
# the pool's priority (Ray starts them at nice 15, seen in `ps` here: on a shared machine
# they would yield to every other process where the pool's workers do not).
LOCAL_ENV = {
    "RAY_USAGE_STATS_ENABLED": "0",
    "RAY_GRACEFUL_SHUTDOWN_DRAIN_TIMEOUT_S": "0",
    "RAY_worker_niceness": "0",
}


# A local cluster's own processes beside its workers [bytes], counted as the memory budget
# counts (sim_validate.runtime.budget: the sum of each process's peak resident memory):
# gcs_server 46, raylet 29, the autoscaler monitor 82, the dashboard head 82, the log
# monitor 80, the dashboard and runtime-env agents 79 and 82 MB, measured with ray 2.60.1;
# 479 MB in all (311 MB proportional set size), rounded up. Its workers count as the pool's.
SERVICES_BYTES = 500_000_000


def check_services_memory(estimate: int, cap: int) -> None:
    """UsageError when a sweep's estimated memory `estimate` [bytes] and a local cluster's
    own processes pass the memory cap."""
    from sim_validate.errors import UsageError
    from sim_validate.runtime.budget import CAP_VARIABLE

    if estimate + SERVICES_BYTES > cap:
        raise UsageError(
            f"a local Ray cluster's own processes (~{SERVICES_BYTES / 1e6:,.0f} MB) and the "
            f"sweep's estimated {estimate / 1e6:,.0f} MB pass the memory cap of "
            f"{cap / 1e6:,.0f} MB; raise it with {CAP_VARIABLE}=MB, ask for less (--duration), "
            "or run on a cluster (--address)"
        )


class WorkerDied(SweepError):
    """A worker (a pool process or a Ray worker or node) died while judging designs."""


def import_ray() -> Any:
    """The ray module, or SweepError naming the extra to install."""
    try:
        import ray
    except ImportError as exc:
        raise SweepError(
            f"--executor ray needs Ray, which is not installed ({exc}); install the extra: "
            f"{INSTALL_HINT}"
        ) from None
    return ray


class _Signals:
    """SIGINT and SIGTERM recorded instead of acted on, until `restore`; a signal the
    process ignores (nohup) stays ignored. Off the main thread (where Python allows no
    handler) nothing is changed."""

    HANDLED = (signal.SIGINT, signal.SIGTERM)

    def __init__(self) -> None:
        import threading

        self.received: list[int] = []
        self.raising = False  # while the cluster starts: a signal also aborts ray.init
        main = threading.current_thread() is threading.main_thread()
        self.before = {s: signal.getsignal(s) for s in self.HANDLED} if main else {}
        self.install()

    def _record(self, signum: int, frame: object) -> None:
        self.received.append(signum)
        if self.raising:
            raise KeyboardInterrupt

    def install(self) -> None:
        for s, h in self.before.items():
            if h is not signal.SIG_IGN:
                signal.signal(s, self._record)

    def restore(self) -> None:
        """The handlers as they were; the first recorded signal raised again under them."""
        for s, h in self.before.items():
            signal.signal(s, h if h is not None else signal.SIG_DFL)
        if self.received:
            signal.raise_signal(self.received[0])


def remove_stale_directories(root: Path | None = None) -> None:
    """Remove the directories of local clusters whose owning process is gone (a sweep
    killed by SIGKILL leaves its directory behind)."""
    root = Path(root or tempfile.gettempdir())
    with contextlib.suppress(OSError):
        for path in root.iterdir():
            m = _OWNED.match(path.name)
            if m and path.is_dir() and not _alive(int(m.group(1))):
                shutil.rmtree(path, ignore_errors=True)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


@contextlib.contextmanager
def _environment(values: dict[str, str]) -> Iterator[None]:
    """`values` set in os.environ for the block (those the user set are kept), then the
    environment put back as it was (ray.init adds RAY_AUTH_MODE too): the cluster's
    processes inherit them, the caller's process is left as it was."""
    names = (*values, "RAY_AUTH_MODE")
    before = {k: os.environ.get(k) for k in names}
    os.environ.update({k: v for k, v in values.items() if k not in os.environ})
    try:
        yield
    finally:
        for k, v in before.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _local_environment() -> dict[str, str]:
    env = dict(LOCAL_ENV)
    if not any(k in os.environ for k in ("RAY_AUTH_MODE", "RAY_AUTH_TOKEN", "RAY_AUTH_TOKEN_PATH")):
        # Ray 2.60 turns token authentication on for a new local cluster (when
        # RAY_AUTH_MODE is unset) and would write a new token to ~/.ray/auth_token: given one
        # here, it finds it and writes nothing; the token lives in this environment only.
        env["RAY_AUTH_TOKEN"] = secrets.token_hex(32)
    return env


@dataclass
class Cluster:
    """A connected Ray cluster: its CPUs, and whether a signal asked the sweep to stop."""

    cpus: int
    signals: _Signals | None = None  # None: the caller's own connection, its own handlers

    def stopped(self) -> bool:
        return bool(self.signals and self.signals.received)


@contextlib.contextmanager
def connected(address: str | None = None) -> Iterator[Cluster]:
    """A Ray cluster for the block: the one this process is already connected to, else
    `address`'s (or RAY_ADDRESS's), else a new local one of os.cpu_count() CPUs. See the
    module docstring for its files, the signals and the shutdown; a stop by a signal ends
    the block with KeyboardInterrupt (or the process, under the default action)."""
    ray = import_ray()
    if ray.is_initialized():  # a caller's own connection (a test, a notebook): used as is
        yield Cluster(_cpus(ray))
        return
    address = address or os.environ.get("RAY_ADDRESS") or None
    signals = _Signals()
    temp: Path | None = None
    stopped = False
    try:
        with contextlib.ExitStack() as stack:
            stack.enter_context(_raylet_messages_dropped())
            options: dict[str, Any] = {"address": address}
            if address is None:
                remove_stale_directories()
                temp = Path(tempfile.mkdtemp(prefix=f"{PREFIX}{os.getpid()}-"))
                stack.enter_context(_environment(_local_environment()))
                options |= {"num_cpus": os.cpu_count() or 1, "_temp_dir": os.fspath(temp)}
            _init(ray, options, signals)
            signals.install()  # over ray's own SIGTERM handler
            try:
                yield Cluster(_cpus(ray), signals)
            finally:
                ray.shutdown()
    except KeyboardInterrupt:
        if not signals.received:
            raise  # a Ctrl-C of an in-process caller under Python's own handler
        stopped = True
    finally:
        if temp is not None:
            shutil.rmtree(temp, ignore_errors=True)
        signals.restore()  # raises the recorded signal again under its old handler
    if stopped:  # an old handler that neither raised nor ended the process
        raise KeyboardInterrupt


@contextlib.contextmanager
def _raylet_messages_dropped() -> Iterator[None]:
    """Ray's driver prints the raylet's error messages (a worker's death, with its lease and
    node ids) to stdout from a thread of its own, log_to_driver or not; stdout carries the
    sweep's summary and --json, and the sweep reports a death itself (WorkerDied, one line
    on stderr). Those messages are dropped while the cluster is connected; ray's private
    hook is the only one (ray is pinned to the minor this was checked with, 2.60)."""
    import ray._private.worker as driver

    original = getattr(driver, "print_to_stdstream", None)
    if original is None:
        yield
        return

    def print_to_stdstream(data: dict[str, Any], *args: Any, **kwargs: Any) -> None:
        if data.get("pid") != "raylet":
            original(data, *args, **kwargs)

    driver.print_to_stdstream = print_to_stdstream
    try:
        yield
    finally:
        driver.print_to_stdstream = original


def _init(ray: Any, options: dict[str, Any], signals: _Signals) -> None:
    """ray.init, its failures in words (SweepError), a signal during it as a stop."""
    address = options["address"]
    if address is not None:
        _check_reachable(address)
    signals.raising = True
    try:
        ray.init(
            **options,
            include_dashboard=False,
            log_to_driver=False,
            configure_logging=True,
            logging_level="error",
        )
    except BaseException as exc:
        # A signal inside ray.init surfaces as whatever ray's code was doing at the time
        # (its own SIGTERM handler calls sys.exit): a stop, not an error.
        if signals.received or isinstance(exc, SystemExit | KeyboardInterrupt):
            if not signals.received:
                signals.received.append(signal.SIGTERM)
            raise KeyboardInterrupt from None
        if address is None:
            if isinstance(exc, OSError) and "path length" in str(exc):
                raise SweepError(
                    f"a local Ray cluster cannot start under TMPDIR={tempfile.gettempdir()!r}: "
                    "its socket paths would pass the 107-byte limit; set TMPDIR to a shorter "
                    "directory (e.g. TMPDIR=/tmp)"
                ) from None
            raise
        raise SweepError(
            f"cannot connect to the Ray cluster at {address!r} ({type(exc).__name__}: "
            f"{str(exc).splitlines()[0] if str(exc) else ''}); start one with `ray start "
            "--head` and pass the address it prints, or leave out --address (and RAY_ADDRESS) "
            "for a local cluster"
        ) from None
    finally:
        signals.raising = False


# How long the head's port may take to answer before --address is called unreachable [s]
# (ray.init itself retries an unreachable head for minutes, deaf to signals meanwhile).
CONNECT_SECONDS = 5.0


def _check_reachable(address: str) -> None:
    """SweepError unless `address` is HOST:PORT (or ray://HOST:PORT) and its port answers."""
    import socket

    host, _, port = address.removeprefix("ray://").rpartition(":")
    if not host or not port.isdigit():
        raise SweepError(
            f"--address must be HOST:PORT of a Ray cluster's head (what `ray start --head` "
            f"prints, e.g. 10.0.0.5:6379), got {address[:80]!r}"
        )
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=CONNECT_SECONDS).close()
    except OSError as exc:
        raise SweepError(
            f"no Ray cluster answers at {address!r} ({exc.strerror or exc}); start one with "
            "`ray start --head` and pass the address it prints, or leave out --address for a "
            "local cluster"
        ) from None


def _cpus(ray: Any) -> int:
    return max(1, int(ray.cluster_resources().get("CPU", 1)))


def map_chunks(
    cluster: Cluster,
    fn: Callable[..., T],
    chunks: Iterable[Sequence[Any]],
    args: tuple[Any, ...],
    take: Callable[[T], None],
    *,
    in_flight: int,
) -> None:
    """`take(fn(chunk, *args))` for every chunk (of designs), each `fn` a Ray task on
    `cluster` (no retries: a worker's death ends the sweep with WorkerDied, as the process
    pool's does), at most `in_flight` tasks submitted at once so that memory does not grow
    with the sweep. `fn` must be a module-level function: workers import it by name."""
    ray = import_ray()
    remote = ray.remote(max_retries=0, num_cpus=1)(fn)
    shared = [ray.put(a) for a in args]
    pending: dict[Any, Sequence[Any]] = {}
    try:
        for chunk in chunks:
            pending[remote.remote(chunk, *shared)] = chunk
            while len(pending) >= in_flight:
                _take_ready(ray, cluster, pending, take)
        while pending:
            _take_ready(ray, cluster, pending, take)
    except BaseException:
        for ref in pending:
            with contextlib.suppress(Exception):
                ray.cancel(ref, force=True)
        raise


def _take_ready(
    ray: Any, cluster: Cluster, pending: dict[Any, Sequence[Any]], take: Callable[[Any], None]
) -> None:
    """Wait up to POLL_SECONDS for finished tasks and take their results; KeyboardInterrupt
    once a signal was recorded."""
    if cluster.stopped():
        raise KeyboardInterrupt
    ready, _ = ray.wait(list(pending), num_returns=1, timeout=POLL_SECONDS)
    for ref in ready:
        chunk = pending.pop(ref)
        try:
            result = ray.get(ref)
        except ray.exceptions.RayTaskError:
            raise  # the task's own exception, as its cause's type: a bug or a SweepError
        except (ray.exceptions.RayError, ConnectionError) as exc:
            raise WorkerDied(
                f"a Ray worker died while judging designs #{chunk[0].index}-"
                f"#{chunk[-1].index} ({type(exc).__name__}: {_first_line(exc)}); the designs "
                "depend on the seed only: run the sweep again"
            ) from None
        take(result)


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    # Ray's messages go on to name log files, which lived in the removed temp directory.
    return text.splitlines()[0].split(". ")[0][:200] if text else "no message"
