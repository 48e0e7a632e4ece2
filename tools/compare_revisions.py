"""Time the core of two revisions on the same inputs, in one run: ``python tools/compare_revisions.py
BASE [--reps 5] [--target 150000]``.

A restructuring must not slow the core down. This checks out ``BASE`` (a commit, a branch) into
a temporary git worktree and meshes the benchmark domains (those of ``make bench``) with both
the working tree's core and the base's, at the size that gives about ``--target`` quads, in both
quality variants. Each measurement is a fresh child process; the two revisions alternate, so a
machine that gets busier in the middle slows both. Prints per row the median of ``--reps``
runs of each and their ratio, and the machine.
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DOMAINS = ["circle", "flower", "lake", "two_circles"]
UNION = {"two_circles"}

CHILD = """
import json, sys, time
sys.path.insert(0, {root!r})
import core
name, size, quality = {name!r}, {size!r}, {quality!r}
path = {samples!r} + "/" + name + ".json"
d = core.Domain.load(path).validated({fill!r})
t = time.perf_counter()
m = core.quad_mesh(d, size=size, quality=quality, max_elements=50_000_000)
print(json.dumps({{"seconds": time.perf_counter() - t, "quads": int(m.n_quads)}}))
"""


def run(root: Path, name: str, size: float, quality: str) -> dict:
    code = CHILD.format(
        root=str(root),
        name=name,
        size=size,
        quality=quality,
        samples=str(ROOT / "samples"),
        fill="union" if name in UNION else "evenodd",
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def calibrated_size(name: str, target: int) -> float:
    """A size giving about ``target`` quads with the working tree's core (quads ~ size^-1.1)."""
    sys.path.insert(0, str(ROOT))
    import core

    d = core.Domain.load(ROOT / "samples" / f"{name}.json")
    size = d.validated("union" if name in UNION else "evenodd").extent / 200.0
    for _ in range(3):
        quads = run(ROOT, name, size, "paper")["quads"]
        size *= (quads / target) ** (1.0 / 1.1)
    return size


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("base", help="the revision to compare with (a commit or a branch)")
    ap.add_argument("--reps", type=int, default=5)
    ap.add_argument("--target", type=int, default=150_000)
    ap.add_argument("--domains", nargs="*", default=DOMAINS)
    args = ap.parse_args(argv)
    print(
        f"machine: {platform.processor() or platform.machine()}, Python {platform.python_version()}"
    )
    with tempfile.TemporaryDirectory() as tmp:
        base = Path(tmp) / "base"
        subprocess.run(
            ["git", "-C", str(ROOT), "worktree", "add", "-q", "--detach", str(base), args.base],
            check=True,
        )
        try:
            print("| domain | quality | quads | base (s) | this (s) | this / base |")
            print("|---|---|---|---|---|---|")
            for name in args.domains:
                size = calibrated_size(name, args.target)
                for quality in ("paper", "tilt"):
                    times = {"base": [], "this": []}
                    for _ in range(args.reps):
                        for label, root in (("base", base), ("this", ROOT)):
                            got = run(root, name, size, quality)
                            times[label].append(got["seconds"])
                    b, t = statistics.median(times["base"]), statistics.median(times["this"])
                    print(
                        f"| {name} | {quality} | {got['quads']:,} | {b:.3f} | {t:.3f} | {t / b:.2f} |",
                        flush=True,
                    )
        finally:
            subprocess.run(
                ["git", "-C", str(ROOT), "worktree", "remove", "--force", str(base)], check=True
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
