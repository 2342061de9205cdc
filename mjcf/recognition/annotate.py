"""What `mjcf.recognition.recognise` found, in words, as JSON, held against declared metadata, and
written into an annotated copy of the model.

`annotate(path, out_path)` writes the model with the inferred metadata (one chain: the
single-chain layout; several: `sim_validate:chain:NAME:...`) and the sites it names, at
full precision (`mjcf.build.xml_writer.to_xml`), so that later runs pin the geometry and flag
any change: `compare_declared` reports, by name, every difference between what a model
declares and what is found in it.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

import mujoco

from analytic.chain import wrap
from mjcf.build.xml_writer import to_xml
from mjcf.errors import ModelError
from mjcf.io.atomic import commit, stage_bytes
from mjcf.kinds import make_chain
from mjcf.metadata import ModelMetadata
from mjcf.model.custom_fields import PREFIX, read_chains, write_metadata
from mjcf.model.loader import load_spec
from mjcf.model.measure import GEOMETRY_TOL, chain_size
from mjcf.recognition.couplings import Coupled, coupled_jacobian
from mjcf.recognition.recognise import RecognisedChain, Recognition, recognise


def _unit(unit: str) -> str:
    return " rad" if unit == "rad" else " m"


def describe(rec: Recognition) -> str:
    """The words `check` prints, e.g. "3 chains: boom: cylinder-crank on chassis (l1 =
    ... m, ...); ...; 1 free input: cab (hinge swing)", then the mobility, any unrecognised
    loop and finding."""
    parts = []
    for c in rec.chains:
        params = ", ".join(
            f"{k} = {v:.6g}{_unit(c.metadata.units[k])}" for k, v in c.parameters.items()
        )
        if hasattr(c.chain, "describe"):  # a general linkage: its parameters are its graph
            params = c.chain.describe()
        first, second = getattr(c.chain, "first", None), getattr(c.chain, "second", None)
        shown = f"{first.kind} -> {second.kind}" if first and second else c.kind  # a series
        parts.append(f"{c.name}: {shown} on {c.ground} ({params})")
    n = len(rec.chains)
    text = f"{n} chain{'s' if n != 1 else ''}: " + "; ".join(parts) if n else "no chain"
    if rec.free_inputs:
        k = len(rec.free_inputs)
        free = ", ".join(f"{f.body} ({f.type} {f.joint})" for f in rec.free_inputs)
        text += f"; {k} free input{'s' if k != 1 else ''}: {free}"
    lines = [text, f"mobility {rec.mobility} (chains and free inputs: {rec.expected_mobility})"]
    lines += [f"loop {u.equality!r} not judged ({u.reason}): {u.found}" for u in rec.unrecognised]
    lines += [f"{c.name}: {note}" for c in rec.chains for note in c.findings]
    lines += list(rec.findings)
    return "\n".join(lines)


def _coupled_json(rec: Recognition, leader: RecognisedChain, k: Coupled) -> dict[str, Any]:
    follower = rec.chain(k.chain)
    return {
        "equality": k.equality,
        "chain": k.chain,
        "joint": k.joint,
        "polycoef": list(k.coupling.coefs),
        "jacobian": coupled_jacobian(
            follower.metadata, follower.chain, k.coupling, leader.metadata.input_joint
        ),
    }


def recognition_json(rec: Recognition) -> dict[str, Any]:
    """The same content as `describe`, as a JSON-able document with a `chains` list."""
    return {
        "chains": [
            {
                "name": c.name,
                "kind": c.kind,
                "ground": c.ground,
                "parameters": dict(c.parameters),
                "units": dict(c.metadata.units),
                "branch": list(c.metadata.branch)
                if isinstance(c.metadata.branch, tuple)
                else c.metadata.branch,
                "input_joint": c.metadata.input_joint,
                "output_joints": list(c.metadata.output_joints),
                "actuator": c.metadata.actuator,
                "stroke": list(c.metadata.stroke),
                "initial_input": c.metadata.initial_input,
                "loop_gap": c.loop_gap,
                "findings": list(c.findings),
                **({"linkage_jacobian": c.linkage_jacobian} if c.linkage_jacobian else {}),
                "coupled": [_coupled_json(rec, c, k) for k in c.coupled],
            }
            for c in rec.chains
        ],
        "free_inputs": [
            {
                "joint": f.joint,
                "body": f.body,
                "type": f.type,
                "dofs": f.dofs,
                "actuator": f.actuator,
            }
            for f in rec.free_inputs
        ],
        "unrecognised": [
            {"equality": u.equality, "ground": u.ground, "reason": u.reason, "found": u.found}
            for u in rec.unrecognised
        ],
        "loops": [
            {
                "equality": lp.equality,
                "status": "judged" if lp.judged else "not judged",
                "chain": lp.chain or None,
                "reason": lp.reason or None,
                "found": lp.found or None,
            }
            for lp in rec.loops
        ],
        "welded": list(rec.welded),
        "mobility": rec.mobility,
        "expected_mobility": rec.expected_mobility,
        "findings": list(rec.findings),
    }


def _beyond(a: float, b: float, unit: str, tol: float) -> bool:
    d = a - b
    if unit == "rad":
        d = wrap(d)
    return not abs(d) <= tol


def compare_metadata(
    found: ModelMetadata, declared: ModelMetadata, *, tol: float = GEOMETRY_TOL
) -> list[str]:
    """Every difference between the metadata found and the metadata declared, by name:
    kind, each parameter (beyond `tol` of the chain's size [m] or `tol` [rad], as the
    geometry verdict holds them), branch, initial input, input and primary output joint,
    and each declared joint's coordinate, sign and offset."""
    out: list[str] = []
    if found.kind != declared.kind:
        return [f"kind: declared {declared.kind!r}, found {found.kind!r}"]
    size = chain_size(declared)

    def _differs(got: float, want: float, unit: str, tol: float) -> bool:
        return _beyond(got, want, unit, tol * size if unit == "m" else tol)

    for k, v in declared.parameters.items():
        got = found.parameters.get(k, math.nan)
        if _differs(got, v, declared.units.get(k, "m"), tol):
            u = declared.units.get(k, "m")
            out.append(f"{k}: declared {v:.9g} {u}, found {got:.9g} {u} (off by {got - v:+.3g})")
    if found.branch != declared.branch:
        out.append(f"branch: declared {declared.branch}, found {found.branch}")
    x_unit = make_chain(found.kind, found.parameters).input_unit
    if _differs(found.initial_input, declared.initial_input, x_unit, tol):
        out.append(
            f"initial_input: declared {declared.initial_input:.9g}, found {found.initial_input:.9g}"
        )
    if found.input_joint != declared.input_joint:
        out.append(f"input_joint: declared {declared.input_joint!r}, found {found.input_joint!r}")
    if found.output_joints[:1] != declared.output_joints[:1]:
        out.append(
            f"primary output: declared {declared.output_joints[0]!r}, found "
            f"{found.output_joints[0]!r}"
        )
    mapped = {j.joint: j for j in found.joints}
    for j in declared.joints:
        f = mapped.get(j.joint)
        if f is None:
            out.append(f"joint {j.joint!r}: declared as {j.coordinate}, not found in the chain")
            continue
        if (f.coordinate, f.relative_to, f.sign) != (j.coordinate, j.relative_to, j.sign):
            out.append(
                f"joint {j.joint!r}: declared {j.coordinate} - {j.relative_to or 'ground'} "
                f"(sign {j.sign:+d}), found {f.coordinate} - {f.relative_to or 'ground'} "
                f"(sign {f.sign:+d})"
            )
        elif _differs(f.offset, j.offset, "m" if j.coordinate in ("s", "x") else "rad", tol):
            out.append(f"joint {j.joint!r}: offset declared {j.offset:.9g}, found {f.offset:.9g}")
    return out


