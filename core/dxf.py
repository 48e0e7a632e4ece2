"""DXF input: a CAD drawing's outlines as polylines, through the ``ezdxf`` library.

The model space's LINE, ARC, CIRCLE, ELLIPSE, SPLINE, LWPOLYLINE (bulges are arcs) and 2-D
POLYLINE entities become curves (``ezdxf.path`` converts each to world coordinates, and its
curved pieces are flattened so that no chord is farther than ``flatness`` × the drawing's extent
from the curve); block references (INSERT) are exploded with their transforms; POINT entities are
isolated points. A CAD outline is often drawn as separate pieces end to end (lines and arcs, a
spline whose last point is its first): pieces whose ends meet within ``tolerances.DXF_JOIN`` ×
the extent are joined, and a chain of pieces that comes back to its start is a closed loop; what
stays open is a hanging curve. A curve's layer names the region it bounds (``names.py``; not
the default layer "0", nor a loop joined from pieces on different layers). Entities of other kinds (text, dimensions, hatches, 3-D entities) are listed in a
``QuadMeshWarning`` — never dropped silently.
"""

from __future__ import annotations

import warnings
from collections import Counter
from pathlib import Path

import numpy as np
import shapely

from . import tolerances as tol
from .errors import InvalidDomainError, QuadMeshWarning
from .geometry import components

_CURVES = ("LINE", "ARC", "CIRCLE", "ELLIPSE", "SPLINE", "LWPOLYLINE", "POLYLINE")


def read_dxf(path: str | Path, flatness: float = 1e-3):
    """``(curves, points)``: ``(points (n, 2), closed, layer or None)`` per curve, and
    ``(p, 2)`` points."""
    try:
        import ezdxf
        from ezdxf import path as dxf_path
    except ImportError as exc:  # an optional dependency: pip install quadmesh[formats]
        raise InvalidDomainError("reading DXF needs ezdxf: pip install ezdxf") from exc
    try:
        doc = ezdxf.readfile(str(path))
    except (OSError, ezdxf.DXFError) as exc:
        raise InvalidDomainError(f"{path}: not a readable DXF file ({exc})") from exc
    paths, points, skipped = [], [], Counter()
    for entity in _entities(doc.modelspace(), skipped):
        kind = entity.dxftype()
        if kind == "POINT":
            points.append(tuple(entity.dxf.location))
        elif kind in _CURVES and not _is_3d_polyline(entity):
            paths.append((dxf_path.make_path(entity), _closed_entity(entity), _layer(entity)))
        else:
            skipped[kind] += 1
    if skipped:
        listed = ", ".join(f"{n} {kind}" for kind, n in sorted(skipped.items()))
        warnings.warn(
            f"{path}: skipped entities QuadMesh does not read: {listed}",
            QuadMeshWarning,
            stacklevel=2,
        )
    if not paths:
        raise InvalidDomainError(
            f"{path}: the drawing holds no lines, arcs, circles, ellipses, splines or "
            "polylines to mesh"
        )
    extent = _extent(paths, points)
    pieces = [_flattened(p, flatness * extent) for p, _closed, _layer in paths]
    _check_planar(path, pieces, points, extent)
    join = tol.DXF_JOIN * extent
    closed = [c or _returns(p, join) for (_p, c, _l), p in zip(paths, pieces)]
    layers = [layer for _p, _c, layer in paths]
    curves = [
        (_ring(p[:, :2], join), True, layer) for p, c, layer in zip(pieces, closed, layers) if c
    ]
    opens = [k for k, c in enumerate(closed) if not c]
    curves += joined([pieces[k][:, :2] for k in opens], join, [layers[k] for k in opens])
    xy = np.asarray(points, float).reshape(-1, 3)[:, :2]
    return curves, xy


def _entities(space, skipped: Counter, depth: int = 0):
    """The entities of ``space``, block references exploded (nested up to 8 deep)."""
    for entity in space:
        if entity.dxftype() == "INSERT" and depth < 8:
            yield from _entities(entity.virtual_entities(), skipped, depth + 1)
        elif entity.dxftype() == "INSERT":
            skipped["INSERT nested deeper than 8"] += 1
        else:
            yield entity


def _is_3d_polyline(entity) -> bool:
    return entity.dxftype() == "POLYLINE" and not entity.is_2d_polyline


def _closed_entity(entity) -> bool:
    kind = entity.dxftype()
    if kind == "CIRCLE":
        return True
    if kind == "ELLIPSE":
        span = (entity.dxf.end_param - entity.dxf.start_param) % (2 * np.pi)
        return span == 0.0
    if kind in ("LWPOLYLINE", "POLYLINE"):
        return bool(entity.is_closed)
    if kind == "SPLINE":
        return bool(entity.closed)
    return False


