"""What a run tells its caller as it goes, so that a command can print each model's rows
the moment the model is judged instead of all of them at the end (`sim-validate run`
and `check` stream their table this way, `sim_validate.cli.stream`).

The runner calls, in this order: `planned` once, with everything every input holds, after
every input is checked and before the first model is simulated (so a table can fix its
column widths from every name); then `starting` and `judged` for each subject in run
order. `judged` comes as soon as the verdicts are in, before the model's files are
written (those are listed at the end). It carries MuJoCo's warnings that came while that
model was read or simulated (captured by `sim_validate.io.mujoco_warnings`), so that they
can be shown beside their model.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Protocol

if TYPE_CHECKING:
    from sim_validate.harness.found import Found
    from sim_validate.validate import ModelReport

__all__ = ["RunEvents", "Silent"]


class RunEvents(Protocol):
    def planned(self, found: Sequence[Found]) -> None:
        """Every input read and checked: the subjects of each file, in run order."""

    def starting(self, name: str) -> None:
        """The subject of this (output) name is about to be simulated."""

    def judged(self, report: ModelReport, warnings: Sequence[str]) -> None:
        """A subject's verdicts, and MuJoCo's warnings while it was read or simulated."""


class Silent:
    """The events of a caller that only wants the reports at the end."""

    def planned(self, found: Sequence[Found]) -> None:
        pass

    def starting(self, name: str) -> None:
        pass

    def judged(self, report: ModelReport, warnings: Sequence[str]) -> None:
        pass
