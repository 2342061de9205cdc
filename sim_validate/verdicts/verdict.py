"""A verdict: one question asked of a model, its measured error against its tolerance.

The tolerances live here, each chosen from measurements on the bundled (correct) models
and on deliberately broken copies, so that it sits between the floor a correct model
reaches and the smallest fault the suite must catch.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from mjcf.model import measure

# Geometry, relative to the chain's size (lengths [m] within GEOMETRY_TOL of its longest
# length, angles within GEOMETRY_TOL [rad]): defined with the measurement it applies to
# (mjcf.model.measure), where the figures behind it are.
GEOMETRY_TOL = measure.GEOMETRY_TOL

# Kinematics (relative to the largest |J| over the samples): null vector of the equality
# constraint Jacobian vs analytic J at exact analytic poses. Correct models: 1e-15..4e-14.
# Faults: a Jacobian slip or a wrong link changes the ratio by >= 1e-3. 1e-9 as the
# issue's stated floor, five decades above what correct models reach.
KINEMATICS_TOL = 1e-9

# Dynamics (max |sim - pred| / max |sim|, dt = 1 ms, gravity on, Euler, midpoint pairing).
# Correct bundled models: 6.0e-7 .. 6.3e-6 (`sim-validate run`; the README's verdict table;
# the worst, 6.3e-6, on the cylinder crank's cylinder angle). Faults: an equality at
# MuJoCo's default softness gives 4e-2 (cylinder crank), a link 1 % too long >= 1e-2.
# 1e-4 sits a decade above the floor and more than two below the smallest fault.
DYNAMICS_TOL = 1e-4

# Observed order of convergence below which an error that fails is blamed on the model
# (it does not shrink with the step: constraint compliance), not on integration. Correct
# models converge with order ~1 (Euler with a stiff closure) to ~2; compliance gives ~0.
MIN_CONVERGENCE_ORDER = 0.5


def order_reading(order: float) -> str:
    """What an observed order of convergence p says, the one reading every message and
    legend uses: p >= MIN_CONVERGENCE_ORDER, the error shrinks with the step (integration
    error, however fast it falls); below, it does not (the model's)."""
    if order >= MIN_CONVERGENCE_ORDER:
        return (
            f"shrinks the error by 2^{-order:.2f} (order {order:.2f} >= "
            f"{MIN_CONVERGENCE_ORDER:g}: it shrinks with the step)"
        )
    return (
        f"changes the error by 2^{-order:.2f} (order {order:.2f} < {MIN_CONVERGENCE_ORDER:g}: "
        "it does not shrink with the step)"
    )


@dataclass(frozen=True)
class Verdict:
    """The answer to one question about a model."""

    name: str  # "geometry", "kinematics", "coupling", "dynamics" or "dead-centre"
    passed: bool
    error: float  # the measured error, in the verdict's unit
    tolerance: float
    unit: str  # "m" or "relative"
    findings: tuple[str, ...] = ()  # what is wrong, in words, and what to change
    details: dict[str, Any] = field(default_factory=dict)  # figures behind the verdict
    # Why it failed: one of sim_validate.verdicts.diagnose.CAUSES (None when it passed).
    cause: str | None = None
    # How much it judged: "judged_samples" (poses or samples the error is taken over) and,
    # for a simulated scenario, "stroke_fraction" (of the declared stroke the simulated
    # input swept) and "planned_fraction" (of the planned motion's span).
    coverage: dict[str, Any] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        return {
            "passed": self.passed,
            "error": self.error,
            "tolerance": self.tolerance,
            "unit": self.unit,
            "cause": self.cause,
            "coverage": dict(self.coverage),
            "findings": list(self.findings),
            **self.details,
        }
