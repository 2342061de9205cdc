"""Every loop accounted for: a model holding a judgeable four-bar, a spatial loop (a ball
joint) and an inactive connect judges the four-bar and lists the others with their
reasons; `check --require-all-loops` fails on them; `check --json` prints JSON on exit 2;
each report carries its chain's Jacobian at qpos0, equal to the model's own constraint
null space there. Parallelogram, rhombus and crossed four-bars are judged, and so is a
slider-crank whose only actuator is a motor on its crank."""

from __future__ import annotations

import json
import re
from pathlib import Path

import mujoco
import numpy as np
import pytest

from mjcf.model.constraints import null_vector
from mjcf.recognition.recognise import recognise
from sim_validate.validate import validate_file
from tests import recut
from tests.conftest import FAST, run_main

# Relative: the analytic J at qpos0 against the null vector of the model's equality rows
# there. Measured: <= 1.2e-14 on these five models (the kinematic floor).
JACOBIAN_RTOL = 1e-9

FOUR_BAR = recut.four_bar(0.5, 0.2, 0.6, 0.4, 1.0)
SPATIAL = """
    <body name="sp1" pos="2 0 0"><joint name="sp_hinge" axis="0 0 1"/>
      <geom type="capsule" size="0.01" fromto="0 0 0 0.3 0 0"/>
      <body name="sp2" pos="0.3 0 0"><joint name="sp_ball" type="ball"/>
        <geom type="capsule" size="0.01" fromto="0 0 0 0 0.3 0.3"/></body></body>
    <body name="loose" pos="3 0 0"><joint name="loose_hinge" axis="0 1 0"/>
      <geom type="capsule" size="0.01" fromto="0 0 0 0.3 0 0"/></body>
  </worldbody>"""
MORE_LOOPS = (
    '<connect name="spatial" body1="sp2" anchor="0 0.3 0.3"/>'
    '<connect name="off" body1="loose" anchor="0.3 0 0" active="false"/></equality>'
)


def _mixed() -> str:
    xml = recut.write(FOUR_BAR, 2, form="body", ctrlrange=(-0.05, 0.05))
    return xml.replace("\n  </worldbody>", SPATIAL).replace("</equality>", MORE_LOOPS)


@pytest.fixture
def mixed(tmp_path: Path) -> Path:
    path = tmp_path / "mixed.xml"
    path.write_text(_mixed())
    return path


def test_each_loop_has_a_status() -> None:
    rec = recognise(mujoco.MjSpec.from_string(_mixed()))
    statuses = {lp.equality: (lp.judged, lp.reason) for lp in rec.loops}
    assert statuses == {
        "cut": (True, ""),
        "spatial": (False, "spatial"),
        "off": (False, "inactive"),
    }
    assert [c.kind for c in rec.chains] == ["four-bar"]
    # The inactive connect closes nothing: its hinge is a free input.
    assert [f.joint for f in rec.free_inputs] == ["loose_hinge"]


def test_loops_not_judged_do_not_block_the_judged(mixed: Path) -> None:
    (report,) = validate_file(mixed, drawing=False)
    assert report.passed, report.explain()
    assert [lp["status"] for lp in report.loops] == ["judged", "not judged", "not judged"]
    doc = report.to_json()
    assert doc["loops"][1]["reason"] == "spatial" and "ball joint" in doc["loops"][1]["found"]


def test_require_all_loops_fails_on_them(
    mixed: Path, tmp_path: Path, capfd: pytest.CaptureFixture[str]
) -> None:
    out = str(tmp_path / "out")
    plain = run_main(["check", str(mixed), "--out", out, *FAST], capfd)
    assert plain.returncode == 0, plain.stderr
    strict = run_main(["check", str(mixed), "--out", out, "--require-all-loops", *FAST], capfd)
    assert strict.returncode == 1
    assert "loops not judged: 'spatial' (spatial), 'off' (inactive)" in strict.stdout


def test_check_json_on_exit_2(tmp_path: Path, capfd: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "spatial_only.xml"
    path.write_text(
        f"<mujoco><worldbody>{SPATIAL.replace('</worldbody>', '')}</worldbody>"
        f"<equality>{MORE_LOOPS}</mujoco>"
    )
    result = run_main(["check", str(path), "--json", "--out", str(tmp_path / "o")], capfd)
    assert result.returncode == 2
    doc = json.loads(result.stdout)
    assert doc["exit_code"] == 2 and "no chain the suite can recognise" in doc["error"]
    assert [(lp["equality"], lp["reason"]) for lp in doc["found"]["loops"]] == [
        ("spatial", "spatial"),
        ("off", "inactive"),
    ]
    assert result.stderr.startswith("sim-validate: error: ")


def _null_ratios(path: Path, report_jacobian: dict[str, object]) -> tuple[np.ndarray, np.ndarray]:
    model = mujoco.MjModel.from_xml_path(str(path))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    n = null_vector(model, data)

    def dof(joint: object) -> int:
        return int(model.jnt_dofadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, joint)])

    (driven,) = report_jacobian["inputs"]  # type: ignore[misc]
    ratios = np.array([n[dof(o)] / n[dof(driven)] for o in report_jacobian["outputs"]])  # type: ignore[attr-defined]
    return ratios, np.ravel(report_jacobian["matrix"])  # type: ignore[arg-type]


