"""Read back what a user sees: the written mesh's faces, angles and area, in world space."""

from __future__ import annotations

import numpy as np


def faces_and_world_positions(ob):
    me = ob.data
    sizes = np.empty(len(me.polygons), np.int64)
    me.polygons.foreach_get("loop_total", sizes)
    co = np.empty(len(me.vertices) * 3)
    me.vertices.foreach_get("co", co)
    co = co.reshape(-1, 3)
    m = np.array(ob.matrix_world)
    world = co @ m[:3, :3].T + m[:3, 3]
    corners = np.empty(len(me.loops), np.int64)
    me.loops.foreach_get("vertex_index", corners)
    return sizes, world, corners


def quad_angles_and_area(ob):
    """``(F, 4)`` interior angles in degrees and the total area, from the written mesh."""
    sizes, world, corners = faces_and_world_positions(ob)
    assert np.all(sizes == 4), "not all quads"
    q = world[corners.reshape(-1, 4)]
    prev = np.roll(q, 1, axis=1) - q
    nxt = np.roll(q, -1, axis=1) - q
    cos = np.einsum("fkd,fkd->fk", prev, nxt) / (
        np.linalg.norm(prev, axis=2) * np.linalg.norm(nxt, axis=2)
    )
    ang = np.degrees(np.arccos(np.clip(cos, -1, 1)))
    a = np.cross(q[:, 1] - q[:, 0], q[:, 2] - q[:, 0]) + np.cross(
        q[:, 2] - q[:, 0], q[:, 3] - q[:, 0]
    )
    area = 0.5 * np.linalg.norm(a, axis=1).sum()
    return ang, float(area)


def snapshot(bpy):
    """Everything a fill may not change: objects, their data and transforms, selection."""
    out = {}
    for ob in bpy.data.objects:
        data = ob.data
        key = (ob.type, data.name if data else None, tuple(map(tuple, ob.matrix_world)))
        if ob.type == "CURVE":
            pts = []
            for sp in data.splines:
                for p in sp.bezier_points:
                    pts.append(tuple(p.co))
                for p in sp.points:
                    pts.append(tuple(p.co))
            key += (tuple(pts),)
        elif ob.type == "MESH":
            key += (len(data.vertices), len(data.edges), len(data.polygons))
        elif ob.type == "FONT":
            key += (data.body,)
        out[ob.name] = key
    out["__meshes__"] = sorted(m.name for m in bpy.data.meshes)
    return out


def assert_has_vertices(ob, points, tol: float = 1e-6) -> None:
    """Each of ``points`` (object-local) is a vertex of ``ob``'s mesh."""
    co = np.empty(len(ob.data.vertices) * 3)
    ob.data.vertices.foreach_get("co", co)
    co = co.reshape(-1, 3)
    for p in points:
        assert np.abs(co - p).max(axis=1).min() < tol, f"no vertex at {p}"


def face_regions(ob) -> np.ndarray:
    """The ``quadmesh_region`` attribute of each face of the written mesh."""
    regions = np.empty(len(ob.data.polygons), np.int32)
    ob.data.attributes["quadmesh_region"].data.foreach_get("value", regions)
    return regions


def boundary_loops(ob) -> int:
    """How many closed loops the edges used by one face of ``ob``'s mesh form."""
    sizes, _, corners = faces_and_world_positions(ob)
    start = np.cumsum(sizes) - sizes
    nxt = np.arange(len(corners)) + 1
    nxt[start + sizes - 1] = start
    edges = np.sort(np.column_stack([corners, corners[nxt]]), axis=1)
    uniq, count = np.unique(edges, axis=0, return_counts=True)
    single = uniq[count == 1]
    parent = np.arange(len(ob.data.vertices))
    for a, b in single:  # union-find over the few boundary edges
        ra, rb = a, b
        while parent[ra] != ra:
            ra = parent[ra]
        while parent[rb] != rb:
            rb = parent[rb]
        parent[max(ra, rb)] = min(ra, rb)
    roots = set()
    for v in np.unique(single):
        while parent[v] != v:
            v = parent[v]
        roots.add(int(v))
    return len(roots)


def fill(**kw):
    import bpy

    return bpy.ops.object.quadmesh_fill(**kw)


def select_only(*objects):
    """Select exactly ``objects``, the last one active."""
    import bpy

    for ob in bpy.context.scene.objects:
        ob.select_set(False)
    for ob in objects:
        ob.select_set(True)
    bpy.context.view_layer.objects.active = objects[-1]


def interior_angles(loop: np.ndarray) -> np.ndarray:
    """``(n,)`` degrees: the angle at each vertex of ``loop`` on its left (the validated
    domain's loops have the meshed face on their left)."""
    prev, nxt = np.roll(loop, 1, axis=0) - loop, np.roll(loop, -1, axis=0) - loop
    turn = nxt[:, 0] * prev[:, 1] - nxt[:, 1] * prev[:, 0]  # numpy 2 has no 2-D np.cross
    ang = np.degrees(np.arctan2(turn, np.einsum("ij,ij->i", nxt, prev)))
    return np.where(ang < 0, ang + 360.0, ang)


def assert_tilt_bound(ang: np.ndarray, loops, tol: float = 0.01) -> None:
    """Issue 15's bound for quality="tilt", read back in float32 (``tol`` degrees): every quad
    angle within [45°, 135°], except that each input corner below 45° keeps exactly one quad
    angle, equal to its own."""
    corners = np.concatenate([interior_angles(np.asarray(loop)) for loop in loops])
    acute = np.sort(corners[corners < 45.0 - tol])
    low = np.sort(ang[ang < 45.0 - tol])
    assert len(low) == len(acute), (low, acute)
    assert np.allclose(low, acute, atol=tol), (low, acute)
    assert ang.max() <= 135.0 + tol, ang.max()
