"""Writing a run's recordings and plots beside the simulation, on the second core.

Importing rerun and matplotlib and drawing the PNGs costs several times what validating
the bundled models does (measured: ~2.3 s of outputs against ~0.7 s of validation on this
2-core machine). `sim-validate run` therefore hands each model's traces to two worker
processes, one writing .rrd files and one writing PNGs, started before the first model
simulates so that their imports overlap with it. The files are still written atomically
by recorder / plotter; a model counts as finished once both of its files are on disk.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import signal
from collections.abc import Callable, Mapping, Sequence
from concurrent import futures
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from importlib import import_module
from pathlib import Path
from typing import Any

from sim_validate.trace import Trace


def _worker_init() -> None:
    # The run's main process owns interrupts: a Ctrl-C reaching the whole process group
    # must not kill a worker in the middle of a rename, and SIGTERM keeps its default.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def _warm_up(module: str) -> None:
    # The library import is most of the cost: pay it while the first model simulates.
    # Only an optimisation: a failure here is ignored (the writing task itself will raise
    # the real error, in the main process).
    with contextlib.suppress(Exception):
        import_module(module).warm_up()


def _write_recording(
    path: Path,
    traces: Sequence[Trace],
    singular: Mapping[str, float],
    report: Mapping[str, Any] | None = None,
) -> str:
    from sim_validate.recorder import write_recording

    return str(write_recording(path, traces, singular_inputs=singular, report=report).path)


def _write_plot(
    path: Path, traces: Sequence[Trace], report: Mapping[str, Any] | None = None
) -> str:
    from sim_validate.plotter import write_plot

    return str(write_plot(path, traces, report=report))


@dataclass(frozen=True)
class _Task:
    """One file to write: the function and its arguments, kept so that the file can still
    be written in this process if the worker dies (killed from outside, out of memory)."""

    future: Future[str]
    fn: Callable[..., str]
    args: tuple[Any, ...]

    def result(self) -> str:
        try:
            return self.future.result()
        except BrokenProcessPool:
            return self.fn(*self.args)


def _submit(pool: ProcessPoolExecutor, fn: Callable[..., str], *args: Any) -> _Task:
    try:
        future = pool.submit(fn, *args)
    except BrokenProcessPool:
        future = Future()
        future.set_exception(BrokenProcessPool("the output worker has died"))
    return _Task(future, fn, args)


@dataclass(frozen=True)
class Pending:
    """The outputs of one model, being written."""

    recording: _Task
    plot: _Task

    def done(self) -> bool:
        return self.recording.future.done() and self.plot.future.done()

    def wait(self) -> None:
        futures.wait([self.recording.future, self.plot.future])

    def result(self) -> dict[str, str]:
        """The paths written (re-raises a writer's error, e.g. an OutputError)."""
        return {"recording": self.recording.result(), "plot": self.plot.result()}


class OutputWriter:
    """Two single-process pools: recordings and plots of successive models in parallel."""

    def __init__(self) -> None:
        # fork (where the platform has it): a worker starts in milliseconds with numpy
        # already imported; the CLI creates the writer before the harness imports MuJoCo.
        methods = multiprocessing.get_all_start_methods()
        ctx = multiprocessing.get_context("fork" if "fork" in methods else "spawn")
        self._rrd = ProcessPoolExecutor(1, ctx, _worker_init)
        self._png = ProcessPoolExecutor(1, ctx, _worker_init)
        # Start both workers now (a pool forks lazily, on its first task).
        self._rrd.submit(int)
        self._png.submit(int)

    def warm_up(self) -> None:
        """Have the workers import rerun and matplotlib now. Called once the run's inputs
        are known to be good: a run that fails on bad input leaves no trace (matplotlib
        writes a cache directory when first imported)."""
        for pool, module in (
            (self._rrd, "sim_validate.recorder"),
            (self._png, "sim_validate.plotter"),
        ):
            with contextlib.suppress(BrokenProcessPool):  # the files are then written here
                pool.submit(_warm_up, module)

    def submit(
        self,
        out: Path,
        name: str,
        traces: Sequence[Trace],
        singular: Mapping[str, float],
        report: Mapping[str, Any] | None = None,  # ModelReport.to_json(), shown in both
    ) -> Pending:
        rrd, png = out / f"{name}.rrd", out / f"{name}.png"
        return Pending(
            _submit(self._rrd, _write_recording, rrd, traces, dict(singular), report),
            _submit(self._png, _write_plot, png, traces, report),
        )

    def close(self, *, cancel: bool = False) -> None:
        """Wait for the files being written; with `cancel`, drop those not yet started."""
        for pool in (self._rrd, self._png):
            pool.shutdown(wait=True, cancel_futures=cancel)
