"""SVG input: paths and shapes to closed polylines, through the ``svgelements`` library.

Transforms are applied (``svgelements`` reifies them), y is flipped so that the drawing is
upright in the mesh's y-up frame, and curved segments (Béziers, arcs) are flattened finely
enough that the chords stay within ``flatness`` × the drawing's extent of the curve. Corners
between segments are kept exactly, so sharp features survive flattening.
"""

from __future__ import annotations

import math
from pathlib import Path as FilePath

import numpy as np

from .errors import InvalidDomainError


def read_svg_curves(path: str | FilePath, flatness: float = 1e-3) -> list[tuple[np.ndarray, bool]]:
    """``(points (n, 2), closed)`` of every filled or stroked shape, in drawing order."""
    try:
        import svgelements as se
    except ImportError as exc:  # pragma: no cover - svgelements is a runtime dependency
        raise InvalidDomainError("reading SVG needs the svgelements package") from exc
    try:
        svg = se.SVG.parse(str(path))
    except (OSError, ValueError, SyntaxError) as exc:
        raise InvalidDomainError(f"{path}: not a readable SVG file ({exc})") from exc
    except Exception as exc:  # noqa: BLE001 - the XML parser raises its own ParseError types
        raise InvalidDomainError(f"{path}: not a readable SVG file ({exc})") from exc

    subpaths = []
    for element in svg.elements():
        if not isinstance(element, se.Shape) or isinstance(element, se.Text):
            continue
        if not _visible(element):
            continue
        shape_path = se.Path(element)
        if len(shape_path) == 0:
            continue
        subpaths.extend(se.Path(sub) for sub in shape_path.as_subpaths())
    if not subpaths:
        raise InvalidDomainError(f"{path}: the SVG holds no paths or shapes to mesh")

    boxes = np.array([sp.bbox() for sp in subpaths if sp.bbox() is not None], dtype=float)
    extent = float(
        max(boxes[:, 2].max() - boxes[:, 0].min(), boxes[:, 3].max() - boxes[:, 1].min())
    )
    step = max(flatness * extent, 1e-12)

    curves = []
    for sp in subpaths:
        points, closed = _flatten(sp, se, step)
        if len(points) < 2:
            continue
        points[:, 1] *= -1.0  # SVG's y points down
        if not closed and np.linalg.norm(points[-1] - points[0]) <= step:
            closed = True
        if closed and np.linalg.norm(points[-1] - points[0]) <= step:
            points = points[:-1]
        curves.append((points, closed))
    return curves


def _visible(element) -> bool:
    """False for shapes drawn neither filled nor stroked, or fully transparent (frames, guides)."""
    opacity = element.values.get("opacity")
    if opacity is not None and float(opacity) == 0.0:
        return False
    fill = getattr(element, "fill", None)
    stroke = getattr(element, "stroke", None)
    no_fill = fill is None or getattr(fill, "value", None) is None
    no_stroke = stroke is None or getattr(stroke, "value", None) is None
    return not (no_fill and no_stroke)


def _flatten(subpath, se, step: float) -> tuple[np.ndarray, bool]:
    pts: list = []
    closed = False
    for seg in subpath:
        if isinstance(seg, se.Move):
            pts.append((seg.end.x, seg.end.y))
        elif isinstance(seg, se.Close):
            closed = True
        elif isinstance(seg, se.Line):
            pts.append((seg.end.x, seg.end.y))
        else:
            # Sagitta of a circular arc of chord c and radius r is c²/8r; sampling by length
            # with enough points keeps the deviation near `step` for any reasonable curvature.
            n = max(4, math.ceil(math.sqrt(max(seg.length(), 0.0) / step) * 2))
            t = np.linspace(0.0, 1.0, n + 1)[1:]
            xy = np.asarray(seg.npoint(t), dtype=float).reshape(-1, 2)
            pts.extend(map(tuple, xy))
    return np.asarray(pts, dtype=float).reshape(-1, 2), closed
