"""The scenario: how a model is driven, for how long, at which step.

A scenario is pure data (it is written into every summary) plus the one function that
turns it into the precomputed control sequence the simulation consumes, so nothing is
decided per step in Python.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from sim_validate.errors import ScenarioError
from sim_validate.trace import FloatArray

# Fraction of the actuator's stroke kept free at the far end of the drive: a position
# servo lags and overshoots a little, and the profile must stay inside the limits.
DRIVE_MARGIN = 0.05


@dataclass(frozen=True)
class Scenario:
    """Drive the input out to `target` and back along a smooth profile.

    The input reference is x(t) = x0 + (target - x0) (1 - cos(2 pi t / duration)) / 2: it
    starts at the model's initial pose x0 with zero velocity, reaches `target` at half time
    and returns, with no velocity jump anywhere. Gravity stays on, so a closure too soft
    for the mechanism's own weight shows.
    """

    duration: float = 2.0  # simulated time [s]
    timestep: float = 1e-3  # [s]; the dynamics verdict repeats the run at timestep / 2
    target: float | None = None  # input value reached at half time; None: the far stroke end
    gravity: bool = True

    def __post_init__(self) -> None:
        if not (np.isfinite(self.duration) and self.duration > 0):
            raise ScenarioError(f"duration must be > 0 s, got {self.duration!r}")
        if not (np.isfinite(self.timestep) and 0 < self.timestep <= self.duration / 10):
            raise ScenarioError(
                f"timestep must be > 0 and at most duration / 10 = {self.duration / 10:g} s, "
                f"got {self.timestep!r}"
            )

    @property
    def nstep(self) -> int:
        return round(self.duration / self.timestep)

    def halved(self) -> Scenario:
        """The same scenario at half the timestep (for the convergence order)."""
        return Scenario(self.duration, self.timestep / 2, self.target, self.gravity)

    def to_json(self) -> dict[str, Any]:
        return asdict(self)


def resolve_target(scenario: Scenario, x0: float, stroke: tuple[float, float], unit: str) -> float:
    """The input value the drive reaches: `scenario.target`, checked against the actuator's
    stroke, or by default the stroke end farther from x0 less DRIVE_MARGIN of the stroke."""
    lo, hi = stroke
    if not lo <= x0 <= hi:
        raise ScenarioError(
            f"the model's initial input {x0:.6g} {unit} is outside the actuator's stroke "
            f"[{lo:.6g}, {hi:.6g}] {unit}; move the initial pose inside the stroke"
        )
    if scenario.target is None:
        margin = DRIVE_MARGIN * (hi - lo)
        return hi - margin if hi - x0 >= x0 - lo else lo + margin
    if not lo <= scenario.target <= hi:
        raise ScenarioError(
            f"stroke target {scenario.target:.6g} {unit} is outside the actuator's stroke "
            f"[{lo:.6g}, {hi:.6g}] {unit}; choose a target within it"
        )
    return scenario.target


def input_reference(scenario: Scenario, x0: float, target: float) -> FloatArray:
    """The commanded input at the start of every step k = 0 .. nstep-1, shape (nstep,).
    Each step holds the reference of its midpoint time (k + 1/2) dt."""
    t = (np.arange(scenario.nstep) + 0.5) * scenario.timestep
    ref = x0 + (target - x0) * 0.5 * (1.0 - np.cos(2.0 * np.pi * t / scenario.duration))
    return np.asarray(ref, dtype=np.float64)
