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
      chord tolerance); the boundary is a set of closed loops; region borders lie on the curves;
    * every input curve is carried: each input vertex is within the chord tolerance of the
      mesh boundary, which has the right total length;
    * the mesh covers the domain: area equal up to the chord error, region by region;
    * junctions, hanging curves (carried on edges, their ends vertices) and isolated points.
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
    # Region borders: edges whose two quads belong to different regions.
    face_of = np.repeat(np.arange(len(Q)), 4)
    order = np.argsort(inv.ravel(), kind="stable")
    pair = inv.ravel()[order]
    twin = np.flatnonzero(pair[1:] == pair[:-1])
    fa, fb = face_of[order[twin]], face_of[order[twin + 1]]
    border = directed[order[twin]][mesh.regions[fa] != mesh.regions[fb]]

    # No vertex lies inside any edge (a T-junction would).
    extent = domain.extent
    eps = 1e-9 * extent
    lines = shapely.linestrings(np.stack([V[u[:, 0]], V[u[:, 1]]], axis=1))
    tree = shapely.STRtree(lines)
    pi, ei = tree.query(shapely.points(V), predicate="dwithin", distance=eps)
    own = (u[ei, 0] == pi) | (u[ei, 1] == pi)
    assert own.all(), f"T-junction: vertex {pi[~own][0]} lies on edge {u[ei[~own][0]]}"

    # Boundary edges form closed loops (a loop may pass a pinch point more than once).
    outdeg = np.bincount(boundary[:, 0], minlength=len(V))
    indeg = np.bincount(boundary[:, 1], minlength=len(V))
    assert np.array_equal(outdeg, indeg), "boundary is not closed loops"
    starts, ends, _ = domain.segments()
    curve_tree = shapely.STRtree(shapely.linestrings(np.stack([starts, ends], axis=1)))

    def to_curves(xy):
        return curve_tree.query_nearest(
            shapely.points(xy), return_distance=True, all_matches=False
        )[1]

    chord_tol = tol.MAX_CHORD_DEVIATION * mesh.size * 1.0001
    # Every vertex on a boundary or region border lies on an input curve (1e-9 of the extent):
    # crossings, kept corners and chord midpoints alike. Crossings (and kept corners) alternate
    # with chord midpoints along every curve: the graph of curve edges is bipartite.
    curve_edges = np.concatenate([boundary, border])
    cv = np.unique(curve_edges)
    off = to_curves(V[cv])
    assert off.max() <= eps, (
        f"a boundary vertex is {off.max():.3g} off the curves at {V[cv[np.argmax(off)]]}"
    )
    nodes = _node_side(curve_edges, V, to_curves)
    mids = 0.5 * (V[boundary[:, 0]] + V[boundary[:, 1]])
    dm = to_curves(mids)
    assert dm.max() <= chord_tol, f"a boundary edge leaves the curve by {dm.max():.3g}"

    btree = shapely.STRtree(
        shapely.linestrings(np.stack([V[curve_edges[:, 0]], V[curve_edges[:, 1]]], axis=1))
    )
    arr = domain.arrangement
    two_sided = arr.left != arr.right
    input_pts = np.concatenate([c for c, t in zip(arr.chains, two_sided) if t])
    dc = btree.query_nearest(shapely.points(input_pts), return_distance=True, all_matches=False)[1]
    assert dc.max() <= chord_tol, f"an input vertex is {dc.max():.3g} from the mesh boundary"
    b_len = np.linalg.norm(V[curve_edges[:, 1]] - V[curve_edges[:, 0]], axis=1).sum()
    assert b_len <= domain.perimeter * (1 + 1e-9), "mesh curves longer than the input curves"
    bm = to_curves(0.5 * (V[border[:, 0]] + V[border[:, 1]])) if len(border) else np.zeros(1)
    assert bm.max() <= chord_tol, f"a region border leaves the curves by {bm.max():.3g}"

    hanging = [c for c, t in zip(arr.chains, two_sided) if not t]
    if hanging:
        _assert_hanging_carried(V, u, hanging, eps)
    # Junctions, the free ends of hanging curves and isolated points are mesh vertices exactly.
    ends = [c[[0, -1]] for c, closed in zip(arr.chains, arr.closed) if not closed]
    for p in np.concatenate(ends) if ends else []:
        assert np.min(np.abs(V - p).max(axis=1)) == 0.0, f"chain end {p} is not a mesh vertex"
    for p in domain.points:
        assert np.min(np.abs(V - p).max(axis=1)) == 0.0, f"point {p} is not a mesh vertex"
    for p in domain.kept:
        assert np.min(np.abs(V - p).max(axis=1)) == 0.0, f"kept point {p} is not a mesh vertex"

    # Regions: each region's quads cover that face of the arrangement, and no other.
    for r, face in enumerate(domain.arrangement.regions):
        got = float(quad_areas(mesh)[mesh.regions == r].sum())
        assert abs(got - face.area) <= face.length * max(chord_tol, eps), (
            f"region {r} has area {got:.9g}, its face {face.area:.9g}"
        )
    assert set(np.unique(mesh.regions).tolist()) <= set(range(domain.arrangement.n_regions))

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


#: The block of cells a sharp corner or an isolated point splits (Fig. 6, ``cut._spokes``) is
#: its cell and two rings around it: no point of it is farther than 3√2 cells from the corner.
KEPT_BLOCK_REACH = 3.0 * np.sqrt(2.0)


