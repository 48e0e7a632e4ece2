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

import numpy as np
import shapely

from . import tolerances as tol
from .geometry import closest_on_segments, points_near_segments
from .keys import NONGRID, pack, unpack
from .subdivide import node_lookup


@dataclass(frozen=True)
class Repelled:
    """Moved corners: ``keys (k,)`` packed lattice keys, ``xy (k, 2)`` new positions.

    ``conflicts (c, 2)`` are positions of corners that could not be given clearance.
    """

    keys: np.ndarray
    xy: np.ndarray
    conflicts: np.ndarray


def repel(
    keys: np.ndarray,
    xy: np.ndarray,
    starts: np.ndarray,
    ends: np.ndarray,
    tree: shapely.STRtree,
    size: float,
    strategy: str = "grid",
    delta: float = tol.DELTA,
    guides: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
    features: np.ndarray | None = None,
    tips: np.ndarray | None = None,
) -> Repelled:
    """Repel the candidate corners ``xy (k, 2)`` (lattice ``keys (k,)``) from the segments.

    ``guides`` are extra axis-aligned segments ``(starts, ends, reach)`` through the sharp
    vertices: corners closer than ``reach`` to one move grid-aligned to that distance (whatever
    the strategy), so that the cell sides around a sharp vertex keep δ from it, and those
    around an isolated point or a hanging curve's tip keep ``STAR_CLEARANCE`` × s. A guide's right side is the side a corner exactly on it
    takes. ``features (f, 2)`` are the sharp vertices: a corner within ``FEATURE_ZONE`` of one
    may keep the smaller clearance ``MIN_CORNER_CLEARANCE_AT_FEATURE`` (inside an acute corner no
    bounded move reaches the full clearance). ``tips (t, 2)`` are the free ends of hanging
    curves: a corner within its guides' reach (per axis) of one moves by them alone, behind the
    tip, where the curve's own repelling would push it across the guide (a corner on the
    curve's last segment goes to the curve's right, a guide sends it away from the curve).
    Returns only the corners that moved.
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
    started_on = _on_curve(tree, xy, tol.ON_CURVE * size)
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
        if features is not None and len(features):
            ftree = shapely.STRtree(shapely.points(features))
            _, fd = ftree.query_nearest(
                shapely.points(best), return_distance=True, all_matches=False
            )
            near_feature = fd <= tol.FEATURE_ZONE * size
            required[near_feature] = tol.MIN_CORNER_CLEARANCE_AT_FEATURE * size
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


def corner_positions(grid, moved: Repelled):
    """``at(corners (k, 2)) -> (k, 2)``: lattice corners where ``moved`` put them (the others
    at their lattice position)."""

    order = np.argsort(moved.keys)
    keys, xy = moved.keys[order], moved.xy[order]

    def at(c):
        out = grid.xy(c[:, 0], c[:, 1])
        if len(keys):
            k = pack(c[:, 0], c[:, 1])
            pos = np.minimum(np.searchsorted(keys, k), len(keys) - 1)
            hit = keys[pos] == k
            out[hit] = xy[pos[hit]]
        return out

    return at


def clear_features(
    moved: Repelled,
    grid,
    features: np.ndarray,
    tree: shapely.STRtree,
    delta: float = tol.DELTA,
) -> tuple[Repelled, np.ndarray]:
    """Push the sides of the cell holding each sharp vertex to at least δ/2 from it.

    A side closer than that to a sharp vertex would make sliver polygons around it. Both ends of
    the side move along the side's normal, away from the vertex (keeping the side straight);
    an end may travel at most ``1.5 δ`` from its lattice point in all and must keep
    ``MIN_CORNER_CLEARANCE_AT_FEATURE`` from the curves. Where the sides cannot be pushed, the
    vertex is so close to a side that the chord through the nearby crossing passes close to it:
    it is *demoted* to a smooth vertex (the cut then checks that chord's deviation).

    Vectorised over the vertices, side by side (a corner moved for one side is where the next
    side starts). Each vertex is cleared against the repelled grid; where two vertices move one
    corner, the later vertex's move is kept.

    Returns the moved corners and a ``(f,) bool`` mask of demoted features.
    """

    s = grid.size
    want = 0.5 * delta * s
    f = len(features)
    demoted = np.zeros(f, bool)
    if f == 0:
        return moved, demoted
    corner_xy = corner_positions(grid, moved)

    offsets = np.array([[0, 0], [1, 0], [1, 1], [0, 1]])
    base = grid.cell_of(features)
    cell = np.zeros((f, 2), np.int64)
    found = np.zeros(f, bool)
    for di in (0, -1, 1):
        for dj in (0, -1, 1):
            c = base + [di, dj]
            quad = np.stack([corner_xy(c + o) for o in offsets], axis=1)
            e = np.roll(quad, -1, axis=1) - quad
            inside = np.all(
                e[..., 0] * (features[:, None, 1] - quad[..., 1])
                - e[..., 1] * (features[:, None, 0] - quad[..., 0])
                >= 0,
                axis=1,
            )
            hit = inside & ~found
            cell[hit] = c[hit]
            found |= hit
    lattice = cell[:, None, :] + offsets[None, :, :]  # (f, 4, 2)
    quad = np.stack([corner_xy(lattice[:, k]) for k in range(4)], axis=1)
    lattice_xy = grid.xy(lattice[..., 0].ravel(), lattice[..., 1].ravel()).reshape(f, 4, 2)
    pushed = np.zeros((f, 4), bool)
    for k in range(4):
        a, b = quad[:, k], quad[:, (k + 1) % 4]
        e = b - a
        n = np.column_stack([e[:, 1], -e[:, 0]]) / np.hypot(e[:, 0], e[:, 1])[:, None]
        dist = -np.einsum("ij,ij->i", features - a, n)  # inward distance (outward normal n)
        need = found & ~demoted & (dist < want)
        shift = (want - dist)[:, None] * n
        for end in (k, (k + 1) % 4):
            idx = np.flatnonzero(need)
            if len(idx) == 0:
                break
            new = quad[idx, end] + shift[idx]
            bad = (np.abs(new - lattice_xy[idx, end]).max(axis=1) > 1.5 * delta * s) | (
                curve_clearance(tree, new) < tol.MIN_CORNER_CLEARANCE_AT_FEATURE * s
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
        conflicts=np.concatenate([moved.conflicts, features[~found]]).reshape(-1, 2),
    )
    return moved_out, demoted


def crossing_angles(crossings: dict) -> np.ndarray:
    """``(k,)`` degrees in [0°, 90°]: at each crossing, the smallest angle between its side
    and the edges from it to its chords' midpoints, which is the smallest corner of the quads
    there (the largest is 180° less it)."""
    return _shallowest(crossings, with_tangent=False)[0]


def _shallowest(crossings: dict, with_tangent: bool):
    """Per crossing, the angle to its side of the direction that meets the side most
    shallowly, and that direction: the edges from X to either chord's midpoint (the quads'
    corners at X lie between the side and those edges; on a curved piece they differ from the
    tangent by up to half its turn) and, ``with_tangent``, the curve's tangent."""
    e = crossings["B"] - crossings["A"]
    dirs = crossings["toward"]
    if with_tangent:
        dirs = np.concatenate([crossings["tangent"][:, None], dirs], axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        cos_all = np.abs(np.einsum("ij,ikj->ik", e, dirs)) / (
            np.linalg.norm(e, axis=1)[:, None] * np.linalg.norm(dirs, axis=2)
        )
    cos_all = np.where(np.isfinite(cos_all), cos_all, 0.0)  # NaN: the chain ends there
    pick = cos_all.argmax(axis=1)
    rows = np.arange(len(e))
    phi = np.degrees(np.arccos(np.clip(cos_all[rows, pick], 0.0, 1.0)))
    return phi, dirs[rows, pick]


def tilt_moves(
    crossings: dict,
    grid,
    moved: Repelled,
    target_deg: float,
    max_move: float,
    trigger_deg: float | None = None,
    tree=None,
    flip: bool = False,
):
    """Corner moves that make every shallow crossing of a side meet the curve at ``target``.

    ALGORITHM_NOTES.md E: a curve crossing a side at an angle φ below ``trigger`` (default: the
    target) is *misaligned*; both end corners of that side move further from the curve along
    their grid line (vertically for a horizontal side) by the same amount Δ, so that the
    crossing angle reaches the target. φ is measured against the curve's tangent and against
    the edges from the crossing to its chords' midpoints (``crossings["toward"]``), whichever is
    shallowest. With the slope ψ relative to the side's axis and the corners' gaps g_A, g_B
    measured along that axis, a 45° target is met once g_A + g_B = s (1 + ψ²) / (1 + ψ). A
    corner asked to move both ways keeps its place; no corner moves more than ``max_move`` × s
    from its lattice point. With ``flip``, a side the equal moves cannot straighten has its near
    end moved across the curve instead. ``tree`` (the curves' segments) lets ``_with_moves``
    drop moves that lose clearance. Vectorised over the crossings; returns ``moved`` itself when
    nothing changes, else the updated :class:`Repelled`.
    """

    A, B, X = crossings["A"], crossings["B"], crossings["X"]
    la, lb = crossings["a"], crossings["b"]
    if len(A) == 0:
        return moved
    horizontal = la[:, 1] == lb[:, 1]
    axis = np.where(horizontal, 1, 0)  # the coordinate the corners move in
    other = 1 - axis
    phi, T = _shallowest(crossings, with_tangent=True)
    # Crossings below the trigger are tilted to the (slightly larger) target, so that a
    # repeated tilt stops once every crossing is within the bound.
    trigger = target_deg if trigger_deg is None else trigger_deg
    bad = np.flatnonzero(phi < trigger - 1e-9)
    if len(bad) == 0:
        return moved
    idx = np.arange(len(A))[bad]
    ax, ot = axis[idx], other[idx]
    t_ax = T[idx, ax]
    t_ot = T[idx, ot]
    slope = t_ax / np.where(t_ot != 0, t_ot, 1e-300)  # curve slope relative to the side's axis
    xa, xo = X[idx, ax], X[idx, ot]
    ga = A[idx, ax] - (xa + slope * (A[idx, ot] - xo))
    gb = B[idx, ax] - (xa + slope * (B[idx, ot] - xo))
    span = np.abs(B[idx, ot] - A[idx, ot])
    k = np.tan(np.radians(target_deg))
    # The angle between the curve (slope ψ) and the side (slope ψ − G/span, G = g_A + g_B)
    # reaches the target when (G/span) / (1 + ψ (ψ − G/span)) = k = tan(target), that is
    # G = span k (1 + ψ²) / (1 + k ψ); |ψ| is used, the conservative side.
    psi = np.abs(slope)
    need = span * k * (1 + psi**2) / (1 + k * psi)
    delta = np.maximum(0.0, (need - (np.abs(ga) + np.abs(gb))) / 2.0)
    req_a = np.sign(ga) * delta
    req_b = np.sign(gb) * delta
    # With ``flip``, where the equal moves would pass the cap (a curve nearly parallel to the
    # side, close to its extremum), the end nearer the curve goes across it instead, to δ on
    # the other end's side: the side then misses the curve, which crosses the neighbouring
    # sides steeply. (Only once the equal moves have settled: a flip changes the sides around
    # the corner, and flipping early cascades along a curve that follows a grid line.)
    s = grid.size
    off_a = A[idx, ax] - grid.xy(la[idx, 0], la[idx, 1])[np.arange(len(idx)), ax]
    off_b = B[idx, ax] - grid.xy(lb[idx, 0], lb[idx, 1])[np.arange(len(idx)), ax]
    room_a = max_move * s - off_a * np.sign(ga)
    room_b = max_move * s - off_b * np.sign(gb)
    stuck = delta > np.minimum(room_a, room_b) + 1e-12
    if flip and stuck.any():
        clear = tol.DELTA * s
        flip_a = np.abs(ga) <= np.abs(gb)
        to_a = np.sign(gb) * clear - ga  # A across, next to B's side
        to_b = np.sign(ga) * clear - gb
        ok_a = np.abs(off_a + to_a) <= max_move * s
        ok_b = np.abs(off_b + to_b) <= max_move * s
        fa = stuck & flip_a & ok_a
        fb = stuck & ~flip_a & ok_b
        req_a = np.where(fa, to_a, np.where(fb, 0.0, req_a))
        req_b = np.where(fb, to_b, np.where(fa, 0.0, req_b))
    keys = np.concatenate([pack(la[idx, 0], la[idx, 1]), pack(lb[idx, 0], lb[idx, 1])])
    axes = np.concatenate([ax, ax])
    req = np.concatenate([req_a, req_b])
    # One request per (corner, axis): the largest push each way; pushed both ways, it stays.
    group, gid = np.unique(keys * 2 + axes, return_inverse=True)
    gid = gid.ravel()
    pos_push = np.zeros(len(group))
    neg_push = np.zeros(len(group))
    np.maximum.at(pos_push, gid, np.maximum(req, 0.0))
    np.minimum.at(neg_push, gid, np.minimum(req, 0.0))
    push = np.where((pos_push > 0) & (neg_push < 0), 0.0, pos_push + neg_push)
    gkey, gaxis = group // 2, group % 2
    ux = np.unique(gkey)
    base = grid.xy(*unpack(ux))
    cur = _positions(moved, grid, ux)  # moved, or on the lattice
    row = np.searchsorted(ux, gkey)
    new = cur.copy()
    np.add.at(new, (row, gaxis), push)
    new = base + np.clip(new - base, -max_move * s, max_move * s)
    if not np.any(np.abs(new - cur) > 1e-9 * s):
        return moved  # every remaining request is capped or contested: nothing changes
    return _with_moves(moved, ux, new, grid, tree)


def _with_moves(
    moved: Repelled, keys: np.ndarray, xy: np.ndarray, grid=None, tree=None
) -> Repelled:
    """``moved`` with the corners ``keys`` at ``xy`` (new ones added, known ones replaced).

    With ``grid``, a move that would turn a corner of a cell around it outside
    [``TILT_CELL_MIN``, 180° − ``TILT_CELL_MIN``] (when it was not already) is halved, up to
    three times, then dropped: such a corner is a polygon corner, and its quad's angle. With
    the curves' segment ``tree`` too, a move that leaves a corner closer to a curve than
    ``MIN_CORNER_CLEARANCE`` (and closer than it was) is dropped.
    """
    if grid is not None and len(keys):
        xy = _cells_kept_in_bound(moved, keys, xy, grid)
        if tree is not None:
            before = _positions(moved, grid, keys)
            floor = np.minimum(curve_clearance(tree, before), tol.MIN_CORNER_CLEARANCE * grid.size)
            xy = np.where((curve_clearance(tree, xy) < floor * (1 - 1e-9))[:, None], before, xy)
    keys_all = np.concatenate([moved.keys, keys])
    xy_all = np.concatenate([moved.xy, xy])
    last = np.unique(keys_all[::-1], return_index=True)[1]
    keep = len(keys_all) - 1 - last  # the later position wins
    return Repelled(keys=keys_all[keep], xy=xy_all[keep], conflicts=moved.conflicts)


def _positions(moved: Repelled, grid, keys: np.ndarray) -> np.ndarray:
    """Where the lattice corners ``keys`` are: moved, or on the lattice."""

    xy = grid.xy(*unpack(keys))
    if len(moved.keys):
        order = np.argsort(moved.keys)
        mk = moved.keys[order]
        pos = np.minimum(np.searchsorted(mk, keys), len(mk) - 1)
        hit = mk[pos] == keys
        xy[hit] = moved.xy[order][pos[hit]]
    return xy


def _cell_worst(moved: Repelled, grid, cells, keys, xy) -> np.ndarray:
    """Per cell ``(k, 2)``: its worst corner ``min(θ, 180° − θ)`` with the corners ``keys``
    placed at ``xy`` and the others where ``moved`` has them."""

    ring = [(0, 0), (1, 0), (1, 1), (0, 1)]
    ck = np.stack([pack(cells[:, 0] + dx, cells[:, 1] + dy) for dx, dy in ring], axis=1)
    pos = _positions(moved, grid, ck.ravel()).reshape(-1, 4, 2)
    if len(keys):
        order = np.argsort(keys)
        ks = keys[order]
        at = np.minimum(np.searchsorted(ks, ck), len(ks) - 1)
        hit = ks[at] == ck
        pos[hit] = xy[order][at[hit]]
    e = np.roll(pos, -1, axis=1) - pos
    f = np.roll(pos, 1, axis=1) - pos
    cosang = np.einsum("ijk,ijk->ij", e, f) / np.maximum(
        np.linalg.norm(e, axis=2) * np.linalg.norm(f, axis=2), 1e-300
    )
    ang = np.degrees(np.arccos(np.clip(cosang, -1.0, 1.0)))
    convex = (e[..., 0] * f[..., 1] - e[..., 1] * f[..., 0]) > 0
    return np.where(convex.all(axis=1), np.minimum(ang, 180.0 - ang).min(axis=1), 0.0)


def _cells_kept_in_bound(moved: Repelled, keys, xy, grid, halvings=3):
    """``xy`` for the corners ``keys``, with the moves that spoil a cell around them (a corner
    leaving [TILT_CELL_MIN, 180° − TILT_CELL_MIN] that was inside, or getting worse) halved
    ``halvings`` times and then undone."""

    kx, ky = unpack(keys)
    before = _positions(moved, grid, keys)
    cells = np.unique(
        np.concatenate([np.column_stack([kx - dx, ky - dy]) for dx in (0, 1) for dy in (0, 1)]),
        axis=0,
    )
    worst_before = _cell_worst(moved, grid, cells, keys[:0], xy[:0])
    xy = xy.copy()
    for attempt in range(halvings + 1):
        worst = _cell_worst(moved, grid, cells, keys, xy)
        spoilt = worst < np.minimum(worst_before, tol.TILT_CELL_MIN) - 1e-9
        if not spoilt.any():
            break
        bad = pack(cells[spoilt, 0], cells[spoilt, 1])
        in_bad = np.zeros(len(keys), bool)
        for dx in (0, 1):
            for dy in (0, 1):
                in_bad |= np.isin(pack(kx - dx, ky - dy), bad)
        xy[in_bad] = before[in_bad] if attempt == halvings else (xy[in_bad] + before[in_bad]) / 2
    return xy


def deepen_moves(
    poly, worst, grid, moved: Repelled, target_deg, step, max_move, tree=None
) -> Repelled:
    """Corner moves that deepen cut polygons too flat for midpoint subdivision.

    A polygon whose quads stay below ``target`` even with the best centre (``worst``, from
    ``subdivide.polygon_worst_angles``) and whose crossings are already tilted is too flat: a
    straight curve along a cell's diagonal leaves a pentagon about s/√2 deep whose centre
    angles reach only ~39°. Each of its corners whose two edges are whole (uncrossed) sides
    moves ``step`` × s away from the polygon's chord midpoints (the depth grows, the crossings
    stay); no corner goes beyond ``max_move`` × s from its lattice point in either axis. The
    next cut re-measures (``pipeline``: tilt rounds). Returns the updated :class:`Repelled`.
    """

    bad_face = np.zeros(poly.n_faces, bool)
    bad_face[poly.face_cut & (worst < target_deg - 1e-9)] = True
    h = np.flatnonzero(bad_face[poly.face])
    if len(h) == 0:
        return moved
    at = node_lookup(poly)
    # The chord midpoints of each bad polygon, averaged.
    is_chord = np.isin(poly.mid[h], poly.chord_mid_keys)
    hc = h[is_chord]
    n = poly.n_faces
    cnt = np.bincount(poly.face[hc], minlength=n).astype(np.float64)
    cm = at(poly.mid[hc])
    chord_mid = (
        np.column_stack([np.bincount(poly.face[hc], cm[:, j], minlength=n) for j in (0, 1)])
        / np.maximum(cnt, 1.0)[:, None]
    )
    v = poly.head[h]
    free = (v < NONGRID) & (poly.mid[h] < NONGRID) & (poly.mid[poly.nxt[h]] < NONGRID)
    free &= cnt[poly.face[h]] > 0
    h, v = h[free], v[free]
    if len(h) == 0:
        return moved
    away = at(v) - chord_mid[poly.face[h]]
    away /= np.maximum(np.linalg.norm(away, axis=1), 1e-300)[:, None]
    corners, cid = np.unique(v, return_inverse=True)
    cid = cid.ravel()
    d = np.column_stack([np.bincount(cid, away[:, j]) for j in (0, 1)])
    d /= np.maximum(np.linalg.norm(d, axis=1), 1e-300)[:, None]
    x2, y2 = unpack(corners)
    ix, iy = x2 // 2, y2 // 2
    base = grid.xy(ix, iy)
    s = grid.size
    cur = at(corners)
    new = base + np.clip(cur + step * s * d - base, -max_move * s, max_move * s)
    change = np.any(np.abs(new - cur) > 1e-9 * s, axis=1)
    if not change.any():
        return moved
    return _with_moves(moved, pack(ix[change], iy[change]), new[change], grid, tree)
