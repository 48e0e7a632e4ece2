"""Chords: the straight replacement of the curve inside each cell (paper 2.3).

Between two consecutive nodes of a chain (``nodes.py``) the curve lies in one cell and is
replaced by the straight chord between them, so every boundary vertex of the mesh lies exactly
on the input. The cut is *resolved* at a cell size when no chord deviates from its curve piece
by more than ``MAX_CHORD_DEVIATION``, chords in a cell neither cross nor come closer than
``MIN_CHORD_GAP``, and chords keep clear of cell corners; each failure is a conflict, refined.
A chord's midpoint (the node that subdivides it) is placed on the curve.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely

from . import tolerances as tol
from .conflicts import Conflict, Reason
from .curves import Curves
from .geometry import closest_on_segments
from .keys import NONGRID, cell_keys
from .nodes import ChainNodes, NodeWalk, curve_vertex_range, expand_ranges


@dataclass(frozen=True)
class Chords:
    """The chords of a cut, ``(c,)`` arrays: from node ``a`` to node ``b`` (indices into the
    nodes; keys ``key_a``, ``key_b``; positions ``pa``, ``pb (c, 2)``) along ``chain``, in
    ``cell (c, 2)`` (key ``cell_key``), with the regions on their ``left`` and ``right``."""

    a: np.ndarray
    b: np.ndarray
    chain: np.ndarray
    cell: np.ndarray
    cell_key: np.ndarray
    pa: np.ndarray
    pb: np.ndarray
    key_a: np.ndarray
    key_b: np.ndarray
    left: np.ndarray
    right: np.ndarray

    def __len__(self) -> int:
        return len(self.a)


def node_keys(nodes: ChainNodes) -> np.ndarray:
    """``(n,)`` the key of each node: its own, except that the nodes of a junction (one per
    chain end meeting there) share one."""
    n = len(nodes.param)
    rep = np.arange(n)
    grouped = np.flatnonzero(nodes.junction >= 0)
    if len(grouped):
        first = np.full(int(nodes.junction.max()) + 1, n)
        np.minimum.at(first, nodes.junction[grouped], grouped)
        rep[grouped] = first[nodes.junction[grouped]]
    return NONGRID + rep.astype(np.int64)


def chords_of(walk: NodeWalk, key: np.ndarray, curves: Curves, zone) -> Chords:
    """Node → next node of its chain, in the cell after the first (with a zone: only the
    chords in this depth's cells; the others are another depth's)."""
    a = np.flatnonzero(walk.has_next)
    b = walk.nxt[a]
    chain = walk.nodes.chain[a]
    cell = walk.cell[a]
    if zone is not None:
        mine = zone.allowed(cell)
        a, b, chain, cell = a[mine], b[mine], chain[mine], cell[mine]
    xy = walk.nodes.xy
    return Chords(
        a,
        b,
        chain,
        cell,
        cell_keys(cell),
        xy[a],
        xy[b],
        key[a],
        key[b],
        curves.left[chain],
        curves.right[chain],
    )


def chord_conflicts(chords: Chords, walk: NodeWalk, curves: Curves, apex, corner_xy, s: float):
    """Where the chords do not resolve the curve at cell size ``s``: ``(conflicts, retry)``,
    ``retry (r, 2, 2)`` the chords too close to a cell corner (repelling the corners from them
    too, at the same size, usually resolves it). ``apex (k, 2)`` are the kept vertices and
    isolated points, where chords may meet at the input's own angle."""
    conflicts = []
    nodes = walk.nodes
    a, b = chords.a, chords.b
    dev = _chord_deviation(nodes.param, nodes.chain, a, b, chords.pa, chords.pb, curves, s)
    if len(dev):
        conflicts.append(Conflict(Reason.TIGHT_BEND, dev))
    close = _close_chords(chords, apex, s)
    if len(close):
        conflicts.append(Conflict(Reason.CLOSE_CURVES, close))
    retry = np.zeros((0, 2, 2))
    if len(chords):
        near = _near_corner(chords, nodes.kept, corner_xy, s)
        if near.any():
            pa, pb = chords.pa[near], chords.pb[near]
            conflicts.append(Conflict(Reason.CHORD_NEAR_CORNER, (pa + pb) / 2))
            retry = np.stack([pa, pb], axis=1)
    return conflicts, retry


