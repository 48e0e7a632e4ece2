"""The operator as a modeller uses it, headless: what the written object looks like."""

from __future__ import annotations

import importlib
import math
from pathlib import Path

import numpy as np
import pytest

from .conftest import MODULE, USER, bpy
from .helpers import (
    assert_has_vertices,
    assert_tilt_bound,
    boundary_loops,
    face_regions,
    faces_and_world_positions,
    fill,
    quad_angles_and_area,
    select_only,
    snapshot,
)

DATA = Path(__file__).resolve().parents[1] / "data"


def vendored():
    return importlib.import_module(MODULE + ".core")


def outline_of(ob):
    bridge = importlib.import_module(MODULE + ".bridge")
    return bridge.read_outline(ob, bpy.context.evaluated_depsgraph_get())


def expected(ob, size):
    """The quads and angles the core gives for this object's outline (``size`` None: the
    automatic size): the written mesh must carry the same element count, and the angle range
    read back must match."""
    core = vendored()
    outline = outline_of(ob)
    if size is not None:
        size = float(np.float32(size)) / outline.scale  # Blender keeps floats in single precision
    mesh = core.quad_mesh(outline.domain, size, quality="tilt")
    return mesh, core.quality(mesh)


def test_extension_installs_and_uses_its_bundled_shapely(extension):
    assert MODULE in bpy.context.preferences.addons
    import shapely

    assert str(USER) in shapely.__file__, f"shapely came from {shapely.__file__}"
    assert hasattr(bpy.ops.object, "quadmesh_fill")


def test_bezier_circle(scene):
    bpy.ops.curve.primitive_bezier_circle_add(radius=2.0)
    circle = bpy.context.active_object
    before = snapshot(bpy)
    mesh, q = expected(circle, 0.2)
    assert fill(size=0.2) == {"FINISHED"}
    new = bpy.context.active_object
    assert new.name == "BézierCircle_quads" and new.select_get() and not circle.select_get()
    assert new.users_collection[0] == circle.users_collection[0]
    ang, area = quad_angles_and_area(new)
    assert len(new.data.polygons) == mesh.n_quads > 300
    assert ang.min() == pytest.approx(q["theta_min"], abs=0.01)
    assert ang.max() == pytest.approx(q["theta_max"], abs=0.01)
    # A smooth outline with the add-on's default quality="tilt": the angle guarantee
    # (docs/angle-bound.md; float32 read back).
    assert ang.min() >= 45.0 - 0.01 and ang.max() <= 135.0 + 0.01
    assert area == pytest.approx(math.pi * 4, rel=0.01)  # Blender's circle is 4 Béziers
    names = {a.name for a in new.data.attributes}
    assert {"quadmesh_region", "quadmesh_quality"} <= names
    quality = np.empty(len(new.data.polygons), np.float32)
    new.data.attributes["quadmesh_quality"].data.foreach_get("value", quality)
    assert quality.min() == pytest.approx(ang.min(), abs=0.01)
    seams = np.zeros(len(new.data.edges), bool)
    new.data.edges.foreach_get("use_seam", seams)
    sharp = np.zeros(len(new.data.edges), bool)
    new.data.edges.foreach_get("use_edge_sharp", sharp)
    assert seams.sum() == sharp.sum() == len(mesh.boundary_edges)
    assert not new.data.validate(), "Blender had to repair the written mesh"
    after = snapshot(bpy)
    del after[new.name]
    after["__meshes__"].remove(new.data.name)
    assert after == before, "the input changed"


@pytest.mark.parametrize(
    "body, size",
    [("QuadMesh&8", 0.1), ("QuadMesh", 0.05)],  # the second is make demo's text and size
    ids=["counters", "demo"],
)
def test_text_with_holes(scene, body, size):
    bpy.ops.object.text_add()
    text = bpy.context.active_object
    text.data.body = body
    mesh, q = expected(text, size)
    assert fill(size=size) == {"FINISHED"}
    new = bpy.context.active_object
    ang, area = quad_angles_and_area(new)
    assert len(new.data.polygons) == mesh.n_quads > 1000
    assert ang.min() == pytest.approx(q["theta_min"], abs=0.01)
    assert ang.max() == pytest.approx(q["theta_max"], abs=0.01)
    # Sharp corners with the default quality="tilt": every angle within [45°, 135°] but the
    # font's corners below 45° (Blender's font has one of 41.8° in "QuadMesh", as the demo
    # shows), each kept as it is (issue 15 item 8).
    loops = outline_of(text).domain.validated().loops
    assert_tilt_bound(ang, loops)
    # "Q", "a", "d", "e", "&" and "8" have counters: the fill has holes, so its boundary has
    # more loops than there are characters — as many as the glyph outlines have.
    assert boundary_loops(new) == len(loops) > len(text.data.body.replace(" ", ""))


