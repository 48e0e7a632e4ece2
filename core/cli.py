"""Command line: ``python -m core mesh DOMAIN.(json|svg|dxf) --size S -o OUT``.

``OUT`` is ``.json``, ``.obj`` or ``.png``, or a solver's format with named groups
(``.msh``, ``.vtu``, ``.inp``, ``.xdmf``: ``export.py``).

``--report`` prints the Table-1 row (v, E, θmin, θmax, αmin, αavg) and the time of each stage.
``python -m core report MESH.json`` prints the same figures for a written mesh. On bad input the
exit code is 2 and the error message goes to standard error.
"""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

from .domain import Domain
from .errors import QuadMeshError, QuadMeshWarning
from .export import SIMULATION_SUFFIXES, write_simulation
from .mesh import ORIGIN_NAMES, QuadMesh
from .pipeline import quad_mesh
from .quality import (
    VERDICT_ACCEPTABLE,
    boundary_size,
    corner_angles,
    quality,
    table_row,
    verdict_summary,
)


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m core", description="All-quad meshing of planar domains."
    )
    sub = p.add_subparsers(dest="command", required=True)
    m = sub.add_parser("mesh", help="mesh a domain file")
    m.add_argument("domain", help="domain file (.json, .svg or .dxf)")
    m.add_argument(
        "--size", type=float, default=None, help="boundary cell size (default extent/40)"
    )
    m.add_argument(
        "-o",
        "--output",
        required=True,
        help="output file: .json, .obj, .png, or for solvers .msh, .vtu, .inp, .xdmf (named "
        "groups per region, boundary loop, region border and hanging curve; needs meshio)",
    )
    m.add_argument(
        "--msh-version", choices=["4.1", "2.2"], default="4.1", help="Gmsh .msh file version"
    )
    m.add_argument("--report", action="store_true", help="print the Table-1 row and stage timings")
    m.add_argument("--repel", choices=["grid", "normal"], default="grid")
    m.add_argument(
        "--fill",
        choices=["evenodd", "union"],
        default="evenodd",
        help="which faces of the curves are meshed (union: each face a region)",
    )
    m.add_argument(
        "--quality",
        choices=["paper", "tilt"],
        default="paper",
        help="tilt: every angle in [45°, 135°] on smooth curves (docs/angle-bound.md), "
        "about 2x slower",
    )
    m.add_argument(
        "--refinement",
        choices=["auto", "bands"],
        default="auto",
        help="where the curves need finer cells: a zone around a narrow place where that pays "
        "off (auto), or always the whole band of curves there",
    )
    m.add_argument("--grading", type=int, default=1)
    m.add_argument("--sharp-angle", type=float, default=30.0)
    m.add_argument("--min-size", type=float, default=None)
    m.add_argument(
        "--max-size",
        type=float,
        default=None,
        help="no cell (so no quad) wider than this inside the domain (>= size; default graded)",
    )
    m.add_argument("--max-elements", type=int, default=5_000_000)
    r = sub.add_parser("report", help="print the Table-1 figures of a mesh JSON file")
    r.add_argument("mesh")
    return p


def _print_report(mesh: QuadMesh, out) -> None:
    q = quality(mesh)
    print(table_row(q), file=out)
    print(f"irregular interior vertices: {q['irregular']}", file=out)
    if mesh.origin is not None and mesh.n_quads:
        ang = corner_angles(mesh.corners())
        worst = int(mesh.origin[ang.min(axis=1).argmin()])
        print(f"worst angle made by: {ORIGIN_NAMES[worst]}", file=out)
    if mesh.stats:
        st = mesh.stats
        size_note = f"size used {mesh.size:.6g}"
        if mesh.size < st.get("size_requested", mesh.size):
            size_note += f" (refined from {st['size_requested']:.6g}"
            size_note += f" by {st['refinement']})" if "refinement" in st else ")"
        if st.get("size_finest", mesh.size) < mesh.size:
            size_note += (
                f", refined {st['refinements']}x to {st['size_finest']:.6g} near "
                f"{st['refined_length']:.6g} of the curves' length"
            )
            if st.get("curve_length"):
                size_note += f" ({st['refined_length'] / st['curve_length']:.1%})"
            if "refinement" in st:  # zones around the places, or whole bands of curves
                size_note += f" (by {st['refinement']})"
        print(size_note, file=out)
        half = boundary_size(mesh)
        asked = st.get("size_requested", mesh.size)
        print(
            f"half of the boundary length is on edges up to {half:.6g} "
            f"({half / asked:.2f} of the size asked; 0.5 where nothing refined)",
            file=out,
        )
    if mesh.n_quads:
        _print_verdict(mesh, out)
    if mesh.stats:
        times = [(k[2:], v) for k, v in mesh.stats.items() if k.startswith("t_")]
        print("timings: " + ", ".join(f"{k} {v * 1000:.1f} ms" for k, v in times), file=out)


def _print_verdict(mesh: QuadMesh, out) -> None:
    """Verdict's metrics: min, mean, max and the share of quads in its acceptable range."""
    print("Verdict metrics (min / mean / max, acceptable range: share of quads in it):", file=out)
    for name, (lo, mean, hi, outside) in verdict_summary(mesh).items():
        a, b = VERDICT_ACCEPTABLE[name]
        print(
            f"  {name.replace('_', ' ')}: {lo:.4g} / {mean:.4g} / {hi:.4g}, "
            f"[{a:g}, {b:g}]: {1.0 - outside:.1%}",
            file=out,
        )


def _loaded(path: str) -> Domain:
    """The domain file, with what the reader left out (``QuadMeshWarning``) told on stderr."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", QuadMeshWarning)
        domain = Domain.load(path)
    for w in caught:
        if issubclass(w.category, QuadMeshWarning):
            print(f"warning: {w.message}", file=sys.stderr)
        else:
            warnings.showwarning(w.message, w.category, w.filename, w.lineno)
    return domain


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        if args.command == "mesh":
            domain = _loaded(args.domain).validated(args.fill)
            mesh = quad_mesh(
                domain,
                args.size,
                repel=args.repel,
                quality=args.quality,
                refinement=args.refinement,
                grading=args.grading,
                sharp_angle=args.sharp_angle,
                min_size=args.min_size,
                max_size=args.max_size,
                max_elements=args.max_elements,
            )
            if Path(args.output).suffix.lower() in SIMULATION_SUFFIXES:
                write_simulation(mesh, domain, args.output, args.msh_version)
            else:
                mesh.write(args.output)
            if args.report:
                _print_report(mesh, sys.stdout)
        else:
            _print_report(QuadMesh.from_json(args.mesh), sys.stdout)
    except QuadMeshError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0
