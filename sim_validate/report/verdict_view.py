"""A model's verdicts as a person reads them in a recording or a PNG: per scenario, in words.

Both writers receive the model's report as plain JSON (`ModelReport.to_json()`: keys
name, kind, passed, verdicts {name: {passed, error, tolerance, unit, findings, ...}}) and
show what it holds: a verdict's optional `cause` (one word: geometry, kinematics,
compliance, ...) and `coverage` (a dict of figures) appear when present, nothing requires
them. No MuJoCo, rerun or matplotlib here: plain strings.

Which scenario a verdict belongs to: the one of its own name ("dead-centre"), else the
first (main) scenario, "stroke" (geometry, kinematics, dynamics).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

__all__ = ["VerdictLine", "headline", "markdown", "per_scenario", "rate_tolerance"]

# The verdict that judges a scenario's plotted rate error, when the scenario has no
# verdict of its own name.
RATE_VERDICT = "dynamics"


@dataclass(frozen=True)
class VerdictLine:
    """One verdict, as shown."""

    name: str
    passed: bool
    error: float  # in `unit`
    tolerance: float
    unit: str  # "m" or "relative"
    cause: str | None
    coverage: Mapping[str, Any] | None
    findings: tuple[str, ...]
    details: Mapping[str, Any] = field(default_factory=dict)  # the verdict's other figures

    @property
    def word(self) -> str:
        return "PASS" if self.passed else "FAIL"

    def figures(self) -> str:
        """E.g. 'error 6.3e-06 <= tolerance 1e-04 (relative)'."""
        rel = "<=" if self.passed else ">"
        unit = "" if self.unit == "relative" else f" {self.unit}"
        text = f"error {_num(self.error)}{unit} {rel} tolerance {_num(self.tolerance)}{unit}"
        return text + (" (relative)" if self.unit == "relative" else "")

    def coverage_text(self) -> str:
        if not self.coverage:
            return ""
        return ", ".join(f"{k} {_num(v)}" for k, v in self.coverage.items())


def _num(v: Any) -> str:
    if isinstance(v, bool) or not isinstance(v, int | float):
        return str(v)
    if isinstance(v, int):
        return str(v)
    if math.isnan(v) or math.isinf(v):
        return str(v)
    return f"{v:.2g}" if abs(v) < 1e-3 or abs(v) >= 1e4 else f"{v:.3g}"


_SHOWN = ("passed", "error", "tolerance", "unit", "cause", "coverage", "findings")


def _line(name: str, v: Mapping[str, Any]) -> VerdictLine:
    coverage = v.get("coverage")
    return VerdictLine(
        name=name,
        passed=bool(v.get("passed")),
        error=float(v.get("error", math.nan)),
        tolerance=float(v.get("tolerance", math.nan)),
        unit=str(v.get("unit", "")),
        cause=str(v["cause"]) if v.get("cause") else None,
        coverage=coverage if isinstance(coverage, Mapping) else None,
        findings=tuple(str(f) for f in v.get("findings", ())),
        details={k: x for k, x in v.items() if k not in _SHOWN},
    )


def per_scenario(
    report: Mapping[str, Any] | None, scenarios: Sequence[str]
) -> dict[str, list[VerdictLine]]:
    """Scenario -> its verdicts, in the report's order (empty lists without a report)."""
    out: dict[str, list[VerdictLine]] = {s: [] for s in scenarios}
    if not report or not scenarios:
        return out
    for name, v in dict(report.get("verdicts", {})).items():
        out[name if name in out else scenarios[0]].append(_line(name, v))
    return out


def rate_tolerance(scenario: str, lines: Sequence[VerdictLine]) -> float | None:
    """The tolerance of the verdict judging this scenario's rate error (the verdict named
    after the scenario, else RATE_VERDICT), or None when the report has neither."""
    for wanted in (scenario, RATE_VERDICT):
        for v in lines:
            if v.name == wanted and math.isfinite(v.tolerance):
                return v.tolerance
    return None


def headline(report: Mapping[str, Any] | None, name: str) -> str:
    """'cylinder-crank: PASS', '... FAIL (dynamics)', or '...: no verdicts given'."""
    if not report:
        return f"{name}: no verdicts given"
    failed = [k for k, v in dict(report.get("verdicts", {})).items() if not v.get("passed")]
    return f"{name}: PASS" if report.get("passed") else f"{name}: FAIL ({', '.join(failed)})"


def markdown(
    report: Mapping[str, Any] | None, name: str, scenario: str, lines: Sequence[VerdictLine]
) -> str:
    """The verdict panel of one scenario, as a markdown document."""
    out = [f"# {headline(report, name)}", "", f"## Scenario `{scenario}`", ""]
    if not lines:
        out.append("No verdict judges this scenario." if report else "No report was given.")
        return "\n".join(out) + "\n"
    out += [
        "| verdict | result | error | tolerance | unit | cause | coverage |",
        "|---|---|---|---|---|---|---|",
    ]
    for v in lines:
        mark = "**PASS**" if v.passed else "**FAIL**"
        out.append(
            f"| {v.name} | {mark} | {_num(v.error)} | {_num(v.tolerance)} | {v.unit} | "
            f"{v.cause or ''} | {v.coverage_text()} |"
        )
    for v in lines:
        if v.findings:
            out += ["", f"**{v.name}** ({v.word}):"]
            out += [f"- {f}" for f in v.findings]
    return "\n".join(out) + "\n"
