"""Real models as their authors wrote them: geometry-only copies of MuJoCo Menagerie's
Robotiq 2F-85 (v4 layout), UFACTORY xArm7 gripper and Agility Cassie (tests/models/, the
source and commit named in each file). Every planar loop is recognised and its link
lengths equal pin-to-pin distances computed here independently, from `mj_kinematics`
anchors and connect points in the plane normal to the hinge axes; the grippers' two
four-bars, coupled by a mimic and one tendon actuator, pass geometry and kinematics;
Cassie's spatial loops (through a ball joint) are listed as not judged, and its foot
four-bars, which start at their limit angle, as refused by the pre-checks."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest

from analytic.coupling import PolynomialCoupling
from mjcf.model.constraints import loop_residual, mobility_and_null_vector
from mjcf.model.measure import pose_qpos
from mjcf.recognition.annotate import recognition_json
from mjcf.recognition.recognise import recognise
from sim_validate.harness.scenario import Scenario
from sim_validate.harness.subject import Subject
from sim_validate.validate import prepare_file, validate_file
from sim_validate.verdicts.coupling import coupling_verdict

MODELS = Path(__file__).parent / "models"

# [m]: recognised lengths against the pin-to-pin distances computed here. Measured: at
# most 2.8e-17 m (both are sums of the same anchors' round-off).
LENGTH_TOL = 1e-9

# Per model and chain (its primary output body): the four-bar's pins as written, each a
# joint (its anchor) or a connect (its body1 anchor): O2 the input hinge, A the crank's
# other pin, B the coupler-rocker pin, O4 the rocker's ground hinge.
PINS = {
    "robotiq_2f85_v4.xml": {
        side + "_spring_link": {
            "O2": ("joint", f"{side}_driver_joint"),
            "A": ("connect", 0 if side == "right" else 1),
            "B": ("joint", f"{side}_follower" + ("_joint" if side == "right" else "")),
            "O4": ("joint", f"{side}_spring_link_joint"),
        }
        for side in ("right", "left")
    },
    "ufactory_xarm7_hand.xml": {
        side + "_inner_knuckle": {
            "O2": ("joint", f"{side}_driver_joint"),
            "A": ("joint", f"{side}_finger_joint"),
            "B": ("connect", 0 if side == "right" else 1),
            "O4": ("joint", f"{side}_inner_knuckle_joint"),
        }
        for side in ("right", "left")
    },
    "agility_cassie.xml": {
        side + "-foot-crank": {
            "O2": ("joint", f"{side}-foot"),
            "A": ("connect", 0 if side == "left" else 2),
            "B": ("joint", f"{side}-plantar-rod"),
            "O4": ("joint", f"{side}-foot-crank"),
        }
        for side in ("left", "right")
    },
}


def _lengths(path: Path, pins: dict[str, tuple[str, object]]) -> dict[str, float]:
    """l1..l4 of a four-bar from the raw model at qpos0, in the plane normal to O2's axis."""
    model = mujoco.MjModel.from_xml_path(str(path))
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)

    def point(kind: str, what: object) -> np.ndarray:
        if kind == "joint":
            return np.array(data.xanchor[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, what)])
        eq = int(what)  # type: ignore[call-overload]
        body = int(model.eq_obj1id[eq])
        return data.xpos[body] + data.xmat[body].reshape(3, 3) @ model.eq_data[eq][:3]

    axis = data.xaxis[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, pins["O2"][1])]

    def dist(a: str, b: str) -> float:
        d = point(*pins[a]) - point(*pins[b])
        return float(np.linalg.norm(d - (d @ axis) * axis))

    return {
        "l1": dist("O2", "O4"),
        "l2": dist("O2", "A"),
        "l3": dist("A", "B"),
        "l4": dist("O4", "B"),
    }


@pytest.mark.parametrize("name", list(PINS))
def test_every_planar_loop_measures_as_its_pins(name: str) -> None:
    path = MODELS / name
    rec = recognise(mujoco.MjSpec.from_file(str(path)), path=str(path))
    assert {c.name for c in rec.chains} == set(PINS[name])
    for chain in rec.chains:
        assert chain.kind == "four-bar"
        expected = _lengths(path, PINS[name][chain.name])
        for key, value in expected.items():
            assert abs(chain.parameters[key] - value) <= LENGTH_TOL, (chain.name, key)
    spatial = [lp for lp in rec.loops if not lp.judged]
    assert all(lp.reason == "spatial" for lp in spatial)
    assert len(spatial) == (2 if name == "agility_cassie.xml" else 0)


