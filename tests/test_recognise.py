"""Chains recognised from the compiled model alone: each bundled model with its <custom>
section deleted and its joints and bodies renamed (text edits of the bundled files) is
found with its metadata's kind, parameters, branch, stroke, initial input and joint roles;
annotating it gives a model that checks as the original; body-form connects, reversed
axes, and loops that are no known chain."""

from __future__ import annotations

import re
from pathlib import Path

import mujoco
import numpy as np
import pytest

from mjcf.annotate import annotate, compare_declared, describe
from mjcf.custom_fields import read_chains, read_metadata, write_metadata
from mjcf.errors import MetadataError
from mjcf.loader import load_model, validate
from mjcf.measure import compare_geometry, measure_geometry, pose_qpos
from mjcf.recognise import loop_site_names, recognise
from sim_validate.instrument import ClosureError, instrument
from tests.conftest import bundled_names, run_main

TOL = 1e-9  # [m], [rad]: what the geometry verdict allows; measured ~1e-15
NAMES = bundled_names()


def strip_and_rename(text: str) -> tuple[str, dict[str, str]]:
    """The model without its <custom> section, every joint and body renamed `partK` (and
    every reference to them); returns the text and old name -> new name."""
    text = re.sub(r"\n *<custom>.*?</custom>", "", text, flags=re.S)
    names = re.findall(r'<(?:joint|body) name="([^"]+)"', text)
    renamed = {n: f"part{i}" for i, n in enumerate(names)}
    for old, new in renamed.items():
        text = text.replace(f'="{old}"', f'="{new}"')
    assert "sim_validate:" not in text.split("-->")[-1]
    return text, renamed


@pytest.fixture
def stripped(
    tmp_path: Path, bundled_texts: dict[str, str]
) -> dict[str, tuple[Path, dict[str, str]]]:
    out = {}
    for name, text in bundled_texts.items():
        new, renamed = strip_and_rename(text)
        path = tmp_path / f"{name}.xml"
        path.write_text(new)
        out[name] = (path, renamed)
    return out


def _angle_diff(a: float, b: float) -> float:
    return abs((a - b + np.pi) % (2 * np.pi) - np.pi)


@pytest.mark.parametrize("name", NAMES)
def test_bundled_without_metadata_is_recognised_as_declared(
    name: str, stripped: dict[str, tuple[Path, dict[str, str]]], bundled_texts: dict[str, str]
) -> None:
    path, renamed = stripped[name]
    declared = load_model(
        Path(__file__).parents[1] / "mjcf" / f"{name.replace('-', '_')}.xml"
    ).metadata
    rec = recognise(mujoco.MjSpec.from_file(str(path)), path=str(path))
    assert rec.unrecognised == () and rec.free_inputs == ()
    assert (rec.mobility, rec.expected_mobility) == (1, 1)
    (chain,) = rec.chains
    md = chain.metadata
    assert md.kind == declared.kind
    assert set(md.parameters) == set(declared.parameters)
    for k, v in declared.parameters.items():
        assert abs(md.parameters[k] - v) <= TOL, k
    assert md.branch == declared.branch
    assert np.max(np.abs(np.subtract(md.stroke, declared.stroke))) <= TOL
    assert abs(md.initial_input - declared.initial_input) <= TOL
    assert md.input_joint == renamed[declared.input_joint]
    assert md.actuator == renamed.get(declared.actuator, declared.actuator)
    assert md.output_joints[0] == renamed[declared.output_joints[0]]
    assert set(md.output_joints) == {renamed[j] for j in declared.output_joints}
    found = {j.joint: j for j in md.joints}
    assert set(found) == {renamed[j.joint] for j in declared.joints}
    for j in declared.joints:
        f = found[renamed[j.joint]]
        assert (f.role, f.coordinate, f.relative_to, f.sign) == (
            j.role,
            j.coordinate,
            j.relative_to,
            j.sign,
        )
        assert _angle_diff(f.offset, j.offset) <= TOL
    assert chain.loop_gap <= TOL


@pytest.mark.parametrize("name", NAMES)
def test_annotated_copy_checks_as_the_original(
    name: str, stripped: dict[str, tuple[Path, dict[str, str]]], tmp_path: Path
) -> None:
    """check(annotate(M without metadata)) gives the verdicts of check(M): the same passes,
    and the same errors (geometry and kinematics to 1e-12, dynamics to 1e-6 relative).
    Run for 0.5 s (under which the cylinder crank's dead-centre verdict fails for both)."""
    from sim_validate import validate_model
    from sim_validate.scenario import Scenario

    path, _ = stripped[name]
    out = tmp_path / f"annotated_{name}.xml"
    rec, written = annotate(path, out)
    assert written == out and out.exists()
    scenario = Scenario(duration=0.5)
    original = Path(__file__).parents[1] / "mjcf" / f"{name.replace('-', '_')}.xml"
    r0 = validate_model(original, scenario=scenario, drawing=False)
    r1 = validate_model(out, scenario=scenario, drawing=False)
    assert r1.passed == r0.passed
    assert set(r0.verdicts) == set(r1.verdicts)
    for key, v0 in r0.verdicts.items():
        v1 = r1.verdicts[key]
        assert v1.passed == v0.passed, key
        if key in ("geometry", "kinematics"):
            assert abs(v1.error - v0.error) <= 1e-12, key
        else:
            assert abs(v1.error - v0.error) <= 1e-6 * max(v0.error, 1e-12) + 1e-12, key
    # Recognising the annotated copy finds what it declares, and the same metadata again.
    again = recognise(mujoco.MjSpec.from_file(str(out)), path=str(out))
    assert compare_declared(again, again.model) == []
    assert [c.metadata for c in again.chains] == [c.metadata for c in rec.chains]


