"""The View3D sidebar tab "QuadMesh" and the Object-menu entry: properties and buttons only."""

import bpy

from .operators import (
    OBJECT_OT_quadmesh_fill,
    OBJECT_OT_quadmesh_update,
    is_result,
    selection_estimate,
)
from .properties import OPTION_NAMES, copy_options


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
        for name in OPTION_NAMES:
            layout.prop(settings, name)
        estimate = selection_estimate(context, settings)
        if estimate:
            layout.label(text=estimate, icon="MOD_REMESH")
        op = layout.operator(OBJECT_OT_quadmesh_fill.bl_idname, icon="MESH_GRID")
        copy_options(settings, op)
        ob = context.active_object
        if ob is not None and is_result(ob):
            draw_result(layout, ob)
        if settings.last_elements:
            box = layout.box()
            box.label(text=f"Last fill: {settings.last_elements:,} quads")
            box.label(
                text=f"Angles {settings.last_theta_min * 57.29578:.1f}° – "
                f"{settings.last_theta_max * 57.29578:.1f}°, {settings.last_seconds:.2f} s"
            )


def draw_result(layout, ob) -> None:
    """The active result: its source, Live, its status, and Update."""
    record = ob.quadmesh
    box = layout.box()
    source = record.source.name if record.source is not None else f"{record.source_name} (deleted)"
    box.label(text=f"Filled from {source}", icon="OUTLINER_OB_MESH")
    box.prop(record, "live")
    if record.live_status:
        box.label(text=record.live_status, icon="INFO")
    box.operator(OBJECT_OT_quadmesh_update.bl_idname, icon="FILE_REFRESH")


def menu_entry(self, context):
    self.layout.operator(OBJECT_OT_quadmesh_fill.bl_idname, icon="MESH_GRID")
    self.layout.operator(OBJECT_OT_quadmesh_update.bl_idname, icon="FILE_REFRESH")
