"""The fill's options, and where they are kept: the sidebar's settings on the Scene, and on every
result object the source it was filled from and the options it was filled with (so it can be
re-filled in place, by hand or live)."""

import math
from types import SimpleNamespace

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


class FillOptions:
    """The options of one fill: shared by the operators, the sidebar and every result."""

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


#: The names of the fill's options, in the sidebar's order.
OPTION_NAMES = tuple(FillOptions.__annotations__)


def options_of(source) -> SimpleNamespace:
    """The fill options of ``source`` (an operator, the settings, a result) as plain values:
    what a job carries, so the worker thread of a large fill reads no Blender data."""
    return SimpleNamespace(**{name: getattr(source, name) for name in OPTION_NAMES})


def copy_options(source, target) -> None:
    """Every fill option of ``source`` (an operator, the settings, a result) onto ``target``."""
    for name in OPTION_NAMES:
        setattr(target, name, getattr(source, name))


class QuadMeshSettings(FillOptions, bpy.types.PropertyGroup):
    """The sidebar's options and the last fill's figures (``Scene.quadmesh``)."""

    last_elements: bpy.props.IntProperty(name="Elements", default=0)
    last_theta_min: bpy.props.FloatProperty(name="Min Angle", default=0.0, subtype="ANGLE")
    last_theta_max: bpy.props.FloatProperty(name="Max Angle", default=0.0, subtype="ANGLE")
    last_seconds: bpy.props.FloatProperty(name="Time", default=0.0, unit="TIME_ABSOLUTE")


class QuadMeshResult(FillOptions, bpy.types.PropertyGroup):
    """What a result object remembers (``Object.quadmesh``): its source and the options it was
    filled with; ``live`` re-fills it when the source changes (``live.py``). A mesh is a result
    when ``source_name`` is set (``source`` turns None when its object is deleted)."""

    source: bpy.props.PointerProperty(
        name="Source",
        type=bpy.types.Object,
        description="The object this mesh was filled from",
    )
    source_name: bpy.props.StringProperty(
        name="Source Name",
        description="The source's name when it was filled (said when the source is gone)",
    )
    live: bpy.props.BoolProperty(
        name="Live",
        description="Re-fill this mesh when its source changes (paused on large fills, during "
        "playback and while rendering)",
        default=False,
    )
    live_pending: bpy.props.BoolProperty(default=False, options={"HIDDEN", "SKIP_SAVE"})
    live_status: bpy.props.StringProperty(name="Live Status", default="", options={"SKIP_SAVE"})
