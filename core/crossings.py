"""Crossings: where the curves cross the moved cell sides (paper 2.3, the cut's step 1).

Each moved cell side ``A → B`` is intersected with the curve segments. A curve vertex counts as
lying on the left of a side line when its orientation is ``≥ 0``, so a curve passing exactly
through a side line is counted once, and a curve that only touches a side gives two crossings
at one point (a zero-depth excursion, which the cut drops). ``side_crossings`` is this step;
it can update an earlier one where only some corners moved.

``preview_crossings`` builds, from this step alone, the crossing table the cut would hand on
(``CrossingTable``): the paper variant measures its cut corners there before cutting
(``tilt.paper_bound_preview``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely

from .chords import chord_midpoints_on_curve
from .curves import Curves
from .geometry import cross2
from .keys import KeyTable, cell_keys, grid_key, unpack
from .nodes import next_in_chain
from .quadtree import Grid


@dataclass(frozen=True)
class SideCrossings:
    """Step 1 of the cut for one set of cells and corner positions: the cells' sides (key,
    lattice ends ``side_a``/``side_b``, left and right cells, moved end positions) and where
    each curve segment ``gj`` crosses side ``si``: at ``cx``, parameter ``u`` along the
    segment."""

    grid: Grid
    cells: np.ndarray  # (k, 2): the cells whose sides these are
    moved_keys: np.ndarray  # (m,) sorted: the corners moved
    moved_xy: np.ndarray  # (m, 2)
    side_key: np.ndarray  # (n,) doubled-lattice key of each side's middle
    side_a: np.ndarray  # (n, 2) lattice corner at the side's start
    side_b: np.ndarray  # (n, 2) ... and at its end
    side_left: np.ndarray  # (n, 2) the cell on the side's left
    side_right: np.ndarray  # (n, 2) ... and on its right
    a_xy: np.ndarray  # (n, 2) where side_a is (moved, or on the lattice)
    b_xy: np.ndarray  # (n, 2)
    si: np.ndarray  # (c,) side of each crossing
    gj: np.ndarray  # (c,) segment of each crossing
    u: np.ndarray  # (c,) parameter along the segment
    cx: np.ndarray  # (c, 2) the crossing

    def corner_xy(self, c: np.ndarray) -> np.ndarray:
        """Positions of lattice corners ``c (k, 2)``: moved, or on the lattice."""
        moved = KeyTable.of_sorted(self.moved_keys, self.moved_xy)  # sorted by side_crossings
        return moved.get(cell_keys(c), self.grid.xy(c[:, 0], c[:, 1]))


@dataclass(frozen=True)
class CrossingTable:
    """Per crossing X: its side's lattice ends ``side_a``, ``side_b`` ``(k, 2)`` and their
    positions ``a_xy``, ``b_xy``, the crossing ``x``, the curve's ``tangent`` there, and
    ``toward (k, d, 2)``: directions from X to the midpoints of the chords before and after it
    (NaN where the chain ends). The quads at X have their corner between the side and those
    directions, which is what the tilt (``tilt.tilt_moves``) straightens."""

    side_a: np.ndarray
    side_b: np.ndarray
    a_xy: np.ndarray
    b_xy: np.ndarray
    x: np.ndarray
    tangent: np.ndarray
    toward: np.ndarray

    @classmethod
    def of(cls, sides: SideCrossings, side, param, x, toward, curves: Curves) -> CrossingTable:
        """The table of crossings on ``sides``' sides ``side (k,)`` at curve parameters
        ``param (k,)`` and positions ``x (k, 2)``, with their ``toward`` directions."""
        seg = np.minimum(np.floor(param).astype(np.int64), len(curves.starts) - 1)
        return cls(
            sides.side_a[side],
            sides.side_b[side],
            sides.a_xy[side],
            sides.b_xy[side],
            x,
            curves.ends[seg] - curves.starts[seg],
            toward,
        )

    def __len__(self) -> int:
        return len(self.x)


def side_arrays(cells: np.ndarray):
    """Unique sides of level-0 ``cells (k,2)``: key, endpoint lattice coords, left/right cells.

    Horizontal side h(i,j) runs (i,j)→(i+1,j); its left cell is (i,j), its right (i,j-1).
    Vertical side v(i,j) runs (i,j)→(i,j+1); its left cell is (i-1,j), its right (i,j).
    The side key is the doubled-lattice key of its midpoint.
    """
    i, j = cells[:, 0], cells[:, 1]
    hi = np.concatenate([i, i])
    hj = np.concatenate([j, j + 1])
    vi = np.concatenate([i, i + 1])
    vj = np.concatenate([j, j])
    hkey = np.unique(grid_key(2 * hi + 1, 2 * hj))
    vkey = np.unique(grid_key(2 * vi, 2 * vj + 1))
    hx2, hy2 = unpack(hkey)
    vx2, vy2 = unpack(vkey)
    hi, hj = (hx2 - 1) // 2, hy2 // 2
    vi, vj = vx2 // 2, (vy2 - 1) // 2
    key = np.concatenate([hkey, vkey])
    a = np.concatenate([np.column_stack([hi, hj]), np.column_stack([vi, vj])])
    b = np.concatenate([np.column_stack([hi + 1, hj]), np.column_stack([vi, vj + 1])])
    left = np.concatenate([np.column_stack([hi, hj]), np.column_stack([vi - 1, vj])])
    right = np.concatenate([np.column_stack([hi, hj - 1]), np.column_stack([vi, vj])])
    return key, a, b, left, right


def _orient(a, b, p):
    return cross2(b - a, p - a)


def side_crossings(
    grid: Grid, cells, moved_keys, moved_xy, curves, tree, since=None
) -> SideCrossings:
    """Every crossing of a curve with a side of ``cells (k, 2)``, the corners ``moved_keys``
    at ``moved_xy`` (the others on the lattice of ``grid``).

    With ``since = (pre, changed)``, where ``pre`` was made with the same corners except the
    lattice corners ``changed`` (sorted packed keys), only the sides that are new or end at a
    changed corner are intersected again; the result is the same."""
    order = np.argsort(moved_keys)
    base = SideCrossings(grid, cells, moved_keys[order], moved_xy[order], *([None] * 11))
    side_key, side_a, side_b, side_left, side_right = side_arrays(cells)
    a_xy, b_xy = base.corner_xy(side_a), base.corner_xy(side_b)
    redo = np.arange(len(side_key))
    if since is not None and len(side_key) == 0:
        since = None
    if since is not None:
        pre, changed = since
        changed = KeyTable(changed)
        stale = changed.contains(cell_keys(side_a)) | changed.contains(cell_keys(side_b))
        stale |= ~KeyTable(pre.side_key).contains(side_key)
        redo = np.flatnonzero(stale)
    lines = shapely.linestrings(np.stack([a_xy[redo], b_xy[redo]], axis=1))
    si, gj = tree.query(lines, predicate="intersects")
    si, gj = redo[si.astype(np.int64)], gj.astype(np.int64)
    A, B = a_xy[si], b_xy[si]
    P, Q = curves.starts[gj], curves.ends[gj]
    oP, oQ = _orient(A, B, P), _orient(A, B, Q)
    oA, oB = _orient(P, Q, A), _orient(P, Q, B)
    hit = ((oP >= 0) != (oQ >= 0)) & (np.sign(oA) != np.sign(oB)) & (oA != 0) & (oB != 0)
    si, gj, oP, oQ, P, Q = si[hit], gj[hit], oP[hit], oQ[hit], P[hit], Q[hit]
    u = oP / (oP - oQ)
    if since is not None:
        # The crossings of the sides that did not change, renumbered to the new sides; then
        # every crossing by side, in the order a full query gives (tree order within a side).
        # A side of ``pre`` that is not among the new sides (its cells were dropped) loses
        # its crossings.
        by_key = np.argsort(side_key)  # side keys are sorted per orientation, not overall
        old_side = pre.side_key[pre.si]
        at = np.minimum(np.searchsorted(side_key[by_key], old_side), len(side_key) - 1)
        old_si = by_key[at]
        keep = (side_key[old_si] == old_side) & ~stale[old_si]
        si = np.concatenate([old_si[keep], si])
        gj = np.concatenate([pre.gj[keep], gj])
        u = np.concatenate([pre.u[keep], u])
        P, Q = curves.starts[gj], curves.ends[gj]
        o = np.argsort(si, kind="stable")
        si, gj, u, P, Q = si[o], gj[o], u[o], P[o], Q[o]
    return SideCrossings(
        grid,
        cells,
        base.moved_keys,
        base.moved_xy,
        side_key,
        side_a,
        side_b,
        side_left,
        side_right,
        a_xy,
        b_xy,
        si,
        gj,
        u,
        P + u[:, None] * (Q - P),
    )


def preview_crossings(
    pre: SideCrossings, curves: Curves, kept: np.ndarray, chains=None, region=None, exempt=None
) -> CrossingTable | None:
    """The crossing table ``cut`` would hand on (``Polygons.crossings``) from step 1 alone,
    without building polygons: nodes are the crossings and kept vertices in curve order;
    ``toward`` has four directions per crossing, to the middle of each chord and to the curve
    point nearest it (where the cut puts the midpoint; the middle is bounded too). Crossings
    next to another on the same side (an excursion the cut drops, or refines) are left out.
    None when a curve of another band is crossed (the cut fails there).

    With ``region`` (sorted packed keys of the cells ``pre`` was made of, a part of the
    domain's), only the crossings whose side has both its cells in the region are kept: their
    chords end on sides of those cells, so the table is exact for them. Crossings on a side of
    an ``exempt`` cell (sorted packed keys) are left out too."""
    chain_of, closed = curves.chain, curves.closed
    if chains is not None and not chains[chain_of[pre.gj]].all():
        return None
    fidx = np.flatnonzero(kept)
    n_cross = len(pre.si)
    param = np.concatenate([pre.gj + pre.u, curves.param[fidx]])
    chain = np.concatenate([chain_of[pre.gj], curves.vchain[fidx]])
    xy = np.concatenate([pre.cx, curves.xy[fidx]])
    side = np.concatenate([pre.si, np.full(len(fidx), -1)])
    order = np.lexsort((param, chain))
    param, chain, xy, side = param[order], chain[order], xy[order], side[order]
    cross = np.flatnonzero(order < n_cross)
    n = len(param)
    nxt = next_in_chain(chain, closed)
    has_next = nxt != np.arange(n)
    prev = np.arange(n)
    prev[nxt[has_next]] = np.flatnonzero(has_next)
    ch_a = np.flatnonzero(has_next)
    ch_b = nxt[ch_a]
    on_curve = chord_midpoints_on_curve(param, chain, ch_a, ch_b, xy[ch_a], xy[ch_b], curves)
    # The cut puts each midpoint between the chord's middle and ``on_curve``; the direction
    # from X turns monotonically along that segment, so its two ends bound the quads' corner.
    plain = (xy[ch_a] + xy[ch_b]) / 2
    mid_after = np.full((n, 2, 2), np.nan)
    mid_before = np.full((n, 2, 2), np.nan)
    mid_after[ch_a] = np.stack([plain, on_curve], axis=1)
    mid_before[ch_b] = np.stack([plain, on_curve], axis=1)
    lone = (side[nxt] != side) & (side[prev] != side)
    on = side >= 0
    left = cell_keys(pre.side_left[side[on]])
    right = cell_keys(pre.side_right[side[on]])
    if region is not None:
        region = KeyTable(region)
        lone[on] &= region.contains(left) & region.contains(right)
    if exempt is not None:
        exempt = KeyTable(exempt)
        lone[on] &= ~(exempt.contains(left) | exempt.contains(right))
    cross = cross[lone[cross]]
    x = xy[cross]
    toward = np.concatenate([mid_before[cross], mid_after[cross]], axis=1) - x[:, None]
    return CrossingTable.of(pre, side[cross], param[cross], x, toward, curves)
