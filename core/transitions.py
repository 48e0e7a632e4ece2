"""Transitions: where a finer depth meets a coarser one, the two cuts made to conform (paper
2.4's templates, applied to subdivided quads; docs/design.md section 6, rule 3).

The nodes both cuts computed on a border get one key (``matched_nodes``). On the coarse side,
the middle M of a border side is a node of the coarse polygons; the fine side has a node in the
middle of each half, which would hang on the coarse quads. The two coarse quads meeting at M
are each split by the two-refinement template for two adjacent split sides: the border
half-side at its fine midpoint, the shared edge M–c at its middle (``transition_quads``). Both
quads then have two adjacent split sides, so the result is conforming.

Nothing here is trusted blindly: ``hanging_nodes`` finds any T-junction left, and
``transition_angle_conflicts`` the quads beside a border that miss the bounds the same quads
keep elsewhere (the zone then grows, ``zones.py``).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
import shapely

from . import tolerances as tol
from .conflicts import Attempt, Conflict, Reason
from .geometry import corner_angles
from .keys import NONGRID, KeyTable, dilate, key_cells, pack, unpack
from .mesh import CUT, DEFORMED, TEMPLATE, TRANSITION
from .quadtree import Grid
from .templates import TEMPLATES

if TYPE_CHECKING:
    from .level import LevelCut
    from .zonemap import Zones

#: Where depth d meets depth d + 1, nodes of the two cuts that lie within this many finest cell
#: sizes of each other are one node (a crossing computed on a coarse side and on its fine half
#: differs in the last bits only).
SAME_NODE = 1e-9


@dataclass(frozen=True)
class DepthQuads:
    """One depth's subdivision quads, on the finest depth's keys, with the nodes it placed.

    ``node_keys (n,)``, ``node_xy (n, 2)``: the cut's node positions; ``quads
    (q, 4)`` node keys, CCW; ``centre_keys``, ``centre_xy``: the polygon centres (and template
    nodes at a border); per quad ``regions``, ``cut`` (of a cut polygon) and ``templated`` (a
    template piece at a border); ``d_leaves``: packed lower-left corners (finest units) of the
    cells it subdivides.
    """

    node_keys: np.ndarray
    node_xy: np.ndarray
    quads: np.ndarray
    centre_keys: np.ndarray
    centre_xy: np.ndarray
    regions: np.ndarray
    cut: np.ndarray
    templated: np.ndarray
    d_leaves: np.ndarray

    @classmethod
    def joined(cls, parts: list[DepthQuads]) -> DepthQuads:
        """Every depth's quads and nodes in one."""
        return cls(
            *(np.concatenate([getattr(p, f) for p in parts]) for f in cls.__dataclass_fields__)
        )

    def origin(self) -> np.ndarray:
        """``(q,) int8``: the stage that made each quad (``mesh.CUT``, ``DEFORMED`` or
        ``TRANSITION``)."""
        return np.where(self.templated, TRANSITION, np.where(self.cut, CUT, DEFORMED))


class TransitionQuads(NamedTuple):
    """The coarse quads a border replaces (``which``, indices), their template pieces
    (``quads (t, 4)`` keys) and the index into ``which`` each comes from (``parent``), the new
    nodes (``keys``, ``xy``: edge middles and template centres), and the positions where a fine
    midpoint was not found (``missing (k, 2)``: the cuts do not conform there)."""

    which: np.ndarray
    quads: np.ndarray
    parent: np.ndarray
    keys: np.ndarray
    xy: np.ndarray
    missing: np.ndarray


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


def join_depths(
    coarse: DepthQuads, fine: DepthQuads, coarse_cut: LevelCut, finest: int, grid: Grid, offset
) -> Attempt:
    """Make depth d − 1 (``coarse``) and depth d (``fine``) conform along their border: the
    nodes both cuts made there get one key, and the coarse quads at the border sides' middles
    are templated. Returns ``(coarse, fine, next free key offset)``, or where they do not fit."""
    eps = SAME_NODE * grid.size
    fk, ck = matched_nodes(fine.node_keys, fine.node_xy, coarse.node_keys, coarse.node_xy, eps)
    if len(fk):
        joined = KeyTable(fk, ck)
        drop = np.isin(fine.node_keys, fk)
        fine = replace(
            fine,
            node_keys=fine.node_keys[~drop],
            node_xy=fine.node_xy[~drop],
            quads=joined.get(fine.quads, fine.quads),
        )
    middles = key_scaler(finest - coarse_cut.depth, 0)(coarse_cut.zone.transition_sides)
    position = positions_of(grid, coarse, fine)
    t = transition_quads(
        coarse.quads, middles, position, (fine.node_keys, fine.node_xy), eps, offset
    )
    if len(t.missing):
        return Attempt.failed(Conflict(Reason.NOT_CONFORMING, t.missing))
    keep = np.ones(len(coarse.quads), bool)
    keep[t.which] = False
    src = np.concatenate([np.flatnonzero(keep), t.which[t.parent]])
    coarse = replace(
        coarse,
        quads=np.concatenate([coarse.quads[keep], t.quads]),
        regions=coarse.regions[src],
        cut=coarse.cut[src],
        templated=np.concatenate([coarse.templated[keep], np.ones(len(t.quads), bool)]),
        centre_keys=np.concatenate([coarse.centre_keys, t.keys]),
        centre_xy=np.concatenate([coarse.centre_xy, t.xy]),
    )
    return Attempt.made((coarse, fine, offset + np.int64(len(t.keys))))


