"""Blender data ↔ core arrays: the only module that reads curve data or writes mesh data.

Reading: Bézier splines are sampled at the curve's own resolution (the points ``to_mesh()``
would give), poly splines point by point, NURBS and anything else through the evaluated mesh;
text objects through their evaluated curve; mesh objects through their wire edges, or else the
boundary of their faces, and their loose vertices as isolated points; Grease Pencil drawings
through the strokes of the current frame (cyclic strokes are outlines). Open splines and open
edge chains are hanging curves. Everything is in object-local space, fitted to one plane
(non-planar input is refused with the measured deviation), and handed to the core as 2-D
curves.

Writing: one new mesh object per input, in the input's collections and with its transform (or,
re-filling, the result's own mesh emptied and written again), built with bulk ``foreach_set`` writes (no per-element Python loops), with face attributes
``quadmesh_region`` (int) and ``quadmesh_quality`` (float, the face's smallest angle in degrees),
boundary and region-border edges marked sharp and as seams, and a UV map "UVMap" (the outline's
plane, its bounding box into [0, 1]² with the aspect kept).
"""

import functools
from dataclasses import dataclass

import bpy
import numpy as np
import shapely

from .core import Curve, Domain, InvalidDomainError
from .core.errors import TooManyElementsError, UnresolvedFeatureError
from .core.mesh import border_edges_of
from .core.quality import min_angles

SUPPORTED = {"CURVE", "FONT", "MESH", "GREASEPENCIL", "GPENCIL"}

#: Grease Pencil object types: "GREASEPENCIL" (v3, Blender 4.3 and later) and "GPENCIL" (the
#: legacy kind, all 4.2 has).
PENCILS = {"GREASEPENCIL", "GPENCIL"}


#: Marks an edge of a net with junctions in the (points, closed) pairs the readers return.
GRAPH_EDGE = "graph edge"

#: Points farther than this (× the outline's extent) from their best-fit plane make the outline
#: non-planar. Text and curves drawn in Blender are flat to float precision.
PLANARITY = 1e-5


@dataclass
class Outline:
    """A planar outline: ``domain`` in plane coordinates, and the frame to map back.

    A plane point (u, v) is at ``origin + u * axis_u + v * axis_v`` in object-local space.
    ``scale`` is the object's world scale along the plane (for sizes given in world units).
    """

    domain: Domain
    origin: np.ndarray
    axis_u: np.ndarray
    axis_v: np.ndarray
    scale: float


def open_outline_message(ob, curves) -> str:
    """What to tell the user when nothing of ``ob`` is closed, in Blender's terms; ``curves``
    are the open curves' indices, in the order ``read_outline`` read them (a curve's splines,
    where all are Bézier or poly)."""
    if ob.type == "MESH":
        return (
            f"{ob.name}: nothing to fill: its edges form no closed loop. Close the outline "
            "(in Edit Mode select its two ends and press F), then fill again"
        )
    if ob.type in PENCILS:
        return (
            f"{ob.name}: nothing to fill: its strokes are open (not cyclic). Make a stroke "
            "cyclic to fill it (Edit Mode: Stroke > Toggle Cyclic), or draw it closed; an open "
            "stroke is carried as a line only inside a closed one"
        )
    simple = ob.type == "CURVE" and all(sp.type in ("BEZIER", "POLY") for sp in ob.data.splines)
    which = ", ".join(str(c + 1) for c in curves[:3]) if simple else ""
    splines = f"spline {which} is" if len(curves) == 1 else f"splines {which} are"
    what = splines if which else "its splines are"
    return (
        f"{ob.name}: nothing to fill: {what} open (not cyclic). Make a spline cyclic to fill "
        "it (Edit Mode: Curve > Toggle Cyclic, Alt+C); an open spline is carried as a line "
        "only inside a closed one"
    )


def error_message(ob, outline: Outline, exc) -> str:
    """A core error about ``ob``'s fill in Blender's words: the operator's option names, lengths
    in the scene's units, places in world coordinates."""
    if isinstance(exc, TooManyElementsError):
        head = f"{ob.name}: about {exc.estimate:,.0f} quads, more than Max Elements ({exc.limit:,})"
        if exc.size_needed is not None:
            size = _length(exc.size_needed * outline.scale)
            return f"{head}. Set Element Size to at least {size}, or raise Max Elements"
        return (
            f"{head}: the outline near {_place(ob, outline, exc.where)} needs finer faces. "
            "Raise Max Elements, or simplify the outline there"
        )
    if isinstance(exc, UnresolvedFeatureError) and exc.where is not None:
        return (
            f"{ob.name}: the outline near {_place(ob, outline, exc.where)} has curves closer "
            "together than any face can follow: they may touch. Join them or move them apart "
            "there"
        )
    return f"{ob.name}: {exc}"


