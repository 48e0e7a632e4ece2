"""QuadMesh core: all-quad meshing of planar domains (Rushdi, Mitchell, Bajaj, Ebeida).

Pure Python on numpy and shapely; never imports Blender. Imports inside the package are
relative, so the same code runs as ``core`` under pytest and vendored inside the add-on.

>>> import core
>>> mesh = core.quad_mesh(core.Domain(curves=[core.domain.circle(1.0)]), size=0.2)
>>> mesh.quads.shape[1]
4
"""

from . import domain
from .domain import Curve, Domain, ValidDomain
from .errors import (
    Cancelled,
    InvalidDomainError,
    InvalidOptionError,
    OpenCurvesError,
    QuadMeshError,
    TooManyElementsError,
    UnresolvedFeatureError,
)
from .mesh import QuadMesh
from .pipeline import estimate_elements, quad_mesh, quick_estimate
from .quality import quality

__all__ = [
    "Cancelled",
    "Curve",
    "Domain",
    "InvalidDomainError",
    "InvalidOptionError",
    "OpenCurvesError",
    "QuadMesh",
    "QuadMeshError",
    "TooManyElementsError",
    "UnresolvedFeatureError",
    "ValidDomain",
    "domain",
    "estimate_elements",
    "quick_estimate",
    "quad_mesh",
    "quality",
]
__version__ = "0.1.0"
