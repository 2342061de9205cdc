"""The pytest plugin: a project's MJCF models checked by the test run it already has.

    pytest --sim-validate models/*.xml --junitxml=report.xml

Each model file is collected as one test item per chain and verdict, with ids like
`excavator.xml::boom::dynamics`, so a CI system that reads JUnit XML shows one test case
per verdict. A failed verdict's message is its explanation: error against tolerance, the
cause (`sim_validate.verdicts.diagnose`), and what to change. A file that cannot be judged at all
(bad XML, bad metadata, no chain) is one failing `load` item with the one-line error. A
verdict its kind names but the model cannot be asked (the dead-centre run of a crank its
joint range keeps from the dead centre) is skipped with the reason.

Registered through the `pytest11` entry point, so installing the package is enough; it
does nothing unless `--sim-validate` is given, and imports MuJoCo only then. Files are
taken from pytest's own arguments (files, directories, globs the shell expanded): with
`--sim-validate`, every `.xml` among them whose root element is `<mujoco>` is a model.

For a project that asserts in its own tests, the `sim_validate` fixture validates one file
and fails the test with the explanation:

    def test_gripper(sim_validate):
        reports = sim_validate("models/gripper.xml")   # one report per chain
        assert reports[0].verdicts["kinematics"].error < 1e-12

Simulation runs at test time, never at collection (`--collect-only` only reads the models),
and once per chain: its verdict items share one judgement.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

import pytest

if TYPE_CHECKING:
    from sim_validate.harness.found import Found
    from sim_validate.harness.scenario import Scenario
    from sim_validate.harness.subject import Subject
    from sim_validate.validate import ModelReport
    from sim_validate.verdicts.verdict import Verdict

# The verdicts every chain gets, in the pipeline's order; a kind's record adds its own
# extra scenarios after them (sim_validate.verdicts.pipeline).
BASE_VERDICTS = ("geometry", "kinematics", "dynamics")
# How many leading bytes are read to tell an MJCF file from other XML (a JUnit report, a
# launch file): the root element follows an optional declaration and comments.
SNIFF_BYTES = 4096


def pytest_addoption(parser: pytest.Parser) -> None:
    group = parser.getgroup("sim-validate", "MJCF models judged by sim-validate")
    group.addoption(
        "--sim-validate",
        action="store_true",
        help="collect the MJCF files among the arguments: one test per chain and verdict",
    )
    group.addoption("--sim-validate-duration", type=float, default=None, metavar="S",
                    help="simulated time of the stroke scenario [s] (default 2)")  # fmt: skip
    group.addoption("--sim-validate-timestep", type=float, default=None, metavar="S",
                    help="timestep [s] (default: each model's own)")  # fmt: skip
    group.addoption("--sim-validate-no-gravity", action="store_true",
                    help="switch gravity off in every scenario")  # fmt: skip
    group.addoption("--sim-validate-out", default=None, metavar="DIR",
                    help="also write each chain's NAME.rrd and NAME.png into DIR")  # fmt: skip


def _scenario(config: pytest.Config) -> Scenario:
    from sim_validate.harness.scenario import Scenario

    duration = config.getoption("sim_validate_duration")
    return Scenario(
        duration=duration if duration is not None else Scenario.duration,
        timestep=config.getoption("sim_validate_timestep"),
        gravity=not config.getoption("sim_validate_no_gravity"),
    )


def is_mjcf(path: Path) -> bool:
    """Whether `path` is an XML file whose root element is <mujoco>."""
    if path.suffix.lower() != ".xml" or not path.is_file():
        return False
    try:
        with path.open("rb") as f:
            head = f.read(SNIFF_BYTES).decode("utf-8", errors="replace")
    except OSError:
        return False
    body = head
    while True:  # skip the declaration, processing instructions and comments
        body = body.lstrip()
        if body.startswith("<?"):
            body = body.partition("?>")[2]
        elif body.startswith("<!--"):
            body = body.partition("-->")[2]
        else:
            break
    return body.startswith("<mujoco") and body[7:8] in (">", "/", " ", "\t", "\r", "\n")


def pytest_collect_file(file_path: Path, parent: pytest.Collector) -> pytest.Collector | None:
    if parent.config.getoption("sim_validate") and is_mjcf(file_path):
        return ModelFile.from_parent(parent, path=file_path)
    return None


class ModelFile(pytest.File):
    """One MJCF file: its chains, each with one item per verdict."""

    def collect(self) -> Iterator[pytest.Item]:
        from analytic.errors import SimValidateError
        from sim_validate.validate import prepare_file

        out = self.config.getoption("sim_validate_out")
        try:
            self.scenario = _scenario(self.config)
            found = prepare_file(self.path, scenario=self.scenario, drawing=out is not None)
        except SimValidateError as error:
            yield LoadItem.from_parent(self, name="load", message=str(error))
            return
        for subject in found.subjects:
            chain = ChainJudgement(subject, found, self.scenario, out)
            coupled = ("coupling",) if subject.followers else ()  # it leads a mimic
            for verdict in (*BASE_VERDICTS, *coupled, *subject.record.scenarios):
                yield VerdictItem.from_parent(
                    self, name=f"{subject.name}::{verdict}", chain=chain, verdict=verdict
                )


class ChainJudgement:
    """One chain's verdicts, judged on first use and shared by its items."""

    def __init__(self, subject: Subject, found: Found, scenario: Scenario, out: str | None):
        self.subject, self.found, self.scenario, self.out = subject, found, scenario, out
        self._report: ModelReport | None = None

    def report(self) -> ModelReport:
        if self._report is None:
            from sim_validate.validate import report_of, write_outputs
            from sim_validate.verdicts import pipeline

            (judgement,) = pipeline.judge([self.subject], self.scenario)
            report = report_of(self.subject, judgement, self.scenario, self.found)
            if self.out is not None:
                Path(self.out).mkdir(parents=True, exist_ok=True)
                report = write_outputs(report, Path(self.out))
            self._report = report
        return self._report


