"""Spokes: the split of a star's cell around it (paper 2.3.1, Fig. 6).

A *star* is a kept vertex inside its cell (a sharp corner, a junction, a hanging curve's free
end) or an isolated point. Each meshed wedge between consecutive chords at a star that is
wider than ``SPOKE_MAX_WEDGE`` is cut by one to three *spokes*, each to a corner of the star's
cell or to a point on one of its sides (the star's projection, pulled towards the star by
``SPOKE_BULGE`` × the side, at most ``SPOKE_PULL`` of the distance, so that the cell across
has a convex bulge instead of a flat 180° corner; that cell is subdivided too). Of the
choices, the one whose worst resulting corner is best is taken — the parts of the wedge, the
corner a spoke splits, the angles a spoke makes with its side and the bulge — each scored as
min(angle, 180° − angle), the distance from a degenerate corner.

A spoke that would cross a chord, or end within ``SPOKE_CROSSING_GAP`` of another curve's
crossing of its side, is not a choice (the convex split of the polygons finishes those
corners). Every star must be alone in its cell (the paper: at most one sharp corner per
element), and a *strict* star (isolated point or free end) must come out with every gap
between its edges below 180°; otherwise the cut is not resolved and refines.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, fields
from typing import TYPE_CHECKING

import numpy as np
import shapely

from . import tolerances as tol
from .chords import Chords
from .conflicts import Attempt, Conflict, Reason
from .geometry import deviation, unsigned_angle
from .halfedges import UNKNOWN, Diagonals
from .keys import NONGRID, KeyTable, cell_keys, grid_key

if TYPE_CHECKING:
    from .crossings import SideCrossings
    from .memo import Memo
    from .nodes import ChainNodes


@dataclass(frozen=True)
class Stars:
    """The stars of a cut, ``(k,)``: position ``xy (k, 2)``, node ``key``, ``cell (k, 2)``,
    and whether each is ``strict`` (an isolated point or a free end: every gap between its
    edges must come out below 180°)."""

    xy: np.ndarray
    key: np.ndarray
    cell: np.ndarray
    strict: np.ndarray

    def __len__(self) -> int:
        return len(self.xy)


@dataclass(frozen=True)
class Spokes:
    """The spokes chosen: their ends on the cell sides ``key``, ``xy``, ``side``, ``t``
    (``(k,)``, ``(k, 2)``, ``(k,)``, ``(k,)``: node key, position pulled towards the star,
    side index, position along the side); ``edges`` the spokes as diagonals; ``cells`` the
    star cells and the cells across each spoked side, all subdivided."""

    key: np.ndarray
    xy: np.ndarray
    side: np.ndarray
    t: np.ndarray
    edges: Diagonals
    cells: np.ndarray

    @classmethod
    def none(cls) -> Spokes:
        z = np.zeros(0, np.int64)
        return cls(z, np.zeros((0, 2)), z, np.zeros(0), Diagonals.none(), z)


@dataclass(frozen=True)
class _Wedges:
    """The meshed wedges at the stars, ``(w,)``: from direction ``start`` (degrees; NaN: no
    chords, all round) over ``width`` degrees, between the chords ending at ``end_a`` and
    ``end_b`` ``(w, 2)``, holding ``region``."""

    star: np.ndarray
    start: np.ndarray
    width: np.ndarray
    region: np.ndarray
    end_a: np.ndarray
    end_b: np.ndarray

    def take(self, index) -> _Wedges:
        return _Wedges(*(getattr(self, f.name)[index] for f in fields(self)))


@dataclass(frozen=True)
class _Candidates:
    """The possible spokes of the stars, ``(c,)`` sorted by ``star``: direction ``theta``,
    own ``score`` (the bulge of a side spoke), whether it ends at a ``corner`` (key
    ``corner_key``) or on side ``g`` at ``t``, its ``end (c, 2)``; per star, the range
    ``first:last`` of its candidates and its cell's four corners ``cell_corners``."""

    star: np.ndarray
    theta: np.ndarray
    score: np.ndarray
    corner: np.ndarray
    corner_key: np.ndarray
    end: np.ndarray
    g: np.ndarray
    t: np.ndarray
    first: np.ndarray
    last: np.ndarray
    cell_corners: np.ndarray


