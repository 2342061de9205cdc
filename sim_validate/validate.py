"""The Python API: validate one model file, get a report a test can assert on.

    from sim_validate import validate_model
    report = validate_model("mjcf/cylinder_crank.xml", out="logs")
    assert report.passed, report.explain()

Data flow: file -> (mjcf) spec, read once -> a prepared subject (compiled with sensors,
metadata checked, pre-checks; `sim_validate.harness.subject`) -> the pipeline core's verdicts
(`sim_validate.verdicts.pipeline.judge`) -> report, recording, plot.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from analytic.chain import Chain
from mjcf.errors import ModelError
from mjcf.model.measure import joint_jacobian
from sim_validate.errors import UsageError
from sim_validate.harness.compare import pairing_rule
from sim_validate.harness.found import Found, subjects_of_file
from sim_validate.harness.scenario import Scenario
from sim_validate.harness.singular import singular_inputs
from sim_validate.harness.subject import Subject
from sim_validate.harness.trace import Trace
from sim_validate.runtime.safe_names import distinct_output_names
from sim_validate.verdicts import pipeline
from sim_validate.verdicts.pipeline import Judgement
from sim_validate.verdicts.verdict import Verdict


@dataclass(frozen=True)
class ModelReport:
    """The verdicts on one model and where its outputs went."""

    name: str
    path: str
    kind: str
    verdicts: dict[str, Verdict]
    scenario: Scenario
    pairing: str
    outputs: dict[str, str] = field(default_factory=dict)  # "recording" / "plot" -> path
    timings: dict[str, float] = field(default_factory=dict)  # [s], not part of the verdict
    traces: tuple[Trace, ...] = ()
    singular: dict[str, float] = field(default_factory=dict)  # label -> singular input
    # What recognition found in a model the suite did not build (sim_validate.harness.found): the
    # file's chains in words, this chain's entry, and declared-vs-found differences.
    found: str = ""
    chain: dict[str, Any] = field(default_factory=dict)
    differences: tuple[str, ...] = ()
    notes: tuple[str, ...] = ()  # what was not judged, and why (an extra scenario not run)
    loops: tuple[dict[str, Any], ...] = ()  # every loop of the file, judged or not (and why)
    jacobian: dict[str, Any] | None = None  # d qpos(outputs) / d qpos(input) at qpos0

    @property
    def passed(self) -> bool:
        return all(v.passed for v in self.verdicts.values())

    def failed(self) -> list[Verdict]:
        return [v for v in self.verdicts.values() if not v.passed]

    def explain(self) -> str:
        """What is wrong, in words, verdict by verdict (empty when all passed)."""
        lines = []
        for v in self.failed():
            lines.append(
                f"{self.name}: {v.name} failed (error {v.error:.3g} {v.unit}, "
                f"tolerance {v.tolerance:g} {v.unit})"
            )
            lines.extend(f"  - {f}" for f in v.findings)
        return "\n".join(lines)

    def to_json(self) -> dict[str, Any]:
        dyn = self.verdicts.get("dynamics")
        return {
            "name": self.name,
            "path": self.path,
            "kind": self.kind,
            "passed": self.passed,
            "verdicts": {k: v.to_json() for k, v in self.verdicts.items()},
            "order": dyn.details.get("order") if dyn else None,
            "excluded_singular_samples": dyn.details.get("excluded_singular_samples") if dyn else 0,
            "pairing": self.pairing,
            "outputs": dict(self.outputs),
            "found": self.found or None,
            "chain": dict(self.chain) or None,
            "metadata_differences": list(self.differences),
            "notes": list(self.notes),
            "loops": list(self.loops),
            "jacobian": self.jacobian,
        }


def model_name(path: Path) -> str:
    """A model's name from its file: `cylinder_crank.xml` -> `cylinder-crank`."""
    return path.stem.replace("_", "-")


def prepare_file(
    path: str | Path,
    *,
    scenario: Scenario,
    name: str | None = None,
    chain: Chain[Any] | None = None,
    drawing: bool = True,
) -> Found:
    """Read the model file once and prepare its subjects for judging: the chain it
    declares, or each chain found in it (`sim_validate.harness.found`), every pre-check run.
    Raises a SimValidateError subclass naming the problem."""
    path = Path(path)
    return subjects_of_file(
        path, name=name or model_name(path), scenario=scenario, chain=chain, drawing=drawing
    )


def report_of(
    subject: Subject, judgement: Judgement, scenario: Scenario, found: Found | None = None
) -> ModelReport:
    """The report of one judged subject (of `found`, what its file holds)."""
    entry: dict[str, Any] = {}
    loops = [
        {"equality": lp.equality, "status": "judged", "chain": subject.name}
        for lp in subject.meta.loops
    ]
    if found is not None and found.document:
        index = found.subjects.index(subject)
        entry = found.document["chains"][index]
        loops = found.document["loops"]
    return ModelReport(
        name=subject.name,
        path=subject.where,
        kind=subject.meta.kind,
        verdicts=judgement.verdicts,
        scenario=scenario,
        pairing=pairing_rule(subject.model),
        traces=judgement.traces,
        singular=singular_inputs(subject.chain, subject.meta.branch),
        found=found.description if found is not None else "",
        chain=entry,
        differences=found.differences if found is not None else (),
        notes=judgement.notes,
        loops=tuple(loops),
        jacobian=joint_jacobian(subject.meta, subject.chain),
    )


