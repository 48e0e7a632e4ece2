"""Grease Pencil drawings as outlines: cyclic strokes bound, open strokes are carried inside, on
every version (v3 "GREASEPENCIL" from 4.3, the legacy "GPENCIL" on 4.2)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from .conftest import bpy
from .helpers import assert_has_vertices, fill, quad_angles_and_area, select_only, snapshot

V3 = bpy.app.version >= (4, 3, 0)


def ring(n: int, radius: float, centre=(0.0, 0.0), z=0.0) -> list:
    t = [2 * math.pi * k / n for k in range(n)]
    return [(centre[0] + radius * math.cos(a), centre[1] + radius * math.sin(a), z) for a in t]


def pencil(layers: dict, name="Sketch"):
    """A Grease Pencil object with ``{layer name: [(points, cyclic), ...]}`` at frame 1."""
    if V3:
        data = (bpy.data.grease_pencils_v3 if bpy.app.version < (5, 0, 0) else
                bpy.data.grease_pencils).new(name)  # fmt: skip
    else:
        data = bpy.data.grease_pencils.new(name)
    ob = bpy.data.objects.new(name, data)
    bpy.context.collection.objects.link(ob)
    for layer_name, strokes in layers.items():
        layer = data.layers.new(layer_name)
        frame = layer.frames.new(1)
        for points, cyclic in strokes:
            if V3:
                frame.drawing.add_strokes([len(points)])
                stroke = frame.drawing.strokes[len(frame.drawing.strokes) - 1]
                for p, xyz in zip(stroke.points, points):
                    p.position = xyz
                stroke.cyclic = cyclic
            else:
                stroke = frame.strokes.new()
                stroke.points.add(len(points))
                for p, xyz in zip(stroke.points, points):
                    p.co = xyz
                stroke.use_cyclic = cyclic
    select_only(ob)
    return ob


def test_strokes_fill_with_a_hole_and_a_carried_line(scene):
    """A cyclic circle stroke, a cyclic square stroke inside it (a hole) and an open stroke
    between them: all quads, of the area of the circle less the square (so the hidden layer's
    small circle, which would be a hole, is not read), the open stroke's points on mesh
    vertices, the result remembering the drawing, and the drawing unchanged."""
    square = [(-0.3, -0.3, 0), (0.3, -0.3, 0), (0.3, 0.3, 0), (-0.3, 0.3, 0)]
    line = [(0.45, 0.0, 0.0), (0.75, 0.0, 0.0)]
    ob = pencil(
        {
            "Ink": [(ring(96, 1.0), True), (square, True), (line, False)],
            "Hidden": [(ring(16, 0.1, (0.6, 0.6)), True)],
        }
    )
    ob.data.layers["Hidden"].hide = True
    before = snapshot(bpy)
    assert fill(size=0.1) == {"FINISHED"}
    result = bpy.context.active_object
    assert result.quadmesh.source == ob
    _, area = quad_angles_and_area(result)
    polygon = 0.5 * 96 * math.sin(2 * math.pi / 96)
    assert area == pytest.approx(polygon - 0.36, rel=1e-3)
    assert_has_vertices(result, [np.array(p) for p in line], tol=1e-5)
    assert snapshot(bpy)[ob.name] == before[ob.name]


def test_only_open_strokes_is_a_blender_worded_error(scene):
    pencil({"Ink": [(ring(32, 1.0), False)]})
    before = snapshot(bpy)
    with pytest.raises(RuntimeError, match="strokes are open \\(not cyclic\\)"):
        fill()
    assert snapshot(bpy) == before


def test_a_drawing_off_its_plane_is_refused(scene):
    points = ring(32, 1.0)
    points[5] = (points[5][0], points[5][1], 0.3)
    pencil({"Ink": [(points, True)]})
    with pytest.raises(RuntimeError, match="not planar.*draw it on one plane"):
        fill()


def test_a_drawing_in_a_tilted_plane_keeps_its_plane(scene):
    """Strokes drawn in the plane x = 0.5 (a side view): the fill lies in that plane."""
    points = [(0.5, y, z) for (y, z, _) in ring(48, 1.0)]
    ob = pencil({"Ink": [(points, True)]})
    assert fill(size=0.2) == {"FINISHED"}
    co = np.empty(len(bpy.context.active_object.data.vertices) * 3)
    bpy.context.active_object.data.vertices.foreach_get("co", co)
    assert np.allclose(co.reshape(-1, 3)[:, 0], 0.5, atol=1e-5)
    assert ob.type in ("GREASEPENCIL", "GPENCIL")
