"""Loops written the way other people write them: body/anchor-form connects, trees the
builder would not write, hand-written digits with <include> and mesh files, and loops that
are no known chain (reported, never guessed)."""

from __future__ import annotations

import re
from pathlib import Path

import mujoco
import numpy as np
import pytest

from mjcf.model.custom_fields import read_metadata
from mjcf.model.loader import validate
from mjcf.model.measure import compare_geometry, measure_geometry, pose_qpos
from mjcf.recognition.annotate import annotate, describe
from mjcf.recognition.recognise import recognise
from mjcf.recognition.sites import loop_site_names
from sim_validate.harness.instrument import ClosureError, instrument
from sim_validate.harness.scenario import Scenario
from sim_validate.validate import prepare_file
from sim_validate.verdicts.geometry import geometry_verdict
from sim_validate.verdicts.kinematics import kinematics_verdict
from tests.conftest import FIVE_BAR

TOL = 1e-9  # [m], [rad]: what the geometry verdict allows; measured ~1e-15


def _body_form(text: str) -> str:
    """The bundled cylinder crank with its site-form loop rewritten in body/anchor form
    (the anchor: the crank's site Q_crank, in the crank's frame)."""
    pos = re.search(r'<site name="Q_crank" class="pin" pos="([^"]+)"', text)
    assert pos
    return re.sub(
        r'<connect name="loop_Q" class="loop" site1="Q_crank" site2="Q_piston"/>',
        f'<connect name="loop_Q" class="loop" body1="crank" body2="piston" '
        f'anchor="{pos.group(1)}"/>',
        re.sub(r"\n *<custom>.*?</custom>", "", text, flags=re.S),
    )


def test_body_form_connect_gets_sites_and_is_measurable(bundled_texts: dict[str, str]) -> None:
    text = _body_form(bundled_texts["cylinder-crank"])
    spec = mujoco.MjSpec.from_string(text)
    raw = instrument(spec.copy(), drawing=False)  # the sites added at the body form's points
    assert raw.site_names == loop_site_names("loop_Q") and len(raw.connects) == 1
    rec = recognise(spec)
    (chain,) = rec.chains
    s1, s2 = loop_site_names("loop_Q")
    assert chain.metadata.loops[0].site1 == s1 and chain.metadata.loops[0].site2 == s2
    assert {s.name for s in rec.spec.sites} >= {s1, s2}
    assert abs(chain.parameters["l2"] - 0.3) <= TOL and abs(chain.parameters["e"] - 0.05) <= TOL
    loaded = validate(rec.model, metadata=chain.metadata)
    assert compare_geometry(chain.metadata, measure_geometry(loaded)) == []
    inst = instrument(rec.spec.copy(), drawing=False)
    assert len(inst.connects) == 1


def _body_form_keeping_metadata(text: str) -> str:
    """A bundled model, its <custom> metadata kept, every site-form connect rewritten in
    body/anchor form: body1 and body2 the sites' bodies, the anchor site1's position."""
    spec = mujoco.MjSpec.from_string(text)
    for eq in spec.equalities:
        if eq.type == mujoco.mjtEq.mjEQ_CONNECT and eq.objtype == mujoco.mjtObj.mjOBJ_SITE:
            site1, site2 = spec.site(eq.name1), spec.site(eq.name2)
            anchor = " ".join(repr(float(v)) for v in site1.pos)
            b1, b2 = site1.parent.name, site2.parent.name
            old = f'site1="{eq.name1}" site2="{eq.name2}"'
            assert text.count(old) == 1
            text = text.replace(old, f'body1="{b1}" body2="{b2}" anchor="{anchor}"')
    return text


@pytest.mark.parametrize("name", ["four-bar", "slider-crank", "cylinder-crank", "excavator"])
def test_metadata_model_closed_by_body_form_connects_is_judged(
    name: str, bundled_texts: dict[str, str], tmp_path: Path
) -> None:
    """The metadata path measures a body-form closure as recognition does: through the
    two points MuJoCo's body form defines at qpos0 (it used to raise ClosureError)."""
    text = _body_form_keeping_metadata(bundled_texts[name])
    assert "site1=" not in text.split("<equality>")[1].split("</equality>")[0]
    path = tmp_path / f"{name}.xml"
    path.write_text(text)
    (subject,) = prepare_file(path, scenario=Scenario(), drawing=False).subjects
    assert subject.instrumented.site_names  # the sites the closure is measured with
    geometry = geometry_verdict(subject)
    assert geometry.passed, geometry.findings
    kinematics = kinematics_verdict(subject.model, subject.meta, subject.chain)
    assert kinematics.passed, kinematics.findings


