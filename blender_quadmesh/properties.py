"""The settings shown in the sidebar panel, and the last result, stored on the Scene."""

import math

import bpy

REPEL_ITEMS = (
    ("grid", "Grid-aligned", "Move grid corners along their grid lines (paper default)"),
    ("normal", "Geometry-normal", "Move grid corners along the curve normal"),
)


def _length_property(name: str, description: str, **kw):
    return bpy.props.FloatProperty(
        name=name,
        description=description,
        default=0.0,
        min=0.0,
        subtype="DISTANCE",
        unit="LENGTH",
        **kw,
    )


def size_property(**kw):
    return _length_property(
        "Element Size",
        "Boundary cell size; elements along the outline are about half of it. "
        "0 picks 1/40 of the outline's extent",
        **kw,
    )


def max_size_property(**kw):
    return _length_property(
        "Max Element Size",
        "No face wider than this inside the outline (for simulation: the inside as fine as "
        "the outline). 0 keeps the fill graded: faces grow away from the outline",
        **kw,
    )


def per_turn_property(**kw):
    return bpy.props.IntProperty(
        name="Edges per Turn",
        description="Finer faces on tight bends: about this many outline edges per full turn "
        "of a curve (a circle gets at least this many; corners are not bends). 0 is off",
        default=0,
        min=0,
        soft_max=256,
        **kw,
    )


def repel_property():
    return bpy.props.EnumProperty(name="Repelling", items=REPEL_ITEMS, default="grid")


FILL_ITEMS = (
    ("evenodd", "Even-Odd", "Nested outlines make holes, like Blender's own curve fill"),
    ("union", "Regions", "Every area enclosed by the outlines is filled, each its own region"),
)


def fill_property():
    return bpy.props.EnumProperty(name="Fill", items=FILL_ITEMS, default="evenodd")


QUALITY_ITEMS = (
    (
        "tilt",
        "Guaranteed Angles",
        "Every angle in [45°, 135°] on smooth outlines whose radius of curvature is at least "
        "twice the Element Size (up to about 2x slower)",
    ),
    ("paper", "Paper", "The paper's algorithm as published"),
)


def quality_property():
    return bpy.props.EnumProperty(name="Quality", items=QUALITY_ITEMS, default="tilt")


def sharp_angle_property():
    return bpy.props.FloatProperty(
        name="Sharp Angle",
        description="A curve vertex turning by more than this stays a mesh vertex exactly",
        default=math.radians(30.0),
        min=math.radians(1.0),
        max=math.radians(179.0),
        subtype="ANGLE",
    )


def grading_property():
    return bpy.props.IntProperty(
        name="Grading",
        description="Rings of equal-size cells kept per level away from the outline "
        "(1 grows fastest)",
        default=1,
        min=1,
        max=8,
    )


def max_elements_property():
    return bpy.props.IntProperty(
        name="Max Elements",
        description="Refuse, before any work, a fill estimated to make more quads than this",
        default=2_000_000,
        min=1,
    )


def materials_property():
    return bpy.props.BoolProperty(
        name="Material per Region",
        description="Add one material slot per region of the fill",
        default=False,
    )


class QuadMeshSettings(bpy.types.PropertyGroup):
    size: size_property()
    max_size: max_size_property()
    per_turn: per_turn_property()
    repel: repel_property()
    fill: fill_property()
    quality: quality_property()
    sharp_angle: sharp_angle_property()
    grading: grading_property()
    max_elements: max_elements_property()
    region_materials: materials_property()

    last_elements: bpy.props.IntProperty(name="Elements", default=0)
    last_theta_min: bpy.props.FloatProperty(name="Min Angle", default=0.0, subtype="ANGLE")
    last_theta_max: bpy.props.FloatProperty(name="Max Angle", default=0.0, subtype="ANGLE")
    last_seconds: bpy.props.FloatProperty(name="Time", default=0.0, unit="TIME_ABSOLUTE")