def spokes(
    stars: Stars,
    chords: Chords,
    crossed: ChainNodes,
    sides: SideCrossings,
    key_base: int,
    widest_part: float = tol.MAX_KEPT_WEDGE,
    memo: Memo | None = None,
) -> Attempt[Spokes]:
    """The spokes of every star (module docstring). ``crossed`` are the crossings (nodes with
    ``side``, ``t``, ``xy``) and ``sides`` the cut's step 1 (``crossings.SideCrossings``);
    new keys start at ``key_base``. A wedge is cut into at least width / (``widest_part`` −
    ``WEDGE_PART_MARGIN``) parts (``widest_part`` is the variant's largest angle: each part is a
    quad's angle at the star, which smoothing can even out between the parts but not below
    their mean)."""
    if len(stars) == 0:
        return Attempt.made(Spokes.none())
    cell_key = cell_keys(stars.cell)
    uc, count = np.unique(cell_key, return_counts=True)
    alone = count[np.searchsorted(uc, cell_key)] == 1
    if np.any(~alone):  # the paper: at most one sharp corner per cell; refine until so
        return Attempt.failed(Conflict(Reason.CROWDED_CORNERS, stars.xy[~alone]))
    wedges = _wedges(stars, chords)
    wide = (wedges.region != -1) & (wedges.width > tol.SPOKE_MAX_WEDGE)
    if not wide.any():
        return Attempt.made(Spokes.none())
    cand = _candidates(np.unique(wedges.star[wide]), stars, chords, crossed, sides)
    wedges = wedges.take(np.flatnonzero(wide))
    picks, found = _choose_spokes(cand, wedges, stars.xy, widest_part, memo)
    failed = wedges.star[~found & stars.strict[wedges.star]]
    if len(failed):
        return Attempt.failed(Conflict(Reason.CROWDED_CORNERS, stars.xy[np.unique(failed)]))
    taken = (picks >= 0) & found[:, None]
    if not taken.any():
        return Attempt.made(Spokes.none())
    return Attempt.made(_chosen(cand, picks, taken, wedges, stars, cell_key, sides, key_base))


def _wedges(stars: Stars, chords: Chords) -> _Wedges:
    """From each chord at a star counter-clockwise to the next chord of the same star (a
    single chord: all round); a star without chords (an isolated point) has one wedge with no
    ends. The region of a wedge is the one counter-clockwise after its first chord."""
    n = len(stars)
    star_index = KeyTable(stars.key, np.arange(n))
    sa = star_index.get(chords.key_a, np.full(len(chords), -1))
    sb = star_index.get(chords.key_b, np.full(len(chords), -1))
    pa, pb = chords.pa, chords.pb
    c_star = np.concatenate([sa[sa >= 0], sb[sb >= 0]])
    c_dir = np.concatenate([pb[sa >= 0] - pa[sa >= 0], pa[sb >= 0] - pb[sb >= 0]])
    c_region = np.concatenate([chords.left[sa >= 0], chords.right[sb >= 0]])
    c_far = np.concatenate([pb[sa >= 0], pa[sb >= 0]])
    phi = np.degrees(np.arctan2(c_dir[:, 1], c_dir[:, 0])) % 360.0
    o = np.lexsort((phi, c_star))
    w_star, w_from, w_region = c_star[o], phi[o], c_region[o]
    last = np.ones(len(o), bool)
    last[:-1] = w_star[1:] != w_star[:-1]
    first_of = np.searchsorted(w_star, w_star)
    w_to = np.where(last, w_from[first_of] + 360.0, np.roll(w_from, -1))
    w_a = c_far[o]
    w_b = np.where(last[:, None], c_far[o][first_of], np.roll(c_far[o], -1, axis=0))
    bare = np.flatnonzero(~np.isin(np.arange(n), c_star))
    w_from = np.concatenate([w_from, np.full(len(bare), np.nan)])
    w_to = np.concatenate([w_to, np.full(len(bare), np.nan)])
    return _Wedges(
        star=np.concatenate([w_star, bare]),
        start=w_from,
        width=np.where(np.isnan(w_from), 360.0, w_to - w_from),
        region=np.concatenate([w_region, np.full(len(bare), UNKNOWN, np.int64)]),
        end_a=np.concatenate([w_a, np.full((len(bare), 2), np.nan)]),
        end_b=np.concatenate([w_b, np.full((len(bare), 2), np.nan)]),
    )


