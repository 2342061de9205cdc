"""Every model file in mjcf/ compiles, simulates cleanly, has mobility one, closes its loops
at qpos0 and measures as the chain its metadata declares (that the bundled files are the
builder's models: tests/test_model_diff.py)."""

from __future__ import annotations

import math
from pathlib import Path

import mujoco
import numpy as np
import pytest

from analytic.series import Series
from mjcf.bundled import BUNDLED, MODEL_DIR
from mjcf.model.constraints import (
    RANK_TOL,
    equality_jacobian,
    loop_residual,
    mobility,
    nonzero_rows,
)
from mjcf.model.loader import LoadedModel, load_model
from mjcf.model.measure import compare_geometry, measure_geometry

MODEL_FILES = sorted(MODEL_DIR.glob("*.xml"))
# The initial pose is solved analytically and written at full precision: residual ~1e-16 m.
RESIDUAL_TOL = 1e-10  # [m]
GEOMETRY_TOL = 1e-9  # [m], [rad]
DURATION = 2.0  # [s] simulated


def drive(loaded: LoadedModel, *, duration: float = DURATION) -> tuple[mujoco.MjData, float]:
    """Run the harness's stroke: the input out to 95 % of the stroke and back by a
    (1 - cos) profile through the model's own servo. Returns the data and the largest loop
    residual seen [m]."""
    model, md = loaded.model, loaded.metadata
    data = mujoco.MjData(model)
    act = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, md.actuator)
    offset = md.joint(md.input_joint).offset
    lo, hi = md.stroke
    x0, target = md.initial_input, hi - 0.05 * (hi - lo)
    worst = 0.0
    for k in range(round(duration / model.opt.timestep)):
        t = (k + 1) * model.opt.timestep
        data.ctrl[act] = x0 + (target - x0) * (1 - math.cos(2 * math.pi * t / duration)) / 2
        data.ctrl[act] -= offset
        mujoco.mj_step(model, data)
        worst = max(worst, loop_residual(data))
    return data, worst


@pytest.fixture(params=MODEL_FILES, ids=[p.stem for p in MODEL_FILES])
def loaded(request: pytest.FixtureRequest) -> LoadedModel:
    path: Path = request.param
    return load_model(path)


def test_every_bundled_model_has_a_file() -> None:
    assert {m.path for m in BUNDLED.values()} <= set(MODEL_FILES)
    assert len(MODEL_FILES) >= 4


