"""MJCF models of the closed chains: a builder, the metadata a model carries, a loader,
and the measurement of the geometry a model really has.

The public names are imported lazily (`python -m mjcf.bundled` then runs that module
once, not after a package import of it).
"""

from __future__ import annotations

from importlib import import_module
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from mjcf.build.builder import BuiltModel, build_spec, new_model
    from mjcf.build.strokes import default_stroke
    from mjcf.build.xml_writer import to_xml
    from mjcf.bundled import BUNDLED, BundledModel, bundled_path
    from mjcf.errors import (
        MetadataError,
        ModelCompileError,
        ModelError,
        ModelFileError,
        ModelGeometryError,
    )
    from mjcf.kinds import KINDS, KindRecord, make_chain
    from mjcf.metadata import JointMap, Loop, ModelMetadata
    from mjcf.model.constraints import equality_jacobian, loop_residual, mobility, null_vector
    from mjcf.model.custom_fields import read_metadata, write_metadata
    from mjcf.model.loader import LoadedModel, load_model, load_spec, loaded_from_spec, validate
    from mjcf.model.measure import (
        MeasuredGeometry,
        Mismatch,
        compare_geometry,
        measure_geometry,
        set_pose,
    )
    from mjcf.recognition.annotate import compare_declared, compare_metadata, describe
    from mjcf.recognition.recognise import RecognisedChain, Recognition

# (recognise() and annotate() are imported from their modules, mjcf.recognition.recognise and
# mjcf.recognition.annotate: a package attribute of the same name would be the module once
# imported.)
_LAZY = {
    "compare_declared": "mjcf.recognition.annotate",
    "compare_metadata": "mjcf.recognition.annotate",
    "describe": "mjcf.recognition.annotate",
    "Recognition": "mjcf.recognition.recognise",
    "RecognisedChain": "mjcf.recognition.recognise",
    "BUNDLED": "mjcf.bundled",
    "BuiltModel": "mjcf.build.builder",
    "BundledModel": "mjcf.bundled",
    "build_spec": "mjcf.build.builder",
    "bundled_path": "mjcf.bundled",
    "default_stroke": "mjcf.build.strokes",
    "KINDS": "mjcf.kinds",
    "KindRecord": "mjcf.kinds",
    "make_chain": "mjcf.kinds",
    "new_model": "mjcf.build.builder",
    "to_xml": "mjcf.build.xml_writer",
    "equality_jacobian": "mjcf.model.constraints",
    "loop_residual": "mjcf.model.constraints",
    "mobility": "mjcf.model.constraints",
    "null_vector": "mjcf.model.constraints",
    "read_metadata": "mjcf.model.custom_fields",
    "write_metadata": "mjcf.model.custom_fields",
    "MetadataError": "mjcf.errors",
    "ModelCompileError": "mjcf.errors",
    "ModelError": "mjcf.errors",
    "ModelFileError": "mjcf.errors",
    "ModelGeometryError": "mjcf.errors",
    "LoadedModel": "mjcf.model.loader",
    "load_model": "mjcf.model.loader",
    "load_spec": "mjcf.model.loader",
    "loaded_from_spec": "mjcf.model.loader",
    "validate": "mjcf.model.loader",
    "MeasuredGeometry": "mjcf.model.measure",
    "Mismatch": "mjcf.model.measure",
    "compare_geometry": "mjcf.model.measure",
    "measure_geometry": "mjcf.model.measure",
    "set_pose": "mjcf.model.measure",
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
