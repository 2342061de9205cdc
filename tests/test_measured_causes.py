"""Causes from what was measured: each of the misleading answers the physics review found
(issue 21), on a copy of a bundled model altered with MjSpec, now names what it is."""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

import mujoco
import pytest
from conftest import altered_bundled

from mjcf.bundled import BUNDLED
from sim_validate.errors import MobilityError
from sim_validate.harness.scenario import Scenario
from sim_validate.validate import validate_model
from sim_validate.verdicts.diagnose import rate_cause
from sim_validate.verdicts.dynamics import MIN_COVERAGE
from sim_validate.verdicts.verdict import order_reading

Edit = Callable[[mujoco.MjSpec], None]


def _tilt(joint: str, degrees: float) -> Edit:
    def edit(spec: mujoco.MjSpec) -> None:
        a = math.radians(degrees)
        spec.joint(joint).axis = [math.sin(a), -math.cos(a), 0.0]

    return edit


@pytest.mark.parametrize(
    ("name", "joint"),
    [("cylinder-crank", "crank_hinge"), ("cylinder-crank", "cylinder_hinge"),
     ("four-bar", "coupler_hinge")],
)  # fmt: skip
def test_a_tilted_hinge_is_named_with_its_angle(tmp_path: Path, name: str, joint: str) -> None:
    with pytest.raises(MobilityError, match=rf"hinge '{joint}' is tilted 1 deg") as caught:
        validate_model(altered_bundled(tmp_path, name, _tilt(joint, 1.0), "tilt"))
    assert "exactly one <connect>" not in str(caught.value)


def test_an_inactive_equality_is_named_as_inactive(tmp_path: Path) -> None:
    def inactive(spec: mujoco.MjSpec) -> None:
        spec.equalities[0].active = False

    with pytest.raises(MobilityError, match=r"equality 'loop_Q' is inactive"):
        validate_model(altered_bundled(tmp_path, "cylinder-crank", inactive, "inactive"))


def test_a_divergence_the_servo_drives_is_named_with_kv_dt_and_the_bound(tmp_path: Path) -> None:
    def damped(spec: mujoco.MjSpec) -> None:  # kv 40x the builder's: kv dt / m = 5 > 2
        act = spec.actuator("cylinder")
        bias = act.biasprm.copy()
        bias[2] *= 40
        act.biasprm = bias

    dyn = validate_model(altered_bundled(tmp_path, "cylinder-crank", damped, "kv")).verdicts[
        "dynamics"
    ]
    assert (dyn.passed, dyn.cause) == (False, "divergence")
    assert dyn.details["servo_driven"] is True
    (finding,) = dyn.findings
    for words in ("kv = 1.44e+04", "dt = 0.001 s", "stability bound", "lower kv below"):
        assert words in finding, finding


def test_a_closure_divergence_is_not_blamed_on_the_servo(tmp_path: Path) -> None:
    def stiff(spec: mujoco.MjSpec) -> None:  # solref time constant 50 us < dt, refsafe off
        spec.option.disableflags |= mujoco.mjtDisableBit.mjDSBL_REFSAFE
        for e in spec.equalities:
            e.solref = [5e-5, 0.01]

    dyn = validate_model(altered_bundled(tmp_path, "slider-crank", stiff, "stiff")).verdicts[
        "dynamics"
    ]
    assert (dyn.passed, dyn.cause) == (False, "divergence")
    assert dyn.details["servo_driven"] is False
    assert "solref time constant" in dyn.findings[0]