def _length(value: float) -> str:
    """A length in the scene's units ("2.5 cm"), as Blender's fields show it."""
    units = bpy.context.scene.unit_settings
    try:
        return bpy.utils.units.to_string(units.system, "LENGTH", value * units.scale_length)
    except (ValueError, AttributeError):
        return f"{value:.4g}"


def _place(ob, outline: Outline, uv) -> str:
    """A plane point of ``outline`` in world coordinates, as "(x, y, z)"."""
    if uv is None:
        return "somewhere"
    local = outline.origin + uv[0] * outline.axis_u + uv[1] * outline.axis_v
    world = np.array(ob.matrix_world) @ np.append(local, 1.0)
    return "(" + ", ".join(f"{c:.4g}" for c in world[:3]) + ")"


def read_outline(ob, depsgraph) -> Outline:
    """Read ``ob`` (CURVE, FONT, MESH or Grease Pencil) as a planar outline; raise a core
    error if unusable."""
    points = np.zeros((0, 3))
    if ob.type == "MESH":
        loops = _mesh_loops(ob.data)
        points = _loose_vertices(ob.data)
    elif ob.type == "FONT":
        ob_eval = ob.evaluated_get(depsgraph)
        curve = ob_eval.to_curve(depsgraph, apply_modifiers=False)
        try:
            loops = _curve_loops(curve, ob_eval, depsgraph)
        finally:
            ob_eval.to_curve_clear()
        if not loops:
            raise InvalidDomainError("the text object has no characters with outlines to fill")
    elif ob.type in PENCILS:
        loops = _pencil_loops(ob, depsgraph)
        if not loops:
            raise InvalidDomainError(
                f"{ob.name} has no strokes to fill on its visible layers at frame "
                f"{depsgraph.scene.frame_current}"
            )
    else:
        loops = _curve_loops(ob.data, ob.evaluated_get(depsgraph), depsgraph)
    if not loops:
        raise InvalidDomainError(f"{ob.name} has no splines or edge loops to fill")
    return _planar(loops, ob, points)


def _pencil_loops(ob, depsgraph) -> list:
    """``(points (n, 3), cyclic)`` per stroke of a Grease Pencil drawing: the frame shown at the
    scene's current frame on every visible layer, each layer's own transform applied (object-
    local, as curves are). A cyclic stroke is an outline, an open one a hanging curve."""
    now = depsgraph.scene.frame_current
    v3 = ob.type == "GREASEPENCIL"
    data = ob.evaluated_get(depsgraph).data if v3 else ob.data
    loops = []
    for layer in data.layers:
        if layer.hide:
            continue
        matrix = np.array(layer.matrix_local if v3 else layer.matrix_layer)
        strokes = _drawing_strokes(layer.get_frame_at(now)) if v3 else _legacy_strokes(layer, now)
        for points, cyclic in strokes:
            if len(points) >= 2:
                loops.append((points @ matrix[:3, :3].T + matrix[:3, 3], cyclic))
    return loops


def _drawing_strokes(frame) -> list:
    """A v3 frame's strokes, read in bulk from the drawing's attributes."""
    if frame is None:
        return []
    drawing = frame.drawing
    n = len(drawing.strokes)
    if n == 0:
        return []
    position = drawing.attributes["position"]
    xyz = np.empty(len(position.data) * 3)
    position.data.foreach_get("vector", xyz)
    offsets = np.empty(n + 1, np.int64)
    drawing.curve_offsets.foreach_get("value", offsets)
    cyclic = np.zeros(n, bool)
    if "cyclic" in drawing.attributes:  # absent where no stroke is cyclic
        drawing.attributes["cyclic"].data.foreach_get("value", cyclic)
    xyz = xyz.reshape(-1, 3)
    return [(xyz[offsets[k] : offsets[k + 1]], bool(cyclic[k])) for k in range(n)]


def _legacy_strokes(layer, now: int) -> list:
    """A legacy (4.2) layer's strokes on the last frame at or before ``now``."""
    frames = [f for f in layer.frames if f.frame_number <= now] or list(layer.frames)[:1]
    if not frames:
        return []
    frame = max(frames, key=lambda f: f.frame_number)
    out = []
    for stroke in frame.strokes:
        co = np.empty(len(stroke.points) * 3)
        stroke.points.foreach_get("co", co)
        out.append((co.reshape(-1, 3), bool(stroke.use_cyclic)))
    return out