CHAINS = {
    "parallelogram": recut.four_bar(0.4, 0.2, 0.4, 0.2, np.pi / 2),
    "rhombus": recut.four_bar(0.4, 0.4, 0.4, 0.4, np.pi / 2),
    "anti-parallelogram": recut.four_bar(0.4, 0.2, 0.4, 0.2, np.pi / 2, branch=-1),
    "crossed": recut.four_bar(0.5, 0.2, 0.6, 0.4, 1.0, branch=-1),
    "cylinder-crank": recut.cylinder_crank(0.5, 0.3, 0.05, 0.4),
}


@pytest.mark.parametrize("name", list(CHAINS))
def test_judged_with_its_jacobian(tmp_path: Path, name: str) -> None:
    """Change points (a parallelogram's theta2 = 0 and pi) are singularities like the
    others: the chain is judged on the piece between them around its initial pose."""
    loop = CHAINS[name]
    path = tmp_path / f"{name}.xml"
    path.write_text(
        recut.write(loop, 2 if loop.kind == "four-bar" else 1, form="body", ctrlrange=(-0.3, 0.3))
    )
    (report,) = validate_file(path, drawing=False)
    assert report.passed, report.explain()
    assert report.chain["branch"] == (1 if "anti" not in name and name != "crossed" else -1)
    assert report.jacobian is not None
    ratios, matrix = _null_ratios(path, report.jacobian)
    assert np.allclose(matrix, ratios, rtol=JACOBIAN_RTOL, atol=0.0)


def test_slider_crank_driven_at_its_crank_is_judged(tmp_path: Path) -> None:
    loop = recut.slider_crank(0.2, 0.6, 0.05, 0.55)
    xml = recut.write(loop, 1, form="body", ctrlrange=(-0.05, 0.05))
    xml = re.sub(
        r"<actuator>.*</actuator>",
        '<actuator><motor name="crank_motor" joint="O_pin"/></actuator>',
        xml,
        flags=re.S,
    )
    path = tmp_path / "sc.xml"
    path.write_text(xml)
    (report,) = validate_file(path, drawing=False)
    assert report.passed, report.explain()
    assert any("(actuator(s) crank_motor move other joints" in f for f in report.chain["findings"])


def _ranged(lo: float, hi: float) -> str:
    """The parallelogram (piece (0, pi) around theta2 = pi / 2) driven by a motor, its crank
    hinge limited to [lo, hi] in qpos (analytic theta2 = qpos + pi / 2)."""
    xml = recut.write(CHAINS["parallelogram"], 2, form="body", ctrlrange=(-0.05, 0.05))
    xml = re.sub(
        r"<actuator>.*</actuator>", '<actuator><motor name="m" joint="O2_pin"/></actuator>', xml,
        flags=re.S,
    )  # fmt: skip
    xml = xml.replace("<option", '<compiler angle="radian"/><option', 1)
    return xml.replace('<joint name="O2_pin"', f'<joint name="O2_pin" range="{lo!r} {hi!r}"', 1)


@pytest.mark.parametrize(
    ("qpos_range", "stroke", "note"),
    [
        ((-0.1 + 2 * np.pi, 0.2 + 2 * np.pi), (np.pi / 2 - 0.1, np.pi / 2 + 0.2), "range's"),
        ((-0.5, 2.0), (np.pi / 2 - 0.5, np.pi), "clipped to [1.0708, 3.14159]"),
        ((0.0, 0.3), (np.pi / 2, np.pi / 2 + 0.3), "is at an end of the stroke"),
        ((-2.5, -1.8), (0.2 * np.pi, 0.8 * np.pi), "lies outside the piece [0, 3.14159]"),
    ],
    ids=["a-turn-away", "past-the-change-point", "qpos0-at-a-limit", "another-piece"],
)
def test_strokes_are_ordered_inside_the_initial_piece(
    qpos_range: tuple[float, float], stroke: tuple[float, float], note: str
) -> None:
    (chain,) = recognise(mujoco.MjSpec.from_string(_ranged(*qpos_range))).chains
    lo, hi = chain.metadata.stroke
    assert 0.0 <= lo < hi <= np.pi
    assert (lo, hi) == pytest.approx(stroke, abs=1e-5)
    assert any(note in f for f in chain.findings), chain.findings
    assert any("stroke [" in f for f in chain.findings)  # each says where it came from