DYNAMICS_AS_WRITTEN = {"robotiq_2f85_v4.xml": "compliance", "ufactory_xarm7_hand.xml": "tracking"}


@pytest.mark.parametrize("name", ["robotiq_2f85_v4.xml", "ufactory_xarm7_hand.xml"])
def test_coupled_gripper_four_bars_pass_geometry_and_kinematics(name: str) -> None:
    reports = validate_file(MODELS / name, drawing=False)
    assert len(reports) == 2
    for report in reports:
        assert report.verdicts["geometry"].passed, report.explain()
        assert report.verdicts["kinematics"].passed, report.explain()
        assert [lp["status"] for lp in report.loops] == ["judged", "judged"]
        coupling = report.verdicts.get("coupling")
        assert coupling is None or (coupling.passed and coupling.error <= COMPOSED_TOL)
        # As written: the 2F-85's closures are soft (solref 0.005 1: 1.28e-4, order 0.02);
        # the xArm7's frictionloss (1 N m per joint) holds it off the plan. The leader
        # (the chain whose input the mimic follows) also gets the coupling verdict.
        dynamics = report.verdicts["dynamics"]
        assert dynamics.cause == DYNAMICS_AS_WRITTEN[name], report.explain()
        if name == "ufactory_xarm7_hand.xml":
            # 3 N m on one chain's three joints, 6 N m on the leader's run (both chains)
            assert "dry friction (frictionloss) opposes" in " ".join(dynamics.findings)
    assert sum("coupling" in r.verdicts for r in reports) == 1
    assert "couples 'right_driver_joint' and 'left_driver_joint'" in reports[0].found or (
        "couples 'left_driver_joint' and 'right_driver_joint'" in reports[0].found
    )


# [rad]: a measured joint offset against the angle computed here from the anchors. Measured:
# 0 (both exact to round-off, ~1e-16); the analytic pose at the dead centre was 1.5e-8 off.
OFFSET_TOL = 1e-12


@pytest.mark.parametrize("side", ["left", "right"])
def test_cassie_foot_offsets_are_measured_at_its_dead_centre(side: str) -> None:
    """Cassie's zero pose lays each foot's plantar rod straight along its crank (coupler and
    rocker collinear: the input's dead centre, where the analytic pose is a square root of
    round-off, 1.5e-8 rad off). The joint maps come from the measured link angles instead:
    the plantar rod's offset is pi, as its anchors show."""
    path = MODELS / "agility_cassie.xml"
    model = mujoco.MjModel.from_xml_path(str(path))
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    jid = {
        n: mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in model_joint_names(model)
    }
    crank, rod = (data.xanchor[jid[f"{side}-{n}"]] for n in ("foot-crank", "plantar-rod"))
    eq = 0 if side == "left" else 2
    body = int(model.eq_obj1id[eq])
    connect = data.xpos[body] + data.xmat[body].reshape(3, 3) @ model.eq_data[eq][:3]
    axis = data.xaxis[jid[f"{side}-foot"]]
    rocker, coupler = rod - crank, rod - connect  # O4 -> B, A -> B
    measured = float(np.arctan2(np.cross(rocker, coupler) @ axis, rocker @ coupler))
    rec = recognise(mujoco.MjSpec.from_file(str(path)), path=str(path))
    joint = rec.chain(f"{side}-foot-crank").metadata.joint(f"{side}-plantar-rod")
    assert abs(abs(measured) - np.pi) <= OFFSET_TOL  # collinear, as written
    assert abs(abs(joint.offset) - abs(measured)) <= OFFSET_TOL


def model_joint_names(model: mujoco.MjModel) -> list[str]:
    return [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) or "" for j in range(model.njnt)]


def test_cassie_feet_are_judged_from_a_regular_pose() -> None:
    """Cassie's zero pose folds each foot linkage onto its limit angle (mobility 2 there):
    each foot four-bar is judged from the analytic pose 10 % into its stroke instead, the
    connects kept where MuJoCo's body form puts them at qpos0; the achilles loops, through
    a ball joint, are listed as spatial and not judged."""
    reports = validate_file(MODELS / "agility_cassie.xml", drawing=False)
    assert [r.name for r in reports] == [
        "agility-cassie-left-foot-crank",
        "agility-cassie-right-foot-crank",
    ]
    assert "judged from the analytic pose at input" in reports[0].found
    for report in reports:
        assert report.verdicts["geometry"].passed, report.explain()
        assert report.verdicts["kinematics"].passed, report.explain()
        # The feet's ranges hold the mirror assembly, not qpos0 (0 outside [-140, -30] deg):
        # lifted for the run, said so; the dynamics is then judged and fails as the model
        # is written, on its soft closures (solref 0.005 1: 0.036 of the rate, order 0.01).
        assert "does not hold its qpos0 0" in report.found
        assert report.verdicts["dynamics"].cause == "compliance", report.explain()
    assert sum(lp["status"] == "judged" for lp in reports[0].loops) == 2
    assert [lp["reason"] for lp in reports[0].loops if lp["status"] != "judged"] == [
        "spatial",
        "spatial",
    ]


