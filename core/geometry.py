"""Small vectorised geometry kernels shared by the stages: distances, angles, components.

All functions take and return numpy arrays; shapes are given in each docstring.
"""

from __future__ import annotations

import numpy as np
import shapely


def segment_tree(starts: np.ndarray, ends: np.ndarray) -> shapely.STRtree:
    """An R-tree over the segments ``starts[k] → ends[k]`` (``(m, 2)`` each)."""
    lines = shapely.linestrings(np.stack([starts, ends], axis=1))
    return shapely.STRtree(lines)


def points_near_segments(
    tree: shapely.STRtree, xy: np.ndarray, distance: float
) -> tuple[np.ndarray, np.ndarray]:
    """All ``(point, segment)`` index pairs closer than ``distance``; ``(k,)`` each."""
    if len(xy) == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    pts = shapely.points(xy)
    i, j = tree.query(pts, predicate="dwithin", distance=distance)
    return i.astype(np.int64), j.astype(np.int64)


def closest_on_segments(
    p: np.ndarray, a: np.ndarray, b: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Closest points of segments ``a→b`` to points ``p`` (all ``(k, 2)``).

    Returns ``(q (k,2), distance (k,), t (k,))`` with ``q = a + t (b - a)``, ``t ∈ [0, 1]``.
    """
    d = b - a
    dd = np.einsum("ij,ij->i", d, d)
    t = np.einsum("ij,ij->i", p - a, d) / np.where(dd > 0, dd, 1.0)
    t = np.clip(t, 0.0, 1.0)
    q = a + t[:, None] * d
    return q, np.linalg.norm(p - q, axis=1), t


def segment_box_distance(
    a: np.ndarray, b: np.ndarray, lo: np.ndarray, hi: np.ndarray
) -> np.ndarray:
    """``(k,)``: distance between segments ``a→b`` and axis-aligned boxes ``[lo, hi]`` (all
    ``(k, 2)``); 0 where they meet.

    Two disjoint convex polygons are closest at a vertex of one of them, so the distance is the
    least of the segment's ends to the box and the box's corners to the segment; whether they
    meet is the segment clipped to the box (Liang–Barsky), both vectorised.
    """
    d = b - a
    t0, t1 = np.zeros(len(a)), np.ones(len(a))
    meets = np.ones(len(a), bool)
    with np.errstate(divide="ignore", invalid="ignore"):
        for axis in (0, 1):
            p = d[:, axis]
            flat = p == 0.0
            meets &= ~flat | ((a[:, axis] >= lo[:, axis]) & (a[:, axis] <= hi[:, axis]))
            ta = (lo[:, axis] - a[:, axis]) / p
            tb = (hi[:, axis] - a[:, axis]) / p
            t0 = np.where(flat, t0, np.maximum(t0, np.minimum(ta, tb)))
            t1 = np.where(flat, t1, np.minimum(t1, np.maximum(ta, tb)))
    meets &= t0 <= t1
    dist = np.minimum(_point_box_distance(a, lo, hi), _point_box_distance(b, lo, hi))
    for corner in (
        lo,
        hi,
        np.column_stack([lo[:, 0], hi[:, 1]]),
        np.column_stack([hi[:, 0], lo[:, 1]]),
    ):
        dist = np.minimum(dist, closest_on_segments(corner, a, b)[1])
    return np.where(meets, 0.0, dist)


def _point_box_distance(p: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    return np.linalg.norm(np.maximum(np.maximum(lo - p, p - hi), 0.0), axis=1)


def cross2(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """z-component of the cross product of ``(k, 2)`` vectors."""
    return u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]


def components(eu: np.ndarray, ev: np.ndarray, nv: int) -> np.ndarray:
    """Connected-component label (the smallest vertex of each) of a graph, vectorised.

    Shiloach–Vishkin style: hook the larger root of every edge onto the smaller, then jump
    pointers until every vertex points at its root; O(log n) rounds, not O(diameter).
    """
    parent = np.arange(nv)
    while True:
        pu, pv = parent[eu], parent[ev]
        lo, hi = np.minimum(pu, pv), np.maximum(pu, pv)
        differ = lo != hi
        if not differ.any():
            return parent
        np.minimum.at(parent, hi[differ], lo[differ])
        while True:
            jumped = parent[parent]
            if np.array_equal(jumped, parent):
                break
            parent = jumped


def corner_angles(corners: np.ndarray) -> np.ndarray:
    """``(F, 4)`` interior angles (degrees) of quads given as ``(F, 4, 2)`` corners."""
    prev = np.roll(corners, 1, axis=1) - corners
    nxt = np.roll(corners, -1, axis=1) - corners
    cross = nxt[..., 0] * prev[..., 1] - nxt[..., 1] * prev[..., 0]
    dot = np.einsum("fkd,fkd->fk", nxt, prev)
    ang = np.degrees(np.arctan2(cross, dot))
    return np.where(ang < 0, ang + 360.0, ang)


def edge_ratios(corners: np.ndarray) -> np.ndarray:
    """``(...)`` shortest / longest edge of quads given as ``(..., 4, 2)`` corners."""
    length = np.linalg.norm(np.roll(corners, -1, axis=-2) - corners, axis=-1)
    return length.min(axis=-1) / length.max(axis=-1)


def interior_angle(a, b, c) -> np.ndarray:
    """Interior angle (degrees, 0–360) at ``b`` of a counter-clockwise polygon ``… a b c …``."""
    u, w = c - b, a - b
    ang = np.degrees(np.arctan2(cross2(u, w), np.einsum("ij,ij->i", u, w)))
    return np.where(ang < 0, ang + 360.0, ang)


def unsigned_angle(u, v) -> np.ndarray:
    """Angle (degrees, 0–180) between vectors ``u`` and ``v``."""
    return np.degrees(np.abs(np.arctan2(cross2(u, v), np.einsum("...i,...i->...", u, v))))


def deviation(angle) -> np.ndarray:
    """min(angle, 180° − angle): how far a corner is from degenerate (0° or 180°)."""
    return np.minimum(angle, 180.0 - angle)


def point_line_distance(p, a, b) -> np.ndarray:
    """Distances ``(k,)`` of points ``p`` from the lines through ``a`` and ``b`` (all ``(k, 2)``)."""
    return np.abs(cross2(b - a, p - a)) / np.hypot(*(b - a).T)


def cell_side_clearance(xy: np.ndarray, cell: np.ndarray, corner_xy) -> np.ndarray:
    """``(k,)``: each point's distance to the nearest side (as a line) of its ``cell (k, 2)``,
    the cell's corners placed by ``corner_xy(corners (k, 2)) -> (k, 2)``."""
    quad = [corner_xy(cell + o) for o in ([0, 0], [1, 0], [1, 1], [0, 1])]
    return np.min([point_line_distance(xy, quad[k], quad[(k + 1) % 4]) for k in range(4)], axis=0)


def corner_deviations(corners: np.ndarray) -> np.ndarray:
    """``(..., 4)``: how far each corner of quads ``(..., 4, 2)`` (either orientation) is from
    degenerate, min(θ, 180° − θ) in degrees."""
    nxt = np.roll(corners, -1, axis=-2) - corners
    prev = np.roll(corners, 1, axis=-2) - corners
    return deviation(unsigned_angle(nxt, prev))


def clipped_to_boxes(starts, ends, lo, hi) -> tuple[np.ndarray, np.ndarray]:
    """The pieces of the segments ``starts → ends (k, 2)`` inside the boxes ``lo``–``hi``
    ``(k, 2)`` (one box per segment; Liang–Barsky): ``(starts, ends)`` of those that meet
    their box."""
    d = ends - starts
    t0, t1 = np.zeros(len(d)), np.ones(len(d))
    keep = np.ones(len(d), bool)
    for axis in (0, 1):
        flat = d[:, axis] == 0.0
        p = starts[:, axis]
        keep &= ~flat | ((p >= lo[:, axis]) & (p <= hi[:, axis]))
        step = np.where(flat, 1.0, d[:, axis])
        ta, tb = (lo[:, axis] - p) / step, (hi[:, axis] - p) / step
        t0 = np.where(flat, t0, np.maximum(t0, np.minimum(ta, tb)))
        t1 = np.where(flat, t1, np.minimum(t1, np.maximum(ta, tb)))
    keep &= t0 <= t1
    d, starts = d[keep], starts[keep]
    return starts + t0[keep, None] * d, starts + t1[keep, None] * d
