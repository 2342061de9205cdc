"""ModelMetadata stored in a model's `<custom>` section, and read back from a compiled model.

Every field is named with the prefix `sim_validate:` so it cannot clash with a model's own
custom data. The layout (schema version 1), in the order it is written:

    numeric sim_validate:schema                [1]
    text    sim_validate:kind                  "cylinder-crank"
    numeric sim_validate:parameter:NAME        [value]       one per chain parameter, SI
    text    sim_validate:unit:NAME             "m" | "rad"   one per chain parameter
    numeric sim_validate:branch                [b] or [b1, b2] (chains in series)
    text    sim_validate:input_joint           joint name
    text    sim_validate:output_joints         joint names, space-separated, primary first
    text    sim_validate:actuator              actuator name
    numeric sim_validate:stroke                [lo, hi]  analytic units of the input
    numeric sim_validate:initial_input         [x0]
    text    sim_validate:joint:JOINT           "role=R coordinate=C relative_to=C2"
    numeric sim_validate:offset:JOINT          [offset]  analytic value - qpos
    text    sim_validate:site:POINT            site name
    text    sim_validate:loop:EQUALITY         "point=P site1=S1 site2=S2"

A joint whose positive qpos runs against its analytic coordinate carries ` sign=-1` at the
end of its joint text (analytic value = sign * qpos + offset); the default +1 is not written.

Several chains in one model (an excavator's boom, arm and bucket): the schema once, then
each chain's fields as above under `sim_validate:chain:NAME:` (e.g.
`sim_validate:chain:boom:kind`). A model with one chain keeps the layout above.

`<custom>` survives compile and save (`MjModel.numeric_*`, `text_*`), so a harness reading
the file alone knows what the model claims to be.
"""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np

from mjcf.errors import MetadataError, names_list
from mjcf.metadata import JointMap, Loop, ModelMetadata
from mjcf.model.field_reader import PREFIX as PREFIX
from mjcf.model.field_reader import FieldReader

SCHEMA_VERSION = 1

# Fields every model must carry: (name, what it holds). Per-item families follow.
REQUIRED_FIELDS: tuple[tuple[str, str], ...] = (
    ("schema", f"<numeric> [{SCHEMA_VERSION}], the metadata schema version"),
    ("kind", "<text>, the chain kind, e.g. cylinder-crank"),
    ("branch", "<numeric> [+1 or -1] (a pair for chains in series)"),
    ("input_joint", "<text>, the driven joint"),
    ("output_joints", "<text>, the compared joints, space-separated, primary output first"),
    ("actuator", "<text>, the actuator driving input_joint"),
    ("stroke", "<numeric> [lo, hi], the actuator's input limits, analytic units"),
    ("initial_input", "<numeric> [x0], the input value at qpos0"),
)
FAMILIES: tuple[tuple[str, str], ...] = (
    ("parameter:NAME", "<numeric> [value], one per chain parameter [m or rad]"),
    ("unit:NAME", "<text> m or rad, one per chain parameter"),
    ("joint:JOINT", "<text> 'role=R coordinate=C relative_to=C2 [sign=-1]', one per joint"),
    ("offset:JOINT", "<numeric> [analytic value - qpos], one per mechanism joint"),
    ("site:POINT", "<text>, the site standing for analytic point POINT"),
    ("loop:EQUALITY", "<text> 'point=P site1=S1 site2=S2', one per loop-closing equality"),
)
_FAMILY_PREFIXES = tuple(f.split(":")[0] + ":" for f, _ in FAMILIES)
CHAIN_PREFIX = "chain:"  # then NAME: and a chain's fields, for several chains in one model


def describe_fields() -> str:
    """The required fields and per-item families, one per line (for error messages)."""
    lines = [f"  {PREFIX}{n}: {what}" for n, what in REQUIRED_FIELDS]
    lines += [f"  {PREFIX}{n}: {what}" for n, what in FAMILIES]
    return "\n".join(lines)


# --- writing -----------------------------------------------------------------------