def sharp_corners(domain: ValidDomain, sharp_angle: float = 30.0) -> np.ndarray:
    """``(k, 2)``: the input vertices turning by more than ``sharp_angle`` degrees, the ends of
    open chains (junctions and free ends) and the isolated points."""
    out = [np.reshape(domain.points, (-1, 2))]
    for c, closed in zip(domain.arrangement.chains, domain.arrangement.closed):
        c = np.asarray(c, np.float64)
        if closed:
            before, after = c - np.roll(c, 1, axis=0), np.roll(c, -1, axis=0) - c
            at = c
        else:
            before, after, at = c[1:-1] - c[:-2], c[2:] - c[1:-1], c[1:-1]
            out.append(c[[0, -1]])
        cos = (before * after).sum(axis=1) / (
            np.linalg.norm(before, axis=1) * np.linalg.norm(after, axis=1)
        )
        out.append(at[np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))) > sharp_angle])
    return np.concatenate(out)


def crossing_corner_angles(mesh: QuadMesh, domain: ValidDomain, nodes: np.ndarray) -> np.ndarray:
    """The quads' angles at the mesh vertices where a curve crosses a cell side, outside the
    blocks of cells that sharp corners and isolated points split.

    ``nodes`` are the boundary nodes from ``assert_valid_mesh``; those at input vertices are
    kept corners (they keep their input angle), the others crossings. A crossing closer than
    ``KEPT_BLOCK_REACH`` cells of the largest size to a sharp corner or a point
    (``sharp_corners``) is left out: the cut-corner analysis is about a curve crossing a side, not
    about the spokes there."""
    V = mesh.vertices
    inputs = np.concatenate([np.asarray(c) for c in domain.arrangement.chains])
    tree = shapely.STRtree(shapely.points(inputs))
    gap = tree.query_nearest(shapely.points(V[nodes]), return_distance=True, all_matches=False)[1]
    crossing = nodes[gap > 1e-9 * domain.extent]
    corners = sharp_corners(domain)
    if len(corners) and len(crossing):
        near = shapely.STRtree(shapely.points(corners)).query_nearest(
            shapely.points(V[crossing]), return_distance=True, all_matches=False
        )[1]
        crossing = crossing[near >= KEPT_BLOCK_REACH * mesh.size]
    c = mesh.corners()
    e1 = np.roll(c, -1, axis=1) - c
    e0 = np.roll(c, 1, axis=1) - c
    cos = (e0 * e1).sum(axis=2) / (np.linalg.norm(e0, axis=2) * np.linalg.norm(e1, axis=2))
    ang = np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
    return ang[np.isin(mesh.quads, crossing)]


def _assert_hanging_carried(V, edges, chains, exact: float) -> None:
    """Each hanging chain is a path of mesh edges: its ends are mesh vertices, and two
    consecutive mesh vertices lying on it (within ``exact``; chord midpoints lie on it too)
    are joined by an edge."""
    adj: dict = {}
    for a, b in edges.tolist():
        adj.setdefault(a, set()).add(b)
        adj.setdefault(b, set()).add(a)
    for c in chains:
        line = shapely.LineString(c)
        d = shapely.distance(line, shapely.points(V))
        on = np.flatnonzero(d <= exact)
        for end in (c[0], c[-1]):
            assert np.min(np.abs(V[on] - end).max(axis=1)) == 0.0, (
                f"the end {end} of a hanging curve is not a mesh vertex"
            )
        order = on[np.argsort(shapely.line_locate_point(line, shapely.points(V[on])))]
        for u, w in zip(order[:-1], order[1:]):
            assert w in adj[u], f"the hanging curve is not carried between {V[u]} and {V[w]}"


def _node_side(edges: np.ndarray, V: np.ndarray, to_curves) -> np.ndarray:
    """2-colour the curve-edge graph; return the colour class of the nodes (crossings and kept
    vertices) rather than the chord midpoints. A chord midpoint is the curve's point nearest
    the middle of its two neighbours (``cut._chord_midpoints``); a node is that only by
    accident, so in each component the class whose vertices are farther from it (the median)
    is the nodes; a vertex with other than two curve neighbours (a junction) is a node."""
    adj: dict = {}
    for a, b in edges.tolist():
        adj.setdefault(a, []).append(b)
        adj.setdefault(b, []).append(a)
    colour: dict = {}
    nodes = []
    for start in adj:
        if start in colour:
            continue
        colour[start] = 0
        comp, stack = [start], [start]
        while stack:
            v = stack.pop()
            for w in adj[v]:
                if w not in colour:
                    colour[w] = 1 - colour[v]
                    comp.append(w)
                    stack.append(w)
                else:
                    assert colour[w] != colour[v], "curve edges do not alternate node/midpoint"
        side = [[v for v in comp if colour[v] == c] for c in (0, 1)]
        nodes.extend(max(side, key=lambda vs: _not_midpoint(vs, adj, V, to_curves)))
    return np.asarray(nodes, dtype=np.int64)


def _not_midpoint(vs: list, adj: dict, V: np.ndarray, to_curves) -> float:
    """How far the vertices ``vs`` are from being chord midpoints: the median distance from
    each to the curve's point nearest its two neighbours' middle (inf with a junction)."""
    if any(len(adj[v]) != 2 for v in vs):
        return np.inf
    pairs = np.array([adj[v] for v in vs])
    middle = 0.5 * (V[pairs[:, 0]] + V[pairs[:, 1]])
    # A midpoint is exactly as far from its neighbours' middle as the curve is.
    gap = to_curves(middle)
    return float(np.median(np.linalg.norm(V[vs] - middle, axis=1) - gap))