def _chosen(cand, picks, taken, wedges: _Wedges, stars: Stars, cell_key, sides, key_base):
    """The chosen candidates as spokes: their side ends get node keys from ``key_base``."""
    idx = picks[taken]
    reg = np.broadcast_to(wedges.region[:, None], picks.shape)[taken]
    reg = np.where(reg >= 0, reg, UNKNOWN)
    star = cand.star[idx]
    corner = cand.corner[idx]
    side_sp = ~corner
    s_star, s_end = star[side_sp], cand.end[idx][side_sp]
    s_g, s_t = cand.g[idx][side_sp], cand.t[idx][side_sp]
    s_cell = cell_key[s_star]
    star_left = cell_keys(sides.side_left[s_g]) == s_cell
    across = np.where(star_left[:, None], sides.side_right[s_g], sides.side_left[s_g])
    key = NONGRID + np.int64(key_base) + np.arange(len(s_g), dtype=np.int64)
    edges = Diagonals(
        np.concatenate([stars.key[s_star], stars.key[star[corner]]]),
        np.concatenate([key, cand.corner_key[idx][corner]]),
        np.concatenate([s_cell, cell_key[star[corner]]]),
        np.concatenate([reg[side_sp], reg[corner]]),
    )
    cells = np.unique(np.concatenate([cell_key[star], cell_keys(across)]))
    return Spokes(key, s_end, s_g, s_t, edges, cells)


def _candidates(which, stars: Stars, chords: Chords, crossed, sides) -> _Candidates:
    """The eight possible spokes of each of the stars ``which``: to the four corners of its
    cell and to its (pulled) projections on the four sides, with their direction and the score
    of the corners they make at their far end; impossible ones (crossing a chord, too close to
    another curve's crossing of the side) are dropped."""
    m = len(which)
    side_of, C, C_key = _cell_frame(stars.cell[which], sides)
    F = stars.xy[which]
    # A corner spoke is scored with the polygons it bounds (_choose_spokes); a side spoke also by
    # the bulge it makes in the cell across.
    corner_score = np.full(C.shape[:2], 90.0)
    g = side_of.ravel()
    Fr = np.repeat(F, 4, axis=0)
    t, P, ok_side, lo_xy, hi_xy = _side_ends(Fr, g, sides, crossed)
    a1 = unsigned_angle(lo_xy - P, Fr - P)
    a2 = unsigned_angle(Fr - P, hi_xy - P)
    across = 360.0 - a1 - a2  # the corner of the cell across, at the bulge
    side_score = deviation(across)  # the star's own cell is scored polygon by polygon
    end = np.concatenate([C.reshape(-1, 2), P])
    start = np.concatenate([Fr, Fr])
    is_corner = np.concatenate([np.ones(4 * m, bool), np.zeros(4 * m, bool)])
    ok = np.concatenate([np.ones(4 * m, bool), ok_side])
    if len(chords):
        lo_all = np.concatenate([np.zeros((4 * m, 2)), lo_xy])
        hi_all = np.concatenate([np.zeros((4 * m, 2)), hi_xy])
        ok = _clear_of_chords(chords, ok, start, end, lo_all, hi_all, ~is_corner)
    d = end - start
    keep = ok & (np.linalg.norm(d, axis=1) > 0)
    star = np.concatenate([np.repeat(which, 4), np.repeat(which, 4)])
    o = np.argsort(star[keep], kind="stable")
    pick = np.flatnonzero(keep)[o]
    star = star[pick]
    n = len(stars)
    cell_corners = np.full((n, 4, 2), np.nan)
    cell_corners[which] = C
    return _Candidates(
        star=star,
        theta=(np.degrees(np.arctan2(d[:, 1], d[:, 0])) % 360.0)[pick],
        score=np.concatenate([corner_score.ravel(), side_score])[pick],
        corner=is_corner[pick],
        corner_key=np.concatenate([C_key.ravel(), np.full(4 * m, -1)])[pick],
        end=end[pick],
        g=np.concatenate([np.full(4 * m, -1), g])[pick],
        t=np.concatenate([np.zeros(4 * m), t])[pick],
        first=np.searchsorted(star, np.arange(n)),
        last=np.searchsorted(star, np.arange(n), side="right"),
        cell_corners=cell_corners,
    )


