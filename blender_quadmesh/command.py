"""``blender --command quadmesh``: fill outlines from a script, with an installed extension only.

    blender --command quadmesh fill IN.blend [--objects NAME ...] [options] -o OUT.blend
    blender --command quadmesh fill IN.svg [options] -o OUT.blend

A .blend is opened and the named objects filled (without ``--objects``: every curve, text and
Grease Pencil object in it); an .svg is imported with Blender's own SVG importer into an empty
scene and every imported curve filled. The fill is the operator's (``object.quadmesh_fill``),
with its options as flags. Messages go to stdout (one line per result) and stderr (``error:
...``); the exit code is 0 on success, 2 on bad input (a missing file or object, an outline that
cannot be filled: nothing is saved) and 1 on an internal error, as the core's CLI does.
"""

import argparse
import math
from pathlib import Path

import bpy

from . import bridge
from .core.cli import exit_code

#: The command's name after ``blender --command``.
NAME = "quadmesh"

FILLED_BY_DEFAULT = {"CURVE", "FONT"} | bridge.PENCILS


class BadInput(Exception):
    """Input the user must change; exit code 2."""


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog=f"blender --command {NAME}", description="Fill planar outlines with all-quad meshes."
    )
    sub = p.add_subparsers(dest="action", required=True)
    f = sub.add_parser("fill", help="fill the outlines of a .blend or an .svg, save a .blend")
    f.add_argument("input", help="a .blend file, or an .svg file to import")
    f.add_argument("-o", "--output", required=True, help="the .blend file to write")
    f.add_argument("--objects", nargs="+", metavar="NAME", help="the objects to fill (.blend)")
    f.add_argument("--size", type=float, default=0.0, help="element size (0: automatic)")
    f.add_argument("--max-size", type=float, default=0.0, help="max element size (0: graded)")
    f.add_argument("--edges-per-turn", type=int, default=0, help="finer on tight bends (0: off)")
    f.add_argument("--quality", choices=["tilt", "paper"], default="tilt")
    f.add_argument("--fill", choices=["evenodd", "union"], default="evenodd")
    f.add_argument("--sharp-angle", type=float, default=30.0, help="degrees")
    f.add_argument("--materials", action="store_true", help="a material per region")
    return p


def main(argv: list[str]) -> int:
    """The command (what ``register_cli_command`` calls): the exit code."""
    try:
        args = parser().parse_args(argv)
    except SystemExit as exc:  # --help, or argparse's usage error (code 2)
        return int(exc.code or 0)
    return exit_code(lambda: print("\n".join(fill(args))), (BadInput,))


def fill(args) -> list[str]:
    """Open or import the input, fill, save; one line per result."""
    for flag, value in (("--size", args.size), ("--max-size", args.max_size)):
        if not value >= 0.0:  # the operator's properties would clamp it to 0 silently
            raise BadInput(f"{flag} must be 0 (automatic) or a positive length, got {value}")
    if args.edges_per_turn < 0:
        raise BadInput(f"--edges-per-turn must be 0 (off) or at least 3, got {args.edges_per_turn}")
    path = Path(args.input)
    if not path.is_file():
        raise BadInput(f"{path}: no such file")
    targets = _opened(path, args.objects)
    if not targets:
        raise BadInput(f"{path}: nothing to fill (no curve, text or Grease Pencil objects)")
    for ob in bpy.context.view_layer.objects:
        ob.select_set(False)
    for ob in targets:
        ob.select_set(True)
    bpy.context.view_layer.objects.active = targets[-1]
    try:
        bpy.ops.object.quadmesh_fill(
            size=args.size,
            max_size=args.max_size,
            per_turn=args.edges_per_turn,
            quality=args.quality,
            fill=args.fill,
            sharp_angle=math.radians(args.sharp_angle),
            region_materials=args.materials,
        )
    except RuntimeError as exc:  # the operator's report: nothing was written
        raise BadInput(str(exc).removeprefix("Error: ").strip()) from exc
    results = list(bpy.context.selected_objects)
    bpy.ops.wm.save_as_mainfile(filepath=str(Path(args.output).resolve()))
    return [f"{ob.name}: {len(ob.data.polygons):,} quads" for ob in results] + [
        f"saved {args.output}"
    ]


def _opened(path: Path, names) -> list:
    """The objects to fill, after opening the .blend or importing the .svg."""
    suffix = path.suffix.lower()
    if suffix == ".svg":
        bpy.ops.wm.read_homefile(use_empty=True)
        bpy.ops.preferences.addon_enable(module="io_curve_svg")
        bpy.ops.import_curve.svg(filepath=str(path.resolve()))
        return [ob for ob in bpy.context.scene.objects if ob.type == "CURVE"]
    if suffix != ".blend":
        raise BadInput(f"{path}: not a .blend or .svg file")
    try:
        bpy.ops.wm.open_mainfile(filepath=str(path.resolve()))
    except RuntimeError as exc:
        raise BadInput(f"{path}: Blender could not open it ({exc})") from exc
    if not names:
        return [ob for ob in bpy.context.scene.objects if ob.type in FILLED_BY_DEFAULT]
    missing = [n for n in names if n not in bpy.data.objects]
    if missing:
        raise BadInput(f"{path} has no object named {', '.join(map(repr, missing))}")
    return [bpy.data.objects[n] for n in names]


class Registration:
    """The command's handle while the add-on is enabled (``bpy.utils.register_cli_command``
    exists from Blender 4.2)."""

    def __init__(self):
        self.handle = None

    def register(self) -> None:
        self.handle = bpy.utils.register_cli_command(NAME, main)

    def unregister(self) -> None:
        if self.handle is not None:
            bpy.utils.unregister_cli_command(self.handle)
            self.handle = None


REGISTRATION = Registration()