def _loose_vertices(me) -> np.ndarray:
    """``(k, 3)`` vertices on no edge: isolated points the mesh must have as vertices."""
    used = np.zeros(len(me.vertices), bool)
    if len(me.edges):
        ev = np.empty(len(me.edges) * 2, np.int64)
        me.edges.foreach_get("vertices", ev)
        used[ev] = True
    co = np.empty(len(me.vertices) * 3)
    me.vertices.foreach_get("co", co)
    return co.reshape(-1, 3)[~used]


def _bezier(points, resolution: int, cyclic: bool) -> np.ndarray:
    """Sample a Bézier spline exactly as Blender's ``interpolate_bezier`` does, vectorised."""
    n = len(points)
    co, hl, hr = (np.empty(n * 3) for _ in range(3))
    points.foreach_get("co", co)
    points.foreach_get("handle_left", hl)
    points.foreach_get("handle_right", hr)
    co, hl, hr = co.reshape(-1, 3), hl.reshape(-1, 3), hr.reshape(-1, 3)
    a = np.arange(n if cyclic else n - 1)
    b = (a + 1) % n
    t = (np.arange(resolution) / resolution)[None, :, None]
    p0, h0, h1, p1 = co[a, None], hr[a, None], hl[b, None], co[b, None]
    pts = (
        (1 - t) ** 3 * p0 + 3 * (1 - t) ** 2 * t * h0 + 3 * (1 - t) * t**2 * h1 + t**3 * p1
    ).reshape(-1, 3)
    return pts if cyclic else np.vstack([pts, co[-1:]])


def _curve_loops(curve, ob_eval, depsgraph) -> list:
    loops = []
    needs_mesh = False
    for spline in curve.splines:
        if spline.type == "BEZIER":
            pts = _bezier(spline.bezier_points, max(1, spline.resolution_u), spline.use_cyclic_u)
        elif spline.type == "POLY":
            raw = np.empty(len(spline.points) * 4)
            spline.points.foreach_get("co", raw)
            pts = raw.reshape(-1, 4)[:, :3]
        else:
            needs_mesh = True
            continue
        loops.append((pts, bool(spline.use_cyclic_u)))
    if needs_mesh:
        # NURBS are only available evaluated: take the evaluated mesh's edge loops instead.
        me = ob_eval.to_mesh()
        try:
            loops = _mesh_loops(me)
        finally:
            ob_eval.to_mesh_clear()
    return loops


def _mesh_loops(me) -> list:
    """Loops and open chains of a mesh's wire edges (or, if it has none, of its face boundary);
    a net with junctions as its single edges, to be faced in the plane (``_graph_curves``)."""
    ne = len(me.edges)
    if ne == 0:
        return []
    ev = np.empty(ne * 2, np.int64)
    me.edges.foreach_get("vertices", ev)
    ev = ev.reshape(-1, 2)
    uses = np.zeros(ne, np.int64)
    if len(me.loops):
        le = np.empty(len(me.loops), np.int64)
        me.loops.foreach_get("edge_index", le)
        uses = np.bincount(le, minlength=ne)
    chosen = ev[uses == 0] if np.any(uses == 0) else ev[uses == 1]
    co = np.empty(len(me.vertices) * 3)
    me.vertices.foreach_get("co", co)
    co = co.reshape(-1, 3)
    degree = np.bincount(chosen.ravel(), minlength=len(co))
    if np.any(degree > 2):
        # A net of edges (three or more at a vertex): its faces are found in the plane, after
        # the plane fit (_planar); each edge is handed on as one graph edge.
        return [(co[e], GRAPH_EDGE) for e in chosen]
    # Chain the edges with GEOS's line merge on vertex *indices* (vertex i at (i, 0)): it
    # joins edges at vertices of degree two, vectorised, and a chain that comes back to its
    # start is a loop. Indices, not positions, so coincident vertices stay apart.
    lines = shapely.linestrings(
        np.stack([chosen.astype(np.float64), np.zeros(chosen.shape)], axis=2)
    )
    merged = shapely.get_parts(shapely.line_merge(shapely.multilinestrings(lines)))
    loops = []
    for line in merged:
        idx = shapely.get_coordinates(line)[:, 0].astype(np.int64)
        closed = len(idx) > 2 and idx[0] == idx[-1]
        loops.append((co[idx[:-1] if closed else idx], bool(closed)))
    return loops


