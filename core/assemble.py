"""Assembly: the quadtree around every depth's cut cells, their subdivision, the transitions,
the templates, and the numbered mesh (paper 2.1, 2.3, 2.4).

``finish`` takes the cut of every depth (``level.LevelCut``) and builds, in order:

1. the strongly balanced, graded quadtree with every depth's subdivided cells D and their side
   neighbours as required leaves at their own level (``quadtree.build_leveled``; constraints C1
   and C2, docs/design.md section 0, hold by construction);
2. the midpoint subdivision of each depth's polygons (``subdivide.py``), on the finest depth's
   keys (``transitions.key_scaler``), and where zones refine, the transitions between depths
   (``transitions.join_depths``);
3. the template quads of every other leaf (``templates.py``);
4. the numbered vertices and quads, each quad checked strictly convex and counter-clockwise;
   with zones, checked for T-junctions and for the angles beside the borders.

Each may find the cells too coarse (a finer depth grading into coarse cells, a polygon around a
sharp corner non-convex, a border that does not conform): it then returns the conflicts.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import numpy as np
import shapely

from . import quadtree
from . import tolerances as tol
from .conflicts import Attempt, Conflict, Reason
from .keys import NONGRID, KeyTable, pack, unpack
from .mesh import TEMPLATE, QuadMesh, boundary_edges_of
from .quadtree import Grid, Leaves
from .sizing import split_cells
from .smoothing import Freedom, Smoothed, smoothed
from .subdivide import polygon_centres, subdivide
from .templates import template_quads
from .transitions import (
    SAME_NODE,
    DepthQuads,
    hanging_nodes,
    join_depths,
    key_scaler,
    transition_angle_conflicts,
)

if TYPE_CHECKING:
    from .level import LevelCut, MeshJob
    from .zonemap import Zones


class Refined(NamedTuple):
    """A mesh made with refinement, and how: ``refinement`` ("zones" or "bands"; None where
    nothing refined), the number of halvings at the finest, that size, and the length of curve
    meshed finer."""

    mesh: QuadMesh
    refinement: str | None
    refinements: int
    size_finest: float
    refined_length: float

    def stats(self) -> dict:
        if self.refinement is None:  # not refined
            return {"refinements": 0, "size_finest": self.size_finest, "refined_length": 0.0}
        return {
            "refinement": self.refinement,
            "refinements": self.refinements,
            "size_finest": self.size_finest,
            "refined_length": self.refined_length,
        }


def finish(job: MeshJob, levels: list[LevelCut], zones: Zones | None = None) -> Attempt[QuadMesh]:
    """The mesh from every depth's cut (module docstring); ``zones`` where zones refine.

    Depth d's lattice nests in the finest one (depth K) with a scale of 2**(K − d): its
    doubled-lattice keys are scaled onto the finest doubled lattice, and its other keys are
    offset so that the depths never share one, except where ``transitions.join_depths`` joins
    a zone's border nodes. Bands are apart: the cut refuses another band's curve
    (``OTHER_BAND``) and the tree reports cells graded into (``GRADED_INTO``).
    """
    finest = max(lc.depth for lc in levels)
    grid = job.base.halved(finest)
    tree = _tree(job, levels, grid, finest, zones)
    if not tree.ok:
        return tree
    leaves = tree.value
    parts = _subdivided(job, levels, finest, zones)
    if not parts.ok:
        return parts
    nodes = DepthQuads.joined(parts.value)
    job.timer.lap("subdivide", 0.7)

    def region_of_lattice(xy):
        return job.region_of(grid.origin + xy * grid.size)

    t_quads, t_regions, t_stats = template_quads(
        leaves, grid.levels, nodes.d_leaves, region_of_lattice
    )
    job.timer.lap("templates", 0.9)
    assembled = _assemble(grid, nodes, t_quads)
    if not assembled.ok:
        return assembled
    vertices, quads = assembled.value
    edges = boundary_edges_of(quads)
    origin = np.concatenate([nodes.origin(), np.full(len(t_quads), TEMPLATE)]).astype(np.int8)
    borders = finest > 0 and zones is not None
    if borders:
        hanging = hanging_nodes(vertices, edges, SAME_NODE * grid.size)
        if len(hanging):
            return Attempt.failed(Conflict(Reason.NOT_CONFORMING, hanging))
    # The paper variant's borders keep the bounds of the unsmoothed quads; the tilt variant's
    # keep [45°, 135°], which the template pieces at a border reach only once smoothed.
    tilt = job.settings.quality == "tilt"
    if borders and not tilt:
        angles = _border_angles(job, zones, vertices, quads, origin)
        if not angles.ok:
            return angles
    vertices, moves = _smoothed(job, vertices, quads, origin != TEMPLATE)
    if borders and tilt:
        angles = _border_angles(job, zones, vertices, quads, origin)
        if not angles.ok:
            return angles
    job.timer.lap("assemble", 1.0)
    stats = dict(job.timer.stats)
    stats.update(t_stats)
    stats.update(
        {
            "subdivided_cells": int(len(nodes.d_leaves)),
            "polygons": int(sum(lc.polys.n_faces for lc in levels)),
            "leaves": int(len(leaves)),
            "moved_corners": int(sum(len(lc.moved.keys) for lc in levels)),
            "smoothing_moves": moves,
        }
    )
    regions = np.concatenate([nodes.regions, t_regions]).astype(np.int64)
    coarsest = job.base.size / 2.0 ** min(lc.depth for lc in levels)
    return Attempt.made(QuadMesh(vertices, quads, regions, edges, coarsest, stats, origin))


def _border_angles(job: MeshJob, zones: Zones, vertices, quads, origin) -> Attempt[None]:
    """The quads beside the zones' borders within their variant's bounds
    (``transitions.transition_angle_conflicts``)."""
    settings = job.settings
    return transition_angle_conflicts(
        job.base, zones, vertices, quads, origin, settings.delta, settings.quality
    )


def _smoothed(job: MeshJob, vertices: np.ndarray, quads: np.ndarray, suspects) -> Smoothed:
    """The vertices with the free ones of quads outside the variant's bound moved
    (``smoothing.py``): a vertex at a curve's vertex or at an isolated point stays, one inside
    a straight piece of a curve slides along it."""
    reach = tol.ON_INPUT_CURVE * job.dom.extent
    points = np.reshape(job.dom.points, (-1, 2))
    starts, ends = job.curves.starts, job.curves.ends

    def freedom(at: np.ndarray) -> Freedom:
        xy = vertices[at]
        which, seg = job.tree.query(shapely.points(xy), predicate="dwithin", distance=reach)
        hits = np.bincount(which, minlength=len(at))
        pinned = hits > 1
        rail = np.full((len(at), 2, 2), np.nan)
        one = np.flatnonzero(hits == 1)
        if len(one):
            s = seg[np.searchsorted(which, one)]
            a, b = starts[s], ends[s]
            at_end = np.minimum(
                np.linalg.norm(xy[one] - a, axis=1), np.linalg.norm(xy[one] - b, axis=1)
            )
            pinned[one[at_end <= reach]] = True
            inside = one[at_end > reach]
            rail[inside, 0], rail[inside, 1] = a[at_end > reach], b[at_end > reach]
        if len(points):
            gap = np.linalg.norm(xy[:, None, :] - points[None], axis=2).min(axis=1)
            pinned |= gap <= reach
        rail[pinned] = np.nan
        return Freedom(pinned, rail[:, 0], rail[:, 1])

    bound = tol.variant_bound(job.settings.quality, job.settings.delta)
    return smoothed(vertices, quads, freedom, bound, suspects)


def _tree(job: MeshJob, levels, grid: Grid, finest: int, zones) -> Attempt[Leaves]:
    """The quadtree with every depth's subdivided cells and their side neighbours as leaves at
    their level (a neighbour meshed at another depth is a transition, not required)."""
    required = {}
    for lc in levels:
        dx_, dy_ = unpack(lc.polys.d_cells)
        nb = np.concatenate(
            [
                np.column_stack([dx_ + ox, dy_ + oy])
                for ox, oy in ((0, 0), (1, 0), (-1, 0), (0, 1), (0, -1))
            ]
        )
        if zones is not None:
            nb = nb[zones.active(lc.depth, nb)]
        required[finest - lc.depth] = nb
    at_most = split_cells(job, grid)
    leaves, unmet = quadtree.build_leveled(grid, required, job.settings.grading, at_most)
    job.timer.lap("quadtree", 0.5)
    for level, keys in sorted(unmet.items(), reverse=True):
        if len(keys):  # a finer depth's grading reached these cells: they refine too
            ux, uy = unpack(keys)
            at = grid.xy((ux + 0.5) * 2**level, (uy + 0.5) * 2**level)
            return Attempt.failed(Conflict(Reason.GRADED_INTO, at), depth=finest - level)
    return Attempt.made(leaves)


def _subdivided(job: MeshJob, levels, finest: int, zones) -> Attempt[list[DepthQuads]]:
    """Each depth's polygons subdivided, on the finest keys, joined to the next depth along
    the zones' borders."""
    parts = []
    offset = np.int64(0)
    bound = tol.transition_bounds(job.settings.delta)[0][0]  # the cut quads' bound
    tilt = job.settings.quality == "tilt"
    last: dict = job.memo.get(("depth quads",), dict)
    for lc in levels:
        # A zone round that changes only finer depths assembles the coarser ones as they were
        # (depth 0, the whole shoreline, is most of the subdivision's time): the last cut of
        # each depth is remembered with its subdivision.
        held = last.get(lc.depth)
        how = (finest, int(offset), zones is None)
        if held is None or held[0] is not lc or held[1] != how:
            held = (lc, how, _depth_quads(lc, finest, offset, tilt, zones, bound))
            last[lc.depth] = held
        part, used = held[2]
        parts.append(part)
        offset += np.int64(used)
    if zones is not None:  # bands never touch: nothing to join
        grid = job.base.halved(finest)
        for d in range(1, finest + 1):
            joined = join_depths(parts[d - 1], parts[d], levels[d - 1], finest, grid, offset)
            if not joined.ok:
                return Attempt.failed(*joined.conflicts, depth=d)
            parts[d - 1], parts[d], offset = joined.value
    return Attempt.made(parts)


