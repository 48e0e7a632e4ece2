"""Cut: intersect the repelled grid with the curves into 3–6-sided polygons (paper 2.3).

Works on the cells near the curves of one depth (every cell the curves can reach after
repelling), in the steps of the paper:

1. **Crossings** of the curves with the moved cell sides (``crossings.py``).
2. **Nodes** along each chain: its crossings and kept vertices in curve order, shallow
   excursions dropped (``nodes.py``).
3. **Chords** between consecutive nodes, checked to resolve the curve at this cell size
   (``chords.py``); kept vertices and isolated points keep clear of their cell's sides.
4. **Stars (Fig. 6).** Every kept vertex and isolated point splits its cell by spokes
   (``spokes.py``).
5. **Polygons.** The sides of the subdivided cells (split at crossings and spoke ends), the
   chords and the spokes form a planar graph whose faces inside one cell are the polygons,
   made convex (``halfedges.py``); each edge gets the node that subdivides it, a chord's on
   the curve.

Anything unresolved is a conflict returned in ``Polygons.conflicts``, and the caller refines.

Invariant handed on: the polygons inside the domain tile it (up to chord error), each is convex
and counter-clockwise, and two polygons sharing a side segment, chord or diagonal use the same
two end nodes — so midpoint subdivision keyed by those nodes is conforming.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
import shapely

from . import tolerances as tol
from .chords import Chords, chord_conflicts, chord_midpoints_on_curve, chords_of, node_keys
from .conflicts import Conflict, Reason
from .crossings import CrossingTable, SideCrossings, side_crossings
from .curves import Curves
from .geometry import cell_side_clearance
from .halfedges import CHORD_BACKWARD, CHORD_FORWARD, Edges, Faces, polygon_faces
from .keys import NONGRID, KeyTable, cell_keys, cells_around, corner_cells, grid_key
from .nodes import NO_CELL, NodeWalk, chain_nodes, locate, walk
from .quadtree import Grid
from .spokes import Spokes, Stars, spokes

if TYPE_CHECKING:
    from .memo import Memo
    from .zonemap import CutZone


#: A Fig. 6 split reaches the cells across its star's cell's sides (the bulges), so the cells
#: within this many of the star's cell must all be meshed at one depth. Checked before cutting
#: on the star's lattice cell, and after repelling on the cell it moved into (``cut.cut``): a
#: star near a side may move into the neighbour's cell, which the check before cutting cannot
#: know. (It used to be 2 around the lattice cell, every cell the split could reach wherever
#: the star moved: on text, with corners two to four cells apart, a tilt zone grew over one
#: block after another until it covered the word.)
SPLIT_REACH = 1


def straddles_border(allowed, block: np.ndarray, reach: int = SPLIT_REACH) -> np.ndarray:
    """``(k,) bool``: the kept vertices or points in the cells ``block (k, 2)`` with a cell
    within ``reach`` of theirs that ``allowed(cells)`` refuses: their split would straddle a
    border."""
    inside = allowed(cells_around(block, reach)).reshape(len(block), (2 * reach + 1) ** 2)
    return ~inside.all(axis=1)


@dataclass(frozen=True)
class Polygons:
    """The cut polygons inside the domain as half-edges, ready for midpoint subdivision.

    Each half-edge ``h`` runs ``tail[h] → head[h]`` (node keys) counter-clockwise around polygon
    ``face[h]``; ``nxt[h]`` is the next half-edge of the same polygon; ``mid[h]`` is the key of
    the node that subdivides its edge (shared by the twin in the neighbouring polygon).
    ``node_keys``/``node_xy`` give positions of every key used (``(n,)``, ``(n, 2)``); a chord's
    midpoint is placed on the curve (``chord_mid_keys`` are those midpoints), and
    ``face_bent (n_faces,)`` marks the polygons beside a chord whose midpoint moved far for
    them (``BENT_MIDPOINT``): their centres are searched (``assemble``).
    ``face_cut (n_faces,)`` tells which polygons touch a chord (cut) rather than being a whole
    deformed cell; ``face_region (n_faces,)`` is each polygon's region. ``d_cells`` are the
    packed keys of the cells meshed by subdivision (D); ``conflicts`` lists where the cut is
    not resolved at this cell size (empty when it is); ``retry_segments (r, 2, 2)`` are chords
    that pass too close to a cell corner: repelling the corners from them too, at the same
    size, usually resolves it. ``crossings`` is the crossing table (what the tilt measures)
    and ``step1`` the cut's step 1 (``side_crossings``), which a cut with a few corners moved
    updates rather than computes whole (``level.LevelCutter.recut``).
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
    face_bent: np.ndarray
    d_cells: np.ndarray
    conflicts: list[Conflict]
    retry_segments: np.ndarray
    crossings: CrossingTable | None = None
    step1: SideCrossings | None = None

    @classmethod
    def unresolved(cls, conflicts: list[Conflict], retry: np.ndarray | None = None) -> Polygons:
        """No polygons: the cut is not resolved at ``conflicts``."""
        z = np.zeros(0, np.int64)
        retry = np.zeros((0, 2, 2)) if retry is None else retry
        return cls(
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
            np.zeros(0, bool),
            z,
            conflicts,
            retry,
        )


