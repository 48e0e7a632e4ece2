"""Hanging-node removal: two-refinement templates with globally consistent pairing (paper 2.4).

Every quadtree leaf that is neither cut nor deformed (a *template leaf*) is an exact square. Each
of its four sides either carries a node at its midpoint ("split") or not. A square can be cut
into quads only if an even number of its sides are split, so the sides whose state is not forced
are chosen to make every leaf even — the "pairing" of the paper, solved exactly as a T-join
(docs/design.md sections 0 and 7):

======================================  =====================================================
across the side                          state
======================================  =====================================================
two half-size leaves                     split (their shared corner is the midpoint)
a same-size D leaf (subdivided)          split (its midpoint subdivision puts a node there)
a same-size template leaf                free; one variable shared by both leaves
a coarser leaf                           not split
nothing meshed (root border, outside)    free and *grounded*
======================================  =====================================================

1. adjacent odd leaves are paired across a free side, in rounds of mutual choices;
2. the remaining odd leaves are fixed on a BFS spanning forest of the free-side graph (with one
   extra "ground" vertex for grounded sides): processing the forest from the leaves up, a vertex
   that is still odd toggles the side to its parent. A component without ground holds an even
   number of odd leaves (2:1 balance and the C2 buffer guarantee it), so its root ends even.

The templates (square ``[0, s]²``, corners BL BR TR TL, side midpoints mS mE mN mW, centre C)::

    none            S+N (2 strips)     S+E (3 quads, marked corner BR)   all four
    TL------TR      TL---mN---TR       TL-----------TR                   TL---mN---TR
    |        |      |    |     |       | \\          |                  |    |     |
    |        |      |    |     |       |   \\        |                  mW---C----mE
    |        |      |    |     |       |     C-----mE                  |    |     |
    BL------BR      BL---mS---BR       BL----mS-----BR                   BL---mS---BR

and their rotations; all angles are in [45°, 135°] and all edges in [s/2, s·√2/2 … s].
Invariant handed on: the template quads and the subdivided polygons share every node on every
common side — no hanging node remains.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .geometry import components
from .keys import grid_key, pack
from .quadtree import Leaves

#: Local nodes and their doubled-lattice offsets (in units of half the leaf's width).
BL, BR, TR, TL, MS, ME, MN, MW, C = range(9)
NODE_OFFSET = np.array(
    [(0, 0), (2, 0), (2, 2), (0, 2), (1, 0), (2, 1), (1, 2), (0, 1), (1, 1)], dtype=np.int64
)
S_BIT, E_BIT, N_BIT, W_BIT = 1, 2, 4, 8

_BASE = {
    0: [(BL, BR, TR, TL)],
    S_BIT | N_BIT: [(BL, MS, MN, TL), (MS, BR, TR, MN)],
    S_BIT | E_BIT: [(BR, ME, C, MS), (ME, TR, TL, C), (C, TL, BL, MS)],
    15: [(BL, MS, C, MW), (MS, BR, ME, C), (C, ME, TR, MN), (MW, C, MN, TL)],
}
# Rotating the square by 90° counter-clockwise maps each local node to another.
_ROT_NODE = {BL: BR, BR: TR, TR: TL, TL: BL, MS: ME, ME: MN, MN: MW, MW: MS, C: C}


def _rot_bits(bits: int) -> int:
    return ((bits << 1) | (bits >> 3)) & 15


def _build_table() -> dict:
    table = {}
    for bits, quads in _BASE.items():
        b, q = bits, quads
        for _ in range(4):
            table.setdefault(b, q)
            b = _rot_bits(b)
            q = [tuple(_ROT_NODE[n] for n in quad) for quad in q]
    return table


#: Split-side pattern (S=1, E=2, N=4, W=8) → quads over local nodes; the 8 even patterns.
TEMPLATES = _build_table()


def _find_leaf(leaf_keys, leaf_level, levels, cx, cy):
    """Index of the leaf holding level-0 cell (cx, cy), or -1 (vectorised over the queries)."""
    out = np.full(len(cx), -1, dtype=np.int64)
    for k in range(levels + 1):
        lx, ly = (cx >> k) << k, (cy >> k) << k
        key = pack(lx, ly)
        pos = np.minimum(np.searchsorted(leaf_keys, key), len(leaf_keys) - 1)
        hit = (leaf_keys[pos] == key) & (leaf_level[pos] == k) & (out < 0)
        out[hit] = pos[hit]
    return out


class TemplateQuads(NamedTuple):
    """The template leaves' quads ``(q, 4)`` (doubled-lattice keys), their ``regions (q,)``
    and the pairing's statistics."""

    quads: np.ndarray
    regions: np.ndarray
    stats: dict


