"""Output names: a model's or a chain's name turned into one safe file-name component.

Names come from the models (a file's stem, a body's name: `x/../../sentinel/pwn`, `bo/om`,
`.hidden`, 300 characters), and each names a model's `NAME.rrd` and `NAME.png` in the
output folder. `output_name` keeps letters and digits (any script: `kurbel-é`), `-`, `_`, `+` and
inner dots, turns anything else (`/`, blanks, control and format characters, symbols)
into `_`, drops leading dots (a hidden file would escape clean-up and listing) and cuts a
long name to `MAX_NAME` bytes of UTF-8 with a hash of the whole, so the file and its
temporary name fit NAME_MAX (255 bytes). `distinct_output_names` refuses
(UsageError, exit 2, before anything is simulated) two subjects that would share a file.
"""

from __future__ import annotations

import hashlib
import re
from collections.abc import Sequence

from sim_validate.cli.arguments import shown
from sim_validate.errors import UsageError

# Longest output name [bytes of UTF-8]: with ".rrd" and the temporary-name marker of
# mjcf.io.atomic (~30 bytes) a name of 100 bytes stays far inside NAME_MAX.
MAX_NAME = 100
_KEPT = "._+-"
_HASH_DIGITS = 8


def _size(text: str) -> int:
    return len(text.encode("utf-8", "surrogatepass"))


def output_name(name: str) -> str:
    """`name` as one path component that names a visible file (see the module docstring)."""
    safe = "".join(c if c.isalnum() or c in _KEPT else "_" for c in name).lstrip(".")
    safe = re.sub(r"\.{2,}", "_", safe)  # no "..", and no name that is dots only
    if not safe:
        safe = "model"
    if _size(safe) > MAX_NAME:
        digest = hashlib.blake2b(name.encode("utf-8", "surrogatepass"), digest_size=4)
        safe = safe[:MAX_NAME]  # a character is at least one byte: cut first, then trim
        while _size(safe) > MAX_NAME - _HASH_DIGITS - 1:
            safe = safe[:-1]
        safe = f"{safe}-{digest.hexdigest()}"
    return safe


def distinct_output_names(names: Sequence[str]) -> list[str]:
    """The output name of each of `names`, in order; UsageError if two of them would share
    a file (compared case-insensitively: a case-insensitive file system merges them)."""
    safe = [output_name(n) for n in names]
    first: dict[str, int] = {}
    for i, s in enumerate(safe):
        j = first.setdefault(s.casefold(), i)
        if j != i:
            raise UsageError(
                f"two models would write the same outputs {shown(s + '.rrd')}: "
                f"{shown(names[j])} and {shown(names[i])}; run them separately with "
                "different --out directories, or rename one"
            )
    return safe
