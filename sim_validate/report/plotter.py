"""The PNG plotter: one image per model for CI systems that show images, read at a glance.

The one place in the project that imports matplotlib, lazily (inside `write_plot`: a run
that writes no plot does not pay its ~0.4 s import). Rendered with the Agg canvas through
matplotlib's object-oriented API (`Figure` + `FigureCanvasAgg`), never `pyplot`: no
display, no global backend switch, no figure registry to leak.

Layout (>= 1400 px wide at DPI 100): a header with the headline, PASS (green) or FAIL
(red), and one line per verdict (error against tolerance, cause, coverage; the first
finding of a failed one); then one column per scenario ("stroke", "dead-centre") of three
plots over time [s]: each output's simulated rate (thin, dark) over its predicted J·ẋ
(wide, pale) [unit]; |error| = |sim - pred| / max|sim| on a log axis with the tolerance as
a red dashed line, the settling window shaded grey and singular neighbourhoods shaded red
(neither judged); the input x [its unit]. Legends sit above their plots, off the data.

Cost: matplotlib spends ~25 ms building and ~25 ms drawing each Axes (tick objects,
mostly), against ~1 ms for the lines themselves. Hence three Axes per scenario whatever the
number of outputs, and a figure per number of scenarios built once per thread and reused:
later models only swap the line data, texts and shading.
"""

from __future__ import annotations

import textwrap
import threading
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from mjcf.io.atomic import atomic_path
from sim_validate.harness.trace import BoolArray, Trace, true_runs
from sim_validate.report import verdict_view

if TYPE_CHECKING:
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D
    from matplotlib.text import Text

__all__ = ["write_plot"]

DPI = 100
COLUMN_WIDTH = 8.0  # [in] per scenario; at least MIN_WIDTH in all
MIN_WIDTH = 14.0  # [in]: 1400 px at DPI
# The header grows with its lines: the headline, then one line per verdict and every
# finding of a failed one, wrapped to the figure's width (a fix is never cut off).
HEADLINE = 0.6  # [in] from the figure's top to the first verdict line
HEADER_LINE = 0.19  # [in] per line of monospace text at FONT
HEADER_GAP = 0.55  # [in] from the last header line to the top of the first plots
MAX_HEADER_LINES = 40  # past this, one line says how many more the summary holds
CHAR_WIDTH = 0.6  # of FONT: a monospace character's advance [em]
LEFT = 0.9  # [in] left margin: the header's and the plots' left edge
ROW_HEIGHT = 2.2  # [in] per plot row
ROWS = 3
FONT = 10  # [pt] ticks, labels, legends
# One (simulated, predicted) colour pair per output; red is kept for failure/singular.
OUTPUT_COLOURS = (  # the recorder's hues: dark simulated over pale predicted
    ("#143c96", "#a0bef0"),
    ("#1e6e1e", "#a0e1a0"),
    ("#6e3296", "#d7b4eb"),
    ("#965014", "#f5c38c"),
    ("#17becf", "#9edae5"),
    ("#7f7f7f", "#c7c7c7"),
)
MAX_OUTPUTS = len(OUTPUT_COLOURS)
PASS_GREEN = "#1a7f37"
FAIL_RED = "#cf222e"
EXCLUDED = "#d62728"
SETTLING = "#808080"
INPUT = "#2ca02c"
LEGEND_COLUMNS = 4
LEGEND_ROW_PT = 16  # [pt] height of a legend row at FONT - 1
# Verdict figures in these detail fields are times to mark on their scenario's plots:
# when a run diverged; the dead-centre verdict's crossing of pi and reversal of s_dot.
TIME_MARKS = {
    "diverged_at_time": "diverged",
    "crossing_time": "crank at the dead centre",
    "reversal_time": "s_dot = 0, s peaks",
}
MARK = "#444444"
# A simulated rate this many times the predicted one's peak is off scale: the axis keeps
# the predicted range (a diverged run's 1e5 m/s would flatten everything else).
OFF_SCALE = 20.0

_cache = threading.local()  # n_cols -> _Canvas, per thread: figures are not shared


def _runs(mask: BoolArray) -> list[tuple[int, int]]:
    """Start and end indices (inclusive) of the runs of True in `mask`."""
    return [(a, b - 1) for a, b in true_runs(mask)]


