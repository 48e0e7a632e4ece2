"""``make demo`` (Blender part): the real operator in headless Blender on a small scene.

Builds a scene with a text object, the flower sample as a poly curve and the home icon imported
with Blender's SVG importer; installs the built extension zip into a temporary user folder; runs
``bpy.ops.object.quadmesh_fill`` on each; saves ``out/demo.blend``; draws the written meshes
(read back from Blender) into ``out/demo.png``; prints each object's element count and angles.
"""

from __future__ import annotations

import json
import os
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "out"
os.environ.setdefault("BLENDER_USER_RESOURCES", tempfile.mkdtemp(prefix="quadmesh-demo-"))

import bpy  # noqa: E402  (after BLENDER_USER_RESOURCES, so nothing is written to ~)
import numpy as np  # noqa: E402
from build_extension import install_built  # noqa: E402  (a sibling script)


def flower_curve():
    pts = json.loads((ROOT / "samples" / "flower.json").read_text())["curves"][0]["points"]
    cu = bpy.data.curves.new("Flower", "CURVE")
    sp = cu.splines.new("POLY")
    sp.points.add(len(pts) - 1)
    sp.points.foreach_set(
        "co", np.column_stack([pts, np.zeros(len(pts)), np.ones(len(pts))]).ravel()
    )
    sp.use_cyclic_u = True
    ob = bpy.data.objects.new("Flower", cu)
    ob.location = (-3.0, 0.0, 0.0)
    bpy.context.scene.collection.objects.link(ob)
    return ob


def quads_of(ob):
    me = ob.data
    co = np.empty(len(me.vertices) * 3)
    me.vertices.foreach_get("co", co)
    m = np.array(ob.matrix_world)
    world = co.reshape(-1, 3) @ m[:3, :3].T + m[:3, 3]
    corners = np.empty(len(me.loops), np.int64)
    me.loops.foreach_get("vertex_index", corners)
    return world[corners.reshape(-1, 4)][..., :2]


def main() -> int:
    if not install_built(bpy):
        return 1
    bpy.ops.wm.read_homefile(use_empty=True)
    bpy.ops.object.text_add(location=(-1.5, -2.5, 0.0))
    text = bpy.context.active_object
    text.data.body = "QuadMesh"
    flower = flower_curve()
    bpy.ops.preferences.addon_enable(module="io_curve_svg")
    before = set(bpy.data.objects)
    bpy.ops.import_curve.svg(filepath=str(ROOT / "samples" / "home_icon.svg"))
    icons = [ob for ob in bpy.data.objects if ob not in before and ob.type == "CURVE"]
    for ob in icons:
        ob.scale = (60.0, 60.0, 60.0)
        ob.location = (1.5, -1.2, 0.0)
    bpy.context.view_layer.update()

    made = []
    for inputs, size in (([text], 0.05), ([flower], 0.06), (icons, 0.08)):
        for ob in bpy.context.view_layer.objects:
            ob.select_set(False)
        for ob in inputs:
            ob.select_set(True)
        bpy.context.view_layer.objects.active = inputs[0]
        bpy.ops.object.quadmesh_fill(size=size)
        made += [ob for ob in bpy.context.selected_objects]
    OUT.mkdir(exist_ok=True)
    bpy.ops.wm.save_as_mainfile(filepath=str(OUT / "demo.blend"))

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import PolyCollection

    fig, ax = plt.subplots(figsize=(10, 6))
    for k, ob in enumerate(made):
        q = quads_of(ob)
        sizes = {len(p.vertices) for p in ob.data.polygons}
        quality = np.empty(len(ob.data.polygons), np.float32)
        ob.data.attributes["quadmesh_quality"].data.foreach_get("value", quality)
        colour = ["#9ec7ea", "#f9cc8c", "#b3e0a6"][k % 3]
        ax.add_collection(PolyCollection(q, facecolors=colour, edgecolors="k", linewidths=0.2))
        print(
            f"{ob.name}: {len(ob.data.polygons)} faces (sides {sorted(sizes)}), "
            f"min angle {quality.min():.1f}°"
        )
    ax.set_aspect("equal")
    ax.autoscale_view()
    ax.set_axis_off()
    ax.set_title("QuadMesh in headless Blender: text, poly curve, imported SVG")
    fig.tight_layout()
    fig.savefig(OUT / "demo.png", dpi=120)
    print(f"saved {OUT / 'demo.blend'} and {OUT / 'demo.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
