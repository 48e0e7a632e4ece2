"""The identity harness: a fingerprint of every mesh the core makes on a fixed corpus.

A restructuring of the core must not change what a user gets. This module meshes a fixed
corpus — every sample at its three test sizes in both quality variants, and seeded random
domains (overlapping polygons, holes near their outline, isolated points, hanging curves,
smooth stars, thin necks) — and reduces each result to a fingerprint: a hash of the mesh in a
canonical numbering (vertices sorted by position, each quad starting at its smallest vertex,
quads sorted), with its regions, the stage that made each quad, and its boundary edges; or, for
a refused input, the error's class and message. ``tests/data/identity.json`` holds the
fingerprints recorded before a change; ``test_identity.py`` compares against them.

The canonical numbering makes the fingerprint blind to the order in which nodes are numbered
(an implementation detail of the key space), and to nothing else: positions are compared on a
grid of ``POSITION_GRID`` × the domain's extent, far below any cell size, so a node that moves
at all changes it.

Record anew (after an intended change, written down with its reason) with::

    .venv/bin/python -m tests.core.identity --record
"""

from __future__ import annotations

import argparse
import functools
import hashlib
import json
import math
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import core
from core import Curve, QuadMeshError

from .conftest import SHARP, SIZES, SMOOTH, sample_path

RECORD = Path(__file__).resolve().parents[1] / "data" / "identity.json"

#: Positions are fingerprinted on a grid of this × the domain's extent: far below any cell
#: size the core accepts, far above float noise.
POSITION_GRID = 1e-8

#: The samples meshed as connected regions (each face its own region), as the demo does.
UNION_SAMPLES = {"two_circles", "countries"}

#: Random domains: how many, and the seed of the first.
N_RANDOM = 70
FIRST_SEED = 1000


@dataclass(frozen=True)
class Case:
    """One meshing request of the corpus: ``make()`` gives the domain, ``options`` the rest."""

    name: str
    make: Callable[[], core.Domain | core.ValidDomain]
    fill: str
    options: dict


def cases() -> Iterator[Case]:
    """Every case of the corpus, samples first, in a fixed order."""
    for name in SMOOTH + SHARP:
        fill = "union" if name in UNION_SAMPLES else "evenodd"
        for i, frac in enumerate(SIZES[name]):
            for quality in ("paper", "tilt"):
                yield Case(
                    f"{name}/{i}/{quality}",
                    lambda name=name: _sample(name),
                    fill,
                    {"size_fraction": frac, "quality": quality},
                )
    for k in range(N_RANDOM):
        yield _random_case(FIRST_SEED + k)


def fingerprint(case: Case) -> dict:
    """Mesh ``case`` and reduce the result (mesh or refusal) to comparable figures."""
    domain = case.make()
    options = dict(case.options)
    try:
        valid = domain if isinstance(domain, core.ValidDomain) else domain.validated(case.fill)
        frac = options.pop("size_fraction")
        mesh = core.quad_mesh(valid, size=frac * valid.extent, **options)
    except QuadMeshError as exc:
        return {"error": type(exc).__name__, "message": str(exc)}
    return {
        "hash": mesh_hash(mesh, valid.extent, valid.bounds[:2]),
        "vertices": mesh.n_vertices,
        "quads": mesh.n_quads,
        "refinement": mesh.stats.get("refinement", "none"),
    }