def _graph_curves(edges) -> list:
    """Curves of a net of edges in the plane: the boundary of every face it encloses as a loop
    (neighbouring faces share their border, the core's arrangement nodes them into regions),
    and the edges that enclose nothing (dangles, bridges) as hanging curves."""
    if not edges:
        return []
    lines = shapely.linestrings(np.stack(edges))
    faces, cuts, dangles, invalid = shapely.polygonize_full(lines)
    curves = [Curve(np.asarray(f.exterior.coords)[:-1], True) for f in shapely.get_parts(faces)]
    loose = shapely.line_merge(shapely.union_all([cuts, dangles, invalid]))
    for line in shapely.get_parts(loose):
        if not line.is_empty and line.geom_type == "LineString":
            curves.append(Curve(np.asarray(line.coords), False))
    return curves


def _planar(loops, ob, points=None) -> Outline:
    points = np.zeros((0, 3)) if points is None else points
    pts = np.concatenate([p for p, _ in loops] + [points])
    origin = pts.mean(axis=0)
    extent = float(np.ptp(pts, axis=0).max()) or 1.0
    _, _, vt = np.linalg.svd(pts - origin, full_matrices=False)
    normal = vt[2]
    if abs(normal[2]) > 1.0 - 1e-9:  # in the local XY plane: keep its axes exactly
        axis_u, axis_v = np.array([1.0, 0, 0]), np.array([0, 1.0, 0])
        normal = np.array([0, 0, 1.0])
    else:
        if normal[2] < 0:
            normal = -normal
        axis_u = vt[0]
        axis_v = np.cross(normal, axis_u)
    deviation = float(np.abs((pts - origin) @ normal).max())
    if deviation > PLANARITY * extent:
        hint = (
            "draw it on one plane (a fixed drawing plane, not on surfaces)"
            if ob.type in PENCILS
            else "flatten it or fill a planar outline"
        )
        raise InvalidDomainError(
            f"{ob.name} is not planar: its points are up to {deviation:.4g} from their best-fit "
            f"plane (allowed {PLANARITY * extent:.2g}); {hint}"
        )
    curves, graph = [], []
    for p, closed in loops:
        uv = np.column_stack([(p - origin) @ axis_u, (p - origin) @ axis_v])
        if closed is GRAPH_EDGE:
            graph.append(uv)
        else:
            curves.append(Curve(uv, closed))
    curves += _graph_curves(graph)
    uv_points = np.column_stack([(points - origin) @ axis_u, (points - origin) @ axis_v])
    m = np.array(ob.matrix_world)[:3, :3]
    scale = float(np.sqrt(np.linalg.norm(m @ axis_u) * np.linalg.norm(m @ axis_v))) or 1.0
    return Outline(Domain(curves=tuple(curves), points=uv_points), origin, axis_u, axis_v, scale)


def write_mesh(ob, outline: Outline, mesh, region_materials: bool = False):
    """Create ``<name>_quads`` beside ``ob`` from a core ``QuadMesh``; return the new object."""
    me = bpy.data.meshes.new(f"{ob.name}_quads")
    _write_geometry(me, outline, mesh, region_materials)
    new = bpy.data.objects.new(me.name, me)
    for collection in ob.users_collection:
        collection.objects.link(new)
    new.matrix_world = ob.matrix_world.copy()
    return new


def replace_mesh(result, outline: Outline, mesh, region_materials: bool = False) -> None:
    """Put a new fill into ``result``'s own mesh: the same object and mesh (name, transform,
    modifiers, materials, custom properties kept); the geometry and its attributes are new."""
    me = result.data
    me.clear_geometry()  # keeps the materials; removes the attributes and UV maps
    _write_geometry(me, outline, mesh, region_materials)


