"""The hand-written excavator (tests/models/excavator_hand.xml) is found as three chains
plus the cab's swing hinge, with the parameters measured by hand from its anchors.

The expected values below are computed here from the numbers written in the XML (body
positions, euler angles in degrees, connect anchors), with plain rotation matrices, not
through the recogniser. Everything is in the cab's frame: the cab's 30 deg swing and the
welded base move every chain out of the world x-z plane, but distances and in-plane
angles do not depend on the frame they are measured in.
"""

from __future__ import annotations

import math
from pathlib import Path

import mujoco
import numpy as np
import pytest

from mjcf.model.loader import validate
from mjcf.model.measure import compare_geometry, measure_geometry
from mjcf.recognition.annotate import describe, recognition_json
from mjcf.recognition.recognise import Recognition, recognise

MODEL = Path(__file__).parent / "models" / "excavator_hand.xml"
HAND_TOL = 1e-9  # [m], [rad]: the brief's bound; round-off of these sums is ~1e-15


def ry(degrees: float) -> np.ndarray:
    """MuJoCo's euler="0 b 0": rotation about y by b (right-handed)."""
    c, s = math.cos(math.radians(degrees)), math.sin(math.radians(degrees))
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


X = np.array([1.0, 0.0, 0.0])
Y = np.array([0.0, 1.0, 0.0])


def cylinder_crank(
    r: np.ndarray, p: np.ndarray, q: np.ndarray, axis: np.ndarray, n: np.ndarray
) -> dict[str, float]:
    """l1 = |RP|, l2 = |RQ|, u the slide axis pointing from P's side to Q, e = (Q - P) .
    (u x n) (u turned -90 deg about the plane normal n), s = (Q - P) . u."""
    u = axis if (q - p) @ axis > 0 else -axis
    return {
        "l1": float(np.linalg.norm(p - r)),
        "l2": float(np.linalg.norm(q - r)),
        "e": float((q - p) @ np.cross(u, n)),
        "s": float((q - p) @ u),
    }


def hand_boom() -> dict[str, float]:
    r = np.array([0.2, 0.0, 0.5])  # boom pos in the cab
    p = np.array([0.6, 0.0, 0.1])  # boom_barrel pos in the cab
    q = r + ry(-40) @ np.array([2.0, 0.0, -0.3])  # the connect's anchor on the boom
    return cylinder_crank(r, p, q, ry(-47.7) @ X, Y)  # the rod slides along the barrel's x


def hand_arm() -> dict[str, float]:  # in the boom's frame
    r = np.array([5.0, 0.0, 0.0])
    p = np.array([2.5, 0.0, 0.35])
    q = r + ry(100) @ np.array([-0.45, 0.0, 0.12])
    return cylinder_crank(r, p, q, ry(-1.5) @ -X, Y)  # axis "-1 0 0"


def hand_bucket() -> dict[str, float]:  # in the arm's frame, seen from -y (see the test)
    n = -Y
    r = np.array([2.42, 0.0, 0.04])  # guide_link pos
    a = r + ry(-120) @ np.array([0.6, 0.0, 0.0])  # the guide link's tip: rod end and H-link pin
    p = np.array([0.35, 0.0, 0.3])  # bucket_barrel pos
    o4 = np.array([2.9, 0.0, 0.0])  # bucket pos
    b = a + ry(-120) @ ry(132.5) @ np.array([0.62, 0.0, 0.0])  # the H-link's end anchor
    out = cylinder_crank(r, p, a, ry(-8.3) @ X, n)
    rp, ro = p - r, o4 - r
    out.update(
        {
            "out.l1": float(np.linalg.norm(ro)),
            "out.l2": float(np.linalg.norm(a - r)),
            "out.l3": float(np.linalg.norm(b - a)),
            "out.l4": float(np.linalg.norm(b - o4)),
            "alpha": math.atan2(float(np.cross(rp, ro) @ n), float(rp @ ro)),
        }
    )
    return out


# The same figures written down (12 digits), so a reader can see them without running
# anything: boom l1 = |(0.4, 0, -0.4)| = 0.4 sqrt(2); the guide link and H-link lengths
# are the anchors' 0.6 and 0.62; the rest follow from the rotations above.
WRITTEN_DOWN = {
    "boom": {
        "l1": 0.565685424949,
        "l2": 2.02237484162,
        "e": -0.000209887355682,
        "s": 1.96841797639,
    },
    "arm": {"l1": 2.52438111227, "l2": 0.465725240888, "e": 0.00171953043818, "s": 2.69728791557},
    "bucket": {
        "l1": 2.0862646045,
        "l2": 0.6,
        "e": -0.00138550169049,
        "s": 1.78893771675,
        "out.l1": 0.481663783152,
        "out.l2": 0.6,
        "out.l3": 0.62,
        "out.l4": 0.459894897369,
        "alpha": -3.09978436068,
    },
}


@pytest.mark.parametrize(
    ("name", "hand"), [("boom", hand_boom), ("arm", hand_arm), ("bucket", hand_bucket)]
)
def test_written_down_figures_are_the_hand_arithmetic(name: str, hand: object) -> None:
    computed = hand()  # type: ignore[operator]
    assert computed == pytest.approx(WRITTEN_DOWN[name], abs=1e-11)


@pytest.fixture(scope="module")
def found() -> Recognition:
    return recognise(mujoco.MjSpec.from_file(str(MODEL)), path=str(MODEL))


