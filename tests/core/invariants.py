"""The one shared check of every mesh the core returns (README "Correct by construction").

``assert_valid_mesh`` is written independently of the pipeline's own bookkeeping: it looks only
at the output arrays and the input curves.
"""

from __future__ import annotations

import numpy as np
import shapely

from core import tolerances as tol
from core.domain import ValidDomain
from core.mesh import QuadMesh


def quad_areas(mesh: QuadMesh) -> np.ndarray:
    c = mesh.corners()
    x, y = c[..., 0], c[..., 1]
    return 0.5 * (x * np.roll(y, -1, axis=1) - np.roll(x, -1, axis=1) * y).sum(axis=1)


def corner_turns(mesh: QuadMesh) -> np.ndarray:
    """``(F, 4)`` sine of the turn at each corner (positive: convex, counter-clockwise)."""
    c = mesh.corners()
    e = np.roll(c, -1, axis=1) - c
    f = np.roll(e, -1, axis=1)
    cross = e[..., 0] * f[..., 1] - e[..., 1] * f[..., 0]
    return cross / (np.linalg.norm(e, axis=2) * np.linalg.norm(f, axis=2))


def assert_valid_mesh(mesh: QuadMesh, domain: ValidDomain) -> dict:
    """Assert every invariant of an output mesh; return measured figures for further checks.

    * all quads, every index valid, no unused vertex, no repeated vertex in a quad;
    * strictly convex and counter-clockwise;
    * conforming: every edge in at most two quads, twins opposite; no vertex inside an edge
      (no T-junction / hanging node);
    * edges in one quad lie on the input curves (their ends exactly, their middles within the
      chord tolerance); the boundary is a set of closed loops;
    * every input curve is carried: each input vertex is within the chord tolerance of the
      mesh boundary, which has the right total length;
    * the mesh covers the domain: area equal up to the chord error.
    """
    V, Q = mesh.vertices, mesh.quads
    assert V.ndim == 2 and V.shape[1] == 2 and np.isfinite(V).all()
    assert Q.ndim == 2 and Q.shape[1] == 4 and len(Q) > 0, "not an all-quad mesh"
    assert Q.min() >= 0 and Q.max() < len(V), "quad index out of range"
    assert np.array_equal(np.unique(Q), np.arange(len(V))), "unused vertices"
    s = np.sort(Q, axis=1)
    assert np.all(s[:, 1:] != s[:, :-1]), "a quad repeats a vertex"

    turns = corner_turns(mesh)
    assert turns.min() > 0, (
        f"a quad is not strictly convex and CCW (min sin turn {turns.min():.3g})"
    )

    directed = np.stack([Q, np.roll(Q, -1, axis=1)], axis=2).reshape(-1, 2).astype(np.int64)
    n = np.int64(len(V))
    d_keys = directed[:, 0] * n + directed[:, 1]
    assert len(np.unique(d_keys)) == len(d_keys), "a directed edge appears twice (overlap or flip)"
    und = np.sort(directed, axis=1)
    ukeys, inv, cnt = np.unique(und[:, 0] * n + und[:, 1], return_inverse=True, return_counts=True)
    u = np.column_stack([ukeys // n, ukeys % n])
    assert cnt.max() <= 2, "an edge is shared by more than two quads"
    boundary = directed[cnt[inv.ravel()] == 1]

    # No vertex lies inside any edge (a T-junction would).
    extent = domain.extent
    eps = 1e-9 * extent
    lines = shapely.linestrings(np.stack([V[u[:, 0]], V[u[:, 1]]], axis=1))
    tree = shapely.STRtree(lines)
    pi, ei = tree.query(shapely.points(V), predicate="dwithin", distance=eps)
    own = (u[ei, 0] == pi) | (u[ei, 1] == pi)
    assert own.all(), f"T-junction: vertex {pi[~own][0]} lies on edge {u[ei[~own][0]]}"

    # Boundary edges are closed loops on the input curves.
    outdeg = np.bincount(boundary[:, 0], minlength=len(V))
    indeg = np.bincount(boundary[:, 1], minlength=len(V))
    assert np.array_equal(outdeg, indeg) and outdeg.max() <= 1, "boundary is not closed loops"
    starts, ends, _ = domain.segments()
    curve_tree = shapely.STRtree(shapely.linestrings(np.stack([starts, ends], axis=1)))

    def to_curves(xy):
        return curve_tree.query_nearest(
            shapely.points(xy), return_distance=True, all_matches=False
        )[1]

    chord_tol = tol.MAX_CHORD_DEVIATION * mesh.size * 1.0001
    # Along every boundary loop, crossings (and kept corners) alternate with chord midpoints:
    # the crossings lie exactly on the curves, the midpoints within the chord tolerance.
    succ = np.full(len(V), -1)
    succ[boundary[:, 0]] = boundary[:, 1]
    dist_all = np.full(len(V), np.nan)
    bv = np.unique(boundary)
    dist_all[bv] = to_curves(V[bv])
    assert np.nanmax(dist_all) <= chord_tol, "a boundary vertex is off the curves"
    seen = np.zeros(len(V), bool)
    nodes = []
    for start in bv:
        if seen[start]:
            continue
        loop = [start]
        seen[start] = True
        v = succ[start]
        while v != start:
            loop.append(v)
            seen[v] = True
            v = succ[v]
        assert len(loop) % 2 == 0, "a boundary loop has an odd number of edges"
        d = dist_all[np.asarray(loop)]
        cls = 0 if d[0::2].max() <= d[1::2].max() else 1
        exact = d[cls::2].max()
        assert exact <= 1e-7 * extent, f"boundary nodes are {exact:.3g} off the curves"
        nodes.extend(loop[cls::2])
    mids = 0.5 * (V[boundary[:, 0]] + V[boundary[:, 1]])
    dm = to_curves(mids)
    assert dm.max() <= chord_tol, f"a boundary edge leaves the curve by {dm.max():.3g}"

    btree = shapely.STRtree(
        shapely.linestrings(np.stack([V[boundary[:, 0]], V[boundary[:, 1]]], axis=1))
    )
    input_pts = np.concatenate(domain.loops)
    dc = btree.query_nearest(shapely.points(input_pts), return_distance=True, all_matches=False)[1]
    assert dc.max() <= chord_tol, f"an input vertex is {dc.max():.3g} from the mesh boundary"
    b_len = np.linalg.norm(V[boundary[:, 1]] - V[boundary[:, 0]], axis=1).sum()
    assert b_len <= domain.perimeter * (1 + 1e-9), "mesh boundary longer than the curves"

    area = quad_areas(mesh)
    total = float(area.sum())
    allowed = domain.perimeter * max(float(dc.max()), eps) + eps
    assert abs(total - domain.area) <= allowed, (
        f"mesh area {total:.9g} differs from the domain's {domain.area:.9g} by more than the "
        f"chord error {allowed:.3g}"
    )
    return {
        "area": total,
        "chord_error": float(dc.max()),
        "boundary_length": float(b_len),
        "boundary_nodes": np.asarray(nodes, dtype=np.int64),
    }
