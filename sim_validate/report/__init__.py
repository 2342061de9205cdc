"""What a person reads: the rerun recording (the one place that imports rerun), the PNG
plot (the one place that imports matplotlib), and the verdicts in words.

- `drawing`: The mechanism as drawn in a recording: the model's own frames at subsampled states.
- `plotter`: The PNG plotter: one image per model for CI systems that show images, read at a
  glance.
- `recorder`: The rerun recorder: one .rrd per model, written in columns, opening laid out.
- `recorder_layout`: The default blueprint of a recording: how the viewer lays out a model's
  scenarios.
- `verdict_view`: A model's verdicts as a person reads them in a recording or a PNG: per
  scenario, in words.
"""

__all__ = [
    "drawing",
    "plotter",
    "recorder",
    "recorder_layout",
    "verdict_view",
]
