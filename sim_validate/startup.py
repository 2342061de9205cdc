"""The command's first lines: run before anything heavy is imported.

A signal in the first few hundred milliseconds of `sim-validate` (Python importing numpy,
MuJoCo, the suite) once printed a KeyboardInterrupt traceback from inside an import.
Nothing has been written that early, so SIGINT and SIGTERM simply end the process with the
exit code a later signal gives (130 / 143); `cli.main` installs the handlers that unwind
and clean up once it runs. Only Python's own start-up, before the first line of the suite
(~20-40 ms here), is out of reach.

Installed only when the process is the command (`python -m sim_validate.cli`, whose
package is imported while `sys.argv[0]` is still "-m", or the `sim-validate` script),
never when a program imports the suite as a library.
"""

from __future__ import annotations

import os
import signal
import sys


def _exit_now(signum: int, frame: object) -> None:
    os._exit(128 + signum)


def is_command() -> bool:
    """Whether this process is the `sim-validate` command (see the module docstring)."""
    first = sys.argv[0] if sys.argv else ""
    return first == "-m" or os.path.basename(first) == "sim-validate"


def prepare_command() -> None:
    """Early signal handlers, and no OpenGL: the command never renders, and without
    MUJOCO_GL=disable `import mujoco` imports glfw, which probes its library in a child
    `python -c` process (~45 ms; killed with its parent, that child printed a
    BrokenPipeError traceback on the command's stderr)."""
    signal.signal(signal.SIGINT, _exit_now)
    signal.signal(signal.SIGTERM, _exit_now)
    os.environ.setdefault("MUJOCO_GL", "disable")
