"""The stroke of a recognised chain's input: what the model itself says it may travel.

In order: a position-like actuator's ctrlrange (ctrl is the input's target: `position`,
or `general` with an affine bias -kp * length), an `intvelocity` actuator's actrange, the
input joint's range; else, as `mjcf.builder.default_stroke` does, the singularity-free
interval of the input range holding the initial input (`mjcf.strokes.free_intervals`),
kept STROKE_CLEARANCE of the range clear of its ends, a rotary one clamped about the
initial input to MAX_ROTARY_STROKE. Each is converted to
analytic units (analytic = sign * qpos + offset) and clipped to the chain's assembly range.
"""

from __future__ import annotations

from typing import Any

import mujoco

from mjcf.metadata import JointMap
from mjcf.strokes import STROKE_CLEARANCE, clamp_rotary, free_intervals

# ctrl is a position target when the bias cancels the gain on the actuator length:
# biasprm[1] = -gainprm[0], equal to the digits a hand-written model carries.
POSITION_LIKE_TOL = 1e-9


def _qpos_range(
    model: mujoco.MjModel, act: int, joint: int
) -> tuple[tuple[float, float], str] | None:
    if act >= 0:
        gear = float(model.actuator_gear[act, 0]) or 1.0
        kp, bias = float(model.actuator_gainprm[act, 0]), float(model.actuator_biasprm[act, 1])
        affine = int(model.actuator_biastype[act]) == int(mujoco.mjtBias.mjBIAS_AFFINE)
        position = affine and kp != 0 and abs(kp + bias) <= POSITION_LIKE_TOL * abs(kp)
        dyn = int(model.actuator_dyntype[act])
        lo, hi = (float(v) for v in model.actuator_ctrlrange[act])
        if (
            position
            and dyn == int(mujoco.mjtDyn.mjDYN_NONE)
            and model.actuator_ctrllimited[act]
            and lo < hi
        ):
            return (lo / gear, hi / gear), "the actuator's ctrlrange"
        lo, hi = (float(v) for v in model.actuator_actrange[act])
        if (
            position
            and dyn == int(mujoco.mjtDyn.mjDYN_INTEGRATOR)
            and model.actuator_actlimited[act]
            and lo < hi
        ):
            return (lo / gear, hi / gear), "the actuator's actrange"
    lo, hi = (float(v) for v in model.jnt_range[joint])
    if model.jnt_limited[joint] and lo < hi:
        return (lo, hi), "the input joint's range"
    return None


def input_stroke(
    model: mujoco.MjModel, found: Any, input_map: JointMap, act: int
) -> tuple[tuple[float, float], list[str]]:
    """(stroke [analytic units], notes in words) for a classified chain (module docstring)."""
    chain, branch, x0 = found.chain, found.branch, found.initial_input
    r_lo, r_hi = chain.input_range(branch=branch)
    notes: list[str] = []
    got = _qpos_range(model, act, found.input_joint)
    if got is not None:
        (q_lo, q_hi), source = got
        a, b = sorted(input_map.sign * q + input_map.offset for q in (q_lo, q_hi))
        if a < r_lo or b > r_hi:
            notes.append(
                f"the stroke [{a:.6g}, {b:.6g}] from {source} leaves the chain's input range "
                f"[{r_lo:.6g}, {r_hi:.6g}]: clipped to it"
            )
            a, b = max(a, r_lo), min(b, r_hi)
        if not a <= x0 <= b:  # the suite's metadata needs the initial pose in the stroke
            notes.append(
                f"the initial input {x0:.6g} lies outside the stroke [{a:.6g}, {b:.6g}] from "
                f"{source}: the stroke is widened to hold it"
            )
            a, b = min(a, x0), max(b, x0)
        return (a, b), notes
    margin = STROKE_CLEARANCE * (r_hi - r_lo)
    intervals = free_intervals(chain, branch)
    gap = next(((a, b) for a, b in intervals if a <= x0 <= b), (r_lo, r_hi))
    a, b = min(gap[0] + margin, x0), max(gap[1] - margin, x0)
    c, d = clamp_rotary(chain, (a, b))
    if d - c < b - a:  # shortened: about the initial input, kept inside [a, b]
        c = min(max(a, x0 - (d - c) / 2), b - (d - c))
        a, b = c, c + (d - c)
    notes.append(
        "no actuator ctrlrange or joint range limits the input: the stroke is the "
        "singularity-free interval around the initial input"
    )
    return (float(a), float(b)), notes
