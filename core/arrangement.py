"""Arrangement: the input loops noded into a planar graph of chains and faces (paper 1, 2.3).

The loops are noded with shapely (every crossing or touching point becomes a node), merged into
*chains* (maximal polylines between junctions, or whole rings where a loop meets no other), and
polygonised into the bounded *faces*. The fill rule decides which faces are meshed:

* ``"evenodd"`` (default; SVG's and Blender's curve fill): a face inside an odd number of loops;
* ``"union"``: every bounded face, each its own region — two intersecting circles give three.

**Region ids** are the meshed faces numbered by decreasing area (ties by the lowest, then
leftmost, representative point), so they do not depend on input order. Each chain knows the
region on its left and on its right (−1 for an unmeshed side); chains with no meshed side are
dropped. Chain ends are *junctions*: points where three or more chain ends meet, which the
mesh keeps as vertices exactly.

Invariant handed on: chains are simple polylines that meet only at junctions; the meshed faces
tile the meshed area; every chain separates two different regions (or a region and the outside).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely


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


def build(loops, fill: str, extent: float) -> Arrangement:
    """The arrangement of validated simple ``loops`` under fill rule ``fill``."""
    rings = [shapely.LineString(np.vstack([p, p[:1]])) for p in loops]
    noded = shapely.node(shapely.MultiLineString(rings))
    merged = shapely.line_merge(noded)
    lines = list(getattr(merged, "geoms", [merged]))
    faces = list(shapely.get_parts(shapely.polygonize(list(getattr(noded, "geoms", [noded])))))

    polys = [shapely.Polygon(p) for p in loops]
    ptree = shapely.STRtree(polys)
    probes = shapely.point_on_surface(np.asarray(faces, dtype=object))
    fi, li = ptree.query(probes, predicate="within")
    depth = np.bincount(fi, minlength=len(faces))
    meshed = depth % 2 == 1 if fill == "evenodd" else depth >= 1
    keep = [k for k in range(len(faces)) if meshed[k]]
    keys = []
    for k in keep:
        rp = faces[k].representative_point()
        keys.append((-round(faces[k].area / (extent * extent), 12), round(rp.y, 9), round(rp.x, 9)))
    order = [keep[i] for i in sorted(range(len(keep)), key=lambda i: keys[i])]
    regions = tuple(faces[k] for k in order)
    region_of_face = np.full(len(faces), -1)
    region_of_face[order] = np.arange(len(order))

    ftree = shapely.STRtree(faces) if faces else None
    chains, closed, left, right = [], [], [], []
    for line in lines:
        c = np.asarray(line.coords)
        ring = len(c) > 3 and np.array_equal(c[0], c[-1])
        pts = c[:-1] if ring else c
        side_l, side_r = _sides(c, ftree, region_of_face, extent)
        if side_l == side_r:
            continue  # both sides unmeshed (or the same region): nothing to carry
        chains.append(pts)
        closed.append(ring)
        left.append(side_l)
        right.append(side_r)
    return Arrangement(
        chains=tuple(chains),
        closed=np.asarray(closed, dtype=bool),
        left=np.asarray(left, dtype=np.int64),
        right=np.asarray(right, dtype=np.int64),
        regions=regions,
    )


def _sides(c: np.ndarray, ftree, region_of_face, extent: float) -> tuple[int, int]:
    """Regions just left and right of the longest segment of polyline ``c``."""
    seg = np.diff(c, axis=0)
    k = int(np.argmax(np.einsum("ij,ij->i", seg, seg)))
    mid = c[k] + 0.5 * seg[k]
    length = float(np.hypot(*seg[k]))
    normal = np.array([-seg[k][1], seg[k][0]]) / length
    eps = min(1e-7 * extent, 1e-3 * length)
    out = []
    for sign in (1.0, -1.0):
        p = shapely.Point(*(mid + sign * eps * normal))
        hit = ftree.query(p, predicate="within") if ftree is not None else []
        out.append(int(region_of_face[hit[0]]) if len(hit) else -1)
    return out[0], out[1]
