"""The default blueprint of a recording: how the viewer lays out a model's scenarios.

Part of the rerun recorder (`sim_validate.report.recorder`; rerun is imported lazily here too).
Per scenario two tabs, readable at 1600x1000 and at 1280x800 with the side panels
collapsed: four views (the mechanism over the verdict panel on the left, the rates over
the log error on the right), then three (the input, its rate, the log loop residual).
Legends are hidden where the view's name says what each line is; every name carries the
unit of its axis.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from sim_validate.harness.trace import Trace

if TYPE_CHECKING:
    import rerun.blueprint as rrb

TIMELINE = "time"
# The names of the recorder's OUTPUT_PAIRS colours, in its order (the rate view's name
# says which colour is which output: a legend would cover the curves).
OUTPUT_COLOUR_NAMES = ("blue", "green", "purple", "orange")
VIEW_MARGIN = 0.08  # fraction of the mechanism's extent left around it in its view


def _part(name: str) -> str:
    import rerun as rr

    return str(rr.escape_entity_path_part(name))


def bounds(t: Trace) -> Any:
    """The mechanism view's visual bounds: every drawn point over the run, plus a margin."""
    import rerun.blueprint as rrb

    parts = [xy.reshape(-1, 2) for xy in t.points.values()]
    parts += [s.outline.reshape(-1, 2) for s in t.shapes]
    if not parts:
        return None
    xy = np.concatenate(parts) * np.array([1.0, -1.0])
    lo, hi = xy.min(axis=0), xy.max(axis=0)
    pad = VIEW_MARGIN * float(max(hi - lo)) + max((s.radius for s in t.shapes), default=0.0)
    return rrb.VisualBounds2D(
        x_range=[float(lo[0] - pad), float(hi[0] + pad)],
        y_range=[float(lo[1] - pad), float(hi[1] + pad)],
    )


def blueprint(traces: Sequence[Trace]) -> rrb.Blueprint:
    """The default blueprint of a recording of `traces` (see `sim_validate.report.recorder`)."""
    import rerun.blueprint as rrb

    tabs: list[Any] = []
    for t in traces:
        tabs += [_verdict_tab(t), _input_tab(t)]
    return rrb.Blueprint(
        rrb.Tabs(*tabs, active_tab=0),
        rrb.TimePanel(timeline=TIMELINE, state="collapsed"),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
    )


def _verdict_tab(t: Trace) -> Any:
    """The mechanism over the verdicts on the left, the rates over the log error on the right."""
    import rerun.blueprint as rrb

    s = f"/{_part(t.scenario)}"
    hidden = rrb.PlotLegend(visible=False)
    units = ", ".join(sorted({r.unit for r in t.rates})) or "-"
    coords = ", ".join(
        f"{r.coordinate} ({OUTPUT_COLOUR_NAMES[k % len(OUTPUT_COLOUR_NAMES)]})"
        for k, r in enumerate(t.rates)
    )
    mechanism = rrb.Spatial2DView(
        origin=f"{s}/mechanism",
        name=f"{t.name}: mechanism [m] (red: singular neighbourhood)",
        visual_bounds=bounds(t),
        background=(250, 250, 250),
    )
    verdicts = rrb.TextDocumentView(origin=f"{s}/verdicts", name="verdicts")
    rates = rrb.TimeSeriesView(
        origin=f"{s}/rate",
        name=f"rate [{units}] (dark: simulated over pale: J·ẋ) of {coords}",
        plot_legend=hidden,
    )
    errors = rrb.TimeSeriesView(
        origin=f"{s}/error",
        name="log10 |error| [-] (red line: tolerance; grey, red bars: settling, "
        "singular, not judged)",
        plot_legend=hidden,
    )
    return rrb.Horizontal(
        rrb.Vertical(mechanism, verdicts, row_shares=[3, 2]),
        rrb.Vertical(rates, errors),
        column_shares=[1, 1],
        name=t.scenario,
    )


def _input_tab(t: Trace) -> Any:
    """The input with its singular values, its rate, and the log loop residual."""
    import rerun.blueprint as rrb

    s = f"/{_part(t.scenario)}"
    hidden = rrb.PlotLegend(visible=False)
    return rrb.Vertical(
        rrb.TimeSeriesView(
            origin=f"{s}/input",
            contents=["$origin/x", "$origin/singular/**"],
            name=f"input {t.input_name} [{t.input_unit}] (grey: singular values)",
            plot_legend=hidden,
        ),
        rrb.TimeSeriesView(
            origin=f"{s}/input",
            contents=["$origin/xdot"],
            name=f"input rate d{t.input_name}/dt [{t.input_unit}/s]",
            plot_legend=hidden,
        ),
        rrb.TimeSeriesView(
            origin=f"{s}/residual", name="log10 loop residual [log10 m]", plot_legend=hidden
        ),
        name=f"{t.scenario}: input, closure",
    )
