"""Arrangement: the input curves noded into a planar graph of chains and faces (paper 1, 2.3).

The curves are noded with shapely (every crossing or touching point becomes a node), merged into
*chains* (maximal polylines between junctions, or whole rings where a loop meets nothing), and
the loops alone are polygonised into the bounded *faces*: open (hanging) curves never split a
face. The fill rule decides which faces are meshed, from the parity of a ray's crossings with
each loop (so self-crossing loops count like any others):

* ``"evenodd"`` (default; SVG's and Blender's curve fill): a face inside an odd number of loops;
* ``"union"``: every bounded face inside some loop, each its own region — two intersecting
  circles give three.

**Region ids** are the meshed faces numbered by decreasing area (ties by the lowest, then
leftmost, representative point), so they do not depend on input order. Each chain knows the
region on its left and on its right (−1 for an unmeshed side). A loop chain with the same
region on both sides is dropped; a piece of an open curve is kept when it lies in a region (its
two sides are then that region) and dropped outside. Chain ends are *junctions*: points where
chain ends meet (one end alone is the tip of a hanging curve), which the mesh keeps exactly.

Invariant handed on: chains are simple polylines that meet only at junctions; the meshed faces
tile the meshed area; every loop chain separates two different regions (or a region and the
outside), every open chain lies inside one region.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely

from . import tolerances as tol


@dataclass(frozen=True)
class Arrangement:
    """Chains and regions.

    ``chains`` are ``(n_i, 2)`` polylines; a closed chain does not repeat its first point.
    ``closed (c,) bool``; ``left``/``right (c,)`` region ids (−1: not meshed);
    ``regions`` the meshed faces as shapely polygons, region id = index.
    """

    chains: tuple
    closed: np.ndarray
    left: np.ndarray
    right: np.ndarray
    regions: tuple

    @property
    def n_regions(self) -> int:
        return len(self.regions)


def build(loops, opens, fill: str, extent: float) -> Arrangement:
    """The arrangement of validated ``loops`` and open curves ``opens`` under ``fill``."""
    rings = [shapely.LineString(np.vstack([p, p[:1]])) for p in loops]
    loop_noded = shapely.node(shapely.MultiLineString(rings))
    faces = list(shapely.get_parts(shapely.polygonize(list(shapely.get_parts(loop_noded)))))
    meshed = _meshed_faces(faces, loops, fill)
    keep = [k for k in range(len(faces)) if meshed[k]]
    keys = []
    for k in keep:
        rp = faces[k].representative_point()
        keys.append((-round(faces[k].area / (extent * extent), 12), round(rp.y, 9), round(rp.x, 9)))
    order = [keep[i] for i in sorted(range(len(keep)), key=lambda i: keys[i])]
    regions = tuple(faces[k] for k in order)
    region_of_face = np.full(len(faces), -1)
    region_of_face[order] = np.arange(len(order))

    if opens:
        lines = rings + [shapely.LineString(p) for p in opens]
        noded = shapely.node(shapely.MultiLineString(lines))
    else:
        noded = loop_noded
    merged = shapely.line_merge(noded)
    pieces = [np.asarray(g.coords) for g in shapely.get_parts(merged)]
    ends = np.array([[*c[0], *c[-1]] for c in pieces]).reshape(-1, 2)
    _, end_id, end_count = np.unique(ends, axis=0, return_inverse=True, return_counts=True)
    end_id = end_id.ravel()

    ftree = shapely.STRtree(faces) if faces else None
    side_l, side_r, mid = _sides(pieces, ftree, region_of_face, extent)
    eps = tol.DUPLICATE_POINT * extent
    if opens:
        on_loop = shapely.dwithin(loop_noded, shapely.points(mid), eps)
    else:
        on_loop = np.ones(len(pieces), bool)
    ring = np.array([len(c) > 3 and np.array_equal(c[0], c[-1]) for c in pieces], dtype=bool)
    # A ring whose closing point other pieces also end at passes through a junction: it is an
    # open chain from that junction back to it (the lobes of a figure-eight, squares touching
    # at a corner).
    through_junction = ring & (end_count[end_id[0::2]] > 2)
    keep = np.where(on_loop, side_l != side_r, (side_l >= 0) | (side_r >= 0))
    closed_chain = ring & ~through_junction
    chains = [c[:-1] if cl else c for c, cl, k in zip(pieces, closed_chain, keep) if k]
    closed, left, right = closed_chain[keep], side_l[keep], side_r[keep]
    return Arrangement(
        chains=tuple(chains),
        closed=np.asarray(closed, dtype=bool),
        left=np.asarray(left, dtype=np.int64),
        right=np.asarray(right, dtype=np.int64),
        regions=regions,
    )


def _meshed_faces(faces, loops, fill: str) -> np.ndarray:
    """``(f,) bool``: the faces the fill rule meshes.

    A face is inside a loop when a ray from a point inside the face crosses that loop an odd
    number of times (half-open in y, so a ray through a vertex counts once). Rays and loop
    segments are paired through an STRtree, then tested exactly, all vectorised.
    """
    if not faces:
        return np.zeros(0, bool)
    probes = shapely.get_coordinates(shapely.point_on_surface(np.asarray(faces, dtype=object)))
    a = np.concatenate(loops)
    b = np.concatenate([np.roll(p, -1, axis=0) for p in loops])
    owner = np.concatenate([np.full(len(p), k) for k, p in enumerate(loops)])
    far = float(max(a[:, 0].max(), probes[:, 0].max())) + 1.0
    rays = shapely.linestrings(
        np.stack([probes, np.column_stack([np.full(len(probes), far), probes[:, 1]])], axis=1)
    )
    tree = shapely.STRtree(shapely.linestrings(np.stack([a, b], axis=1)))
    fi, sj = tree.query(rays, predicate="intersects")
    y, x = probes[fi, 1], probes[fi, 0]
    ya, yb = a[sj, 1], b[sj, 1]
    straddles = (ya > y) != (yb > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        xc = a[sj, 0] + (y - ya) * (b[sj, 0] - a[sj, 0]) / (yb - ya)
    hit = straddles & (xc > x)
    pair = fi[hit] * len(loops) + owner[sj[hit]]
    per_loop, counts = np.unique(pair, return_counts=True)
    odd = per_loop[counts % 2 == 1]
    inside_count = np.bincount(odd // len(loops), minlength=len(faces))
    return inside_count % 2 == 1 if fill == "evenodd" else inside_count >= 1


def _sides(pieces, ftree, region_of_face, extent: float):
    """Regions just left and right of the longest segment of each polyline, and its middle:
    ``(c,)`` left ids, ``(c,)`` right ids (−1 outside every face), ``(c, 2)`` middles."""
    n = len(pieces)
    mid, normal, length = np.zeros((n, 2)), np.zeros((n, 2)), np.zeros(n)
    for i, c in enumerate(pieces):  # one small argmax per chain
        seg = np.diff(c, axis=0)
        k = int(np.argmax(np.einsum("ij,ij->i", seg, seg)))
        mid[i] = c[k] + 0.5 * seg[k]
        length[i] = float(np.hypot(*seg[k]))
        normal[i] = np.array([-seg[k][1], seg[k][0]]) / length[i]
    eps = np.minimum(1e-7 * extent, 1e-3 * length)[:, None]
    out = []
    for sign in (1.0, -1.0):
        side = np.full(n, -1, np.int64)
        if ftree is not None and n:
            pi, fj = ftree.query(shapely.points(mid + sign * eps * normal), predicate="within")
            side[pi] = region_of_face[fj]
        out.append(side)
    return out[0], out[1], mid
