"""Chains coupled through their inputs: a joint equality (a gripper's mimic) whose two
joints are the inputs of two recognised chains makes them one mechanism, the follower's
input moving with the leader's as `analytic.coupling.PolynomialCoupling` says.

`coupled_chains(model, chains)` finds, for each leader chain, the chains its input leads
(`Coupled`); `coupled_jacobian` composes a follower's Jacobian with the coupling, so that
the report carries the mechanism's Jacobian from the one driven input to every joint of
the coupled chains (`--json`: a chain's `coupled`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import mujoco

from analytic.chain import Chain
from analytic.coupling import PolynomialCoupling
from mjcf.metadata import ModelMetadata
from mjcf.model.measure import joint_jacobian
from mjcf.recognition.tree import name_of


@dataclass(frozen=True)
class Coupled:
    """A chain whose input follows the leader chain's input through a joint equality."""

    equality: str
    chain: str  # the follower chain's name
    joint: str  # its input joint
    coupling: PolynomialCoupling  # q_b - q_b0 as a polynomial of q_a - q_a0


def coupled_chains(
    model: mujoco.MjModel, inputs: dict[str, str], equalities: list[int]
) -> dict[str, list[Coupled]]:
    """Leader chain name -> the chains its input leads, from the joint `equalities` of
    `model` whose joint1 (the follower) and joint2 (the leader) are inputs of chains
    (`inputs`: input joint -> chain name). A joint equality with one joint (a joint held
    to a polynomial constant) or on other joints couples no two chains' inputs."""
    out: dict[str, list[Coupled]] = {}
    for e in equalities:
        if int(model.eq_type[e]) != int(mujoco.mjtEq.mjEQ_JOINT) or int(model.eq_obj2id[e]) < 0:
            continue
        follower, leader = (
            name_of(model, mujoco.mjtObj.mjOBJ_JOINT, int(i))
            for i in (model.eq_obj1id[e], model.eq_obj2id[e])
        )
        if follower not in inputs or leader not in inputs:
            continue
        coupling = PolynomialCoupling(tuple(float(c) for c in model.eq_data[e][:5]))
        name = name_of(model, mujoco.mjtObj.mjOBJ_EQUALITY, e)
        out.setdefault(inputs[leader], []).append(
            Coupled(name, inputs[follower], follower, coupling)
        )
    return out


def coupled_jacobian(
    follower: ModelMetadata, chain: Chain[Any], coupling: PolynomialCoupling, leader_joint: str
) -> dict[str, Any] | None:
    """d qpos(follower joints) / d qpos(leader input) at the initial pose: the follower's
    own Jacobian (`mjcf.model.measure.joint_jacobian`) times the coupling's rate at qpos0,
    its input joint first; None at a singular pose of the follower."""
    own = joint_jacobian(follower, chain)
    if own is None:
        return None
    rate = float(coupling.rate(0.0))
    return {
        "inputs": [leader_joint],
        "outputs": [follower.input_joint, *own["outputs"]],
        "matrix": [[rate], *[[row[0] * rate] for row in own["matrix"]]],
        "at": own["at"],
    }
