"""Non-destructive results: a result remembers its source and options, re-fills in place (by
filling again, by Update, live), and keeps what the user added to it."""

from __future__ import annotations

import importlib

import numpy as np
import pytest

from .conftest import MODULE, bpy
from .helpers import face_regions, faces_and_world_positions, fill, select_only, snapshot


def circle(radius=1.0, location=(0, 0, 0)):
    bpy.ops.curve.primitive_bezier_circle_add(radius=radius, location=location)
    return bpy.context.active_object


def stretch(source, factor: float) -> None:
    """Move every Bézier point (and its handles) of ``source`` outwards along x."""
    for spline in source.data.splines:
        for p in spline.bezier_points:
            for name in ("co", "handle_left", "handle_right"):
                v = getattr(p, name)
                setattr(p, name, (v[0] * factor, v[1], v[2]))


def all_quads(ob) -> bool:
    return bool(np.all(faces_and_world_positions(ob)[0] == 4))


def results():
    return [ob for ob in bpy.data.objects if ob.type == "MESH"]


def test_filling_again_replaces_the_result_in_place(scene):
    """Fill, dress the result (a modifier, a material, a custom property, a new place), change
    the source and fill it again at another size: the same object and mesh, dressed as before,
    with the new fill (all quads, more faces) and the new options remembered; no new object."""
    source = circle()
    assert fill(size=0.2) == {"FINISHED"}
    result = bpy.context.active_object
    assert result.quadmesh.source == source and result.quadmesh.size == pytest.approx(0.2)
    n_before = len(result.data.polygons)
    result.modifiers.new("Subdivision", "SUBSURF")
    material = bpy.data.materials.new("Paint")
    result.data.materials.append(material)
    result["note"] = "kept"
    result.location = (5.0, 1.0, 0.0)
    name, mesh_name = result.name, result.data.name
    stretch(source, 1.5)
    select_only(source)
    assert fill(size=0.1) == {"FINISHED"}
    assert results() == [result] and bpy.context.active_object == result
    assert result.name == name and result.data.name == mesh_name
    assert [m.type for m in result.modifiers] == ["SUBSURF"]
    assert list(result.data.materials) == [material] and result["note"] == "kept"
    assert tuple(result.location) == pytest.approx((5.0, 1.0, 0.0))
    assert all_quads(result) and len(result.data.polygons) > 2 * n_before
    assert result.quadmesh.size == pytest.approx(0.1)
    assert "UVMap" in result.data.uv_layers and "quadmesh_region" in result.data.attributes
    assert not result.data.validate()


def test_a_selected_result_refills_from_its_source(scene):
    """Selecting only the result and filling re-fills it from its source with the new options
    (it is not read as an outline of its own)."""
    source = circle()
    fill(size=0.2)
    result = bpy.context.active_object
    select_only(result)
    assert fill(size=0.1, quality="paper") == {"FINISHED"}
    assert results() == [result] and result.quadmesh.quality == "paper"
    assert result.quadmesh.source == source


def test_update_refills_with_the_stored_options(scene):
    """Update re-fills each selected result, or each result of a selected source, with the
    options it was filled with, whatever the sidebar says now: the same mesh as filling the
    changed source again with those options."""
    source = circle()
    fill(size=0.15, quality="paper", per_turn=0)
    result = bpy.context.active_object
    stretch(source, 1.3)
    bpy.context.scene.quadmesh.size = 0.5
    for selected in (result, source):
        select_only(selected)
        before = snapshot(bpy)[source.name]
        assert bpy.ops.object.quadmesh_update() == {"FINISHED"}
        assert snapshot(bpy)[source.name] == before
        n_updated = len(result.data.polygons)
        assert results() == [result] and all_quads(result)
    select_only(source)
    fill(size=0.15, quality="paper")
    assert len(result.data.polygons) == n_updated


def test_region_materials_are_not_added_twice(scene):
    """Filling again with a material per region reuses the slots it made."""
    a = circle()
    b = circle(location=(1.0, 0, 0))
    select_only(a, b)
    bpy.ops.object.join()
    joined = bpy.context.active_object
    for _ in range(2):
        select_only(joined)
        assert fill(size=0.1, fill="union", region_materials=True) == {"FINISHED"}
    result = bpy.context.active_object
    assert len(result.data.materials) == 3
    index = np.empty(len(result.data.polygons), np.int32)
    result.data.polygons.foreach_get("material_index", index)
    assert np.array_equal(index, face_regions(result))


def test_update_errors_leave_everything_as_it_was(scene):
    """Update with nothing to update, or with the source deleted, is a clear error and changes
    nothing."""
    source = circle()
    with pytest.raises(RuntimeError, match="Select QuadMesh results"):
        bpy.ops.object.quadmesh_update()
    fill(size=0.2)
    result = bpy.context.active_object
    bpy.data.objects.remove(source)
    select_only(result)
    before = snapshot(bpy)
    with pytest.raises(RuntimeError, match="no longer exists"):
        bpy.ops.object.quadmesh_update()
    assert snapshot(bpy) == before


def _live():
    return importlib.import_module(MODULE + ".live")


def test_live_refills_when_the_source_changes(scene):
    """With Live on, editing the source marks the result (the depsgraph handler) and the timer
    re-fills it; with Live off nothing is marked; a fill above the live limit waits and says
    so."""
    source = circle()
    fill(size=0.2)
    result = bpy.context.active_object
    n_before = len(result.data.polygons)
    stretch(source, 1.2)
    bpy.context.view_layer.update()
    assert not result.quadmesh.live_pending, "Live is off"
    result.quadmesh.live = True
    stretch(source, 1.5)
    bpy.context.view_layer.update()
    assert result.quadmesh.live_pending
    _live().refill_now()
    assert not result.quadmesh.live_pending and result.quadmesh.live_status == ""
    assert all_quads(result) and len(result.data.polygons) > n_before
    live, limit = _live(), _live().LIVE_LIMIT
    live.LIVE_LIMIT = 10
    try:
        n_before = len(result.data.polygons)
        stretch(source, 1.2)
        bpy.context.view_layer.update()
        live.refill_now()
    finally:
        live.LIVE_LIMIT = limit
    assert result.quadmesh.live_status.startswith("Live paused: about")
    assert len(result.data.polygons) == n_before


def test_a_failing_live_fill_says_why_and_keeps_the_result(scene):
    """A live source edited into something that cannot be filled (an open spline) leaves the
    result as it was and puts the reason in its status."""
    source = circle()
    fill(size=0.2)
    result = bpy.context.active_object
    result.quadmesh.live = True
    n_before = len(result.data.polygons)
    source.data.splines[0].use_cyclic_u = False
    bpy.context.view_layer.update()
    _live().refill_now()
    assert "not cyclic" in result.quadmesh.live_status
    assert len(result.data.polygons) == n_before and all_quads(result)
