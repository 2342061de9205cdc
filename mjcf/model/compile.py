"""MuJoCo's compiler with its errors in the suite's hierarchy.

`MjSpec.compile()` raises a bare ValueError whose text is MuJoCo's message (often two
lines, with the element and its line number); every caller wants it as a one-line
`ModelCompileError` naming the model.
"""

from __future__ import annotations

import mujoco

from mjcf.errors import ModelCompileError

__all__ = ["compile_error", "compile_spec"]


def compile_error(exc: ValueError, where: str) -> ModelCompileError:
    """MuJoCo's compile error `exc` as one line naming the model `where`."""
    return ModelCompileError(f"MuJoCo cannot compile {where}: {' '.join(str(exc).split())}")


def compile_spec(spec: mujoco.MjSpec, where: str) -> mujoco.MjModel:
    """`spec` compiled; MuJoCo's error as a ModelCompileError naming `where` (e.g. the
    file's path in quotes, or "the four-bar model of these parameters")."""
    try:
        return spec.compile()
    except ValueError as exc:
        raise compile_error(exc, where) from exc