def test_imported_svg(scene):
    bpy.ops.preferences.addon_enable(module="io_curve_svg")
    bpy.ops.import_curve.svg(filepath=str(DATA / "home_icon.svg"))
    curves = [ob for ob in bpy.context.scene.objects if ob.type == "CURVE"]
    assert curves, "the SVG importer made no curves"
    select_only(*curves)
    assert fill() == {"FINISHED"}
    made = {ob.name: ob for ob in bpy.context.scene.objects if ob.name.endswith("_quads")}
    assert len(made) == len(curves)
    for curve in curves:
        # What the user sees is what the core makes of Blender's import: the same quads and
        # angles, and the outline's area (the fill's automatic size, as the operator picks it).
        ob = made[curve.name + "_quads"]
        mesh, q = expected(curve, None)
        ang, area = quad_angles_and_area(ob)
        assert len(ob.data.polygons) == mesh.n_quads > 100
        assert ang.min() == pytest.approx(q["theta_min"], abs=0.01)
        assert ang.max() == pytest.approx(q["theta_max"], abs=0.01)
        loops = outline_of(curve).domain.validated().loops
        assert boundary_loops(ob) == len(loops)
        assert_tilt_bound(ang, loops)  # issue 15 item 8, with the default quality="tilt"
        assert area > 0


def test_edge_loop_mesh(scene):
    bpy.ops.mesh.primitive_circle_add(vertices=64, radius=1.0, fill_type="NOTHING")
    ring = bpy.context.active_object
    mesh, q = expected(ring, 0.1)
    assert fill(size=0.1) == {"FINISHED"}
    ang, area = quad_angles_and_area(bpy.context.active_object)
    assert len(bpy.context.active_object.data.polygons) == mesh.n_quads
    assert area == pytest.approx(64 / 2 * math.sin(2 * math.pi / 64), rel=1e-3)


def test_open_spline_inside_a_circle_is_carried(scene):
    """A curve object with a closed and an open spline: the open one is a hanging curve (a
    feature line) the quads follow, without splitting the fill."""
    bpy.ops.curve.primitive_bezier_circle_add(radius=2.0)
    ob = bpy.context.active_object
    line = ob.data.splines.new("POLY")
    line.points.add(1)  # a new spline has one point
    line.points[0].co = (-1.0, -0.3, 0.0, 1.0)
    line.points[1].co = (1.2, 0.4, 0.0, 1.0)
    mesh, q = expected(ob, 0.2)
    assert fill(size=0.2) == {"FINISHED"}
    new = bpy.context.active_object
    assert len(new.data.polygons) == mesh.n_quads
    assert_has_vertices(new, [(-1.0, -0.3, 0.0), (1.2, 0.4, 0.0)])  # the free ends
    assert set(face_regions(new).tolist()) == {0}  # the line does not split the region


def test_loose_vertices_of_an_edge_loop_are_mesh_vertices(scene):
    bpy.ops.mesh.primitive_circle_add(vertices=64, radius=1.0, fill_type="NOTHING")
    ring = bpy.context.active_object
    pins = [(0.31, 0.2, 0.0), (-0.4, -0.35, 0.0), (0.05, 0.6, 0.0)]
    n0 = len(ring.data.vertices)
    ring.data.vertices.add(len(pins))
    for k, p in enumerate(pins):
        ring.data.vertices[n0 + k].co = p
    ring.data.update()
    mesh, q = expected(ring, 0.1)
    assert fill(size=0.1) == {"FINISHED"}
    new = bpy.context.active_object
    assert len(new.data.polygons) == mesh.n_quads
    assert_has_vertices(new, pins)


def test_open_edge_chain_inside_an_edge_loop_is_carried(scene):
    bpy.ops.mesh.primitive_circle_add(vertices=64, radius=1.0, fill_type="NOTHING")
    ring = bpy.context.active_object
    me = ring.data
    n0, e0 = len(me.vertices), len(me.edges)
    chain = [(-0.5, -0.2, 0.0), (0.0, 0.1, 0.0), (0.45, 0.05, 0.0)]
    me.vertices.add(3)
    me.edges.add(2)
    for k, p in enumerate(chain):
        me.vertices[n0 + k].co = p
    me.edges[e0].vertices = (n0, n0 + 1)
    me.edges[e0 + 1].vertices = (n0 + 1, n0 + 2)
    me.update()
    mesh, q = expected(ring, 0.1)
    assert fill(size=0.1) == {"FINISHED"}
    new = bpy.context.active_object
    assert len(new.data.polygons) == mesh.n_quads
    assert_has_vertices(new, chain)  # the ends and the kink are kept vertices