def _cell_frame(cells: np.ndarray, sides):
    """Per cell ``(m, 2)``: its four sides S, E, N, W (indices into ``sides``), its corners
    counter-clockwise BL, BR, TR, TL ``(m, 4, 2)`` where they are, and their keys."""
    i, j = cells[:, 0], cells[:, 1]
    four = np.stack(
        [
            grid_key(2 * i + 1, 2 * j),
            grid_key(2 * i + 2, 2 * j + 1),
            grid_key(2 * i + 1, 2 * j + 2),
            grid_key(2 * i, 2 * j + 1),
        ],
        axis=1,
    )
    side_of = KeyTable(sides.side_key, np.arange(len(sides.side_key)))[four]  # (m, 4)
    a_xy, b_xy = sides.a_xy, sides.b_xy
    # Corners counter-clockwise BL, BR, TR, TL = A of S, B of S, B of N, A of N.
    C = np.stack(
        [a_xy[side_of[:, 0]], b_xy[side_of[:, 0]], b_xy[side_of[:, 2]], a_xy[side_of[:, 2]]], axis=1
    )
    C_key = np.stack(
        [
            grid_key(2 * i, 2 * j),
            grid_key(2 * i + 2, 2 * j),
            grid_key(2 * i + 2, 2 * j + 2),
            grid_key(2 * i, 2 * j + 2),
        ],
        axis=1,
    )
    return side_of, C, C_key


def _side_ends(F: np.ndarray, g: np.ndarray, sides, crossed):
    """Side spokes from the stars ``F (k, 2)`` to the sides ``g (k,)``: the projection on
    each side, in its middle part, pulled towards the star. Returns its place ``t`` along the
    side and position ``P``, whether it keeps ``SPOKE_CROSSING_GAP`` from the crossings of
    that side, and the nearest crossing (or side end) below and above it."""
    A, B = sides.a_xy[g], sides.b_xy[g]
    e = B - A
    t = np.einsum("ij,ij->i", F - A, e) / np.einsum("ij,ij->i", e, e)
    t = np.clip(t, tol.SPOKE_SIDE_MARGIN, 1.0 - tol.SPOKE_SIDE_MARGIN)
    M = A + t[:, None] * e
    dist = np.linalg.norm(F - M, axis=1)
    pull = np.minimum(tol.SPOKE_BULGE * np.linalg.norm(e, axis=1), tol.SPOKE_PULL * dist)
    P = M + (pull / np.where(dist > 0, dist, 1.0))[:, None] * (F - M)
    lo_xy, hi_xy = A.copy(), B.copy()
    ok = np.ones(len(g), bool)
    if len(crossed.side):
        co = np.lexsort((crossed.t, crossed.side))
        c_side, c_t, c_xy = crossed.side[co], crossed.t[co], crossed.xy[co]
        pos = np.searchsorted(c_side + 0.999 * c_t, g + 0.999 * t)
        below = (pos > 0) & (c_side[np.maximum(pos - 1, 0)] == g)
        above = (pos < len(c_side)) & (c_side[np.minimum(pos, len(c_side) - 1)] == g)
        t_lo = np.where(below, c_t[np.maximum(pos - 1, 0)], -np.inf)
        t_hi = np.where(above, c_t[np.minimum(pos, len(c_side) - 1)], np.inf)
        ok &= (t - t_lo >= tol.SPOKE_CROSSING_GAP) & (t_hi - t >= tol.SPOKE_CROSSING_GAP)
        lo_xy[below] = c_xy[pos[below] - 1]
        hi_xy[above] = c_xy[pos[above]]
    return t, P, ok, lo_xy, hi_xy


def _clear_of_chords(chords: Chords, ok, start, end, lo, hi, side_spoke) -> np.ndarray:
    """``ok`` without the spokes that cross a chord, and the side spokes whose bulge (the two
    new edges from the side's neighbouring nodes to the spoke's end) crosses one."""
    ok = ok.copy()
    ctree = shapely.STRtree(shapely.linestrings(np.stack([chords.pa, chords.pb], axis=1)))
    for a_end, b_end, which in (
        (start, end, np.ones(len(ok), bool)),
        (lo, end, side_spoke),
        (end, hi, side_spoke),
    ):
        sel = np.flatnonzero(ok & which)
        if len(sel):
            lines = shapely.linestrings(np.stack([a_end[sel], b_end[sel]], axis=1))
            hit, _ = ctree.query(lines, predicate="crosses")
            ok[sel[hit]] = False
    return ok