def _close_chords(chords: Chords, apex: np.ndarray, s: float) -> np.ndarray:
    """Middles of the chords closer than ``MIN_CHORD_GAP`` to another chord of their cell
    that shares no node with them: a strip between two curves thinner than that would be cut
    into slivers, so it refines. Near a kept vertex the gap is the input's own angle (a wedge
    at its apex narrows at every scale), so there only crossing counts."""
    # Only chords that share their cell with another can be too close to one of it.
    _, cell_of, count = np.unique(chords.cell_key, return_inverse=True, return_counts=True)
    shared = np.flatnonzero(count[cell_of.ravel()] > 1)
    if len(shared) == 0:
        return np.zeros((0, 2))
    pa, pb = chords.pa[shared], chords.pb[shared]
    chord_lines = shapely.linestrings(np.stack([pa, pb], axis=1))
    ctree = shapely.STRtree(chord_lines)
    x1, x2 = ctree.query(chord_lines, predicate="dwithin", distance=tol.MIN_CHORD_GAP * s)
    cell_key, key_a, key_b = (a[shared] for a in (chords.cell_key, chords.key_a, chords.key_b))
    m = (x1 < x2) & (cell_key[x1] == cell_key[x2])
    x1, x2 = x1[m], x2[m]
    ka1, kb1 = key_a[x1], key_b[x1]
    ka2, kb2 = key_a[x2], key_b[x2]
    share = (kb1 == ka2) | (ka1 == kb2) | (ka1 == ka2) | (kb1 == kb2)
    x1, x2 = x1[~share], x2[~share]
    if len(x1) and len(apex):
        near_apex = np.zeros(len(shared), bool)
        hit, _ = shapely.STRtree(shapely.points(apex)).query(
            chord_lines, predicate="dwithin", distance=tol.CHORD_GAP_APEX_ZONE * s
        )
        near_apex[hit] = True
        wedge = near_apex[x1] | near_apex[x2]
        crossing = shapely.intersects(chord_lines[x1], chord_lines[x2])
        keep = ~wedge | crossing
        x1, x2 = x1[keep], x2[keep]
    return (pa[x1] + pb[x1]) / 2


def _near_corner(chords: Chords, kept: np.ndarray, corner_xy, s: float) -> np.ndarray:
    """``(c,) bool``: chords closer to a corner of their cell than ``MIN_CORNER_CHORD`` × s;
    a chord from a kept vertex may come as close to a corner as the corner may come to the
    curve there (repelling relaxes clearance inside acute corners)."""
    cc = chords.cell
    corners = np.stack(
        [corner_xy(cc), corner_xy(cc + [1, 0]), corner_xy(cc + [1, 1]), corner_xy(cc + [0, 1])],
        axis=1,
    )
    _, dist, _ = closest_on_segments(
        corners.reshape(-1, 2), np.repeat(chords.pa, 4, axis=0), np.repeat(chords.pb, 4, axis=0)
    )
    at_kept = kept[chords.a] | kept[chords.b]
    limit = np.where(at_kept, tol.MIN_CORNER_CLEARANCE_AT_KEPT, tol.MIN_CORNER_CHORD)
    return dist.reshape(-1, 4).min(axis=1) < limit * s * (1.0 - 1e-9)


def _chord_deviation(param, chain, ch_a, ch_b, pa, pb, curves: Curves, s: float) -> np.ndarray:
    """Middles of the chords ``ch_a → ch_b`` (node indices; nodes at curve ``param`` on
    ``chain``) that deviate from their curve piece by more than ``MAX_CHORD_DEVIATION``."""
    if len(ch_a) == 0:
        return np.zeros((0, 2))
    starts = curves.starts
    first = curves.first_segment[chain[ch_a]]
    count = curves.segment_count[chain[ch_a]]
    lo, span = curve_vertex_range(param[ch_a], param[ch_b], count)
    owner, vid = expand_ranges(lo, span, first, count)
    if len(owner) == 0:
        return np.zeros((0, 2))
    _, dist, _ = closest_on_segments(starts[vid], pa[owner], pb[owner])
    worst = np.zeros(len(ch_a))
    np.maximum.at(worst, owner, dist)
    bad = worst > tol.MAX_CHORD_DEVIATION * s
    return ((pa[bad] + pb[bad]) / 2).reshape(-1, 2)


