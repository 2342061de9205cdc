"""Closed-form displacement and velocity analysis of planar closed chains (numpy only).

The one place in the project where a formula of a mechanism lives: `mjcf` asks it for
poses, `sim_validate` asks it for Jacobians.
"""

from analytic.chain import Chain, Singularity, SingularityKind
from analytic.cylinder_crank import CylinderCrank
from analytic.errors import AssemblyError, ParameterError, SimValidateError, SingularityError
from analytic.four_bar import FourBar, GrashofClass
from analytic.linkage.chain import LinkageChain
from analytic.linkage.graph import LinkageGraph, Prismatic, Revolute
from analytic.linkage.planar import PlanarLinkage
from analytic.linkage.singular import LinkageSingularity, singularities_along
from analytic.series import Series
from analytic.slider_crank import SliderCrank

__all__ = [
    "AssemblyError",
    "Chain",
    "CylinderCrank",
    "FourBar",
    "GrashofClass",
    "LinkageChain",
    "LinkageGraph",
    "LinkageSingularity",
    "ParameterError",
    "PlanarLinkage",
    "Prismatic",
    "Revolute",
    "Series",
    "SimValidateError",
    "Singularity",
    "SingularityError",
    "SingularityKind",
    "SliderCrank",
    "singularities_along",
]