def test_unnamed_body_form_connect_is_named_in_the_error() -> None:
    spec = mujoco.MjSpec.from_string(
        """<mujoco><worldbody><body name="a"><joint type="hinge"/><geom size="0.1"/></body>
        </worldbody><equality><connect body1="a" anchor="0.1 0 0"/></equality></mujoco>"""
    )
    with pytest.raises(ClosureError, match="unnamed <connect> in body/anchor form"):
        instrument(spec, drawing=False)


@pytest.mark.parametrize(
    ("edit", "match", "reason"),
    [
        (  # over-actuated: no known kind, and no linkage the harness can drive
            lambda t: t.replace(
                '<motor joint="ja"/>', '<motor joint="ja"/><motor joint="jb"/><motor joint="jc"/>'
            ),
            "more actuators than degrees of freedom",
            "unknown topology",
        ),
        (
            lambda t: t.replace('name="jd" axis="0 1 0"', 'name="jd" axis="0.3 1 0"'),
            "not parallel",
            "spatial",
        ),
        (
            lambda t: t.replace('name="jd" axis="0 1 0"', 'name="jd" type="ball"'),
            "ball joint",
            "spatial",
        ),
    ],
    ids=["five-bar", "spatial", "ball"],
)
def test_unknown_loops_are_reported_not_guessed(edit: object, match: str, reason: str) -> None:
    rec = recognise(mujoco.MjSpec.from_string(edit(FIVE_BAR)))  # type: ignore[operator]
    assert rec.chains == ()
    (loop,) = rec.unrecognised
    assert loop.equality == "close" and loop.ground == "world"
    assert match in loop.found and "the connect" in loop.found
    assert "hinge 'ja' (body 'a') - hinge 'jb' (body 'b') - the connect" in loop.found
    assert loop.reason == reason and f"not judged ({reason})" in describe(rec)
    (status,) = rec.loops
    assert (status.equality, status.judged, status.reason) == ("close", False, reason)


def test_a_five_bar_is_judged_as_a_linkage_of_mobility_two() -> None:
    """A five-bar (no known kind) is handed to the general linkage: one chain per degree
    of freedom, the motor's joint and (no second actuator) the other ground hinge."""
    rec = recognise(mujoco.MjSpec.from_string(FIVE_BAR))
    assert [(c.kind, c.metadata.input_joint) for c in rec.chains] == [
        ("planar-linkage", "ja"),
        ("planar-linkage", "jc"),
    ]
    assert rec.unrecognised == () and rec.mobility == rec.expected_mobility == 2


def test_four_bar_without_an_actuated_crank_is_not_guessed(bundled_texts: dict[str, str]) -> None:
    text = re.sub(r"\n *<actuator>.*?</actuator>", "", bundled_texts["four-bar"], flags=re.S)
    rec = recognise(mujoco.MjSpec.from_string(text))
    assert rec.chains == () and "which way round it is driven" in rec.unrecognised[0].found


LINKAGE = """<mujoco>
  <worldbody>
    <body name="crank" euler="0 -60 0">
      <joint name="crank_pin" axis="0 1 0"/>
      <geom type="capsule" size="0.01" fromto="0 0 0 0.2 0 0"/>
      <body name="coupler" pos="0.2 0 0" euler="0 41.624 0">
        <joint name="coupler_pin" axis="0 1 0"/>
        <geom type="capsule" size="0.01" fromto="0 0 0 0.6 0 0"/>
        <site name="coupler_end" pos="0.6 0 0"/>
      </body>
    </body>
    <body name="rocker" pos="0.5 0 0" euler="0 -64.9435 0">
      <joint name="rocker_pin" axis="0 1 0"/>
      <geom type="capsule" size="0.01" fromto="0 0 0 0.4 0 0"/>
      <geom type="mesh" mesh="tet"/>
      <site name="rocker_end" pos="0.4 0 0"/>
    </body>
  </worldbody>
  <equality><connect name="pin_b" site1="coupler_end" site2="rocker_end"/></equality>
</mujoco>
"""
MAIN = """<mujoco model="four-bar-by-hand">
  <compiler angle="degree" meshdir="assets"/>
  <asset><mesh name="tet" file="tet.stl"/></asset>
  <include file="parts/linkage.xml"/>
  <actuator><motor name="crank_motor" joint="crank_pin"/></actuator>
</mujoco>
"""


def _tetrahedron_stl(path: Path) -> None:
    """A binary STL of a small tetrahedron (4 facets)."""
    import struct

    v = [(0, 0, 0), (0.05, 0, 0), (0, 0.05, 0), (0, 0, 0.05)]
    faces = [(0, 2, 1), (0, 1, 3), (0, 3, 2), (1, 2, 3)]
    data = b"\0" * 80 + struct.pack("<I", len(faces))
    for f in faces:
        data += struct.pack("<12fH", 0, 0, 0, *(c for i in f for c in v[i]), 0)
    path.write_bytes(data)