def test_three_chains_and_the_cab_hinge(found: Recognition) -> None:
    assert [(c.name, c.kind, c.ground) for c in found.chains] == [
        ("boom", "cylinder-crank", "cab"),
        ("arm", "cylinder-crank", "boom"),
        ("bucket", "excavator", "arm"),
    ]
    assert [(f.joint, f.body, f.type, f.actuator) for f in found.free_inputs] == [
        ("swing", "cab", "hinge", "swing_motor")
    ]
    assert found.welded == ("base_free",)
    assert found.unrecognised == ()
    assert (found.mobility, found.expected_mobility) == (4, 4)
    assert [c.metadata.actuator for c in found.chains] == [
        "boom_cylinder",
        "arm_cylinder",
        "bucket_cylinder",
    ]


@pytest.mark.parametrize(
    ("name", "hand"), [("boom", hand_boom), ("arm", hand_arm), ("bucket", hand_bucket)]
)
def test_parameters_equal_those_measured_by_hand(
    found: Recognition, name: str, hand: object
) -> None:
    expected = hand()  # type: ignore[operator]
    chain = found.chain(name)
    s0 = expected.pop("s")
    assert set(chain.parameters) == set(expected)
    for key, value in expected.items():
        assert abs(chain.parameters[key] - value) <= HAND_TOL, (key, chain.parameters[key], value)
    assert abs(chain.metadata.initial_input - s0) <= HAND_TOL


def test_strokes_come_from_the_slide_ranges_with_their_sign(found: Recognition) -> None:
    """boom and bucket slides run with s; the arm's axis is reversed: sign -1, so its range
    [-0.2, 0.35] is s0 + [-0.35, 0.2]."""
    for name, lo, hi, sign in (
        ("boom", -0.25, 0.4, 1),
        ("arm", -0.35, 0.2, -1),
        ("bucket", -0.1, 0.25, 1),
    ):
        md = found.chain(name).metadata
        x0 = md.initial_input
        assert md.joint(md.input_joint).sign == sign
        assert md.stroke == pytest.approx((x0 + lo, x0 + hi), abs=1e-12)


def test_the_bucket_is_seen_from_the_side_where_it_has_an_analytic_form(found: Recognition) -> None:
    """Seen along +y (the hinge axes) the bucket four-bar's crank lies below its ground line,
    outside FourBar's input interval; seen from -y it is the mirror, which FourBar holds:
    every hinge of that chain then turns clockwise, sign -1."""
    md = found.chain("bucket").metadata
    hinges = [j for j in md.joints if j.coordinate != "s"]
    assert {j.sign for j in hinges} == {-1}
    assert md.branch == (-1, 1)
    assert found.chain("bucket").branch_error <= 1e-12


def test_each_chain_measures_clean_with_its_metadata(found: Recognition) -> None:
    """measure_geometry (the harness's geometry verdict) agrees with the recognised metadata
    in the turned plane: no mismatch, loop residual and off-plane ~0."""
    for c in found.chains:
        loaded = validate(found.model, path=str(MODEL), metadata=c.metadata)
        assert compare_geometry(c.metadata, measure_geometry(loaded)) == [], c.name


def test_describe_and_json(found: Recognition) -> None:
    text = describe(found)
    assert text.startswith("3 chains: boom: cylinder-crank on cab (l1 = 0.565685 m")
    assert "bucket: cylinder-crank -> four-bar on arm (" in text
    assert "; 1 free input: cab (hinge swing)" in text
    doc = recognition_json(found)
    assert [c["name"] for c in doc["chains"]] == ["boom", "arm", "bucket"]
    assert doc["mobility"] == 4 and doc["free_inputs"][0]["joint"] == "swing"


def test_without_its_weld_the_base_is_a_free_input() -> None:
    """What a weld removes does not count; without it the free base's 6 dofs are a free
    input and the mobility is 10."""
    text = MODEL.read_text().replace('<weld body1="undercarriage"/>', "")
    rec = recognise(mujoco.MjSpec.from_string(text))
    assert rec.welded == ()
    assert [(f.joint, f.type, f.dofs) for f in rec.free_inputs] == [
        ("base_free", "free", 6),
        ("swing", "hinge", 1),
    ]
    assert (rec.mobility, rec.expected_mobility) == (10, 10)
    assert [c.name for c in rec.chains] == ["boom", "arm", "bucket"]


def test_cli_annotate_json(tmp_path: Path, capfd: pytest.CaptureFixture[str]) -> None:
    import json

    from tests.conftest import run_main

    out = tmp_path / "excavator.annotated.xml"
    result = run_main(["annotate", str(MODEL), "-o", str(out), "--json"], capfd)
    assert result.returncode == 0, result.stderr
    doc = json.loads(result.stdout)
    assert [c["name"] for c in doc["chains"]] == ["boom", "arm", "bucket"]
    assert doc["written"] == str(out)
    from mjcf.model.custom_fields import read_chains

    copy = mujoco.MjModel.from_xml_path(str(out))
    original = mujoco.MjModel.from_xml_path(str(MODEL))
    # The model's own solver options and contact exclusions are kept.
    assert (copy.opt.integrator, copy.opt.timestep, copy.opt.tolerance, copy.nexclude) == (
        original.opt.integrator,
        original.opt.timestep,
        original.opt.tolerance,
        original.nexclude,
    )
    chains = read_chains(copy)
    assert list(chains) == ["boom", "arm", "bucket"]
    assert chains["arm"].joint("arm_stroke").sign == -1
