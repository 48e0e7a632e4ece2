"""Fill one object of a .blend file with QuadMesh, headless, and save the result.

Under a real Blender (the extension installed and enabled)::

    blender --background --python-exit-code 1 --python tools/blender_batch.py -- \\
        in.blend OBJECT out.blend [--size S] [--repel grid|normal] [--sharp-angle DEG]

With the ``bpy`` wheel (Blender as a Python module), pass the built extension zip, which is
installed into a temporary user folder first::

    python tools/blender_batch.py in.blend OBJECT out.blend --extension dist/quadmesh-*-linux_x64.zip

Exits non-zero with the error message on any failure (missing object, bad outline, ...).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import tempfile


def parse(argv):
    ap = argparse.ArgumentParser(prog="blender_batch.py", description=__doc__.splitlines()[0])
    ap.add_argument("input", help="the .blend file to read")
    ap.add_argument("object", help="name of the curve, text or edge-loop mesh object to fill")
    ap.add_argument("output", help="the .blend file to write")
    ap.add_argument("--size", type=float, default=0.0, help="element size (0: automatic)")
    ap.add_argument("--repel", choices=["grid", "normal"], default="grid")
    ap.add_argument("--sharp-angle", type=float, default=30.0, help="degrees")
    ap.add_argument("--extension", help="extension zip to install first (bpy wheel only)")
    return ap.parse_args(argv)


def main(argv) -> int:
    args = parse(argv)
    if args.extension:
        os.environ.setdefault("BLENDER_USER_RESOURCES", tempfile.mkdtemp(prefix="quadmesh-"))
    import bpy

    if args.extension:
        bpy.ops.extensions.package_install_files(
            filepath=os.path.abspath(args.extension), repo="user_default", enable_on_install=True
        )
    if not hasattr(bpy.ops.object, "quadmesh_fill"):
        print(
            "error: the QuadMesh extension is not enabled (pass --extension ZIP)", file=sys.stderr
        )
        return 1
    bpy.ops.wm.open_mainfile(filepath=os.path.abspath(args.input))
    ob = bpy.data.objects.get(args.object)
    if ob is None:
        print(f"error: {args.input} has no object named {args.object!r}", file=sys.stderr)
        return 1
    for other in bpy.context.view_layer.objects:
        other.select_set(False)
    ob.select_set(True)
    bpy.context.view_layer.objects.active = ob
    try:
        bpy.ops.object.quadmesh_fill(
            size=args.size, repel=args.repel, sharp_angle=math.radians(args.sharp_angle)
        )
    except RuntimeError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    new = bpy.context.active_object
    print(f"{new.name}: {len(new.data.polygons)} quads")
    bpy.ops.wm.save_as_mainfile(filepath=os.path.abspath(args.output))
    return 0


if __name__ == "__main__":
    argv = sys.argv[sys.argv.index("--") + 1 :] if "--" in sys.argv else sys.argv[1:]
    sys.exit(main(argv))
