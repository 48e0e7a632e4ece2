"""``make demo`` (Blender part): the real operator in headless Blender on a small scene.

Builds a scene with a text object, the flower sample as a poly curve and the home icon imported
with Blender's SVG importer; installs the built extension zip into a temporary user folder; runs
``bpy.ops.object.quadmesh_fill`` on each; saves ``out/demo.blend``; draws the written meshes
(read back from Blender) into ``out/demo.png``; renders them as a Blender user sees them (Cycles
on the CPU, a wireframe over the faces, from above) into ``out/demo_render.png``; prints each
object's element count and angles.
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

try:  # run as a script (make demo): its folder is on the path
    from build_extension import install_built  # noqa: E402
except ImportError:  # imported by the Blender tests
    from tools.build_extension import install_built  # noqa: E402
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))
from tests.blender.helpers import quad_angles_and_area  # noqa: E402  (what a user sees)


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
        ob.scale = (110.0, 110.0, 110.0)
        ob.location = (1.2, -1.6, 0.0)
    bpy.context.view_layer.update()

    made, element_sizes = [], []
    for inputs, size in (([text], 0.05), ([flower], 0.06), (icons, 0.08)):
        for ob in bpy.context.view_layer.objects:
            ob.select_set(False)
        for ob in inputs:
            ob.select_set(True)
        bpy.context.view_layer.objects.active = inputs[0]
        bpy.ops.object.quadmesh_fill(size=size)
        made += [ob for ob in bpy.context.selected_objects]
        element_sizes += [size] * len(bpy.context.selected_objects)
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
        colour = ["#9ec7ea", "#f9cc8c", "#b3e0a6"][k % 3]
        ax.add_collection(PolyCollection(q, facecolors=colour, edgecolors="k", linewidths=0.2))
        angles, _ = quad_angles_and_area(ob)  # as Blender holds the mesh (32-bit floats)
        print(
            f"{ob.name}: {len(ob.data.polygons)} faces (sides {sorted(sizes)}), "
            f"angles {angles.min():.2f}°–{angles.max():.2f}°, "
            f"{int(((angles < 44.99) | (angles > 135.01)).any(axis=1).sum())} faces outside "
            "[45°, 135°] (± 0.01° for 32-bit floats)"
        )
    ax.set_aspect("equal")
    ax.autoscale_view()
    ax.set_axis_off()
    ax.set_title("QuadMesh in headless Blender: text, poly curve, imported SVG")
    fig.tight_layout()
    fig.savefig(OUT / "demo.png", dpi=120)
    render(made, element_sizes, OUT / "demo_render.png")
    print(f"saved {OUT / 'demo.blend'}, {OUT / 'demo.png'} and {OUT / 'demo_render.png'}")
    return 0


#: Face colours of the three results, and the wire's.
COLOURS = ((0.18, 0.42, 0.75), (0.92, 0.52, 0.12), (0.25, 0.62, 0.30), (0.80, 0.25, 0.30))
WIRE = (0.05, 0.05, 0.08)


def _material(name: str, rgb) -> object:
    mat = bpy.data.materials.new(name)
    if bpy.app.version < (5, 0, 0):  # always node-based from 5.0 (the flag is deprecated)
        mat.use_nodes = True
    bsdf = mat.node_tree.nodes["Principled BSDF"]
    bsdf.inputs["Base Color"].default_value = (*rgb, 1.0)
    bsdf.inputs["Roughness"].default_value = 0.6
    return mat


def render(made, sizes, path: Path, samples: int = 16, resolution=(1024, 576)) -> None:
    """The results from above, faces coloured and a thin wireframe on every edge (a Wireframe
    modifier that keeps the faces, its wire in a second material), the inputs hidden; Cycles on
    the CPU with few samples: a few seconds headless."""
    scene = bpy.context.scene
    for ob in scene.objects:
        ob.hide_render = ob not in made
    wire = _material("Wire", WIRE)
    lo = np.full(3, np.inf)
    hi = np.full(3, -np.inf)
    for k, (ob, size) in enumerate(zip(made, sizes)):
        ob.data.materials.clear()
        ob.data.materials.append(_material(f"Face {k}", COLOURS[k % len(COLOURS)]))
        ob.data.materials.append(wire)
        ob.location.z += 0.002 * k  # the icon's two pieces overlap in one plane: no z-fight
        mod = ob.modifiers.new("Wire", "WIREFRAME")
        # The modifier works in the object's own units: the imported icon is scaled 110×.
        scale = max(ob.matrix_world.to_scale())
        mod.thickness, mod.use_replace, mod.material_offset = 0.05 * size / scale, False, 1
        corners = np.array([ob.matrix_world @ v.co for v in ob.data.vertices])
        lo, hi = np.minimum(lo, corners.min(axis=0)), np.maximum(hi, corners.max(axis=0))
    centre, span = (lo + hi) / 2.0, hi - lo
    cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    aspect = resolution[0] / resolution[1]
    cam.data.type, cam.data.ortho_scale = "ORTHO", 1.08 * max(span[0], span[1] * aspect)
    cam.location = (centre[0], centre[1], 10.0)
    sun = bpy.data.objects.new("Sun", bpy.data.lights.new("Sun", "SUN"))
    sun.data.energy, sun.rotation_euler = 1.2, (0.3, 0.2, 0.0)
    for ob in (cam, sun):
        scene.collection.objects.link(ob)
    scene.camera = cam
    world = scene.world or bpy.data.worlds.new("World")
    scene.world = world
    if bpy.app.version < (5, 0, 0):
        world.use_nodes = True
    world.node_tree.nodes["Background"].inputs["Color"].default_value = (0.9, 0.9, 0.9, 1.0)
    scene.render.engine = "CYCLES"
    scene.cycles.device, scene.cycles.samples = "CPU", samples
    scene.cycles.use_denoising = False
    scene.view_settings.view_transform = "Standard"  # the colours as given, not tone-mapped
    scene.render.resolution_x, scene.render.resolution_y = resolution
    scene.render.filepath = str(path)
    bpy.ops.render.render(write_still=True)


if __name__ == "__main__":
    sys.exit(main())