def _header(
    report: Mapping[str, Any] | None, traces: Sequence[Trace], chars: int
) -> list[tuple[str, str]]:
    """(text, colour) per header line after the headline, wrapped at `chars`."""
    scenarios = [t.scenario for t in traces]
    lines: list[tuple[str, str]] = []

    def add(text: str, colour: str, indent: int) -> None:
        wrapped = textwrap.wrap(text, chars, subsequent_indent=" " * indent) or [""]
        lines.extend((w, colour) for w in wrapped)

    for scenario, verdicts in verdict_view.per_scenario(report, scenarios).items():
        for v in verdicts:
            extra = f"   cause: {v.cause}" if v.cause else ""
            if v.coverage:
                extra += f"   coverage: {v.coverage_text()}"
            colour = PASS_GREEN if v.passed else FAIL_RED
            add(f"{v.word}  {v.name:<12} [{scenario}]  {v.figures()}{extra}", colour, 6)
            if not v.passed:
                for finding in v.findings:
                    add(f"      - {finding}", "#333333", 8)
    if report is None:
        lines.append(("no verdicts were given to the plotter", "#333333"))
    if len(lines) > MAX_HEADER_LINES:
        more = len(lines) - MAX_HEADER_LINES + 1
        lines = lines[: MAX_HEADER_LINES - 1]
        lines.append((f"... {more} more lines: the summary and the recording hold them", "#333333"))
    return lines


