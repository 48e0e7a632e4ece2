"""The View3D sidebar tab "QuadMesh" and the Object-menu entry: properties and buttons only."""

import bpy

from .operators import OBJECT_OT_quadmesh_fill

OPTIONS = (
    "size",
    "max_size",
    "per_turn",
    "repel",
    "fill",
    "quality",
    "sharp_angle",
    "grading",
    "max_elements",
    "region_materials",
)


class VIEW3D_PT_quadmesh(bpy.types.Panel):
    bl_label = "QuadMesh"
    bl_idname = "VIEW3D_PT_quadmesh"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "QuadMesh"

    def draw(self, context):
        settings = context.scene.quadmesh
        layout = self.layout
        layout.use_property_split = True
        for name in OPTIONS:
            layout.prop(settings, name)
        op = layout.operator(OBJECT_OT_quadmesh_fill.bl_idname, icon="MESH_GRID")
        for name in OPTIONS:
            setattr(op, name, getattr(settings, name))
        if settings.last_elements:
            box = layout.box()
            box.label(text=f"Last fill: {settings.last_elements:,} quads")
            box.label(
                text=f"Angles {settings.last_theta_min * 57.29578:.1f}° – "
                f"{settings.last_theta_max * 57.29578:.1f}°, {settings.last_seconds:.2f} s"
            )


def menu_entry(self, context):
    self.layout.operator(OBJECT_OT_quadmesh_fill.bl_idname, icon="MESH_GRID")
