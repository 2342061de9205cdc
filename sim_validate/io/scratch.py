"""A command's scratch directory for what the libraries it uses cache on their own.

Left to itself, matplotlib (imported by the plot writer) writes its font cache into
`~/.cache/matplotlib` and creates `~/.config/matplotlib` (measured with a fresh HOME): a
run would write outside the folder it was given. A command therefore points matplotlib at
a temporary directory of its own (`MPLCONFIGDIR`, inherited by the output workers it
forks) and removes it when it ends; the supervisor removes it after a kill (the work
process notes it, `sim_validate.io.supervisor`). A user's own `MPLCONFIGDIR` is left as
it is: writing there is what that user asked for.

The price is the font cache built once per command: ~0.4 s CPU on the plot worker
(measured with the 22 fonts here), while the first model simulates.
"""

from __future__ import annotations

import contextlib
import logging
import os
import shutil
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path

# The scratch directory's name starts so: the clean-up after a kill removes only such.
PREFIX = "sim-validate-scratch-"
MATPLOTLIB_DIR = "MPLCONFIGDIR"


@contextlib.contextmanager
def library_scratch(note: Callable[[dict[str, str]], None] | None = None) -> Iterator[None]:
    """Within the block, matplotlib caches into a temporary directory removed at its end
    (`note` is told of it first, so that a supervisor can remove it after a kill)."""
    if os.environ.get(MATPLOTLIB_DIR):
        yield
        return
    try:
        path = tempfile.mkdtemp(prefix=PREFIX)
    except OSError:  # no temporary directory: matplotlib falls back on its own
        yield
        return
    if note is not None:
        note({"scratch": path})
    os.environ[MATPLOTLIB_DIR] = path
    # A fresh cache is built every command: its "building the font cache" notice is no
    # news to the user, and would come in the middle of the table.
    logging.getLogger("matplotlib.font_manager").setLevel(logging.ERROR)
    try:
        yield
    finally:
        os.environ.pop(MATPLOTLIB_DIR, None)
        remove_scratch(Path(path))


def remove_scratch(path: Path) -> None:
    """Remove `path` if it is a scratch directory of this module's (by its name, in the
    temporary directory): never anything else, whatever a note says."""
    if not path.name.startswith(PREFIX) or path.parent != Path(tempfile.gettempdir()):
        return
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path, ignore_errors=True)