def cut(
    grid: Grid,
    cells: np.ndarray,
    moved_keys: np.ndarray,
    moved_xy: np.ndarray,
    curves: Curves,
    kept: np.ndarray,
    tree: shapely.STRtree,
    region_of,
    points: np.ndarray | None = None,
    chains: np.ndarray | None = None,
    pre: SideCrossings | None = None,
    zone: CutZone | None = None,
    widest_part: float = tol.MAX_KEPT_WEDGE,
    memo: Memo | None = None,
) -> Polygons:
    """Cut the cells ``cells (k, 2)`` near the curves; see the module docstring.

    ``moved_keys``/``moved_xy`` are the repelled lattice corners (packed lattice keys);
    ``curves`` the chains as flat arrays; ``kept (V,) bool`` the vertices kept exactly;
    ``region_of(xy)`` the region holding each point (−1 outside); ``points (p, 2)`` the
    isolated points, which with the free ends of hanging curves are split as in Fig. 6.
    ``chains (n_chains,) bool`` are the chains this cut meshes (default all): the others lie
    in other bands (``bands.py``), so a closed one that crosses none of these cells is not a
    loop inside a cell, and one that crosses a side fails the cut (``OTHER_BAND``: the bands
    are too close to have two sizes). ``pre`` is step 1 already done (``side_crossings`` of the
    same corners; its cells replace ``cells``). ``zone`` (``zonemap.CutZone``) says which cells
    this cut may mesh, which it must subdivide although they are neither cut nor deformed, and
    on which sides the middle is a node of the polygons; with it, curves may leave into another
    depth's cells. ``widest_part`` is the widest angle the variant allows a quad at a kept
    vertex (``spokes.spokes``). ``memo`` remembers the spokes chosen (``spokes.spokes``)
    across the cuts of one ``quad_mesh`` call.
    """
    s = grid.size
    if pre is None:
        pre = side_crossings(grid, cells, moved_keys, moved_xy, curves, tree)
    crossing_chains = curves.chain[pre.gj]
    if zone is None and chains is not None and not chains[crossing_chains].all():
        # A curve of another band reaches these cells: the bands are too close for two sizes.
        return Polygons.unresolved([Conflict(Reason.OTHER_BAND, pre.cx[~chains[crossing_chains]])])
    meshed = curves.closed if chains is None else curves.closed & chains
    nodes, conflicts = chain_nodes(pre, curves, kept, meshed, zone, s)
    walked, more = walk(nodes, curves.closed, grid, pre.corner_xy, zone)
    conflicts += more
    if walked is None:
        return Polygons.unresolved(conflicts)
    key = node_keys(walked.nodes)
    chords = chords_of(walked, key, curves, zone)
    pts = np.zeros((0, 2)) if points is None else np.asarray(points, np.float64).reshape(-1, 2)
    apex = np.concatenate([walked.nodes.xy[walked.nodes.kept], pts])
    more, retry = chord_conflicts(chords, walked, curves, apex, pre.corner_xy, s)
    conflicts += more
    pt_cell = locate(grid, pts, pre.corner_xy) if len(pts) else np.zeros((0, 2), np.int64)
    if np.any(pt_cell[:, 0] == NO_CELL):
        conflicts.append(Conflict(Reason.NUMERIC, pts[pt_cell[:, 0] == NO_CELL]))
        return Polygons.unresolved(conflicts, retry)
    conflicts += _crowded_stars(walked, pts, pt_cell, pre.corner_xy, s)
    if conflicts:
        return Polygons.unresolved(conflicts, retry)
    stars = _stars(walked, key, pts, pt_cell, curves)
    if zone is not None and len(stars):
        # The split reaches the star's (moved) cell and the cells across its sides, so all of
        # them are meshed at this depth: the star's cell has no side on a zone's border.
        at_border = straddles_border(zone.allowed, stars.cell)
        if at_border.any():
            return Polygons.unresolved([Conflict(Reason.CORNER_AT_BORDER, stars.xy[at_border])])
    crossed = walked.nodes.take(walked.nodes.is_cross)
    n_nodes, n_pts = len(key), len(pts)
    split = spokes(stars, chords, crossed, pre, n_nodes + n_pts, widest_part, memo)
    if not split.ok:
        return Polygons.unresolved(list(split.conflicts))
    return _polygons(pre, walked, key, chords, split.value, pts, curves, region_of, zone)