def _choose_spokes(
    cand: _Candidates, wedges: _Wedges, star_xy, widest_part, memo: Memo | None = None, chunk=1024
):
    """The best spokes for every wedge: ``(w, 4)`` chosen candidate indices (−1 pad) and
    ``(w,)`` whether a choice exists.

    Every set of one to three of the star's candidates inside the wedge (three or four all
    round) is scored by the polygons it makes in the star's cell — the star, the ends of two
    consecutive rays and the cell corners between them — by their worst corner's min(angle,
    180° − angle), and by the candidates' own scores (the bulge of a side spoke); a part wider
    than ``MAX_KEPT_WEDGE`` rules a set out (the convex split would undo it), and so do fewer
    parts than the wedge's width over ``widest_part`` − ``WEDGE_PART_MARGIN``. The best set
    wins, the smaller on a tie. Vectorised over wedges (in chunks, to bound memory) and over
    the sets; a wedge the ``memo`` has seen (the same star, chords, cell and candidates: a tilt
    round that moved no corner of its cell) takes the set chosen then.
    """
    n_w = len(wedges.star)
    picks = np.full((n_w, 4), -1, np.int64)
    found = np.zeros(n_w, bool)
    bare = np.isnan(wedges.start)
    for group, table in ((~bare, _COMBOS_WEDGE), (bare, _COMBOS_ALL_ROUND)):
        w = np.flatnonzero(group)
        if len(w) == 0:
            continue
        these = wedges.take(w)

        def choose(fresh, these=these, table=table):
            out = np.empty((len(fresh), 2))
            for lo in range(0, len(fresh), chunk):
                part = these.take(fresh[lo : lo + chunk])
                out[lo : lo + chunk] = _choose_in(cand, part, star_xy, table, widest_part)
            return out

        if memo is None:
            chosen = choose(np.arange(len(w)))
        else:
            rows = _wedge_rows(cand, these, star_xy)
            chosen = memo.rows(("spokes", widest_part, len(table)), rows, choose)
        best = chosen[:, 0].astype(np.int64)
        first = cand.first[these.star][:, None]
        picks[w, : table.shape[1]] = np.where(table[best] >= 0, first + table[best], -1)
        found[w] = chosen[:, 1] > 0
    return picks, found


def _wedge_rows(cand: _Candidates, w: _Wedges, star_xy) -> np.ndarray:
    """``(n, 49)``: what ``_choose_in`` reads of each wedge — the star, the wedge, its cell's
    corners and its star's (at most eight) candidates, NaN-padded — one float row each."""
    first, count = cand.first[w.star], cand.last[w.star] - cand.first[w.star]
    has = np.arange(8)[None, :] < count[:, None]
    slot = np.where(has, first[:, None] + np.arange(8)[None, :], 0)
    theta = np.where(has, cand.theta[slot], np.nan)
    score = np.where(has, cand.score[slot], np.nan)
    end = np.where(has[..., None], cand.end[slot], np.nan).reshape(len(w.star), 16)
    return np.column_stack(
        [
            star_xy[w.star],
            w.start,
            w.width,
            w.end_a,
            w.end_b,
            cand.cell_corners[w.star].reshape(len(w.star), 8),
            count,
            theta,
            score,
            end,
        ]
    )


def _combo_table(sizes, n=8):
    rows = [c for k in sizes for c in itertools.combinations(range(n), k)]
    k_max = max(sizes)
    table = np.full((len(rows), k_max), -1, np.int64)
    for i, c in enumerate(rows):
        table[i, : len(c)] = c
    return table


#: Every set of spokes tried in a wedge between two chords (one to three of the star's eight
#: candidates), and all round a star without chords (three or four).
_COMBOS_WEDGE = _combo_table((1, 2, 3))
_COMBOS_ALL_ROUND = _combo_table((3, 4))

#: Angles standing for a candidate outside the wedge, and for an unused slot of a set (sorted
#: last); finite, so the arithmetic on the padded arrays stays finite.
_ABSENT, _PAD = 1e6, 2e6


