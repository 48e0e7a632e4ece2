"""Local refinement: zones of finer cells where the curves need them, and the transitions.

The paper refines the quadtree until every cut is resolved, and its constraint C1 (notes B) keeps
every midpoint-subdivided cell at one level, so its refinement is global along the boundary.
Here the cells of depth d (cell size s / 2**d) that hold an unresolved place are *refined*:
they, and the cells around them, are cut at depth d + 1 instead (``Zones``). Each depth is cut on
its own lattice, which nests in the finest one; where depth d meets depth d + 1 the two cuts
must conform, which takes three rules (docs/design.md section 6):

1. *Pinned corners.* The finer cut's corners on the zone's border are not repelled: a coarse
   lattice corner keeps the coarse cut's position, the middle M of a coarse side sits exactly
   between that side's two (moved) ends. The two cuts then see the same straight sides, so a
   curve crosses a border side at the same point in both (``matched_nodes`` gives them one key).
2. *Subdivided on both sides.* Every cell beside the border is subdivided, on either side
   (``CutZone.forced``), so every border side has subdivided polygons on both of its sides.
3. *Templates on the coarse quads.* On the coarse side, M is the midpoint node of the piece of
   the border side that holds it (``cut`` with ``CutZone.transition_sides``); on the fine side,
   the two fine pieces have their own midpoints, which would hang on the coarse quads. The two
   coarse quads that meet at M (``[v, M, c, m]`` and ``[v', m', c, M]``, with c the polygon's
   centre) are each split by the two-refinement template for two adjacent split sides (notes D):
   the border half-side at its fine midpoint, the shared edge M–c at its middle. Both quads then
   have two adjacent split sides (four where a quad has M on two sides), so no parity problem
   remains and the result is conforming (``transition_quads``). A cut quad is far from the
   square the template is drawn for, so each template's centre is placed where its pieces'
   worst angle is best (``_best_centres``), and the pipeline holds the quads beside a border to
   the bounds the same quads keep elsewhere (``tolerances.transition_bounds``): where they miss
   them, the zone grows outwards, to where the curves are calmer.

Zones nest with a margin: every cell within two cells of a refined cell is itself at that depth
or deeper, so depths that are two apart never touch and the forced rings on either side of a
border never coincide.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely

from .keys import NONGRID, cell_keys, cells_around, dilate, grid_key, key_cells, pack
from .templates import TEMPLATES

#: Cells within this many cells of a refined cell are refined with it (a refined place is
#: resolved with some room around it), and the margin that keeps zones nested.
ZONE_RING = 2

#: Where depth d meets depth d + 1, nodes of the two cuts that lie within this many finest cell
#: sizes of each other are one node (a crossing computed on a coarse side and on its fine half
#: differs in the last bits only).
SAME_NODE = 1e-9

_SIDES = ((0, -1), (1, 0), (0, 1), (-1, 0))  # S, E, N, W neighbours


def _dilated(keys: np.ndarray, ring: int) -> np.ndarray:
    """Keys of every cell within ``ring`` (Chebyshev) of the cells ``keys``."""
    if len(keys) == 0:
        return keys
    return dilate(key_cells(keys), ring, np.iinfo(np.int32).max)


@dataclass(frozen=True)
class CutZone:
    """What the cut at one depth may do (``cut.cut``'s ``zone``).

    ``allowed(cells (k, 2)) -> (k,) bool``: the cells this depth meshes; ``forced``: keys of
    cells it subdivides even when they are neither cut nor deformed (beside a border);
    ``transition_sides``: doubled-lattice keys of its sides with finer cells across.
    """

    allowed: object
    forced: np.ndarray
    transition_sides: np.ndarray


@dataclass(frozen=True)
class Zones:
    """``refined[d]``: sorted keys of the depth-d cells that are cut at depth d + 1 instead."""

    refined: tuple = ()

    @property
    def depths(self) -> int:
        return len(self.refined) + 1

    def refined_at(self, d: int) -> np.ndarray:
        """Sorted keys of the depth-d cells cut at depth d + 1 (none past the finest)."""
        return self.refined[d] if d < len(self.refined) else np.zeros(0, np.int64)

    def signature(self, d: int) -> tuple:
        """What the cut at depth d depends on, besides the coarser depths' cuts."""
        above = self.refined_at(d - 1).tobytes() if d else b""
        return (above, self.refined_at(d).tobytes())

    def in_region(self, d: int, cells: np.ndarray) -> np.ndarray:
        """``(k,) bool``: depth-d cells inside the area meshed at depth d or deeper."""
        cells = np.asarray(cells, np.int64).reshape(-1, 2)
        if d == 0:
            return np.ones(len(cells), bool)
        return np.isin(pack(cells[:, 0] >> 1, cells[:, 1] >> 1), self.refined_at(d - 1))

    def active(self, d: int, cells: np.ndarray) -> np.ndarray:
        """``(k,) bool``: depth-d cells meshed at depth d."""
        cells = np.asarray(cells, np.int64).reshape(-1, 2)
        return self.in_region(d, cells) & ~np.isin(cell_keys(cells), self.refined_at(d))

    def depth_at(self, cells_finest: np.ndarray, finest: int) -> np.ndarray:
        """``(k,)``: the depth that meshes each finest-depth cell."""
        cells_finest = np.asarray(cells_finest, np.int64).reshape(-1, 2)
        out = np.zeros(len(cells_finest), np.int64)
        for d in range(1, min(self.depths, finest + 1)):
            shift = finest - d
            here = self.in_region(d, cells_finest >> shift)
            out[here] = d
        return out

    def cut_zone(self, d: int) -> CutZone:
        refined = self.refined_at(d)
        forced, sides = [], []
        # Outer ring: this depth's cells beside its refined cells, and the sides between.
        rc = key_cells(refined)
        for ox, oy in _SIDES:
            nb = rc + (ox, oy)
            ok = self.active(d, nb)
            forced.append(cell_keys(nb[ok]))
            x2, y2 = 2 * rc[ok, 0] + 1 + ox, 2 * rc[ok, 1] + 1 + oy
            sides.append(grid_key(x2, y2))
        # Inner ring: this depth's cells beside the coarser depth's cells.
        if d >= 1:
            inner = self._border_cells(d)
            forced.append(cell_keys(inner[self.active(d, inner)]))

        def allowed(cells, d=d):
            return self.active(d, cells)

        return CutZone(
            allowed=allowed,
            forced=np.unique(np.concatenate(forced)) if forced else np.zeros(0, np.int64),
            transition_sides=np.unique(np.concatenate(sides)) if sides else np.zeros(0, np.int64),
        )

    def _border_cells(self, d: int) -> np.ndarray:
        """``(k, 2)``: depth-d cells of the region beside a cell outside it."""
        parents = key_cells(self.refined_at(d - 1))
        kids = np.concatenate([2 * parents + (a, b) for a in (0, 1) for b in (0, 1)])
        border = np.zeros(len(kids), bool)
        for ox, oy in _SIDES:
            border |= ~self.in_region(d, kids + (ox, oy))
        return kids[border]

    def border_corners(self, d: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The depth-d lattice corners on the border with depth d − 1: ``(k, 2)`` corners and,
        per corner, the two depth-(d − 1) lattice corners whose middle it is (the same one
        twice for a coarse corner)."""
        rc = key_cells(self.refined_at(d - 1))
        ends_a, ends_b = [], []
        for ox, oy in _SIDES:
            nb = rc + (ox, oy)
            out = ~np.isin(cell_keys(nb), self.refined_at(d - 1))
            c = rc[out]
            # The side of c facing (ox, oy), as its two lattice corners.
            if (ox, oy) == (0, -1):
                a, b = c, c + (1, 0)
            elif (ox, oy) == (1, 0):
                a, b = c + (1, 0), c + (1, 1)
            elif (ox, oy) == (0, 1):
                a, b = c + (0, 1), c + (1, 1)
            else:
                a, b = c, c + (0, 1)
            ends_a.append(a)
            ends_b.append(b)
        a = np.concatenate(ends_a)
        b = np.concatenate(ends_b)
        corner = np.concatenate([2 * a, a + b, 2 * b])
        pa = np.concatenate([a, a, b])
        pb = np.concatenate([a, b, b])
        _, first = np.unique(cell_keys(corner), return_index=True)
        return corner[first], pa[first], pb[first]

    def refine(self, d: int, cells: np.ndarray, ring: int = ZONE_RING) -> Zones:
        """Zones with the depth-d ``cells (k, 2)`` and the cells within ``ring`` of them
        refined."""
        cells = np.asarray(cells, np.int64).reshape(-1, 2)
        add = _dilated(cell_keys(cells), ring)
        add = add[self.active(d, key_cells(add))]
        refined = [*self.refined] + [np.zeros(0, np.int64)] * (d + 1 - len(self.refined))
        refined[d] = np.union1d(refined[d], add)
        # Nesting: every cell within ZONE_RING of a refined cell is in the region of its depth.
        for e in range(len(refined) - 1, 0, -1):
            need = key_cells(_dilated(refined[e], ZONE_RING))
            refined[e - 1] = np.union1d(refined[e - 1], cell_keys(need >> 1))
        while refined and len(refined[-1]) == 0:
            refined.pop()
        return Zones(tuple(refined))

    def same_as(self, other: Zones) -> bool:
        """Whether ``other`` refines the same cells."""
        return len(self.refined) == len(other.refined) and all(
            np.array_equal(a, b) for a, b in zip(self.refined, other.refined)
        )

    def near_border(self, d: int, cells: np.ndarray) -> np.ndarray:
        """``(k,) bool``: depth-d cells within ZONE_RING cells of the coarser depth's cells."""
        cells = np.asarray(cells, np.int64).reshape(-1, 2)
        if d == 0:
            return np.zeros(len(cells), bool)
        around = cells_around(cells, ZONE_RING)
        inside = self.in_region(d, around).reshape(len(cells), (2 * ZONE_RING + 1) ** 2)
        return ~inside.all(axis=1)


def matched_nodes(fine_keys, fine_xy, coarse_keys, coarse_xy, eps):
    """Pairs of non-lattice nodes of two depths at one position: ``(fine, coarse)`` key arrays
    (each fine node at most once)."""
    f = fine_keys >= NONGRID
    c = coarse_keys >= NONGRID
    fk, fxy, ck, cxy = fine_keys[f], fine_xy[f], coarse_keys[c], coarse_xy[c]
    if len(fk) == 0 or len(ck) == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    tree = shapely.STRtree(shapely.points(cxy))
    i, j = tree.query(shapely.points(fxy), predicate="dwithin", distance=eps)
    _, first = np.unique(i, return_index=True)
    return fk[i[first]], ck[j[first]]


def transition_quads(quads, middles, position, fine_nodes, eps, key_base):
    """Split the coarse quads that meet at a border side's middle (rule 3 of the module).

    ``quads (q, 4)`` coarse subdivision quads ``[v, m_i, c, m_{i-1}]`` (node keys); ``middles``
    the keys of the border sides' middles; ``position(keys) -> (k, 2)``; ``fine_nodes`` the
    finer depth's ``(keys, xy)``, which hold the midpoint of each border half-side. Returns
    ``(which, new_quads, parent, new_keys, new_xy, missing)``: the indices of the quads
    replaced, their template quads and the index (into ``which``) each comes from, the new
    nodes (edge middles and quad centres, keys from ``key_base``), and the positions where a
    fine midpoint was not found (the cuts do not conform there).
    """
    at1 = np.isin(quads[:, 1], middles)
    at3 = np.isin(quads[:, 3], middles)
    which = np.flatnonzero(at1 | at3)
    z2 = np.zeros((0, 2))
    if len(which) == 0:
        z = np.zeros(0, np.int64)
        return which, np.zeros((0, 4), np.int64), z, z, z2, z2
    q = quads[which]
    a1, a3 = at1[which], at3[which]
    xy = position(q.reshape(-1)).reshape(-1, 4, 2)
    n = len(q)
    # Split nodes per side S (v–m_i), E (m_i–c), N (c–m_{i-1}), W (m_{i-1}–v); -1 = not split.
    split = np.full((n, 4), -1, np.int64)
    # Border half-sides: the fine midpoint at the middle of v–M.
    half = np.concatenate([(xy[a1, 0] + xy[a1, 1]) / 2, (xy[a3, 3] + xy[a3, 0]) / 2])
    fk, fxy = fine_nodes
    tree = shapely.STRtree(shapely.points(fxy))
    hi, hj = tree.query(shapely.points(half), predicate="dwithin", distance=eps)
    found = np.full(len(half), -1, np.int64)
    found[hi] = fk[hj]
    missing = half[found < 0]
    n1 = int(a1.sum())
    split[np.flatnonzero(a1), 0] = found[:n1]
    split[np.flatnonzero(a3), 3] = found[n1:]
    # Edges M–c: one new node per edge, shared by the two quads beside it.
    e_m = np.concatenate([q[a1, 1], q[a3, 3]])
    e_c = q[:, 2][np.concatenate([np.flatnonzero(a1), np.flatnonzero(a3)])]
    e_xy = np.concatenate([(xy[a1, 1] + xy[a1, 2]) / 2, (xy[a3, 3] + xy[a3, 2]) / 2])
    uniq, inv = np.unique(np.column_stack([e_m, e_c]), axis=0, return_inverse=True)
    inv = inv.ravel()
    edge_key = NONGRID + np.int64(key_base) + np.arange(len(uniq), dtype=np.int64)
    edge_xy = np.zeros((len(uniq), 2))
    edge_xy[inv] = e_xy
    split[np.flatnonzero(a1), 1] = edge_key[inv[:n1]]
    split[np.flatnonzero(a3), 2] = edge_key[inv[n1:]]
    centre_key = NONGRID + np.int64(key_base + len(uniq)) + np.arange(n, dtype=np.int64)
    # Local nodes of the templates: BL BR TR TL = v m_i c m_{i-1}, mS mE mN mW, C.
    local = np.column_stack([q, split, centre_key])
    bits = ((split >= 0) * np.array([1, 2, 4, 8])).sum(axis=1)
    local_xy = np.zeros((n, 9, 2))
    local_xy[:, :4] = xy
    local_xy[np.flatnonzero(a1), 4] = half[:n1]
    local_xy[np.flatnonzero(a3), 7] = half[n1:]
    local_xy[np.flatnonzero(a1), 5] = e_xy[:n1]
    local_xy[np.flatnonzero(a3), 6] = e_xy[n1:]
    centre_xy = _best_centres(local_xy, bits)
    new_quads, parent = [], []
    for pattern, pieces in TEMPLATES.items():
        sel = np.flatnonzero(bits == pattern)
        if len(sel) == 0:
            continue
        loc = np.asarray(pieces)
        new_quads.append(local[sel][:, loc].reshape(-1, 4))
        parent.append(np.repeat(sel, len(pieces)))
    assert np.isin(bits, list(TEMPLATES)).all(), "a transition quad has odd split sides"
    return (
        which,
        np.concatenate(new_quads),
        np.concatenate(parent),
        np.concatenate([edge_key, centre_key]),
        np.concatenate([edge_xy, centre_xy]),
        missing,
    )


#: Where the template's centre may go inside a transition quad, as bilinear coordinates: a
#: cut quad is far from the square the templates are drawn for, and its centre of mass can leave
#: a piece with a 10° corner (the strip of test_refinement) where another point keeps 27°.
_CENTRE_CANDIDATES = np.linspace(0.25, 0.75, 7)


def _best_centres(local_xy: np.ndarray, bits: np.ndarray) -> np.ndarray:
    """``(n, 2)``: per transition quad (local node positions ``(n, 9, 2)``, split pattern
    ``bits``), the template centre whose pieces have the best worst angle (smallest deviation
    from 90°), searched over ``_CENTRE_CANDIDATES`` squared."""
    u, v = np.meshgrid(_CENTRE_CANDIDATES, _CENTRE_CANDIDATES, indexing="ij")
    u, v = u.ravel(), v.ravel()
    p = local_xy[:, :4]
    cand = (
        ((1 - u) * (1 - v))[None, :, None] * p[:, None, 0]
        + (u * (1 - v))[None, :, None] * p[:, None, 1]
        + (u * v)[None, :, None] * p[:, None, 2]
        + ((1 - u) * v)[None, :, None] * p[:, None, 3]
    )  # (n, k, 2)
    best = p.mean(axis=1)
    for pattern, pieces in TEMPLATES.items():
        sel = np.flatnonzero(bits == pattern)
        if len(sel) == 0:
            continue
        xy = np.repeat(local_xy[sel][:, None], len(u), axis=1)  # (m, k, 9, 2)
        xy[:, :, 8] = cand[sel]
        corners = xy[:, :, np.asarray(pieces)]  # (m, k, pieces, 4, 2)
        e1 = np.roll(corners, -1, axis=3) - corners
        e0 = np.roll(corners, 1, axis=3) - corners
        turn = e1[..., 0] * e0[..., 1] - e1[..., 1] * e0[..., 0]  # > 0: convex, CCW
        cos = (e0 * e1).sum(-1) / (np.linalg.norm(e0, axis=-1) * np.linalg.norm(e1, axis=-1))
        ang = np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
        worst = np.abs(ang - 90.0).max(axis=(2, 3))
        worst[~(turn < 0).all(axis=(2, 3)) & ~(turn > 0).all(axis=(2, 3))] = np.inf
        best[sel] = cand[sel, worst.argmin(axis=1)]
    return best
