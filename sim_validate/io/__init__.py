"""Process plumbing: the supervisor that owns signals and clean-up, one run per folder
(the lock), and MuJoCo's warnings routed into the suite's messages.

- `lock`: One run at a time per output folder.
- `mujoco_warnings`: MuJoCo's warnings, routed into the suite's own messages.
- `resources`: Whether an error means memory or threads ran out (`ulimit -v`), and the one line
  that says so.
- `scratch`: A command's scratch directory for what the libraries it uses cache on their own
  (matplotlib's fonts), removed when the command ends.
- `supervisor`: The command's process design: a small supervisor owns the signals and the clean-
  up, and the work runs in a child process.
"""

__all__ = [
    "lock",
    "mujoco_warnings",
    "resources",
    "scratch",
    "supervisor",
]
