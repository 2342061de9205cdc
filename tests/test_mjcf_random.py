"""Builder models of seeded random parameters close their loops at qpos0, have mobility one
and measure as the chain they declare; new_model picks a usable stroke for each."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import pytest

from analytic.errors import ParameterError
from analytic.series import Series
from mjcf.build.builder import new_model
from mjcf.build.strokes import STROKE_CLEARANCE, default_stroke
from mjcf.bundled import BUNDLED
from mjcf.kinds import make_chain
from mjcf.model.constraints import loop_residual, mobility
from mjcf.model.loader import load_model
from mjcf.model.measure import compare_geometry, measure_geometry

RESIDUAL_TOL = 1e-10  # [m]
GEOMETRY_TOL = 1e-9  # [m], [rad]
CASES_PER_KIND = 4


def _draw(kind: str, rng: np.random.Generator) -> tuple[dict[str, float], Any]:
    """Random parameters [m, rad] of a `kind` chain and a branch (may not assemble)."""
    u = rng.uniform
    branch: Any = int(rng.choice([1, -1]))
    if kind == "cylinder-crank":
        l1 = u(0.2, 2.0)
        l2 = u(0.2, 0.9) * l1
        return {"l1": l1, "l2": l2, "e": u(-0.5, 0.5) * l2}, branch
    if kind == "four-bar":
        return {k: u(0.1, 1.0) for k in ("l1", "l2", "l3", "l4")}, branch
    if kind == "slider-crank":
        l2 = u(0.05, 0.5)
        return {"l2": l2, "l3": u(1.5, 4.0) * l2, "e": u(-0.5, 0.5) * l2}, branch
    params = {k: v * u(0.93, 1.07) for k, v in BUNDLED["excavator"].parameters.items()}
    params["e"] = u(-0.05, 0.05)
    if rng.random() < 0.5:
        params["out.l2"] = params["l2"]  # the shared pin; otherwise part-way along
    return params, (1, -1)


def _random_case(kind: str, seed: int) -> tuple[dict[str, float], Any]:
    """The first draw of `seed`'s stream that assembles and leaves a default stroke."""
    rng = np.random.default_rng(seed)
    for _ in range(200):
        params, branch = _draw(kind, rng)
        try:
            default_stroke(make_chain(kind, params), branch=branch)
        except ParameterError:
            continue
        return params, branch
    raise AssertionError(f"no valid {kind} drawn from seed {seed}")


CASES = [
    (kind, seed)
    for i, kind in enumerate(("cylinder-crank", "four-bar", "slider-crank", "excavator"))
    for seed in range(100 * i, 100 * i + CASES_PER_KIND)
]


@pytest.mark.parametrize(("kind", "seed"), CASES, ids=[f"{k}-seed{s}" for k, s in CASES])
def test_random_model_is_exact(kind: str, seed: int, tmp_path: Path) -> None:
    params, branch = _random_case(kind, seed)
    path = tmp_path / f"{kind}.xml"
    built = new_model(kind, params, branch=branch, path=path)
    loaded = load_model(path)  # through the file: full-precision XML
    assert loaded.metadata == built.metadata
    data = mujoco.MjData(loaded.model)
    mujoco.mj_forward(loaded.model, data)
    assert loop_residual(data) <= RESIDUAL_TOL
    assert mobility(loaded.model, data) == 1
    measured = measure_geometry(loaded)
    assert compare_geometry(loaded.metadata, measured, tol=GEOMETRY_TOL) == []
    # The default stroke keeps its margin from every singularity.
    chain = loaded.chain()
    lo, hi = loaded.metadata.stroke
    r_lo, r_hi = (
        chain.input_range(branch=branch) if isinstance(chain, Series) else chain.input_range()
    )
    margin = STROKE_CLEARANCE * (r_hi - r_lo) * (1 - 1e-9)  # the stroke ends sit on the margin
    for sing in chain.singularities(branch=branch):
        assert not lo - margin < sing.input < hi + margin
    # A few steps of the servo holding the initial pose stay clean.
    data.ctrl[:] = lo - loaded.metadata.joint(loaded.metadata.input_joint).offset
    mujoco.mj_step(loaded.model, data, 200)
    assert data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number == 0
    assert loop_residual(data) < 1e-5


@pytest.mark.parametrize(
    ("kind", "params", "match"),
    [
        ("cylinder-crank", {"l1": 0.5, "l2": -0.3, "e": 0.05}, "l2=-0.3"),
        ("cylinder-crank", {"l1": 0.5, "l2": 0.3, "e": 0.9}, "cannot assemble"),
        ("four-bar", {"l1": 0.5, "l2": 0.2, "l3": 0.1, "l4": 2.0}, "cannot assemble"),
        ("slider-crank", {"l2": 0.15, "l3": 0.45}, "missing e"),
        ("pendulum", {"l": 1.0}, "unknown chain kind 'pendulum'; known kinds: cylinder-crank"),
    ],
    ids=["negative-length", "offset-too-large", "four-bar-open", "missing-param", "kind"],
)
def test_new_model_rejects_geometry_that_cannot_assemble(
    kind: str, params: dict[str, float], match: str
) -> None:
    with pytest.raises(ParameterError, match=match):
        new_model(kind, params)


def test_stroke_outside_the_range_is_refused() -> None:
    with pytest.raises(ParameterError, match=r"stroke \[0.1, 0.7\] must be an interval within"):
        new_model("cylinder-crank", {"l1": 0.5, "l2": 0.3, "e": 0.05}, stroke=(0.1, 0.7))