def template_quads(leaves: Leaves, levels: int, d_cells: np.ndarray, region_of) -> TemplateQuads:
    """Quads of every template leaf inside the domain, as doubled-lattice node keys ``(q, 4)``.

    ``d_cells`` are the packed lower-left corners (finest units) of the subdivided leaves, which
    must be leaves of ``leaves`` (at any level: local refinement); ``region_of(xy)`` gives the
    region holding each lattice-unit point (−1 outside). Returns the quads, their regions and
    statistics.
    """
    order = np.argsort(pack(leaves.ix, leaves.iy))
    ix, iy, lv = leaves.ix[order], leaves.iy[order], leaves.level[order]
    keys = pack(ix, iy)
    w = np.left_shift(np.int64(1), lv)
    is_d = np.isin(keys, d_cells)  # leaves tile the root: no two share a lower-left corner
    assert is_d.sum() == len(np.unique(d_cells)), "a subdivided cell is not a quadtree leaf"
    centre = np.column_stack([ix + w / 2, iy + w / 2])
    region = np.full(len(ix), -1, np.int64)
    cand = np.flatnonzero(~is_d)
    region[cand] = region_of(centre[cand])
    inside = region >= 0
    t = np.flatnonzero(inside)  # template leaves to mesh
    n = len(t)
    tx, ty, tl, tw = ix[t], iy[t], lv[t], w[t]

    # Probe the level-0 cell just across each side (S, E, N, W).
    probes = [(tx, ty - 1), (tx + tw, ty), (tx, ty + tw), (tx - 1, ty)]
    mids = [
        (2 * tx + tw, 2 * ty),
        (2 * (tx + tw), 2 * ty + tw),
        (2 * tx + tw, 2 * (ty + tw)),
        (2 * tx, 2 * ty + tw),
    ]
    forced = np.zeros((n, 4), bool)
    free = np.zeros((n, 4), bool)
    grounded = np.zeros((n, 4), bool)
    side_key = np.zeros((n, 4), np.int64)
    for s, (px, py) in enumerate(probes):
        nb = _find_leaf(keys, lv, levels, px, py)
        found = nb >= 0
        nb_level = np.where(found, lv[np.maximum(nb, 0)], -1)
        meshed = found & (inside[np.maximum(nb, 0)] | is_d[np.maximum(nb, 0)])
        finer = meshed & (nb_level < tl)
        same = meshed & (nb_level == tl)
        forced[:, s] = finer | (same & is_d[np.maximum(nb, 0)])
        free[:, s] = same & ~is_d[np.maximum(nb, 0)]
        grounded[:, s] = ~meshed
        side_key[:, s] = grid_key(*mids[s])
    chosen = _solve_parity(forced, free | grounded, grounded, side_key)
    bits = ((forced | chosen) * np.array([S_BIT, E_BIT, N_BIT, W_BIT])).sum(axis=1)
    assert np.all(np.isin(bits, list(TEMPLATES))), "a template leaf is left with odd parity"

    quads, regions = [], []
    for pattern, local in TEMPLATES.items():
        sel = np.flatnonzero(bits == pattern)
        if len(sel) == 0:
            continue
        regions.append(np.repeat(region[t][sel], len(local)))
        loc = np.asarray(local)  # (q, 4)
        ox = NODE_OFFSET[loc, 0][None, :, :] * tw[sel, None, None]
        oy = NODE_OFFSET[loc, 1][None, :, :] * tw[sel, None, None]
        X = 2 * tx[sel, None, None] + ox
        Y = 2 * ty[sel, None, None] + oy
        quads.append(grid_key(X, Y).reshape(-1, 4))
    quads = np.concatenate(quads) if quads else np.zeros((0, 4), np.int64)
    regions = np.concatenate(regions) if regions else np.zeros(0, np.int64)
    stats = {
        "template_leaves": int(n),
        "odd_before_pairing": int(((forced.sum(axis=1)) % 2).sum()),
        "toggled_sides": int(chosen.sum()),
    }
    return TemplateQuads(quads, regions, stats)


