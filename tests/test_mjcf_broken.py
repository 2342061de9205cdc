"""Deliberately broken copies of the bundled models are reported by name: which parameter,
declared vs measured; which field is missing or mistyped; which name does not exist and
which do. And the loader's refusals of files that are no model at all."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import mujoco
import numpy as np
import pytest

from mjcf.build.xml_writer import to_xml
from mjcf.bundled import BUNDLED
from mjcf.errors import MetadataError, ModelCompileError, ModelError, ModelFileError
from mjcf.model.custom_fields import PREFIX
from mjcf.model.loader import load_model, load_spec
from mjcf.model.measure import Mismatch, compare_geometry, measure_geometry

Edit = Callable[[mujoco.MjSpec], None]


def broken(tmp_path: Path, name: str, edit: Edit) -> Path:
    """A copy of bundled model `name` with `edit` applied to its spec, written at full
    precision to tmp_path."""
    spec = load_spec(BUNDLED[name].path)
    edit(spec)
    path = tmp_path / f"broken_{name}.xml"
    path.write_text(to_xml(spec))
    return path


def mismatches(path: Path) -> dict[str, Mismatch]:
    loaded = load_model(path)
    return {m.parameter: m for m in compare_geometry(loaded.metadata, measure_geometry(loaded))}


# --- geometry that disagrees with the metadata -------------------------------------


def _lengthen_crank(spec: mujoco.MjSpec) -> None:
    """The crank 1 % too long: its tip site (where the loop closes) moved out along it."""
    site = spec.site("Q_crank")
    site.pos = np.asarray(site.pos) * 1.01


def test_link_one_percent_too_long(tmp_path: Path) -> None:
    found = mismatches(broken(tmp_path, "cylinder-crank", _lengthen_crank))
    assert found["l2"].declared == 0.3
    assert found["l2"].measured == pytest.approx(0.303, rel=1e-12)
    assert found["l2"].unit == "m"
    assert "l2: declared 0.3 m, measured 0.303 m" in str(found["l2"])
    assert found["loop_residual"].measured > 1e-3  # the loop no longer closes at qpos0
    assert {"l1", "e"}.isdisjoint(found)


def test_declared_length_one_percent_off(tmp_path: Path) -> None:
    def edit(spec: mujoco.MjSpec) -> None:
        spec.numeric(PREFIX + "parameter:out.l3").data = [0.62 * 1.01]

    found = mismatches(broken(tmp_path, "excavator", edit))
    assert set(found) == {"out.l3"}
    assert found["out.l3"].declared == pytest.approx(0.6262)
    assert found["out.l3"].measured == pytest.approx(0.62, abs=1e-12)


def test_offset_sign_flipped(tmp_path: Path) -> None:
    def edit(spec: mujoco.MjSpec) -> None:
        spec.numeric(PREFIX + "parameter:e").data = [-0.05]

    found = mismatches(broken(tmp_path, "cylinder-crank", edit))
    assert found["e"].declared == -0.05
    assert found["e"].measured == pytest.approx(0.05, abs=1e-12)
    assert "e: declared -0.05 m, measured 0.05 m" in str(found["e"])


def test_slider_offset_sign_flipped(tmp_path: Path) -> None:
    def edit(spec: mujoco.MjSpec) -> None:
        spec.numeric(PREFIX + "parameter:e").data = [-0.05]

    found = mismatches(broken(tmp_path, "slider-crank", edit))
    assert (found["e"].declared, round(found["e"].measured, 12)) == (-0.05, 0.05)


def test_wrong_branch_and_initial_input(tmp_path: Path) -> None:
    def edit(spec: mujoco.MjSpec) -> None:
        spec.numeric(PREFIX + "branch").data = [-1]
        spec.numeric(PREFIX + "initial_input").data = [1.2]

    found = mismatches(broken(tmp_path, "four-bar", edit))
    assert (found["branch"].declared, found["branch"].measured) == (-1, 1)
    assert found["initial_input"].declared == 1.2
    assert found["initial_input"].measured == pytest.approx(1.1, abs=1e-12)
    assert found["initial_input"].unit == "rad"


def test_alpha_off(tmp_path: Path) -> None:
    def edit(spec: mujoco.MjSpec) -> None:
        spec.numeric(PREFIX + "parameter:alpha").data = [3.01]

    found = mismatches(broken(tmp_path, "excavator", edit))
    assert set(found) == {"alpha"} and found["alpha"].unit == "rad"


# --- metadata missing, mistyped, naming what does not exist -------------------------


def _delete(field: str) -> Edit:
    def edit(spec: mujoco.MjSpec) -> None:
        elem = spec.numeric(PREFIX + field) or spec.text(PREFIX + field)
        spec.delete(elem)

    return edit


def _retype_as_text(field: str, value: str) -> Edit:
    def edit(spec: mujoco.MjSpec) -> None:
        spec.delete(spec.numeric(PREFIX + field))
        spec.add_text(name=PREFIX + field, data=value)

    return edit


def _set_text(field: str, value: str) -> Edit:
    def edit(spec: mujoco.MjSpec) -> None:
        spec.text(PREFIX + field).data = value

    return edit


def _set_numeric(field: str, value: list[float], size: int | None = None) -> Edit:
    def edit(spec: mujoco.MjSpec) -> None:
        spec.numeric(PREFIX + field).size = size or len(value)
        spec.numeric(PREFIX + field).data = value

    return edit


def _rename_joint(old: str, new: str) -> Edit:
    def edit(spec: mujoco.MjSpec) -> None:
        spec.joint(old).name = new

    return edit


def _strip_metadata(spec: mujoco.MjSpec) -> None:
    for elem in [*spec.numerics, *spec.texts]:
        spec.delete(elem)


def _retarget_actuator(spec: mujoco.MjSpec) -> None:
    spec.actuator("cylinder").target = "crank_hinge"


BAD_METADATA = [
    ("no-metadata", "cylinder-crank", _strip_metadata, r"(?s)carries no sim_validate metadata.*"
     r"sim_validate:kind.*sim_validate:stroke"),
    ("stroke-missing", "cylinder-crank", _delete("stroke"),
     r"field sim_validate:stroke is missing; add <numeric"),
    ("kind-missing", "four-bar", _delete("kind"), r"field sim_validate:kind is missing"),
    ("parameter-missing", "cylinder-crank", _delete("parameter:l2"),
     r"parameters of 'cylinder-crank': missing l2"),
    ("stroke-as-text", "cylinder-crank", _retype_as_text("stroke", "0.26 0.73"),
     r"sim_validate:stroke must be a <numeric> holding \[lo, hi\].*found a <text> '0.26 0.73'"),
    ("stroke-size", "slider-crank", _set_numeric("stroke", [0.33, 0.4, 0.5], size=3),
     r"sim_validate:stroke must hold 2 value\(s\).*found 3"),
    ("branch-zero", "four-bar", _set_numeric("branch", [0]),
     r"sim_validate:branch must hold \+1 or -1"),
    ("joint-map-garbled", "four-bar", _set_text("joint:crank_hinge", "role=input theta2"),
     r"sim_validate:joint:crank_hinge must read 'role=R coordinate=C.*found 'role=input theta2'"),
    ("unknown-kind", "four-bar", _set_text("kind", "scissor-lift"),
     r"kind is 'scissor-lift'.*known kinds: 'cylinder-crank', 'four-bar'"),
    ("non-positive-length", "cylinder-crank", _set_numeric("parameter:l1", [0.0]),
     r"parameters are invalid.*l1=0\.0"),
    ("joint-not-in-model", "cylinder-crank", _rename_joint("crank_hinge", "crank_pivot"),
     r"joint 'crank_hinge' \(metadata sim_validate:joint:crank_hinge\) not found.*"
     r"joints in model: 'crank_pivot', 'cylinder_hinge', 'piston_slide'"),
    ("input-joint-unmapped", "slider-crank", _set_text("input_joint", "slide"),
     r"input_joint names joint 'slide'.*mapped joints: 'crank_hinge', 'rod_hinge'"),
    ("site-not-in-model", "excavator", _set_text("site:out.O4", "O4_arm"),
     r"site 'O4_arm' \(metadata sim_validate:site:out.O4\) not found.*; sites in model: 'R', "),
    ("actuator-not-in-model", "four-bar", _set_text("actuator", "motor"),
     r"actuator 'motor' .* not found.*actuators in model: 'crank_motor'"),
    ("actuator-off-input", "cylinder-crank", _retarget_actuator,
     r"no actuator on the input joint 'piston_slide'.*drives joint 'crank_hinge'"),
    ("coordinate-unknown", "slider-crank", _set_text("joint:rod_hinge",
     "role=coupler coordinate=phi relative_to=theta2"), r"coordinate 'phi'.*coordinates: 'x'"),
    ("unit-wrong", "excavator", _set_text("unit:alpha", "m"), r"units \{'alpha': 'm'\}"),
    ("unknown-field", "four-bar", lambda s: s.add_text(name=PREFIX + "colour", data="red"),
     r"unknown metadata field\(s\) 'sim_validate:colour'"),
]  # fmt: skip


@pytest.mark.parametrize(
    ("name", "edit", "match"),
    [case[1:] for case in BAD_METADATA],
    ids=[case[0] for case in BAD_METADATA],
)
def test_bad_metadata_is_named(tmp_path: Path, name: str, edit: Edit, match: str) -> None:
    path = broken(tmp_path, name, edit)
    with pytest.raises(MetadataError, match=match) as info:
        load_model(path)
    assert str(path) in str(info.value) or "no sim_validate" in str(info.value)


# --- files that are no model --------------------------------------------------------

BAD_FILES = [
    ("missing", None, ModelFileError, r"does not exist"),
    ("empty", "  \n", ModelFileError, r"is empty"),
    ("not-xml", "l1 = 0.5\n", ModelFileError, r"is not XML"),
    ("not-mjcf", '<robot name="r"/>', ModelFileError, r"root element is <robot>.*<mujoco>"),
    ("compile-error", '<mujoco>\n<worldbody>\n<geom type="sphere" size="-1"/>\n'
     "</worldbody>\n</mujoco>", ModelCompileError, r"(?s)MuJoCo cannot compile.*line 3"),
    ("unknown-element", "<mujoco>\n  <wheels/>\n</mujoco>", ModelCompileError,
     r"(?s)Schema violation.*line 2"),
    ("plain-mjcf", "<mujoco><worldbody/></mujoco>", MetadataError,
     r"(?s)no sim_validate metadata.*sim_validate:schema"),
]  # fmt: skip


@pytest.mark.parametrize(
    ("text", "error", "match"), [c[1:] for c in BAD_FILES], ids=[c[0] for c in BAD_FILES]
)
def test_bad_files_are_refused(
    tmp_path: Path, text: str | None, error: type[ModelError], match: str
) -> None:
    path = tmp_path / "model.xml"
    if text is not None:
        path.write_text(text)
    with pytest.raises(error, match=match):
        load_model(path)
    if error is ModelFileError:
        with pytest.raises(error, match=match):
            load_spec(path)


def test_errors_are_project_errors() -> None:
    from analytic.errors import SimValidateError

    for err in (ModelFileError, ModelCompileError, MetadataError):
        assert issubclass(err, ModelError) and issubclass(err, SimValidateError)
