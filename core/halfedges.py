"""Faces of the cut's planar graph, found with half-edges (paper 2.3).

The cell sides of the subdivided cells (split at crossings and spoke ends), the chords and the
diagonals (spokes, convex splits) form a planar graph. Each edge is two half-edges; the next
half-edge of a face is the clockwise neighbour of the twin at the head vertex, so following
``next`` walks each face counter-clockwise with the face on the left, all vectorised. A face
inside one subdivided cell is a polygon; its region is the one its chords give, or, if it
touches no chord, the region holding its vertex average. A meshed polygon with a reflex corner,
or a kept vertex wider than ``MAX_KEPT_WEDGE``, is split by the diagonal whose smallest new
angle is largest, and the faces are found again, so every polygon is convex.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import shapely

from . import tolerances as tol
from .conflicts import Attempt, Conflict, Reason
from .geometry import cross2, interior_angle
from .keys import NONGRID, KeyTable

#: Region label of a half-edge that does not know the region on its left (a cell side).
UNKNOWN = -2

#: Kinds of half-edge.
SIDE, CHORD_FORWARD, CHORD_BACKWARD, DIAGONAL = 0, 1, 2, 3


class Diagonals(NamedTuple):
    """Edges inside a cell that split a polygon, ``(d,)`` each: ``tail`` and ``head`` node
    keys, the ``cell`` key they lie in, the ``region`` of the polygon they split."""

    tail: np.ndarray
    head: np.ndarray
    cell: np.ndarray
    region: np.ndarray

    @classmethod
    def none(cls) -> Diagonals:
        z = np.zeros(0, np.int64)
        return cls(z, z, z, z)

    def plus(self, other: Diagonals) -> Diagonals:
        return Diagonals(*(np.concatenate([a, b]) for a, b in zip(self, other)))


class Edges(NamedTuple):
    """The graph's edges but the diagonals, each once: the side pieces (``side_tail``,
    ``side_head`` keys, the cell keys on their ``side_left`` and ``side_right`` (−1: not
    subdivided), their midpoint keys ``side_mid``) and the chords (``chord_tail``,
    ``chord_head``, ``chord_cell`` key, the regions ``chord_left``, ``chord_right``, midpoint
    keys ``chord_mid``)."""

    side_tail: np.ndarray
    side_head: np.ndarray
    side_left: np.ndarray
    side_right: np.ndarray
    side_mid: np.ndarray
    chord_tail: np.ndarray
    chord_head: np.ndarray
    chord_cell: np.ndarray
    chord_left: np.ndarray
    chord_right: np.ndarray
    chord_mid: np.ndarray


@dataclass(frozen=True)
class Faces:
    """The half-edges of the graph, ``(h,)``, forward then backward of each edge: sides,
    chords, diagonals. ``tail``, ``head``, ``mid`` node keys, ``kind``, the subdivided cell on
    the ``left`` (key, −1 if none), ``nxt`` the next half-edge of the face, ``face`` its label;
    ``tail_xy``, ``head_xy``; per face label,
    ``region``, ``has_chord``, vertex average ``centre``; ``keep`` the half-edges of meshed
    polygons; ``diagonals`` and their midpoint keys ``diagonal_mid``."""

    tail: np.ndarray
    head: np.ndarray
    mid: np.ndarray
    kind: np.ndarray
    left: np.ndarray
    nxt: np.ndarray
    face: np.ndarray
    tail_xy: np.ndarray
    head_xy: np.ndarray
    region: np.ndarray
    has_chord: np.ndarray
    centre: np.ndarray
    keep: np.ndarray
    diagonals: Diagonals
    diagonal_mid: np.ndarray


def polygon_faces(
    edges: Edges, diagonals: Diagonals, positions: KeyTable, region_of, kept_keys, next_free
) -> Attempt[Faces]:
    """The faces of the graph, every meshed polygon convex (module docstring); new midpoint
    keys for the diagonals from ``next_free``. Fails where a face has contradictory regions
    (two curves closer than the cell) or a corner cannot be split."""
    for attempt in range(2):
        faces = _faces(edges, diagonals, positions, region_of, next_free)
        if not faces.ok:
            return faces
        faces = faces.value
        # Corners of meshed polygons: a reflex one, or a wide one at a kept vertex, is split.
        nxt_xy = positions[faces.head[faces.nxt]]
        tail_xy, head_xy = faces.tail_xy, faces.head_xy
        turn = cross2(head_xy - tail_xy, nxt_xy - head_xy)
        wide = interior_angle(tail_xy, head_xy, nxt_xy) > tol.MAX_KEPT_WEDGE
        split = faces.keep & ((turn <= 0) | (wide & np.isin(faces.head, kept_keys)))
        if not split.any():
            return Attempt.made(faces)
        if attempt == 1:
            return Attempt.failed(Conflict(Reason.CROWDED_CORNERS, head_xy[split]))
        more = _convex_diagonals(np.unique(faces.face[split]), faces, kept_keys)
        if len(more.tail) == 0:
            return Attempt.failed(Conflict(Reason.CROWDED_CORNERS, head_xy[split]))
        diagonals = diagonals.plus(more)
    raise AssertionError("unreachable")


def _faces(edges: Edges, diag: Diagonals, positions: KeyTable, region_of, next_free):
    """The half-edges, their faces and the faces' regions (one round of ``polygon_faces``)."""
    n_side, n_ch, n_diag = len(edges.side_tail), len(edges.chord_tail), len(diag.tail)
    diag_mid = NONGRID + next_free + np.arange(n_diag, dtype=np.int64)
    tail = np.concatenate(
        [edges.side_tail, edges.side_head, edges.chord_tail, edges.chord_head, diag.tail, diag.head]
    )
    head = np.concatenate(
        [edges.side_head, edges.side_tail, edges.chord_head, edges.chord_tail, diag.head, diag.tail]
    )
    left = np.concatenate(
        [
            edges.side_left,
            edges.side_right,
            edges.chord_cell,
            edges.chord_cell,
            diag.cell,
            diag.cell,
        ]
    )
    kind = np.concatenate(
        [
            np.full(2 * n_side, SIDE, np.int8),
            np.full(n_ch, CHORD_FORWARD, np.int8),
            np.full(n_ch, CHORD_BACKWARD, np.int8),
            np.full(2 * n_diag, DIAGONAL, np.int8),
        ]
    )
    # The region on the left of each half-edge where it is known: a chord's left and right
    # regions; a diagonal's, the region of the polygon it split.
    unknown = np.full(2 * n_side, UNKNOWN, np.int64)
    region = np.concatenate(
        [unknown, edges.chord_left, edges.chord_right, diag.region, diag.region]
    )
    mid = np.concatenate(
        [edges.side_mid, edges.side_mid, edges.chord_mid, edges.chord_mid, diag_mid, diag_mid]
    )
    twin = _twins([n_side, n_ch, n_diag])
    tail_xy, head_xy = positions[tail], positions[head]
    nxt = _next_half_edges(tail, tail_xy, head_xy, twin, positions.keys)
    face = _cycle_labels(nxt)
    labels = _face_regions(face, left, region, kind, tail_xy, region_of)
    if not labels.ok:
        return labels
    face_region, has_chord, centre, keep = labels.value
    return Attempt.made(
        Faces(
            tail,
            head,
            mid,
            kind,
            left,
            nxt,
            face,
            tail_xy,
            head_xy,
            face_region,
            has_chord,
            centre,
            keep,
            diag,
            diag_mid,
        )
    )


