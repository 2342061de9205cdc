"""The PNG plotter: one small image per model, for CI systems that show images.

The one place in the project that imports matplotlib, lazily (inside `write_plot`: a run
that writes no plot does not pay its ~0.4 s import). Rendered with the Agg canvas through
matplotlib's object-oriented API (`Figure` + `FigureCanvasAgg`), never `pyplot`: no
display, no global backend switch (a library calling `matplotlib.use` would change the
backend of the user's own session), no figure registry to leak.

Layout: one column per scenario (e.g. "stroke", "dead-centre"), two rows: every output's
simulated (thin) and predicted (wide, pale) rate [unit] over time [s], one colour per
output; then their errors (simulated - predicted) / max |simulated| [-]. Singular
neighbourhoods (excluded samples) are shaded red. Titled with the model name.

Cost: matplotlib spends ~25 ms building and ~25 ms drawing each Axes (tick objects,
mostly), against ~1 ms for the lines themselves. Hence two Axes per scenario whatever the
number of outputs, and a figure per number of scenarios built once per thread and reused:
later models only swap the line data, labels and shading.
"""

from __future__ import annotations

import threading
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from mjcf.atomic import atomic_path
from sim_validate.trace import BoolArray, Trace

if TYPE_CHECKING:
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D

__all__ = ["write_plot"]

DPI = 80
COLUMN_WIDTH = 5.0  # [in] per scenario
ROW_HEIGHT = 1.5  # [in] per subplot row
# One colour per output (matplotlib's tab10, red left out for the excluded shading).
OUTPUT_COLOURS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b", "#17becf")
MAX_OUTPUTS = len(OUTPUT_COLOURS)
EXCLUDED = "#d62728"

_cache = threading.local()  # n_cols -> _Canvas, per thread: figures are not shared


def _runs(mask: BoolArray) -> list[tuple[int, int]]:
    """Start and end indices (inclusive) of the runs of True in `mask`."""
    m = np.concatenate([[False], np.asarray(mask, dtype=bool), [False]])
    edges = np.flatnonzero(np.diff(m.astype(np.int8)))
    return [(int(a), int(b) - 1) for a, b in zip(edges[::2], edges[1::2], strict=True)]


class _Canvas:
    """A figure of 2 x n_cols axes with MAX_OUTPUTS line slots each, ready for new data."""

    def __init__(self, n_cols: int) -> None:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
        from matplotlib.ticker import MaxNLocator, NullLocator

        self.fig: Figure = Figure(figsize=(COLUMN_WIDTH * n_cols, 2 * ROW_HEIGHT + 0.9), dpi=DPI)
        FigureCanvasAgg(self.fig)
        self.axes: Any = self.fig.subplots(2, n_cols, squeeze=False)
        # Fixed margins instead of tight_layout / constrained layout: those measure every
        # text box, which costs more than the drawing itself.
        h = self.fig.get_figheight()
        self.fig.subplots_adjust(
            left=0.12, right=0.98, top=1 - 0.5 / h, bottom=0.4 / h, hspace=0.3, wspace=0.25
        )
        self.title = self.fig.suptitle("", fontsize=11)
        self.lines: dict[tuple[int, int], list[Line2D]] = {}
        self.spans: list[Any] = []
        for (row, col), ax in np.ndenumerate(self.axes):
            slots = []
            for k in range(MAX_OUTPUTS):
                colour = OUTPUT_COLOURS[k]
                if row == 0:
                    slots.append(ax.plot([], [], color=colour, lw=3.0, alpha=0.35)[0])
                slots.append(ax.plot([], [], color=colour, lw=1.0)[0])
            self.lines[row, col] = slots
            # Few ticks, x ticks on the bottom row only: each tick costs three Line2D and
            # a Text, the bulk of the drawing.
            ax.xaxis.set_major_locator(MaxNLocator(nbins=5) if row == 1 else NullLocator())
            ax.yaxis.set_major_locator(MaxNLocator(nbins=4))
            ax.tick_params(labelsize=7)
        for ax in self.axes[1]:
            ax.set_xlabel("time [s]", fontsize=8)

    def draw(self, traces: Sequence[Trace]) -> Figure:
        for span in self.spans:
            span.remove()
        self.spans = []
        self.title.set_text(traces[0].name)
        for col, t in enumerate(traces):
            runs = _runs(t.excluded)
            t0, t1 = (float(t.time[0]), float(t.time[-1])) if t.time.size else (0.0, 1.0)
            rates, errors = self.lines[0, col], self.lines[1, col]
            for k in range(MAX_OUTPUTS):
                r = t.rates[k] if k < len(t.rates) else None
                pred, sim, err = rates[2 * k], rates[2 * k + 1], errors[k]
                if r is None:
                    for line in (pred, sim, err):
                        line.set_data([], [])
                        line.set_label("_")
                    continue
                pred.set_data(t.time, r.predicted)
                pred.set_label(f"{r.coordinate} predicted J·xdot")
                sim.set_data(t.time, r.simulated)
                sim.set_label(f"{r.coordinate} simulated")
                err.set_data(t.time, r.error)
            units = sorted({r.unit for r in t.rates})
            self.axes[0, col].set_ylabel(f"rate [{', '.join(units)}]", fontsize=8)
            self.axes[1, col].set_ylabel("error [-]", fontsize=8)
            self.axes[0, col].legend(fontsize=6, loc="upper right", frameon=False)
            for ax in self.axes[:, col]:
                for a, b in runs:
                    span = ax.axvspan(t.time[a], t.time[b], color=EXCLUDED, alpha=0.15, lw=0)
                    self.spans.append(span)
                ax.relim()
                ax.autoscale_view(scalex=False)
                ax.set_xlim(t0, t1 if t1 > t0 else t0 + 1.0)
            title = t.scenario + (" (red: excluded, singular)" if runs else "")
            # A fixed y skips the title placement pass (a tight bbox of every axis).
            self.axes[0, col].set_title(title, fontsize=9, y=1.0, pad=3)
        return self.fig


def warm_up() -> None:
    """Import matplotlib and build the one-scenario figure ahead of the first plot (a
    worker that will plot calls this while the models still simulate)."""
    _cache.__dict__.setdefault("canvases", {}).setdefault(1, _Canvas(1))


def write_plot(path: str | Path, traces: Sequence[Trace]) -> Path:
    """Write the traces of ONE model (one column per scenario) to the PNG `path`,
    atomically; returns the path. Raises OutputError if its directory cannot be written."""
    if not traces:
        raise ValueError("write_plot needs at least one trace")
    names = {t.name for t in traces}
    if len(names) > 1:
        raise ValueError(f"one plot per model, got traces of {sorted(names)}")
    if not any(t.rates for t in traces):
        raise ValueError(f"{traces[0].name}: no output rates to plot")
    if max(len(t.rates) for t in traces) > MAX_OUTPUTS:
        raise ValueError(f"{traces[0].name}: at most {MAX_OUTPUTS} outputs per plot")
    canvases: dict[int, _Canvas] = _cache.__dict__.setdefault("canvases", {})
    if len(traces) not in canvases:
        canvases[len(traces)] = _Canvas(len(traces))
    fig = canvases[len(traces)].draw(traces)
    with atomic_path(path) as tmp:
        # zlib level 1: ~3x faster to encode than the default 6, files ~1.5x larger.
        fig.savefig(tmp, format="png", dpi=DPI, pil_kwargs={"compress_level": 1})
    return Path(path)
