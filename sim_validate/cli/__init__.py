"""The command line: a thin face over the Python API (parse, call, print, exit code).

- `arguments`: Command-line values parsed strictly, and messages that stay readable.
- `commands`: The commands: parses the command line, calls the Python API, prints, maps outcomes
  to exit codes (`sim_validate.cli.main` is the entry point that runs them under the
  supervisor).
- `main`: The `sim-validate` command's entry point.
- `new`: `sim-validate new KIND`: write a new model of a known kind from its parameters.
- `run`: `sim-validate run` and `check`: validate models, print the table (its order of
  convergence explained under it) and what is wrong, compare with or write the baseline, and end
  by naming the files written.
- `stream`: The table of `run` and `check`, printed as the run goes (each model's rows as it is
  judged, MuJoCo's warnings beside it, a progress bar on a terminal).
"""

__all__ = [
    "arguments",
    "commands",
    "main",
    "new",
    "run",
    "stream",
]
