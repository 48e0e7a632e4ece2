"""Command line: ``python -m core mesh DOMAIN.(json|svg|dxf) --size S -o OUT``.

``OUT`` is ``.json``, ``.obj`` or ``.png``, or a solver's format with named groups
(``.msh``, ``.vtu``, ``.inp``, ``.xdmf``: ``export.py``).

``--report`` prints the mesh's figures (``report.py``; ``--json`` as JSON), ``python -m core
report MESH.json`` the same for a written mesh. A progress bar goes to stderr on a terminal
(``--quiet``: none). Exit codes: 0 done, 2 bad input (the message says what and where), 1 an
internal error.
"""

from __future__ import annotations

import argparse
import json
import sys
import traceback
import warnings
from collections.abc import Callable
from pathlib import Path

from .domain import Domain
from .errors import QuadMeshError, QuadMeshWarning
from .export import SIMULATION_SUFFIXES, write_simulation
from .mesh import QuadMesh
from .pipeline import quad_mesh
from .report import ProgressBar, mesh_report, report_text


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
    m.add_argument(
        "--report", action="store_true", help="print the mesh's figures (docs: README --report)"
    )
    m.add_argument("--json", action="store_true", help="with --report: print it as JSON")
    m.add_argument(
        "--quiet", action="store_true", help="no progress bar (none is drawn outside a terminal)"
    )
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
    m.add_argument(
        "--size-from-curvature",
        type=int,
        default=None,
        metavar="N",
        help="about N boundary edges per full turn of a curve's bending (finer cells on tight "
        "bends, down to --min-size; corners are not bends)",
    )
    m.add_argument("--max-elements", type=int, default=5_000_000)
    r = sub.add_parser("report", help="print the Table-1 figures of a mesh JSON file")
    r.add_argument("mesh")
    r.add_argument("--json", action="store_true", help="print the report as JSON")
    return p


def _print_report(mesh: QuadMesh, out, as_json: bool) -> None:
    rep = mesh_report(mesh)
    print(json.dumps(rep, indent=2) if as_json else report_text(rep), file=out)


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
    """Exit codes: 0 done, 2 bad input or options (the message says what to change), 1 an
    internal error (a bug: the message and the traceback go to stderr)."""
    args = _parser().parse_args(argv)

    def work() -> None:
        if args.command == "mesh":
            _mesh_command(args)
        else:
            _print_report(QuadMesh.from_json(args.mesh), sys.stdout, args.json)

    return exit_code(work, (QuadMeshError, OSError))


def exit_code(work: Callable[[], None], bad_input: tuple) -> int:
    """Run ``work`` for a script: 0 when it is done; 2, with ``error: ...`` on stderr, when it
    raises one of ``bad_input`` (the message says what to change); 1, with the traceback, on
    any other exception (a bug). The CLI and Blender's ``--command quadmesh`` both exit so."""
    try:
        work()
    except bad_input as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except Exception as exc:  # noqa: BLE001 - a script must tell a bug from bad input
        traceback.print_exc(file=sys.stderr)
        print(f"internal error: {type(exc).__name__}: {exc} (please report it)", file=sys.stderr)
        return 1
    return 0


def _mesh_command(args) -> None:
    domain = _loaded(args.domain).validated(args.fill)
    bar = ProgressBar(sys.stderr) if not args.quiet else None
    try:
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
            size_from_curvature=args.size_from_curvature,
            max_elements=args.max_elements,
            progress=bar,
        )
    finally:
        if bar is not None:
            bar.close()
    if Path(args.output).suffix.lower() in SIMULATION_SUFFIXES:
        write_simulation(mesh, domain, args.output, args.msh_version)
    else:
        mesh.write(args.output)
    if args.report:
        _print_report(mesh, sys.stdout, args.json)
