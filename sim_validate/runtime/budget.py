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
from sim_validate.harness.scenario import Scenario

# The estimate counts every process of the command (sim_validate.io.supervisor): the
# supervisor, the work process, and its workers (two output writers for `run` and `check`,
# the pool of a sweep). Measured as the sum over the process tree of each process's peak
# resident memory (VmHWM, sampled every 20 ms), MuJoCo 4.0.1, rerun 0.41, this machine:
# `run cylinder-crank --duration 50 / 150` (50,000 / 150,000 steps at 1 ms): supervisor
# 33 / 33 MB, work process 155 / 315 MB, recording writer 169 / 232 MB, plot writer
# 121 / 183 MB, in all 478 / 763 MB; `sweep cylinder-crank --n 24 --duration 2 / 20`:
# 33 + 61 + 81 + 80 = 255 MB and 33 + 61 + 185 + 189 = 468 MB.
# Peak resident memory per simulated step at the scenario's dt, per model held [bytes]:
# the work process grew 1.60 kB per step (the dt/2 repeat, the dead-centre run and the
# traces handed to the writers are all in it); the two writers together 1.25 kB per step
# of the model they write, counted as one more model held. Rounded up.
BYTES_PER_STEP = 1_700
# The work process before any trajectory: interpreter, numpy, MuJoCo, the models [bytes]
# (75 MB measured by extrapolating the figures above to no step; 61 MB in a sweep).
BASE_BYTES = 120_000_000
# The supervisor (33 MB measured: it imports numpy for its clean-up), rounded up.
SUPERVISOR_BYTES = 40_000_000
# Each worker process before any trajectory [bytes]: output writers 137 and 90 MB
# (rerun, matplotlib), sweep workers ~80 MB (the figures above, extrapolated to no step).
WORKER_BYTES = 140_000_000
# Output writers of a run that writes its folder (sim_validate.runtime.outputs).
OUTPUT_WRITERS = 2
# Default cap on the estimated peak memory of one command [MB]: an eighth of this 24 GB
# machine's memory, ~2.5x what a default run of the four bundled models needs; room for
# --duration ~90 at 1 ms with several models, ~185 with one.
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
    processes: int  # workers beside the work process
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


def estimate(steps: int, *, held: int, processes: int) -> int:
    """Peak memory of the whole command [bytes]: the supervisor, the work process holding
    `held` models' trajectories of `steps` steps, and `processes` workers."""
    fixed = SUPERVISOR_BYTES + BASE_BYTES + processes * WORKER_BYTES
    return fixed + held * steps * BYTES_PER_STEP


def check_budget(
    scenario: Scenario,
    *,
    held: int = 1,
    what: str = "model",
    timestep: float | None = None,
    processes: int = 0,
) -> Budget:
    """The budget of simulating `scenario` with `held` models' trajectories in memory at
    once and `processes` worker processes beside the work process (`estimate`);
    UsageError (exit 2) naming the steps, the estimate and the cap when it is over.
    `timestep` [s]: the step of a scenario that takes the model's own (timestep None);
    by default the builder's, DEFAULT_TIMESTEP."""
    dt = scenario.timestep if scenario.timestep is not None else timestep or DEFAULT_TIMESTEP
    # A huge --duration or a subnormal --dt overflows the ratio: it is over any cap anyway.
    steps = round(min(scenario.duration / dt, STEPS_CEILING))
    memory = estimate(steps, held=held, processes=processes)
    cap = memory_cap()
    budget = Budget(steps, held, processes, memory, cap)
    if memory > cap:
        fixed = estimate(0, held=held, processes=processes)
        most = max(0, (cap - fixed) // (held * BYTES_PER_STEP))
        raise UsageError(
            f"--duration {scenario.duration:g} s at --dt {dt:g} s is "
            f"{steps:,} steps per {what} (and again at dt/2), {held} {what}(s) held at once: "
            f"an estimated {memory / 1e6:,.0f} MB, over the cap of {cap / 1e6:,.0f} MB; use at "
            f"most {most:,} steps (a shorter --duration or a larger --dt) or raise the cap "
            f"with {CAP_VARIABLE}=MB"
        )
    return budget
