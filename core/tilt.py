"""Tilting: corner moves that straighten shallow crossings and deepen flat polygons, in
re-measured rounds (docs/design.md sections 0 and 9; docs/angle-bound.md).

The quads at a crossing X of a cell side have their corner between the side and the edges from
X to the midpoints of the chords before and after it; where a curve meets a side at a shallow
angle φ, that corner is φ. Moving both end corners of the side further from the curve along
their grid line by the same amount tilts the side towards the curve's normal (``tilt_moves``).
A polygon whose quads stay flat with every crossing straight (a straight curve along a cell's
diagonal) has its free corners moved away from its chords (``deepen_moves``).

- ``quality="tilt"``: ``tilt_rounds`` tilts every crossing below 45°, flips sides the equal
  moves cannot straighten, then deepens, each round measured on its own cut; the best round
  wins.
- ``quality="paper"``: ``paper_bound_preview`` tilts, before cutting, the few sides whose cut
  corner would fall below the analysis' bound arctan(2δ/s) on a curved piece, measured on the
  cut's step 1 alone (``crossings.preview_crossings``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from . import tolerances as tol
from .crossings import CrossingTable, preview_crossings, side_crossings
from .geometry import corner_deviations
from .keys import (
    NONGRID,
    KeyTable,
    cell_corner_keys,
    corner_cells,
    dilate,
    key_cells,
    pack,
    unique_cells,
    unpack,
)
from .repel import CornerPositions, Repelled, changed_corners, curve_clearance
from .subdivide import node_lookup, polygon_worst_angles, polygons_bad_at_a_vertex

if TYPE_CHECKING:
    from .cut import Polygons
    from .level import LevelCutter


class Tilted(NamedTuple):
    """The best tilt round: its polygons, its corners, and the polygons' searched centres
    ``(n_faces, 2)`` (None where they were not searched)."""

    polys: Polygons
    moved: Repelled
    centres: np.ndarray | None


def tilt_rounds(polys, moved, grid, tree, cut_with, pinned, memo=None) -> Tilted:
    """quality="tilt": rounds of tilting (and deepening once the crossings are straight), each
    measured on its own cut; returns the best round's ``(polys, moved, centres)`` (a late move
    may spoil a place that was fine; ``centres`` are its polygons' optimised centres, or None
    where they were not searched). ``cut_with(corners, after)`` cuts with the corners moved
    from those of the cut ``after`` (a superset of its moved corners);
    ``pinned`` are the corners that stay on their isolated points; ``memo`` remembers the
    polygons' centres across the rounds (``subdivide.polygon_worst_angles``).

    The plain cut is scored only when a round does not beat it outright: its quads at polygon
    vertices alone already put a lower bound on its score, without centres. The rounds stop at
    the first one that does not beat the best (at most ``TILT_ROUNDS``).
    """
    plain_polys, plain_moved = polys, moved
    plain_floor = polygons_bad_at_a_vertex(polys)
    measured = None  # (worst, centres) of ``polys``, once searched
    best = None
    settled = False  # the equal end moves have done what they can
    held = np.zeros(0, np.int64)  # corners whose moves made a round's cut fail
    for _round in range(tol.TILT_ROUNDS):
        tilted = _tilted(polys, grid, moved, tree, settled)
        if tilted is moved and not settled:
            settled = True
            tilted = _tilted(polys, grid, moved, tree, True)
        if tilted is moved:
            # The crossings are as straight as they get: deepen the polygons still too flat
            # for their quads to reach 45°.
            if measured is None:
                measured = polygon_worst_angles(polys, memo)
            tilted = deepen_moves(
                polys, measured[0], grid, moved, 45.0, tol.DEEPEN_STEP, tol.TILT_MAX_MOVE, tree
            )
        if tilted is moved:
            break
        tilted = _reverted(tilted.pinned(*pinned), moved, held)
        again = cut_with(tilted, polys)
        for _retry in range(tol.TILT_CONFLICT_RETRIES):
            if not again.conflicts:
                break
            # Where the moved corners make the cut fail, those near the failure go back, and
            # stay back in the later rounds (which would ask for the same moves again).
            held = np.union1d(held, _corners_near(again.conflicts, grid))
            tilted = _reverted(tilted, moved, held)
            again = cut_with(tilted, polys)
        if again.conflicts:  # still failing: keep the last good cut
            break
        plain_measured = measured if polys is plain_polys else None
        polys, moved = again, tilted
        measured = polygon_worst_angles(polys, memo)
        score = _tilt_score(measured[0])
        if best is None:
            if score[0] >= plain_floor:  # not better for sure: score the plain cut itself
                if plain_measured is None:
                    plain_measured = polygon_worst_angles(plain_polys, memo)
                best = (_tilt_score(plain_measured[0]), plain_polys, plain_moved, plain_measured)
            else:
                best = (score, polys, moved, measured)
                continue
        if score < best[0]:
            best = (score, polys, moved, measured)
        else:
            # A round that does not beat the best: stop. On the glyph corpus the later rounds
            # took a third of the tilt's time for 3 of 238,852 quads (smoothing after the
            # assembly takes such quads in, docs/design.md section 5d).
            break
    if best is None:  # no round was cut: the plain cut stands
        return Tilted(plain_polys, plain_moved, None if measured is None else measured[1])
    return Tilted(best[1], best[2], best[3][1])


def paper_bound_preview(moved, pre, cutter: LevelCutter, kept, pinned, bound, blocks):
    """quality="paper", before cutting: where the quads at a crossing would have a corner
    below ``bound`` = arctan(2δ/s) (docs/design.md section 0; a chord of a curved piece turns from the curve's
    tangent), tilt that side just past it with the tilt's moves (``tilt_moves``).

    Measured on step 1 of the cut alone (``preview_crossings``, which bounds the corner
    from both possible midpoint places), up to ``PAPER_PREVIEW_ROUNDS`` times; a round's moves
    change only the crossings in the cells around the corners they move, so the next round
    measures those cells alone, and no full cut is repeated (docs/design.md section 4b).
    The ``blocks`` of cells that kept corners and isolated points split (Fig. 6, sorted
    packed keys) are left as the paper makes them: their spokes are placed for the best
    angles, and a tilted side there can move a crossing next to the kept corner, below the
    bound. Returns the corners to cut with and their step 1 (``pre``
    itself where every crossing is in bound); ``cutter.preview(corners)`` computes the step 1
    of the whole cut."""
    grid, curves, tree = cutter.grid, cutter.job.curves, cutter.job.tree
    chains = cutter.part.preview_chains
    table = preview_crossings(pre, curves, kept, chains, exempt=blocks)
    start = moved
    changed_all = []
    for _round in range(tol.PAPER_PREVIEW_ROUNDS):
        if table is None:
            break
        phi = crossing_angles(table)
        if len(phi) == 0 or phi.min() >= bound:
            break
        tilted = tilt_moves(
            table, grid, moved, bound + tol.PAPER_CUT_MARGIN, tol.TILT_MAX_MOVE, bound, tree
        )
        if tilted is moved:
            break
        tilted = tilted.pinned(*pinned)
        changed = changed_corners(moved, tilted, grid)
        changed_all.append(changed)
        moved = tilted
        region = dilate(unique_cells(corner_cells(changed)), 1, grid.n)
        local = side_crossings(
            grid, np.column_stack(unpack(region)), moved.keys, moved.xy, curves, tree
        )
        table = preview_crossings(local, curves, kept, chains, region, blocks)
    if moved is start:
        return moved, pre
    return moved, cutter.preview(moved, (pre, np.unique(np.concatenate(changed_all))))


def _tilted(polys, grid, moved, tree, flip):
    """The tilt moves (``tilt_moves``) of one round, with the tolerances' settings."""
    return tilt_moves(
        polys.crossings,
        grid,
        moved,
        tol.TILT_TARGET,
        tol.TILT_MAX_MOVE,
        tol.TILT_TRIGGER,
        tree,
        flip,
    )