class _Canvas:
    """A figure of ROWS x n_cols axes with MAX_OUTPUTS line slots each, ready for new data."""

    def __init__(self, n_cols: int) -> None:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
        from matplotlib.patches import Patch

        self.width = max(MIN_WIDTH, COLUMN_WIDTH * n_cols)
        self.fig: Figure = Figure(figsize=(self.width, self._height(0)), dpi=DPI)
        FigureCanvasAgg(self.fig)
        self.axes: Any = self.fig.subplots(ROWS, n_cols, squeeze=False)
        self.title: Text = self.fig.text(0, 0, "", fontsize=20, weight="bold", va="top")
        self.header: list[Text] = []
        # Header characters per line: the figure's width less the margins, in monospace
        # advances at FONT (72 points per inch).
        self.chars = int((self.width - LEFT - 0.25) * 72 / (CHAR_WIDTH * FONT))
        self.lines: dict[tuple[int, int], list[Line2D]] = {}
        self.tolerance: list[Line2D] = []
        self.settling_err: list[Line2D] = []
        self.spans: list[Any] = []
        self.keys = {
            "settling (not judged)": Patch(color=SETTLING, alpha=0.3, lw=0),
            "singular (not judged)": Patch(color=EXCLUDED, alpha=0.15, lw=0),
        }
        for (row, col), ax in np.ndenumerate(self.axes):
            self.lines[row, col] = self._make_slots(row, ax)
        for ax in self.axes[ROWS - 1]:
            ax.set_xlabel("time [s]", fontsize=FONT)

    @staticmethod
    def _height(header_lines: int) -> float:
        return HEADLINE + HEADER_LINE * header_lines + HEADER_GAP + ROWS * ROW_HEIGHT + 0.6

    def _layout(self, lines: list[tuple[str, str]]) -> None:
        """The figure sized for its header, the header's lines placed, the plots below.
        Fixed margins instead of tight_layout / constrained layout: those measure every
        text box, which costs more than the drawing itself."""
        width, height = self.width, self._height(len(lines))
        self.fig.set_size_inches(width, height)
        header = HEADLINE + HEADER_LINE * len(lines)
        self.fig.subplots_adjust(
            left=LEFT / width,
            right=1 - 0.25 / width,
            top=1 - (header + HEADER_GAP) / height,
            bottom=0.55 / height,
            hspace=0.55,
            wspace=0.18,
        )
        self.title.set_position((LEFT / width, 1 - 0.15 / height))
        while len(self.header) < len(lines):
            self.header.append(self.fig.text(0, 0, "", fontsize=FONT, family="monospace", va="top"))
        for i, text in enumerate(self.header):
            content, colour = lines[i] if i < len(lines) else ("", "k")
            text.set_position((LEFT / width, 1 - (HEADLINE + i * HEADER_LINE) / height))
            text.set_text(content)
            text.set_color(colour)

    def _make_slots(self, row: int, ax: Any) -> list[Line2D]:
        """The empty lines of one plot: rates (row 0), errors (1) or the input (2)."""
        from matplotlib.ticker import LogLocator, MaxNLocator, NullLocator

        slots = []
        if row == 0:
            for sim, pred in OUTPUT_COLOURS:
                slots.append(ax.plot([], [], color=pred, lw=5.0, alpha=0.8)[0])
                slots.append(ax.plot([], [], color=sim, lw=1.2)[0])
        elif row == 1:
            ax.set_yscale("log")
            ax.yaxis.set_major_locator(LogLocator(numticks=6))
            for sim, _pred in OUTPUT_COLOURS:
                slots.append(ax.plot([], [], color=sim, lw=1.0)[0])
            self.tolerance.append(ax.axhline(1.0, color=FAIL_RED, lw=1.5, ls="--"))
            # The start-up samples of every output, grey: drawn, not judged.
            self.settling_err.append(ax.plot([], [], color=SETTLING, lw=1.0)[0])
        else:
            slots.append(ax.plot([], [], color=INPUT, lw=1.5)[0])
        # Few ticks: each tick costs three Line2D and a Text, the bulk of the drawing.
        ax.xaxis.set_major_locator(MaxNLocator(nbins=8) if row == ROWS - 1 else NullLocator())
        if row != 1:
            ax.yaxis.set_major_locator(MaxNLocator(nbins=5))
        ax.tick_params(labelsize=FONT)
        ax.grid(True, lw=0.4, alpha=0.5)
        return slots

    def draw(self, traces: Sequence[Trace], report: Mapping[str, Any] | None) -> Figure:
        for span in self.spans:
            span.remove()
        self.spans = []
        name = traces[0].name
        passed = bool(report and report.get("passed"))
        self.title.set_text(verdict_view.headline(report, name))
        self.title.set_color(PASS_GREEN if passed else FAIL_RED if report else "#333333")
        self._layout(_header(report, traces, self.chars))
        per = verdict_view.per_scenario(report, [t.scenario for t in traces])
        for col, t in enumerate(traces):
            tolerance = verdict_view.rate_tolerance(t.scenario, per[t.scenario])
            self._set_rates(col, t)
            self._set_tolerance(col, tolerance)
            self.lines[2, col][0].set_data(t.time, t.x)
            self.lines[2, col][0].set_label(f"input {t.input_name}")
            self._set_labels(col, t)
            settle = _runs(t.settling) if t.settling is not None else []
            self._shade_and_scale(col, t, settle, tolerance)
            self._mark(col, per[t.scenario])
            self._keep_on_scale(col, t)
            self._legends(col, has_settling=bool(settle), has_singular=bool(t.excluded.any()))
        return self.fig

    def _set_rates(self, col: int, t: Trace) -> None:
        """Each output's predicted and simulated rate and its |error|; unused slots emptied."""
        rates, errors = self.lines[0, col], self.lines[1, col]
        settling = t.settling if t.settling is not None else np.zeros(len(t.time), bool)
        for k in range(MAX_OUTPUTS):
            r = t.rates[k] if k < len(t.rates) else None
            pred, sim, err = rates[2 * k], rates[2 * k + 1], errors[k]
            if r is None:
                for line in (pred, sim, err):
                    line.set_data([], [])
                    line.set_label("_")
                continue
            pred.set_data(t.time, r.predicted)
            pred.set_label(f"{r.coordinate} predicted J·ẋ")
            sim.set_data(t.time, r.simulated)
            sim.set_label(f"{r.coordinate} simulated")
            shown = np.where(t.excluded | (r.error == 0), np.nan, np.abs(r.error))
            err.set_data(t.time, np.where(settling, np.nan, shown))
            err.set_label(f"{r.coordinate} |error|")
        # One grey line for the settling samples of all outputs, NaN-separated.
        if t.settling is not None and t.settling.any() and t.rates:
            gap = np.array([np.nan])
            xs = [np.concatenate([t.time[t.settling], gap]) for _ in t.rates]
            ys = [np.concatenate([np.abs(r.error[t.settling]), gap]) for r in t.rates]
            self.settling_err[col].set_data(np.concatenate(xs), np.concatenate(ys))
        else:
            self.settling_err[col].set_data([], [])

    def _set_tolerance(self, col: int, tolerance: float | None) -> None:
        tol = self.tolerance[col]
        if tolerance is not None:
            tol.set_ydata([tolerance, tolerance])
            tol.set_label(f"tolerance {tolerance:g}")
            tol.set_visible(True)
        else:
            tol.set_visible(False)
            tol.set_label("_")

    def _set_labels(self, col: int, t: Trace) -> None:
        units = ", ".join(sorted({r.unit for r in t.rates}))
        ax_rate, ax_err, ax_x = self.axes[:, col]
        ax_rate.set_ylabel(f"rate [{units}]", fontsize=FONT)
        ax_err.set_ylabel("|error| [-]", fontsize=FONT)
        ax_x.set_ylabel(f"{t.input_name} [{t.input_unit}]", fontsize=FONT)
        # Above the legend's rows (LEGEND_COLUMNS entries a row, two per output).
        rows = -(-2 * len(t.rates) // LEGEND_COLUMNS)
        pad = 6 + LEGEND_ROW_PT * max(rows, 1)
        ax_rate.set_title(f"{t.scenario}", fontsize=FONT + 2, loc="left", pad=pad, weight="bold")

    def _shade_and_scale(
        self, col: int, t: Trace, settle: list[tuple[int, int]], tolerance: float | None
    ) -> None:
        """Singular and settling spans on every plot, then each plot's axes fitted."""
        t0, t1 = (float(t.time[0]), float(t.time[-1])) if t.time.size else (0.0, 1.0)
        for ax in self.axes[:, col]:
            for a, b in _runs(t.excluded):
                self.spans.append(
                    ax.axvspan(t.time[a], t.time[b], color=EXCLUDED, alpha=0.15, lw=0)
                )
            for a, b in settle:
                self.spans.append(ax.axvspan(t.time[a], t.time[b], color=SETTLING, alpha=0.3, lw=0))
            ax.relim()
            # set_ylim (below, on a figure reused from an earlier model) turns autoscaling
            # off: turn it back on, or a failing model's errors run off the top.
            ax.set_autoscaley_on(True)
            ax.autoscale_view(scalex=False)
            ax.set_xlim(t0, t1 if t1 > t0 else t0 + 1.0)
        if tolerance is not None:
            ax_err = self.axes[1, col]
            lo, hi = ax_err.get_ylim()
            ax_err.set_ylim(min(lo, tolerance / 10), max(hi, tolerance * 10))

    def _mark(self, col: int, lines: Sequence[verdict_view.VerdictLine]) -> None:
        """The moments this scenario's verdicts name (TIME_MARKS), as vertical lines on
        every plot of its column, named in the input plot's legend (the one with room)."""
        for v in lines:
            for i, (key, label) in enumerate(TIME_MARKS.items()):
                t = v.details.get(key)
                if not isinstance(t, int | float) or not np.isfinite(t):
                    continue
                for row, ax in enumerate(self.axes[:, col]):
                    lo, hi = ax.get_xlim()  # a diverged run ends before its marks
                    ax.set_xlim(min(lo, t), max(hi, t + 0.02 * (hi - lo)))
                    self.spans.append(
                        ax.axvline(
                            t,
                            color=FAIL_RED if key == "diverged_at_time" else MARK,
                            lw=1.0,
                            ls=(":", "--")[i % 2],
                            label=f"{label} (t = {t:.4g} s)" if row == ROWS - 1 else "_",
                        )
                    )

    def _keep_on_scale(self, col: int, t: Trace) -> None:
        """A rate axis keeps the predicted range when the simulated rate leaves it by
        OFF_SCALE (a diverged run), and says how far off the simulated rate went."""
        if not t.rates:
            return
        ax = self.axes[0, col]
        predicted = np.concatenate([r.predicted for r in t.rates])
        simulated = np.concatenate([r.simulated for r in t.rates])
        scale = float(np.nanmax(np.abs(predicted), initial=0.0))
        finite = simulated[np.isfinite(simulated)]
        peak = float(np.max(np.abs(finite), initial=0.0))
        if scale > 0 and (peak > OFF_SCALE * scale or finite.size < simulated.size):
            ax.set_ylim(-1.5 * scale, 1.5 * scale)
            self.spans.append(
                ax.text(
                    0.99,
                    0.95,
                    f"simulated off scale: peak |rate| {peak:.3g}"
                    + (", non-finite values" if finite.size < simulated.size else ""),
                    transform=ax.transAxes,
                    ha="right",
                    va="top",
                    fontsize=FONT,
                    color=FAIL_RED,
                )
            )

    def _legends(self, col: int, *, has_settling: bool, has_singular: bool) -> None:
        """Legends above each plot (off the data); span labels only where spans exist."""
        shaded = [("settling (not judged)", has_settling), ("singular (not judged)", has_singular)]
        for row, ax in enumerate(self.axes[:, col]):
            h, labels = ax.get_legend_handles_labels()
            if row == 1:
                for key, present in shaded:
                    if present:
                        h.append(self.keys[key])
                        labels.append(key)
            ax.legend(
                h,
                labels,
                fontsize=FONT - 1,
                loc="lower left",
                bbox_to_anchor=(0.0, 1.0),
                ncol=min(len(labels), LEGEND_COLUMNS),
                frameon=False,
                borderaxespad=0.1,
                handlelength=1.5,
                columnspacing=1.2,
            )


def warm_up() -> None:
    """Import matplotlib and build the one-scenario figure ahead of the first plot (a
    worker that will plot calls this while the models still simulate)."""
    _cache.__dict__.setdefault("canvases", {}).setdefault(1, _Canvas(1))


def write_plot(
    path: str | Path, traces: Sequence[Trace], *, report: Mapping[str, Any] | None = None
) -> Path:
    """Write the traces of ONE model (one column per scenario) to the PNG `path`,
    atomically; returns the path. `report`: the model's report as JSON
    (`ModelReport.to_json()`), shown in the header and setting the tolerance lines.
    Raises OutputError if its directory cannot be written."""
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
    fig = canvases[len(traces)].draw(traces, report)
    with atomic_path(path) as tmp:
        # zlib level 1: ~3x faster to encode than the default 6, files ~1.5x larger.
        fig.savefig(tmp, format="png", dpi=DPI, pil_kwargs={"compress_level": 1})
    return Path(path)