def key_scaler(halvings: int, offset: np.int64):
    """Keys of a depth ``halvings`` coarser than the finest, on the finest depth's keys: a
    doubled-lattice key scaled by 2**halvings, any other key moved up by ``offset`` (so that
    the depths never share one)."""
    scale = np.int64(1) << np.int64(halvings)

    def on_finest(keys):
        keys = np.asarray(keys, np.int64)
        kx, ky = unpack(keys)
        return np.where(keys < NONGRID, pack(kx * scale, ky * scale), keys + offset)

    return on_finest


def positions_of(grid: Grid, *parts: DepthQuads):
    """``position(keys) -> (k, 2)`` over the nodes of ``parts`` (finest keys), lattice keys
    elsewhere at their lattice position."""
    k = np.concatenate([getattr(p, f) for p in parts for f in ("node_keys", "centre_keys")])
    xy = np.concatenate([getattr(p, f) for p in parts for f in ("node_xy", "centre_xy")])
    table = KeyTable(k, xy)

    def position(keys):
        lattice = keys < NONGRID
        out = np.empty((len(keys), 2))
        x2, y2 = unpack(keys[lattice])
        out[lattice] = grid.origin + np.column_stack([x2, y2]) * (grid.size / 2.0)
        pos, hit = table.find(keys)
        out[hit] = table.values[pos[hit]]
        assert (hit | lattice).all(), "a node has no position"
        return out

    return position


def transition_quads(quads, middles, position, fine_nodes, eps, key_base) -> TransitionQuads:
    """Split the coarse quads that meet at a border side's middle (the module docstring).

    ``quads (q, 4)`` coarse subdivision quads ``[v, m_i, c, m_{i-1}]`` (node keys); ``middles``
    the keys of the border sides' middles; ``position(keys) -> (k, 2)``; ``fine_nodes`` the
    finer depth's ``(keys, xy)``, which hold the midpoint of each border half-side. New keys
    start at ``key_base``.
    """
    at1 = np.isin(quads[:, 1], middles)
    at3 = np.isin(quads[:, 3], middles)
    which = np.flatnonzero(at1 | at3)
    z2 = np.zeros((0, 2))
    if len(which) == 0:
        z = np.zeros(0, np.int64)
        return TransitionQuads(which, np.zeros((0, 4), np.int64), z, z, z2, z2)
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
    if len(missing):
        # The cuts do not conform there: the caller refines (no template has odd sides).
        z = np.zeros(0, np.int64)
        return TransitionQuads(which, np.zeros((0, 4), np.int64), z, z, z2, missing)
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
    return TransitionQuads(
        which,
        np.concatenate(new_quads),
        np.concatenate(parent),
        np.concatenate([edge_key, centre_key]),
        np.concatenate([edge_xy, centre_xy]),
        missing,
    )


#: Where the template's centre may go inside a transition quad, as bilinear coordinates: a
#: cut quad is far from the square the templates are drawn for, and its centre of mass can leave
#: a piece with a corner far below the cut quads' bound where another point keeps it.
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


def hanging_nodes(vertices, edges, eps) -> np.ndarray:
    """Positions of vertices that lie inside one of the ``edges`` used by one quad only (a
    T-junction)."""
    if len(edges) == 0:
        return np.zeros((0, 2))
    lines = shapely.linestrings(np.stack([vertices[edges[:, 0]], vertices[edges[:, 1]]], axis=1))
    on = np.unique(edges)
    vi, ei = shapely.STRtree(lines).query(
        shapely.points(vertices[on]), predicate="dwithin", distance=eps
    )
    v = on[vi]
    inside = (v != edges[ei, 0]) & (v != edges[ei, 1])
    return vertices[np.unique(v[inside])]


def transition_angle_conflicts(
    base: Grid, zones: Zones, vertices, quads, origin, delta: float, quality: str = "paper"
) -> Attempt[None]:
    """Where two depths meet, the quads of the cells on either side of the border must keep
    the angles the same quads have elsewhere (``tol.transition_bounds``); where they do not,
    a ``TRANSITION_ANGLE`` conflict at their centres, at the finer depth (each border's its
    own: ``Conflict.depth``), so that the zone grows outwards there (to where the curves are
    calmer) or, past ``ZONE_SHARE`` of its band, its whole band refines as without zones."""
    corners = vertices[quads]
    centre = corners.mean(axis=1)
    ang = corner_angles(corners)
    bounds = tol.transition_bounds(delta, quality)
    lo, hi = np.array([bounds[o] for o in (CUT, DEFORMED, TEMPLATE, TRANSITION)])[origin].T
    bad = (ang.min(axis=1) < lo - 1e-9) | (ang.max(axis=1) > hi + 1e-9)
    if not bad.any():
        return Attempt.made(None)
    conflicts = []
    for e in range(1, zones.depths):
        coarse = base.halved(e - 1)
        refined = zones.refined[e - 1]
        outside = dilate(key_cells(refined), 1, coarse.n)
        outside = outside[~np.isin(outside, refined)]
        inside = dilate(key_cells(outside), 1, coarse.n)
        ring = np.union1d(outside, inside[np.isin(inside, refined)])
        cells = coarse.cell_of(centre[bad])
        here = np.isin(pack(cells[:, 0], cells[:, 1]), ring)
        if here.any():
            conflicts.append(Conflict(Reason.TRANSITION_ANGLE, centre[bad][here], depth=e))
    if not conflicts:
        return Attempt.made(None)
    # Every border at once: each one found alone cost a round (recut and assembly) of its own.
    return Attempt.failed(*conflicts, depth=conflicts[0].depth)