@pytest.mark.parametrize(
    ("order", "share", "clamped", "damped", "cause"),
    [
        (8.4, 1.0, False, False, "integration"),  # 1.03e-2 at dt, 3.05e-5 at dt / 2
        (1.06, 1.0, False, False, "compliance"),  # MuJoCo's default solref, measured
        (0.05, 0.1, False, False, "compliance"),  # does not shrink with the step
        (1.0, 0.1, False, False, "integration"),
        (1.06, 1.0, False, True, "integration"),  # an implicit integrator meeting damping
        (0.05, 1.0, True, False, "integration"),  # a refsafe clamp: the timestep's
    ],
)
def test_the_order_of_convergence_is_read_one_way(
    order: float, share: float, clamped: bool, damped: bool, cause: str
) -> None:
    assert rate_cause(order, share, clamped=clamped, damped=damped) == cause
    reading = order_reading(order)
    assert ("does not shrink" in reading) == (order < 0.5)


def test_a_short_duration_fails_coverage_naming_the_duration_that_would_do() -> None:
    for name in ("cylinder-crank", "excavator"):
        report = validate_model(BUNDLED[name].path, scenario=Scenario(duration=0.15))
        dyn = report.verdicts["dynamics"]
        assert (dyn.passed, dyn.cause) == (False, "coverage"), dyn.findings
        (finding,) = dyn.findings
        assert "--duration 0.15 s is too short" in finding and "would judge all of it" in finding
        needed = float(finding.split("--duration ")[-1].split(" s or more")[0])
        again = validate_model(BUNDLED[name].path, scenario=Scenario(duration=needed))
        assert again.passed, again.explain()
        assert again.verdicts["dynamics"].coverage["usable_fraction"] >= MIN_COVERAGE


def test_a_load_its_servo_cannot_hold_is_named(tmp_path: Path) -> None:
    def heavy(spec: mujoco.MjSpec) -> None:  # a 45 t bucket on the bundled servo
        spec.geom("bucket_mass").mass = 100 * spec.geom("bucket_mass").mass

    dyn = validate_model(altered_bundled(tmp_path, "excavator", heavy, "heavy")).verdicts[
        "dynamics"
    ]
    assert (dyn.passed, dyn.cause) == (False, "tracking")
    assert "cannot hold the mechanism's load" in dyn.findings[0]
    assert not any("compliance" in f or "too soft" in f for f in dyn.findings)


def test_an_output_off_its_plan_fails_tracking(tmp_path: Path) -> None:
    """A servo whose force is clamped to 0.2 N m, without gravity: the drive feeds it the
    force the planned motion needs (inertia and load), the clamp cuts it, and the crank
    swings past its plan (1.4 of the excursion, measured); the verdict does not judge that
    motion as if it were the planned one. (A servo 1e4 times too soft no longer lags: the
    fed force moves the chain; its clamped ctrlrange fails coverage.)"""

    def soft(spec: mujoco.MjSpec) -> None:
        act = spec.actuator("crank_motor")
        act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.forcerange = [-0.2, 0.2]

    path = altered_bundled(tmp_path, "four-bar", soft, "soft")
    dyn = validate_model(path, scenario=Scenario(gravity=False)).verdicts["dynamics"]
    assert (dyn.passed, dyn.cause) == (False, "tracking"), dyn.findings
    assert dyn.details["tracking"]["relative"] > 0.05
    assert "left the planned motion" in dyn.findings[0]


@pytest.mark.slow
@pytest.mark.parametrize("integrator", ["RK4", "implicit"])
@pytest.mark.parametrize("name", list(BUNDLED))
def test_every_bundled_model_judges_its_stroke_or_fails_coverage(
    tmp_path: Path, name: str, integrator: str
) -> None:
    def edit(spec: mujoco.MjSpec) -> None:
        spec.option.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{integrator.upper()}")

    for duration in (2.0, 0.5):
        path = altered_bundled(tmp_path, name, edit, f"{integrator}-{duration}")
        dyn = validate_model(path, scenario=Scenario(duration=duration)).verdicts["dynamics"]
        judged = dyn.coverage["usable_fraction"] >= MIN_COVERAGE
        assert judged or dyn.cause == "coverage", (duration, dyn.coverage, dyn.findings)
        if dyn.passed:
            assert judged