def validate_file(
    path: str | Path,
    *,
    scenario: Scenario | None = None,
    out: str | Path | None = None,
    name: str | None = None,
    chain: Chain[Any] | None = None,
    drawing: bool = True,
) -> list[ModelReport]:
    """Every verdict on every chain of the model file `path`: one report for a model of
    one chain, one per chain found in a model of several (see validate_model)."""
    scenario = Scenario() if scenario is None else scenario
    _check_api_arguments(scenario, chain)
    t0 = time.perf_counter()
    found = prepare_file(
        path, scenario=scenario, name=name, chain=chain, drawing=drawing or out is not None
    )
    if out is not None:
        (found,) = with_output_names([found])
    load = time.perf_counter() - t0
    reports = []
    for subject in found.subjects:
        t1 = time.perf_counter()
        (judgement,) = pipeline.judge([subject], scenario)
        report = report_of(subject, judgement, scenario, found)
        timings = {"load": load, "verdicts": time.perf_counter() - t1}
        report = dataclasses.replace(report, timings=timings)
        if out is not None:
            report = write_outputs(report, Path(out))
        reports.append(report)
    return reports


def _check_api_arguments(scenario: object, chain: object) -> None:
    """UsageError for arguments of the wrong type, before they fail deep inside."""
    if not isinstance(scenario, Scenario):
        raise UsageError(
            f"scenario must be a sim_validate.Scenario (e.g. Scenario(duration=0.5)), got "
            f"{type(scenario).__name__} {str(scenario)[:40]!r}"
        )
    if chain is not None and not (
        callable(getattr(chain, "jacobian", None)) and callable(getattr(chain, "input_range", None))
    ):  # the methods of analytic.chain.Chain that every kind has (only CylinderCrank has J)
        raise UsageError(
            f"chain must be an analytic chain (e.g. analytic.FourBar(...)), got "
            f"{type(chain).__name__} {str(chain)[:40]!r}; leave it out to use the chain the "
            "model's metadata declares"
        )


def with_output_names(found: Sequence[Found]) -> list[Found]:
    """`found` with each subject named by its output name: one safe path component,
    distinct from every other subject's (UsageError before anything is simulated)."""
    names = iter(distinct_output_names([s.name for f in found for s in f.subjects]))
    return [
        dataclasses.replace(
            f, subjects=[dataclasses.replace(s, name=next(names)) for s in f.subjects]
        )
        for f in found
    ]


def validate_model(
    path: str | Path,
    *,
    scenario: Scenario | None = None,
    out: str | Path | None = None,
    name: str | None = None,
    chain: Chain[Any] | None = None,
    drawing: bool = True,
) -> ModelReport:
    """Run every verdict on the model file `path`, a model of one chain (declared in its
    metadata, or the one chain found in it), and return the report.

    `scenario`: the drive (default: Scenario()). `out`: a directory for NAME.rrd and
    NAME.png (None: write nothing). `chain`: the analytic chain to compare against; by
    default the one the model's metadata declares (pass your own to test a new formula).
    `drawing`: sense every site so that the traces can draw the mechanism (forced on with
    `out`); off, only the loop sites are sensed, which is cheaper per step.
    Raises a SimValidateError subclass for a model that cannot be validated at all (bad
    file, bad metadata, several chains: use validate_file); a model that validates but
    disagrees gets failed verdicts.
    """
    reports = validate_file(
        path, scenario=scenario, out=out, name=name, chain=chain, drawing=drawing
    )
    if len(reports) != 1:
        raise ModelError(
            f"{str(path)!r} holds {len(reports)} chains ({', '.join(r.name for r in reports)}); "
            "validate_file(path) returns a report for each"
        )
    return reports[0]


def write_outputs(report: ModelReport, out: Path) -> ModelReport:
    """Write NAME.rrd and NAME.png into `out` (atomically) and record their paths."""
    from sim_validate.report.plotter import write_plot
    from sim_validate.report.recorder import write_recording

    t = time.perf_counter()
    shown = report.to_json()  # the verdicts, drawn in both files
    rrd = write_recording(
        out / f"{report.name}.rrd", report.traces, singular_inputs=report.singular, report=shown
    )
    png = write_plot(out / f"{report.name}.png", report.traces, report=shown)
    timings = {**report.timings, "outputs": time.perf_counter() - t}
    outputs = {"recording": str(rrd.path), "plot": str(png)}
    return dataclasses.replace(report, outputs=outputs, timings=timings)
