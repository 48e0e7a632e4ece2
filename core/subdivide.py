"""Midpoint subdivision of the cut and deformed cells' polygons (paper 2.3, Fig. 5).

A polygon with vertices ``v_0 … v_{n-1}`` (counter-clockwise) becomes ``n`` quads that meet at
its centre ``c``; quad ``i`` is::

        v_{i+1}
          |
    m_i --+-- ... the quad at vertex v_i:  [v_i, m_i, c, m_{i-1}]
     |    |
    v_i--m_{i-1}

where ``m_i`` subdivides edge ``v_i v_{i+1}``. In half-edge form the quad of half-edge
``h = (u → v)`` is ``[v, mid(next(h)), c, mid(h)]``, so the whole stage is a handful of array
gathers. The midpoint of an edge is keyed by the edge (shared by the polygon on its other side,
or by the template leaf across an uncut side), so the result is conforming.

The centre is the vertex average (the paper's choice; its height above any edge is at least a
third of the polygon's, section 3.3.1).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from . import tolerances as tol
from .cut import Polygons
from .geometry import cross2
from .keys import NONGRID, KeyTable

if TYPE_CHECKING:
    from .memo import Memo


class Subdivision(NamedTuple):
    """The quads of the polygons: ``quads (q, 4)`` node keys, ``face (q,)`` the polygon of
    each, and the keys ``centre_keys (n_faces,)`` and positions ``centre_xy (n_faces, 2)`` of
    the polygons' centres."""

    quads: np.ndarray
    face: np.ndarray
    centre_keys: np.ndarray
    centre_xy: np.ndarray


def subdivide(
    poly: Polygons, key_base: int, optimise: bool = False, centre: np.ndarray | None = None
) -> Subdivision:
    """Quads of every polygon (the centres' keys from ``key_base``).

    The centres are the vertex averages, optimised with ``optimise`` (``polygon_centres``),
    unless ``centre`` gives them (the tilt rounds have already searched them).
    """
    n = len(poly.tail)
    if n == 0:
        z = np.zeros((0, 4), np.int64)
        return Subdivision(z, np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros((0, 2)))
    if centre is None:
        centre = polygon_centres(poly, optimise)
    centre_key = NONGRID + np.int64(key_base) + np.arange(poly.n_faces, dtype=np.int64)
    quads = np.column_stack([poly.head, poly.mid[poly.nxt], centre_key[poly.face], poly.mid])
    return Subdivision(quads, poly.face, centre_key, centre)


def node_lookup(poly: Polygons):
    """``xy_of(keys) -> (k, 2)``: the positions of node keys of ``poly`` (one sort, shared)."""
    return KeyTable(poly.node_keys, poly.node_xy).__getitem__


def _quad_nodes(poly: Polygons):
    """Per half-edge, the three fixed corners of its quad ``[v, m1, c, m0]``: ``v``, ``m1``,
    ``m0`` (``(h, 2)`` each), and each polygon's vertex average ``(n_faces, 2)``."""
    at = node_lookup(poly)
    tail_xy, v, m0 = at(poly.tail), at(poly.head), at(poly.mid)
    cnt = np.bincount(poly.face, minlength=poly.n_faces).astype(np.float64)
    average = (
        np.column_stack(
            [np.bincount(poly.face, tail_xy[:, j], minlength=poly.n_faces) for j in (0, 1)]
        )
        / cnt[:, None]
    )
    return v, m0[poly.nxt], m0, average


def polygon_centres(
    poly: Polygons, optimise: bool, only: np.ndarray | None = None, bound: float = tol.TILT_BOUND
) -> np.ndarray:
    """``(n_faces, 2)``: the vertex averages (the paper's centres), or with ``optimise`` the
    best centres near them (``_best_centres``), for the faces ``only`` (``(n_faces,) bool``)
    when given."""
    v, m1, m0, average = _quad_nodes(poly)
    if not optimise:
        return average
    return _best_centres(average, poly.face, poly.n_faces, v, m1, m0, only=only, bound=bound)


