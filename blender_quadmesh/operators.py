"""``bpy.ops.object.quadmesh_fill``: read the selected outlines, mesh each, write the results.

The operator is a ``try`` around bridge → core → bridge: every outline is read and meshed before
anything is written, so an error in any of them leaves the scene exactly as it was. A core error
is reported here and nowhere else.
"""

import math
import time

import bpy

from . import bridge, properties
from .core import QuadMeshError, quad_mesh
from .core.quality import min_angles, quality


class OBJECT_OT_quadmesh_fill(bpy.types.Operator):
    """Fill the selected curves, text and edge-loop meshes with all-quad meshes"""

    bl_idname = "object.quadmesh_fill"
    bl_label = "Quad Mesh Fill"
    bl_options = {"REGISTER", "UNDO"}

    size: properties.size_property()
    repel: properties.repel_property()
    fill: properties.fill_property()
    sharp_angle: properties.sharp_angle_property()
    grading: properties.grading_property()
    max_elements: properties.max_elements_property()
    region_materials: properties.materials_property()

    @classmethod
    def poll(cls, context):
        return context.mode == "OBJECT"

    def execute(self, context):
        inputs = [ob for ob in context.selected_objects if ob.type in bridge.SUPPORTED]
        if not inputs:
            self.report({"ERROR"}, "Select curve, text or edge-loop mesh objects to fill")
            return {"CANCELLED"}
        wm = context.window_manager
        wm.progress_begin(0, 2 * len(inputs))
        start = time.perf_counter()
        results = []
        try:
            depsgraph = context.evaluated_depsgraph_get()
            for k, ob in enumerate(inputs):
                outline = bridge.read_outline(ob, depsgraph)
                size = self.size / outline.scale if self.size > 0 else None
                mesh = quad_mesh(
                    outline.domain,
                    size,
                    repel=self.repel,
                    fill=self.fill,
                    grading=self.grading,
                    sharp_angle=math.degrees(self.sharp_angle),
                    max_elements=self.max_elements,
                )
                results.append((ob, outline, mesh))
                wm.progress_update(k + 1)
        except QuadMeshError as exc:
            name = inputs[len(results)].name
            self.report({"ERROR"}, f"{name}: {exc}")
            return {"CANCELLED"}
        finally:
            wm.progress_end()

        for ob in context.selected_objects:
            ob.select_set(False)
        created = []
        for ob, outline, mesh in results:
            created.append(bridge.write_mesh(ob, outline, mesh, self.region_materials))
        context.view_layer.objects.active = created[-1]
        for new in created:
            new.select_set(True)

        total = sum(m.n_quads for _, _, m in results)
        angles = [min_angles(m) for _, _, m in results]
        q = [quality(m) for _, _, m in results]
        settings = context.scene.quadmesh
        settings.last_elements = total
        settings.last_theta_min = math.radians(min(float(a.min()) for a in angles))
        settings.last_theta_max = math.radians(max(r["theta_max"] for r in q))
        settings.last_seconds = time.perf_counter() - start
        self.report(
            {"INFO"},
            f"QuadMesh: {total:,} quads in {len(created)} object(s), angles "
            f"{math.degrees(settings.last_theta_min):.1f}°–{math.degrees(settings.last_theta_max):.1f}°",
        )
        return {"FINISHED"}
