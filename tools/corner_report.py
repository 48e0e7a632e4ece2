"""The sharp-corner census: ``python tools/corner_report.py [--count N] [--families ...]``.

Meshes the corpus of ``tests/core/corpus.py`` (glyphs of seven fonts, random polygons with
every corner at or above 45°, stars, L/T/U shapes with and without fillets, outlines crossing at
45°–90°) at its three sizes in both quality variants, and prints per family and variant: how
many meshed, the angle range and the worst case, the share of quads outside the variant's bound
([45°, 135°] for tilt, [26.57°, 153.43°] for paper; an input corner below the bound that
keeps its own angle, issue 15's rule, is listed instead), how many boundary vertices lie off
the input curves (more than 1e-9 of the extent) and how far at most (× s), how much of the
boundary is refined, and the median time. These are the numbers issue 15 moves.

``--draws N [--seed S] [--quality paper|tilt]`` instead meshes N random draws of a generated
family, seed and size, and prints how many keep the variant's bound and each one that does not.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import core  # noqa: E402
from core import tolerances as tol  # noqa: E402
from core.mesh import ORIGIN_NAMES  # noqa: E402
from core.quality import boundary_size, corner_angles  # noqa: E402
from tests.core.corpus import (  # noqa: E402
    FAMILIES,
    SIZES,
    boundary_offsets,
    cases,
    own_corner_angles,
)

QUALITIES = ("paper", "tilt")


def bounds(quality: str) -> tuple[float, float]:
    """The variant's angle bound at the default δ: (lowest, highest) degrees."""
    lo = tol.variant_bound(quality, tol.DELTA)
    return lo, 180.0 - lo


def measure(case, frac: float, quality: str) -> dict:
    """One mesh's figures, or the refusal."""
    valid = case.domain.validated(case.fill)
    s = frac * valid.extent
    t = time.perf_counter()
    try:
        mesh = core.quad_mesh(valid, size=s, quality=quality, max_elements=400_000)
    except core.QuadMeshError as exc:
        return {"error": f"{type(exc).__name__}: {str(exc)[:90]}"}
    took = time.perf_counter() - t
    lo, hi = bounds(quality)
    # An input corner below the bound keeps its own angle (issue 15): not a miss.
    own = own_corner_angles(mesh, valid, lo - 1e-9)
    measured = corner_angles(mesh.corners())
    ang = np.where(own, lo, measured)
    out_of_bound = (ang.min(axis=1) < lo - 1e-9) | (ang.max(axis=1) > hi + 1e-9)
    off = boundary_offsets(mesh, valid)
    worst = int(np.argmin(ang.min(axis=1)))
    return {
        "quads": mesh.n_quads,
        "own": sorted(set(np.round(measured[own], 1).tolist())),
        "min": float(ang.min()),
        "max": float(ang.max()),
        "out": float(out_of_bound.mean()),
        "n_out": int(out_of_bound.sum()),
        "worst_by": ORIGIN_NAMES[int(mesh.origin[worst])],
        "off": int((off > 1e-9 * valid.extent).sum()),
        "on": len(off),
        "off_max": float(off.max() / s),
        "median_edge": boundary_size(mesh) / s,
        "seconds": took,
    }


def report(family: str, count: int) -> None:
    rows = {"paper": [], "tilt": []}
    for case in cases(family, count):
        for frac in SIZES:
            for quality in QUALITIES:
                rows[quality].append((case.name, frac, measure(case, frac, quality)))
    print(f"\n### {family}\n")
    print(
        "| variant | meshed | θ range | worst (case, size, made by) | quads out of bound "
        "| input corners below it, kept at their angle | boundary vertices off the curves "
        "(max × s) | median boundary edge / s | median time |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for quality, got in rows.items():
        ok = [(n, f, r) for n, f, r in got if "error" not in r]
        if not ok:
            print(f"| {quality} | 0 of {len(got)} | | | | | | | |")
            continue
        lo = min(ok, key=lambda x: x[2]["min"])
        hi_ = max(r["max"] for _, _, r in ok)
        quads = sum(r["quads"] for _, _, r in ok)
        out = sum(r["out"] * r["quads"] for _, _, r in ok) / quads
        n_out = sum(r["n_out"] for _, _, r in ok)
        in_meshes = sum(r["n_out"] > 0 for _, _, r in ok)
        own = sorted({a for _, _, r in ok for a in r["own"]})
        kept = ", ".join(f"{a:.1f}°" for a in own) if own else "none"
        off = sum(r["off"] for _, _, r in ok)
        on = sum(r["on"] for _, _, r in ok)
        off_max = max(r["off_max"] for _, _, r in ok)
        edge = statistics.median(r["median_edge"] for _, _, r in ok)
        secs = statistics.median(r["seconds"] for _, _, r in ok)
        worst = f"{lo[2]['min']:.1f}° ({lo[0]}, s = extent/{round(1 / lo[1])}, {lo[2]['worst_by']})"
        print(
            f"| {quality} | {len(ok)} of {len(got)} | {lo[2]['min']:.1f}°–{hi_:.1f}° | {worst} "
            f"| {100 * out:.2f} % ({n_out} in {in_meshes} meshes) | {kept} "
            f"| {off} of {on} ({off_max:.3f}) | {edge:.2f} | {secs:.3f} s |"
        )
    for quality, got in rows.items():
        for name, frac, r in got:
            if "error" in r:
                print(f"- refused ({quality}, {name}, extent/{round(1 / frac)}): {r['error']}")


def random_draws(n: int, seed: int, quality: str) -> None:
    """``n`` draws, from ``random.Random(seed)``, of a generated family, seed and corpus size
    (the space the hypothesis test of ``tests/core/test_corpus.py`` draws from): how many are
    within the variant's bound, and each one that is not."""
    import random

    rng = random.Random(seed)
    families = [f for f in FAMILIES if f != "glyphs"]
    lo, hi = bounds(quality)
    within, t = 0, time.perf_counter()
    for _ in range(n):
        family, case_seed, frac = rng.choice(families), rng.randint(0, 100_000), rng.choice(SIZES)
        case = next(cases(family, count=1, seed=case_seed))
        r = measure(case, frac, quality)
        if "error" in r:
            print(f"- refused: {family} seed {case_seed}, extent/{round(1 / frac)}: {r['error']}")
        elif r["min"] < lo - 1e-9 or r["max"] > hi + 1e-9:
            print(
                f"- {family} seed {case_seed}, extent/{round(1 / frac)}: {r['min']:.2f}°–{r['max']:.2f}°"
            )
        else:
            within += 1
    print(
        f"{within} of {n} random draws within [{lo:.2f}°, {hi:.2f}°] ({quality}, seed {seed}), "
        f"{time.perf_counter() - t:.0f} s"
    )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--count", type=int, default=8, help="domains per generated family")
    ap.add_argument("--families", nargs="*", default=list(FAMILIES))
    ap.add_argument("--draws", type=int, default=0, help="instead: this many random draws")
    ap.add_argument("--seed", type=int, default=7, help="the random draws' seed")
    ap.add_argument("--quality", default="paper", choices=QUALITIES, help="for --draws")
    args = ap.parse_args(argv)
    if args.draws:
        random_draws(args.draws, args.seed, args.quality)
        return 0
    for family in args.families:
        report(family, args.count)
    return 0


if __name__ == "__main__":
    sys.exit(main())
