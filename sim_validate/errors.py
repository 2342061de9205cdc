"""The harness's errors (the rest of the hierarchy is in analytic.errors and mjcf.errors).

Kept in a module of their own, free of MuJoCo, so that the CLI can report a mistake
without importing the harness. Each is a user mistake the CLI turns into one line and
exit 2.
"""

from __future__ import annotations

from analytic.errors import SimValidateError


class UsageError(SimValidateError, ValueError):
    """A command-line request that names nothing the suite knows."""


class ScenarioError(SimValidateError, ValueError):
    """A scenario that cannot be run on a model: a stroke outside the actuator's limits,
    a non-positive duration or timestep."""


class ClosureError(SimValidateError, ValueError):
    """A loop closed by a form of equality the suite cannot measure."""


class MobilityError(SimValidateError, ValueError):
    """A model whose loops leave it with a mobility other than one."""


class SweepError(SimValidateError, ValueError):
    """A sweep that cannot be run: unknown kind, n <= 0, a bad executor."""


class BenchError(SimValidateError, ValueError):
    """A benchmark that cannot run: an unknown model, a repeat count < 1."""


class BaselineError(SimValidateError):
    """A baseline file that cannot be used: missing, not JSON, not a baseline, or of
    another schema. The message names the file and how to write a new one."""