@pytest.mark.parametrize("name", NAMES)
def test_declared_metadata_is_checked_against_what_is_found(
    name: str, bundled_texts: dict[str, str]
) -> None:
    """Metadata is optional; where present (the bundled models), it agrees with what is
    found, and a declared branch flipped in the text is named."""
    model = mujoco.MjModel.from_xml_string(bundled_texts[name])
    rec = recognise(mujoco.MjSpec.from_string(bundled_texts[name]))
    assert compare_declared(rec, model) == []
    md = read_metadata(model)
    flipped = -md.branch if isinstance(md.branch, int) else (-md.branch[0], md.branch[1])
    text = re.sub(
        r'(name="sim_validate:branch" size="\d" data=")([^"]+)',
        lambda m: m.group(1) + " ".join(str(b) for b in np.atleast_1d(flipped)),
        bundled_texts[name],
    )
    diffs = compare_declared(rec, mujoco.MjModel.from_xml_string(text))
    assert diffs == [f"{md.kind}: branch: declared {flipped}, found {md.branch}"]


def test_a_changed_model_is_flagged_against_its_annotation(
    stripped: dict[str, tuple[Path, dict[str, str]]], tmp_path: Path
) -> None:
    """Annotate, then let the declared l1 and the slide's offset drift by 1 mm (as if the
    model had been edited after annotating): each difference is named; opening the loop
    by moving the cylinder's pivot 1 mm leaves no chain to match, and says why."""
    path, renamed = stripped["cylinder-crank"]
    out = tmp_path / "annotated.xml"
    annotate(path, out)
    text = out.read_text()
    slide = renamed["piston_slide"]
    edited = re.sub(
        r'(name="sim_validate:parameter:l1" size="1" data=")([^"]+)', r"\g<1>0.501", text
    )
    edited = re.sub(
        rf'(name="sim_validate:offset:{slide}" size="1" data=")([^"]+)', r"\g<1>0.001", edited
    )
    assert edited.count("0.501") == 1 and edited.count('data="0.001"') == 1
    out.write_text(edited)
    model = mujoco.MjModel.from_xml_path(str(out))
    diffs = compare_declared(recognise(mujoco.MjSpec.from_file(str(out))), model)
    assert len(diffs) == 2, diffs
    assert diffs[0].startswith("cylinder-crank: l1: declared 0.501 m, found 0.5 m")
    assert diffs[1].startswith(f"cylinder-crank: joint '{slide}': offset declared 0.001")
    opened = re.sub(r'(<body name="part2" pos=")0.5 ', r"\g<1>0.501 ", text)
    assert opened != text
    out.write_text(opened)
    rec = recognise(mujoco.MjSpec.from_file(str(out)))
    assert rec.chains == () and "loop is open by 0.001" in rec.unrecognised[0].found
    diffs = compare_declared(rec, mujoco.MjModel.from_xml_path(str(out)))
    assert diffs == [f"cylinder-crank: declared chain on input '{slide}' not found"]


def test_reversed_hinge_axis_is_recorded_as_sign_minus_one(
    stripped: dict[str, tuple[Path, dict[str, str]]],
) -> None:
    """The four-bar's coupler hinge written with axis (0 1 0) (the others (0 -1 0)): the
    chain is found unchanged, that joint with sign -1, and the analytic poses put through
    pose_qpos close the loop (so sign is honoured)."""
    path, renamed = stripped["four-bar"]
    coupler = renamed["coupler_hinge"]
    text = path.read_text().replace(
        f'name="{coupler}" class="hinge"', f'name="{coupler}" class="hinge" axis="0 1 0"'
    )
    assert 'axis="0 1 0"' in text
    spec = mujoco.MjSpec.from_string(text)
    rec = recognise(spec)
    (chain,) = rec.chains
    md = chain.metadata
    assert {j.joint: j.sign for j in md.joints}[coupler] == -1
    assert {j.sign for j in md.joints if j.joint != coupler} == {1}
    loaded = validate(rec.model, metadata=md)
    assert compare_geometry(md, measure_geometry(loaded)) == []
    data = mujoco.MjData(rec.model)
    lo, hi = md.stroke
    adr, qpos = pose_qpos(rec.model, md, chain.chain, np.linspace(lo, hi, 9))
    worst = 0.0
    for q in qpos:
        data.qpos[adr] = q
        mujoco.mj_forward(rec.model, data)
        worst = max(worst, float(np.max(np.abs(data.efc_pos[: data.ne]))))
    assert worst <= TOL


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
    with pytest.raises(ClosureError, match="body/anchor form"):
        instrument(spec.copy(), drawing=False)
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


