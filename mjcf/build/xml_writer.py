"""MJCF text from a spec: every number at full precision, and comments where MuJoCo's
writer keeps none."""

from __future__ import annotations

import contextlib
import ctypes
import os
from collections.abc import Iterator
from pathlib import Path

import mujoco

from mjcf.errors import ModelError

# --- full-precision XML ------------------------------------------------------------


@contextlib.contextmanager
def _full_precision() -> Iterator[None]:
    """MuJoCo's XML writer prints 6 significant digits, which would open a closed loop by
    ~1e-7 m. libmujoco exports a (private, thread-local) setter for the precision its own
    tests use; set it to 17 digits (a double round-trips) around `to_xml`."""
    path = Path(mujoco.__file__).parent
    libs = sorted(path.glob("libmujoco.so*")) + sorted(path.glob("libmujoco*.dylib"))
    libs += sorted(path.glob("mujoco*.dll"))
    try:
        lib = ctypes.CDLL(os.fspath(libs[0]))
        get, set_ = lib._mjPRIVATE__get_xml_precision, lib._mjPRIVATE__set_xml_precision
    except (IndexError, OSError, AttributeError) as exc:
        raise ModelError(
            f"cannot write full-precision XML with mujoco {mujoco.__version__} "
            f"(no _mjPRIVATE__set_xml_precision in {libs or path}): {exc}; "
            f"use mujoco 4.0.x as pinned in pyproject.toml"
        ) from exc
    get.restype = ctypes.c_int
    old = get()
    set_(ctypes.c_int(17))
    try:
        yield
    finally:
        set_(ctypes.c_int(old))


def to_xml(spec: mujoco.MjSpec, comments: dict[tuple[str, str], str] | None = None) -> str:
    """The spec's MJCF text with every number at full precision, and `comments`
    ((tag, name) -> text) inserted as `<!-- ... -->` lines before the element `<tag
    name="name" ...>`. MjSpec keeps only a model-level comment, so this insertion is the
    one edit made to MuJoCo's output; nothing else in the XML is touched."""
    spec.compile()
    with _full_precision():
        xml = spec.to_xml()
    out: list[str] = []
    for line in xml.splitlines(keepends=True):
        stripped = line.lstrip()
        for (tag, name), text in (comments or {}).items():
            if stripped.startswith(f'<{tag} name="{name}"'):
                indent = line[: len(line) - len(stripped)]
                out.extend(f"{indent}<!-- {t} -->\n" for t in text.split("\n"))
        out.append(line)
    return "".join(out)
