"""Command-line values parsed strictly, and messages that stay readable.

Python's `float` accepts `0_5` (as 5), `inf`, `nan`, `infinity`, surrounding blanks and
non-ASCII digits, and `int` accepts `1_000` and `٣`: on a command line each of those is a
typo more often than a wish, so the types here accept plain decimal notation only
(`0.5`, `-4e-2`, `.5`, `12`) and finite values only. Messages echo what was given, but never
more than MAX_SHOWN characters of one argument (a 5 MB argument is not printed whole).
"""

from __future__ import annotations

import argparse
import math
import os
import re
import sys
from pathlib import Path

# Plain decimal notation, ASCII digits only: an optional sign, digits with an optional
# fraction (or a bare fraction), an optional exponent. No underscores, blanks, inf, nan.
_DECIMAL = re.compile(r"[+-]?([0-9]+(\.[0-9]*)?|\.[0-9]+)([eE][+-]?[0-9]+)?")
_INTEGER = re.compile(r"[+-]?[0-9]+")
# A negative number in that notation: a value, never an option (see cli._Parser).
NEGATIVE_NUMBER = re.compile(r"^-([0-9]+(\.[0-9]*)?|\.[0-9]+)([eE][+-]?[0-9]+)?$")

# Characters of one argument echoed in a message; longer ones are cut with their length
# said. 120 keeps a long path readable; a message stays one terminal line or two.
MAX_SHOWN = 120

# Characters of a whole message (a list of many long names is cut here).
MAX_MESSAGE = 2000


def shown(text: str) -> str:
    """`text` quoted for a message, cut to MAX_SHOWN characters (its length said)."""
    if len(text) <= MAX_SHOWN:
        return repr(text)
    return f"{text[: MAX_SHOWN - 20]!r}... ({len(text):,} characters)"


def bounded(message: str) -> str:
    """`message` with every blank-free run longer than MAX_SHOWN cut (saying its length),
    and the whole at most MAX_MESSAGE characters."""

    def cut(m: re.Match[str]) -> str:
        word = m.group(0)
        return f"{word[: MAX_SHOWN - 20]}...({len(word):,} characters)"

    message = re.sub(rf"\S{{{MAX_SHOWN + 1},}}", cut, message)
    if len(message) > MAX_MESSAGE:
        message = message[: MAX_MESSAGE - 30] + f"... ({len(message):,} characters)"
    return message


def finite_float(text: str) -> float:
    """A finite number in plain decimal notation; argparse.ArgumentTypeError otherwise."""
    try:
        value = float(text)
    except ValueError:
        value = 0.0  # not a number at all: said below
    if not math.isfinite(value):  # inf, nan, 1e999
        raise argparse.ArgumentTypeError(f"must be a finite number, got {shown(text)}")
    if not _DECIMAL.fullmatch(text):
        raise argparse.ArgumentTypeError(
            f"must be a number in decimal notation (like 0.5, -0.04 or 1e-3), got {shown(text)}"
        )
    return value


def integer(text: str) -> int:
    """An integer in plain decimal digits (an optional sign); ArgumentTypeError otherwise."""
    if not _INTEGER.fullmatch(text):
        raise argparse.ArgumentTypeError(f"must be a whole number like 1 or 20, got {shown(text)}")
    return int(text)


# Longest path a file system takes [bytes] (Linux PATH_MAX) and one component of it
# (NAME_MAX): a longer --out cannot be created, whatever is in it.
PATH_MAX, NAME_MAX = 4096, 255


def output_directory(text: str) -> Path:
    """An output directory: not empty (which would be the current directory, unasked),
    and a path the file system can hold; argparse.ArgumentTypeError otherwise."""
    if not text:
        raise argparse.ArgumentTypeError("an empty directory; give one, e.g. --out logs")
    raw = os.fsencode(text)
    if len(raw) >= PATH_MAX or any(len(part) > NAME_MAX for part in raw.split(b"/")):
        raise argparse.ArgumentTypeError(
            f"{shown(text)}: a path longer than the file system takes ({PATH_MAX} bytes, "
            f"{NAME_MAX} per name); choose a shorter one"
        )
    return Path(text)


def ascii_safe_streams() -> None:
    """Make stdout and stderr print what their encoding cannot hold as escapes (a model
    named `modèle` under PYTHONIOENCODING=ascii prints `mod\\xe8le`) instead of raising
    UnicodeEncodeError halfway through a run's output."""
    for stream in (sys.stdout, sys.stderr):
        reconfigure = getattr(stream, "reconfigure", None)
        if reconfigure is not None:
            reconfigure(errors="backslashreplace")