def _depth_quads(
    lc: LevelCut, finest: int, offset, tilt: bool, zones, bound: float
) -> tuple[DepthQuads, int]:
    """One depth's polygons subdivided, on the finest keys (its other keys from ``offset``),
    and how many keys it used; a searched centre keeps the cut quads' ``bound``."""
    polys = lc.polys
    extra = polys.node_keys[polys.node_keys >= NONGRID]
    key_base = int(extra.max() - NONGRID) + 1 if len(extra) else 0
    centres = lc.centres
    if centres is None:
        # The paper's centre is the vertex average, except where it would flatten quads: in a
        # polygon whose chord midpoint moved far onto the curve (``Polygons.face_bent``), and
        # in one whose quads at a border side's middle are templated (transitions.py). There it
        # is placed for their angles, as the tilt variant places all.
        only = polys.face_bent.copy()
        if zones is not None and len(lc.zone.transition_sides):
            at_border = np.isin(polys.mid, lc.zone.transition_sides)
            only |= np.bincount(polys.face[at_border], minlength=polys.n_faces) > 0
        centres = polygon_centres(polys, True, only, bound) if only.any() else None
    sub_quads, sub_face, centre_keys, centre_xy = subdivide(
        polys, key_base, optimise=tilt, centre=centres
    )
    on_finest = key_scaler(finest - lc.depth, offset)
    d_x, d_y = unpack(polys.d_cells)
    scale = 1 << (finest - lc.depth)
    part = DepthQuads(
        node_keys=on_finest(polys.node_keys),
        node_xy=polys.node_xy,
        quads=on_finest(sub_quads),
        centre_keys=on_finest(centre_keys),
        centre_xy=centre_xy,
        regions=polys.face_region[sub_face],
        cut=polys.face_cut[sub_face],
        templated=np.zeros(len(sub_quads), bool),
        d_leaves=pack(d_x * scale, d_y * scale),
    )
    return part, key_base + polys.n_faces