def _crowded_stars(walked: NodeWalk, pts, pt_cell, corner_xy, s) -> list[Conflict]:
    """Kept vertices and isolated points keep ``MIN_KEPT_CLEARANCE`` from their cell's
    sides (and each is alone in its cell: ``spokes`` checks that)."""
    kept_nodes = np.flatnonzero(walked.nodes.kept)
    star_xy = np.concatenate([walked.nodes.xy[kept_nodes], pts])
    star_cell = np.concatenate([walked.cell[kept_nodes], pt_cell])
    if len(star_xy) == 0:
        return []
    dside = cell_side_clearance(star_xy, star_cell, corner_xy)
    close = dside < tol.MIN_KEPT_CLEARANCE * s
    return [Conflict(Reason.CROWDED_CORNERS, star_xy[close])] if close.any() else []


def _stars(walked: NodeWalk, key, pts, pt_cell, curves: Curves) -> Stars:
    """One star per kept vertex (a junction has a node per chain end) and per isolated point;
    the points' keys follow the nodes'."""
    kept_nodes = np.flatnonzero(walked.nodes.kept)
    _, first_of_key = np.unique(key[kept_nodes], return_index=True)
    star_nodes = kept_nodes[first_of_key]
    n_pts = len(pts)
    pt_key = _point_keys(key, pts)
    return Stars(
        xy=np.concatenate([walked.nodes.xy[star_nodes], pts]),
        key=np.concatenate([key[star_nodes], pt_key]),
        cell=np.concatenate([walked.cell[star_nodes], pt_cell]),
        strict=np.concatenate([curves.tip[walked.nodes.vertex[star_nodes]], np.ones(n_pts, bool)]),
    )


