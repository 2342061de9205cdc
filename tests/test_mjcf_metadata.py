"""Metadata survives a write into `<custom>` fields, compile and save; set_pose writes
analytic poses that close the loops; the public API resolves."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from mjcf.build.xml_writer import to_xml
from mjcf.bundled import BUNDLED
from mjcf.errors import MetadataError
from mjcf.model.constraints import loop_residual, mobility, null_vector
from mjcf.model.custom_fields import REQUIRED_FIELDS, describe_fields, read_metadata, write_metadata
from mjcf.model.loader import load_model, load_spec, loaded_from_spec
from mjcf.model.measure import set_pose

NAMES = list(BUNDLED)


@pytest.mark.parametrize("name", NAMES)
def test_round_trip_through_xml(name: str) -> None:
    built = BUNDLED[name].build()
    model = mujoco.MjModel.from_xml_string(built.xml())
    assert read_metadata(model) == built.metadata
    # ... and through MuJoCo's own save of a compiled model (mj_saveLastXML's path)
    spec = mujoco.MjSpec.from_string(to_xml(built.spec))
    assert read_metadata(spec.compile()) == built.metadata


def test_branch_pair_and_units_are_typed() -> None:
    md = load_model(BUNDLED["excavator"].path).metadata
    assert md.branch == (1, -1)
    assert md.units["alpha"] == "rad" and md.units["out.l3"] == "m"
    assert md.joint_for("out.theta4").joint == md.output_joints[0]
    assert md.joint(md.input_joint).coordinate == "s"
    assert {lp.equality for lp in md.loops} == {"loop_Q", "loop_B"}


def test_writing_twice_is_refused() -> None:
    built = BUNDLED["four-bar"].build()
    with pytest.raises(MetadataError, match="already carries suite metadata"):
        write_metadata(built.spec, built.metadata)


def test_required_fields_are_described() -> None:
    text = describe_fields()
    for field, _ in REQUIRED_FIELDS:
        assert f"sim_validate:{field}:" in text


@pytest.mark.parametrize("name", NAMES)
def test_set_pose_closes_the_loops_along_the_stroke(name: str) -> None:
    loaded = load_model(BUNDLED[name].path)
    model, md = loaded.model, loaded.metadata
    chain = loaded.chain()
    data = mujoco.MjData(model)
    for x in np.linspace(*md.stroke, 7):
        set_pose(model, data, md, chain, x)
        assert loop_residual(data) < 1e-12
        assert mobility(model, data) == 1
        # The null vector's output/input ratio is the analytic Jacobian.
        n = null_vector(model, data)
        jac = chain.jacobian(x, branch=md.branch)
        qi = model.jnt_dofadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, md.input_joint)]
        out = md.joint(md.output_joints[0])
        qo = model.jnt_dofadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, out.joint)]
        assert n[qo] / n[qi] == pytest.approx(float(jac[out.coordinate]), rel=1e-9)


def test_load_spec_lets_a_caller_add_a_motor() -> None:
    spec = load_spec(BUNDLED["cylinder-crank"].path)
    spec.add_actuator(name="crank_motor", target="crank_hinge", trntype=mujoco.mjtTrn.mjTRN_JOINT)
    loaded = loaded_from_spec(spec)
    assert loaded.model.nu == 2
    assert loaded.metadata.actuator == "cylinder"
