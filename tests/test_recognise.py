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

from mjcf.errors import MetadataError
from mjcf.model.custom_fields import read_chains, read_metadata, write_metadata
from mjcf.model.loader import load_model, validate
from mjcf.model.measure import compare_geometry, measure_geometry, pose_qpos
from mjcf.recognition.annotate import annotate, compare_declared
from mjcf.recognition.recognise import recognise
from tests.conftest import FIVE_BAR, bundled_names, run_main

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
    and the same errors (geometry and kinematics to 1e-12, dynamics to 1e-5 relative: the
    copy's metadata, measured from the model, differs in the last bits, and over the
    excavator's 5.7 s plan the dynamics errors then differ by 2.3e-6 relative).
    Run with --duration 0.5 (the plan stretches it as the rate bound needs)."""
    from sim_validate import validate_model
    from sim_validate.harness.scenario import Scenario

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
            assert abs(v1.error - v0.error) <= 1e-5 * max(v0.error, 1e-12) + 1e-12, key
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
    bad.write_text(FIVE_BAR.replace('name="jd" axis="0 1 0"', 'name="jd" axis="0.3 1 0"'))
    refused = run_main(["annotate", str(bad), "-o", str(tmp_path / "x.xml")], capfd)
    assert refused.returncode == 2 and "not judged (spatial)" in refused.stderr
    assert len(refused.stderr.strip().splitlines()) == 1 and not (tmp_path / "x.xml").exists()
