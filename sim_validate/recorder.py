"""The rerun recorder: one .rrd per model, written in columns, opening laid out.

The one place in the project that imports rerun (lazily, inside the functions: a run that
writes no recording does not pay rerun's ~0.5 s import). Each model gets its own
`rr.RecordingStream` (never the global stream, never a viewer), saved atomically.

Entity paths, under one prefix per scenario (`/{scenario}`, e.g. `/stroke`, `/dead-centre`;
`{out}` is an output coordinate, e.g. `theta2`):

    /{scenario}/input/x               input coordinate x [input_unit]
    /{scenario}/input/xdot            simulated input rate [input_unit/s]
    /{scenario}/input/excluded        1 inside a singular neighbourhood (not judged), else 0
    /{scenario}/input/singular/{i}    constant line at a singular input value (if given and
                                      the scenario's input is the main scenario's)
    /{scenario}/rate/{out}            two series per row: simulated, predicted [unit]
    /{scenario}/error/{out}           (simulated - predicted) / max |simulated| [-]
    /{scenario}/error/{out}/excluded  the same error, points at excluded samples only
    /{scenario}/residual              largest loop-closure residual [m]
    /{scenario}/mechanism/links       one 2-D line strip per link per frame
    /{scenario}/mechanism/points      the named points per frame, labelled

All on the duration timeline "time" [s]. Singular neighbourhoods are marked three ways: the
0/1 `excluded` series beside the input, red crosses on each error curve where the sample
was not judged, and the mechanism drawn red in the frames that fall inside one.

The plane's y axis points up; rerun's 2-D views point y down, so y is negated when drawn.

Default blueprint: one tab per scenario (the first active), each a row of the mechanism
view (left, 2/5 of the width) beside a column of plots: one per output with simulated and
predicted rate together, then the errors of all outputs, the loop residual, and the input.
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from mjcf.atomic import atomic_path
from sim_validate.trace import FloatArray, Trace

if TYPE_CHECKING:
    import rerun.blueprint as rrb

__all__ = ["RecordingInfo", "write_recording"]

TIMELINE = "time"

# Colours (RGB). Predicted is drawn wide and light under a thin dark simulated line, so
# where they agree both stay visible.
SIMULATED = (31, 119, 180)
PREDICTED = (255, 160, 60)
EXCLUDED = (214, 39, 40)
RESIDUAL = (148, 103, 189)
INPUT_X = (44, 160, 44)
INPUT_XDOT = (23, 190, 207)
SINGULAR = (127, 127, 127)
PALETTE = ((31, 119, 180), (44, 160, 44), (255, 127, 14), (148, 103, 189), (140, 86, 75))
LINK_RADIUS_UI = 2.0  # [ui points]: independent of the mechanism's size in metres
POINT_RADIUS_UI = 4.0


class RecordingInfo(NamedTuple):
    """What `write_recording` wrote."""

    path: Path
    values: int  # numbers logged over time: scalar samples + 2 per drawn point
    seconds: float  # wall time spent building and sending the columns (excl. import, save)


def _part(name: str) -> str:
    import rerun as rr

    return str(rr.escape_entity_path_part(name))


def _check(traces: Sequence[Trace]) -> None:
    """Reject traces that break the contract of `Trace` (a bug upstream, not a user error)."""
    if not traces:
        raise ValueError("write_recording needs at least one trace")
    names = {t.name for t in traces}
    if len(names) > 1:
        raise ValueError(f"one recording per model, got traces of {sorted(names)}")
    scenarios = [t.scenario for t in traces]
    if len(set(scenarios)) != len(scenarios):
        raise ValueError(f"scenario names must be unique in one recording, got {scenarios}")
    for t in traces:
        n = t.time.shape[0]
        for field in ("x", "xdot", "residual", "excluded"):
            shape = getattr(t, field).shape
            if shape != (n,):
                raise ValueError(f"{t.scenario}: {field} has shape {shape}, time has ({n},)")
        for r in t.rates:
            for field in ("simulated", "predicted", "error"):
                shape = getattr(r, field).shape
                if shape != (n,):
                    raise ValueError(f"{t.scenario}: {r.coordinate}.{field} has shape {shape}")
        m = t.frame_time.shape[0]
        for link in t.links:
            if len(link) < 2:
                raise ValueError(f"{t.scenario}: link {link} needs at least two points")
            for p in link:
                if p not in t.points:
                    raise ValueError(
                        f"{t.scenario}: link point '{p}' not in points {sorted(t.points)}"
                    )
                if t.points[p].shape != (m, 2):
                    raise ValueError(f"{t.scenario}: points['{p}'] has shape {t.points[p].shape}")


def _blueprint(traces: Sequence[Trace]) -> rrb.Blueprint:
    import rerun.blueprint as rrb

    tabs = []
    for t in traces:
        s = f"/{_part(t.scenario)}"
        plots: list[Any] = [
            rrb.TimeSeriesView(
                origin=f"{s}/rate/{_part(r.coordinate)}",
                name=f"{r.coordinate}: simulated vs predicted [{r.unit}]",
            )
            for r in t.rates
        ]
        plots += [
            rrb.TimeSeriesView(origin=f"{s}/error", name="error (sim - pred) / max|sim| [-]"),
            rrb.TimeSeriesView(origin=f"{s}/residual", name="loop residual [m]"),
            rrb.TimeSeriesView(
                origin=f"{s}/input", name=f"input {t.input_name} [{t.input_unit}], rate, excluded"
            ),
        ]
        tabs.append(
            rrb.Horizontal(
                rrb.Spatial2DView(origin=f"{s}/mechanism", name=f"{t.name}: {t.scenario}"),
                rrb.Vertical(*plots),
                column_shares=[2, 3],
                name=t.scenario,
            )
        )
    return rrb.Blueprint(
        rrb.Tabs(*tabs, active_tab=0), rrb.TimePanel(timeline=TIMELINE), collapse_panels=False
    )


def _frame_excluded(t: Trace) -> np.ndarray:
    """Whether each drawing frame falls in an excluded sample (the first sample at or
    after the frame time). Shape (m,)."""
    n = t.time.shape[0]
    if n == 0:
        return np.zeros(t.frame_time.shape[0], dtype=bool)
    idx = np.clip(np.searchsorted(t.time, t.frame_time), 0, n - 1)
    return np.asarray(t.excluded[idx], dtype=bool)


def _send_scenario(
    rec: Any, t: Trace, singular_inputs: Mapping[str, float]
) -> int:  # rec: rr.RecordingStream
    import rerun as rr

    s = f"/{_part(t.scenario)}"
    n = t.time.shape[0]
    values = 0
    index = [rr.TimeColumn(TIMELINE, duration=t.time)]

    def scalars(entity: str, data: FloatArray, *, width: int = 1) -> None:
        nonlocal values
        cols = rr.Scalars.columns(scalars=np.ascontiguousarray(data, dtype=np.float64).ravel())
        if width > 1:
            cols = cols.partition(np.full(n, width))
        rec.send_columns(entity, indexes=index, columns=cols)
        values += data.size

    def style(entity: str, names: list[str], colors: list[tuple[int, int, int]], **kw: Any) -> None:
        rec.log(entity, rr.SeriesLines(names=names, colors=colors, **kw), static=True)

    # The input, its rate, and the excluded flag.
    u = t.input_unit
    style(f"{s}/input/x", [f"{t.input_name} [{u}]"], [INPUT_X])
    scalars(f"{s}/input/x", t.x)
    style(f"{s}/input/xdot", [f"d{t.input_name}/dt [{u}/s]"], [INPUT_XDOT])
    scalars(f"{s}/input/xdot", t.xdot)
    style(
        f"{s}/input/excluded",
        ["excluded (singular neighbourhood)"],
        [EXCLUDED],
        interpolation_mode="StepAfter",
    )
    scalars(f"{s}/input/excluded", t.excluded.astype(np.float64))
    if n:
        for i, (label, x_sing) in enumerate(singular_inputs.items()):
            e = f"{s}/input/singular/{i}"
            style(e, [f"{t.input_name} = {x_sing:.6g} ({label})"], [SINGULAR])
            rec.send_columns(
                e,
                indexes=[rr.TimeColumn(TIMELINE, duration=t.time[[0, -1]])],
                columns=rr.Scalars.columns(scalars=[x_sing, x_sing]),
            )
            values += 2

    # Each output: simulated and predicted in one entity, then its error.
    excl_idx = np.flatnonzero(t.excluded)
    for k, r in enumerate(t.rates):
        c = _part(r.coordinate)
        style(
            f"{s}/rate/{c}",
            [f"{r.coordinate} simulated [{r.unit}]", f"{r.coordinate} predicted J·ẋ [{r.unit}]"],
            [SIMULATED, PREDICTED],
            widths=[1.5, 4.0],
        )
        scalars(f"{s}/rate/{c}", np.column_stack([r.simulated, r.predicted]), width=2)
        style(f"{s}/error/{c}", [f"{r.coordinate} error"], [PALETTE[k % len(PALETTE)]])
        scalars(f"{s}/error/{c}", r.error)
        if excl_idx.size:
            e = f"{s}/error/{c}/excluded"
            rec.log(
                e,
                rr.SeriesPoints(
                    names=[f"{r.coordinate} excluded (not judged)"],
                    colors=[EXCLUDED],
                    markers=["cross"],
                    marker_sizes=[3.0],
                ),
                static=True,
            )
            rec.send_columns(
                e,
                indexes=[rr.TimeColumn(TIMELINE, duration=t.time[excl_idx])],
                columns=rr.Scalars.columns(scalars=r.error[excl_idx]),
            )
            values += excl_idx.size

    style(f"{s}/residual", ["loop residual [m]"], [RESIDUAL])
    scalars(f"{s}/residual", t.residual)

    # The mechanism: y negated so that the plane's up is up on screen.
    m = t.frame_time.shape[0]
    if m and t.links:
        flip = np.array([1.0, -1.0])
        drawn = {p: np.asarray(xy, dtype=np.float64) * flip for p, xy in t.points.items()}
        frames = [rr.TimeColumn(TIMELINE, duration=t.frame_time)]
        # One (m*nl, kmax, 2) array, frame-major: rerun converts a 3-D array without a
        # Python loop per strip (~50x faster than a list of arrays). Links with fewer
        # points repeat their last one, a zero-length segment that draws nothing.
        nl = len(t.links)
        kmax = max(len(link) for link in t.links)
        padded = [tuple(link) + (link[-1],) * (kmax - len(link)) for link in t.links]
        strips = np.stack(
            [np.stack([drawn[p] for p in link], axis=1) for link in padded], axis=1
        ).reshape(m * nl, kmax, 2)
        base = np.array([PALETTE[j % len(PALETTE)] for j in range(nl)], dtype=np.uint8)
        colors = np.tile(base, (m, 1))
        colors[np.repeat(_frame_excluded(t), nl)] = EXCLUDED
        e = f"{s}/mechanism/links"
        rec.log(e, rr.LineStrips2D.from_fields(radii=[-LINK_RADIUS_UI]), static=True)
        rec.send_columns(
            e,
            indexes=frames,
            columns=rr.LineStrips2D.columns(strips=strips, colors=colors).partition(np.full(m, nl)),
        )
        names = list(dict.fromkeys(p for link in t.links for p in link))
        e = f"{s}/mechanism/points"
        rec.log(
            e,
            rr.Points2D.from_fields(
                labels=names, show_labels=True, radii=[-POINT_RADIUS_UI], colors=[(40, 40, 40)]
            ),
            static=True,
        )
        positions = np.stack([drawn[p] for p in names], axis=1).reshape(-1, 2)  # frame-major
        rec.send_columns(
            e,
            indexes=frames,
            columns=rr.Points2D.columns(positions=positions).partition(np.full(m, len(names))),
        )
        values += strips.size + positions.size
    return values


def warm_up() -> None:
    """Import rerun ahead of the first recording (a worker that will record calls this
    while the models still simulate)."""
    import rerun  # noqa: F401


def write_recording(
    path: str | Path,
    traces: Sequence[Trace],
    *,
    singular_inputs: Mapping[str, float] | None = None,
) -> RecordingInfo:
    """Write the traces of ONE model (its scenarios, e.g. "stroke" then "dead-centre") to
    the .rrd file `path`, atomically, with a default blueprint; see the module docstring
    for entity paths and layout.

    `singular_inputs`: description -> value of the model's singular configurations in
    the input coordinate of the FIRST trace (the main scenario) [its input_unit], drawn as
    constant lines in the input plot of every scenario with that same input coordinate (a
    scenario driven through another coordinate, e.g. a dead-centre run in theta2 of a
    model driven in s, gets none: the values would mean nothing on its axis).
    Raises OutputError if the directory of `path` cannot be written.
    """
    import rerun as rr

    _check(traces)
    singular = dict(singular_inputs or {})
    model = traces[0].name
    # Application ids must be entry names (letters, digits, '-', '_'); the viewer keeps
    # one default blueprint per application id, so each model gets its own.
    app_id = "sim-validate-" + "".join(ch if ch.isalnum() or ch in "-_" else "-" for ch in model)
    with atomic_path(path) as tmp:
        rec = rr.RecordingStream(app_id, make_default=False, make_thread_default=False)
        try:
            rec.save(tmp, default_blueprint=_blueprint(traces))
            rec.send_recording_name(model)
            start = time.perf_counter()
            main_input = traces[0].input_name
            values = sum(
                _send_scenario(rec, t, singular if t.input_name == main_input else {})
                for t in traces
            )
            seconds = time.perf_counter() - start
            rec.flush()
        finally:
            rec.disconnect()  # closes the file sink (footer written) before rename or unlink
    return RecordingInfo(Path(path), values, seconds)