def mesh_hash(mesh: core.QuadMesh, extent: float, origin) -> str:
    """sha256 of the mesh in canonical numbering (module docstring)."""
    grid = np.rint((mesh.vertices - np.asarray(origin)) / (POSITION_GRID * extent))
    grid = grid.astype(np.int64)
    order = np.lexsort((grid[:, 1], grid[:, 0]))
    rank = np.empty(len(order), np.int64)
    rank[order] = np.arange(len(order))
    quads = rank[mesh.quads]
    start = quads.argmin(axis=1)
    quads = np.take_along_axis(quads, (start[:, None] + np.arange(4)) % 4, axis=1)
    origin_of = np.zeros(len(quads), np.int64) if mesh.origin is None else mesh.origin
    rows = np.column_stack([quads, mesh.regions, origin_of]).astype(np.int64)
    rows = rows[np.lexsort(rows.T[::-1])]
    edges = np.sort(rank[mesh.boundary_edges], axis=1)
    edges = edges[np.lexsort(edges.T[::-1])]
    h = hashlib.sha256()
    for part in (grid[order], rows, edges):
        h.update(np.ascontiguousarray(part, dtype="<i8").tobytes())
    h.update(f"{mesh.size / extent:.9e}".encode())
    return h.hexdigest()


@functools.cache
def _sample(name: str) -> core.Domain:
    """A sample, read once (the SVG parser takes seconds on the icon)."""
    return core.Domain.load(sample_path(name))


# ---- seeded random domains -----------------------------------------------------------------

KINDS = ("polygons", "holes", "near_hole", "points", "hanging", "star", "neck")


def _random_case(seed: int) -> Case:
    rng = np.random.default_rng(seed)
    kind = KINDS[seed % len(KINDS)]
    make = globals()[f"_random_{kind}"]
    frac = float(rng.choice([1 / 10, 1 / 20, 1 / 40]))
    curves, points, fill = make(rng, frac)
    # Zones refine narrow places with the paper variant only: those kinds lean to it.
    paper_share = 0.8 if kind in ("near_hole", "neck") else 0.5
    quality = "paper" if rng.random() < paper_share else "tilt"
    options = {"size_fraction": frac, "quality": quality, "max_elements": 60_000}
    if rng.random() < 0.2:
        options["repel"] = "normal"
    domain = core.Domain(curves=tuple(curves), points=np.reshape(points, (-1, 2)))
    return Case(f"random/{seed}/{kind}", lambda domain=domain: domain, fill, options)


def _ellipse(cx, cy, rx, ry, n=64, phase=0.0) -> np.ndarray:
    t = np.linspace(0.0, 2.0 * math.pi, n, endpoint=False) + phase
    return np.column_stack([cx + rx * np.cos(t), cy + ry * np.sin(t)])


def _random_polygons(rng, _frac):
    """2–4 random polygons (3–7 vertices, some on a coarse lattice): crossings, overlaps."""
    polys = []
    for _ in range(int(rng.integers(2, 5))):
        n = int(rng.integers(3, 8))
        pts = rng.random((n, 2))
        lattice = rng.random(n) < 0.4
        pts[lattice] = np.round(pts[lattice] * 8) / 8
        polys.append(pts)
    return polys, np.zeros((0, 2)), ("evenodd", "union")[int(rng.integers(2))]


def _random_holes(rng, _frac):
    """A unit circle with 1–4 disjoint elliptic holes."""
    loops, placed = [_ellipse(0, 0, 1, 1, 96)], []
    for _ in range(int(rng.integers(1, 5))):
        r = rng.uniform(0.08, 0.3)
        cx, cy = rng.uniform(-0.6, 0.6, 2)
        if math.hypot(cx, cy) + r > 0.85 or any(
            math.hypot(cx - x, cy - y) < r + q + 0.12 for x, y, q in placed
        ):
            continue
        placed.append((cx, cy, r))
        loops.append(_ellipse(cx, cy, r, 0.8 * r, 48))
    return loops, np.zeros((0, 2)), "evenodd"


def _random_near_hole(rng, frac):
    """A circle with one hole a fraction of a cell from its outline (a thin strip)."""
    r = rng.uniform(0.2, 0.5)
    gap = 2.0 * frac * 10.0 ** rng.uniform(-1.7, -0.7)
    angle = rng.uniform(0, 2 * math.pi)
    c = (1.0 - gap - r) * np.array([math.cos(angle), math.sin(angle)])
    return [_ellipse(0, 0, 1, 1, 256), _ellipse(c[0], c[1], r, r, 128)], np.zeros((0, 2)), "evenodd"