def _assemble(grid: Grid, nodes: DepthQuads, t_quads) -> Attempt:
    """Number the nodes, place them, and check every quad is strictly convex and CCW:
    ``(vertices (V, 2), quads (F, 4))``, subdivided quads first, then the template quads.
    A quad folded by a chord midpoint on a strongly curved piece of curve is a conflict there
    (the cells refine; the midpoint never leaves its curve)."""
    all_q = np.concatenate([nodes.quads, t_quads])
    keys, inv = np.unique(all_q.ravel(), return_inverse=True)
    quads = inv.reshape(-1, 4).astype(np.int64)
    xy = np.empty((len(keys), 2))
    lattice = keys < NONGRID
    X2, Y2 = unpack(keys[lattice])
    xy[lattice] = grid.origin + np.column_stack([X2, Y2]) * (grid.size / 2.0)
    known = KeyTable(
        np.concatenate([nodes.node_keys, nodes.centre_keys]),
        np.concatenate([nodes.node_xy, nodes.centre_xy]),
    )
    if len(known):
        pos, hit = known.find(keys)
        xy[hit] = known.values[pos[hit]]
        assert not (~hit & ~lattice).any(), "a node has no position"
    bad = _non_convex(xy[quads])
    if bad.any():
        return Attempt.failed(Conflict(Reason.NOT_CONVEX, xy[quads][bad].mean(axis=1)))
    return Attempt.made((xy, quads))


def _non_convex(c: np.ndarray) -> np.ndarray:
    """``(F,) bool``: quads ``(F, 4, 2)`` with a corner that is not strictly convex and CCW."""
    e = np.roll(c, -1, axis=1) - c
    f = np.roll(e, -1, axis=1)
    turn = e[..., 0] * f[..., 1] - e[..., 1] * f[..., 0]
    scale = np.linalg.norm(e, axis=2) * np.linalg.norm(f, axis=2)
    return np.any(turn <= tol.MIN_SIN_ANGLE * scale, axis=1)