def _tilt_score(worst: np.ndarray) -> tuple:
    """Orders tilt rounds: fewer polygons below 45°, then the better worst angle."""
    below = worst < 45.0 - 1e-9
    return (int(below.sum()), -float(worst.min()) if len(worst) else 0.0)


def _corners_near(conflicts, grid) -> np.ndarray:
    """Keys of the corners within ``TILT_CONFLICT_REACH`` cells of the ``conflicts``."""
    where = np.concatenate([c.where for c in conflicts])
    near = dilate(grid.cell_of(where), tol.TILT_CONFLICT_REACH, grid.n)
    return cell_corner_keys(key_cells(near))


def _reverted(tilted, moved, keys):
    """``tilted`` with the corners ``keys`` put back where ``moved`` has them (or on the
    lattice)."""
    back = np.isin(tilted.keys, keys)
    if not back.any():
        return tilted
    old = np.isin(moved.keys, tilted.keys[back])
    return Repelled(
        keys=np.concatenate([tilted.keys[~back], moved.keys[old]]),
        xy=np.concatenate([tilted.xy[~back], moved.xy[old]]),
        conflicts=tilted.conflicts,
    )


def crossing_angles(crossings: CrossingTable) -> np.ndarray:
    """``(k,)`` degrees in [0°, 90°]: at each crossing, the smallest angle between its side
    and the edges from it to its chords' midpoints, which is the smallest corner of the quads
    there (the largest is 180° less it)."""
    return _shallowest(crossings, with_tangent=False)[0]


