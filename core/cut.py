"""Cut: intersect the repelled grid with the curves into 3–6-sided polygons (paper 2.3).

Works on the level-0 cells near the curves (every cell the curves can reach after repelling).

1. **Crossings.** Each moved cell side ``A → B`` is intersected with the curve segments. A curve
   vertex counts as lying on the left of a side line when its orientation is ``≥ 0``, so a curve
   passing exactly through a side line is counted once, and a curve that only touches a side
   gives two crossings at one point (a zero-depth excursion, dropped in step 2). This step is
   ``side_crossings``, reusable: ``preview_crossings`` builds the crossing table from it alone
   (the paper variant measures its cut corners there before cutting, pipeline).
2. **Chords.** Along each loop, the *nodes* are its crossings and its sharp vertices (turning
   more than ``sharp_angle``), in curve order. Between two consecutive nodes the curve lies in
   one cell and is replaced by the straight **chord** between them, so every boundary vertex of
   the mesh lies exactly on the input. Shallow excursions (the curve leaves a cell and returns
   through the same side) are dropped. The cut is *resolved* when no chord deviates from its
   curve piece by more than ``MAX_CHORD_DEVIATION``, chords in a cell do not cross, chords keep
   clear of cell corners, and sharp vertices keep clear of cell sides; anything else is a
   *conflict* returned to the pipeline, which refines.
3. **Stars (Fig. 6).** Every kept vertex and isolated point first splits its cell: *spokes*
   run from it to the sides of its cell that lie in a wide meshed wedge, each ending at the
   star's projection pulled a little towards it (``_spokes``). An isolated point gets four, a
   hanging curve's free end three or so; the cells across get a convex bulge and are subdivided.
4. **Polygons.** The cell sides (split at crossings and spoke ends), the chords and the spokes
   form a planar graph. Its faces are found with half-edges (the next half-edge is the
   clockwise neighbour of the twin at the head vertex), all vectorised. A meshed polygon with a
   reflex corner, or a kept vertex wider than ``MAX_FEATURE_WEDGE``, is split by the diagonal
   whose smallest new angle is largest, and the faces are found again, so every polygon is
   convex. A face inside one D cell is a polygon; its region is the one its chords give, or, if
   it touches no chord, the region holding its vertex average.

Invariant handed on: the polygons inside the domain tile it (up to chord error), each is convex
and counter-clockwise, and two polygons sharing a side segment, chord or diagonal use the same
two end nodes — so midpoint subdivision keyed by those nodes is conforming.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, fields

import numpy as np
import shapely

from . import tolerances as tol
from .geometry import closest_on_segments, cross2
from .keys import NONGRID, grid_key, pack, unpack
from .quadtree import Grid

#: Region label of a half-edge that does not know the region on its left (a cell side).
UNKNOWN = -2


# Why a cut is not resolved at a cell size (the pipeline refines, and names the first one).
CLOSE_CURVES = "two curve pieces are closer than the cell size"
TIGHT_BEND = "a curve bends too tightly for the cell size"
CROWDED_FEATURE = "sharp corners are too close to each other or to other curves"
LOOP_IN_CELL = "a loop is smaller than a cell"
EXCURSION = "a curve dips in and out of a cell through one side"
NUMERIC = "the curve crossings are numerically ambiguous"
OTHER_BAND = "curves meshed at two cell sizes come too close"
CHORD_NEAR_CORNER = "a chord across a bend passes too close to a cell corner"


@dataclass(frozen=True)
class Polygons:
    """The cut polygons inside the domain as half-edges, ready for midpoint subdivision.

    Each half-edge ``h`` runs ``tail[h] → head[h]`` (node keys) counter-clockwise around polygon
    ``face[h]``; ``nxt[h]`` is the next half-edge of the same polygon; ``mid[h]`` is the key of
    the node that subdivides its edge (shared by the twin in the neighbouring polygon).
    ``node_keys``/``node_xy`` give positions of every key used (``(n,)``, ``(n, 2)``); a chord's
    midpoint is placed on the curve, and ``chord_mid_keys``/``chord_mid_plain`` give the straight
    midpoints to fall back on where the curved one would make a quad non-convex.
    ``face_cut (n_faces,)`` tells which polygons touch a chord (cut) rather than being a whole
    deformed cell; ``face_region (n_faces,)`` is each polygon's region. ``d_cells`` are the packed keys of the level-0 cells meshed by subdivision (D);
    ``conflicts`` lists ``(reason, (c, 2) positions)`` where the cut is not resolved at this
    cell size (empty when it is); ``retry_segments (r, 2, 2)`` are chords that pass too close to
    a cell corner: repelling the corners from them too, at the same size, usually resolves it.
    """

    tail: np.ndarray
    head: np.ndarray
    nxt: np.ndarray
    face: np.ndarray
    mid: np.ndarray
    n_faces: int
    face_cut: np.ndarray
    face_region: np.ndarray
    node_keys: np.ndarray
    node_xy: np.ndarray
    chord_mid_keys: np.ndarray
    chord_mid_plain: np.ndarray
    d_cells: np.ndarray
    conflicts: list
    retry_segments: np.ndarray
    crossings: dict | None = None


def _side_arrays(cells: np.ndarray):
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


def cut(
    grid: Grid,
    cells: np.ndarray,
    moved_keys: np.ndarray,
    moved_xy: np.ndarray,
    curves,
    feature: np.ndarray,
    tree: shapely.STRtree,
    region_of,
    points: np.ndarray | None = None,
    chains: np.ndarray | None = None,
    pre: SideCrossings | None = None,
    zone=None,
) -> Polygons:
    """Cut the level-0 ``cells (k, 2)`` near the curves; see the module docstring.

    ``moved_keys``/``moved_xy`` are the repelled lattice corners (packed lattice keys in finest
    units); ``curves`` the chains as flat arrays (``pipeline._Curves``: segments in curve order,
    vertex parameters, left/right regions); ``feature (V,) bool`` the vertices kept exactly;
    ``region_of(xy)`` the region holding each point (−1 outside); ``points (p, 2)`` the
    isolated points, which with the free ends of hanging curves are split as in Fig. 6.
    ``chains (n_chains,) bool`` are the chains this cut meshes (default all): the others lie
    in other bands (local refinement, ``pipeline``), so a closed one that crosses none of these
    cells is not a loop inside a cell, and one that crosses a side fails the cut
    (``OTHER_BAND``: the bands are too close to have two sizes). ``pre`` is step 1 already
    done (``side_crossings`` of the same corners; its cells replace ``cells``), to be reused.
    ``zone`` (``refine.CutZone``, local refinement) says which cells this cut may mesh, which
    it must subdivide although they are neither cut nor deformed, and on which sides the
    middle is a node of the polygons; with it, curves may leave into another depth's cells.
    """
    starts, ends, loop_id, closed = curves.starts, curves.ends, curves.chain, curves.closed
    meshed_loop = closed if chains is None else closed & chains
    s = grid.size
    conflicts: list[tuple] = []
    retry = np.zeros((0, 2, 2))

    if pre is None:
        pre = side_crossings(grid, cells, moved_keys, moved_xy, curves, tree)
    moved_keys, moved_xy = pre.moved_keys, pre.moved_xy
    corner_xy = pre.corner_xy
    side_key, side_a, side_b = pre.side_key, pre.side_a, pre.side_b
    side_left, side_right, a_xy, b_xy = pre.side_left, pre.side_right, pre.a_xy, pre.b_xy
    si, gj, u, cx = pre.si, pre.gj, pre.u, pre.cx
    A, B, P, Q = a_xy[si], b_xy[si], starts[gj], ends[gj]

    # ---- 1. crossings (side_crossings) ----------------------------------------------------
    if zone is None and chains is not None and not chains[loop_id[gj]].all():
        # A curve of another band reaches these cells: the bands are too close for two sizes.
        return _failed([(OTHER_BAND, cx[~chains[loop_id[gj]]])])
    e = B - A
    t = np.einsum("ij,ij->i", cx - A, e) / np.einsum("ij,ij->i", e, e)
    enters_left = cross2(e, Q - P) > 0
    entered = np.where(enters_left[:, None], side_left[si], side_right[si])
    exited = np.where(enters_left[:, None], side_right[si], side_left[si])

    # ---- 2. nodes along each chain: crossings and kept vertices, in curve order ----------
    fidx = np.flatnonzero(feature)
    n_cross, n_feat = len(si), len(fidx)
    nodes = _Nodes(
        param=np.concatenate([gj + u, curves.param[fidx]]),
        loop=np.concatenate([loop_id[gj], curves.vchain[fidx]]),
        is_cross=np.concatenate([np.ones(n_cross, bool), np.zeros(n_feat, bool)]),
        xy=np.concatenate([cx, curves.xy[fidx]]),
        side=np.concatenate([si, np.full(n_feat, -1)]),
        t=np.concatenate([t, np.zeros(n_feat)]),
        entered=np.concatenate([entered, np.zeros((n_feat, 2), np.int64)]),
        exited=np.concatenate([exited, np.zeros((n_feat, 2), np.int64)]),
        group=np.concatenate([np.full(n_cross, -1), curves.junction[fidx]]),
        vertex=np.concatenate([np.full(n_cross, -1), fidx]),
    )
    nodes = nodes.take(np.lexsort((nodes.param, nodes.loop)))

    n_loops = len(closed)
    loop_first_seg = np.searchsorted(loop_id, np.arange(n_loops))
    seg_counts = np.bincount(loop_id, minlength=n_loops)
    crossings_per_loop = np.bincount(nodes.loop[nodes.is_cross], minlength=n_loops)
    for lp_i in np.flatnonzero((crossings_per_loop == 0) & meshed_loop):
        conflicts.append((LOOP_IN_CELL, starts[loop_first_seg[lp_i]][None, :]))
    nodes = nodes.take((crossings_per_loop[nodes.loop] > 0) | ~closed[nodes.loop])

    # Drop shallow same-side excursions, repeatedly (dropping one pair can expose another).
    for _ in range(64):
        nxt = _next_in_chain(nodes.loop, closed)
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
        depth = _excursion_depth(idx, nxt, nodes, starts, loop_first_seg, seg_counts, a_xy, b_xy)
        shallow = depth <= tol.MAX_DROPPED_EXCURSION * s
        if not shallow.any():
            conflicts.append((EXCURSION, nodes.xy[idx[~shallow]]))
            break
        # Drop non-overlapping pairs only (a node may start one pair and end another).
        drop = np.zeros(len(nxt), bool)
        for k in idx[shallow]:
            if not drop[k] and not drop[nxt[k]]:
                drop[k] = drop[nxt[k]] = True
        nodes = nodes.take(~drop)
        counts = np.bincount(nodes.loop[nodes.is_cross], minlength=n_loops)
        for lp_i in np.flatnonzero((counts == 0) & (crossings_per_loop > 0) & meshed_loop):
            conflicts.append((LOOP_IN_CELL, starts[loop_first_seg[lp_i]][None, :]))
        nodes = nodes.take((counts[nodes.loop] > 0) | ~closed[nodes.loop])
        crossings_per_loop = counts

    node_param, node_loop, node_is_cross, node_xy = (
        nodes.param,
        nodes.loop,
        nodes.is_cross,
        nodes.xy,
    )
    node_side, node_t = nodes.side, nodes.t
    node_kept = nodes.vertex >= 0
    n_nodes = len(node_param)
    nxt = _next_in_chain(node_loop, closed)
    node_cell = _cells_after(nodes, closed, lambda xy: _locate(grid, xy, corner_xy))
    # Consistency: a crossing leaves the cell the curve was in.
    prev = np.arange(n_nodes)
    has_next = nxt != np.arange(n_nodes)
    prev[nxt[has_next]] = np.flatnonzero(has_next)
    bad = node_is_cross & np.any(nodes.exited != node_cell[prev], axis=1)
    if zone is not None:
        # Between leaving this depth's cells and coming back the curve is not ours; an open
        # chain whose end lies at another depth starts here with a crossing.
        has_prev = np.zeros(n_nodes, bool)
        has_prev[nxt[has_next]] = True
        bad &= zone.allowed(node_cell[prev]) & has_prev
    if bad.any():
        conflicts.append((NUMERIC, node_xy[bad]))
    if np.any(node_cell[:, 0] == np.iinfo(np.int64).min):
        conflicts.append((NUMERIC, node_xy[node_cell[:, 0] == np.iinfo(np.int64).min]))
        return _failed(conflicts, retry)

    # ---- chords: node → next node of its chain -------------------------------------------
    ch_a = np.flatnonzero(has_next)
    ch_b = nxt[ch_a]
    ch_chain = node_loop[ch_a]
    ch_cell = node_cell[ch_a]
    if zone is not None:  # chords in another depth's cells are that depth's
        mine = zone.allowed(ch_cell)
        ch_a, ch_b, ch_chain, ch_cell = ch_a[mine], ch_b[mine], ch_chain[mine], ch_cell[mine]
    ch_cell_key = pack(ch_cell[:, 0], ch_cell[:, 1])
    pa, pb = node_xy[ch_a], node_xy[ch_b]
    # Nodes of a junction (one per chain end meeting there) share one key.
    rep = np.arange(n_nodes)
    grouped = np.flatnonzero(nodes.group >= 0)
    if len(grouped):
        first = np.full(int(nodes.group.max()) + 1, n_nodes)
        np.minimum.at(first, nodes.group[grouped], grouped)
        rep[grouped] = first[nodes.group[grouped]]
    node_key = NONGRID + rep.astype(np.int64)

    # Deviation of the curve from its chords.
    dev_conf = _chord_deviation(
        node_param, node_loop, ch_a, ch_b, pa, pb, starts, loop_first_seg, seg_counts, s
    )
    if len(dev_conf):
        conflicts.append((TIGHT_BEND, dev_conf))

    # Chords in one cell must not cross, nor pass closer than MIN_CHORD_GAP (a strip between
    # two curves thinner than that would be cut into slivers: refine instead). Near a kept
    # vertex the gap is the input's own angle (a wedge at its apex narrows at every scale), so
    # there only crossing counts.
    if len(ch_a):
        chord_lines = shapely.linestrings(np.stack([pa, pb], axis=1))
        ctree = shapely.STRtree(chord_lines)
        x1, x2 = ctree.query(chord_lines, predicate="dwithin", distance=tol.MIN_CHORD_GAP * s)
        m = (x1 < x2) & (ch_cell_key[x1] == ch_cell_key[x2])
        x1, x2 = x1[m], x2[m]
        ka1, kb1, ka2, kb2 = (
            node_key[ch_a[x1]],
            node_key[ch_b[x1]],
            node_key[ch_a[x2]],
            node_key[ch_b[x2]],
        )
        share = (kb1 == ka2) | (ka1 == kb2) | (ka1 == ka2) | (kb1 == kb2)
        x1, x2 = x1[~share], x2[~share]
        apex = np.concatenate(
            [
                node_xy[node_kept],
                np.zeros((0, 2)) if points is None else np.reshape(points, (-1, 2)),
            ]
        )
        if len(x1) and len(apex):
            near_apex = np.zeros(len(ch_a), bool)
            hit, _ = shapely.STRtree(shapely.points(apex)).query(
                chord_lines, predicate="dwithin", distance=tol.CHORD_GAP_APEX_ZONE * s
            )
            near_apex[hit] = True
            wedge = near_apex[x1] | near_apex[x2]
            crossing = shapely.intersects(chord_lines[x1], chord_lines[x2])
            keep = ~wedge | crossing
            x1, x2 = x1[keep], x2[keep]
        if len(x1):
            conflicts.append((CLOSE_CURVES, (pa[x1] + pb[x1]) / 2))

    # Chords keep clear of their cell's corners.
    cc = ch_cell
    corners = np.stack(
        [
            corner_xy(cc),
            corner_xy(cc + [1, 0]),
            corner_xy(cc + [1, 1]),
            corner_xy(cc + [0, 1]),
        ],
        axis=1,
    )
    if len(ch_a):
        _, dist, _ = closest_on_segments(
            corners.reshape(-1, 2), np.repeat(pa, 4, axis=0), np.repeat(pb, 4, axis=0)
        )
        # A chord from a sharp vertex may come as close to a corner as the corner may come to
        # the curve there (repelling relaxes clearance inside acute corners).
        at_feature = node_kept[ch_a] | node_kept[ch_b]
        limit = np.where(at_feature, tol.MIN_CORNER_CLEARANCE_AT_FEATURE, tol.MIN_CORNER_CHORD)
        close = dist.reshape(-1, 4).min(axis=1) < limit * s * (1.0 - 1e-9)
        if close.any():
            conflicts.append((CHORD_NEAR_CORNER, (pa[close] + pb[close]) / 2))
            retry = np.stack([pa[close], pb[close]], axis=1)

    # Kept vertices and isolated points keep clear of their cell's sides (and each is alone in
    # its cell: _spokes checks that).
    pts = np.zeros((0, 2)) if points is None else np.asarray(points, np.float64).reshape(-1, 2)
    pt_cell = _locate(grid, pts, corner_xy) if len(pts) else np.zeros((0, 2), np.int64)
    if np.any(pt_cell[:, 0] == np.iinfo(np.int64).min):
        conflicts.append((NUMERIC, pts[pt_cell[:, 0] == np.iinfo(np.int64).min]))
        return _failed(conflicts, retry)
    kept_nodes = np.flatnonzero(node_kept)
    star_xy = np.concatenate([node_xy[kept_nodes], pts])
    star_cell = np.concatenate([node_cell[kept_nodes], pt_cell])
    if len(star_xy):
        quad = [corner_xy(star_cell + o) for o in ([0, 0], [1, 0], [1, 1], [0, 1])]
        dside = np.min(
            [_point_line_distance(star_xy, quad[k], quad[(k + 1) % 4]) for k in range(4)], axis=0
        )
        close = dside < tol.MIN_FEATURE_CLEARANCE * s
        if close.any():
            conflicts.append((CROWDED_FEATURE, star_xy[close]))

    if conflicts:
        return _failed(conflicts, retry)

    # ---- Fig. 6: spokes from every kept vertex and isolated point ------------------------
    n_pts = len(pts)
    pt_key = NONGRID + n_nodes + np.arange(n_pts, dtype=np.int64)
    node_vertex = nodes.vertex
    _, first_of_key = np.unique(node_key[kept_nodes], return_index=True)
    star_nodes = kept_nodes[first_of_key]  # one node per kept vertex (a junction has several)
    star_is_tip = curves.tip[node_vertex[star_nodes]]
    spokes = _spokes(
        star_xy=np.concatenate([node_xy[star_nodes], pts]),
        star_key=np.concatenate([node_key[star_nodes], pt_key]),
        star_cell=np.concatenate([node_cell[star_nodes], pt_cell]),
        strict=np.concatenate([star_is_tip, np.ones(n_pts, bool)]),
        ch=(
            ch_a,
            ch_b,
            ch_cell_key,
            pa,
            pb,
            node_key[ch_a],
            node_key[ch_b],
            curves.left[ch_chain],
            curves.right[ch_chain],
        ),
        crossed=(node_side[node_is_cross], node_t[node_is_cross], node_xy[node_is_cross]),
        sides=(side_key, a_xy, b_xy, side_left, side_right),
        key_base=n_nodes + n_pts,
    )
    if isinstance(spokes, list):
        return _failed(spokes)
    n_fixed = n_nodes + n_pts + len(spokes.key)

    # ---- 3. planar graph of D-cell sides, chords and diagonals --------------------------
    d_from_moved = np.zeros(0, np.int64)
    if len(moved_keys):
        mx, my = unpack(moved_keys)
        d_from_moved = np.concatenate([pack(mx - dx, my - dy) for dx in (0, 1) for dy in (0, 1)])
    if zone is not None:
        mx, my = unpack(d_from_moved)
        d_from_moved = np.concatenate(
            [d_from_moved[zone.allowed(np.column_stack([mx, my]))], zone.forced]
        )
    d_cells = np.unique(np.concatenate([ch_cell_key, d_from_moved, spokes.cells]))
    assert np.isin(d_cells, pack(pre.cells[:, 0], pre.cells[:, 1])).all(), (
        "a deformed cell was not cut"
    )

    left_key = pack(side_left[:, 0], side_left[:, 1])
    right_key = pack(side_right[:, 0], side_right[:, 1])
    side_is_d = np.isin(left_key, d_cells) | np.isin(right_key, d_cells)
    dsides = np.flatnonzero(side_is_d)

    a_key = grid_key(2 * side_a[:, 0], 2 * side_a[:, 1])
    b_key = grid_key(2 * side_b[:, 0], 2 * side_b[:, 1])

    # Crossings (and the side ends of spokes) on D sides, sorted along each side.
    cross_nodes = np.flatnonzero(node_is_cross)
    on_d = side_is_d[node_side[cross_nodes]]
    cross_nodes = cross_nodes[on_d]
    cs = np.concatenate([node_side[cross_nodes], spokes.side])
    ct = np.concatenate([node_t[cross_nodes], spokes.t])
    ckey = np.concatenate([node_key[cross_nodes], spokes.key])
    o = np.lexsort((ct, cs))
    cs, ckey = cs[o], ckey[o]
    first_on_side = np.ones(len(cs), bool)
    first_on_side[1:] = cs[1:] != cs[:-1]
    last_on_side = np.ones(len(cs), bool)
    last_on_side[:-1] = cs[1:] != cs[:-1]
    crossed = np.zeros(len(side_key), bool)
    crossed[cs] = True
    whole = dsides[~crossed[dsides]]

    # Side edges: whole sides; corner A → first crossing; crossing → crossing; last → B.
    inner = np.flatnonzero(~last_on_side)
    e_tail = np.concatenate(
        [
            a_key[whole],
            a_key[cs[first_on_side]],
            ckey[inner],
            ckey[last_on_side],
        ]
    )
    e_head = np.concatenate(
        [
            b_key[whole],
            ckey[first_on_side],
            ckey[inner + 1],
            b_key[cs[last_on_side]],
        ]
    )
    e_side = np.concatenate([whole, cs[first_on_side], cs[inner], cs[last_on_side]])
    n_side_edges = len(e_tail)
    # Midpoint keys: a whole side's midpoint is on the doubled lattice (shared with the
    # templates of an uncut neighbour); partial sides, chords and diagonals get new keys.
    n_whole = len(whole)
    mid_key_side = np.concatenate(
        [side_key[whole], NONGRID + n_fixed + np.arange(n_side_edges - n_whole, dtype=np.int64)]
    )
    # On a transition side (a finer depth's cells across), the finer cells' shared corner, the
    # side's middle, is the midpoint of the piece that holds it (the pipeline templates the
    # quads there against the finer cells' nodes).
    at_middle = np.zeros(n_side_edges, bool)
    if zone is not None and len(zone.transition_sides):
        t_sorted = ct[o]
        first_i, last_i = np.flatnonzero(first_on_side), np.flatnonzero(last_on_side)
        # Each side edge's parameter range along its side, in e_tail's order of blocks.
        e_t0 = np.concatenate([np.zeros(n_whole + len(first_i)), t_sorted[inner], t_sorted[last_i]])
        e_t1 = np.concatenate(
            [np.ones(n_whole), t_sorted[first_i], t_sorted[inner + 1], np.ones(len(last_i))]
        )
        at_middle = np.isin(side_key[e_side], zone.transition_sides) & (e_t0 < 0.5) & (e_t1 > 0.5)
        at_middle[:n_whole] = False  # a whole side's midpoint is its middle already
        mid_key_side[at_middle] = side_key[e_side[at_middle]]
    next_free = n_fixed + (n_side_edges - n_whole)

    lk = np.where(np.isin(left_key, d_cells), left_key, -1)
    rk = np.where(np.isin(right_key, d_cells), right_key, -1)

    n_ch = len(ch_a)
    ch_mid_key = NONGRID + next_free + np.arange(n_ch, dtype=np.int64)
    next_free += n_ch
    # Node positions for every key.
    uk, ui = np.unique(
        np.concatenate([a_key, b_key, node_key, pt_key, spokes.key]), return_index=True
    )
    uxy = np.concatenate([a_xy, b_xy, node_xy, pts, spokes.xy])[ui]

    def pos(keys):
        return uxy[np.searchsorted(uk, keys)]

    sharp_keys = np.concatenate([node_key[node_kept], pt_key])
    ch_left, ch_right = curves.left[ch_chain], curves.right[ch_chain]
    diag = spokes.edges
    for attempt in range(2):
        n_diag = len(diag[0])
        diag_mid_key = NONGRID + next_free + np.arange(n_diag, dtype=np.int64)
        # Half-edges: forward then backward of each edge.
        # kind: 0 side, 1 chord forward (curve direction), 2 chord backward, 3 diagonal.
        h_tail = np.concatenate([e_tail, e_head, node_key[ch_a], node_key[ch_b], diag[0], diag[1]])
        h_head = np.concatenate([e_head, e_tail, node_key[ch_b], node_key[ch_a], diag[1], diag[0]])
        h_left = np.concatenate(
            [lk[e_side], rk[e_side], ch_cell_key, ch_cell_key, diag[2], diag[2]]
        )
        h_kind = np.concatenate(
            [
                np.zeros(2 * n_side_edges, np.int8),
                np.ones(n_ch, np.int8),
                np.full(n_ch, 2, np.int8),
                np.full(2 * n_diag, 3, np.int8),
            ]
        )
        # The region on the left of each half-edge where it is known: a chord's left and right
        # regions; a diagonal's, the region of the polygon it split.
        unknown = np.full(2 * n_side_edges, UNKNOWN, np.int64)
        h_region = np.concatenate([unknown, ch_left, ch_right, diag[3], diag[3]])
        h_mid = np.concatenate(
            [mid_key_side, mid_key_side, ch_mid_key, ch_mid_key, diag_mid_key, diag_mid_key]
        )
        twin = _twins([n_side_edges, n_ch, n_diag])
        tail_xy, head_xy = pos(h_tail), pos(h_head)
        nxt_h = _next_half_edges(h_tail, tail_xy, head_xy, twin, uk)
        face = _cycle_labels(nxt_h)
        n_half = len(h_tail)
        # Faces inside one D cell: every half-edge has the same D left cell.
        fmin = np.full(n_half, np.iinfo(np.int64).max)
        fmax = np.full(n_half, np.iinfo(np.int64).min)
        np.minimum.at(fmin, face, h_left)
        np.maximum.at(fmax, face, h_left)
        piece = (fmin[face] >= 0) & (fmin[face] == fmax[face])
        known = h_region != UNKNOWN
        rmax = np.full(n_half, UNKNOWN, np.int64)
        rmin = np.full(n_half, np.iinfo(np.int64).max)
        np.maximum.at(rmax, face[known], h_region[known])
        np.minimum.at(rmin, face[known], h_region[known])
        contradictory = piece & known & (rmin[face] != rmax[face])
        if contradictory.any():
            return _failed([(CLOSE_CURVES, tail_xy[contradictory])])
        has_chord = np.zeros(n_half, bool)
        np.logical_or.at(has_chord, face, (h_kind == 1) | (h_kind == 2))
        # Faces touching no chord or diagonal: the region holding their vertex average.
        cnt = np.bincount(face, minlength=n_half).astype(np.float64)
        cen = (
            np.column_stack(
                [
                    np.bincount(face, tail_xy[:, 0], minlength=n_half),
                    np.bincount(face, tail_xy[:, 1], minlength=n_half),
                ]
            )
            / np.maximum(cnt, 1.0)[:, None]
        )
        piece_face = np.zeros(n_half, bool)
        piece_face[face[piece]] = True
        face_region = rmax.copy()
        unlabelled = np.flatnonzero(piece_face & (rmax == UNKNOWN))
        if len(unlabelled):
            face_region[unlabelled] = region_of(cen[unlabelled])
        keep = piece & (face_region[face] >= 0)
        # Corners of meshed polygons: a reflex one, or a wide one at a sharp vertex, is split.
        nxt_xy = pos(h_head[nxt_h])
        turn = cross2(head_xy - tail_xy, nxt_xy - head_xy)
        wide = _interior_angle(tail_xy, head_xy, nxt_xy) > tol.MAX_FEATURE_WEDGE
        split = keep & ((turn <= 0) | (wide & np.isin(h_head, sharp_keys)))
        if not split.any():
            break
        if attempt == 1:
            return _failed([(CROWDED_FEATURE, head_xy[split])])
        more = _convex_diagonals(
            np.unique(face[split]), face, nxt_h, h_head, head_xy, h_left, face_region, sharp_keys
        )
        if len(more[0]) == 0:
            return _failed([(CROWDED_FEATURE, head_xy[split])])
        diag = tuple(np.concatenate([a, b]) for a, b in zip(spokes.edges, more))

    kept = np.flatnonzero(keep)
    new_index = np.full(n_half, -1, np.int64)
    new_index[kept] = np.arange(len(kept))
    fids, f_compact = np.unique(face[kept], return_inverse=True)

    # Midpoint positions: sides and diagonals at the edge middle; chords on the curve.
    mid_keys = np.concatenate([mid_key_side, ch_mid_key, diag_mid_key])
    e_first = np.concatenate(
        [
            np.arange(n_side_edges),
            2 * n_side_edges + np.arange(n_ch),
            2 * n_side_edges + 2 * n_ch + np.arange(n_diag),
        ]
    )
    mid_xy = (tail_xy[e_first] + head_xy[e_first]) / 2
    if at_middle.any():
        mid_xy[np.flatnonzero(at_middle)] = (a_xy[e_side[at_middle]] + b_xy[e_side[at_middle]]) / 2
    chord_plain = mid_xy[n_side_edges : n_side_edges + n_ch].copy()
    if n_ch:
        on_curve = _chord_midpoints_on_curve(
            node_param, node_loop, ch_a, ch_b, pa, pb, starts, ends, loop_first_seg, seg_counts
        )
        # Moving a midpoint onto the curve by more than a fraction of its distance to the
        # centre of a meshed polygon beside it would flatten that polygon's quads: move it
        # only that far towards the curve there.
        h_chord = kept[(h_kind[kept] == 1) | (h_kind[kept] == 2)]
        chord_of = np.where(h_kind[h_chord] == 1, h_chord, h_chord - n_ch) - 2 * n_side_edges
        reach = np.linalg.norm(cen[face[h_chord]] - chord_plain[chord_of], axis=1)
        limit = np.full(n_ch, np.inf)
        np.minimum.at(limit, chord_of, tol.MAX_MIDPOINT_SHIFT * reach)
        shift = np.linalg.norm(on_curve - chord_plain, axis=1)
        frac = np.where(shift > limit, limit / np.where(shift > 0, shift, 1.0), 1.0)
        mid_xy[n_side_edges : n_side_edges + n_ch] = chord_plain + frac[:, None] * (
            on_curve - chord_plain
        )
    return Polygons(
        tail=h_tail[kept],
        head=h_head[kept],
        nxt=new_index[nxt_h[kept]],
        face=f_compact,
        mid=h_mid[kept],
        n_faces=len(fids),
        face_cut=has_chord[fids],
        face_region=face_region[fids],
        node_keys=np.concatenate([uk, mid_keys]),
        node_xy=np.concatenate([uxy, mid_xy]),
        chord_mid_keys=ch_mid_key,
        chord_mid_plain=chord_plain,
        d_cells=d_cells,
        conflicts=[],
        retry_segments=np.zeros((0, 2, 2)),
        crossings=_crossing_table(
            nodes,
            ch_a,
            ch_b,
            mid_xy[n_side_edges : n_side_edges + n_ch],
            side_a,
            side_b,
            a_xy,
            b_xy,
            starts,
            ends,
        ),
    )


@dataclass(frozen=True)
class SideCrossings:
    """Step 1 of the cut for one set of cells and corner positions: the cells' sides (key,
    lattice ends ``side_a``/``side_b``, left and right cells, moved end positions) and where
    each curve segment ``gj`` crosses side ``si``: at ``cx``, parameter ``u`` along the
    segment. A vertex on a side line counts as on its left (orientation ≥ 0), so a curve
    through a side line is counted once."""

    grid: Grid
    cells: np.ndarray  # (k, 2): the cells whose sides these are
    moved_keys: np.ndarray  # sorted
    moved_xy: np.ndarray
    side_key: np.ndarray
    side_a: np.ndarray
    side_b: np.ndarray
    side_left: np.ndarray
    side_right: np.ndarray
    a_xy: np.ndarray
    b_xy: np.ndarray
    si: np.ndarray
    gj: np.ndarray
    u: np.ndarray
    cx: np.ndarray

    def corner_xy(self, c: np.ndarray) -> np.ndarray:
        """Positions of lattice corners ``c (k, 2)``: moved, or on the lattice."""
        xy = self.grid.xy(c[:, 0], c[:, 1])
        if len(self.moved_keys):
            k = pack(c[:, 0], c[:, 1])
            pos = np.minimum(np.searchsorted(self.moved_keys, k), len(self.moved_keys) - 1)
            hit = self.moved_keys[pos] == k
            xy[hit] = self.moved_xy[pos[hit]]
        return xy


def side_crossings(
    grid: Grid, cells, moved_keys, moved_xy, curves, tree, since=None
) -> SideCrossings:
    """Step 1 of ``cut`` (same arguments): every crossing of a curve with a moved cell side.

    With ``since = (pre, changed)``, where ``pre`` was made for a subset of ``cells`` with the
    same corners except the lattice corners ``changed`` (sorted packed keys), only the sides
    that are new or end at a changed corner are intersected again; the result is the same."""
    order = np.argsort(moved_keys)
    base = SideCrossings(grid, cells, moved_keys[order], moved_xy[order], *([None] * 11))
    side_key, side_a, side_b, side_left, side_right = _side_arrays(cells)
    a_xy, b_xy = base.corner_xy(side_a), base.corner_xy(side_b)
    redo = np.arange(len(side_key))
    if since is not None:
        pre, changed = since
        stale = _members(changed, pack(side_a[:, 0], side_a[:, 1])) | _members(
            changed, pack(side_b[:, 0], side_b[:, 1])
        )
        stale |= ~_members(np.sort(pre.side_key), side_key)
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
        by_key = np.argsort(side_key)  # side keys are sorted per orientation, not overall
        old_si = by_key[np.searchsorted(side_key[by_key], pre.side_key[pre.si])]
        keep = ~stale[old_si]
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
    pre: SideCrossings, curves, feature: np.ndarray, chains=None, region=None, exempt=None
):
    """The crossing table ``cut`` would hand on (``Polygons.crossings``) from step 1 alone,
    without building polygons: nodes are the crossings and kept vertices in curve order;
    ``toward`` has four directions per crossing, to the middle of each chord and to the curve
    point nearest it (the cut's midpoint lies between them, ``MAX_MIDPOINT_SHIFT``). Crossings
    next to another on the same side (an excursion the cut drops, or refines) are left out.
    None when a curve of another band is crossed (the cut fails there).

    With ``region`` (sorted packed keys of the cells ``pre`` was made of, a part of the
    domain's), only the crossings whose side has both its cells in the region are kept: their
    chords end on sides of those cells, so the table is exact for them. Crossings on a side of
    an ``exempt`` cell (sorted packed keys) are left out too."""
    loop_id, closed = curves.chain, curves.closed
    if chains is not None and not chains[loop_id[pre.gj]].all():
        return None
    fidx = np.flatnonzero(feature)
    n_cross = len(pre.si)
    param = np.concatenate([pre.gj + pre.u, curves.param[fidx]])
    loop = np.concatenate([loop_id[pre.gj], curves.vchain[fidx]])
    xy = np.concatenate([pre.cx, curves.xy[fidx]])
    side = np.concatenate([pre.si, np.full(len(fidx), -1)])
    order = np.lexsort((param, loop))
    param, loop, xy, side = param[order], loop[order], xy[order], side[order]
    cross = np.flatnonzero(order < n_cross)
    n = len(param)
    nxt = _next_in_chain(loop, closed)
    has_next = nxt != np.arange(n)
    prev = np.arange(n)
    prev[nxt[has_next]] = np.flatnonzero(has_next)
    ch_a = np.flatnonzero(has_next)
    ch_b = nxt[ch_a]
    n_loops = len(closed)
    on_curve = _chord_midpoints_on_curve(
        param,
        loop,
        ch_a,
        ch_b,
        xy[ch_a],
        xy[ch_b],
        curves.starts,
        curves.ends,
        np.searchsorted(loop_id, np.arange(n_loops)),
        np.bincount(loop_id, minlength=n_loops),
    )
    # The cut puts each midpoint between the chord's middle and ``on_curve``; the direction
    # from X turns monotonically along that segment, so its two ends bound the quads' corner.
    plain = (xy[ch_a] + xy[ch_b]) / 2
    mid_after = np.full((n, 2, 2), np.nan)
    mid_before = np.full((n, 2, 2), np.nan)
    mid_after[ch_a] = np.stack([plain, on_curve], axis=1)
    mid_before[ch_b] = np.stack([plain, on_curve], axis=1)
    lone = (side[nxt] != side) & (side[prev] != side)
    on = side >= 0
    left = pack(pre.side_left[side[on], 0], pre.side_left[side[on], 1])
    right = pack(pre.side_right[side[on], 0], pre.side_right[side[on], 1])
    if region is not None:
        lone[on] &= _members(region, left) & _members(region, right)
    if exempt is not None:
        lone[on] &= ~(_members(exempt, left) | _members(exempt, right))
    cross = cross[lone[cross]]
    si = side[cross]
    seg = np.minimum(np.floor(param[cross]).astype(np.int64), len(curves.starts) - 1)
    x = xy[cross]
    return {
        "a": pre.side_a[si],
        "b": pre.side_b[si],
        "A": pre.a_xy[si],
        "B": pre.b_xy[si],
        "X": x,
        "tangent": curves.ends[seg] - curves.starts[seg],
        "toward": np.concatenate([mid_before[cross], mid_after[cross]], axis=1) - x[:, None],
    }


def _members(sorted_keys: np.ndarray, keys: np.ndarray) -> np.ndarray:
    """``(k,) bool``: which ``keys`` are in ``sorted_keys``."""
    if len(sorted_keys) == 0:
        return np.zeros(len(keys), bool)
    pos = np.minimum(np.searchsorted(sorted_keys, keys), len(sorted_keys) - 1)
    return sorted_keys[pos] == keys


def _crossing_table(nodes, ch_a, ch_b, chord_mid, side_a, side_b, a_xy, b_xy, starts, ends):
    """Per crossing: its side's lattice ends ``a``, ``b`` and positions ``A``, ``B``, the
    crossing ``X``, the curve's ``tangent`` there, and ``toward (k, 2, 2)``: the directions from
    X to the midpoints of the chords before and after it (NaN where the chain ends). The quads
    at X have their corner between the side and those directions, which is what the tilt
    (``repel.tilt_moves``) straightens."""
    cross = np.flatnonzero(nodes.is_cross)
    side = nodes.side[cross]
    seg = np.minimum(np.floor(nodes.param[cross]).astype(np.int64), len(starts) - 1)
    mid_of_before = np.full((len(nodes.param), 2), np.nan)
    mid_of_after = np.full((len(nodes.param), 2), np.nan)
    mid_of_before[ch_b] = chord_mid
    mid_of_after[ch_a] = chord_mid
    x = nodes.xy[cross]
    return {
        "a": side_a[side],
        "b": side_b[side],
        "A": a_xy[side],
        "B": b_xy[side],
        "X": x,
        "tangent": ends[seg] - starts[seg],
        "toward": np.stack([mid_of_before[cross] - x, mid_of_after[cross] - x], axis=1),
    }


@dataclass(frozen=True)
class _Nodes:
    """The nodes of the loops (crossings and sharp vertices), parallel ``(n,)`` arrays.

    ``param`` is the curve parameter (segment index + fraction), ``side`` the crossed side (-1
    for a kept vertex), ``t`` the position along it, ``entered``/``exited`` the ``(n, 2)``
    cells the curve enters and leaves there, ``group`` the junction a chain end belongs to
    (−1 otherwise), ``vertex`` the curve vertex a kept vertex is (−1 for a crossing).
    """

    param: np.ndarray
    loop: np.ndarray
    is_cross: np.ndarray
    xy: np.ndarray
    side: np.ndarray
    t: np.ndarray
    entered: np.ndarray
    exited: np.ndarray
    group: np.ndarray
    vertex: np.ndarray

    def take(self, index) -> _Nodes:
        """The same selection (a mask or an order) of every array."""
        return _Nodes(*(getattr(self, f.name)[index] for f in fields(self)))


@dataclass(frozen=True)
class _Spokes:
    """The Fig. 6 split of the cells holding a *star* (an isolated point or a hanging curve's
    free end): one spoke from the star to each side of its cell that no chord from it reaches.

    ``key``, ``xy``, ``side``, ``t`` (``(k,)``, ``(k, 2)``, ``(k,)``, ``(k,)``): the spokes' ends
    on the cell sides (node key, position pulled towards the star, side index, position along
    the side); ``edges`` the spokes as diagonals ``(tail keys, head keys, cell keys, regions)``;
    ``cells`` the star cells and the cells across each spoked side, all subdivided.
    """

    key: np.ndarray
    xy: np.ndarray
    side: np.ndarray
    t: np.ndarray
    edges: tuple
    cells: np.ndarray


def _spokes(
    star_xy,
    star_key,
    star_cell,
    strict,
    ch,
    crossed,
    sides,
    key_base,
):
    """Split the cell of each kept vertex and isolated point around it (paper 2.3.1, Fig. 6).

    A *star* is a kept vertex inside its cell (a sharp corner, a junction, a hanging curve's
    free end) or an isolated point. Each meshed wedge between consecutive chords at a star that
    is wider than ``SPOKE_MAX_WEDGE`` is cut by one to three *spokes*, each to a corner of the
    star's cell or to a point on one of its sides (the star's projection, pulled towards the
    star by ``SPOKE_BULGE`` × the side, at most ``SPOKE_PULL`` of the distance, so that the cell
    across has a convex bulge instead of a flat 180° corner; that cell is subdivided too). Of
    the choices, the one whose worst resulting corner is best is taken — the parts of the
    wedge, the corner a spoke splits, the angles a spoke makes with its side and the bulge —
    each scored as min(angle, 180° − angle), the distance from a degenerate corner.

    A spoke that would cross a chord, or end within ``SPOKE_CROSSING_GAP`` of another curve's
    crossing of its side, is not a choice (the convex split of the polygons finishes those
    corners). Every star must be alone in its cell (the paper: at most one sharp corner per
    element), and a *strict* star (isolated point or free end) must come out with every gap
    between its edges below 180°; otherwise the conflict is returned (as a list) and the
    pipeline refines.
    """
    z = np.zeros(0, np.int64)
    empty = _Spokes(z, np.zeros((0, 2)), z, np.zeros(0), (z, z, z, z), z)
    if len(star_xy) == 0:
        return empty
    ch_a, ch_b, ch_cell_key, pa, pb, ka, kb, ch_left, ch_right = ch
    side_key, a_xy, b_xy, side_left, side_right = sides
    n = len(star_xy)
    cell_key = pack(star_cell[:, 0], star_cell[:, 1])
    uc, count = np.unique(cell_key, return_counts=True)
    alone = count[np.searchsorted(uc, cell_key)] == 1
    if np.any(~alone):  # the paper: at most one sharp corner per cell; refine until so
        return [(CROWDED_FEATURE, star_xy[~alone])]

    # The star's chords: direction from the star, and the region counter-clockwise after it.
    order = np.argsort(star_key)
    sk = star_key[order]

    def star_index(keys):
        pos = np.minimum(np.searchsorted(sk, keys), len(sk) - 1)
        return np.where(sk[pos] == keys, order[pos], -1)

    sa, sb = star_index(ka), star_index(kb)
    c_star = np.concatenate([sa[sa >= 0], sb[sb >= 0]])
    c_dir = np.concatenate([pb[sa >= 0] - pa[sa >= 0], pa[sb >= 0] - pb[sb >= 0]])
    c_region = np.concatenate([ch_left[sa >= 0], ch_right[sb >= 0]])
    c_far = np.concatenate([pb[sa >= 0], pa[sb >= 0]])
    phi = np.degrees(np.arctan2(c_dir[:, 1], c_dir[:, 0])) % 360.0

    # Wedges: from each chord counter-clockwise to the next chord of the same star (a single
    # chord: all round); a star without chords (an isolated point) has one wedge with no ends.
    o = np.lexsort((phi, c_star))
    w_star, w_from, w_region = c_star[o], phi[o], c_region[o]
    last = np.ones(len(o), bool)
    last[:-1] = w_star[1:] != w_star[:-1]
    first_of = np.searchsorted(w_star, w_star)
    w_to = np.where(last, w_from[first_of] + 360.0, np.roll(w_from, -1))
    w_a = c_far[o]
    w_b = np.where(last[:, None], c_far[o][first_of], np.roll(c_far[o], -1, axis=0))
    bare = np.flatnonzero(~np.isin(np.arange(n), c_star))
    w_star = np.concatenate([w_star, bare])
    w_from = np.concatenate([w_from, np.full(len(bare), np.nan)])
    w_to = np.concatenate([w_to, np.full(len(bare), np.nan)])
    w_region = np.concatenate([w_region, np.full(len(bare), UNKNOWN, np.int64)])
    w_a = np.concatenate([w_a, np.full((len(bare), 2), np.nan)])
    w_b = np.concatenate([w_b, np.full((len(bare), 2), np.nan)])
    width = np.where(np.isnan(w_from), 360.0, w_to - w_from)
    wide = (w_region != -1) & (width > tol.SPOKE_MAX_WEDGE)
    if not wide.any():
        return empty

    cand = _spoke_candidates(
        np.unique(w_star[wide]), star_xy, star_cell, ch, crossed, side_key, a_xy, b_xy
    )
    wi = np.flatnonzero(wide)
    picks, found = _choose_spokes(
        cand, w_star[wi], star_xy, w_from[wi], width[wi], w_a[wi], w_b[wi]
    )
    failed = w_star[wi][~found & strict[w_star[wi]]]
    if len(failed):
        return [(CROWDED_FEATURE, star_xy[np.unique(failed)])]
    taken = (picks >= 0) & found[:, None]
    if not taken.any():
        return empty
    idx = picks[taken]
    reg = np.broadcast_to(w_region[wi][:, None], picks.shape)[taken]
    reg = np.where(reg >= 0, reg, UNKNOWN)
    star = cand["star"][idx]
    corner = cand["corner"][idx]
    side_sp = ~corner
    s_star, s_g, s_t, s_P = (
        star[side_sp],
        cand["g"][idx][side_sp],
        cand["t"][idx][side_sp],
        (cand["end"][idx][side_sp]),
    )
    s_cell = cell_key[s_star]
    star_left = pack(side_left[s_g, 0], side_left[s_g, 1]) == s_cell
    across = np.where(star_left[:, None], side_right[s_g], side_left[s_g])
    key = NONGRID + np.int64(key_base) + np.arange(len(s_g), dtype=np.int64)
    edges = (
        np.concatenate([star_key[s_star], star_key[star[corner]]]),
        np.concatenate([key, cand["corner_key"][idx][corner]]),
        np.concatenate([s_cell, cell_key[star[corner]]]),
        np.concatenate([reg[side_sp], reg[corner]]),
    )
    cells = np.unique(np.concatenate([cell_key[star], pack(across[:, 0], across[:, 1])]))
    return _Spokes(key, s_P, s_g, s_t, edges, cells)


def _spoke_candidates(stars, star_xy, star_cell, ch, crossed, side_key, a_xy, b_xy):
    """The eight possible spokes of each of ``stars``: to the four corners of its cell and to
    its (pulled) projections on the four sides, with their direction and the score of the
    corners they make at their far end; impossible ones (crossing a chord, too close to another
    curve's crossing of the side) are dropped. Returns a dict of parallel arrays."""
    ch_a, ch_b, ch_cell_key, pa, pb, ka, kb, ch_left, ch_right = ch
    m = len(stars)
    i, j = star_cell[stars, 0], star_cell[stars, 1]
    four = np.stack(
        [
            grid_key(2 * i + 1, 2 * j),
            grid_key(2 * i + 2, 2 * j + 1),
            grid_key(2 * i + 1, 2 * j + 2),
            grid_key(2 * i, 2 * j + 1),
        ],
        axis=1,
    )
    so = np.argsort(side_key)
    side_of = so[np.searchsorted(side_key[so], four)]  # (m, 4): S, E, N, W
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
    F = star_xy[stars]

    # A corner spoke is scored with the polygons it bounds (_choose_spokes); a side spoke also by
    # the bulge it makes in the cell across.
    corner_score = np.full(C.shape[:2], 90.0)
    # Side spokes: the projection on each side, in its middle part, pulled towards the star.
    g = side_of.ravel()
    A, B = a_xy[g], b_xy[g]
    e = B - A
    Fr = np.repeat(F, 4, axis=0)
    t = np.einsum("ij,ij->i", Fr - A, e) / np.einsum("ij,ij->i", e, e)
    t = np.clip(t, tol.SPOKE_SIDE_MARGIN, 1.0 - tol.SPOKE_SIDE_MARGIN)
    M = A + t[:, None] * e
    dist = np.linalg.norm(Fr - M, axis=1)
    pull = np.minimum(tol.SPOKE_BULGE * np.linalg.norm(e, axis=1), tol.SPOKE_PULL * dist)
    P = M + (pull / np.where(dist > 0, dist, 1.0))[:, None] * (Fr - M)
    lo_xy, hi_xy = A.copy(), B.copy()
    ok_side = np.ones(len(g), bool)
    cross_side, cross_t, cross_xy = crossed
    if len(cross_side):
        co = np.lexsort((cross_t, cross_side))
        c_side, c_t, c_xy = cross_side[co], cross_t[co], cross_xy[co]
        pos = np.searchsorted(c_side + 0.999 * c_t, g + 0.999 * t)
        below = (pos > 0) & (c_side[np.maximum(pos - 1, 0)] == g)
        above = (pos < len(c_side)) & (c_side[np.minimum(pos, len(c_side) - 1)] == g)
        t_lo = np.where(below, c_t[np.maximum(pos - 1, 0)], -np.inf)
        t_hi = np.where(above, c_t[np.minimum(pos, len(c_side) - 1)], np.inf)
        ok_side &= (t - t_lo >= tol.SPOKE_CROSSING_GAP) & (t_hi - t >= tol.SPOKE_CROSSING_GAP)
        lo_xy[below] = c_xy[pos[below] - 1]
        hi_xy[above] = c_xy[pos[above]]
    a1 = _unsigned_angle(lo_xy - P, Fr - P)
    a2 = _unsigned_angle(Fr - P, hi_xy - P)
    across = 360.0 - a1 - a2  # the corner of the cell across, at the bulge
    side_score = _deviation(across)  # the star's own cell is scored polygon by polygon

    star_idx = np.concatenate([np.repeat(stars, 4), np.repeat(stars, 4)])
    end = np.concatenate([C.reshape(-1, 2), P])
    start = np.concatenate([Fr, Fr])
    is_corner = np.concatenate([np.ones(4 * m, bool), np.zeros(4 * m, bool)])
    score = np.concatenate([corner_score.ravel(), side_score])
    ok = np.concatenate([np.ones(4 * m, bool), ok_side])
    if len(ch_a):
        ctree = shapely.STRtree(shapely.linestrings(np.stack([pa, pb], axis=1)))
        side_part = ~is_corner
        lo_all = np.concatenate([np.zeros((4 * m, 2)), lo_xy])
        hi_all = np.concatenate([np.zeros((4 * m, 2)), hi_xy])
        for a_end, b_end, which in (
            (start, end, np.ones(len(ok), bool)),
            (lo_all, end, side_part),
            (end, hi_all, side_part),
        ):
            sel = np.flatnonzero(ok & which)
            if len(sel):
                lines = shapely.linestrings(np.stack([a_end[sel], b_end[sel]], axis=1))
                hit, _ = ctree.query(lines, predicate="crosses")
                ok[sel[hit]] = False
    d = end - start
    theta = np.degrees(np.arctan2(d[:, 1], d[:, 0])) % 360.0
    keep = ok & (np.linalg.norm(d, axis=1) > 0)
    out = {
        "star": star_idx,
        "theta": theta,
        "score": score,
        "corner": is_corner,
        "corner_key": np.concatenate([C_key.ravel(), np.full(4 * m, -1)]),
        "end": end,
        "g": np.concatenate([np.full(4 * m, -1), g]),
        "t": np.concatenate([np.zeros(4 * m), t]),
    }
    out = {k: v[keep] for k, v in out.items()}
    o = np.argsort(out["star"], kind="stable")
    out = {k: v[o] for k, v in out.items()}
    out["first"] = np.searchsorted(out["star"], np.arange(len(star_xy)))
    out["last"] = np.searchsorted(out["star"], np.arange(len(star_xy)), side="right")
    out["cell_corners"] = np.full((len(star_xy), 4, 2), np.nan)
    out["cell_corners"][stars] = C
    return out


def _choose_spokes(cand, w_star, star_xy, start, width, end_a, end_b, chunk=1024):
    """The best spokes for every wedge: ``(w, 4)`` chosen candidate indices (−1 pad) and
    ``(w,)`` whether a choice exists.

    A wedge of star ``w_star`` from direction ``start`` over ``width`` degrees lies between the
    chords ending at ``end_a`` and ``end_b`` (``start`` NaN: no chords, all round). Every set of
    one to three of the star's candidates inside the wedge (three or four all round) is scored
    by the polygons it makes in the star's cell — the star, the ends of two consecutive rays and
    the cell corners between them — by their worst corner's min(angle, 180° − angle), and by the
    candidates' own scores (the bulge of a side spoke); a part wider than ``MAX_FEATURE_WEDGE``
    rules a set out (the convex split would undo it). The best set wins, the smaller on a tie.
    Vectorised over wedges (in chunks, to bound memory) and over the sets.
    """
    n_w = len(w_star)
    picks = np.full((n_w, 4), -1, np.int64)
    found = np.zeros(n_w, bool)
    bare = np.isnan(start)
    for group, tables in ((~bare, _COMBOS_WEDGE), (bare, _COMBOS_ALL_ROUND)):
        for lo in range(0, int(group.sum()), chunk):
            w = np.flatnonzero(group)[lo : lo + chunk]
            p, f = _choose_in(
                cand, w_star[w], star_xy, start[w], width[w], end_a[w], end_b[w], tables
            )
            picks[w, : p.shape[1]] = p
            found[w] = f
    return picks, found


def _combo_table(sizes, n=8):
    rows = [c for k in sizes for c in itertools.combinations(range(n), k)]
    k_max = max(sizes)
    table = np.full((len(rows), k_max), -1, np.int64)
    for i, c in enumerate(rows):
        table[i, : len(c)] = c
    return table


_COMBOS_WEDGE = _combo_table((1, 2, 3))
#: Angles standing for a candidate outside the wedge, and for an unused slot of a set (sorted
#: last); finite, so the arithmetic on the padded arrays stays finite.
_ABSENT, _PAD = 1e6, 2e6
_COMBOS_ALL_ROUND = _combo_table((3, 4))


def _choose_in(cand, st, star_xy, start, width, end_a, end_b, table):
    n, (m, k) = len(st), table.shape
    bare = np.isnan(start[0]) if n else False
    base = np.where(np.isnan(start), 0.0, start)
    # The star's candidates (at most eight), padded.
    first, count = cand["first"][st], cand["last"][st] - cand["first"][st]
    slot = first[:, None] + np.arange(8)[None, :]
    has = np.arange(8)[None, :] < count[:, None]
    slot = np.where(has, slot, 0)
    rel = (cand["theta"][slot] - base[:, None]) % 360.0
    if not bare:
        has &= (rel > 1e-6) & (rel < width[:, None] - 1e-6)
    rel = np.where(has, rel, _ABSENT)
    F = star_xy[st]
    corners = cand["cell_corners"][st]  # (n, 4, 2)
    c_rel = (
        np.degrees(np.arctan2(*(corners - F[:, None, :]).transpose(2, 0, 1)[::-1])) - base[:, None]
    ) % 360.0
    # Each combination: its candidates' angles, sorted, and their ends.
    used = table >= 0
    t_idx = np.where(used, table, 0)
    r = np.where(used[None], rel[:, t_idx], _PAD)  # (n, m, k)
    ok = ~np.any(r == _ABSENT, axis=2)
    score = np.where(used[None], cand["score"][slot][:, t_idx], np.inf).min(axis=2)
    o = np.argsort(r, axis=2)
    r = np.take_along_axis(r, o, axis=2)
    chosen = np.take_along_axis(np.broadcast_to(t_idx, (n, m, k)), o, axis=2)
    ends = cand["end"][slot][np.arange(n)[:, None, None], chosen]  # (n, m, k, 2)
    pad = r == _PAD
    if bare:
        ends = np.where(pad[..., None], ends[:, :, :1], ends)  # a pad closes the turn
        wrap = r[:, :, :1] + 360.0
        rays = np.concatenate([np.where(pad, wrap, r), wrap], axis=2)
        ray_end = np.concatenate([ends, ends[:, :, :1]], axis=2)
    else:
        far = np.broadcast_to(end_b[:, None, None, :], ends.shape)
        ends = np.where(pad[..., None], far, ends)  # a pad ends at the wedge's far chord
        w_ = np.broadcast_to(width[:, None, None], (n, m, 1))
        rays = np.concatenate([np.zeros((n, m, 1)), np.where(pad, w_, r), w_], axis=2)
        ray_end = np.concatenate(
            [np.broadcast_to(end_a[:, None, None, :], (n, m, 1, 2)), ends, far[:, :, :1]], axis=2
        )
    r0, r1 = rays[:, :, :-1], rays[:, :, 1:]
    part = r1 - r0
    real = part > 1e-9
    ok &= ~np.any(real & (part > tol.MAX_FEATURE_WEDGE), axis=2)
    # The polygon of each part: the star, the first ray's end, the cell corners between, the
    # second ray's end (slots 0, 1, 2-5, 6), compacted by "previous/next present" links.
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
    here = pts
    pv = np.take_along_axis(pts, prev[..., None].repeat(2, axis=-1), axis=3)
    nx = np.take_along_axis(pts, nxt[..., None].repeat(2, axis=-1), axis=3)
    dev = _deviation(_unsigned_angle(pv - here, nx - here))
    worst_part = np.where(present, dev, np.inf).min(axis=3)
    worst = np.minimum(np.where(real, worst_part, np.inf).min(axis=2), score)
    worst = np.where(ok, worst, -np.inf)
    size = used.sum(axis=1)
    key = np.round(worst, 6) - 1e-8 * size[None, :]
    best = np.argmax(key, axis=1)
    found = np.isfinite(worst[np.arange(n), best])
    pick = np.where(used[best], first[:, None] + table[best], -1)
    return pick, found


def _unsigned_angle(u, v) -> np.ndarray:
    """Angle (degrees, 0–180) between vectors ``u`` and ``v``."""
    return np.degrees(np.abs(np.arctan2(cross2(u, v), np.einsum("...i,...i->...", u, v))))


def _deviation(angle) -> np.ndarray:
    """min(angle, 180° − angle): how far a corner is from degenerate (0° or 180°)."""
    return np.minimum(angle, 180.0 - angle)


def _failed(conflicts: list, retry: np.ndarray | None = None) -> Polygons:
    z = np.zeros(0, np.int64)
    retry = np.zeros((0, 2, 2)) if retry is None else retry
    return Polygons(
        z,
        z,
        z,
        z,
        z,
        0,
        np.zeros(0, bool),
        z,
        z,
        np.zeros((0, 2)),
        z,
        np.zeros((0, 2)),
        z,
        conflicts,
        retry,
    )


def _next_in_chain(loop: np.ndarray, closed: np.ndarray) -> np.ndarray:
    """Index of the next node of the same chain (nodes sorted by chain, then parameter).

    A closed chain wraps to its first node; the last node of an open chain is its own next.
    """
    n = len(loop)
    nxt = np.arange(n) + 1
    if n == 0:
        return nxt
    last = np.ones(n, bool)
    last[:-1] = loop[1:] != loop[:-1]
    first_of = np.searchsorted(loop, loop)
    nxt[last] = np.where(closed[loop[last]], first_of[last], np.flatnonzero(last))
    return nxt


def _cells_after(nodes, closed, locate) -> np.ndarray:
    """``(n, 2)``: the cell the curve is in just after each node.

    After a crossing it is the cell entered; after a kept vertex, the cell of the last crossing
    before it — on a closed chain possibly wrapping to the chain's last crossing, on an open
    chain the cell its first crossing leaves, or, with no crossing at all, the cell holding the
    chain's first node (``locate``).
    """
    n = len(nodes.loop)
    out = np.zeros((n, 2), np.int64)
    if n == 0:
        return out
    idx = np.arange(n)
    filled = np.maximum.accumulate(np.where(nodes.is_cross, idx, -1))
    first_of = np.searchsorted(nodes.loop, nodes.loop)
    n_loops = len(closed)
    cidx = idx[nodes.is_cross]
    last_c = np.full(n_loops, -1)
    np.maximum.at(last_c, nodes.loop[cidx], cidx)
    first_c = np.full(n_loops, n)
    np.minimum.at(first_c, nodes.loop[cidx], cidx)
    own = filled >= first_of
    out[own] = nodes.entered[filled[own]]
    lp = nodes.loop
    wrap = ~own & closed[lp]
    out[wrap] = nodes.entered[last_c[lp[wrap]]]
    lead = ~own & ~closed[lp] & (first_c[lp] < n)
    out[lead] = nodes.exited[first_c[lp[lead]]]
    alone = ~own & ~closed[lp] & (first_c[lp] == n)
    if alone.any():
        out[alone] = locate(nodes.xy[first_of[alone]])
    return out


def _locate(grid, xy: np.ndarray, corner_xy) -> np.ndarray:
    """``(k, 2)`` level-0 cells of the moved grid holding each point (INT64_MIN if none)."""
    base = grid.cell_of(xy)
    out = np.full((len(xy), 2), np.iinfo(np.int64).min)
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


def _curve_vertex_range(pa_param, pb_param, loop_count):
    """Curve vertex indices strictly between two node params, as (start, count) (cyclic)."""
    lo = np.floor(pa_param).astype(np.int64) + 1
    hi = np.ceil(pb_param).astype(np.int64) - 1  # inclusive
    span = hi - lo + 1
    wrap = pb_param <= pa_param
    span = np.where(wrap, span + loop_count, span)
    return lo, np.maximum(span, 0)


def _expand(lo, count, loop_first, loop_count):
    """Flatten ranges of cyclic curve vertex indices; returns (owner, vertex index)."""
    owner = np.repeat(np.arange(len(lo)), count)
    off = np.arange(count.sum()) - np.repeat(np.cumsum(count) - count, count)
    rel = lo[owner] - loop_first[owner] + off
    vid = loop_first[owner] + rel % loop_count[owner]
    return owner, vid


def _excursion_depth(idx, nxt, nodes, starts, loop_first_seg, seg_counts, a_xy, b_xy):
    """How far the curve goes from the side it leaves and re-enters between nodes idx → nxt."""
    param, loop, side = nodes.param, nodes.loop, nodes.side
    first = loop_first_seg[loop[idx]]
    count = seg_counts[loop[idx]]
    lo, span = _curve_vertex_range(param[idx], param[nxt[idx]], count)
    owner, vid = _expand(lo, span, first, count)
    depth = np.zeros(len(idx))
    if len(owner):
        sd = side[idx][owner]
        a, b = a_xy[sd], b_xy[sd]
        e = b - a
        dist = np.abs(cross2(e, starts[vid] - a)) / np.linalg.norm(e, axis=1)
        np.maximum.at(depth, owner, dist)
    return depth


def _chord_deviation(param, loop, ch_a, ch_b, pa, pb, starts, loop_first_seg, seg_counts, s):
    if len(ch_a) == 0:
        return np.zeros((0, 2))
    first = loop_first_seg[loop[ch_a]]
    count = seg_counts[loop[ch_a]]
    lo, span = _curve_vertex_range(param[ch_a], param[ch_b], count)
    owner, vid = _expand(lo, span, first, count)
    if len(owner) == 0:
        return np.zeros((0, 2))
    _, dist, _ = closest_on_segments(starts[vid], pa[owner], pb[owner])
    worst = np.zeros(len(ch_a))
    np.maximum.at(worst, owner, dist)
    bad = worst > tol.MAX_CHORD_DEVIATION * s
    return ((pa[bad] + pb[bad]) / 2).reshape(-1, 2)


def _chord_midpoints_on_curve(
    param, loop, ch_a, ch_b, pa, pb, starts, ends, loop_first_seg, seg_counts
):
    """The curve point closest to each chord's middle, searched on the chord's own curve piece."""
    mid = (pa + pb) / 2
    first = loop_first_seg[loop[ch_a]]
    count = seg_counts[loop[ch_a]]
    lo = np.floor(param[ch_a]).astype(np.int64)
    # The last segment of the piece: the one ending at the chord's end (a node at a vertex
    # ends the segment before it; on an open chain there is no segment after its last vertex).
    hi = np.ceil(param[ch_b]).astype(np.int64) - 1
    span = hi - lo + 1
    span = np.where(param[ch_b] <= param[ch_a], span + count, span)
    owner, sid = _expand(lo, span, first, count)
    q, dist, _ = closest_on_segments(mid[owner], starts[sid], ends[sid])
    best = np.full(len(ch_a), np.inf)
    np.minimum.at(best, owner, dist)
    pick = np.flatnonzero(dist == best[owner])
    out = mid.copy()
    out[owner[pick]] = q[pick]
    return out


def _cycle_labels(nxt: np.ndarray) -> np.ndarray:
    """Label each element of a permutation by the smallest index of its cycle (pointer doubling)."""
    lab = np.arange(len(nxt))
    jump = nxt.copy()
    for _ in range(max(1, int(np.ceil(np.log2(max(len(nxt), 2)))) + 1)):
        lab = np.minimum(lab, lab[jump])
        jump = jump[jump]
    return lab


def _point_line_distance(p, a, b) -> np.ndarray:
    """Distances ``(k,)`` of points ``p`` from the lines through ``a`` and ``b`` (all ``(k, 2)``)."""
    return np.abs(cross2(b - a, p - a)) / np.hypot(*(b - a).T)


def _twins(blocks: list[int]) -> np.ndarray:
    """Twin of each half-edge when each block of edges stores its forward then backward halves."""
    twin = np.empty(2 * sum(blocks), np.int64)
    off = 0
    for nb in blocks:
        f = np.arange(off, off + nb)
        twin[f] = f + nb
        twin[f + nb] = f
        off += 2 * nb
    return twin


def _next_half_edges(h_tail, tail_xy, head_xy, twin, node_keys) -> np.ndarray:
    """``next(h)``: the outgoing half-edge at head(h) just clockwise of twin(h).

    Following ``next`` walks each face with the face on the left, counter-clockwise.
    """
    n_half = len(h_tail)
    d = head_xy - tail_xy
    ang = np.arctan2(d[:, 1], d[:, 0])
    tail_id = np.searchsorted(node_keys, h_tail)
    o = np.lexsort((ang, tail_id))
    rank = np.empty(n_half, np.int64)
    rank[o] = np.arange(n_half)
    starts_at = np.searchsorted(tail_id[o], np.arange(len(node_keys)))
    ends_at = np.searchsorted(tail_id[o], np.arange(len(node_keys)), side="right")
    r = rank[twin]
    v = tail_id[twin]
    return o[np.where(r > starts_at[v], r - 1, ends_at[v] - 1)]


def _interior_angle(a, b, c) -> np.ndarray:
    """Interior angle (degrees, 0–360) at ``b`` of a counter-clockwise polygon ``… a b c …``."""
    u, w = c - b, a - b
    ang = np.degrees(np.arctan2(cross2(u, w), np.einsum("ij,ij->i", u, w)))
    return np.where(ang < 0, ang + 360.0, ang)


def _convex_diagonals(faces, face, nxt_h, h_head, head_xy, h_left, face_region, sharp_keys):
    """Diagonals that split each of ``faces`` into convex polygons, wide sharp corners split.

    A polygon is walked from its half-edges; while it has a corner to split (reflex, or wider
    than ``MAX_FEATURE_WEDGE`` at a sharp vertex), the diagonal from that corner to the visible
    vertex that best bisects it is added and both halves are treated again. Loops over the few
    polygons around sharp vertices only. Returns ``(tail keys, head keys, cell keys, regions)``.
    """
    tails, heads, cells, regions = [], [], [], []
    sharp = set(sharp_keys.tolist())
    for f in faces.tolist():
        h0 = int(np.flatnonzero(face == f)[0])
        ring, h = [], h0
        while True:
            ring.append(h)
            h = int(nxt_h[h])
            if h == h0:
                break
        keys = [int(h_head[h]) for h in ring]
        xy = head_xy[ring]
        cell = int(h_left[h0])
        region = int(face_region[f])
        stack = [list(range(len(keys)))]
        while stack:
            poly = stack.pop()
            cut = _best_split(poly, keys, xy, sharp)
            if cut is None:
                continue
            i, j = cut
            tails.append(keys[poly[i]])
            heads.append(keys[poly[j]])
            cells.append(cell)
            regions.append(region)
            a, b = min(i, j), max(i, j)
            stack.append(poly[a : b + 1])
            stack.append(poly[b:] + poly[: a + 1])
    as_array = [np.asarray(x, dtype=np.int64) for x in (tails, heads, cells, regions)]
    return tuple(as_array)


def _best_split(poly, keys, xy, sharp):
    """``(i, j)``: split corner ``i`` of ``poly`` towards vertex ``j``; None if none is needed."""
    n = len(poly)
    if n <= 3:
        return None
    p = xy[poly]
    ang = _interior_angle(np.roll(p, 1, axis=0), p, np.roll(p, -1, axis=0))
    need = (ang >= 180.0 - 1e-9) | (
        (ang > tol.MAX_FEATURE_WEDGE) & np.array([keys[v] in sharp for v in poly])
    )
    if not need.any():
        return None
    i = int(np.argmax(np.where(need, ang, -1.0)))
    edges = shapely.linestrings(np.stack([p, np.roll(p, -1, axis=0)], axis=1))
    polygon = shapely.Polygon(p)
    best = None
    out_dir = p[(i + 1) % n] - p[i]
    for j in range(n):
        if j in (i, (i + 1) % n, (i - 1) % n):
            continue
        seg = shapely.LineString([p[i], p[j]])
        if not polygon.contains(seg.interpolate(0.5, normalized=True)):
            continue
        touching = shapely.intersects(edges, seg)
        touching[[i, (i - 1) % n, j, (j - 1) % n]] = False
        if touching.any():
            continue
        d = p[j] - p[i]
        a1 = np.degrees(np.arctan2(cross2(out_dir, d), np.dot(out_dir, d))) % 360.0
        back = p[(j + 1) % n] - p[j]
        b1 = np.degrees(np.arctan2(cross2(back, -d), np.dot(back, -d))) % 360.0
        # The diagonal splits corner i into a1 and ang[i] - a1, and corner j into b1 and
        # ang[j] - b1: take the one whose smallest new angle is largest (bisecting corner i
        # alone can cut a sliver off the far corner).
        score = min(a1, ang[i] - a1, b1, ang[j] - b1)
        if best is None or score > best[0]:
            best = (score, j)
    return None if best is None else (i, best[1])