def _check_name(name: str, what: str) -> None:
    if not name or any(c.isspace() for c in name) or "=" in name:
        raise MetadataError(
            f"{what} {name!r} cannot be stored in the metadata: names must be non-empty, "
            f"without spaces or '='; rename it"
        )


def write_metadata(spec: mujoco.MjSpec, metadata: ModelMetadata, *, chain: str = "") -> None:
    """Add `metadata` to `spec` as `<custom>` fields (layout in the module docstring).
    With `chain`, under `sim_validate:chain:CHAIN:` (several chains in one model; the
    schema field is written once). Raises MetadataError if the spec already carries
    single-chain metadata, or that chain's."""
    existing = [n.name for n in spec.numerics] + [t.name for t in spec.texts]
    head = PREFIX + (f"{CHAIN_PREFIX}{chain}:" if chain else "")
    if chain:
        _check_name(chain, "chain")
        if ":" in chain:
            raise MetadataError(f"chain name {chain!r} cannot contain ':'; rename it")
    suite = [n for n in existing if n.startswith(PREFIX) and n != PREFIX + "schema"]
    clash = [n for n in suite if n.startswith(head)] if chain else suite
    clash += [n for n in suite if not n.startswith(PREFIX + CHAIN_PREFIX)] if chain else []
    if clash:
        raise MetadataError(
            f"the spec already carries suite metadata ({names_list(clash[:3])}, ...); "
            f"delete those fields before writing new metadata"
        )

    def num(name: str, values: Any) -> None:
        data = np.atleast_1d(np.asarray(values, dtype=np.float64))
        spec.add_numeric(name=head + name, size=data.size, data=data.tolist())

    def text(name: str, value: str) -> None:
        if not value:
            raise MetadataError(f"metadata field {head}{name} cannot be empty")
        spec.add_text(name=head + name, data=value)

    for j in metadata.joints:
        _check_name(j.joint, "joint")
        if j.sign not in (1, -1):
            raise MetadataError(f"joint {j.joint!r}: sign must be +1 or -1, got {j.sign!r}")
    for name in metadata.output_joints:
        _check_name(name, "output joint")
    if PREFIX + "schema" not in existing:
        spec.add_numeric(name=PREFIX + "schema", size=1, data=[float(SCHEMA_VERSION)])
    text("kind", metadata.kind)
    for key, value in metadata.parameters.items():
        num(f"parameter:{key}", value)
        text(f"unit:{key}", metadata.units[key])
    num("branch", metadata.branch)
    text("input_joint", metadata.input_joint)
    text("output_joints", " ".join(metadata.output_joints))
    text("actuator", metadata.actuator)
    num("stroke", metadata.stroke)
    num("initial_input", metadata.initial_input)
    for j in metadata.joints:
        text(
            f"joint:{j.joint}",
            f"role={j.role} coordinate={j.coordinate} relative_to={j.relative_to}"
            + (" sign=-1" if j.sign == -1 else ""),
        )
        num(f"offset:{j.joint}", j.offset)
    for point, site in metadata.sites.items():
        _check_name(site, "site")
        text(f"site:{point}", site)
    for loop in metadata.loops:
        text(f"loop:{loop.equality}", f"point={loop.point} site1={loop.site1} site2={loop.site2}")


# --- reading -----------------------------------------------------------------------


def _fields(model: mujoco.MjModel) -> tuple[dict[str, np.ndarray], dict[str, str]]:
    """The model's suite fields, prefix stripped: numerics and texts, in model order."""
    numerics: dict[str, np.ndarray] = {}
    for i in range(model.nnumeric):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_NUMERIC, i) or ""
        if name.startswith(PREFIX):
            adr, size = int(model.numeric_adr[i]), int(model.numeric_size[i])
            numerics[name[len(PREFIX) :]] = np.array(model.numeric_data[adr : adr + size])
    texts: dict[str, str] = {}
    raw = bytes(model.text_data)
    for i in range(model.ntext):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_TEXT, i) or ""
        if name.startswith(PREFIX):
            adr, size = int(model.text_adr[i]), int(model.text_size[i])
            texts[name[len(PREFIX) :]] = raw[adr : adr + size].rstrip(b"\0").decode()
    return numerics, texts


