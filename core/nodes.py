"""Nodes: the points where each chain enters a new cell or must be kept (paper 2.3).

Along each chain, the *nodes* are its crossings of cell sides and its kept vertices (sharp
corners, junctions, free ends, input points on it), in curve order. Between two consecutive
nodes the curve lies in one cell; the cut replaces it there by the straight chord between them.

Shallow excursions (the curve leaves a cell and comes back through the same side) are dropped:
their two crossings go, and the curve is carried by the chord in the other cell. A closed chain
with no crossing left lies inside one cell: a conflict, refined. Each node then knows the cell
the curve is in just after it, which must be the cell the next crossing leaves.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from . import tolerances as tol
from .conflicts import Conflict, Reason
from .curves import Curves
from .geometry import cross2

#: A cell coordinate that marks "no cell holds this point".
NO_CELL = np.iinfo(np.int64).min


@dataclass(frozen=True)
class ChainNodes:
    """The nodes of the chains (crossings and kept vertices), parallel ``(n,)`` arrays.

    ``param`` is the curve parameter (segment index + fraction), ``chain`` the chain,
    ``side`` the crossed side (−1 for a kept vertex), ``t`` the position along it,
    ``entered``/``exited`` the ``(n, 2)`` cells the curve enters and leaves there, ``junction``
    the junction a chain end belongs to (−1 otherwise), ``vertex`` the curve vertex a kept
    vertex is (−1 for a crossing).
    """

    param: np.ndarray
    chain: np.ndarray
    is_cross: np.ndarray
    xy: np.ndarray
    side: np.ndarray
    t: np.ndarray
    entered: np.ndarray
    exited: np.ndarray
    junction: np.ndarray
    vertex: np.ndarray

    def take(self, index) -> ChainNodes:
        """The same selection (a mask or an order) of every array."""
        return ChainNodes(*(getattr(self, f.name)[index] for f in fields(self)))

    @property
    def kept(self) -> np.ndarray:
        """``(n,) bool``: the nodes that are kept vertices."""
        return self.vertex >= 0


@dataclass(frozen=True)
class NodeWalk:
    """The nodes with their links: ``nxt (n,)`` the next node of the chain (an open chain's
    last node is its own next), ``has_next (n,) bool``, and ``cell (n, 2)`` the cell the curve
    is in just after each node."""

    nodes: ChainNodes
    nxt: np.ndarray
    has_next: np.ndarray
    cell: np.ndarray


def chain_nodes(pre, curves: Curves, kept: np.ndarray, meshed, zone, s: float):
    """The nodes of the chains in ``pre``'s cells (``crossings.SideCrossings``) and the
    ``kept (V,) bool`` vertices, in curve order, shallow excursions dropped; and the conflicts
    found (loops inside one cell among the ``meshed (n_chains,) bool`` loops, deep
    excursions). With a ``zone``, a curve that leaves into another depth's cells is not
    dipping."""
    chain_of, closed = curves.chain, curves.closed
    si, gj, cx = pre.si, pre.gj, pre.cx
    A, B = pre.a_xy[si], pre.b_xy[si]
    P, Q = curves.starts[gj], curves.ends[gj]
    e = B - A
    t = np.einsum("ij,ij->i", cx - A, e) / np.einsum("ij,ij->i", e, e)
    enters_left = cross2(e, Q - P) > 0
    entered = np.where(enters_left[:, None], pre.side_left[si], pre.side_right[si])
    exited = np.where(enters_left[:, None], pre.side_right[si], pre.side_left[si])
    fidx = np.flatnonzero(kept)
    n_cross, n_kept = len(si), len(fidx)
    nodes = ChainNodes(
        param=np.concatenate([gj + pre.u, curves.param[fidx]]),
        chain=np.concatenate([chain_of[gj], curves.vchain[fidx]]),
        is_cross=np.concatenate([np.ones(n_cross, bool), np.zeros(n_kept, bool)]),
        xy=np.concatenate([cx, curves.xy[fidx]]),
        side=np.concatenate([si, np.full(n_kept, -1)]),
        t=np.concatenate([t, np.zeros(n_kept)]),
        entered=np.concatenate([entered, np.zeros((n_kept, 2), np.int64)]),
        exited=np.concatenate([exited, np.zeros((n_kept, 2), np.int64)]),
        junction=np.concatenate([np.full(n_cross, -1), curves.junction[fidx]]),
        vertex=np.concatenate([np.full(n_cross, -1), fidx]),
    )
    nodes = nodes.take(np.lexsort((nodes.param, nodes.chain)))
    conflicts: list[Conflict] = []
    n_chains = len(closed)
    first_seg = curves.first_segment
    crossings_per_chain = np.bincount(nodes.chain[nodes.is_cross], minlength=n_chains)
    for c in np.flatnonzero((crossings_per_chain == 0) & meshed):
        conflicts.append(Conflict(Reason.LOOP_IN_CELL, curves.starts[first_seg[c]][None, :]))
    nodes = nodes.take((crossings_per_chain[nodes.chain] > 0) | ~closed[nodes.chain])
    nodes, more = _without_excursions(nodes, pre, curves, meshed, zone, s, crossings_per_chain)
    return nodes, conflicts + more


def _without_excursions(nodes, pre, curves: Curves, meshed, zone, s, crossings_per_chain):
    """Drop shallow same-side excursions, repeatedly (dropping one pair can expose another);
    returns the nodes and the conflicts (a deep excursion, a loop left with no crossing)."""
    closed, n_chains = curves.closed, len(curves.closed)
    first_seg, seg_counts = curves.first_segment, curves.segment_count
    conflicts: list[Conflict] = []
    for _ in range(64):
        nxt = next_in_chain(nodes.chain, closed)
        same = (
            nodes.is_cross
            & nodes.is_cross[nxt]
            & (nodes.side == nodes.side[nxt])
            & (np.arange(len(nxt)) != nxt)
        )
        if zone is not None:  # a curve that leaves into another depth's cells is not dipping
            same &= zone.allowed(nodes.entered)
        if not same.any():
            break
        idx = np.flatnonzero(same)
        depth = _excursion_depth(idx, nxt, nodes, curves.starts, first_seg, seg_counts, pre)
        shallow = depth <= tol.MAX_DROPPED_EXCURSION * s
        if not shallow.any():
            conflicts.append(Conflict(Reason.EXCURSION, nodes.xy[idx[~shallow]]))
            break
        # Drop non-overlapping pairs only (a node may start one pair and end another).
        drop = np.zeros(len(nxt), bool)
        for k in idx[shallow]:
            if not drop[k] and not drop[nxt[k]]:
                drop[k] = drop[nxt[k]] = True
        nodes = nodes.take(~drop)
        counts = np.bincount(nodes.chain[nodes.is_cross], minlength=n_chains)
        for c in np.flatnonzero((counts == 0) & (crossings_per_chain > 0) & meshed):
            conflicts.append(Conflict(Reason.LOOP_IN_CELL, curves.starts[first_seg[c]][None, :]))
        nodes = nodes.take((counts[nodes.chain] > 0) | ~closed[nodes.chain])
        crossings_per_chain = counts
    return nodes, conflicts


def walk(nodes: ChainNodes, closed, grid, corner_xy, zone):
    """The nodes' links and the cell after each (``NodeWalk``), and the conflicts: a crossing
    that does not leave the cell the curve was in (numerically ambiguous). The walk is None
    where a node lies in no cell of the moved grid."""
    n = len(nodes.param)
    nxt = next_in_chain(nodes.chain, closed)
    cell = cells_after(nodes, closed, lambda xy: locate(grid, xy, corner_xy))
    # Consistency: a crossing leaves the cell the curve was in.
    prev = np.arange(n)
    has_next = nxt != np.arange(n)
    prev[nxt[has_next]] = np.flatnonzero(has_next)
    bad = nodes.is_cross & np.any(nodes.exited != cell[prev], axis=1)
    if zone is not None:
        # Between leaving this depth's cells and coming back the curve is not ours; an open
        # chain whose end lies at another depth starts here with a crossing.
        has_prev = np.zeros(n, bool)
        has_prev[nxt[has_next]] = True
        bad &= zone.allowed(cell[prev]) & has_prev
    conflicts = []
    if bad.any():
        conflicts.append(Conflict(Reason.NUMERIC, nodes.xy[bad]))
    lost = cell[:, 0] == NO_CELL
    if lost.any():
        conflicts.append(Conflict(Reason.NUMERIC, nodes.xy[lost]))
        return None, conflicts
    return NodeWalk(nodes, nxt, has_next, cell), conflicts


def next_in_chain(chain: np.ndarray, closed: np.ndarray) -> np.ndarray:
    """Index of the next node of the same chain (nodes sorted by chain, then parameter).

    A closed chain wraps to its first node; the last node of an open chain is its own next.
    """
    n = len(chain)
    nxt = np.arange(n) + 1
    if n == 0:
        return nxt
    last = np.ones(n, bool)
    last[:-1] = chain[1:] != chain[:-1]
    first_of = np.searchsorted(chain, chain)
    nxt[last] = np.where(closed[chain[last]], first_of[last], np.flatnonzero(last))
    return nxt


def cells_after(nodes, closed, locate) -> np.ndarray:
    """``(n, 2)``: the cell the curve is in just after each node.

    After a crossing it is the cell entered; after a kept vertex, the cell of the last crossing
    before it — on a closed chain possibly wrapping to the chain's last crossing, on an open
    chain the cell its first crossing leaves, or, with no crossing at all, the cell holding the
    chain's first node (``locate``).
    """
    n = len(nodes.chain)
    out = np.zeros((n, 2), np.int64)
    if n == 0:
        return out
    idx = np.arange(n)
    filled = np.maximum.accumulate(np.where(nodes.is_cross, idx, -1))
    first_of = np.searchsorted(nodes.chain, nodes.chain)
    n_chains = len(closed)
    cidx = idx[nodes.is_cross]
    last_c = np.full(n_chains, -1)
    np.maximum.at(last_c, nodes.chain[cidx], cidx)
    first_c = np.full(n_chains, n)
    np.minimum.at(first_c, nodes.chain[cidx], cidx)
    own = filled >= first_of
    out[own] = nodes.entered[filled[own]]
    lp = nodes.chain
    wrap = ~own & closed[lp]
    out[wrap] = nodes.entered[last_c[lp[wrap]]]
    lead = ~own & ~closed[lp] & (first_c[lp] < n)
    out[lead] = nodes.exited[first_c[lp[lead]]]
    alone = ~own & ~closed[lp] & (first_c[lp] == n)
    if alone.any():
        out[alone] = locate(nodes.xy[first_of[alone]])
    return out


def locate(grid, xy: np.ndarray, corner_xy) -> np.ndarray:
    """``(k, 2)`` level-0 cells of the moved grid holding each point (``NO_CELL`` if none)."""
    base = grid.cell_of(xy)
    out = np.full((len(xy), 2), NO_CELL)
    found = np.zeros(len(xy), bool)
    for di in (0, -1, 1):
        for dj in (0, -1, 1):
            c = base + [di, dj]
            quad = [corner_xy(c + o) for o in ([0, 0], [1, 0], [1, 1], [0, 1])]
            inside = np.ones(len(xy), bool)
            for k in range(4):
                a, b = quad[k], quad[(k + 1) % 4]
                inside &= cross2(b - a, xy - a) >= 0
            hit = inside & ~found
            out[hit] = c[hit]
            found |= hit
    return out


def curve_vertex_range(pa_param, pb_param, seg_count):
    """Curve vertex indices strictly between two node params, as (start, count) (cyclic)."""
    lo = np.floor(pa_param).astype(np.int64) + 1
    hi = np.ceil(pb_param).astype(np.int64) - 1  # inclusive
    span = hi - lo + 1
    wrap = pb_param <= pa_param
    span = np.where(wrap, span + seg_count, span)
    return lo, np.maximum(span, 0)


def expand_ranges(lo, count, chain_first, seg_count):
    """Flatten ranges of cyclic curve vertex indices; returns (owner, vertex index)."""
    owner = np.repeat(np.arange(len(lo)), count)
    off = np.arange(count.sum()) - np.repeat(np.cumsum(count) - count, count)
    rel = lo[owner] - chain_first[owner] + off
    vid = chain_first[owner] + rel % seg_count[owner]
    return owner, vid


def _excursion_depth(idx, nxt, nodes, starts, first_seg, seg_counts, pre):
    """How far the curve goes from the side it leaves and re-enters between nodes idx → nxt."""
    param, chain, side = nodes.param, nodes.chain, nodes.side
    a_xy, b_xy = pre.a_xy, pre.b_xy
    first = first_seg[chain[idx]]
    count = seg_counts[chain[idx]]
    lo, span = curve_vertex_range(param[idx], param[nxt[idx]], count)
    owner, vid = expand_ranges(lo, span, first, count)
    depth = np.zeros(len(idx))
    if len(owner):
        sd = side[idx][owner]
        a, b = a_xy[sd], b_xy[sd]
        e = b - a
        dist = np.abs(cross2(e, starts[vid] - a)) / np.linalg.norm(e, axis=1)
        np.maximum.at(depth, owner, dist)
    return depth
