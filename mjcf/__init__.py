"""MJCF models of the closed chains: a builder, the metadata a model carries, a loader,
and the measurement of the geometry a model really has.

The public names are imported lazily (`python -m mjcf.bundled` then runs that module
once, not after a package import of it).
"""

from __future__ import annotations

from importlib import import_module
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from mjcf.annotate import compare_declared, compare_metadata, describe
    from mjcf.builder import BuiltModel, build_spec, new_model
    from mjcf.bundled import BUNDLED, BundledModel, bundled_path
    from mjcf.constraints import equality_jacobian, loop_residual, mobility, null_vector
    from mjcf.custom_fields import read_metadata, write_metadata
    from mjcf.errors import (
        MetadataError,
        ModelCompileError,
        ModelError,
        ModelFileError,
        ModelGeometryError,
    )
    from mjcf.kinds import KINDS, KindRecord, make_chain
    from mjcf.loader import LoadedModel, load_model, load_spec, loaded_from_spec, validate
    from mjcf.measure import (
        MeasuredGeometry,
        Mismatch,
        compare_geometry,
        measure_geometry,
        set_pose,
    )
    from mjcf.metadata import JointMap, Loop, ModelMetadata
    from mjcf.recognise import RecognisedChain, Recognition
    from mjcf.strokes import default_stroke
    from mjcf.xml_writer import to_xml

# (recognise() and annotate() are imported from their modules, mjcf.recognise and
# mjcf.annotate: a package attribute of the same name would be the module once imported.)
_LAZY = {
    "compare_declared": "mjcf.annotate",
    "compare_metadata": "mjcf.annotate",
    "describe": "mjcf.annotate",
    "Recognition": "mjcf.recognise",
    "RecognisedChain": "mjcf.recognise",
    "BUNDLED": "mjcf.bundled",
    "BuiltModel": "mjcf.builder",
    "BundledModel": "mjcf.bundled",
    "build_spec": "mjcf.builder",
    "bundled_path": "mjcf.bundled",
    "default_stroke": "mjcf.strokes",
    "KINDS": "mjcf.kinds",
    "KindRecord": "mjcf.kinds",
    "make_chain": "mjcf.kinds",
    "new_model": "mjcf.builder",
    "to_xml": "mjcf.xml_writer",
    "equality_jacobian": "mjcf.constraints",
    "loop_residual": "mjcf.constraints",
    "mobility": "mjcf.constraints",
    "null_vector": "mjcf.constraints",
    "read_metadata": "mjcf.custom_fields",
    "write_metadata": "mjcf.custom_fields",
    "MetadataError": "mjcf.errors",
    "ModelCompileError": "mjcf.errors",
    "ModelError": "mjcf.errors",
    "ModelFileError": "mjcf.errors",
    "ModelGeometryError": "mjcf.errors",
    "LoadedModel": "mjcf.loader",
    "load_model": "mjcf.loader",
    "load_spec": "mjcf.loader",
    "loaded_from_spec": "mjcf.loader",
    "validate": "mjcf.loader",
    "MeasuredGeometry": "mjcf.measure",
    "Mismatch": "mjcf.measure",
    "compare_geometry": "mjcf.measure",
    "measure_geometry": "mjcf.measure",
    "set_pose": "mjcf.measure",
    "JointMap": "mjcf.metadata",
    "Loop": "mjcf.metadata",
    "ModelMetadata": "mjcf.metadata",
}

__all__ = [
    "BUNDLED",
    "KINDS",
    "BuiltModel",
    "BundledModel",
    "JointMap",
    "KindRecord",
    "LoadedModel",
    "Loop",
    "MeasuredGeometry",
    "MetadataError",
    "Mismatch",
    "ModelCompileError",
    "ModelError",
    "ModelFileError",
    "ModelGeometryError",
    "ModelMetadata",
    "RecognisedChain",
    "Recognition",
    "build_spec",
    "bundled_path",
    "compare_declared",
    "compare_geometry",
    "compare_metadata",
    "default_stroke",
    "describe",
    "equality_jacobian",
    "load_model",
    "load_spec",
    "loaded_from_spec",
    "loop_residual",
    "make_chain",
    "measure_geometry",
    "mobility",
    "new_model",
    "null_vector",
    "read_metadata",
    "set_pose",
    "to_xml",
    "validate",
    "write_metadata",
]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'mjcf' has no attribute {name!r}")
