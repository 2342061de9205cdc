"""A model prepared for judging: compiled once with the harness's sensors, its chain
mapping read and checked, and the checks that decide whether it can be judged at all.

Every path to the verdicts (a model file, a design of a sweep, the bench) starts here, so
the same pre-checks run on all of them: the loader's (metadata against the model), every
loop closed at the initial pose within ASSEMBLY_TOL, mobility one there, and the
scenario's stroke target within the actuator's stroke. A model failing one is bad input
(a SimValidateError naming the problem), not a failed verdict.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from analytic.chain import Chain
from analytic.errors import SimValidateError
from mjcf.errors import ModelCompileError, ModelGeometryError
from mjcf.kinds import KindRecord, kind_record, make_chain
from mjcf.loader import LoadedModel, validate
from mjcf.metadata import ModelMetadata
from sim_validate.errors import ScenarioError
from sim_validate.instrument import Instrumented, instrument
from sim_validate.kinematics import require_mobility_one
from sim_validate.scenario import Scenario, resolve_target

# A loop open by more than this at the initial pose is not assembled: the model cannot be
# validated at all (bad input, exit 2). Below it an open loop is a failed geometry verdict
# with its figure (GEOMETRY_TOL, 1e-9 m). 0.1 mm is far above the round-off of XML written
# at 6 significant digits (~1e-6 m on metre-scale models) and below any real assembly slip.
ASSEMBLY_TOL = 1e-4  # [m]


@dataclass(frozen=True)
class Subject:
    """One model, ready for `sim_validate.pipeline.judge`."""

    name: str  # names its outputs and its rows in reports
    where: str  # where it came from, for messages: a path or "<design #3>"
    spec: mujoco.MjSpec  # the model as read, without sensors: scenarios that change it copy it
    instrumented: Instrumented  # compiled once, with position sensors
    loaded: LoadedModel  # the metadata, checked against the compiled model
    chain: Chain[Any]  # the analytic chain it is compared with

    @property
    def meta(self) -> ModelMetadata:
        return self.loaded.metadata

    @property
    def model(self) -> mujoco.MjModel:
        return self.instrumented.model

    @property
    def record(self) -> KindRecord:
        return kind_record(self.meta.kind)


def prepare(
    spec: mujoco.MjSpec,
    *,
    name: str,
    where: str,
    scenario: Scenario,
    chain: Chain[Any] | None = None,
    drawing: bool = True,
) -> Subject:
    """Compile `spec` (left unchanged) with the harness's sensors (`drawing`: every site and
    body, for the recording; else the loop sites only), read its metadata and run the
    pre-checks (module docstring). `chain`: compare against this chain instead of the one
    the metadata declares (to test a new formula). Raises a SimValidateError subclass
    naming the problem."""
    try:
        instrumented = instrument(spec.copy(), drawing=drawing)
    except SimValidateError:
        raise
    except ValueError as exc:  # MuJoCo's compile error
        raise ModelCompileError(f"MuJoCo cannot compile {where!r}: {str(exc).strip()}") from exc
    loaded = validate(instrumented.model, path=where)
    meta = loaded.metadata
    chain = chain if chain is not None else make_chain(meta.kind, meta.parameters)
    _check_assembled(instrumented.model, meta, where)
    try:
        resolve_target(scenario, meta.initial_input, meta.stroke, chain.input_unit)
    except ScenarioError as exc:
        raise ScenarioError(f"{where!r}: {exc}") from exc
    return Subject(name, where, spec, instrumented, loaded, chain)


def _check_assembled(model: mujoco.MjModel, meta: ModelMetadata, where: str) -> None:
    """Every loop closed within ASSEMBLY_TOL at qpos0, and mobility one there."""
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    for loop in meta.loops:
        s1, s2 = (
            mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, s) for s in (loop.site1, loop.site2)
        )
        gap = float(np.linalg.norm(data.site_xpos[s1] - data.site_xpos[s2]))
        if not gap <= ASSEMBLY_TOL:
            raise ModelGeometryError(
                f"loop {loop.equality!r} does not close at the initial pose in {where!r}: "
                f"its sites {loop.site1!r} and {loop.site2!r} are {gap:.3g} m apart (tolerance "
                f"{ASSEMBLY_TOL:g} m); place the bodies so that the two sites of the cut at "
                f"{loop.point} coincide at qpos0, or rebuild the model with sim-validate new"
            )
    require_mobility_one(
        model, data, where=f"the initial pose of {where!r} (input {meta.initial_input:.6g})"
    )