def _point_keys(key: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """The node keys of the isolated points: after the chains' nodes ``key``."""
    return NONGRID + len(key) + np.arange(len(pts), dtype=np.int64)


class _SideEdges(NamedTuple):
    """The pieces of the subdivided cells' sides between their nodes: ``tail``, ``head``
    keys, the ``side`` each is on, its midpoint key ``mid`` (a whole side's is its lattice
    middle), whether that midpoint is a transition side's middle (``at_middle``), and the
    first key still free."""

    tail: np.ndarray
    head: np.ndarray
    side: np.ndarray
    mid: np.ndarray
    at_middle: np.ndarray
    next_free: int


def _polygons(pre, walked, key, chords: Chords, split: Spokes, pts, curves, region_of, zone):
    """Steps 5 of the module: the graph's faces, their midpoints, the ``Polygons``."""
    d_cells = _subdivided_cells(pre, chords, split, zone)
    n_fixed = len(key) + len(pts) + len(split.key)
    sides = _side_edges(pre, d_cells, walked, key, split, zone, n_fixed)
    d_table = KeyTable(d_cells)
    left_key, right_key = cell_keys(pre.side_left), cell_keys(pre.side_right)
    lk = np.where(d_table.contains(left_key), left_key, -1)
    rk = np.where(d_table.contains(right_key), right_key, -1)
    n_ch = len(chords)
    chord_mid = NONGRID + sides.next_free + np.arange(n_ch, dtype=np.int64)
    edges = Edges(
        sides.tail,
        sides.head,
        lk[sides.side],
        rk[sides.side],
        sides.mid,
        chords.key_a,
        chords.key_b,
        chords.cell_key,
        chords.left,
        chords.right,
        chord_mid,
    )
    pt_key = _point_keys(key, pts)
    a_key = grid_key(2 * pre.side_a[:, 0], 2 * pre.side_a[:, 1])
    b_key = grid_key(2 * pre.side_b[:, 0], 2 * pre.side_b[:, 1])
    uk, ui = np.unique(np.concatenate([a_key, b_key, key, pt_key, split.key]), return_index=True)
    uxy = np.concatenate([pre.a_xy, pre.b_xy, walked.nodes.xy, pts, split.xy])[ui]
    positions = KeyTable(uk, uxy)
    kept_keys = np.concatenate([key[walked.nodes.kept], pt_key])
    faces = polygon_faces(
        edges, split.edges, positions, region_of, kept_keys, sides.next_free + n_ch
    )
    if not faces.ok:
        return Polygons.unresolved(list(faces.conflicts))
    faces = faces.value
    mid_keys = np.concatenate([sides.mid, chord_mid, faces.diagonal_mid])
    mid_xy, bent = _midpoints(faces, sides, chords, walked, pre, curves)
    kept = np.flatnonzero(faces.keep)
    new_index = np.full(len(faces.face), -1, np.int64)
    new_index[kept] = np.arange(len(kept))
    fids, f_compact = np.unique(faces.face[kept], return_inverse=True)
    n_side = len(sides.tail)
    chord_mid_xy = mid_xy[n_side : n_side + n_ch]
    return Polygons(
        tail=faces.tail[kept],
        head=faces.head[kept],
        nxt=new_index[faces.nxt[kept]],
        face=f_compact,
        mid=faces.mid[kept],
        n_faces=len(fids),
        face_cut=faces.has_chord[fids],
        face_region=faces.region[fids],
        node_keys=np.concatenate([uk, mid_keys]),
        node_xy=np.concatenate([uxy, mid_xy]),
        chord_mid_keys=chord_mid,
        face_bent=np.isin(fids, bent),
        d_cells=d_cells,
        conflicts=[],
        retry_segments=np.zeros((0, 2, 2)),
        crossings=_crossing_table(walked, chords, chord_mid_xy, pre, curves),
        step1=pre,
    )


def _subdivided_cells(pre: SideCrossings, chords: Chords, split: Spokes, zone) -> np.ndarray:
    """Sorted keys of the cells meshed by subdivision (D): the cut ones (holding a chord),
    the deformed ones (around a moved corner), the spokes' cells, and a zone's ring."""
    moved_cells = corner_cells(pre.moved_keys)
    around_moved = cell_keys(moved_cells)
    if zone is not None:
        around_moved = np.concatenate([around_moved[zone.allowed(moved_cells)], zone.subdivided])
    d_cells = np.unique(np.concatenate([chords.cell_key, around_moved, split.cells]))
    assert KeyTable(cell_keys(pre.cells)).contains(d_cells).all(), "a deformed cell was not cut"
    return d_cells


def _side_edges(pre: SideCrossings, d_cells, walked: NodeWalk, key, split: Spokes, zone, n_fixed):
    """The sides of the subdivided cells, split at the crossings and spoke ends on them:
    whole sides; corner A → first node; node → node; last node → corner B. A whole side's
    midpoint is on the doubled lattice (shared with the templates of an uncut neighbour);
    partial sides get new keys from ``n_fixed``. On a transition side (a finer depth's cells
    across), the side's middle — the finer cells' shared corner — is the midpoint of the piece
    that holds it (the assembly templates the quads there against the finer cells' nodes)."""
    d_table = KeyTable(d_cells)
    side_is_d = d_table.contains(cell_keys(pre.side_left)) | d_table.contains(
        cell_keys(pre.side_right)
    )
    dsides = np.flatnonzero(side_is_d)
    a_key = grid_key(2 * pre.side_a[:, 0], 2 * pre.side_a[:, 1])
    b_key = grid_key(2 * pre.side_b[:, 0], 2 * pre.side_b[:, 1])
    # Crossings (and the side ends of spokes) on D sides, sorted along each side.
    nodes = walked.nodes
    cross_nodes = np.flatnonzero(nodes.is_cross)
    cross_nodes = cross_nodes[side_is_d[nodes.side[cross_nodes]]]
    cs = np.concatenate([nodes.side[cross_nodes], split.side])
    ct = np.concatenate([nodes.t[cross_nodes], split.t])
    ckey = np.concatenate([key[cross_nodes], split.key])
    o = np.lexsort((ct, cs))
    cs, ckey, t_sorted = cs[o], ckey[o], ct[o]
    first_on_side = np.ones(len(cs), bool)
    first_on_side[1:] = cs[1:] != cs[:-1]
    last_on_side = np.ones(len(cs), bool)
    last_on_side[:-1] = cs[1:] != cs[:-1]
    crossed = np.zeros(len(pre.side_key), bool)
    crossed[cs] = True
    whole = dsides[~crossed[dsides]]
    inner = np.flatnonzero(~last_on_side)
    tail = np.concatenate([a_key[whole], a_key[cs[first_on_side]], ckey[inner], ckey[last_on_side]])
    head = np.concatenate(
        [b_key[whole], ckey[first_on_side], ckey[inner + 1], b_key[cs[last_on_side]]]
    )
    side = np.concatenate([whole, cs[first_on_side], cs[inner], cs[last_on_side]])
    n_edges, n_whole = len(tail), len(whole)
    mid = np.concatenate(
        [pre.side_key[whole], NONGRID + n_fixed + np.arange(n_edges - n_whole, dtype=np.int64)]
    )
    at_middle = np.zeros(n_edges, bool)
    if zone is not None and len(zone.transition_sides):
        first_i, last_i = np.flatnonzero(first_on_side), np.flatnonzero(last_on_side)
        # Each side edge's parameter range along its side, in the order of the blocks above.
        t0 = np.concatenate([np.zeros(n_whole + len(first_i)), t_sorted[inner], t_sorted[last_i]])
        t1 = np.concatenate(
            [np.ones(n_whole), t_sorted[first_i], t_sorted[inner + 1], np.ones(len(last_i))]
        )
        at_middle = np.isin(pre.side_key[side], zone.transition_sides) & (t0 < 0.5) & (t1 > 0.5)
        at_middle[:n_whole] = False  # a whole side's midpoint is its middle already
        mid[at_middle] = pre.side_key[side[at_middle]]
    return _SideEdges(tail, head, side, mid, at_middle, n_fixed + (n_edges - n_whole))


def _midpoints(faces: Faces, sides: _SideEdges, chords: Chords, walked, pre, curves):
    """The position of every edge's midpoint node (sides, chords, diagonals, in that order):
    sides and diagonals at the edge middle (a transition side's middle exactly), chords on the
    curve; and the (uncompacted) faces beside a chord whose midpoint moved far for them."""
    n_side, n_ch = len(sides.tail), len(chords)
    n_diag = len(faces.diagonals.tail)
    e_first = np.concatenate(
        [
            np.arange(n_side),
            2 * n_side + np.arange(n_ch),
            2 * n_side + 2 * n_ch + np.arange(n_diag),
        ]
    )
    mid_xy = (faces.tail_xy[e_first] + faces.head_xy[e_first]) / 2
    at = sides.at_middle
    if at.any():
        mid_xy[np.flatnonzero(at)] = (pre.a_xy[sides.side[at]] + pre.b_xy[sides.side[at]]) / 2
    bent = np.zeros(0, np.int64)
    if n_ch:
        plain = mid_xy[n_side : n_side + n_ch]
        mid_xy[n_side : n_side + n_ch], bent = _chord_midpoints(
            faces, n_side, plain, chords, walked, curves
        )
    return mid_xy, bent


def _chord_midpoints(faces: Faces, n_side: int, plain, chords: Chords, walked, curves: Curves):
    """Each chord's midpoint on the curve (the curve's point nearest the chord's middle
    ``plain``: every boundary vertex lies on its curve), and the faces beside a chord whose
    midpoint moved more than ``BENT_MIDPOINT`` of its distance to the face's centre: at the
    vertex average such a face's quads flatten towards 180°, so its centre is searched
    (``n_side``: how many side edges come first)."""
    nodes = walked.nodes
    on_curve = chord_midpoints_on_curve(
        nodes.param, nodes.chain, chords.a, chords.b, chords.pa, chords.pb, curves
    )
    n_ch = len(chords)
    kept = np.flatnonzero(faces.keep)
    h_chord = kept[(faces.kind[kept] == CHORD_FORWARD) | (faces.kind[kept] == CHORD_BACKWARD)]
    chord_of = np.where(faces.kind[h_chord] == CHORD_FORWARD, h_chord, h_chord - n_ch) - 2 * n_side
    face = faces.face[h_chord]
    reach = np.linalg.norm(faces.centre[face] - plain[chord_of], axis=1)
    shift = np.linalg.norm(on_curve - plain, axis=1)[chord_of]
    return on_curve, np.unique(face[shift > tol.BENT_MIDPOINT * reach])


def _crossing_table(walked: NodeWalk, chords: Chords, chord_mid, pre, curves) -> CrossingTable:
    """The table of every crossing, with the directions to the midpoints of the chords before
    and after it (NaN where the chain ends)."""
    nodes = walked.nodes
    cross = np.flatnonzero(nodes.is_cross)
    n = len(nodes.param)
    mid_of_before = np.full((n, 2), np.nan)
    mid_of_after = np.full((n, 2), np.nan)
    mid_of_before[chords.b] = chord_mid
    mid_of_after[chords.a] = chord_mid
    x = nodes.xy[cross]
    toward = np.stack([mid_of_before[cross] - x, mid_of_after[cross] - x], axis=1)
    return CrossingTable.of(pre, nodes.side[cross], nodes.param[cross], x, toward, curves)
