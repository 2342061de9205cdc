"""The harness: a model prepared for judging, its drive planned and applied, MuJoCo
stepped once, and the simulated rates paired with J(x) * xdot.

- `compare`: The comparison: simulated output rates against J(x) * xdot, sample by sample.
- `drive`: How the harness moves a model's input along a plan: through the model's own actuator
  where it can follow one, else through a servo the harness adds for the run.
- `found`: From a model file to the subjects the pipeline judges: the chain its metadata
  declares, or every chain found in it when it declares none (or several).
- `instrument`: Position sensors added to a model so that the C stepping loop records where its
  loop sites are.
- `plan`: The drive planned from the output: the lecture's inverse problem, done for real.
- `scenario`: The scenario: how a model is driven, for how long, at which step.
- `simulate`: The one place that steps MuJoCo: a precomputed control sequence in, state arrays
  out.
- `singular`: The singular neighbourhoods of a chain: where its rates are not judged, how its
  analytic poses are sampled clear of them, and how its singular inputs are labelled in the
  outputs.
- `subject`: A model prepared for judging: compiled once with the harness's sensors, its chain
  mapping read and checked, and the checks that decide whether it can be judged at all.
- `trace`: What one simulated scenario leaves behind for the outputs: paired samples, as arrays.
"""

__all__ = [
    "compare",
    "drive",
    "found",
    "instrument",
    "plan",
    "scenario",
    "simulate",
    "singular",
    "subject",
    "trace",
]
