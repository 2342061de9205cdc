"""Recognising chains in models the suite did not build: the kinematic tree, its
loops, their kinds and parameters, and what was found in words.

- `annotate`: What `mjcf.recognition.recognise` found, in words, as JSON, held against declared
  metadata, and written into an annotated copy of the model.
- `classify`: Which analytic chain a loop (or two loops sharing a link) is, by topology alone,
  and its parameters measured in the chain's plane.
- `linkage`: A planar loop set that is none of the known kinds, handed to the general linkage
  (`analytic.linkage`): its graph read from the model, its mobility, and one chain per input.
- `couplings`: Chains coupled through their inputs (a mimic): which chain leads which, and
  the follower's Jacobian composed with the coupling.
- `loop_geometry`: A classified loop (or series of two) measured in its plane: the chain's
  parameters, its input at qpos0 and its branch, and each joint's coordinate, role and sign.
- `sites`: The sites added so that every loop and analytic point can be measured.
- `model_stroke`: The stroke of a recognised chain's input: what the model itself says it may
  travel.
- `recognise`: Recognise the closed chains of a model the suite did not build, from the model
  alone.
- `tree`: The kinematic tree of a compiled model, and the loops its connect equalities close.
"""

__all__ = [
    "annotate",
    "classify",
    "couplings",
    "linkage",
    "loop_geometry",
    "model_stroke",
    "recognise",
    "sites",
    "tree",
]