def polygon_worst_angles(poly: Polygons, memo: Memo | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Per polygon, the worst ``min(θ, 180° − θ)`` (degrees, ``(n_faces,)``) of its quads with
    optimised centres, and those centres ``(n_faces, 2)`` — what
    ``subdivide(poly, optimise=True)`` makes of it. The tilt rounds (``pipeline``) use it to find
    polygons whose shape, not a crossing, is the trouble, and hand the centres on. A polygon
    the ``memo`` has seen (the same vertices and midpoints: a tilt round moved no corner of it)
    keeps the centre found then."""
    if len(poly.tail) == 0:
        return np.zeros(0), np.zeros((0, 2))
    return _measured(poly, _quad_nodes(poly), np.arange(poly.n_faces), memo)


def folded_polygons(poly: Polygons, memo: Memo | None = None) -> np.ndarray:
    """``(k, 2)``: the searched centres of the polygons that no centre subdivides without a
    quad that is not strictly convex (a chord's midpoint moved onto a curve that bends
    tightly through the cell). Such a polygon folds with its vertex average too, so only the
    polygons that do are searched."""
    if len(poly.tail) == 0:
        return np.zeros((0, 2))
    nodes = _quad_nodes(poly)
    v, m1, m0, average = nodes
    score = _CentreScore(poly.face, v, m1, m0)
    worst_cos, _ = score(average[score.faces])
    suspects = score.faces[worst_cos > 1.0]
    if len(suspects) == 0:
        return np.zeros((0, 2))
    worst, centres = _measured(poly, nodes, suspects, memo)
    return centres[worst <= 0.0]


def _measured(poly: Polygons, nodes, faces: np.ndarray, memo: Memo | None):
    """``polygon_worst_angles`` of the polygons ``faces`` (sorted indices) alone, in their
    order, from the half-edges' quad ``nodes`` (``_quad_nodes``)."""
    v, m1, m0, average = nodes

    def measure(fresh):
        fresh = faces[fresh]
        h = np.flatnonzero(np.isin(poly.face, fresh))
        face = np.searchsorted(fresh, poly.face[h])
        worst, centre = _worst_angles(face, len(fresh), v[h], m1[h], m0[h], average[fresh])
        return np.column_stack([worst, centre])

    if memo is None:
        got = measure(np.arange(len(faces)))
    else:
        # Rows of every polygon, so that their width (and the memo's name) does not depend
        # on which are asked for.
        rows = _polygon_rows(poly.face, poly.n_faces, v, m1, m0, average)
        got = memo.rows(("centres", rows.shape[1]), rows[faces], measure)
    return got[:, 0], got[:, 1:]


def _worst_angles(face, n_faces, v, m1, m0, average):
    """``polygon_worst_angles`` of the half-edges' quads ``[v, m1, c, m0]``."""
    centre = _best_centres(average, face, n_faces, v, m1, m0)
    score = _CentreScore(face, v, m1, m0)
    worst_cos, _ = score(centre[score.faces])
    out = np.zeros(n_faces)
    out[score.faces] = np.degrees(np.arccos(np.clip(worst_cos, 0.0, 1.0)))
    out[score.faces[worst_cos > 1.0]] = 0.0  # a quad not strictly convex
    return np.minimum(out, 90.0), centre


def _polygon_rows(face, n_faces, v, m1, m0, average) -> np.ndarray:
    """``(n_faces, 6 k + 2)``: each polygon's half-edges' ``v, m1, m0`` in their order (k =
    the most half-edges of a polygon, at least 8; NaN-padded) and its vertex average — what
    ``_worst_angles`` reads of it, one float row each."""
    o = np.argsort(face, kind="stable")
    count = np.bincount(face, minlength=n_faces)
    width = max(8, int(count.max()))
    rank = np.arange(len(o)) - np.repeat(np.cumsum(count) - count, count)
    rows = np.full((n_faces, width, 6), np.nan)
    rows[face[o], rank] = np.column_stack([v[o], m1[o], m0[o]])
    return np.column_stack([rows.reshape(n_faces, 6 * width), average])


def polygons_bad_at_a_vertex(poly: Polygons) -> int:
    """How many polygons have a quad whose corner *at the polygon's own vertex* is outside
    [45°, 135°] (or not convex): no centre changes that corner, so it is a lower bound of the
    count ``polygon_worst_angles(poly) < 45°`` — without the centre search."""
    if len(poly.tail) == 0:
        return 0
    v, m1, m0, _ = _quad_nodes(poly)
    score = _CentreScore(poly.face, v, m1, m0)
    deg = np.degrees(np.arccos(np.clip(score.cos_v, 0.0, 1.0)))
    bad = (deg < 45.0 - 1e-9) | ~score.convex_v
    return int(len(np.unique(score.face[bad])))


class _CentreScore:
    """Scores the quads ``[v, m1, c, m0]`` of polygons for candidate centres ``c``.

    Half-edges are sorted by polygon once; the corner at ``v`` and the two edges at ``v`` do
    not depend on the centre and are computed once. ``__call__(c)`` takes one centre per
    polygon (in ``faces`` order) and returns per polygon the worst ``|cos θ|`` over its quads'
    corners (2 where a quad is not strictly convex; for convex quads it orders like the worst
    ``min(θ, 180° − θ)``, without an arctangent) and the worst edge ratio.
    """

    def __init__(self, face, v, m1, m0):
        o = np.argsort(face, kind="stable")
        self.face, self.v, self.m1, self.m0 = face[o], v[o], m1[o], m0[o]
        self.starts = np.flatnonzero(np.r_[True, self.face[1:] != self.face[:-1]])
        self.faces = self.face[self.starts]
        self.slot = np.searchsorted(self.faces, self.face)
        self.a, la = _unit(self.v - self.m1)
        self.b, lb = _unit(self.v - self.m0)
        self.cos_v = np.abs(np.einsum("ij,ij->i", self.a, self.b))
        self.convex_v = cross2(self.m1 - self.v, self.m0 - self.v) > 0
        self.short, self.long = np.minimum(la, lb), np.maximum(la, lb)

    def __call__(self, c):
        cf = c[self.slot]
        u1, l1 = _unit(cf - self.m1)
        u0, l0 = _unit(cf - self.m0)
        worst = np.maximum(
            np.maximum(self.cos_v, np.abs(np.einsum("ij,ij->i", self.a, u1))),
            np.maximum(
                np.abs(np.einsum("ij,ij->i", u1, u0)), np.abs(np.einsum("ij,ij->i", u0, self.b))
            ),
        )
        convex = (
            self.convex_v
            & (cross2(self.m1 - self.v, cf - self.m1) > 0)
            & (cross2(cf - self.m1, self.m0 - cf) > 0)
            & (cross2(self.m0 - cf, self.v - self.m0) > 0)
        )
        ratio = np.minimum(np.minimum(l1, l0), self.short) / np.maximum(
            np.maximum(np.maximum(l1, l0), self.long), 1e-300
        )
        return (
            np.maximum.reduceat(np.where(convex, worst, 2.0), self.starts),
            np.minimum.reduceat(ratio, self.starts),
        )

    def subset(self, keep_faces):
        """The scorer of the polygons ``keep_faces`` (a sorted subset of ``faces``) only."""
        h = np.isin(self.face, keep_faces)
        return _CentreScore(self.face[h], self.v[h], self.m1[h], self.m0[h])


def _unit(d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    length = np.hypot(d[:, 0], d[:, 1])
    return d / np.maximum(length, 1e-300)[:, None], length


def _best_centres(
    base, face, n_faces, v, m1, m0, rounds=((0.15, 2), (0.04, 2)), only=None, bound=tol.TILT_BOUND
):
    """Per polygon, the centre near ``base`` that maximises its quads' worst angle score.

    Only polygons with a quad outside [45°, 135°], or a sliver, at the vertex average are moved
    (the others keep the paper's centre). Candidates are grids of offsets around the current
    best, scaled by the polygon's size (the mean distance from ``base`` to its vertices); every polygon is
    scored at once for each offset (``_CentreScore``), so the loop runs over the few offsets.
    A centre may not buy a better angle with a sliver edge: it must keep at least half the
    polygon's worst edge ratio at the vertex average. A polygon whose angles are in bound there
    but whose edge ratio is below ``CENTRE_MIN_RATIO`` (a chord midpoint moved onto the curve
    next to the centre) is moved to a centre with that ratio, keeping its angles within
    ``bound``.
    """
    score = _CentreScore(face, v, m1, m0)
    worst, ratio = score(base[score.faces])
    limit = math.cos(math.radians(45.0)) + 1e-12
    sliver = (worst <= limit) & (ratio < tol.CENTRE_MIN_RATIO)
    todo = (worst > limit) | sliver
    if only is not None:
        todo &= only[score.faces]
    out = base.copy()
    if not todo.any():
        return out
    faces = score.faces[todo]
    score = score.subset(faces)
    best, best_worst = base[faces].copy(), worst[todo]
    # A polygon whose angles are in bound but whose edges are a sliver at the vertex average
    # takes the first centre with edge ratio CENTRE_MIN_RATIO whose angles stay within the
    # variant's [bound, 180° − bound], then the best angles at that ratio; the others, the best
    # angles at half their ratio at the vertex average.
    sliver = sliver[todo]
    floor = np.where(sliver, tol.CENTRE_MIN_RATIO, 0.5 * ratio[todo])
    feasible = ~sliver
    allowed = math.cos(math.radians(bound)) + 1e-12
    size = np.add.reduceat(np.hypot(*(score.v - best[score.slot]).T), score.starts)
    size /= np.diff(np.r_[score.starts, len(score.face)])
    for step, reach in rounds:
        centre = best.copy()
        for i in range(-reach, reach + 1):
            for j in range(-reach, reach + 1):
                if i == 0 and j == 0:
                    continue
                cand = centre + (step * size)[:, None] * np.array([i, j], dtype=np.float64)
                w, r = score(cand)
                fixes = ~feasible & (w <= allowed)
                better = ((w < best_worst - 1e-12) | fixes) & (r >= floor)
                best[better] = cand[better]
                best_worst[better] = w[better]
                feasible |= better
    out[faces] = best
    return out