def test_edge_net_with_junctions_gives_a_region_per_face(scene):
    """A circle of edges with a diameter: two vertices join three edges. Each face of the net
    is its own region, and the diameter is carried as their shared border."""
    bpy.ops.mesh.primitive_circle_add(vertices=32, radius=1.0, fill_type="NOTHING")
    ob = bpy.context.active_object
    me = ob.data
    me.edges.add(1)
    me.edges[-1].vertices = (0, 16)
    me.update()
    mesh, q = expected(ob, 0.1)
    assert fill(size=0.1) == {"FINISHED"}
    new = bpy.context.active_object
    assert len(new.data.polygons) == mesh.n_quads
    assert set(face_regions(new).tolist()) == {0, 1}
    ang, area = quad_angles_and_area(new)
    assert area == pytest.approx(32 / 2 * math.sin(2 * math.pi / 32), rel=1e-3)
    seams = np.zeros(len(new.data.edges), bool)
    new.data.edges.foreach_get("use_seam", seams)
    assert seams.sum() > len(mesh.boundary_edges)  # the diameter is a marked border too


def test_rotated_and_scaled_curve(scene):
    bpy.ops.curve.primitive_bezier_circle_add(radius=1.0)
    ob = bpy.context.active_object
    ob.rotation_euler = (math.radians(30), math.radians(45), 0.0)
    ob.scale = (2.0, 2.0, 2.0)
    bpy.context.view_layer.update()
    assert fill(size=0.2) == {"FINISHED"}
    new = bpy.context.active_object
    assert np.allclose(np.array(new.matrix_world), np.array(ob.matrix_world), atol=1e-6)
    ang, area = quad_angles_and_area(new)
    assert area == pytest.approx(math.pi * 4, rel=0.01)
    # a world size of 0.2 on a curve scaled by 2: about the same count as radius 2 unscaled
    assert 300 < len(new.data.polygons) < 1500


def test_three_objects_at_once(scene):
    objs = []
    for x in (0.0, 3.0, 6.0):
        bpy.ops.curve.primitive_bezier_circle_add(radius=1.0, location=(x, 0, 0))
        objs.append(bpy.context.active_object)
    select_only(*objs)
    assert fill(size=0.2) == {"FINISHED"}
    made = [ob for ob in bpy.context.scene.objects if ob.name.endswith("_quads")]
    assert len(made) == 3 and all(ob.select_get() for ob in made)
    assert bpy.context.scene.quadmesh.last_elements == sum(len(o.data.polygons) for o in made)


@pytest.mark.parametrize(
    "make,kw,message",
    [
        ("nothing", {}, "Select curve, text, Grease Pencil or edge-loop mesh"),
        ("open_curve", {}, r"BézierCurve: nothing to fill: spline 1 is open \(not cyclic\)\. Make"),
        ("open_edges", {}, "its edges form no closed loop"),
        ("non_planar", {}, "is not planar: its points are up to"),
        (
            "circle",
            {"size": 1e-4, "max_elements": 10_000},
            r"about [\d,]+ quads, more than Max Elements \(10,000\)\. Set Element Size to at "
            r"least \d[\d.]* ?[a-zµ]*m, or raise Max Elements",
        ),
        (
            "thin_ring",
            {"size": 0.2},
            r"more than Max Elements \(2,000,000\): the outline near \(-?[\d.]+, -?[\d.]+, 2\) "
            "needs finer faces",
        ),
        ("empty_text", {}, "no characters"),
        ("circle", {"size": 0.2, "max_size": 0.1}, "Max Element Size must be at least"),
        ("circle", {"per_turn": 2}, "Edges per Turn must be 0"),
    ],
)
def test_errors_are_reported_and_nothing_changes(scene, make, kw, message):
    if make == "open_curve":
        bpy.ops.curve.primitive_bezier_curve_add()
    elif make == "open_edges":
        me = bpy.data.meshes.new("chain")
        me.from_pydata([(0, 0, 0), (1, 0, 0), (1, 1, 0)], [(0, 1), (1, 2)], [])
        ob = bpy.data.objects.new("chain", me)
        bpy.context.collection.objects.link(ob)
        ob.select_set(True)
        bpy.context.view_layer.objects.active = ob
    elif make == "non_planar":
        bpy.ops.curve.primitive_bezier_circle_add()
        bpy.context.active_object.data.splines[0].bezier_points[0].co.z = 0.5
    elif make == "circle":
        bpy.ops.curve.primitive_bezier_circle_add()
    elif make == "thin_ring":  # two splines 1e-5 apart: finer than any face the fill may make
        bpy.ops.curve.primitive_bezier_circle_add(location=(0, 0, 2))
        ring = bpy.context.active_object
        bpy.ops.curve.primitive_bezier_circle_add(radius=1 - 1e-5, location=(0, 0, 2))
        select_only(ring, bpy.context.active_object)
        bpy.ops.object.join()
    elif make == "empty_text":
        bpy.ops.object.text_add()
        bpy.context.active_object.data.body = ""
    if make == "nothing":
        bpy.ops.curve.primitive_bezier_circle_add()
        bpy.context.active_object.select_set(False)
    before = snapshot(bpy)
    with pytest.raises(RuntimeError, match=message):
        fill(**kw)
    assert snapshot(bpy) == before


