"""A run over several models: safe output names, outputs written beside the simulation,
the output folder and its summary, the clean-up after a kill, and the budget checked
before anything is allocated.

- `budget`: The work a request asks for, bounded before anything is allocated.
- `events`: What a run tells its caller as it goes (each model as it is judged, with MuJoCo's
  warnings), so that a command can stream its table.
- `folder`: The output-folder rule: `summary.json` describes exactly the suite's files in its
  folder.
- `outputs`: Writing a run's recordings and plots beside the simulation, on the second core.
- `recovery`: Putting an output folder right after the process that wrote it was killed.
- `runner`: A run over several models: resolve names and paths, validate each, write the
  summary.
- `safe_names`: Output names: a model's or a chain's name turned into one safe file-name
  component.
- `summary`: `summary.json`: the machine-readable result of a run, and its human table.
- `summary_file`: The summary file as a file: its name, schema, size cap, and whether a document
  is one the suite wrote.
"""

__all__ = [
    "budget",
    "events",
    "folder",
    "outputs",
    "recovery",
    "runner",
    "safe_names",
    "summary",
    "summary_file",
]