# <equality> defaults stiffened as the compliance finding advises (direct solref -k -b,
# k dt^2 = 1.5, b dt = 0.5 at Cassie's dt = 0.5 ms): measured, dynamics error 2.3e-6.
STIFF_EQUALITY = '<equality solref="-6e6 -1000" solimp="0.9999 0.9999 0.001 0.5 2"/>'


def test_cassie_feet_with_stiff_closures_pass_dynamics(tmp_path: Path) -> None:
    """The compliance verdict measures the model, not the harness: the same feet with
    their connects stiffened pass dynamics."""
    text = (MODELS / "agility_cassie.xml").read_text()
    assert text.count('<equality solref="0.005 1"/>') == 1
    path = tmp_path / "cassie_stiff.xml"
    path.write_text(text.replace('<equality solref="0.005 1"/>', STIFF_EQUALITY))
    reports = validate_file(path, drawing=False)
    assert len(reports) == 2
    for report in reports:
        assert report.passed, report.explain()


# The grippers' two connects stiffened the same way at their dt = 2 ms (k dt^2 = 1.5,
# b dt = 0.5), and the xArm7's frictionloss removed: measured, dynamics 9.8e-7 (2F-85)
# and 8.8e-6 (xArm7).
STIFF_CONNECT = 'solref="-3.75e5 -250" solimp="0.9999 0.9999 0.001 0.5 2"'
GRIPPER_EDITS = {
    "robotiq_2f85_v4.xml": [('solimp="0.95 0.99 0.001" solref="0.005 1"/>', STIFF_CONNECT + "/>")],
    "ufactory_xarm7_hand.xml": [
        ('_inner_knuckle" solref="0.005 1"/>', '_inner_knuckle" ' + STIFF_CONNECT + "/>"),
        ('frictionloss="1"', 'frictionloss="0"'),
    ],
}


@pytest.mark.parametrize("name", list(GRIPPER_EDITS))
def test_grippers_stiffened_and_frictionless_pass_dynamics(name: str, tmp_path: Path) -> None:
    """The grippers' dynamics verdicts as written measure the models (soft closures, dry
    friction), not the harness: without those, each coupled four-bar passes."""
    text = (MODELS / name).read_text()
    for old, new in GRIPPER_EDITS[name]:
        assert old in text
        text = text.replace(old, new)
    path = tmp_path / name
    path.write_text(text)
    reports = validate_file(path, drawing=False)
    assert len(reports) == 2
    for report in reports:
        assert report.passed, report.explain()


# MuJoCo's null vector of a whole gripper (both loops and the mimic) against the prediction
# composed from each four-bar's analytic J and the coupling (rates per unit input rate,
# ratios of order 1). Measured: 4.7e-15 (2F-85) and 3.6e-15 (xArm7) over the stroke.
COMPOSED_TOL = 1e-12