def chord_midpoints_on_curve(param, chain, ch_a, ch_b, pa, pb, curves: Curves) -> np.ndarray:
    """The point of each chord's own curve piece (the chords ``ch_a → ch_b`` as in
    ``_chord_deviation``) that its midpoint node takes: the one closest to the chord's middle,
    unless that one lies beside the chord's outer quarters (``MIDPOINT_MIDDLE``: where the piece
    runs close to a cell side, the nearest point can be next to a node, and the edge between
    them tiny); then the piece's point on the chord's perpendicular bisector, which is at least
    half the chord from either node."""
    starts, ends = curves.starts, curves.ends
    mid = (pa + pb) / 2
    first = curves.first_segment[chain[ch_a]]
    count = curves.segment_count[chain[ch_a]]
    lo = np.floor(param[ch_a]).astype(np.int64)
    # The last segment of the piece: the one ending at the chord's end (a node at a vertex
    # ends the segment before it; on an open chain there is no segment after its last vertex).
    hi = np.ceil(param[ch_b]).astype(np.int64) - 1
    span = hi - lo + 1
    span = np.where(param[ch_b] <= param[ch_a], span + count, span)
    owner, sid = expand_ranges(lo, span, first, count)
    q, dist, _ = closest_on_segments(mid[owner], starts[sid], ends[sid])
    best = np.full(len(ch_a), np.inf)
    np.minimum.at(best, owner, dist)
    pick = np.flatnonzero(dist == best[owner])
    out = mid.copy()
    out[owner[pick]] = q[pick]
    along = pb - pa
    length2 = np.einsum("ij,ij->i", along, along)
    t = np.einsum("ij,ij->i", out - pa, along) / np.where(length2 > 0, length2, 1.0)
    aside = np.abs(t - 0.5) > tol.MIDPOINT_MIDDLE / 2.0
    if aside.any():
        ends_of = _piece_segments(owner, sid, pa, pb, curves)
        bisected = _on_bisector(owner, *ends_of, mid, along, len(ch_a))
        out[aside] = bisected[aside]
    return out


def _piece_segments(owner, sid, pa, pb, curves: Curves):
    """The segments of each chord's curve piece (``owner``, ``sid`` from ``expand_ranges``),
    the first starting at the chord's start node and the last ending at its end node."""
    start = curves.starts[sid].copy()
    end = curves.ends[sid].copy()
    first = np.r_[True, owner[1:] != owner[:-1]]
    last = np.r_[owner[1:] != owner[:-1], True]
    start[first] = pa[owner[first]]
    end[last] = pb[owner[last]]
    return start, end


def _on_bisector(owner, start, end, mid, along, n: int) -> np.ndarray:
    """``(n, 2)``: per chord, the point of its piece's segments ``start → end`` on the chord's
    perpendicular bisector nearest its middle ``mid`` (the piece runs from one side of the
    bisector to the other, so there is one)."""
    f0 = np.einsum("ij,ij->i", start - mid[owner], along[owner])
    f1 = np.einsum("ij,ij->i", end - mid[owner], along[owner])
    hit = (np.minimum(f0, f1) <= 0.0) & (np.maximum(f0, f1) >= 0.0) & (f0 != f1)
    w = np.where(hit, f0 / np.where(hit, f0 - f1, 1.0), 0.0)
    x = start + w[:, None] * (end - start)
    gap = np.where(hit, np.linalg.norm(x - mid[owner], axis=1), np.inf)
    best = np.full(n, np.inf)
    np.minimum.at(best, owner, gap)
    out = mid.copy()
    pick = np.flatnonzero(hit & (gap == best[owner]))
    out[owner[pick]] = x[pick]
    return out