def test_steps_two_seconds_without_warnings(
    loaded: LoadedModel, monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    monkeypatch.chdir(tmp_path)  # MuJoCo writes MUJOCO_LOG.TXT here if it warns
    data, worst = drive(loaded)
    raised = {
        w.name: data.warning[int(w)].number
        for w in mujoco.mjtWarning.__members__.values()
        if int(w) < len(data.warning) and data.warning[int(w)].number
    }
    assert raised == {}
    assert data.time == pytest.approx(DURATION)
    assert np.all(np.isfinite(data.qpos)) and np.all(np.isfinite(data.qvel))
    # Under actuation and gravity the stiff closure keeps the loops within a micrometre.
    assert worst < 1e-5


def test_mobility_is_one(loaded: LoadedModel) -> None:
    model = loaded.model
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    jac = equality_jacobian(model, data)
    rows = nonzero_rows(jac)
    assert rows.shape[0] == 2 * len(loaded.metadata.loops)  # the y row of each connect is 0
    sigma = np.linalg.svd(rows, compute_uv=False)
    # Rank by SVD with tolerance RANK_TOL (1e-9) relative to the largest singular value;
    # the smallest kept singular value of the bundled models is far above it.
    assert int(np.sum(sigma > RANK_TOL * sigma[0])) == model.nv - 1
    assert sigma[-1] / sigma[0] > 1e-3
    assert mobility(model, data) == 1


def test_initial_pose_closes_the_loops(loaded: LoadedModel) -> None:
    data = mujoco.MjData(loaded.model)
    mujoco.mj_forward(loaded.model, data)
    assert data.ne == 3 * len(loaded.metadata.loops)
    assert loop_residual(data) <= RESIDUAL_TOL


def test_measured_geometry_matches_metadata(loaded: LoadedModel) -> None:
    measured = measure_geometry(loaded)
    assert compare_geometry(loaded.metadata, measured, tol=GEOMETRY_TOL) == []
    for name, value in loaded.metadata.parameters.items():
        assert measured.parameters[name] == pytest.approx(value, abs=GEOMETRY_TOL)
    assert measured.branch == loaded.metadata.branch


def test_every_element_is_named(loaded: LoadedModel) -> None:
    model = loaded.model
    for obj, count in [
        (mujoco.mjtObj.mjOBJ_BODY, model.nbody),
        (mujoco.mjtObj.mjOBJ_JOINT, model.njnt),
        (mujoco.mjtObj.mjOBJ_GEOM, model.ngeom),
        (mujoco.mjtObj.mjOBJ_SITE, model.nsite),
        (mujoco.mjtObj.mjOBJ_EQUALITY, model.neq),
        (mujoco.mjtObj.mjOBJ_ACTUATOR, model.nu),
        (mujoco.mjtObj.mjOBJ_CAMERA, model.ncam),
        (mujoco.mjtObj.mjOBJ_LIGHT, model.nlight),
    ]:
        start = 1 if obj == mujoco.mjtObj.mjOBJ_BODY else 0  # the world body
        assert all(mujoco.mj_id2name(model, obj, i) for i in range(start, count)), obj
    assert model.ncam >= 1 and model.nlight >= 1


def test_conventions(loaded: LoadedModel) -> None:
    """Plane x-z, hinge axes (0, -1, 0), Euler at 1 ms, Newton, contacts off, gravity on,
    position servos, every connect in site form with the loop class."""
    model = loaded.model
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    for j in range(model.njnt):
        if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE:
            np.testing.assert_allclose(data.xaxis[j], [0, -1, 0], atol=1e-12)
    np.testing.assert_allclose(data.site_xpos[:, 1], 0.0, atol=1e-12)
    assert model.opt.timestep == 1e-3
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_EULER
    assert model.opt.solver == mujoco.mjtSolver.mjSOL_NEWTON
    assert model.opt.tolerance == 1e-10
    assert model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT
    assert model.opt.gravity[2] < 0
    assert np.all(model.eq_type == mujoco.mjtEq.mjEQ_CONNECT)
    assert np.all(model.eq_objtype == mujoco.mjtObj.mjOBJ_SITE)
    md = loaded.metadata
    act = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, md.actuator)
    assert model.actuator_biastype[act] == mujoco.mjtBias.mjBIAS_AFFINE  # a position servo
    np.testing.assert_allclose(model.actuator_ctrlrange[act], md.stroke)


def test_masses_are_realistic(loaded: LoadedModel) -> None:
    masses = loaded.model.body_mass[1:]
    assert np.all(masses > 0.1)
    if loaded.metadata.kind == "excavator":
        bucket = mujoco.mj_name2id(loaded.model, mujoco.mjtObj.mjOBJ_BODY, "bucket")
        assert 400 < loaded.model.body_mass[bucket] < 700
    else:
        assert np.all(masses < 20)


@pytest.mark.parametrize("name", list(BUNDLED))
def test_bundled_stroke_keeps_away_from_singularities(name: str) -> None:
    """The stroke lies inside the input range, >= 10 % of it from every singularity."""
    bundled = BUNDLED[name]
    chain = bundled.chain()
    lo, hi = bundled.stroke
    if isinstance(chain, Series):
        r_lo, r_hi = chain.input_range(branch=bundled.branch)
    else:
        r_lo, r_hi = chain.input_range()
    margin = 0.1 * (r_hi - r_lo)
    assert r_lo < lo < hi < r_hi
    assert bundled.initial_input == lo
    for sing in chain.singularities(branch=bundled.branch):
        assert sing.input < lo - margin or sing.input > hi + margin, sing
