"""The numbers of ``docs/design.md`` section 6: ``python tools/refinement_report.py [--random N]``.

Refinement zones (``core/zones.py``) against whole-band refinement (``core/bands.py``, what
``refinement="bands"`` asks for), in the same process on the same domains, with
``--quality`` (default "paper"; "tilt" for docs/design.md section 6a's tilt numbers):

1. A unit circle with a hole of radius 0.5 that comes within ``gap`` of it (the strip of
   ``tests/core/test_refinement.py``) at three (gap, size) pairs: quads, finest size, the length
   of curve meshed finer, the angle range, and the median time of three runs.
2. A dumbbell: two disks of radius 0.8 joined by a neck 0.4 long and ``width`` wide (one loop,
   so bands refine all of it), at size 0.1.
3. ``N`` seeded random holes near their outline (the distribution of
   ``test_random_narrow_places_refine_in_zones``): how many refine, how many by zones, the total
   quads and time of each way, and how many keep the variant's bound everywhere (the domains
   are smooth: [26.57°, 153.43°] for paper, [45°, 135°] for tilt).
4. The lake sample at the bench's size and the real maps of ``tests/data/maps`` (GSHHG at
   natural resolution) at extent / 80, / 160 and / 320: quads, how it refined, the share of the
   curves' length meshed finer, the boundary's size (the length-weighted median boundary edge
   over the asked size; an unrefined mesh gives about 0.5) and the time of one run.
"""

from __future__ import annotations

import argparse
import logging
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import shapely

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import core  # noqa: E402
from core.quality import boundary_size, corner_angles  # noqa: E402


def near_hole(radius: float, gap: float, direction: float = 0.0, n: int = 2000):
    """The unit circle and a hole of ``radius`` within ``gap`` of it towards ``direction``."""
    t = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    ring = np.column_stack([np.cos(t), np.sin(t)])
    centre = (1.0 - radius - gap) * np.array([np.cos(direction), np.sin(direction)])
    return core.Domain(curves=[ring, (centre + radius * ring)[::-1]]).validated()


#: The quality variant every mesh of the report is made with (``--quality``).
QUALITY = {"quality": "paper"}

#: The smallest angle each variant keeps on smooth curves.
BOUND = {"paper": float(np.degrees(np.arctan(0.5))), "tilt": 45.0}


def run(domain, size: float, zones: bool, repeat: int = 1):
    """The mesh and the median time of ``repeat`` runs, with zones on or off."""
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        refinement = "auto" if zones else "bands"
        mesh = core.quad_mesh(domain, size=size, refinement=refinement, **QUALITY)
        times.append(time.perf_counter() - t)
    return mesh, statistics.median(times)


COLUMNS = "refinement | quads | finest size | refined length | θ range | time (s) |"


def compare(lead: list[str], domain, size: float) -> None:
    """Table rows for ``domain`` at ``size``, zones then bands, then their ratios; ``lead`` are
    the row's first cells."""
    rows = []
    for zones in (True, False):
        mesh, dt = run(domain, size, zones, repeat=3)
        ang = corner_angles(mesh.corners())
        rows.append((mesh, dt))
        print(
            "| " + " | ".join(lead) + f" | {mesh.stats.get('refinement', '-')} | "
            f"{mesh.n_quads:,} | {mesh.stats['size_finest']:g} | "
            f"{mesh.stats['refined_length']:.2f} | {ang.min():.1f}°–{ang.max():.1f}° | {dt:.3f} |"
        )
    (zm, zt), (bm, bt) = rows
    blank = "| " * len(lead)
    print(f"{blank}| zones / bands | {zm.n_quads / bm.n_quads:.2f} | | | | {zt / bt:.2f} |")


def strips() -> None:
    print(f"| gap | size | {COLUMNS}")
    print("|---|---|---|---:|---:|---:|---|---:|")
    for gap, size, n in ((0.005, 0.1, 400), (0.0005, 0.02, 2000), (0.0002, 0.01, 2000)):
        compare([f"{gap:g}", f"{size:g}"], near_hole(0.5, gap, n=n), size)


def dumbbell(width: float):
    """Two disks joined by a neck ``width`` wide, as one loop."""
    shape = shapely.union_all(
        [
            shapely.Point(-1, 0).buffer(0.8, 64),
            shapely.Point(1, 0).buffer(0.8, 64),
            shapely.box(-1, -width / 2, 1, width / 2),
        ]
    )
    return core.Domain(curves=[np.asarray(shape.exterior.coords)[:-1]]).validated()


def dumbbells() -> None:
    print(f"\n| neck width | {COLUMNS}")
    print("|---|---|---:|---:|---:|---|---:|")
    for width in (0.01, 0.004):
        compare([f"{width:g}"], dumbbell(width), 0.1)