class SimValidateFailure(Exception):
    """A verdict that failed (shown as its explanation, without a traceback)."""


class LoadItem(pytest.Item):
    """A model file that cannot be judged at all: fails with the suite's one-line error."""

    def __init__(self, *, message: str, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.message = message

    def runtest(self) -> None:
        raise SimValidateFailure(self.message)

    def repr_failure(self, excinfo: pytest.ExceptionInfo[BaseException], style: Any = None) -> str:
        if isinstance(excinfo.value, SimValidateFailure):
            return str(excinfo.value)
        return str(super().repr_failure(excinfo))

    def reportinfo(self) -> tuple[Path, int | None, str]:
        return self.path, None, f"{self.path.name}::load"


class VerdictItem(pytest.Item):
    """One verdict on one chain of a model file."""

    def __init__(self, *, chain: ChainJudgement, verdict: str, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.chain, self.verdict = chain, verdict

    def runtest(self) -> None:
        report = self.chain.report()
        verdict = report.verdicts.get(self.verdict)
        if verdict is None:
            why = [n for n in report.notes if n.startswith(self.verdict)]
            pytest.skip(why[0] if why else f"{self.verdict} was not asked of this model")
        for key, value in _properties(verdict).items():
            self.user_properties.append((key, value))
        if not verdict.passed:
            raise SimValidateFailure(explain(report.name, verdict))

    def repr_failure(self, excinfo: pytest.ExceptionInfo[BaseException], style: Any = None) -> str:
        if isinstance(excinfo.value, SimValidateFailure):
            return str(excinfo.value)
        return str(super().repr_failure(excinfo))

    def reportinfo(self) -> tuple[Path, int | None, str]:
        return self.path, None, f"{self.path.name}::{self.name}"


def _properties(verdict: Verdict) -> dict[str, str]:
    """The figures a CI system shows beside the test case (JUnit <property> elements)."""
    props = {"error": f"{verdict.error:.6g}", "tolerance": f"{verdict.tolerance:g}"}
    props["unit"] = verdict.unit
    if verdict.cause:
        props["cause"] = verdict.cause
    return props


def explain(name: str, verdict: Verdict) -> str:
    """A failed verdict in words: figures, cause and what it means, then each finding."""
    from sim_validate.verdicts.diagnose import CAUSES

    lines = [
        f"{name}: {verdict.name} failed: error {verdict.error:.3g} {verdict.unit} against "
        f"tolerance {verdict.tolerance:g} {verdict.unit}"
    ]
    if verdict.cause:
        lines.append(f"cause: {verdict.cause}: {CAUSES.get(verdict.cause, '')}".rstrip(": "))
    lines += [f"- {finding}" for finding in verdict.findings]
    return "\n".join(lines)


@pytest.fixture
def sim_validate(request: pytest.FixtureRequest) -> Callable[..., list[ModelReport]]:
    """Validate a model file in a test: `sim_validate(path, **options)` returns one
    `ModelReport` per chain and fails the test, with each failed verdict explained, unless
    every verdict passed (`check=False` returns the reports whatever they say). Options are
    `validate_file`'s (scenario, out, name, chain, drawing); the scenario defaults to the
    command line's `--sim-validate-*` options."""

    def check(path: str | Path, *, check: bool = True, **options: Any) -> list[ModelReport]:
        from sim_validate.validate import validate_file

        options.setdefault("scenario", _scenario(request.config))
        reports = validate_file(path, **options)
        failed = [explain(r.name, v) for r in reports for v in r.failed()]
        if check and failed:
            pytest.fail("\n".join(failed), pytrace=False)
        return reports

    return check
