"""The summary file as a file: its name, schema, size cap, and whether a document is one
the suite wrote. Light (no numpy, no MuJoCo) so that the supervisor's clean-up
(`sim_validate.runtime.recovery`) and the folder rule (`sim_validate.runtime.folder`) share it."""

from __future__ import annotations

from typing import Any

SUMMARY = "summary.json"
SCHEMA_VERSION = 1
OUTPUT_SUFFIXES = (".rrd", ".png")
# Largest summary read back [bytes]: one of the four bundled models is ~60 kB; a run of
# hundreds of models stays far below it.
MAX_SUMMARY_BYTES = 64 * 1024 * 1024


def is_own_summary(doc: Any) -> bool:
    """Whether `doc` is a summary the suite wrote: its schema, and its marker (the suite's
    version under `versions`), with a list of models."""
    return (
        isinstance(doc, dict)
        and doc.get("schema") == SCHEMA_VERSION
        and isinstance(doc.get("versions"), dict)
        and isinstance(doc["versions"].get("sim_validate"), str)
        and isinstance(doc.get("models"), list)
    )