def _branch(value: np.ndarray) -> Any:
    bad = [v for v in value.tolist() if v not in (1.0, -1.0)]
    if bad:
        raise MetadataError(
            f"metadata field {PREFIX}branch must hold +1 or -1 per chain, found {value.tolist()}"
        )
    ints = [int(v) for v in value.tolist()]
    return ints[0] if len(ints) == 1 else tuple(ints)


def _check_known(numerics: dict[str, np.ndarray], texts: dict[str, str]) -> None:
    known = {n for n, _ in REQUIRED_FIELDS}
    unknown = [
        n for n in [*numerics, *texts] if n not in known and not n.startswith(_FAMILY_PREFIXES)
    ]
    if unknown:
        raise MetadataError(
            f"unknown metadata field(s) {names_list(PREFIX + n for n in unknown)}; "
            f"the fields are:\n{describe_fields()}"
        )


def has_metadata(model: mujoco.MjModel) -> bool:
    """Whether the compiled model carries any suite `<custom>` field."""
    numerics, texts = _fields(model)
    return bool(numerics or texts)


Fields = tuple[dict[str, np.ndarray], dict[str, str]]


def _split_chains(numerics: dict[str, np.ndarray], texts: dict[str, str]) -> dict[str, Fields]:
    """The fields by chain: "" for the single-chain layout, else each chain's fields with
    `chain:NAME:` stripped; the schema field goes to every chain."""

    def split(name: str) -> tuple[str, str]:
        if name.startswith(CHAIN_PREFIX):
            chain, _, rest = name[len(CHAIN_PREFIX) :].partition(":")
            return chain, rest
        return "", name

    chains = list(dict.fromkeys(split(n)[0] for n in [*numerics, *texts] if n != "schema"))
    if not chains:  # the schema alone: read as one chain, so the missing fields are named
        return {"": (numerics, texts)}
    out: dict[str, Fields] = {c: ({}, {}) for c in chains}
    for name, value in numerics.items():
        for chain in chains if name == "schema" else [split(name)[0]]:
            out[chain][0][split(name)[1]] = value
    for name, text in texts.items():
        for chain in chains if name == "schema" else [split(name)[0]]:
            out[chain][1][split(name)[1]] = text
    return out


def read_chains(model: mujoco.MjModel) -> dict[str, ModelMetadata]:
    """Every chain's metadata in a compiled model, by chain name ("" for a model in the
    single-chain layout). MetadataError as read_metadata, the field named with its chain."""
    numerics, texts = _fields(model)
    if not numerics and not texts:
        raise MetadataError(
            f"the model carries no sim_validate metadata (no <custom> field named "
            f"{PREFIX}...); build it with mjcf.build.builder or add these fields:\n"
            f"{describe_fields()}"
        )
    groups = _split_chains(numerics, texts)
    if "" in groups and len(groups) > 1:
        raise MetadataError(
            f"the model mixes the single-chain metadata layout with per-chain fields "
            f"({PREFIX}{CHAIN_PREFIX}NAME:...): write every chain under its name"
        )
    out = {}
    for chain, (nums, txts) in groups.items():
        try:
            out[chain] = _read_one(nums, txts)
        except MetadataError as exc:
            if not chain:
                raise
            raise MetadataError(f"chain {chain!r}: {exc}") from exc
    return out


def read_metadata(model: mujoco.MjModel) -> ModelMetadata:
    """The metadata stored in a compiled model's `<custom>` fields.

    Raises MetadataError naming the field for a model without suite metadata (listing
    every required field), a missing field, a field of the wrong type or size, or a
    schema version this code does not read; a model carrying several chains' metadata
    has to be read with read_chains. Does not check the names against the model (the
    loader does)."""
    chains = read_chains(model)
    if len(chains) > 1:
        raise MetadataError(
            f"the model carries the metadata of {len(chains)} chains ({names_list(chains)}); "
            f"read them with mjcf.model.custom_fields.read_chains and check each chain on its own"
        )
    return next(iter(chains.values()))