def _write_geometry(me, outline: Outline, mesh, region_materials: bool) -> None:
    """The quads, their attributes, marked edges, UV map and region materials into ``me``
    (empty)."""
    xyz = (
        outline.origin[None, :]
        + mesh.vertices[:, :1] * outline.axis_u[None, :]
        + mesh.vertices[:, 1:2] * outline.axis_v[None, :]
    )
    nv, nf = len(xyz), mesh.n_quads
    me.vertices.add(nv)
    me.loops.add(4 * nf)
    me.polygons.add(nf)
    me.attributes["position"].data.foreach_set("vector", xyz.astype(np.float32).ravel())
    corners = mesh.quads.astype(np.int32).ravel()
    corner_vert = me.attributes.get(".corner_vert")  # internal, but in 4.2 and 5.0; faster
    if corner_vert is not None:
        corner_vert.data.foreach_set("value", corners)
    else:
        me.loops.foreach_set("vertex_index", corners)
    me.polygons.foreach_set("loop_start", np.arange(0, 4 * nf, 4, dtype=np.int32))
    me.update(calc_edges=True)

    region = me.attributes.new("quadmesh_region", "INT", "FACE")
    region.data.foreach_set("value", mesh.regions.astype(np.int32))
    quality = me.attributes.new("quadmesh_quality", "FLOAT", "FACE")
    quality.data.foreach_set("value", min_angles(mesh).astype(np.float32))
    _mark_borders(me, mesh)
    _uv_map(me, mesh)
    if region_materials:
        _region_materials(me, mesh)
    # No me.validate() here: the core's mesh is valid by construction and the tests assert that
    # validate() finds nothing to repair; on a million quads it cost over a second.


def _region_materials(me, mesh) -> None:
    """A material "QuadMesh region <r>" per region, added to ``me``'s slots where missing (a
    re-fill keeps the slots it has), and each face's index pointing at its region's."""
    regions = np.unique(mesh.regions).tolist()
    for r in regions:
        name = f"QuadMesh region {r}"
        if me.materials.find(name) < 0:
            me.materials.append(bpy.data.materials.get(name) or bpy.data.materials.new(name))
    slot = np.array([me.materials.find(f"QuadMesh region {r}") for r in regions], np.int32)
    me.polygons.foreach_set("material_index", slot[np.searchsorted(regions, mesh.regions)])


@functools.cache
def seam_attribute() -> str:
    """Where this Blender keeps UV seams: ".uv_seam" in 4.2, "uv_seam" by 4.5 (the version
    matrix found 4.5 differs from 4.2; 4.3 and 4.4 are not tested), so it is asked of Blender
    once: a seam marked on a scratch mesh shows which attribute it lands in."""
    me = bpy.data.meshes.new("quadmesh seam probe")
    try:
        me.from_pydata([(0, 0, 0), (1, 0, 0), (0, 1, 0)], [], [(0, 1, 2)])
        me.edges[0].use_seam = True
        names = [a.name for a in me.attributes if a.name.endswith("uv_seam")]
    finally:
        bpy.data.meshes.remove(me)
    return names[0] if names else "uv_seam"


def _uv_map(me, mesh) -> None:
    """A UV map "UVMap": the planar projection in the outline's plane, its bounding box mapped
    into [0, 1]² with the aspect kept (the longer side spans [0, 1])."""
    lo = mesh.vertices.min(axis=0)
    span = float((mesh.vertices.max(axis=0) - lo).max()) or 1.0
    uv = (mesh.vertices[mesh.quads.ravel()] - lo) / span
    layer = me.uv_layers.new(name="UVMap")
    layer.uv.foreach_set("vector", uv.astype(np.float32).ravel())


def _mark_borders(me, mesh) -> None:
    """Boundary and region-border edges: sharp and seams (bulk, as edge attributes).

    The core names the border edges (few); each of Blender's edges is looked up among them by
    binary search, so a million-quad mesh is marked in a fraction of a second.
    """
    ne = len(me.edges)
    ev = np.empty(ne * 2, np.int64)
    me.edges.foreach_get("vertices", ev)
    ev = ev.reshape(-1, 2)
    n = np.int64(len(mesh.vertices))
    keys = np.minimum(ev[:, 0], ev[:, 1]) * n + np.maximum(ev[:, 0], ev[:, 1])
    border = border_edges_of(mesh.quads, mesh.regions, mesh.boundary_edges)
    flags = _member(keys, border[:, 0] * n + border[:, 1])
    # The edge attributes, not the RNA flags: edges.foreach_set("use_seam") costs ~0.9 s per
    # flag on a million quads, an attribute write ~1 ms. The seam attribute's name differs
    # between versions (tests read use_seam back to check the right one was written).
    for name in ("sharp_edge", seam_attribute()):
        attr = me.attributes.get(name) or me.attributes.new(name, "BOOLEAN", "EDGE")
        attr.data.foreach_set("value", flags)


def _member(keys: np.ndarray, sorted_keys: np.ndarray) -> np.ndarray:
    """``keys`` in ``sorted_keys`` (already sorted), by binary search."""
    if len(sorted_keys) == 0:
        return np.zeros(len(keys), bool)
    pos = np.minimum(np.searchsorted(sorted_keys, keys), len(sorted_keys) - 1)
    return sorted_keys[pos] == keys
