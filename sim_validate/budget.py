"""The work a request asks for, bounded before anything is allocated.

A run's memory grows with the number of simulated steps: every state of a trajectory is
kept (pairing, verdicts, recording, plot), the dynamics verdict repeats the run at dt/2,
and a cylinder crank also runs its dead-centre scenario. `--dt 1e-9` once asked for 2e9
steps per trajectory and grew to 24 GB before the kernel killed it. `check_budget` turns
such a request into one line and exit 2 before the first array exists.

The cap is `DEFAULT_MEMORY_CAP_MB` unless the environment variable
`SIM_VALIDATE_MEMORY_CAP_MB` (a number of megabytes) says otherwise.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

from sim_validate.errors import UsageError
from sim_validate.scenario import Scenario

# Peak resident memory per simulated step at the scenario's dt, per model held [bytes]
# (the dt/2 repeat, the dead-centre run and the traces handed to the output workers are
# all in it). Measured with /usr/bin/time (max RSS) on `run`, MuJoCo 4.0.1: one model
# (cylinder-crank) 137 MB at --duration 20, 280 MB at --duration 150: 1.10 kB per step;
# all four bundled models 154 MB and 514 MB: 2.77 kB per step, i.e. ~2.5 models held at
# once (the runner counts 3). Rounded up.
BYTES_PER_STEP = 1_200
# Memory of the process before any trajectory: interpreter, numpy, MuJoCo, the models
# [bytes]; 137 MB - 20,000 steps x 1.1 kB = 115 MB measured, rounded up.
BASE_BYTES = 120_000_000
# Default cap on the estimated peak memory of one command [MB]: an eighth of this 24 GB
# machine's memory, ~7x what a default run needs; room for --duration ~250 at 1 ms
# with several models, ~750 with one.
DEFAULT_MEMORY_CAP_MB = 1024
CAP_VARIABLE = "SIM_VALIDATE_MEMORY_CAP_MB"
# The builder's timestep [s], for a scenario that takes the model's own before any model
# is read (a sweep's designs are built with it).
DEFAULT_TIMESTEP = 1e-3
# Steps counted at most (duration / dt can be infinite): past any cap, and an int.
STEPS_CEILING = 1e18


@dataclass(frozen=True)
class Budget:
    """What a request costs: steps per trajectory at dt, trajectories held at once, and
    the estimated peak memory [bytes] against the cap [bytes]."""

    steps: int
    held: int
    memory: int
    cap: int


def memory_cap() -> int:
    """The cap [bytes]: SIM_VALIDATE_MEMORY_CAP_MB if set (UsageError if it is not a
    positive number), else DEFAULT_MEMORY_CAP_MB."""
    raw = os.environ.get(CAP_VARIABLE)
    if raw is None:
        return DEFAULT_MEMORY_CAP_MB * 1_000_000
    try:
        mb = float(raw)
    except ValueError:
        mb = float("nan")
    if not mb > 0 or mb == float("inf"):
        raise UsageError(
            f"{CAP_VARIABLE} must be a positive number of megabytes, got {raw[:40]!r}; "
            f"unset it for the default ({DEFAULT_MEMORY_CAP_MB} MB)"
        )
    return int(mb * 1_000_000)


def check_budget(
    scenario: Scenario, *, held: int = 1, what: str = "model", timestep: float | None = None
) -> Budget:
    """The budget of simulating `scenario` with `held` models' trajectories in memory at
    once; UsageError (exit 2) naming the steps, the estimate and the cap when it is over.
    `timestep` [s]: the step of a scenario that takes the model's own (timestep None);
    by default the builder's, DEFAULT_TIMESTEP."""
    dt = scenario.timestep if scenario.timestep is not None else timestep or DEFAULT_TIMESTEP
    # A huge --duration or a subnormal --dt overflows the ratio: it is over any cap anyway.
    steps = round(min(scenario.duration / dt, STEPS_CEILING))
    memory = BASE_BYTES + held * steps * BYTES_PER_STEP
    cap = memory_cap()
    budget = Budget(steps, held, memory, cap)
    if memory > cap:
        most = max(0, (cap - BASE_BYTES) // (held * BYTES_PER_STEP))
        raise UsageError(
            f"--duration {scenario.duration:g} s at --dt {dt:g} s is "
            f"{steps:,} steps per {what} (and again at dt/2), {held} {what}(s) held at once: "
            f"an estimated {memory / 1e6:,.0f} MB, over the cap of {cap / 1e6:,.0f} MB; use at "
            f"most {most:,} steps (a shorter --duration or a larger --dt) or raise the cap "
            f"with {CAP_VARIABLE}=MB"
        )
    return budget