def _read_one(numerics: dict[str, np.ndarray], texts: dict[str, str]) -> ModelMetadata:
    """One chain's metadata from its fields (prefixes stripped)."""
    _check_known(numerics, texts)
    r = FieldReader(numerics, texts)
    version = r.scalar("schema", f"[{SCHEMA_VERSION}]")
    if version != SCHEMA_VERSION:
        raise MetadataError(
            f"metadata field {PREFIX}schema is {version:g}; this version of the suite reads "
            f"schema {SCHEMA_VERSION}: rebuild the model with mjcf.build.builder"
        )
    kind = r.text("kind", "the chain kind")
    parameters, units = _read_parameters(r, kind)
    joints = _read_joints(r)
    stroke = r.numeric("stroke", 2, "[lo, hi], the input limits")
    if not stroke[0] < stroke[1]:
        raise MetadataError(
            f"metadata field {PREFIX}stroke must be [lo, hi] with lo < hi, found {stroke.tolist()}"
        )
    sites = {p: r.text(f"site:{p}", f"the site of point {p}") for p in r.family("site:")}
    loops = []
    for eq in r.family("loop:"):
        w = r.pairs(f"loop:{eq}", ("point", "site1", "site2"), "'point=P site1=S1 site2=S2'")
        loops.append(Loop(eq, w["point"], w["site1"], w["site2"]))
    outputs = tuple(r.text("output_joints", "the compared joints").split())
    if not outputs:
        raise MetadataError(f"metadata field {PREFIX}output_joints names no joint")
    return ModelMetadata(
        kind=kind,
        parameters=parameters,
        units=units,
        branch=_branch(r.numeric("branch", (1, 2), "+1 or -1 per chain")),
        joints=joints,
        input_joint=r.text("input_joint", "the driven joint"),
        output_joints=outputs,
        sites=sites,
        actuator=r.text("actuator", "the actuator name"),
        stroke=(float(stroke[0]), float(stroke[1])),
        initial_input=r.scalar("initial_input", "the input value at qpos0"),
        loops=tuple(loops),
    )


def _read_parameters(r: FieldReader, kind: str) -> tuple[dict[str, float], dict[str, str]]:
    """The chain's parameters and the unit of each (m or rad)."""
    names = r.family("parameter:")
    if not names:
        raise MetadataError(
            f"the metadata names no chain parameter: add one <numeric "
            f'name="{PREFIX}parameter:NAME" data="VALUE"/> per parameter of a {kind!r} chain'
        )
    parameters = {n: r.scalar(f"parameter:{n}", f"the value of parameter {n}") for n in names}
    units = {n: r.text(f"unit:{n}", f"the unit of parameter {n} (m or rad)") for n in names}
    bad_units = {n: u for n, u in units.items() if u not in ("m", "rad")}
    if bad_units:
        raise MetadataError(
            f"metadata units must be 'm' or 'rad', found {bad_units} (unit:NAME fields)"
        )
    return parameters, units


def _read_joints(r: FieldReader) -> tuple[JointMap, ...]:
    """How each joint of the mechanism maps to an analytic coordinate."""
    joint_names = r.family("joint:")
    if not joint_names:
        raise MetadataError(
            f'the metadata maps no joint: add <text name="{PREFIX}joint:JOINT" '
            f'data="role=R coordinate=C relative_to=C2"/> for every joint of the mechanism'
        )
    joints = []
    for jn in joint_names:
        words = r.pairs(
            f"joint:{jn}",
            ("role", "coordinate", "relative_to"),
            "'role=R coordinate=C relative_to=C2 [sign=-1]' (relative_to empty for a "
            "grounded joint)",
            optional=("sign",),
        )
        if words.get("sign", "1") not in ("1", "+1", "-1"):
            raise MetadataError(
                f"metadata field {PREFIX}joint:{jn} has sign={words['sign']}; sign is 1 "
                f"or -1 (analytic value = sign * qpos + offset)"
            )
        offset = r.scalar(f"offset:{jn}", f"analytic value - sign * qpos of joint {jn}")
        sign = -1 if words.get("sign") == "-1" else 1
        joints.append(
            JointMap(jn, words["role"], words["coordinate"], words["relative_to"], offset, sign)
        )
    return tuple(joints)
