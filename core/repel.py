"""Repelling: move grid corners that are too close to the curves away from them (paper 2.2).

With δ = ``delta`` × s (the paper's experimental δ = s/4):

* **grid-aligned** (default): a curve segment with |slope| ≤ 1 is *horizontal*, the others are
  *vertical*. A corner less than δ vertically from a horizontal segment spanning its x moves
  vertically, away from it, until that distance is δ; likewise horizontally from vertical
  segments. A corner exactly on a curve moves to the curve's outer side (its right), so that
  curves lying on grid lines enlarge the meshed cells instead of leaving δ-wide strips inside.
* **geometry-normal**: a corner closer than δ to the curves moves along the normal from its
  closest curve point until it is exactly δ away.

A corner that grid-aligned moves leave still too close to the curve (near a curve vertex where
neither kind of segment spans it) is moved as in geometry-normal repelling. A corner that cannot
be given clearance (pushed both ways, or closer than ``MIN_CORNER_CLEARANCE`` after moving, or
moved across a curve) lies between curve pieces closer than the cell size: it is reported as a
conflict so that the pipeline refines.

Invariant handed on: every grid corner is at least ``MIN_CORNER_CLEARANCE`` × s from every curve,
moved at most δ per axis (grid-aligned) or δ (normal), and on the same side of every curve as
before.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import shapely

from . import tolerances as tol
from .geometry import cell_side_clearance, closest_on_segments, points_near_segments
from .keys import KeyTable, cell_keys, pack, unpack
from .nodes import NO_CELL, locate
from .quadtree import Grid

if TYPE_CHECKING:
    from .curves import Guides


@dataclass(frozen=True)
class Repelled:
    """Moved corners: ``keys (k,)`` packed lattice keys, ``xy (k, 2)`` new positions.

    ``conflicts (c, 2)`` are positions of corners that could not be given clearance.
    """

    keys: np.ndarray
    xy: np.ndarray
    conflicts: np.ndarray

    def pinned(self, keys: np.ndarray, xy: np.ndarray) -> Repelled:
        """These moves with the corners ``keys`` placed at ``xy`` whatever else moved them."""
        if len(keys) == 0:
            return self
        other = ~np.isin(self.keys, keys)
        return Repelled(
            keys=np.concatenate([self.keys[other], keys]),
            xy=np.concatenate([self.xy[other], xy]),
            conflicts=self.conflicts,
        )


class CornerPositions:
    """Where lattice corners are: where ``moved`` put them, or on the lattice of ``grid``."""

    def __init__(self, grid: Grid, moved: Repelled):
        self.grid = grid
        self.table = KeyTable(moved.keys, moved.xy)

    def of_keys(self, keys: np.ndarray) -> np.ndarray:
        """``(k, 2)``: the positions of the corners with packed ``keys (k,)``."""
        return self.table.get(keys, self.grid.xy(*unpack(keys)))

    def __call__(self, corners: np.ndarray) -> np.ndarray:
        """``(k, 2)``: the positions of the lattice ``corners (k, 2)``."""
        return self.table.get(cell_keys(corners), self.grid.xy(corners[:, 0], corners[:, 1]))


def changed_corners(before: Repelled, after: Repelled, grid: Grid) -> np.ndarray:
    """Sorted keys of the corners whose position differs between two ``Repelled``."""
    keys = np.union1d(before.keys, after.keys)
    old = CornerPositions(grid, before).of_keys(keys)
    new = CornerPositions(grid, after).of_keys(keys)
    return keys[np.any(old != new, axis=1)]


def repel(
    keys: np.ndarray,
    xy: np.ndarray,
    starts: np.ndarray,
    ends: np.ndarray,
    tree: shapely.STRtree,
    size: float,
    strategy: str = "grid",
    delta: float = tol.DELTA,
    guides: Guides | None = None,
    kept: np.ndarray | None = None,
    tips: np.ndarray | None = None,
    on_curve: float = 0.0,
) -> Repelled:
    """Repel the candidate corners ``xy (k, 2)`` (lattice ``keys (k,)``) from the segments.

    ``guides`` are extra axis-aligned segments ``(starts, ends, reach)`` through the kept
    vertices: corners closer than ``reach`` to one move grid-aligned to that distance (whatever
    the strategy), so that the cell sides around a kept vertex keep δ from it, and those
    around an isolated point or a hanging curve's tip keep ``STAR_CLEARANCE`` × s. A guide's right side is the side a corner exactly on it
    takes. ``kept (f, 2)`` are the kept vertices: a corner within ``KEPT_ZONE`` of one
    may keep the smaller clearance ``MIN_CORNER_CLEARANCE_AT_KEPT`` (inside an acute corner no
    bounded move reaches the full clearance). ``tips (t, 2)`` are the free ends of hanging
    curves: a corner within its guides' reach (per axis) of one moves by them alone, behind the
    tip, where the curve's own repelling would push it across the guide (a corner on the
    curve's last segment goes to the curve's right, a guide sends it away from the curve).
    ``on_curve``: a corner this close to a curve (at least ``ON_CURVE`` × s) started on it, and
    may leave it to either side (and ``KEPT_ZONE`` reaches that much further). Returns only the
    corners that moved.
    """
    d = delta * size
    pi, sj = points_near_segments(tree, xy, d * (1.0 + 1e-9))
    move = np.zeros_like(xy)
    conflict = np.zeros(len(xy), dtype=bool)
    if len(pi):
        if strategy == "grid":
            move, conflict = _grid_aligned(xy, pi, starts[sj], ends[sj], d, tol.ON_CURVE * size)
        elif strategy == "normal":
            move = _normal(xy, pi, starts[sj], ends[sj], d)
        else:
            raise ValueError(f"unknown repelling strategy {strategy!r}")
    near = np.zeros(0, np.int64)  # corners behind a hanging curve's tip
    if guides is not None and len(guides[0]):
        g_start, g_end, g_reach = guides
        gtree = shapely.STRtree(shapely.linestrings(np.stack([g_start, g_end], axis=1)))
        gi, gj = points_near_segments(gtree, xy, float(g_reach.max()) * (1.0 + 1e-9))
        if len(gi):
            gmove, gconf = _grid_aligned(
                xy, gi, g_start[gj], g_end[gj], g_reach[gj], tol.ON_CURVE * size
            )
            both = (gmove != 0) & (move != 0)
            opposite = np.any(both & (np.sign(gmove) != np.sign(move)), axis=1)
            conflict |= gconf | opposite
            move = np.where(np.abs(gmove) > np.abs(move), gmove, move)
            if tips is not None and len(tips):
                reach = tol.STAR_CLEARANCE * size * (1.0 + 1e-9)
                ti, tj = shapely.STRtree(shapely.points(tips)).query(
                    shapely.points(xy), predicate="dwithin", distance=reach * 1.5
                )
                near = ti[np.abs(xy[ti] - tips[tj]).max(axis=1) <= reach]
                move[near] = gmove[near]
                conflict[near] = gconf[near]
    new = xy + move

    # Verify; where a corner is pushed both ways or still too close (in a narrow gap, inside an
    # acute corner of the curve), take the best of a few bounded moves instead.
    clearance = tol.MIN_CORNER_CLEARANCE * size
    started_on = _on_curve(tree, xy, max(tol.ON_CURVE * size, on_curve))
    # A corner moved round a hanging curve's tip may pass over the curve's end: that changes no
    # side of any region (the same region is on both sides of the curve).
    behind_tip = np.zeros(len(xy), bool)
    behind_tip[near] = True
    # Corners moved by a guide only are checked as well: a guide's move can bring a corner
    # close to a curve it was clear of (the end of a guide beside a hanging curve's tip).
    guided = np.flatnonzero(np.any(new != xy, axis=1))
    check = np.unique(np.concatenate([pi, guided]).astype(np.int64))
    ok = np.ones(len(xy), bool)
    if len(check):
        ok[check] = (
            ~conflict[check]
            & (curve_clearance(tree, new[check]) >= clearance)
            & (~_crosses(tree, xy[check], new[check], started_on[check]) | behind_tip[check])
        )
    bad = np.zeros(len(xy), bool)
    fix = np.flatnonzero(~ok)
    if len(fix):
        best, best_clear = _best_effort(tree, xy[fix], move[fix], started_on[fix], d)
        new[fix] = best
        required = np.full(len(fix), clearance)
        if kept is not None and len(kept):
            # Near a kept vertex before or after its move: the best move out of an acute
            # corner goes away from its apex, and may leave the zone it started in (a corner
            # one cell from a 10° tip, on its axis, went on refining at every size); the zone
            # reaches ``on_curve`` further, the rounding of a tip on a lattice corner.
            ftree = shapely.STRtree(shapely.points(kept))
            _, fd = ftree.query_nearest(
                shapely.points(np.concatenate([xy[fix], best])),
                return_distance=True,
                all_matches=False,
            )
            near_kept = (
                np.minimum(fd[: len(fix)], fd[len(fix) :]) <= tol.KEPT_ZONE * size + on_curve
            )
            required[near_kept] = tol.MIN_CORNER_CLEARANCE_AT_KEPT * size
        bad[fix] = best_clear < required
    changed = np.any(new != xy, axis=1)
    return Repelled(keys=keys[changed], xy=new[changed], conflicts=xy[bad])


def curve_clearance(tree, xy):
    """Distance from each point to the nearest segment in ``tree``."""
    _, dist = tree.query_nearest(shapely.points(xy), return_distance=True, all_matches=False)
    return dist


def _crosses(tree, a, b, exempt):
    """Whether the move a → b meets a curve (corners that started on a curve are exempt)."""
    out = np.zeros(len(a), bool)
    idx = np.flatnonzero(~exempt & np.any(a != b, axis=1))
    if len(idx):
        hit, _ = tree.query(
            shapely.linestrings(np.stack([a[idx], b[idx]], axis=1)), predicate="intersects"
        )
        out[idx[np.unique(hit)]] = True
    return out


def _best_effort(tree, xy, move, started_on, d):
    """The bounded move (≤ d) that leaves each point farthest from the curves.

    Candidates: the computed move, and moves of d and d/2 along the eight grid directions.
    Moves that cross a curve are discarded. Returns ``(positions, clearances)``.
    """
    r = 1.0 / np.sqrt(2.0)
    dirs = np.array([(1, 0), (-1, 0), (0, 1), (0, -1), (r, r), (-r, r), (r, -r), (-r, -r)])
    cand = [move] + [np.broadcast_to(f * d * u, move.shape) for f in (1.0, 0.5) for u in dirs]
    best = xy.copy()
    best_clear = np.full(len(xy), -1.0)
    for m in cand:
        p = xy + m
        c = curve_clearance(tree, p)
        c[_crosses(tree, xy, p, started_on)] = -1.0
        better = c > best_clear + 1e-12
        best[better] = p[better]
        best_clear[better] = c[better]
    return best, best_clear


def _on_curve(tree, xy, eps):
    i, _ = points_near_segments(tree, xy, eps)
    out = np.zeros(len(xy), bool)
    out[i] = True
    return out


def _grid_aligned(xy, pi, a, b, d, on_curve):
    """Per-axis moves from horizontal and vertical segments; conflicts where pushes oppose.

    ``d`` is the distance to keep, one for all or one per ``(pi, a, b)`` pair.
    """
    p = xy[pi]
    d = np.broadcast_to(np.asarray(d, dtype=np.float64), pi.shape)
    seg = b - a
    horizontal = np.abs(seg[:, 1]) <= np.abs(seg[:, 0])
    # Outward side of a segment (the right of its direction, outside the meshed area):
    right = np.column_stack([seg[:, 1], -seg[:, 0]])
    n = len(xy)
    up = np.zeros(n)
    down = np.zeros(n)
    left = np.zeros(n)
    rightw = np.zeros(n)
    for axis, mask in ((1, horizontal), (0, ~horizontal)):
        other = 1 - axis
        m = mask
        lo = np.minimum(a[m, other], b[m, other])
        hi = np.maximum(a[m, other], b[m, other])
        pm = p[m]
        spans = (pm[:, other] >= lo) & (pm[:, other] <= hi) & (hi > lo)
        t = (pm[:, other] - a[m, other]) / np.where(hi > lo, b[m, other] - a[m, other], 1.0)
        at = a[m, axis] + t * (b[m, axis] - a[m, axis])
        gap = pm[:, axis] - at
        sign = np.sign(gap)
        sign = np.where(np.abs(gap) <= on_curve, np.sign(right[m, axis]), sign)
        gap = np.where(np.abs(gap) <= on_curve, 0.0, gap)
        dm = d[m]
        need = np.where(spans & (np.abs(gap) < dm), dm - np.abs(gap), 0.0)
        idx = pi[m]
        pos = np.where(sign > 0, need, 0.0)
        neg = np.where(sign < 0, need, 0.0)
        if axis == 1:
            np.maximum.at(up, idx, pos)
            np.maximum.at(down, idx, neg)
        else:
            np.maximum.at(rightw, idx, pos)
            np.maximum.at(left, idx, neg)
    conflict = ((up > 0) & (down > 0)) | ((rightw > 0) & (left > 0))
    move = np.column_stack([rightw - left, up - down])
    move[conflict] = 0.0
    return move, conflict


def _normal(xy, pi, a, b, d):
    """Move each point from its closest segment point to distance ``d`` along the normal."""
    n = len(xy)
    q, dist, _ = closest_on_segments(xy[pi], a, b)
    order = np.lexsort((dist, pi))
    first = np.ones(len(order), dtype=bool)
    first[1:] = pi[order][1:] != pi[order][:-1]
    best = order[first]
    idx = pi[best]
    qb, db = q[best], dist[best]
    seg = (b - a)[best]
    out_normal = np.column_stack([seg[:, 1], -seg[:, 0]])
    out_normal /= np.linalg.norm(out_normal, axis=1, keepdims=True)
    direction = np.where(
        db[:, None] > 0, (xy[idx] - qb) / np.where(db > 0, db, 1.0)[:, None], out_normal
    )
    move = np.zeros((n, 2))
    need = db < d
    move[idx[need]] = qb[need] + d * direction[need] - xy[idx[need]]
    return move


def clear_kept(
    moved: Repelled,
    grid,
    kept_xy: np.ndarray,
    tree: shapely.STRtree,
    delta: float = tol.DELTA,
    priority: np.ndarray | None = None,
    pinned: tuple[np.ndarray, np.ndarray] | None = None,
) -> tuple[Repelled, np.ndarray]:
    """Push the sides of the cell holding each kept vertex to at least δ/2 from it.

    A side closer than that to a kept vertex would make sliver polygons around it. Both ends of
    the side move along the side's normal, away from the vertex (keeping the side straight);
    an end may travel at most ``1.5 δ`` from its lattice point in all and must keep
    ``MIN_CORNER_CLEARANCE_AT_KEPT`` from the curves. Where the sides cannot be pushed, the
    vertex is so close to a side that the chord through the nearby crossing passes close to it:
    it is *demoted* to a smooth vertex (the cut then checks that chord's deviation).

    Corners closer than a cell are one corner at that size (docs/design.md section 5c): of the
    vertices in one cell only the one of highest ``priority (f,)`` stays (the paper: at most
    one sharp corner per cell); and a vertex whose cell a neighbour's push, or a ``pinned``
    corner ``(keys, xy)`` (placed after the pushes), brings back within ``MIN_KEPT_CLEARANCE``
    of it is demoted too, and the pushes are redone without it, until none is lost.
    Vertices of infinite priority (junctions, input points) are demoted only where their sides
    cannot be pushed: two in one cell, or one whose clearance is lost, are crowded corners in
    the cut, and the cells refine.

    Returns the moved corners (pins not applied) and a ``(f,) bool`` mask of the demoted
    vertices.
    """
    demoted = np.zeros(len(kept_xy), bool)
    if len(kept_xy) == 0:
        return moved, demoted
    corner_xy = CornerPositions(grid, moved)
    cell = locate(grid, kept_xy, corner_xy)
    found = cell[:, 0] != NO_CELL
    cell[~found] = 0
    movable = np.ones(len(kept_xy), bool) if priority is None else np.isfinite(priority)
    if priority is not None:
        demoted |= found & movable & _outranked_in_cell(cell, kept_xy, priority)
    while True:  # each round demotes at least one more vertex, so it ends
        cleared, pushed_demoted = _push_sides(
            moved, corner_xy, grid, kept_xy, tree, delta, cell, found, demoted
        )
        final = cleared if pinned is None else cleared.pinned(*pinned)
        lost = (
            found
            & movable
            & ~pushed_demoted
            & (
                cell_side_clearance(kept_xy, cell, CornerPositions(grid, final))
                < tol.MIN_KEPT_CLEARANCE * grid.size
            )
        )
        if not lost.any():
            return cleared, pushed_demoted
        demoted = pushed_demoted | lost


def _outranked_in_cell(cell: np.ndarray, xy: np.ndarray, priority: np.ndarray) -> np.ndarray:
    """``(f,) bool``: the vertices that share their cell with one of higher ``priority``
    (ties: the earlier one stays) at another place: the copies of a junction, one per chain
    end, are one vertex."""
    key = pack(cell[:, 0], cell[:, 1])
    order = np.lexsort((np.arange(len(key)), -priority, key))
    first = np.r_[True, key[order][1:] != key[order][:-1]]
    winner = np.empty(len(key), np.int64)
    winner[order] = order[first][np.cumsum(first) - 1]
    return np.any(xy != xy[winner], axis=1)


def _push_sides(moved, corner_xy, grid, kept_xy, tree, delta, cell, found, demoted):
    """One pass of ``clear_kept``'s pushes from the corners ``moved`` (placed by
    ``corner_xy``) for the vertices not ``demoted``, in their ``cell``s; returns the moved
    corners and the demoted mask (those given, and those whose sides cannot be pushed).
    Vectorised over the vertices, side by side (a corner moved for one side is where the next
    side starts); where two vertices move one corner, the later vertex's move is kept."""
    s = grid.size
    want = 0.5 * delta * s
    f = len(kept_xy)
    demoted = demoted.copy()
    offsets = np.array([[0, 0], [1, 0], [1, 1], [0, 1]])
    lattice = cell[:, None, :] + offsets[None, :, :]  # (f, 4, 2)
    quad = np.stack([corner_xy(lattice[:, k]) for k in range(4)], axis=1)
    lattice_xy = grid.xy(lattice[..., 0].ravel(), lattice[..., 1].ravel()).reshape(f, 4, 2)
    pushed = np.zeros((f, 4), bool)
    for k in range(4):
        a, b = quad[:, k], quad[:, (k + 1) % 4]
        e = b - a
        n = np.column_stack([e[:, 1], -e[:, 0]]) / np.hypot(e[:, 0], e[:, 1])[:, None]
        dist = -np.einsum("ij,ij->i", kept_xy - a, n)  # inward distance (outward normal n)
        need = found & ~demoted & (dist < want)
        shift = (want - dist)[:, None] * n
        for end in (k, (k + 1) % 4):
            idx = np.flatnonzero(need)
            if len(idx) == 0:
                break
            new = quad[idx, end] + shift[idx]
            bad = (np.abs(new - lattice_xy[idx, end]).max(axis=1) > 1.5 * delta * s) | (
                curve_clearance(tree, new) < tol.MIN_CORNER_CLEARANCE_AT_KEPT * s
            )
            demoted[idx[bad]] = True
            need[idx[bad]] = False
            good = idx[~bad]
            quad[good, end] = new[~bad]
            pushed[good, end] = True
    commit = pushed & ~demoted[:, None]
    fi, ci = np.nonzero(commit)
    new_keys = pack(lattice[fi, ci, 0], lattice[fi, ci, 1])
    new_xy = quad[fi, ci]
    # The later vertex's move of a shared corner wins (the last occurrence of each key).
    last = len(new_keys) - 1 - np.unique(new_keys[::-1], return_index=True)[1]
    new_keys, new_xy = new_keys[last], new_xy[last]
    keep = ~np.isin(moved.keys, new_keys)
    moved_out = Repelled(
        keys=np.concatenate([moved.keys[keep], new_keys]),
        xy=np.concatenate([moved.xy[keep], new_xy]),
        conflicts=np.concatenate([moved.conflicts, kept_xy[~found]]).reshape(-1, 2),
    )
    return moved_out, demoted