def test_two_overlapping_circles_as_regions_with_materials(scene):
    a = bpy.ops.curve.primitive_bezier_circle_add(radius=1.0, location=(0, 0, 0))
    assert a == {"FINISHED"}
    first = bpy.context.active_object
    bpy.ops.curve.primitive_bezier_circle_add(radius=1.0, location=(1.0, 0, 0))
    second = bpy.context.active_object
    # One object holding both circles: join them so they are one outline with three regions.
    select_only(first, second)
    bpy.ops.object.join()
    assert fill(size=0.1, fill="union", region_materials=True) == {"FINISHED"}
    new = bpy.context.active_object
    region = face_regions(new)
    assert sorted(np.unique(region).tolist()) == [0, 1, 2]
    assert len(new.data.materials) == 3
    index = np.empty(len(new.data.polygons), np.int32)
    new.data.polygons.foreach_get("material_index", index)
    assert np.array_equal(index, region)
    assert not new.data.validate(), "Blender had to repair the written mesh"
    seams = np.zeros(len(new.data.edges), bool)
    new.data.edges.foreach_get("use_seam", seams)
    boundary_only, _ = expected_boundary(new)
    assert seams.sum() > boundary_only, "the region borders are seams too"


def expected_boundary(ob):
    """Number of edges used by one face, and by two."""
    me = ob.data
    e = np.empty(len(me.loops), np.int64)
    me.loops.foreach_get("edge_index", e)
    uses = np.bincount(e, minlength=len(me.edges))
    return int((uses == 1).sum()), int((uses == 2).sum())


def test_max_element_size_caps_every_face(scene):
    """For simulation: with Max Element Size = Element Size no face inside is wider than it,
    all quads, and more of them than the graded fill; the input is unchanged."""
    bpy.ops.curve.primitive_bezier_circle_add(radius=2.0)
    circle = bpy.context.active_object
    before = snapshot(bpy)[circle.name]
    assert fill(size=0.2) == {"FINISHED"}
    n_graded = len(bpy.context.active_object.data.polygons)
    circle.select_set(True)
    bpy.context.view_layer.objects.active = circle
    assert fill(size=0.2, max_size=0.2) == {"FINISHED"}
    capped = bpy.context.active_object
    sizes, world, corners = faces_and_world_positions(capped)
    assert np.all(sizes == 4)
    q = world[corners.reshape(-1, 4)][:, :, :2]
    assert (q.max(axis=1) - q.min(axis=1)).max() <= 0.2 * (1 + 1e-5)
    assert len(sizes) > n_graded
    assert snapshot(bpy)[circle.name] == before, "the input changed"


def test_edges_per_turn_refines_a_small_circle_only(scene):
    """Edges per Turn = 48 on a small circle beside a large one (two objects): the small one's
    outline gets at least 48 edges and finer faces than without, the large one is unchanged;
    all quads, the inputs unchanged."""
    bpy.ops.curve.primitive_bezier_circle_add(radius=0.25, location=(0, 0, 0))
    small = bpy.context.active_object
    bpy.ops.curve.primitive_bezier_circle_add(radius=2.0, location=(6, 0, 0))
    large = bpy.context.active_object
    before = snapshot(bpy)
    counts = {}
    for per_turn in (0, 48):
        select_only(small, large)
        assert fill(size=0.4, per_turn=per_turn) == {"FINISHED"}
        made = sorted(bpy.context.selected_objects, key=lambda ob: ob.location.x)
        counts[per_turn] = [expected_boundary(ob)[0] for ob in made]
        assert all(np.all(faces_and_world_positions(ob)[0] == 4) for ob in made)
    assert counts[48][0] >= 48 > counts[0][0]
    assert counts[48][1] == counts[0][1]
    after = snapshot(bpy)
    assert {k: after[k] for k in before if k != "__meshes__"} == {
        k: v for k, v in before.items() if k != "__meshes__"
    }, "an input changed"


