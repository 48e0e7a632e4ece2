"""``blender --command quadmesh`` for the ``bpy`` wheel: install the extension zip, then run the
command the extension registers (``blender_quadmesh/command.py``).

An installed Blender needs no script::

    blender --command quadmesh fill in.blend --objects Curve --size 0.05 -o out.blend

With the ``bpy`` wheel (Blender as a Python module), which has no ``--command``::

    python tools/blender_batch.py --extension dist/quadmesh-*-linux_x64.zip \\
        fill in.blend --objects Curve --size 0.05 -o out.blend

The exit code is the command's: 0, 2 on bad input, 1 on an internal error.
"""

from __future__ import annotations

import importlib
import os
import sys
import tempfile

MODULE = "bl_ext.user_default.quadmesh"


def main(argv: list[str]) -> int:
    extension = None
    if argv[:1] == ["--extension"] and len(argv) > 1:
        extension, argv = argv[1], argv[2:]
        os.environ.setdefault("BLENDER_USER_RESOURCES", tempfile.mkdtemp(prefix="quadmesh-"))
    import bpy

    if extension:
        bpy.ops.extensions.package_install_files(
            filepath=os.path.abspath(extension), repo="user_default", enable_on_install=True
        )
    if MODULE not in bpy.context.preferences.addons:
        print(
            "error: the QuadMesh extension is not enabled (pass --extension ZIP)", file=sys.stderr
        )
        return 1
    return importlib.import_module(MODULE + ".command").main(argv)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
