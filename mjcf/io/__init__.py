"""The files the suite writes and reads: one atomic writer (temporary name, fsync, rename),
and bounded, non-blocking reads of regular files.

- `atomic`: The one place files are written: a temporary file beside the target, then a rename.
- `bounded_read`: Reading the suite's input files without hanging or exhausting memory.
"""

__all__ = [
    "atomic",
    "bounded_read",
]
