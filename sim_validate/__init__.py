"""The harness: drives a model's actuator and checks its rates against the analytic Jacobian.

    from sim_validate import validate_model
    report = validate_model("mjcf/cylinder_crank.xml")
    assert report.passed, report.explain()

The public names (and `__version__`) are imported lazily: the command's supervisor
(`sim_validate.io.supervisor`) is in place within milliseconds of its start, and
`sim-validate --help` does not pay for importing MuJoCo.
"""

from __future__ import annotations

TYPE_CHECKING = False  # typing itself is not imported: see the docstring
if TYPE_CHECKING:
    from typing import Any

    __version__: str
    from sim_validate.harness.scenario import Scenario
    from sim_validate.validate import ModelReport, validate_model
    from sim_validate.verdicts.verdict import Verdict

_LAZY = {
    "validate_model": "sim_validate.validate",
    "ModelReport": "sim_validate.validate",
    "Scenario": "sim_validate.harness.scenario",
    "Verdict": "sim_validate.verdicts.verdict",
}

__all__ = ["ModelReport", "Scenario", "Verdict", "__version__", "validate_model"]


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("sim-validate")
    except PackageNotFoundError:  # running from a source tree that was never installed
        return "0+unknown"


def __getattr__(name: str) -> Any:
    from importlib import import_module

    if name == "__version__":
        return _version()
    if name in _LAZY:
        return getattr(import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'sim_validate' has no attribute {name!r}")