def _layer(entity) -> str | None:
    """The entity's layer, None on the default layer "0" (a drawing without layers)."""
    layer = entity.dxf.get("layer", "0")
    return None if layer == "0" else str(layer)


def _extent(paths, points) -> float:
    vertices = [np.asarray([tuple(v) for v in p.control_vertices()]) for p, _c, _l in paths]
    allv = np.concatenate([v.reshape(-1, 3) for v in vertices] + [np.reshape(points, (-1, 3))])
    span = allv[:, :2].max(axis=0) - allv[:, :2].min(axis=0)
    return max(float(span.max()), 1e-12)


def _flattened(dxf_path, distance: float) -> np.ndarray:
    """``(n, 3)``: the path's points, curves flattened to chords within ``distance``."""
    return np.asarray([tuple(v) for v in dxf_path.flattening(distance, segments=4)], float)


def _check_planar(path, pieces, points, extent: float) -> None:
    z = np.concatenate([p[:, 2] for p in pieces] + [np.reshape(points, (-1, 3))[:, 2]])
    if z.max() - z.min() > tol.DXF_PLANAR * extent:
        raise InvalidDomainError(
            f"{path}: the drawing is not flat: its z ranges from {z.min():.6g} to {z.max():.6g}; "
            "QuadMesh meshes planar outlines, so project the drawing onto a plane first"
        )


def _ring(points: np.ndarray, tol: float) -> np.ndarray:
    """A closed curve's points without the last one where it repeats the first."""
    return points[:-1] if np.linalg.norm(points[-1] - points[0]) <= tol else points


def _returns(points: np.ndarray, tol: float) -> bool:
    return len(points) > 2 and bool(np.linalg.norm(points[-1, :2] - points[0, :2]) <= tol)


def joined(pieces: list[np.ndarray], tol: float, layers: list) -> list[tuple]:
    """Open ``pieces (n_i, 2)`` joined where their ends meet (within ``tol``) at a point only
    two ends share: ``(points, closed, layer)`` per chain, closed where the chain comes back to
    its start, with the layer all its pieces share (else None). A point where one end, or three
    or more, meet ends the chains through it."""
    if not pieces:
        return []
    ends = np.array([[p[0], p[-1]] for p in pieces]).reshape(-1, 2)
    node = _merged(ends, tol)
    degree = np.bincount(node, minlength=node.max() + 1)
    used = np.zeros(len(pieces), bool)
    at_node: dict[int, list[int]] = {}
    for k, n in enumerate(node):
        at_node.setdefault(int(n), []).append(k)
    out = []
    starts = [k for k in range(len(ends)) if degree[node[k]] != 2]
    starts += list(range(len(ends)))  # then the closed cycles of pieces
    for end in starts:
        if used[end // 2]:
            continue
        chain, closed, parts = _walk(end, pieces, node, degree, at_node, used)
        shared = {layers[k] for k in parts}
        layer = shared.pop() if len(shared) == 1 else None
        out.append((_ring(chain, tol) if closed else chain, closed, layer))
    return out


def _merged(ends: np.ndarray, tol: float) -> np.ndarray:
    """``(2n,)``: one id per group of ends within ``tol`` of each other."""
    tree = shapely.STRtree(shapely.points(ends))
    a, b = tree.query(shapely.points(ends), predicate="dwithin", distance=tol)
    label = components(a.astype(np.int64), b.astype(np.int64), len(ends))
    return np.unique(label, return_inverse=True)[1]


def _walk(end: int, pieces, node, degree, at_node, used):
    """Follow pieces from piece end ``end`` (2k: piece k's start, 2k + 1 its end) through
    points two ends share; the chain's points, whether it came back to where it started, and
    the pieces it took."""
    first = node[end]
    parts, taken = [], []
    while True:
        k = end // 2
        used[k] = True
        taken.append(k)
        parts.append(pieces[k] if end % 2 == 0 else pieces[k][::-1])
        far = end ^ 1
        here = node[far]
        if degree[here] != 2 or here == first:
            break
        nxt = [e for e in at_node[int(here)] if e != far and not used[e // 2]]
        if not nxt:
            break
        end = nxt[0]
    chain = np.concatenate([parts[0]] + [p[1:] for p in parts[1:]])
    return chain, bool(node[end ^ 1] == first and len(chain) > 2), taken