def _choose_in(cand: _Candidates, w: _Wedges, star_xy, table, widest_part) -> np.ndarray:
    """``_choose_spokes`` for wedges ``w`` that all have chords, or all have none, with the
    candidate sets ``table (m, k)``: ``(n, 2)``, the best set's row of ``table`` and whether
    it is a choice (1.0) or none is (0.0)."""
    n = len(w.star)
    rays, ray_end, ok, score, used, wedge_rays = _candidate_sets(cand, w, table)
    part = rays[:, :, 1:] - rays[:, :, :-1]
    real = part > 1e-9
    ok &= ~np.any(real & (part > tol.MAX_KEPT_WEDGE), axis=2)
    width = 360.0 if n and np.isnan(w.start[0]) else w.width  # all round, or between chords
    # The parts' mean stays WEDGE_PART_MARGIN inside the bound: a 270° corner in two parts of
    # exactly 135° leaves the spokes no room (their ends are placed, not the corner).
    fewest = np.ceil(np.asarray(width) / (widest_part - tol.WEDGE_PART_MARGIN) - 1e-9)
    ok &= real.sum(axis=2) >= fewest[..., None]
    if wedge_rays is None:
        worst_part = _worst_part_corner(cand, w, star_xy, rays, ray_end)
    else:
        worst_part = _worst_part_by_pairs(cand, w, star_xy, wedge_rays)
    worst = np.minimum(np.where(real, worst_part, np.inf).min(axis=2), score)
    worst = np.where(ok, worst, -np.inf)
    size = used.sum(axis=1)
    key = np.round(worst, 6) - 1e-8 * size[None, :]
    best = np.argmax(key, axis=1)
    found = np.isfinite(worst[np.arange(n), best])
    return np.column_stack([best, found])


def _candidate_sets(cand: _Candidates, w: _Wedges, table):
    """For every wedge ``(n,)`` and set of ``table (m, k)``: the rays that bound its parts
    (degrees from the wedge's start, ``(n, m, p + 1)``) and their ends ``(n, m, p + 1, 2)``,
    whether every candidate of the set is inside the wedge, the set's own worst score, which
    slots of the table are used, and (between chords) the wedge's ten rays — its first chord,
    its star's eight candidates, its last chord: angles, ends, and which of them each ray of
    a set is ``(n, m, p + 1)`` (None all round)."""
    n, (m, k) = len(w.star), table.shape
    bare = np.isnan(w.start[0]) if n else False
    base = np.where(np.isnan(w.start), 0.0, w.start)
    # The star's candidates (at most eight), padded.
    first, count = cand.first[w.star], cand.last[w.star] - cand.first[w.star]
    slot = first[:, None] + np.arange(8)[None, :]
    has = np.arange(8)[None, :] < count[:, None]
    slot = np.where(has, slot, 0)
    rel = (cand.theta[slot] - base[:, None]) % 360.0
    if not bare:
        has &= (rel > 1e-6) & (rel < w.width[:, None] - 1e-6)
    rel = np.where(has, rel, _ABSENT)
    # Each combination: its candidates' angles, sorted, and their ends.
    used = table >= 0
    t_idx = np.where(used, table, 0)
    r = np.where(used[None], rel[:, t_idx], _PAD)  # (n, m, k)
    ok = ~np.any(r == _ABSENT, axis=2)
    score = np.where(used[None], cand.score[slot][:, t_idx], np.inf).min(axis=2)
    o = np.argsort(r, axis=2)
    r = np.take_along_axis(r, o, axis=2)
    chosen = np.take_along_axis(np.broadcast_to(t_idx, (n, m, k)), o, axis=2)
    ends = cand.end[slot][np.arange(n)[:, None, None], chosen]  # (n, m, k, 2)
    pad = r == _PAD
    if bare:
        ends = np.where(pad[..., None], ends[:, :, :1], ends)  # a pad closes the turn
        wrap = r[:, :, :1] + 360.0
        rays = np.concatenate([np.where(pad, wrap, r), wrap], axis=2)
        ray_end = np.concatenate([ends, ends[:, :, :1]], axis=2)
    else:
        far = np.broadcast_to(w.end_b[:, None, None, :], ends.shape)
        ends = np.where(pad[..., None], far, ends)  # a pad ends at the wedge's far chord
        w_ = np.broadcast_to(w.width[:, None, None], (n, m, 1))
        rays = np.concatenate([np.zeros((n, m, 1)), np.where(pad, w_, r), w_], axis=2)
        ray_end = np.concatenate(
            [np.broadcast_to(w.end_a[:, None, None, :], (n, m, 1, 2)), ends, far[:, :, :1]], axis=2
        )
        # The wedge's ten rays, and which of them each ray of a set is (a pad repeats the last).
        wedge_rays = np.column_stack([np.zeros(n), rel, w.width])
        wedge_ends = np.concatenate([w.end_a[:, None], cand.end[slot], w.end_b[:, None]], axis=1)
        inner = np.where(pad, _RAYS - 1, chosen + 1)
        edge = np.zeros((n, m, 1), np.int64)
        index = np.concatenate([edge, inner, edge + _RAYS - 1], axis=2)
        return rays, ray_end, ok, score, used, (wedge_rays, wedge_ends, index)
    return rays, ray_end, ok, score, used, None