def _face_regions(face, left, region, kind, tail_xy, region_of):
    """Per face label: its region, whether it touches a chord, its vertex average; and the
    half-edges of meshed polygons (faces inside one subdivided cell, in a region)."""
    n_half = len(face)
    # Faces inside one D cell: every half-edge has the same D left cell.
    fmin = np.full(n_half, np.iinfo(np.int64).max)
    fmax = np.full(n_half, np.iinfo(np.int64).min)
    np.minimum.at(fmin, face, left)
    np.maximum.at(fmax, face, left)
    piece = (fmin[face] >= 0) & (fmin[face] == fmax[face])
    known = region != UNKNOWN
    rmax = np.full(n_half, UNKNOWN, np.int64)
    rmin = np.full(n_half, np.iinfo(np.int64).max)
    np.maximum.at(rmax, face[known], region[known])
    np.minimum.at(rmin, face[known], region[known])
    contradictory = piece & known & (rmin[face] != rmax[face])
    if contradictory.any():
        return Attempt.failed(Conflict(Reason.CLOSE_CURVES, tail_xy[contradictory]))
    has_chord = np.zeros(n_half, bool)
    np.logical_or.at(has_chord, face, (kind == CHORD_FORWARD) | (kind == CHORD_BACKWARD))
    # Faces touching no chord or diagonal: the region holding their vertex average.
    cnt = np.bincount(face, minlength=n_half).astype(np.float64)
    centre = (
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
        face_region[unlabelled] = region_of(centre[unlabelled])
    keep = piece & (face_region[face] >= 0)
    return Attempt.made((face_region, has_chord, centre, keep))


def _cycle_labels(nxt: np.ndarray) -> np.ndarray:
    """Label each element of a permutation by the smallest index of its cycle (pointer doubling)."""
    lab = np.arange(len(nxt))
    jump = nxt.copy()
    for _ in range(max(1, int(np.ceil(np.log2(max(len(nxt), 2)))) + 1)):
        lab = np.minimum(lab, lab[jump])
        jump = jump[jump]
    return lab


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


def _convex_diagonals(which, faces: Faces, kept_keys) -> Diagonals:
    """Diagonals that split each of the faces ``which`` into convex polygons, wide corners at
    kept vertices split.

    A polygon is walked from its half-edges; while it has a corner to split (reflex, or wider
    than ``MAX_KEPT_WEDGE`` at a kept vertex), the diagonal from that corner to the visible
    vertex that best bisects it is added and both halves are treated again. Loops over the few
    polygons around kept vertices only.
    """
    tails, heads, cells, regions = [], [], [], []
    sharp = set(kept_keys.tolist())
    face, nxt_h, h_head, head_xy = faces.face, faces.nxt, faces.head, faces.head_xy
    h_left, face_region = faces.left, faces.region
    for f in which.tolist():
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
    return Diagonals(*(np.asarray(x, dtype=np.int64) for x in (tails, heads, cells, regions)))


def _best_split(poly, keys, xy, sharp):
    """``(i, j)``: split corner ``i`` of ``poly`` towards vertex ``j``; None if none is needed."""
    n = len(poly)
    if n <= 3:
        return None
    p = xy[poly]
    ang = interior_angle(np.roll(p, 1, axis=0), p, np.roll(p, -1, axis=0))
    need = (ang >= 180.0 - 1e-9) | (
        (ang > tol.MAX_KEPT_WEDGE) & np.array([keys[v] in sharp for v in poly])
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
