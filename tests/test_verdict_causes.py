"""Verdicts that cannot pass on nothing or fail a correct model: copies of the bundled models
altered with MjSpec (as their users alter them), each judged with the right answer and cause.

Physics that does not change the kinematics passes; a drive that cannot sweep the stroke
fails `coverage`; softened closures fail `compliance`; a timestep too large for the closure
fails `integration`; a wrong link fails `geometry` with no compliance advice.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import mujoco
import pytest
from conftest import altered_bundled, default_softness

from mjcf.build.builder import new_model
from mjcf.build.xml_writer import to_xml
from mjcf.bundled import BUNDLED
from mjcf.errors import MetadataError
from sim_validate.harness.scenario import Scenario
from sim_validate.validate import ModelReport, validate_model

Edit = Callable[[mujoco.MjSpec], None]


def _gear2(spec: mujoco.MjSpec) -> None:
    spec.actuators[0].gear[0] = 2.0


def _narrow_ctrlrange(spec: mujoco.MjSpec) -> None:
    act = spec.actuators[0]
    lo, hi = act.ctrlrange
    act.ctrlrange = [lo, lo + 0.5 * (hi - lo)]


def _damping(spec: mujoco.MjSpec) -> None:
    for j in spec.joints:
        if j.type == mujoco.mjtJoint.mjJNT_HINGE:
            j.damping[0] = 10.0


def _armature(spec: mujoco.MjSpec) -> None:
    for j in spec.joints:
        j.armature = 0.05


def _springs(spec: mujoco.MjSpec) -> None:
    for j in spec.joints:
        if j.type == mujoco.mjtJoint.mjJNT_HINGE:
            j.stiffness[0] = 5.0
            j.springref = 0.3


def _frictionloss(spec: mujoco.MjSpec) -> None:
    for j in spec.joints:
        j.frictionloss = 0.5


def _integrator(which: mujoco.mjtIntegrator) -> Edit:
    def edit(spec: mujoco.MjSpec) -> None:
        spec.option.integrator = which

    return edit


def _velocity_servo(spec: mujoco.MjSpec) -> None:
    act = spec.actuators[0]
    act.set_to_velocity(kv=abs(float(act.biasprm[2])))
    act.ctrlrange = [-2.0, 2.0]  # [m/s]: a velocity servo's range is a speed


def _motor(spec: mujoco.MjSpec) -> None:
    spec.actuators[0].set_to_motor()


def _own_timestep(spec: mujoco.MjSpec) -> None:
    spec.option.timestep = 5e-4


def _solref(spec: mujoco.MjSpec) -> None:
    for e in spec.equalities:
        e.solref = [0.02, 1.0]  # MuJoCo's default, solimp kept at 0.9999


def _solimp(spec: mujoco.MjSpec) -> None:
    # solref kept at the builder's stiff direct form. Measured with it (cylinder crank):
    # MuJoCo's default solimp (0.9 0.95) 1.3e-5, 0.5 0.6 9.5e-5, both within the tolerance
    # (the baseline catches them: 5.7x and 40x the stored figure), 0.3 0.4 1.7e-4.
    for e in spec.equalities:
        e.solimp = [0.3, 0.4, 0.001, 0.5, 2.0]


def _timestep_too_large(spec: mujoco.MjSpec) -> None:
    # A closure in the standard form at 5 ms, run at 8 ms: MuJoCo's refsafe raises the time
    # constant to 2 dt = 16 ms, softer than written, by the timestep (1.7e-4, order 1.95;
    # at 4 ms the plan, slowed to the rate bound, judges it at 8.6e-5, within tolerance).
    spec.option.timestep = 8e-3
    for e in spec.equalities:
        e.solref = [0.005, 1.0]


def _verdicts(report: ModelReport) -> dict[str, tuple[bool, str | None]]:
    return {k: (v.passed, v.cause) for k, v in report.verdicts.items()}


CORRECT: list[tuple[str, Edit, str]] = [
    ("cylinder-crank", _damping, "damping"),
    ("excavator", _damping, "damping"),
    ("cylinder-crank", _armature, "armature"),
    ("cylinder-crank", _springs, "springs"),
    ("four-bar", _springs, "springs"),
    ("cylinder-crank", _frictionloss, "frictionloss"),
    ("cylinder-crank", _integrator(mujoco.mjtIntegrator.mjINT_IMPLICITFAST), "implicitfast"),
    ("slider-crank", _integrator(mujoco.mjtIntegrator.mjINT_IMPLICITFAST), "implicitfast"),
    ("cylinder-crank", _integrator(mujoco.mjtIntegrator.mjINT_RK4), "rk4"),
    ("excavator", _integrator(mujoco.mjtIntegrator.mjINT_RK4), "rk4"),
    ("cylinder-crank", _velocity_servo, "velocity-servo"),
    ("four-bar", _motor, "motor"),
    ("cylinder-crank", _own_timestep, "own-timestep"),
]


@pytest.mark.parametrize(("name", "edit", "tag"), CORRECT, ids=[f"{n}-{t}" for n, _, t in CORRECT])
def test_physics_that_keeps_the_kinematics_passes(
    tmp_path: Path, name: str, edit: Edit, tag: str
) -> None:
    report = validate_model(altered_bundled(tmp_path, name, edit, tag))
    assert report.passed, report.explain()
    dyn = report.verdicts["dynamics"]
    assert dyn.coverage["planned_fraction"] >= 0.9
    assert dyn.coverage["judged_samples"] >= 200


def test_the_models_own_timestep_is_used(tmp_path: Path) -> None:
    report = validate_model(altered_bundled(tmp_path, "cylinder-crank", _own_timestep, "dt"))
    assert report.verdicts["dynamics"].details["timestep"] == 5e-4
    asked = validate_model(
        altered_bundled(tmp_path, "cylinder-crank", _own_timestep, "dt2"),
        scenario=Scenario(timestep=1e-3),
    )
    assert asked.verdicts["dynamics"].details["timestep"] == 1e-3


def test_a_short_duration_passes_correct_models() -> None:
    for model in BUNDLED.values():
        report = validate_model(model.path, scenario=Scenario(duration=0.5))
        assert report.passed, report.explain()


@pytest.mark.parametrize("name", ["excavator", "four-bar", "cylinder-crank"])
def test_a_gear_the_ctrlrange_was_not_scaled_for_fails_coverage(tmp_path: Path, name: str) -> None:
    report = validate_model(altered_bundled(tmp_path, name, _gear2, "gear2"))
    dyn = report.verdicts["dynamics"]
    assert (dyn.passed, dyn.cause) == (False, "coverage")
    assert dyn.coverage["planned_fraction"] < 0.9
    assert any("gear 2" in f and "ctrlrange" in f for f in dyn.findings)


def test_a_velocity_servo_too_slow_for_the_duration_fails_coverage(tmp_path: Path) -> None:
    def slow(spec: mujoco.MjSpec) -> None:
        _velocity_servo(spec)
        spec.actuators[0].ctrlrange = [-0.05, 0.05]  # [m/s]: the stroke needs ~20 s

    report = validate_model(altered_bundled(tmp_path, "cylinder-crank", slow, "slow"))
    dyn = report.verdicts["dynamics"]
    assert (dyn.passed, dyn.cause) == (False, "coverage")
    assert any("--duration" in f for f in dyn.findings)


def test_a_ctrlrange_narrower_than_the_stroke_fails_coverage(tmp_path: Path) -> None:
    report = validate_model(
        altered_bundled(tmp_path, "cylinder-crank", _narrow_ctrlrange, "narrow")
    )
    dyn = report.verdicts["dynamics"]
    assert (dyn.passed, dyn.cause) == (False, "coverage")


def test_an_output_equal_to_the_input_is_refused(tmp_path: Path) -> None:
    def output_is_input(spec: mujoco.MjSpec) -> None:
        spec.text("sim_validate:output_joints").data = "piston_slide"

    path = altered_bundled(tmp_path, "cylinder-crank", output_is_input, "same")
    with pytest.raises(MetadataError, match="is the input joint"):
        validate_model(path)


@pytest.mark.parametrize(
    ("edit", "tag"), [(_solref, "solref"), (_solimp, "solimp"), (default_softness, "both")]
)
def test_softened_closures_fail_with_compliance(tmp_path: Path, edit: Edit, tag: str) -> None:
    report = validate_model(altered_bundled(tmp_path, "cylinder-crank", edit, tag))
    verdicts = _verdicts(report)
    assert verdicts["geometry"] == (True, None) and verdicts["kinematics"] == (True, None)
    assert verdicts["dynamics"] == (False, "compliance")
    assert any("too soft" in f for f in report.verdicts["dynamics"].findings)


def test_a_timestep_too_large_for_the_closure_fails_with_integration(tmp_path: Path) -> None:
    report = validate_model(altered_bundled(tmp_path, "cylinder-crank", _timestep_too_large, "dt"))
    dyn = report.verdicts["dynamics"]
    assert (dyn.passed, dyn.cause) == (False, "integration")
    assert any("reduce the timestep" in f for f in dyn.findings)


def test_a_link_one_percent_long_fails_geometry_without_compliance_advice(
    tmp_path: Path,
) -> None:
    """A model of a crank 1 % longer than its metadata declares (the builder's, l2 = 0.303 m
    against a declared 0.3 m)."""
    b = BUNDLED["cylinder-crank"]
    built = new_model(b.kind, {**b.parameters, "l2": 0.303}, branch=b.branch, stroke=b.stroke)
    built.spec.numeric("sim_validate:parameter:l2").data = [0.3]
    path = tmp_path / "long.xml"
    path.write_text(to_xml(built.spec, {}))
    report = validate_model(path)
    geo = report.verdicts["geometry"]
    assert (geo.passed, geo.cause) == (False, "geometry")
    for v in report.verdicts.values():
        assert v.cause in (None, "geometry"), (v.name, v.cause)
        assert not any("solref" in f or "too soft" in f for f in v.findings), v.findings


@pytest.mark.parametrize(
    ("kind", "seed", "index"), [("cylinder-crank", 11, 299), ("excavator", 12, 260)]
)
def test_designs_that_failed_a_correct_model_pass_at_the_floor(
    kind: str, seed: int, index: int
) -> None:
    """The issue's two: a stroke ending 1 mm short of a dead centre (the old drive's servo
    overshot over it: 2.04), and an excavator at 1.24e-4 of real Euler error under the old
    drive. Planned from the output: 9.2e-7 and 1.9e-6 measured."""
    import itertools

    from sim_validate.studies.designs import draw_designs
    from sim_validate.studies.sweep import evaluate_design

    design = next(itertools.islice(draw_designs(kind, index + 1, seed), index, None))
    result = evaluate_design(design, Scenario())
    assert result.passed, result.failure
    assert dict((n, e) for n, e, _ in result.errors)["dynamics"] <= 1e-5