def _solve_parity(forced, free, grounded, side_key):
    """Choose free sides so that every leaf has an even number of split sides (a T-join)."""
    n = len(forced)
    odd = forced.sum(axis=1) % 2 == 1
    # Free-side graph: an edge per distinct free side key; grounded sides go to vertex n.
    li, si = np.nonzero(free)
    k = side_key[li, si]
    # Pair the two leaves sharing a side key.
    o = np.lexsort((li, k))
    k, li, si = k[o], li[o], si[o]
    uk, first, cnt = np.unique(k, return_index=True, return_counts=True)
    assert np.all(cnt <= 2), "a free side is shared by more than two leaves"
    eu = li[first]
    ev = np.where(cnt == 2, li[np.minimum(first + 1, len(li) - 1)], n)
    e_side0 = (li[first], si[first])
    e_side1 = (
        np.where(cnt == 2, li[np.minimum(first + 1, len(li) - 1)], -1),
        np.where(cnt == 2, si[np.minimum(first + 1, len(li) - 1)], -1),
    )
    m = len(uk)
    take = np.zeros(m, bool)
    parity = np.concatenate([odd, [False]]).astype(np.int64)

    # 1. Mutual pairing of adjacent odd leaves.
    for _ in range(6):
        cand = np.flatnonzero((ev < n) & (parity[eu] == 1) & (parity[ev] == 1) & ~take)
        if len(cand) == 0:
            break
        ends = np.concatenate([eu[cand], ev[cand]])
        edge = np.concatenate([cand, cand])
        pick = np.full(n + 1, m, np.int64)
        np.minimum.at(pick, ends, edge)
        mutual = cand[(pick[eu[cand]] == cand) & (pick[ev[cand]] == cand)]
        take[mutual] = True
        parity[eu[mutual]] ^= 1
        parity[ev[mutual]] ^= 1

    # 2. Spanning-forest T-join for the rest.
    if parity.any():
        take ^= _forest_tjoin(eu, ev, parity, n)
    chosen = np.zeros(forced.shape, bool)
    chosen[e_side0[0][take], e_side0[1][take]] = True
    two = take & (e_side1[0] >= 0)
    chosen[e_side1[0][two], e_side1[1][two]] = True
    return chosen


def _forest_tjoin(eu, ev, parity, n):
    """Edges of a BFS spanning forest whose toggling makes every vertex even (vertex n = ground)."""
    nv = n + 1
    m = len(eu)
    lab = components(eu, ev, nv)
    roots = np.flatnonzero(lab == np.arange(nv))
    ground_comp = lab[n]
    roots = np.where(roots == ground_comp, n, roots)
    # CSR adjacency.
    src = np.concatenate([eu, ev])
    dst = np.concatenate([ev, eu])
    eid = np.concatenate([np.arange(m), np.arange(m)])
    o = np.argsort(src, kind="stable")
    src, dst, eid = src[o], dst[o], eid[o]
    start = np.searchsorted(src, np.arange(nv))
    deg = np.bincount(src, minlength=nv)
    parent_edge = np.full(nv, -1, np.int64)
    parent = np.full(nv, -1, np.int64)
    visited = np.zeros(nv, bool)
    visited[roots] = True
    levels = [roots]
    frontier = roots
    while len(frontier):
        d = deg[frontier]
        rep = np.repeat(frontier, d)
        off = np.arange(d.sum()) - np.repeat(np.cumsum(d) - d, d)
        pos = start[rep] + off
        nb, ed = dst[pos], eid[pos]
        fresh = ~visited[nb]
        nb, ed, rep = nb[fresh], ed[fresh], rep[fresh]
        nb, first = np.unique(nb, return_index=True)
        parent[nb] = rep[first]
        parent_edge[nb] = ed[first]
        visited[nb] = True
        frontier = nb
        if len(nb):
            levels.append(nb)
    take = np.zeros(m, bool)
    par = parity.copy()
    for verts in reversed(levels[1:]):
        odd = verts[par[verts] == 1]
        if len(odd):
            take[parent_edge[odd]] = True
            par[odd] = 0
            np.bitwise_xor.at(par, parent[odd], 1)
    bad = par[:n] == 1
    assert not bad.any(), "hanging-node pairing failed: a component has an odd number of odd leaves"
    return take