#: The rays of a wedge between chords: its first chord, its star's eight candidates, its last.
_RAYS = 10


def _worst_part_by_pairs(cand: _Candidates, w: _Wedges, star_xy, rays) -> np.ndarray:
    """``_worst_part_corner`` of the sets' parts between chords, from the parts between every
    pair of the wedge's ten rays (``rays``: their angles ``(n, 10)``, ends ``(n, 10, 2)`` and
    which of them each ray of a set is, ``(n, m, p + 1)``): a part is the same polygon in
    every set that has it, so its worst corner is measured once rather than once per set (from
    the same floats)."""
    at, at_end, index = rays
    n, m, q = index.shape
    u, v = np.divmod(np.arange(_RAYS * _RAYS), _RAYS)
    pair_rays = np.stack([at[:, u], at[:, v]], axis=2)  # (n, R², 2)
    pair_ends = np.stack([at_end[:, u], at_end[:, v]], axis=2)  # (n, R², 2, 2)
    by_pair = _worst_part_corner(cand, w, star_xy, pair_rays, pair_ends)[:, :, 0]
    pair = index[:, :, :-1] * _RAYS + index[:, :, 1:]
    return np.take_along_axis(by_pair, pair.reshape(n, -1), axis=1).reshape(n, m, q - 1)


def _worst_part_corner(cand: _Candidates, w: _Wedges, star_xy, rays, ray_end) -> np.ndarray:
    """``(n, m, p)``: the worst corner, as min(angle, 180° − angle), of the polygon of each
    part: the star, the first ray's end, the cell corners between, the second ray's end
    (slots 0, 1, 2-5, 6), compacted by "previous/next present" links."""
    n = len(w.star)
    base = np.where(np.isnan(w.start), 0.0, w.start)
    F = star_xy[w.star]
    corners = cand.cell_corners[w.star]  # (n, 4, 2)
    c_rel = (
        np.degrees(np.arctan2(*(corners - F[:, None, :]).transpose(2, 0, 1)[::-1])) - base[:, None]
    ) % 360.0
    r0 = rays[:, :, :-1]
    part = rays[:, :, 1:] - r0
    e0, e1 = ray_end[:, :, :-1], ray_end[:, :, 1:]
    key = (c_rel[:, None, None, :] - r0[..., None]) % 360.0  # (n, m, p, 4)
    inside = (key > 1e-6) & (key < part[..., None] - 1e-6)
    co = np.argsort(np.where(inside, key, np.inf), axis=3)
    inside = np.take_along_axis(inside, co, axis=3)
    cxy = corners[np.arange(n)[:, None, None, None], co]  # (n, m, p, 4, 2)
    shape = part.shape
    pts = np.concatenate(
        [
            np.broadcast_to(F[:, None, None, None, :], shape + (1, 2)),
            e0[..., None, :],
            cxy,
            e1[..., None, :],
        ],
        axis=3,
    )
    present = np.concatenate(
        [np.ones(shape + (2,), bool), inside, np.ones(shape + (1,), bool)], axis=3
    )
    prev = np.zeros(shape + (7,), np.int64)
    nxt = np.zeros(shape + (7,), np.int64)
    last = np.full(shape, 6)
    for j in range(7):
        prev[..., j] = last
        last = np.where(present[..., j], j, last)
    following = np.zeros(shape, np.int64)
    for j in range(6, -1, -1):
        nxt[..., j] = following
        following = np.where(present[..., j], j, following)
    pv = np.take_along_axis(pts, prev[..., None].repeat(2, axis=-1), axis=3)
    nx = np.take_along_axis(pts, nxt[..., None].repeat(2, axis=-1), axis=3)
    dev = deviation(unsigned_angle(pv - pts, nx - pts))
    return np.where(present, dev, np.inf).min(axis=3)
