"""QuadMesh for Blender: fill planar curves, text and edge loops with all-quad meshes.

Registers the classes and the Object-menu entry; nothing else happens here.
"""

import bpy

from . import operators, panel, properties

classes = (
    properties.QuadMeshSettings,
    operators.OBJECT_OT_quadmesh_fill,
    panel.VIEW3D_PT_quadmesh,
)


def register():
    for cls in classes:
        bpy.utils.register_class(cls)
    bpy.types.Scene.quadmesh = bpy.props.PointerProperty(type=properties.QuadMeshSettings)
    bpy.types.VIEW3D_MT_object.append(panel.menu_entry)


def unregister():
    bpy.types.VIEW3D_MT_object.remove(panel.menu_entry)
    del bpy.types.Scene.quadmesh
    for cls in reversed(classes):
        bpy.utils.unregister_class(cls)
