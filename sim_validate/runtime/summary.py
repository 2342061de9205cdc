"""`summary.json`: the machine-readable result of a run, and its human table.

Two identical runs give identical documents except for the `timings` field, which is kept
apart for that reason. Non-finite figures (a diverged run's error) are written as null:
the file is strict JSON.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from typing import Any

import mujoco
import numpy as np

from sim_validate import __version__
from sim_validate.harness.scenario import Scenario
from sim_validate.runtime.summary_file import SCHEMA_VERSION
from sim_validate.validate import ModelReport


def summary_document(reports: Sequence[ModelReport], scenario: Scenario) -> dict[str, Any]:
    """The summary of a run over `reports` (models in the order they ran)."""
    return {
        "schema": SCHEMA_VERSION,
        "versions": {"sim_validate": __version__, "mujoco": mujoco.__version__},
        "passed": all(r.passed for r in reports),
        "scenario": scenario.to_json(),
        "models": [r.to_json() for r in reports],
        "timings": {r.name: r.timings for r in reports},
    }


def _finite(value: Any) -> Any:
    """`value` as plain JSON data: numpy scalars unwrapped, non-finite floats as None."""
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_finite(v) for v in value]
    return value


def to_json_text(document: dict[str, Any]) -> str:
    return json.dumps(_finite(document), indent=2, allow_nan=False) + "\n"


def table(reports: Sequence[ModelReport]) -> str:
    """One row per verdict: its error against its tolerance, PASS or FAIL, and the cause
    of a failure. The model column is as wide as the longest name, so columns stay put."""
    width = max([len("model"), *(len(r.name) for r in reports)])
    head = f"{'model':<{width}} {'verdict':<12} {'error':>10} {'tolerance':>10}  result  cause"
    lines = [head, "-" * len(head)]
    for r in reports:
        for key, v in r.verdicts.items():
            extra = ""
            if key == "dynamics" and v.details.get("order") is not None:
                extra = f"  (order {v.details['order']:.2f})"
            result = "PASS" if v.passed else "FAIL"
            lines.append(
                f"{r.name:<{width}} {key:<12} {v.error:>10.2e} {v.tolerance:>10.1e}  "
                f"{result:<6}  {v.cause or '-':<13} [{v.unit}]{extra}"
            )
    n_pass = sum(r.passed for r in reports)
    lines.append(f"{n_pass}/{len(reports)} models passed")
    return "\n".join(lines)
