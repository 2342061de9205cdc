"""A run over several models: resolve names and paths, validate each, write the summary.

Every model is checked (loaded, assembled, within the scenario's stroke) before the first
one is simulated, so a bad input among several fails the run before anything is written.
Each model's recording and plot are written by the output workers while the next model
simulates (`sim_validate.outputs`); the summary is rewritten, in run order, as each
model's files are complete, so an interrupted run leaves the finished models' results
intact and readable, and the summary never names a file that is not.
"""

from __future__ import annotations

import contextlib
import dataclasses
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from mjcf.atomic import OutputError, check_output_dir
from mjcf.bundled import BUNDLED, bundled_path
from sim_validate import pipeline
from sim_validate.errors import UsageError
from sim_validate.found import Found
from sim_validate.outputs import OutputWriter, Pending
from sim_validate.scenario import Scenario
from sim_validate.subject import Subject
from sim_validate.summary import summary_document, write_summary
from sim_validate.validate import ModelReport, model_name, prepare_file, report_of


@dataclass(frozen=True)
class ModelRef:
    name: str
    path: Path


def resolve(targets: Sequence[str]) -> list[ModelRef]:
    """Bundled model names or model file paths -> (name, path); all bundled by default."""
    if not targets:
        return [ModelRef(n, bundled_path(n)) for n in BUNDLED]
    refs = []
    for t in targets:
        if t in BUNDLED:
            refs.append(ModelRef(t, bundled_path(t)))
        elif t.endswith(".xml") or "/" in t or Path(t).exists():
            refs.append(ModelRef(model_name(Path(t)), Path(t)))
        else:
            raise UsageError(
                f"unknown model '{t}': bundled models are {', '.join(BUNDLED)}; "
                "or give the path of a model file (PATH.xml)"
            )
    names = [r.name for r in refs]
    dupes = sorted({n for n in names if names.count(n) > 1})
    if dupes:
        raise UsageError(
            f"two models would write the same outputs ({', '.join(dupes)}); "
            "run them separately with different --out directories"
        )
    return refs


def run_models(
    refs: Sequence[ModelRef],
    *,
    scenario: Scenario,
    out: Path | None,
    writer: OutputWriter | None = None,
) -> list[ModelReport]:
    """Validate each model in turn; with `out`, write its outputs (through `writer`, made
    here if not given, and closed here in every case) and the summary. Every model is
    read once and checked first (prepare_file), so a bad one writes nothing at all; a
    model of several chains gives a report per chain."""
    progress: _Progress | None = None
    try:
        found = [
            prepare_file(r.path, scenario=scenario, name=r.name, drawing=out is not None)
            for r in refs
        ]
        subjects = [(f, s) for f in found for s in f.subjects]
        if out is None:
            if writer is not None:
                writer.close()  # nothing to write
            return [_validate(s, scenario, f) for f, s in subjects]
        with contextlib.suppress(OSError):  # an unusable path is diagnosed just below
            out.mkdir(parents=True, exist_ok=True)
        check_output_dir(out)
        _check_targets(out, [s.name for _, s in subjects])
        writer = writer or OutputWriter()
        writer.warm_up()
        progress = _Progress(out, scenario)
        for f, subject in subjects:
            report = _validate(subject, scenario, f)
            pending = writer.submit(
                out, report.name, report.traces, report.singular, report.to_json()
            )
            progress.add(report, pending)
        return progress.wait()
    except BaseException:
        if writer is not None:
            writer.close(cancel=True)  # files being written are completed, the rest dropped
        if progress is not None:
            with contextlib.suppress(Exception):  # the first error is the one to report
                progress.update()
        raise
    finally:
        if writer is not None:
            writer.close()


def _validate(subject: Subject, scenario: Scenario, found: Found) -> ModelReport:
    t = time.perf_counter()
    (judgement,) = pipeline.judge([subject], scenario)
    report = report_of(subject, judgement, scenario, found)
    return dataclasses.replace(report, timings={"verdicts": time.perf_counter() - t})


def _check_targets(out: Path, names: Sequence[str]) -> None:
    """OutputError before anything runs if an output's name is taken by a directory: the
    recording and the plot of a model are written in parallel, so finding it when the
    file is renamed into place would leave the model's other file behind."""
    files = ["summary.json"] + [f"{n}{ext}" for n in names for ext in (".rrd", ".png")]
    for name in files:
        if (out / name).is_dir():
            raise OutputError(
                f"cannot write '{out / name}': a directory has that name; remove it or "
                "choose another output name"
            )


class _Progress:
    """The models of a run whose outputs are being written, and the summary of those whose
    outputs are all on disk: rewritten, in run order, as each completes. The summary never
    names a file that is not complete, and all of it is written from this process."""

    def __init__(self, out: Path, scenario: Scenario) -> None:
        self.out, self.scenario = out, scenario
        self.reports: list[ModelReport] = []
        self.pending: list[Pending] = []
        self.finished = 0

    def add(self, report: ModelReport, pending: Pending) -> None:
        self.reports.append(report)
        self.pending.append(pending)
        self.update()

    def update(self) -> None:
        done = self.finished
        while done < len(self.pending) and self.pending[done].done():
            done += 1
        if done > self.finished:
            self.finished = done
            write_summary(self.out, summary_document(self.complete(), self.scenario))

    def complete(self) -> list[ModelReport]:
        pairs = zip(self.reports[: self.finished], self.pending[: self.finished], strict=True)
        return [dataclasses.replace(r, outputs=p.result()) for r, p in pairs]

    def wait(self) -> list[ModelReport]:
        """Wait for every output, updating the summary as each model completes."""
        while self.finished < len(self.pending):
            self.pending[self.finished].wait()
            self.update()
        return self.complete()
