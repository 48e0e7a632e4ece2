"""A generated corpus of sharp-cornered domains: what text, logos and icons look like.

Every domain here has, at each of its polyline vertices and at each crossing of two curves, an
angle of at least 45° inside every meshed face there (the class issue 15's angle bound is
about): glyph outlines of several fonts and styles (read with fontTools through
``core.Domain.from_text``, flattened as Blender flattens text, so with the 10°–30° kinks that
flattening leaves), random polygons whose corners are drawn at or above 45°, stars, L/T/U
shapes with and without fillets, and outlines crossing at 45°–90°, with both fills.

``cases(family)`` yields them by family, seeded, so the census (``tools/corner_report.py``)
and the tests draw the same domains; ``boundary_offsets`` measures how far the mesh's boundary
vertices lie from the input curves.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import shapely

import core
from core.quality import corner_angles

#: The fonts matplotlib ships: sans, serif and mono, regular, bold and oblique, and a second
#: family (STIX) drawn by another foundry.
FONT_DIR = Path(__import__("matplotlib").get_data_path()) / "fonts" / "ttf"
FONTS = (
    "DejaVuSans",
    "DejaVuSerif",
    "DejaVuSansMono",
    "DejaVuSans-Bold",
    "DejaVuSerif-Italic",
    "DejaVuSansMono-BoldOblique",
    "STIXGeneral",
)
WORDS = ("QuadMesh&8", "Blender 4.2", "WAVY gear", "kx%@")

FAMILIES = ("glyphs", "polygons", "stars", "ltu", "crossings")

#: The sizes each domain is meshed at, as fractions of its extent.
SIZES = (1 / 30, 1 / 60, 1 / 120)

#: The smallest angle a corpus corner makes inside a meshed face.
MIN_CORNER = 45.0


@dataclass(frozen=True)
class Case:
    family: str
    name: str
    domain: core.Domain
    fill: str


def cases(family: str, count: int = 8, seed: int = 0) -> Iterator[Case]:
    """``count`` domains of ``family`` (all the glyph cases for "glyphs"), seeded."""
    if family == "glyphs":
        for k, font in enumerate(FONTS):
            word = WORDS[k % len(WORDS)]
            path = FONT_DIR / f"{font}.ttf"
            yield Case(family, f"{font}:{word}", core.Domain.from_text(word, path), "evenodd")
        return
    make = {"polygons": _polygon, "stars": _star, "ltu": _ltu, "crossings": _crossing}[family]
    for k in range(count):
        rng = np.random.default_rng(1000 * (FAMILIES.index(family) + 1) + seed + k)
        name, curves, fill = make(rng)
        yield Case(family, f"{family}/{seed + k}:{name}", core.Domain(curves=curves), fill)


def interior_angles(p: np.ndarray) -> np.ndarray:
    """``(n,)`` degrees: the interior angle at each vertex of a counter-clockwise polygon."""
    prev, nxt = np.roll(p, 1, axis=0) - p, np.roll(p, -1, axis=0) - p
    ang = np.degrees(np.arctan2(np.cross(nxt, prev), np.einsum("ij,ij->i", nxt, prev)))
    return np.where(ang < 0, ang + 360.0, ang)


def _ccw(p: np.ndarray) -> np.ndarray:
    x, y = p[:, 0], p[:, 1]
    area = 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))
    return p if area > 0 else p[::-1].copy()


def _polygon(rng):
    """A random simple polygon of 5–12 vertices, star-shaped about its centre, whose every
    interior angle (convex or reflex) is at least ``MIN_CORNER``."""
    while True:
        n = int(rng.integers(5, 13))
        t = np.sort(rng.uniform(0, 2 * math.pi, n))
        r = rng.uniform(0.4, 1.0, n)
        p = _ccw(np.column_stack([r * np.cos(t), r * np.sin(t)]))
        gaps = np.diff(np.r_[t, t[0] + 2 * math.pi])
        if gaps.min() < 0.15 or not shapely.Polygon(p).is_valid:
            continue
        if interior_angles(p).min() >= MIN_CORNER:
            return f"{n}-gon", [p], "evenodd"


def _star(rng):
    """A star of 4–9 points whose tips make ``MIN_CORNER``–100° and whose inner corners are
    reflex, at a random rotation."""
    while True:
        n = int(rng.integers(4, 10))
        inner = rng.uniform(0.35, 0.75)
        t = np.arange(2 * n) * math.pi / n + rng.uniform(0, 2 * math.pi)
        r = np.where(np.arange(2 * n) % 2 == 0, 1.0, inner)
        p = np.column_stack([r * np.cos(t), r * np.sin(t)])
        ang = interior_angles(p)
        if ang[::2].min() >= MIN_CORNER and ang[::2].max() <= 100.0:
            return f"{n}-star", [p], "evenodd"


def _ltu(rng):
    """An L, T or U of random proportions at a random rotation; half of them with their
    convex or reflex corners rounded (fillets)."""
    w, h = rng.uniform(0.15, 0.45, 2)
    shape = ("L", "T", "U")[int(rng.integers(3))]
    if shape == "L":
        g = shapely.union_all([shapely.box(0, 0, w, 1), shapely.box(0, 0, 1, h)])
    elif shape == "T":
        g = shapely.union_all(
            [shapely.box(0, 1 - h, 1, 1), shapely.box(0.5 - w / 2, 0, 0.5 + w / 2, 1)]
        )
    else:
        g = shapely.union_all(
            [shapely.box(0, 0, w, 1), shapely.box(1 - w, 0, 1, 1), shapely.box(0, 0, 1, h)]
        )
    fillet = ("", "convex", "reflex")[int(rng.integers(3))]
    r = 0.3 * min(w, h)
    if fillet == "convex":
        g = g.buffer(-r, quad_segs=8).buffer(r, quad_segs=8)
    elif fillet == "reflex":
        g = g.buffer(r, quad_segs=8).buffer(-r, quad_segs=8)
    g = shapely.affinity.rotate(g, rng.uniform(0, 360), origin=(0.5, 0.5))
    p = _ccw(np.asarray(g.exterior.coords)[:-1])
    return f"{shape}{'-' + fillet if fillet else ''}", [p], "evenodd"


def _crossing(rng):
    """Two rectangles (or a rectangle and an ellipse) crossing at 45°–90°, meshed as regions
    (union) or even-odd."""
    a = np.array([[-1, -0.3], [1, -0.3], [1, 0.3], [-1, 0.3]], float) * rng.uniform(0.8, 1.2)
    phi = math.radians(rng.uniform(45.0, 90.0))
    rot = np.array([[math.cos(phi), -math.sin(phi)], [math.sin(phi), math.cos(phi)]])
    if rng.random() < 0.5:
        b = np.array([[-0.9, -0.25], [0.9, -0.25], [0.9, 0.25], [-0.9, 0.25]]) @ rot.T
        kind = "bars"
    else:
        t = np.linspace(0, 2 * math.pi, 96, endpoint=False)
        b = np.column_stack([0.9 * np.cos(t), 0.5 * np.sin(t)]) @ rot.T
        kind = "bar-ellipse"
    b = b + rng.uniform(-0.1, 0.1, 2)
    fill = ("union", "evenodd")[int(rng.integers(2))]
    return f"{kind}-{round(math.degrees(phi))}", [a, b], fill


def min_corner(domain: core.ValidDomain) -> float:
    """The smallest angle (degrees) a loop vertex of ``domain`` makes inside its meshed face
    (the loops are oriented with their inside on the left)."""
    return float(min(interior_angles(loop).min() for loop in domain.loops))


def own_corner_angles(mesh: core.QuadMesh, domain: core.ValidDomain, below: float) -> np.ndarray:
    """``(F, 4) bool``: the quad angles that are an input corner's own, below ``below``
    degrees: the quad's vertex is a corner of a meshed face of the input (a polyline vertex or a
    crossing, ``domain.arrangement.regions``) whose angle in that face is below ``below``, and
    the quad's angle there equals it (issue 15: such a corner keeps one quad angle equal to it)."""
    corners = []
    for face in domain.arrangement.regions:
        face = shapely.geometry.polygon.orient(face, 1.0)  # the face on the left of each ring
        for ring in (face.exterior, *face.interiors):
            xy = np.asarray(ring.coords)[:-1]
            ang = interior_angles(xy)
            corners += [(p, a) for p, a in zip(xy, ang) if a < below]
    own = np.zeros((mesh.n_quads, 4), bool)
    if not corners:
        return own
    at = np.array([p for p, _ in corners])
    angle = np.array([a for _, a in corners])
    quad_ang = corner_angles(mesh.corners())
    low = np.argwhere(quad_ang < below)
    xy = mesh.vertices[mesh.quads[low[:, 0], low[:, 1]]]
    near = np.linalg.norm(xy[:, None, :] - at[None, :, :], axis=2) <= 1e-9 * domain.extent
    same = np.abs(quad_ang[low[:, 0], low[:, 1]][:, None] - angle[None, :]) <= 1e-6
    hit = (near & same).any(axis=1)
    own[low[hit, 0], low[hit, 1]] = True
    return own


def boundary_offsets(mesh: core.QuadMesh, domain: core.ValidDomain) -> np.ndarray:
    """``(b,)``: the distance from each vertex on a boundary or region-border edge of ``mesh``
    to the nearest input curve (the arrangement's chains)."""
    from core.mesh import border_edges_of

    edges = border_edges_of(mesh.quads, mesh.regions, mesh.boundary_edges)
    on = np.unique(edges)
    arr = domain.arrangement
    lines = [
        shapely.linestrings(np.vstack([c, c[:1]]) if closed else c)
        for c, closed in zip(arr.chains, arr.closed)
    ]
    tree = shapely.STRtree(lines)
    _, dist = tree.query_nearest(
        shapely.points(mesh.vertices[on]), return_distance=True, all_matches=False
    )
    return np.asarray(dist)