def test_every_result_has_a_planar_uv_map(scene):
    """A 2 × 1 rectangle drawn as an edge loop, rotated and moved: the result's "UVMap" is the
    outline's plane with its box in [0, 1]² and the aspect kept (u spans 1, v a half), each
    corner's UV the local position scaled and moved."""
    bpy.ops.mesh.primitive_plane_add(size=1.0)
    plane = bpy.context.active_object
    plane.scale = (2.0, 1.0, 1.0)
    bpy.ops.object.transform_apply(scale=True)
    plane.rotation_euler = (0.3, 0.0, 0.7)
    plane.location = (1.0, 2.0, 3.0)
    bpy.ops.object.mode_set(mode="EDIT")
    bpy.ops.mesh.delete(type="ONLY_FACE")
    bpy.ops.object.mode_set(mode="OBJECT")
    assert fill(size=0.1) == {"FINISHED"}
    new = bpy.context.active_object
    me = new.data
    assert [layer.name for layer in me.uv_layers] == ["UVMap"]
    uv = np.empty(len(me.loops) * 2, np.float32)
    me.uv_layers["UVMap"].uv.foreach_get("vector", uv)
    uv = uv.reshape(-1, 2)
    assert uv.min() >= -1e-6 and uv.max() <= 1 + 1e-6
    span = uv.max(axis=0) - uv.min(axis=0)
    assert max(span) == pytest.approx(1.0, abs=1e-5) and min(span) == pytest.approx(0.5, abs=1e-5)
    co = np.empty(len(me.vertices) * 3)
    me.vertices.foreach_get("co", co)
    corners = np.empty(len(me.loops), np.int64)
    me.loops.foreach_get("vertex_index", corners)
    local = co.reshape(-1, 3)[corners][:, :2]  # the plane's own xy (it lies in local z = 0)
    fit, *_ = np.linalg.lstsq(np.column_stack([local, np.ones(len(local))]), uv, rcond=None)
    assert np.allclose(np.column_stack([local, np.ones(len(local))]) @ fit, uv, atol=1e-5)


def test_the_sidebar_estimates_the_selection_before_filling(scene):
    """The sidebar's estimate for the current settings is at least what the fill makes (it is
    generous, as the refusal estimate is) and within 20× of it; nothing selected, no line."""
    ops = importlib.import_module(MODULE + ".operators")
    settings = bpy.context.scene.quadmesh
    settings.size = 0.1
    bpy.ops.curve.primitive_bezier_circle_add(radius=1.0)
    a = bpy.context.active_object
    bpy.ops.object.text_add(location=(3, 0, 0))
    text = bpy.context.active_object
    select_only(a, text)
    line = ops.selection_estimate(bpy.context, settings)
    estimate = int(line.removeprefix("About ").removesuffix(" quads").replace(",", ""))
    assert fill(size=0.1) == {"FINISHED"}
    made = sum(len(ob.data.polygons) for ob in bpy.context.selected_objects)
    assert made <= estimate <= 20 * made
    select_only(a)
    a.select_set(False)
    assert ops.selection_estimate(bpy.context, settings) == ""


def test_the_demo_render_shows_the_fill_with_its_wireframe(scene, tmp_path):
    """``make demo``'s render (Cycles on the CPU, headless) on a filled circle: the image's
    centre is the face colour, the background the world's, and the wireframe makes dark pixels
    inside the disc."""
    demo = importlib.import_module("tools.blender_demo")
    bpy.ops.curve.primitive_bezier_circle_add(radius=1.0)
    assert fill(size=0.25) == {"FINISHED"}
    path = tmp_path / "render.png"
    demo.render([bpy.context.active_object], [0.25], path, samples=2, resolution=(96, 54))
    image = bpy.data.images.load(str(path))
    px = np.array(image.pixels[:]).reshape(54, 96, 4)[..., :3]
    centre, corner = px[20:34, 41:55].reshape(-1, 3), px[:4, :4].reshape(-1, 3)
    assert demo.COLOURS[0][2] > demo.COLOURS[0][0] + 0.3  # the first result is blue
    blue = np.median(centre[:, 2] - centre[:, 0])
    assert blue > 0.15, f"the disc is not blue: {np.median(centre, axis=0)}"
    assert corner.mean() > 0.8 and np.ptp(corner.mean(axis=0)) < 0.05  # the light grey world
    brightness = centre.sum(axis=1)  # the wire is thinner than a pixel here: it darkens some
    assert brightness.min() < 0.85 * brightness.max(), "no wireframe in the disc"
