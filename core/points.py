"""A domain's isolated points, validated (paper 2.3.1: points are mesh vertices).

Coincident points are merged; a point on a curve becomes a *kept* vertex of that curve (inserted
into the segment it lies on, or the vertex it is); every point left isolated must lie inside the
meshed region (``domain.py`` calls these once, in validation).
"""

from __future__ import annotations

import logging

import numpy as np
import shapely

from . import tolerances as tol
from .errors import InvalidDomainError

log = logging.getLogger(__name__)


def isolated_and_kept(points, kept, arr, region):
    """The isolated points (all inside the region) and the kept points on the chains: a
    point on a piece of curve the arrangement dropped (a curve retracing another, both sides
    one region) is an isolated point after all."""
    if len(kept):
        chain_xy = np.concatenate(arr.chains)
        on_chain = np.isin(kept[:, 0] + 1j * kept[:, 1], chain_xy[:, 0] + 1j * chain_xy[:, 1])
        points = np.concatenate([points, kept[~on_chain]])
        kept = kept[on_chain]
    if len(points):
        out = ~shapely.contains_xy(region, points[:, 0], points[:, 1])
        if out.any():
            k = int(np.flatnonzero(out)[0])
            raise InvalidDomainError(
                f"point {k} at ({points[k][0]:.6g}, {points[k][1]:.6g}) lies outside every meshed region; isolated "
                "points must be inside the domain"
            )
    return points, kept


def merged_points(points: np.ndarray, merge: float) -> np.ndarray:
    """Isolated points with coincident ones merged (the first of each kept, in input order)."""
    if len(points) < 2:
        return points
    q = np.round(points / max(merge, 1e-300)).astype(np.int64)
    _, first = np.unique(q, axis=0, return_index=True)
    if len(first) < len(points):
        log.warning("merged %d coincident isolated points", len(points) - len(first))
    return points[np.sort(first)]


def points_on_curves(points, loops, opens, extent):
    """Isolated points lying on a curve become kept vertices of that curve.

    Returns the points left isolated, the kept ones ``(k, 2)``, and the curves with those
    points inserted into the segments they lie on.
    """
    if len(points) == 0:
        return points, np.zeros((0, 2)), loops, opens
    curves = [(p, True) for p in loops] + [(p, False) for p in opens]
    starts = np.concatenate([p if closed else p[:-1] for p, closed in curves])
    ends = np.concatenate([np.roll(p, -1, axis=0) if closed else p[1:] for p, closed in curves])
    owner = np.concatenate(
        [np.full(len(p) if closed else len(p) - 1, k) for k, (p, closed) in enumerate(curves)]
    )
    local = np.concatenate([np.arange(len(p) if c else len(p) - 1) for p, c in curves])
    tree = shapely.STRtree(shapely.linestrings(np.stack([starts, ends], axis=1)))
    reach = tol.POINT_ON_CURVE * extent
    pi, sj = tree.query(shapely.points(points), predicate="dwithin", distance=reach)
    on = np.zeros(len(points), bool)
    if len(pi) == 0:
        return points, np.zeros((0, 2)), loops, opens
    inserts: dict[int, list] = {}
    for p_i, s_j in zip(pi.tolist(), sj.tolist()):
        if on[p_i]:
            continue
        on[p_i] = True
        inserts.setdefault(int(owner[s_j]), []).append((int(local[s_j]), points[p_i]))
    new = [p for p, _ in curves]
    for k, items in inserts.items():
        p = new[k]
        for seg, xy in sorted(items, key=lambda it: -it[0]):
            a = p[seg]
            if np.linalg.norm(xy - a) <= reach:
                p = p.copy()
                p[seg] = xy  # the point is that vertex: snap the vertex to it
            elif np.linalg.norm(xy - p[(seg + 1) % len(p)]) <= reach:
                p = p.copy()
                p[(seg + 1) % len(p)] = xy
            else:
                p = np.insert(p, seg + 1, xy, axis=0)
        new[k] = p
    n_loops = len(loops)
    return points[~on], points[on], new[:n_loops], new[n_loops:]