@pytest.mark.parametrize("name", ["robotiq_2f85_v4.xml", "ufactory_xarm7_hand.xml"])
def test_coupled_four_bars_move_as_their_composed_jacobian(name: str) -> None:
    """The gripper as written is one mechanism of mobility one: its mimic q_b - q_b0 =
    c0 + c1 (q_a - q_a0) makes the second chain's input rate c1 times the first's, so
    every joint of the second moves at J_b(x_b) * dx_b/dx_a times the first's input rate.
    MuJoCo's admissible velocity (the null vector of all equality rows) at the analytic
    poses over the first chain's stroke is that composition."""
    path = MODELS / name
    rec = recognise(mujoco.MjSpec.from_file(str(path)), path=str(path))
    model, data = rec.model, mujoco.MjData(rec.model)
    (coupling,) = rec.couplings
    eq = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_EQUALITY, coupling)
    c0, c1, *higher = model.eq_data[eq][:5]
    assert c0 == 0.0 and not any(higher)  # a linear mimic
    joint_b, joint_a = (
        model.joint(int(i)).name for i in (model.eq_obj1id[eq], model.eq_obj2id[eq])
    )
    by_input = {c.metadata.input_joint: c for c in rec.chains}
    a, b = by_input[joint_a], by_input[joint_b]
    ma, mb = a.metadata, b.metadata
    map_a, map_b = ma.joint(joint_a), mb.joint(joint_b)
    dxb_dxa = map_b.sign * c1 * map_a.sign  # x = sign q + offset on each input
    worst = 0.0
    for xa in np.linspace(*ma.stroke, 7)[1:-1]:
        xb = mb.initial_input + dxb_dxa * (xa - ma.initial_input)
        data.qpos[:] = model.qpos0
        for md, chain, x in ((ma, a.chain, xa), (mb, b.chain, xb)):
            adr, q = pose_qpos(model, md, chain, x)
            data.qpos[adr] = q
        mujoco.mj_forward(model, data)
        assert loop_residual(data) <= LENGTH_TOL  # both loops and the mimic hold there
        mob, null = mobility_and_null_vector(model, data)
        assert mob == 1
        dof = {
            j.joint: int(model.jnt_dofadr[model.joint(j.joint).id])
            for j in (*ma.joints, *mb.joints)
        }
        null = null / null[dof[joint_a]] * map_a.sign  # per unit rate of x_a
        for md, chain, x, scale in ((ma, a.chain, xa, 1.0), (mb, b.chain, xb, dxb_dxa)):
            jac = {k: float(v) for k, v in chain.jacobian(x, branch=md.branch).items()}
            jac[chain.input_name], jac[""] = 1.0, 0.0
            for j in md.joints:
                predicted = j.sign * (jac[j.coordinate] - jac[j.relative_to]) * scale
                worst = max(worst, abs(null[dof[j.joint]] - predicted))
    assert worst <= COMPOSED_TOL, worst


@pytest.mark.parametrize("name", ["robotiq_2f85_v4.xml", "ufactory_xarm7_hand.xml"])
def test_coupled_jacobian_in_the_json_is_the_models(name: str) -> None:
    """The leader chain's `coupled` entry (what `check --json` reports) gives the follower
    chain's joints per unit rate of the leader's input at qpos0: MuJoCo's null vector of the
    whole gripper as written (both loops and the mimic) there."""
    path = MODELS / name
    rec = recognise(mujoco.MjSpec.from_file(str(path)), path=str(path))
    (leader,) = [c for c in recognition_json(rec)["chains"] if c["coupled"]]
    (entry,) = leader["coupled"]
    assert entry["polycoef"] == [0.0, 1.0, 0.0, 0.0, 0.0]
    jac = entry["jacobian"]
    assert jac["inputs"] == [leader["input_joint"]]
    model, data = rec.model, mujoco.MjData(rec.model)
    mujoco.mj_forward(model, data)
    mob, null = mobility_and_null_vector(model, data)
    assert mob == 1

    def dof(joint: str) -> int:
        return int(model.jnt_dofadr[model.joint(joint).id])

    null = null / null[dof(leader["input_joint"])]
    assert set(jac["outputs"]) == {
        entry["joint"],
        *rec.chain(entry["chain"]).metadata.output_joints,
    }
    for joint, (value,) in zip(jac["outputs"], jac["matrix"], strict=True):
        assert abs(null[dof(joint)] - value) <= COMPOSED_TOL, joint


def _leader(path: Path) -> Subject:
    (leader,) = [
        s for s in prepare_file(path, scenario=Scenario(), drawing=False).subjects if s.followers
    ]
    return leader


def test_coupling_verdict_follows_the_mimic_as_written(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The xArm7 with its mimic at half rate (q_left = 0.5 q_right): the leader's run keeps
    the mimic and frees the follower, whose joints then move at half its J (passes to
    round-off); the same run held against a composition 1 % off fails, naming the joint."""
    text = (MODELS / "ufactory_xarm7_hand.xml").read_text()
    assert text.count('polycoef="0 1 0 0 0"') == 1
    path = tmp_path / "xarm_half.xml"
    path.write_text(text.replace('polycoef="0 1 0 0 0"', 'polycoef="0 0.5 0 0 0"'))
    leader = _leader(path)
    (follower,) = leader.followers
    assert follower.coupling.coefs[:2] == (0.0, 0.5)
    verdict = coupling_verdict(leader)
    assert verdict.passed and verdict.error <= COMPOSED_TOL, verdict.findings
    assert verdict.coverage["judged_samples"] > 0
    real_rate = PolynomialCoupling.rate
    monkeypatch.setattr(PolynomialCoupling, "rate", lambda self, d: 1.01 * real_rate(self, d))
    wrong = coupling_verdict(leader)
    assert not wrong.passed and wrong.cause == "kinematics"
    assert abs(wrong.error - 0.01 / 1.01) <= 1e-9  # relative to the (wrong) prediction
    assert "composed with the coupling" in wrong.findings[0]