FIVE_BAR = """<mujoco><default><geom type="capsule" size=".05"/></default><worldbody>
  <body name="a"><joint name="ja" axis="0 1 0"/><geom fromto="0 0 0 .3 0 0"/>
   <body name="b" pos=".3 0 0"><joint name="jb" axis="0 1 0"/><geom fromto="0 0 0 0 0 .4"/>
    <site name="s1" pos="0 0 .4"/></body></body>
  <body name="c" pos=".6 0 0"><joint name="jc" axis="0 1 0"/><geom fromto="0 0 0 0 0 .2"/>
   <body name="d" pos="0 0 .2"><joint name="jd" axis="0 1 0"/><geom fromto="0 0 0 -.3 0 .2"/>
    <site name="s2" pos="-.3 0 .2"/></body></body>
 </worldbody><equality><connect name="close" site1="s1" site2="s2"/></equality>
 <actuator><motor joint="ja"/></actuator></mujoco>"""


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        (lambda t: t, "5 pins and slides"),
        (lambda t: t.replace('name="jd" axis="0 1 0"', 'name="jd" axis="0.3 1 0"'), "not parallel"),
        (lambda t: t.replace('name="jd" axis="0 1 0"', 'name="jd" type="ball"'), "ball joint"),
    ],
    ids=["five-bar", "spatial", "ball"],
)
def test_unknown_loops_are_reported_not_guessed(edit: object, match: str) -> None:
    rec = recognise(mujoco.MjSpec.from_string(edit(FIVE_BAR)))  # type: ignore[operator]
    assert rec.chains == ()
    (loop,) = rec.unrecognised
    assert loop.equality == "close" and loop.ground == "world"
    assert match in loop.found and "the connect" in loop.found
    assert "hinge 'ja' (body 'a') - hinge 'jb' (body 'b') - the connect" in loop.found
    assert "not recognised" in describe(rec)


def test_four_bar_without_an_actuated_crank_is_not_guessed(bundled_texts: dict[str, str]) -> None:
    text = re.sub(r"\n *<actuator>.*?</actuator>", "", bundled_texts["four-bar"], flags=re.S)
    rec = recognise(mujoco.MjSpec.from_string(text))
    assert rec.chains == () and "tell the crank" in rec.unrecognised[0].found


def test_several_chains_round_trip_through_custom_fields(bundled_texts: dict[str, str]) -> None:
    md_a = read_metadata(mujoco.MjModel.from_xml_string(bundled_texts["cylinder-crank"]))
    md_b = read_metadata(mujoco.MjModel.from_xml_string(bundled_texts["four-bar"]))
    spec = mujoco.MjSpec()
    write_metadata(spec, md_a, chain="left")
    write_metadata(spec, md_b, chain="right")
    with pytest.raises(MetadataError, match="already carries"):
        write_metadata(spec, md_b, chain="right")
    model = spec.compile()
    assert read_chains(model) == {"left": md_a, "right": md_b}
    with pytest.raises(MetadataError, match="read_chains"):
        read_metadata(model)


def test_sign_is_written_only_when_negative(bundled_texts: dict[str, str]) -> None:
    import dataclasses

    md = read_metadata(mujoco.MjModel.from_xml_string(bundled_texts["slider-crank"]))
    flipped = dataclasses.replace(
        md, joints=(dataclasses.replace(md.joints[0], sign=-1), *md.joints[1:])
    )
    spec = mujoco.MjSpec()
    write_metadata(spec, flipped)
    texts = {t.name: t.data for t in spec.texts}
    assert texts[f"sim_validate:joint:{md.joints[0].joint}"].endswith(" sign=-1")
    assert not texts[f"sim_validate:joint:{md.joints[1].joint}"].endswith("sign=-1")
    assert read_metadata(spec.compile()) == flipped


def test_cli_annotate(
    tmp_path: Path,
    stripped: dict[str, tuple[Path, dict[str, str]]],
    capfd: pytest.CaptureFixture[str],
) -> None:
    path, _ = stripped["excavator"]
    out = tmp_path / "out.xml"
    result = run_main(["annotate", str(path), "-o", str(out)], capfd)
    assert result.returncode == 0, result.stderr
    assert "1 chain: part8: cylinder-crank -> four-bar on world" in result.stdout
    assert f"wrote {out}" in result.stdout
    assert read_metadata(mujoco.MjModel.from_xml_path(str(out))).kind == "excavator"
    again = run_main(["annotate", str(path), "-o", str(out)], capfd)
    assert again.returncode == 2 and "--force" in again.stderr
    bad = tmp_path / "five.xml"
    bad.write_text(FIVE_BAR)
    refused = run_main(["annotate", str(bad), "-o", str(tmp_path / "x.xml")], capfd)
    assert refused.returncode == 2 and "not recognised" in refused.stderr
    assert len(refused.stderr.strip().splitlines()) == 1 and not (tmp_path / "x.xml").exists()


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