def _shallowest(crossings: CrossingTable, with_tangent: bool):
    """Per crossing, the angle to its side of the direction that meets the side most
    shallowly, and that direction: the edges from X to either chord's midpoint (the quads'
    corners at X lie between the side and those edges; on a curved piece they differ from the
    tangent by up to half its turn) and, ``with_tangent``, the curve's tangent."""
    e = crossings.b_xy - crossings.a_xy
    dirs = crossings.toward
    if with_tangent:
        dirs = np.concatenate([crossings.tangent[:, None], dirs], axis=1)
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
    crossings: CrossingTable,
    grid,
    moved: Repelled,
    target_deg: float,
    max_move: float,
    trigger_deg: float | None = None,
    tree=None,
    flip: bool = False,
):
    """Corner moves that make every shallow crossing of a side meet the curve at ``target``.

    docs/design.md section 0: a curve crossing a side at an angle φ below ``trigger`` (by default the
    target) is *misaligned*; both end corners of that side move further from the curve along
    their grid line (vertically for a horizontal side) by the same amount Δ, so that the
    crossing angle reaches the target. φ is measured against the curve's tangent and against
    the edges from the crossing to its chords' midpoints (``crossings.toward``), whichever is
    shallowest. With the slope ψ relative to the side's axis and the corners' gaps g_A, g_B
    measured along that axis, a 45° target is met once g_A + g_B = s (1 + ψ²) / (1 + ψ). A
    corner asked to move both ways keeps its place; no corner moves more than ``max_move`` × s
    from its lattice point. With ``flip``, a side the equal moves cannot straighten has its near
    end moved across the curve instead. ``tree`` (the curves' segments) lets ``_with_moves``
    drop moves that lose clearance. Vectorised over the crossings; returns ``moved`` itself when
    nothing changes, else the updated :class:`Repelled`.
    """

    A, B, X = crossings.a_xy, crossings.b_xy, crossings.x
    la, lb = crossings.side_a, crossings.side_b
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
    cur = CornerPositions(grid, moved).of_keys(ux)  # moved, or on the lattice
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
            before = CornerPositions(grid, moved).of_keys(keys)
            floor = np.minimum(curve_clearance(tree, before), tol.MIN_CORNER_CLEARANCE * grid.size)
            xy = np.where((curve_clearance(tree, xy) < floor * (1 - 1e-9))[:, None], before, xy)
    keys_all = np.concatenate([moved.keys, keys])
    xy_all = np.concatenate([moved.xy, xy])
    last = np.unique(keys_all[::-1], return_index=True)[1]
    keep = len(keys_all) - 1 - last  # the later position wins
    return Repelled(keys=keys_all[keep], xy=xy_all[keep], conflicts=moved.conflicts)


def _cell_worst(moved: Repelled, grid, cells, keys, xy) -> np.ndarray:
    """Per cell ``(k, 2)``: its worst corner ``min(θ, 180° − θ)`` with the corners ``keys``
    placed at ``xy`` and the others where ``moved`` has them."""
    ring = [(0, 0), (1, 0), (1, 1), (0, 1)]
    ck = np.stack([pack(cells[:, 0] + dx, cells[:, 1] + dy) for dx, dy in ring], axis=1)
    pos = CornerPositions(grid, moved).of_keys(ck.ravel()).reshape(-1, 4, 2)
    pos = KeyTable(keys, xy).get(ck, pos)
    e = np.roll(pos, -1, axis=1) - pos
    f = np.roll(pos, 1, axis=1) - pos
    convex = (e[..., 0] * f[..., 1] - e[..., 1] * f[..., 0]) > 0
    return np.where(convex.all(axis=1), corner_deviations(pos).min(axis=1), 0.0)


def _cells_kept_in_bound(moved: Repelled, keys, xy, grid, halvings=3):
    """``xy`` for the corners ``keys``, with the moves that spoil a cell around them (a corner
    leaving [TILT_CELL_MIN, 180° − TILT_CELL_MIN] that was inside, or getting worse) halved
    ``halvings`` times and then undone."""

    kx, ky = unpack(keys)
    before = CornerPositions(grid, moved).of_keys(keys)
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
