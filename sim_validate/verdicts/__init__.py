"""The verdicts: geometry, kinematics, coupling, dynamics and dead-centre, why one failed, and the
pipeline that asks them of prepared models.

- `coupling`: The coupling verdict: do chains coupled through their inputs move as one
  mechanism?
- `dead_centre`: The dead-centre scenario: the cylinder crank driven by its crank through theta2
  = pi.
- `diagnose`: Why a verdict failed: the causes, each with what it means and what to change, and
  the direct measurement that tells a soft closure from integration error.
- `dynamics`: The dynamics verdict: does MuJoCo move the model the way J says, over the planned
  stroke?
- `geometry`: The geometry verdict: is the model the mechanism its metadata declares?
- `kinematics`: The kinematics verdict: does the model's constraint admit the analytic motion?
- `pipeline`: The pipeline core: prepared models and a scenario in, verdicts out.
- `verdict`: A verdict: one question asked of a model, its measured error against its tolerance.
"""

__all__ = [
    "coupling",
    "dead_centre",
    "diagnose",
    "dynamics",
    "geometry",
    "kinematics",
    "pipeline",
    "verdict",
]