def compare_declared(
    rec: Recognition, model: mujoco.MjModel, *, tol: float = GEOMETRY_TOL
) -> list[str]:
    """Differences between the metadata `model` declares (if any; none is no difference)
    and what `rec` found in it, each prefixed with the chain's name. A declared chain is
    matched to the found chain driven by the same input joint."""
    try:
        declared = read_chains(model)
    except ModelError as exc:
        if "carries no sim_validate metadata" in str(exc):
            return []
        raise
    by_input = {c.metadata.input_joint: c for c in rec.chains}
    out = []
    for name, md in declared.items():
        c = by_input.get(md.input_joint)
        label = name or md.kind
        if c is None:
            out.append(f"{label}: declared chain on input {md.input_joint!r} not found")
            continue
        out += [f"{label}: {d}" for d in compare_metadata(c.metadata, md, tol=tol)]
    return out


def _strip_metadata(spec: mujoco.MjSpec) -> None:
    for item in [*spec.numerics, *spec.texts]:
        if item.name.startswith(PREFIX):
            spec.delete(item)


def annotated_spec(rec: Recognition) -> mujoco.MjSpec:
    """A copy of the recognised spec carrying the inferred metadata (any suite metadata it
    had replaced)."""
    spec = rec.spec.copy()
    _strip_metadata(spec)
    if len(rec.chains) == 1:
        write_metadata(spec, rec.chains[0].metadata)
    else:
        for c in rec.chains:
            write_metadata(spec, c.metadata, chain=c.name)
    return spec


def annotate(
    path: str | os.PathLike[str], out_path: str | os.PathLike[str]
) -> tuple[Recognition, Path]:
    """Recognise the model at `path` and write it, with the metadata found, to `out_path`
    (atomically). Mesh and texture directories are rewritten relative to the copy so its
    assets still resolve (`<include>`s are already merged into the spec); ModelError if
    the written copy does not compile, with MuJoCo's reason."""
    path, out = Path(path), Path(out_path)
    rec = recognise(load_spec(path), path=str(path))
    spec = annotated_spec(rec)
    src_dir, out_dir = path.resolve().parent, out.resolve().parent
    for attr in ("meshdir", "texturedir"):
        value = getattr(spec, attr)
        if src_dir != out_dir and not os.path.isabs(value or "."):
            setattr(spec, attr, os.path.relpath(src_dir / (value or "."), out_dir))
    # Compiled under its temporary name beside `out` (its assets resolve the same way),
    # so a copy that does not compile never replaces anything.
    tmp = stage_bytes(out, to_xml(spec).encode())
    try:
        try:
            mujoco.MjModel.from_xml_path(os.fspath(tmp))
        except ValueError as exc:
            raise ModelError(
                f"the annotated copy {str(out)!r} does not compile ({str(exc).strip()}): its "
                f"assets or plugins do not resolve from there; write it next to {str(path)!r}"
            ) from exc
        commit(tmp, out)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return rec, out
