"""QuadMesh for Blender: fill planar curves, text and edge loops with all-quad meshes.

Registers the classes, the Object-menu entries, the Live handler and the ``blender --command
quadmesh`` command; nothing else happens here.
"""

import bpy

from . import command, live, operators, panel, properties

classes = (
    properties.QuadMeshSettings,
    properties.QuadMeshResult,
    operators.OBJECT_OT_quadmesh_fill,
    operators.OBJECT_OT_quadmesh_update,
    panel.VIEW3D_PT_quadmesh,
)


def register():
    for cls in classes:
        bpy.utils.register_class(cls)
    bpy.types.Scene.quadmesh = bpy.props.PointerProperty(type=properties.QuadMeshSettings)
    bpy.types.Object.quadmesh = bpy.props.PointerProperty(type=properties.QuadMeshResult)
    bpy.types.VIEW3D_MT_object.append(panel.menu_entry)
    live.register()
    command.REGISTRATION.register()


def unregister():
    command.REGISTRATION.unregister()
    live.unregister()
    bpy.types.VIEW3D_MT_object.remove(panel.menu_entry)
    del bpy.types.Object.quadmesh
    del bpy.types.Scene.quadmesh
    for cls in reversed(classes):
        bpy.utils.unregister_class(cls)
