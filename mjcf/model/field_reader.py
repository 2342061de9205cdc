"""Typed access to a model's suite `<custom>` fields (prefix stripped), each error naming
the field, what was found and what is required. The layout is `mjcf.model.custom_fields`'."""

from __future__ import annotations

import numpy as np

from mjcf.errors import MetadataError

PREFIX = "sim_validate:"  # every suite field's name starts with it


class FieldReader:
    """Typed access to the fields, each error naming the field, what was found and what is
    required."""

    def __init__(self, numerics: dict[str, np.ndarray], texts: dict[str, str]) -> None:
        self.numerics = numerics
        self.texts = texts

    def _missing(self, name: str, kind: str, need: str) -> MetadataError:
        if kind == "numeric" and name in self.texts:
            found = f"a <text> {self.texts[name]!r}"
        elif kind == "text" and name in self.numerics:
            found = f"a <numeric> {self.numerics[name].tolist()}"
        else:
            return MetadataError(
                f"metadata field {PREFIX}{name} is missing; add <{kind} "
                f'name="{PREFIX}{name}" .../> holding {need}'
            )
        return MetadataError(
            f"metadata field {PREFIX}{name} must be a <{kind}> holding {need}, found {found}"
        )

    def numeric(self, name: str, size: int | tuple[int, ...], need: str) -> np.ndarray:
        if name not in self.numerics:
            raise self._missing(name, "numeric", need)
        value = self.numerics[name]
        sizes = (size,) if isinstance(size, int) else size
        if value.size not in sizes:
            raise MetadataError(
                f"metadata field {PREFIX}{name} must hold {' or '.join(map(str, sizes))} "
                f"value(s) ({need}), found {value.size}: {value.tolist()}"
            )
        if not np.all(np.isfinite(value)):
            raise MetadataError(
                f"metadata field {PREFIX}{name} must be finite ({need}), found {value.tolist()}"
            )
        return value

    def scalar(self, name: str, need: str) -> float:
        return float(self.numeric(name, 1, need)[0])

    def text(self, name: str, need: str) -> str:
        if name not in self.texts:
            raise self._missing(name, "text", need)
        return self.texts[name].strip()

    def pairs(
        self, name: str, keys: tuple[str, ...], need: str, optional: tuple[str, ...] = ()
    ) -> dict[str, str]:
        """A text field of `key=value` words with exactly `keys` (and any of `optional`)."""
        raw = self.text(name, need)
        out: dict[str, str] = {}
        for word in raw.split():
            key, eq, value = word.partition("=")
            if not eq or key not in keys + optional or key in out:
                break
            out[key] = value
        else:
            if set(out) - set(optional) == set(keys):
                return out
        raise MetadataError(
            f"metadata field {PREFIX}{name} must read {need}, found {raw!r}; "
            f"it needs each of {', '.join(k + '=' for k in keys)} exactly once"
        )

    def family(self, prefix: str) -> list[str]:
        """Item names of a family (`parameter:`...), in model order, numerics then texts."""
        seen = [n for n in [*self.numerics, *self.texts] if n.startswith(prefix)]
        return list(dict.fromkeys(n[len(prefix) :] for n in seen))
