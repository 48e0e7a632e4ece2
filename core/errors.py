"""The exception hierarchy of the meshing core.

Every error the core raises on purpose is a :class:`QuadMeshError` (a ``ValueError``) whose
message says what was wrong, where, and what to change. The Blender add-on translates these
into an operator report in exactly one place.
"""

from __future__ import annotations


class QuadMeshError(ValueError):
    """Base class: the input or the options cannot be meshed as given."""


class InvalidDomainError(QuadMeshError):
    """The domain's curves or points are malformed (NaN, too few points, self-crossing, ...)."""


class OpenCurvesError(InvalidDomainError):
    """No curve is closed, so nothing bounds a domain; ``curves`` are the open ones' indices
    (for a caller that tells its user in its own terms: splines, edge chains)."""

    def __init__(self, message: str, curves=()):
        super().__init__(message)
        self.curves = tuple(int(c) for c in curves)


class InvalidOptionError(QuadMeshError):
    """An option is out of range or inconsistent with the domain."""


class UnresolvedFeatureError(QuadMeshError):
    """Refinement reached ``min_size`` without resolving a thin feature or a tight curve;
    ``where`` is the place ``(x, y)`` (so a front end can say it in its own coordinates)."""

    def __init__(self, message: str, where=None):
        super().__init__(message)
        self.where = None if where is None else (float(where[0]), float(where[1]))


class TooManyElementsError(QuadMeshError):
    """The requested size would produce more elements than ``max_elements`` allows:
    ``estimate`` quads against ``limit``; ``size_needed`` is the size that would fit (None where
    refinement, not the size asked, passed the limit) and ``where`` the place that needed the
    refinement (None before any)."""

    def __init__(self, message: str, estimate: float, limit: int, size_needed=None, where=None):
        super().__init__(message)
        self.estimate, self.limit, self.size_needed = float(estimate), int(limit), size_needed
        self.where = None if where is None else (float(where[0]), float(where[1]))


class Cancelled(QuadMeshError):
    """The caller's progress callback asked to stop; nothing was produced."""


class QuadMeshWarning(UserWarning):
    """Input the core read only in part (entities of a DXF file it does not read, say): what
    was left out, so that nothing is dropped silently."""