def random_holes(n: int) -> None:
    rng = np.random.default_rng(1)
    refined = by_zones = 0
    total = {True: [0, 0.0, 0], False: [0, 0.0, 0]}
    bound = BOUND[QUALITY["quality"]]
    for _ in range(n):
        radius, gap = rng.uniform(0.25, 0.6), rng.uniform(0.002, 0.012)
        direction, size = rng.uniform(0, 2 * np.pi), rng.choice([0.1, 0.07, 0.05])
        domain = near_hole(radius, gap, direction, n=300)
        meshes = {}
        for zones in (True, False):
            mesh, dt = run(domain, float(size), zones)
            meshes[zones] = mesh
            total[zones][0] += mesh.n_quads
            total[zones][1] += dt
            ang = corner_angles(mesh.corners())
            total[zones][2] += bool(ang.min() >= bound - 1e-9 and ang.max() <= 180 - bound + 1e-9)
        if meshes[True].stats["refinements"]:
            refined += 1
            by_zones += meshes[True].stats.get("refinement") == "zones"
    print(f"\n{n} random holes near their outline: {refined} refine, {by_zones} of them by zones")
    for zones in (True, False):
        q, t, kept = total[zones]
        print(
            f"  {'zones first' if zones else 'bands only '}: {q:,} quads, {t:.2f} s in all, "
            f"{kept} of {n} within [{bound:.2f}°, {180 - bound:.2f}°]"
        )
    print(
        f"  ratio: {total[True][0] / total[False][0]:.2f} of the quads, "
        f"{total[True][1] / total[False][1]:.2f} of the time"
    )


def maps() -> None:
    print("\n| domain | size | refinement | quads | refined share | boundary size / s | time (s) |")
    print("|---|---|---|---:|---:|---:|---:|")
    lake = core.Domain.load(ROOT / "samples" / "lake.json").validated()
    rows = [("lake", lake, lake.extent / 514)]
    for path in sorted((ROOT / "tests" / "data" / "maps").glob("*.json")):
        domain = core.Domain.load(path).validated()
        rows += [(path.stem, domain, domain.extent / k) for k in (80, 160, 320)]
    for name, domain, size in rows:
        total = sum(
            np.linalg.norm(np.diff(np.vstack([c, c[:1]]), axis=0), axis=1).sum()
            for c in domain.arrangement.chains
        )
        for zones in (True, False):
            try:
                mesh, dt = run(domain, size, zones)
            except core.QuadMeshError as err:
                print(f"| {name} | {size:.4g} | {'auto' if zones else 'bands'} | refused: {err} |")
                continue
            print(
                f"| {name} | {size:.4g} | {mesh.stats.get('refinement', '-')} | {mesh.n_quads:,} | "
                f"{mesh.stats['refined_length'] / total:.2f} | {boundary_size(mesh) / size:.3f} | "
                f"{dt:.2f} |"
            )


def corners() -> None:
    """The real maps' corners at the cell's scale (docs/design.md section 5c): vertices turning
    by more than 30°, those kept at extent / 160, how many per cell of shoreline, and what the
    first cut at that size (depth 0, no refinement) reports."""
    from core.curves import Curves
    from core.level import cut_level
    from core.options import Settings, StageTimer
    from core.pipeline import mesh_job
    from core.zonemap import Zones, ZoneScope

    defaults = dict(repel="grid", delta=0.25, grading=1, sharp_angle=30.0, quality="paper")
    defaults.update(refinement="auto", min_size=None, max_size=None, size_field=None)
    defaults.update(size_from_curvature=None, max_elements=5_000_000)

    print(
        "\n| map (extent / 160) | vertices turning > 30° | kept | kept per cell of shoreline "
        "| first cut's conflicts |"
    )
    print("|---|---:|---:|---:|---|")
    for path in sorted((ROOT / "tests" / "data" / "maps").glob("*.json")):
        domain = core.Domain.load(path).validated()
        size = domain.extent / 160
        curves = Curves.of(domain)
        kept = int(curves.kept(30.0, size).sum())
        job = mesh_job(domain, Settings.checked(domain, size, **defaults), StageTimer(None))
        first = cut_level(job, 0, ZoneScope(Zones(), None))
        found = ", ".join(f"{len(c.where)} {c.reason.name.lower()}" for c in first.conflicts)
        print(
            f"| {path.stem} | {int(curves.sharp(30.0).sum()):,} | {kept:,} | "
            f"{kept / (curves.length / size):.2f} | {found or 'none'} |"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--random", type=int, default=40, help="random holes to mesh")
    parser.add_argument("--maps", action="store_true", help="only the lake and the real maps")
    parser.add_argument("--corners", action="store_true", help="only the maps' corner census")
    parser.add_argument("--quality", choices=("paper", "tilt"), default="paper")
    args = parser.parse_args()
    QUALITY["quality"] = args.quality
    logging.disable(logging.WARNING)
    if args.corners:
        corners()
        return
    if not args.maps:
        strips()
        dumbbells()
        random_holes(args.random)
    maps()


if __name__ == "__main__":
    main()
