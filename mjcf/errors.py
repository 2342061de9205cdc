"""Errors of the model layer: a model file, its metadata or its geometry is not what it
must be. Every message names the problem, what was found, and the fix; where a name is
wrong it lists the names that do exist."""

from __future__ import annotations

from collections.abc import Iterable

from analytic.errors import SimValidateError


class ModelError(SimValidateError):
    """A model that cannot be used: unreadable, not MJCF, or rejected by MuJoCo."""


class ModelFileError(ModelError, OSError):
    """The model file is missing, empty, unreadable or not XML."""


class ModelCompileError(ModelError):
    """MuJoCo rejected the model; the message carries MuJoCo's own (with its line number)."""


class MetadataError(ModelError, ValueError):
    """The suite's metadata (`<custom>` fields) is missing, malformed or inconsistent with
    the model: a field absent or of the wrong type, an unknown chain kind, a parameter the
    chain rejects, a joint, site or actuator name the model does not have."""


class ModelGeometryError(ModelError, ValueError):
    """The model's bodies do not form the chain its metadata declares (a loop that does not
    close, a missing point), found while measuring it."""


class NothingJudgedError(ModelGeometryError):
    """A model without metadata in which no chain can be judged; `found` holds what
    recognition found in it (`mjcf.recognition.annotate.recognition_json`), for `check --json`."""

    def __init__(self, message: str, found: dict[str, object]) -> None:
        super().__init__(message)
        self.found = found


class OutputError(SimValidateError):
    """A file that cannot be written: its directory is missing, not a directory, or not
    writable. The message names the directory and the fix."""


def names_list(names: Iterable[str]) -> str:
    """`names` as "'a', 'b'" for an error message, or "(none)"."""
    quoted = [repr(n) for n in names]
    return ", ".join(quoted) if quoted else "(none)"
