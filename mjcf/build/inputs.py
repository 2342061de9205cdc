"""A chain of mobility above one: the servos of its other inputs, and its metadata as
recognition finds it in the built model, one `chain:NAME:` chain per input.

The builder lays out the whole mechanism from the kind's analytic chain (one input driven,
the others held at their initial values) and servos its first input; the kind's record
adds the other inputs' servos (`five_bar_servos`). The model is then read back by
`mjcf.recognition.recognise`, as `check` reads any model: each input's chain, judged with
the others held, is what the metadata declares, so there is one metadata writer and the
model says exactly what `check` will judge. Each other servo's gains come from its own
recognised chain (`mjcf.build.servo`), as the first input's come from the kind's chain.
"""

from __future__ import annotations

import math
from typing import Any

import mujoco

from analytic.errors import ParameterError
from analytic.five_bar import FiveBar, other_input
from mjcf.build.servo import ServoGains, holding_timestep, servo_gains
from mjcf.build.strokes import stroke_around
from mjcf.metadata import ModelMetadata

RIGHT_SERVO = "right_servo"


def _add_servo(spec: mujoco.MjSpec, name: str, joint: str, stroke: tuple[float, float]) -> None:
    """A position servo on `joint` (qpos = the analytic value: the builder's joints have
    offset 0), its gains set later from its recognised chain (`recognised_chains`)."""
    act = spec.add_actuator(name=name, target=joint, trntype=mujoco.mjtTrn.mjTRN_JOINT)
    act.set_to_position(kp=1.0, kv=0.0)
    act.ctrlrange = list(stroke)
    act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE


def five_bar_servos(spec: mujoco.MjSpec, chain: FiveBar, *, branch: Any, x0: float) -> None:
    """The right crank's servo, its stroke centred on the held theta5 within the
    singularity-free interval of the right crank's own chain (the left crank held at x0:
    `analytic.five_bar.other_input`, whose input is pi - theta5)."""
    mirrored, b = other_input(chain, x0, branch=branch)
    try:
        lo, hi = stroke_around(mirrored, branch=b, x0=math.pi - chain.theta5)
    except ParameterError as exc:
        raise ParameterError(
            f"five-bar: the right crank cannot be driven from theta5 = {chain.theta5:.6g} rad "
            f"with the left crank at {x0:.6g} rad ({exc}); change theta5"
        ) from exc
    _add_servo(spec, RIGHT_SERVO, "right_crank_hinge", (math.pi - hi, math.pi - lo))


def annotated(
    spec: mujoco.MjSpec, first_actuator: str
) -> tuple[mujoco.MjSpec, dict[str, ModelMetadata]]:
    """`spec` as `mjcf.recognition.annotate` writes it (the sites its metadata names added,
    each input's chain as recognition finds it written as metadata), and those chains by
    name; the gains of every servo but `first_actuator` (the builder's own, already set)
    set from its chain first. ParameterError if recognition does not find one chain per
    servo."""
    from mjcf.recognition.annotate import annotated_spec
    from mjcf.recognition.recognise import recognise

    rec = recognise(spec, path=spec.modelname)
    servos = [a.name for a in spec.actuators]
    found = {c.metadata.actuator for c in rec.chains}
    if sorted(found) != sorted(servos):
        raise ParameterError(
            f"the {spec.modelname} model's inputs ({', '.join(servos)}) are not each one chain "
            f"as recognition finds them ({', '.join(sorted(found)) or 'none'}): a builder fault"
        )
    model = rec.model
    for c in rec.chains:
        if c.metadata.actuator == first_actuator:
            continue
        gains: ServoGains = servo_gains(model, c.metadata, c.chain, c.metadata.stroke)
        dt = float(model.opt.timestep)
        if holding_timestep(gains, dt) < dt:
            # As the builder does for the first servo: a smaller step (the gains already
            # set stay stable at it), the closures' impedance per step kept.
            from mjcf.build.builder import set_timestep

            set_timestep(rec.spec, holding_timestep(gains, dt))
            model = rec.spec.compile()
            gains = servo_gains(model, c.metadata, c.chain, c.metadata.stroke)
        # On the recognised copy, which annotated_spec copies: the gains are no part of
        # what recognition reads (the stroke is the ctrlrange, unchanged).
        act = rec.spec.actuator(c.metadata.actuator)
        act.set_to_position(kp=float(f"{gains.kp:.2g}"), kv=float(f"{gains.kv:.2g}"))
    return annotated_spec(rec), {c.name: c.metadata for c in rec.chains}