def _random_points(rng, _frac):
    """A square or a circle with 1–8 isolated points, some on a lattice, some on the curve."""
    if rng.random() < 0.5:
        outline = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], np.float64)
    else:
        outline = _ellipse(0.5, 0.5, 0.5, 0.5, 80)
    points = rng.uniform(0.15, 0.85, (int(rng.integers(1, 9)), 2))
    lattice = rng.random(len(points)) < 0.3
    points[lattice] = np.round(points[lattice] * 10) / 10
    return [outline], points, "evenodd"


def _random_hanging(rng, _frac):
    """A square with 1–3 open polylines: cracks from a side, floating curves, crossings."""
    curves = [np.array([[0, 0], [1, 0], [1, 1], [0, 1]], np.float64)]
    for _ in range(int(rng.integers(1, 4))):
        n = int(rng.integers(2, 5))
        pts = rng.uniform(0.1, 0.9, (n, 2))
        if rng.random() < 0.3:
            pts[0] = [0.0, rng.uniform(0.2, 0.8)]  # a crack from the left side
        curves.append(Curve(pts, closed=False))
    return curves, np.zeros((0, 2)), "evenodd"


def _random_star(rng, _frac):
    """A smooth star-shaped loop r(t) = 1 + Σ a_k cos(k t + φ_k), at a random scale."""
    t = np.linspace(0, 2 * math.pi, 160, endpoint=False)
    k = int(rng.integers(1, 7))
    r = 1.0 + sum(
        rng.uniform(0, 0.45 / k) * np.cos((i + 1) * t + rng.uniform(0, 2 * math.pi))
        for i in range(k)
    )
    scale = rng.uniform(0.5, 50.0)
    cx, cy = rng.uniform(-100, 100, 2)
    loop = np.column_stack([cx + scale * r * np.cos(t), cy + scale * r * np.sin(t)])
    return [loop], np.zeros((0, 2)), "evenodd"


def _random_neck(rng, frac):
    """Two discs joined by a neck a fraction of a cell wide (one loop, sharp at the neck)."""
    w = 5.0 * frac * 10.0 ** rng.uniform(-1.7, -0.5)  # half the neck's width
    t = np.linspace(0, 2 * math.pi, 128, endpoint=False)
    disc = np.column_stack([np.cos(t), np.sin(t)])
    right = disc + [1.5, 0.0]
    left = disc - [1.5, 0.0]
    bar = np.array([[-1, -w], [1, -w], [1, w], [-1, w]], float)
    shape = shapely_union([left, right, bar])
    return [shape], np.zeros((0, 2)), "evenodd"


def shapely_union(polys: list) -> np.ndarray:
    """The outline of the union of polygons (one loop)."""
    import shapely

    u = shapely.union_all([shapely.Polygon(p) for p in polys])
    return np.asarray(u.exterior.coords)[:-1]


# ---- recording and comparing ---------------------------------------------------------------


def recorded() -> dict:
    return json.loads(RECORD.read_text())


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--record", action="store_true", help=f"write {RECORD.name}")
    parser.add_argument("--only", default="", help="cases whose name contains this")
    args = parser.parse_args(argv)
    old = recorded() if RECORD.exists() else {}
    out, differ = {}, 0
    for case in cases():
        if args.only not in case.name:
            continue
        t = time.perf_counter()
        got = fingerprint(case)
        took = time.perf_counter() - t
        same = old.get(case.name) == got
        differ += not same
        print(f"{'same' if same else 'DIFF'} {case.name:32s} {took:6.2f} s {got}", flush=True)
        out[case.name] = got
    if args.record:
        RECORD.write_text(json.dumps(out, indent=1, sort_keys=True) + "\n")
        print(f"recorded {len(out)} cases in {RECORD}")
    print(f"{differ} of {len(out)} cases differ from the record")
    return 0


if __name__ == "__main__":
    sys.exit(main())
