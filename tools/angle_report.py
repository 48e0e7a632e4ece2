"""The numbers of ``docs/angle-bound.md``: ``python tools/angle_report.py [--random N]``.

0. The paper's Table-1 domains at the sizes of ``tools/demo.py``, both variants, beside the
   paper's own row.
1. Every smooth sample at the three test sizes, paper variant against ``quality="tilt"``:
   elements, θ range, α, and the θ range of the quads each stage makes.
2. Seeded random smooth domains (the distribution of ``tests/core/test_angle_bound.py``, drawn
   with numpy here so that any count can be run): how many have every angle in [45°, 135°],
   at cell sizes up to R_min / 2 (the guarantee's precondition) and up to R_min (beyond it).
3. The same domains with the paper variant: how many keep every corner at a crossing within
   the cut-corner bound [26.57°, 153.43°].
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np
import shapely

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import core  # noqa: E402
from core.mesh import CUT, DEFORMED, TEMPLATE  # noqa: E402
from core.quality import corner_angles  # noqa: E402
from tests.core.conftest import SIZES, SMOOTH, load  # noqa: E402
from tests.core.invariants import assert_valid_mesh, crossing_corner_angles  # noqa: E402
from tests.core.test_angle_bound import CUT_BOUND, fourier_loop, min_radius  # noqa: E402
from tools.demo import RUNS, SAMPLES, UNION  # noqa: E402


def span(a: np.ndarray) -> str:
    return f"{a.min():.1f}°–{a.max():.1f}°" if a.size else "–"


def table1() -> None:
    print(
        "| domain | variant | v | E | θmin | θmax | αmin | αavg | paper (v, E, θmin, θmax, "
        "αmin, αavg) |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for name, frac, paper in RUNS:
        if paper is None:
            continue
        domain = core.Domain.load(SAMPLES / f"{name}.json")
        domain = domain.validated("union" if name in UNION else "evenodd")
        for quality in ("paper", "tilt"):
            q = core.quality(core.quad_mesh(domain, size=domain.extent * frac, quality=quality))
            print(
                f"| {name} | {quality} | {q['v']:,} | {q['E']:,} | {q['theta_min']:.1f}° "
                f"| {q['theta_max']:.1f}° | {q['alpha_min']:.3f} | {q['alpha_avg']:.3f} "
                f"| {', '.join(str(x) for x in paper)} |"
            )


def samples_table() -> None:
    print(
        "| domain | size used | variant | E | θmin | θmax | αavg | corners at crossings "
        "| cut-cell quads | deformed-cell quads | template quads | time |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for name in SMOOTH:
        d = load(name)
        for frac in SIZES[name]:
            for quality in ("paper", "tilt"):
                t = time.perf_counter()
                m = core.quad_mesh(d, size=d.extent * frac, quality=quality)
                elapsed = time.perf_counter() - t
                q = core.quality(m)
                ang = corner_angles(m.corners())
                at_crossings = crossing_corner_angles(
                    m, d, assert_valid_mesh(m, d)["boundary_nodes"]
                )
                print(
                    f"| {name} | {m.size:.4g} | {quality} | {q['E']:,} | {q['theta_min']:.1f}° "
                    f"| {q['theta_max']:.1f}° | {q['alpha_avg']:.3f} | {span(at_crossings)} "
                    f"| {span(ang[m.origin == CUT])} | {span(ang[m.origin == DEFORMED])} "
                    f"| {span(ang[m.origin == TEMPLATE])} | {elapsed:.2f} s |"
                )


def random_domain(rng: np.random.Generator, ratio: float):
    """Like the hypothesis strategy: a Fourier outline, half the time a hole; s ≤ R_min/ratio."""

    def coeffs():
        return [(rng.uniform(-0.12, 0.12), rng.uniform(0, 2 * math.pi)) for _ in range(4)]

    loops = [fourier_loop(coeffs(), (0.0, 0.0), 1.0)]
    if rng.random() < 0.5:
        centre = rng.uniform(-0.2, 0.2, 2)
        loops.append(fourier_loop(coeffs(), centre, rng.uniform(0.2, 0.4))[::-1])
    radius = min(min_radius(p) for p in loops)
    s = min(rng.uniform(0.03, 0.15), radius / ratio)
    if len(loops) == 2:
        gap = shapely.LinearRing(loops[0]).distance(shapely.LinearRing(loops[1]))
        if gap < 3.0 * s:
            loops = loops[:1]
    turn = rng.uniform(0, math.pi)
    rot = np.array([[math.cos(turn), -math.sin(turn)], [math.sin(turn), math.cos(turn)]])
    shift = rng.uniform(-1.0, 1.0, 2)
    return core.Domain(curves=[p @ rot.T + shift for p in loops]), s, radius


def _tilt_angles(domain, s):
    """Every angle of the tilt variant's mesh."""
    return corner_angles(core.quad_mesh(domain, size=s, quality="tilt").corners())


def _paper_crossing_angles(domain, s):
    """The paper variant's angles at crossings (outside the blocks sharp corners split)."""
    valid = domain.validated()
    m = core.quad_mesh(valid, size=s)
    return crossing_corner_angles(m, valid, assert_valid_mesh(m, valid)["boundary_nodes"])


def random_census(n: int, measure=_tilt_angles, low: float = 45.0, what: str = "") -> None:
    """How many of ``n`` random domains per row have every measured angle in [low, 180 − low]."""
    what = what or f"all angles in [{low:g}°, {180 - low:g}°]"
    print(f"| R_min / s at least | domains | {what} | worst θmin | worst θmax |")
    print("|---|---|---|---|---|")
    for ratio in (2.0, 1.0):
        rng = np.random.default_rng(2026)
        inside, lo, hi = 0, 90.0, 90.0
        for _ in range(n):
            domain, s, _radius = random_domain(rng, ratio)
            ang = measure(domain, s)
            inside += ang.min() >= low - 1e-9 and ang.max() <= 180.0 - low + 1e-9
            lo, hi = min(lo, ang.min()), max(hi, ang.max())
        print(f"| {ratio:g} | {n} | {inside} | {lo:.2f}° | {hi:.2f}° |")


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--random", type=int, default=1000, help="random domains per row")
    args = parser.parse_args(argv)
    table1()
    print()
    samples_table()
    print()
    random_census(args.random)
    print()
    random_census(
        args.random,
        _paper_crossing_angles,
        CUT_BOUND,
        f"paper variant: corners at crossings in [{CUT_BOUND:.2f}°, {180 - CUT_BOUND:.2f}°]",
    )


if __name__ == "__main__":
    main()
