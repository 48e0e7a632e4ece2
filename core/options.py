"""The options of one ``quad_mesh`` call, checked once, and the estimate that guards the work.

``Settings`` holds every option a stage reads; ``Settings.checked`` refuses bad values with a
message that says what is allowed. ``estimated_quads`` is the generous estimate that
``max_elements`` is compared with before any work, and before every refinement round.
``StageTimer`` times the stages and reports progress (and lets the caller cancel).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from . import tolerances as tol
from .domain import ValidDomain
from .errors import Cancelled, InvalidOptionError, TooManyElementsError

#: Values of ``Settings.refinement``: "auto" refines a zone around a narrow place where that
#: pays off, else the band of curves there; "bands" always refines whole bands (what zones are
#: measured against).
REFINEMENTS = ("auto", "bands")


@dataclass(frozen=True)
class Settings:
    """Every option of a ``quad_mesh`` call (its docstring says what each means)."""

    size: float
    repel: str
    delta: float
    grading: int
    sharp_angle: float
    quality: str
    refinement: str
    min_size: float
    max_elements: int
    max_size: float | None = None
    size_field: Callable[[np.ndarray], np.ndarray] | None = None
    size_from_curvature: int | None = None
    min_size_given: bool = False  # else min_size is the coordinates' floor: the budget decides

    @classmethod
    def checked(cls, dom: ValidDomain, size: float | None, **options) -> Settings:
        """The settings for meshing ``dom``: defaults filled in (``size`` extent / 40;
        ``min_size`` the finest cell the coordinates allow, so that the element budget,
        ``max_elements``, is what stops refinement), every value checked, the estimate within
        ``max_elements``."""
        size = dom.extent / 40.0 if size is None else size
        _check_options(dom, size, options)
        given = options["min_size"]
        floor = min(dom.extent / tol.MAX_EXTENT_OVER_SIZE, size)
        settings = cls(
            size=float(size),
            **{**options, "min_size": floor if given is None else given},
            min_size_given=given is not None,
        )
        estimate = estimated_quads(dom, size, max_size=settings.max_size)
        if settings.size_field is not None:
            estimate += _field_estimate(dom, settings)
        if estimate > settings.max_elements:
            needed = size * math.sqrt(estimate / settings.max_elements)
            raise TooManyElementsError(
                f"size {size:.6g} would give about {estimate:,.0f} quads, more than max_elements="
                f"{settings.max_elements:,}; use a size of at least {needed:.6g} or raise "
                "max_elements",
                estimate,
                settings.max_elements,
                size_needed=needed,
            )
        return settings


def _field_estimate(dom: ValidDomain, settings: Settings, n: int = 64) -> float:
    """Quads a size field adds, estimated from the field on an n × n grid over the domain's
    box (two quads per cell of the size asked, as for ``max_size``)."""
    x0, y0, x1, y1 = dom.bounds
    gx, gy = np.meshgrid(np.linspace(x0, x1, n), np.linspace(y0, y1, n), indexing="ij")
    xy = np.column_stack([gx.ravel(), gy.ravel()])
    inside = dom.region_locator()(xy) >= 0
    if not inside.any():
        return 0.0
    from .sizing import asked_sizes

    asked = np.maximum(asked_sizes(settings, xy[inside]), settings.size)
    cell_area = (x1 - x0) * (y1 - y0) / n**2
    return float(2.0 * np.sum(cell_area / asked**2))


def _check_options(dom: ValidDomain, size, options: dict) -> None:
    if not (isinstance(size, (int, float)) and math.isfinite(size) and size > 0):
        raise InvalidOptionError(f"size must be a positive number, got {size!r}")
    if dom.extent / size > tol.MAX_EXTENT_OVER_SIZE:
        raise InvalidOptionError(
            f"size {size:.6g} is absurdly small for a domain of extent {dom.extent:.6g} "
            f"(ratio {dom.extent / size:.3g} > {tol.MAX_EXTENT_OVER_SIZE:.3g}); use a larger size"
        )
    repel, delta, grading = options["repel"], options["delta"], options["grading"]
    sharp_angle, min_size = options["sharp_angle"], options["min_size"]
    if repel not in ("grid", "normal"):
        raise InvalidOptionError(f'repel must be "grid" or "normal", got {repel!r}')
    if not 0.05 <= delta <= 0.4:
        raise InvalidOptionError(f"delta must be in [0.05, 0.4] (× size), got {delta!r}")
    if not (isinstance(grading, (int, np.integer)) and grading >= 1):
        raise InvalidOptionError(f"grading must be an integer >= 1, got {grading!r}")
    if not 0.0 < sharp_angle < 180.0:
        raise InvalidOptionError(f"sharp_angle must be in (0, 180) degrees, got {sharp_angle!r}")
    if min_size is not None and not (0 < min_size <= size):
        raise InvalidOptionError(f"min_size must be in (0, size], got {min_size!r}")
    max_size = options.get("max_size")
    if max_size is not None and not (
        isinstance(max_size, (int, float)) and math.isfinite(max_size) and max_size >= size
    ):
        raise InvalidOptionError(
            f"max_size must be a number at least size ({size:.6g}): no cell is smaller than the "
            f"boundary's, got {max_size!r}"
        )
    if options.get("size_field") is not None and not callable(options["size_field"]):
        raise InvalidOptionError(
            "size_field must be a function of (k, 2) points returning (k,) sizes, got "
            f"{type(options['size_field']).__name__}"
        )
    per_turn = options.get("size_from_curvature")
    if per_turn is not None and not (isinstance(per_turn, (int, np.integer)) and per_turn >= 3):
        raise InvalidOptionError(
            "size_from_curvature must be an integer of at least 3 (boundary edges per full turn "
            f"of a curve), got {per_turn!r}"
        )
    if options["max_elements"] < 1:
        raise InvalidOptionError(f"max_elements must be positive, got {options['max_elements']!r}")
    if options["quality"] not in ("paper", "tilt"):
        raise InvalidOptionError(f'quality must be "paper" or "tilt", got {options["quality"]!r}')
    if options["refinement"] not in REFINEMENTS:
        raise InvalidOptionError(
            f'refinement must be "auto" or "bands", got {options["refinement"]!r}'
        )


def estimated_quads(
    dom: ValidDomain,
    size: float,
    refined_length: float | None = None,
    max_size: float | None = None,
) -> float:
    """A generous estimate of the quad count, from the curves' length and the enclosed area.

    A boundary cell (length / size) carries its own subdivided quads, about two template
    cells beside it and the graded rings behind (a count growing with the log of area /
    (length × size)); 16 per cell and a generous log term stay above every mesh the core makes
    (docs/design.md section 10). ``refined_length`` is the sum of
    each curve's length times 2**(its halvings of ``size``), when refinement is local. With
    ``max_size`` every cell inside is at most that wide: add two quads per such cell of the
    area (a template cell beside a finer one makes up to two more).
    """
    length = dom.perimeter if refined_length is None else refined_length
    return quads_for(length, dom.perimeter, dom.area, size, max_size)


def quads_for(
    length: float, perimeter: float, area: float, size: float, max_size: float | None
) -> float:
    """``estimated_quads``' formula on the curves' (refined) ``length``, their ``perimeter``
    and the meshed ``area``."""
    per_length = length / size
    depth = math.log2(1.0 + area / max(perimeter * size, 1e-300))
    graded = 16.0 * per_length * (1.0 + 0.1 * depth)
    return graded if max_size is None else graded + 2.0 * area / max_size**2


class StageTimer:
    """Seconds per stage (``stats["t_<stage>"]``, summed over refinement rounds), and the
    caller's ``progress(stage, fraction)``, which may return ``False`` to cancel."""

    def __init__(self, progress: Callable[[str, float], bool | None] | None):
        self.stats: dict = {}
        self.t = time.perf_counter()
        self.progress = progress

    def lap(self, name: str, fraction: float) -> None:
        now = time.perf_counter()
        self.stats["t_" + name] = self.stats.get("t_" + name, 0.0) + now - self.t
        self.t = now
        if self.progress is not None and self.progress(name, fraction) is False:
            raise Cancelled(f"meshing was cancelled during the {name} stage")
