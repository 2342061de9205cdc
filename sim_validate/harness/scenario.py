"""The scenario: how a model is driven, for how long, at which step.

A scenario is pure data (it is written into every summary); the motion it asks for is
planned per model by `sim_validate.harness.plan`, so nothing is decided per step in Python.
"""

from __future__ import annotations

import copy
import dataclasses
from dataclasses import asdict, dataclass
from typing import Any

import mujoco
import numpy as np

from sim_validate.errors import ScenarioError

# Fraction of the actuator's stroke kept free at each end of the drive: a servo overshoots
# a little, and the plan must stay inside the actuator's limits.
DRIVE_MARGIN = 0.05


@dataclass(frozen=True)
class Scenario:
    """Drive the chain over its stroke and back, planned from its output
    (`sim_validate.harness.plan`).

    After SETTLE_TIME at rest, the output moves along cycloidal legs from the model's
    initial pose out to the far end of the usable stroke and back to its near end (or, with
    `target`, out to the input value `target` and back towards the initial pose), at rest
    at every turn. Gravity stays on, so a closure
    too soft for the mechanism's own weight shows.
    """

    duration: float = 2.0  # simulated time [s]
    # [s]; None: the model's own <option timestep>. The dynamics verdict repeats the run at
    # half of it.
    timestep: float | None = None
    target: float | None = None  # input value of the turn; None: the stroke's ends
    gravity: bool = True

    def __post_init__(self) -> None:
        if not (np.isfinite(self.duration) and self.duration > 0):
            raise ScenarioError(f"duration must be > 0 s, got {self.duration!r}")
        if self.timestep is not None:
            self._check_timestep(self.timestep)

    def _check_timestep(self, timestep: float) -> None:
        if not (np.isfinite(timestep) and 0 < timestep <= self.duration / 10):
            raise ScenarioError(
                f"timestep must be > 0 and at most duration / 10 = {self.duration / 10:g} s, "
                f"got {timestep!r}"
            )

    def at(self, model_timestep: float) -> Scenario:
        """This scenario with its timestep resolved: its own, or the model's."""
        if self.timestep is not None:
            return self
        self._check_timestep(model_timestep)
        return dataclasses.replace(self, timestep=float(model_timestep))

    @property
    def dt(self) -> float:
        """The timestep of a resolved scenario (see `at`) [s]."""
        if self.timestep is None:
            raise ScenarioError("the scenario's timestep is the model's: resolve it with at()")
        return self.timestep

    @property
    def nstep(self) -> int:
        return round(self.duration / self.dt)

    def halved(self) -> Scenario:
        """The same (resolved) scenario at half the timestep (for the convergence order)."""
        return dataclasses.replace(self, timestep=self.dt / 2)

    def to_json(self) -> dict[str, Any]:
        return asdict(self)


def free_of_contacts(model: mujoco.MjModel) -> mujoco.MjModel:
    """`model` with contacts disabled (itself when they are; else a copy): a scenario judges
    the chain's own motion, free of what it touches. The hand-written excavator's boom,
    lowered over its stroke with the arm and bucket held, put its bucket on the floor and
    its boom cylinder on the tracks, and stopped 0.04 rad short of the plan: the model's
    surroundings, not its chain."""
    if model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT:
        return model
    m = copy.copy(model)
    m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
    return m


def check_stroke(scenario: Scenario, x0: float, stroke: tuple[float, float], unit: str) -> None:
    """ScenarioError unless the model's initial input and the scenario's `target` lie in
    the actuator's stroke."""
    lo, hi = stroke
    if not lo <= x0 <= hi:
        raise ScenarioError(
            f"the model's initial input {x0:.6g} {unit} is outside the actuator's stroke "
            f"[{lo:.6g}, {hi:.6g}] {unit}; move the initial pose inside the stroke"
        )
    if scenario.target is not None and not lo <= scenario.target <= hi:
        raise ScenarioError(
            f"stroke target {scenario.target:.6g} {unit} is outside the actuator's stroke "
            f"[{lo:.6g}, {hi:.6g}] {unit}; choose a target within it"
        )