def test_hand_written_site_form_with_include_and_mesh_file(tmp_path: Path) -> None:
    """Angles to 4 decimals of a degree open the site-form loop by ~3e-7 m at qpos0: the
    four-bar is recognised all the same (its lengths are exact in each link's frame), and
    the annotated copy, written in another directory, still finds its mesh (meshdir
    rewritten) and carries the included bodies (the include is merged)."""
    src = tmp_path / "src"
    (src / "parts").mkdir(parents=True)
    (src / "assets").mkdir()
    (src / "parts" / "linkage.xml").write_text(LINKAGE)
    (src / "main.xml").write_text(MAIN)
    _tetrahedron_stl(src / "assets" / "tet.stl")
    out = tmp_path / "elsewhere" / "annotated.xml"
    out.parent.mkdir()
    rec, _ = annotate(src / "main.xml", out)
    (chain,) = rec.chains
    assert chain.kind == "four-bar" and chain.name == "rocker"
    for key, value in {"l1": 0.5, "l2": 0.2, "l3": 0.6, "l4": 0.4}.items():
        assert abs(chain.parameters[key] - value) <= 1e-12, key
    assert 1e-8 < chain.loop_gap < 1e-6
    # Seen along the hinge axes (+y) the crank, 60 deg above x in the x-z plane, is at
    # -60 deg: the recognised chain is the mirror of the builder's view, signs +1.
    assert abs(chain.metadata.initial_input + np.radians(60)) <= 1e-12
    assert {j.sign for j in chain.metadata.joints} == {1}
    copy = mujoco.MjModel.from_xml_path(str(out))
    assert copy.nmesh == 1 and copy.nbody == rec.model.nbody
    assert read_metadata(copy) == chain.metadata


def test_a_tree_the_builder_would_not_write_is_recognised() -> None:
    """A cylinder crank as a chain ground - crank (R) - piston (hinge at Q) - barrel
    (slide) cut at the ground pivot P by a body-form connect: the barrel is the slide's
    child, so positive qpos shortens the throw (sign -1), the piston's hinge measures
    theta4 - theta2; the analytic poses put through the recognised maps close the loop."""
    from analytic import CylinderCrank

    chain = CylinderCrank(0.5, 0.3, 0.05)
    pts = {k: np.array([v[0], 0.0, v[1]]) for k, v in chain.points(0.4, branch=1).items()}
    psi = float(chain.pose(0.4, branch=1)["psi"])
    u = np.array([np.cos(psi), 0.0, np.sin(psi)])
    q, p = pts["Q"], pts["P"]

    def f(v: np.ndarray) -> str:
        return " ".join(repr(float(c)) for c in v)

    xml = f"""<mujoco><default><geom type="capsule" size="0.01"/><joint axis="0 -1 0"/></default>
    <worldbody><body name="crank"><joint name="r"/><geom fromto="0 0 0 {f(q)}"/>
     <body name="piston" pos="{f(q)}"><joint name="q"/><geom fromto="0 0 0 {f(-0.1 * u)}"/>
      <body name="barrel"><joint name="slide" type="slide" axis="{f(u)}"/>
       <geom fromto="0 0 0 {f(p - q)}"/></body></body></body></worldbody>
    <equality><connect name="cut_p" body1="barrel" anchor="{f(p - q)}"/></equality>
    <actuator><position joint="slide" kp="100" ctrlrange="-0.1 0.1"/></actuator></mujoco>"""
    rec = recognise(mujoco.MjSpec.from_string(xml))
    (found,) = rec.chains
    md = found.metadata
    assert found.kind == "cylinder-crank" and md.branch == 1
    for key, value in chain.parameters().items():
        assert abs(found.parameters[key] - value) <= TOL, key
    maps = {j.joint: (j.coordinate, j.relative_to, j.sign) for j in md.joints}
    assert maps == {"r": ("theta2", "", 1), "q": ("theta4", "theta2", 1), "slide": ("s", "", -1)}
    assert md.stroke == pytest.approx((0.3, 0.5), abs=1e-12)  # ctrlrange, sign -1
    assert md.loops[0].point == "P"
    data = mujoco.MjData(rec.model)
    adr, qpos = pose_qpos(rec.model, md, found.chain, np.linspace(*md.stroke, 7))
    for qp in qpos:
        data.qpos[adr] = qp
        mujoco.mj_forward(rec.model, data)
        assert float(np.max(np.abs(data.efc_pos[: data.ne]))) <= TOL
