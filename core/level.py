"""Cutting one depth: repel the corners near the curves, cut, tilt (paper 2.2, 2.3).

Depth d is the requested cell size halved d times (local refinement, ``zones.py`` and
``bands.py``); each depth is cut on its own lattice, which nests in the finest one. A *scope*
says which part of the curves depth d meshes (``LevelPart``): whole bands of curves, or the
cells of a zone. Cutting a depth is:

1. the cells near its curves, with the block of cells around every kept vertex and isolated
   point (their Fig. 6 split reaches two cells out);
2. the corners of those cells repelled from the curves and the guides through kept vertices
   (``repel.py``); isolated points snapped onto a corner where its four cells stay in bound,
   corners on a zone's border pinned where the coarser depth put them;
3. the paper variant tilts, before cutting, the sides whose cut corner would fall below the
   analysis' bound (``tilt.paper_bound_preview``); the cut (``cut.py``), retried with chords
   added to the repelling where they pass too close to a corner;
4. with ``quality="tilt"``, the rounds of tilting and deepening (``tilt.tilt_rounds``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, NamedTuple, Protocol

import numpy as np
import shapely

from . import tolerances as tol
from .conflicts import Attempt, Conflict, Reason
from .crossings import side_crossings
from .curves import Curves, Guides, point_guides
from .cut import Polygons, cut, straddles_border
from .domain import ValidDomain
from .geometry import clipped_to_boxes, corner_deviations, segment_box_distance
from .keys import (
    cell_corner_keys,
    cell_keys,
    corner_cells,
    dilate,
    key_cells,
    pack,
    unique_cells,
    unpack,
)
from .memo import Memo
from .options import Settings, StageTimer
from .quadtree import Grid
from .repel import Repelled, changed_corners, clear_kept, curve_clearance
from .repel import repel as repel_corners
from .subdivide import folded_polygons
from .tilt import paper_bound_preview, tilt_rounds

if TYPE_CHECKING:
    from .zonemap import CutZone

#: How many times a cut whose chords pass too close to cell corners is retried at the same size,
#: with those chords added to the repelling geometry, before the size is halved.
CHORD_RETRIES = 2


@dataclass(frozen=True)
class MeshJob:
    """What cutting any depth needs: the domain, its curves, the options, the timer."""

    dom: ValidDomain
    base: Grid  # the lattice of the requested size (depth 0)
    curves: Curves
    tree: shapely.STRtree  # over the curves' segments
    region_of: Callable[[np.ndarray], np.ndarray]  # (k, 2) points -> (k,) region, -1 outside
    settings: Settings
    timer: StageTimer
    memo: Memo

    def kept(self, s: float) -> np.ndarray:
        """``(V,) bool``: the vertices kept at cell size ``s`` (``Curves.kept``, remembered:
        every round and every widening asks again)."""
        angle = self.settings.sharp_angle
        return self.memo.get(("kept", s), lambda: self.curves.kept(angle, s))

    def demotable(self, s: float, below: float) -> np.ndarray:
        """``(V,) bool``: the vertices kept at cell size ``s`` that a zone border may demote:
        neither junctions nor input points, turning by less than ``below`` degrees at the
        cell's scale (``Curves.scale_turns``)."""
        kept = self.kept(s) & ~self.curves.fixed
        if math.isinf(below):
            return kept
        turn = self.memo.get(("scale turn", s), lambda: self.curves.scale_turns(s))
        return kept & (turn < below)

    def cells_near_boxes(self, grid: Grid, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """``(k, 2)`` cells of ``grid`` within δ of the curves, of those inside the boxes
        ``lo``–``hi (b, 2)``: the part of a zone or window. Each segment is sampled only where
        it passes a box (grown by a cell), not along its whole length: at a deep depth a long
        segment beside a small zone is millions of cells long."""
        s = grid.size
        boxes = shapely.box(lo[:, 0], lo[:, 1], hi[:, 0], hi[:, 1])
        box, seg = self.tree.query(boxes, predicate="dwithin", distance=s)
        c = self.curves
        starts, ends = clipped_to_boxes(c.starts[seg], c.ends[seg], lo[box] - s, hi[box] + s)
        if len(starts) == 0:
            return np.zeros((0, 2), np.int64)
        return near_cells(grid, starts, ends, self.settings.delta * s * (1.0 + 1e-6))

    def near_cells(self, grid: Grid, on_seg: np.ndarray) -> np.ndarray:
        """``(k, 2)`` cells of ``grid`` within δ of the segments ``on_seg (m,) bool``
        (remembered when they are all of them)."""
        d_abs = self.settings.delta * grid.size

        def compute():
            c = self.curves
            return near_cells(grid, c.starts[on_seg], c.ends[on_seg], d_abs * (1.0 + 1e-6))

        if not on_seg.all():
            return compute()
        return self.memo.get(("near", grid.size, d_abs), compute)


@dataclass(frozen=True)
class LevelPart:
    """What one depth cuts: ``cells (k, 2)`` near its curves, its ``kept (V,) bool`` vertices
    and isolated ``points (p, 2)``, the ``chains (n_chains,) bool`` whose closed loops it
    meshes, the free ends ``tips (t, 2)`` of hanging curves, the chains the paper variant's
    preview may see (None: any), and the zone (``zonemap.CutZone``, None for bands)."""

    cells: np.ndarray
    kept: np.ndarray
    points: np.ndarray
    chains: np.ndarray
    tips: np.ndarray
    preview_chains: np.ndarray | None
    zone: CutZone | None


class Scope(Protocol):
    """Which part of the curves a depth meshes (``bands.BandScope``, ``zonemap.ZoneScope``)."""

    def part(self, job: MeshJob, grid: Grid, d: int) -> LevelPart: ...

    def border_pins(self, d: int) -> tuple[np.ndarray, np.ndarray]: ...


@dataclass(frozen=True)
class LevelCut:
    """The cut (and tilt) at one depth: cell size ``grid.size``, its polygons, the corners as
    moved, the polygons' searched centres (None where not searched) and its zone."""

    depth: int
    grid: Grid
    polys: Polygons
    moved: Repelled
    centres: np.ndarray | None
    zone: CutZone | None


@dataclass(frozen=True)
class _Corners:
    """The corners depth d may move (``keys``), those pinned to a place (``pin_keys``,
    ``pin_xy``), the isolated points that split their cell (``free_points``), the guides
    through kept vertices and free points, and the kept positions repelling respects."""

    keys: np.ndarray
    pin_keys: np.ndarray
    pin_xy: np.ndarray
    free_points: np.ndarray
    guides: Guides
    kept_xy: np.ndarray


class LevelCutter:
    """Cuts one depth's part with given corner positions (the cut and its step 1)."""

    def __init__(self, job: MeshJob, grid: Grid, part: LevelPart, free_points: np.ndarray):
        self.job, self.grid, self.part, self.free_points = job, grid, part, free_points

    def cells_for(self, corners: Repelled) -> np.ndarray:
        """The cells to cut with ``corners`` moved: they and the cells around them, of this
        depth."""
        with_corners = unique_cells(np.concatenate([self.part.cells, corner_cells(corners.keys)]))
        zone = self.part.zone
        return with_corners if zone is None else with_corners[zone.allowed(with_corners)]

    def cut(self, corners: Repelled, kept: np.ndarray, pre=None) -> Polygons:
        """The cut with ``corners`` moved; ``pre`` is its step 1 when already done."""
        job, part = self.job, self.part
        return cut(
            self.grid,
            self.cells_for(corners) if pre is None else pre.cells,
            corners.keys,
            corners.xy,
            job.curves,
            kept,
            job.tree,
            job.region_of,
            self.free_points,
            part.chains,
            pre,
            part.zone,
            180.0 - tol.variant_bound(job.settings.quality, job.settings.delta),
            job.memo,
        )

    def recut(self, corners: Repelled, kept: np.ndarray, after: Polygons) -> Polygons:
        """The cut with ``corners``, which move some of the corners the cut ``after`` was
        made with (and keep its other moved ones moved): its step 1 updated from ``after``'s,
        intersecting again only the sides at a corner that moved (the same crossings as a
        whole step 1, ``crossings.side_crossings``)."""
        pre = after.step1
        if pre is None:
            return self.cut(corners, kept)
        before = Repelled(pre.moved_keys, pre.moved_xy, np.zeros((0, 2)))
        changed = changed_corners(before, corners, self.grid)
        return self.cut(corners, kept, self.preview(corners, (pre, changed)))

    def preview(self, corners: Repelled, since=None):
        """Step 1 of ``cut(corners)``: its crossings, to measure before cutting (``since``: an
        earlier step 1 and the corners changed after it, to update)."""
        job = self.job
        cells = self.cells_for(corners)
        return side_crossings(
            self.grid, cells, corners.keys, corners.xy, job.curves, job.tree, since
        )


def cut_level(job: MeshJob, d: int, scope: Scope) -> Attempt[LevelCut]:
    """Repel, cut (and tilt) depth ``d``'s part of the curves (module docstring)."""
    grid = job.base.halved(d)
    part = scope.part(job, grid, d)
    blocks = _split_blocks(job, grid, part)
    if not blocks.ok:
        return blocks.at_depth(d)
    part, block_keys = blocks.value
    corners = _corners(job, grid, part, scope, d)
    if not corners.ok:
        return corners.at_depth(d)
    corners = corners.value
    cutter = LevelCutter(job, grid, part, corners.free_points)
    done = _repel_and_cut(job, grid, part, corners, cutter, block_keys)
    if not done.ok:
        return done.at_depth(d)
    polys, moved, kept = done.value
    centres = None
    if job.settings.quality == "tilt":
        # A polygon no centre subdivides without a fold: tilting does not unfold it (0 of
        # the 9 such cuts on the glyph corpus and 60 random domains) and the assembly would
        # refuse its quads, so the cells refine now, without the tilt rounds.
        folded = folded_polygons(polys, job.memo)
        if len(folded):
            return Attempt.failed(Conflict(Reason.NOT_CONVEX, folded)).at_depth(d)
        pins = (corners.pin_keys, corners.pin_xy)
        polys, moved, centres = tilt_rounds(
            polys,
            moved,
            grid,
            job.tree,
            lambda c, after: cutter.recut(c, kept, after),
            pins,
            job.memo,
        )
        job.timer.lap("tilt", 0.45)
    return Attempt.made(LevelCut(d, grid, polys, moved, centres, part.zone))


class DepthCuts(NamedTuple):
    """The depths cut in order, coarsest first, and the first failure (None: all are cut)."""

    levels: list[LevelCut]
    failure: Attempt | None


def cut_depths(job: MeshJob, cuts: dict, depths, plan) -> DepthCuts:
    """Cut each of ``depths`` in order, coarsest first, reusing ``cuts[d]`` (``(signature,
    attempt)``) while its signature is unchanged; ``plan(d, levels so far) -> (signature,
    scope)``. Stops at the first depth that fails."""
    levels: list[LevelCut] = []
    for d in depths:
        signature, scope = plan(d, levels)
        if d not in cuts or cuts[d][0] != signature:
            cuts[d] = (signature, cut_level(job, d, scope))
        got = cuts[d][1]
        if not got.ok:
            return DepthCuts(levels, got)
        levels.append(got.value)
    return DepthCuts(levels, None)


def _split_blocks(job: MeshJob, grid: Grid, part: LevelPart):
    """Kept vertices and isolated points split their cell and the cells beside it (Fig. 6):
    the cells two around them are cut (repelling may move their corners), and with a zone the
    cells within ``cut.SPLIT_REACH`` must be this depth's (``cut.cut`` checks again where the star
    moved).
    Returns the part with those cells (and the zone's subdivided cells) added, and the
    blocks' sorted cell keys."""
    curves = job.curves
    split_at = np.concatenate([curves.xy[part.kept], part.points])
    blocks = np.zeros(0, np.int64)
    cells = part.cells
    if len(split_at):
        block = grid.cell_of(split_at)
        if part.zone is not None:
            at_border = straddles_border(part.zone.allowed, block)
            if at_border.any():
                return Attempt.failed(Conflict(Reason.CORNER_AT_BORDER, split_at[at_border]))
        blocks = dilate(block, 2, grid.n)  # repelling may move the corners of all of these
        cells = unique_cells(np.concatenate([cells, key_cells(blocks)]))
    if part.zone is not None and len(part.zone.subdivided):
        cells = unique_cells(np.concatenate([cells, key_cells(part.zone.subdivided)]))
    return Attempt.made((replace(part, cells=cells), blocks))


def _corners(job: MeshJob, grid: Grid, part: LevelPart, scope: Scope, d: int):
    """The corners of the part's cells, the pinned ones (snapped points, a zone's border) and
    the guides (``_Corners``); fails where a border corner lies too close to a curve."""
    s = grid.size
    pin_keys, pin_xy, free = snapped_points(grid, part.points)
    border_keys, border_xy = scope.border_pins(d)
    if len(border_keys):
        crowded = curve_clearance(job.tree, border_xy) < tol.MIN_CORNER_CLEARANCE * s
        if crowded.any():
            return Attempt.failed(Conflict(Reason.BORDER_CORNER, border_xy[crowded]))
        other = ~np.isin(pin_keys, border_keys)
        pin_keys = np.concatenate([pin_keys[other], border_keys])
        pin_xy = np.concatenate([pin_xy[other], border_xy])
    curves = job.curves
    guides = curves.guides(part.kept, s, job.settings.delta)
    if len(free):
        guides = guides.plus(point_guides(free, s))
    kept_xy = np.concatenate([curves.xy[part.kept], free])
    keys = cell_corner_keys(part.cells)
    return Attempt.made(_Corners(keys, pin_keys, pin_xy, free, guides, kept_xy))


def _repel_and_cut(job, grid, part, corners: _Corners, cutter: LevelCutter, blocks):
    """Repel the corners, clear the kept vertices, cut; where chords pass too close to a
    corner, repel from those chords too and cut again (``CHORD_RETRIES``). Returns
    ``(polygons, moved corners, kept vertices)``."""
    s, delta = grid.size, job.settings.delta
    guides = corners.guides
    bound = math.degrees(math.atan(2.0 * delta))  # the cut-corner bound (paper variant)
    for _attempt in range(1 + CHORD_RETRIES):
        moved = _repelled(job, grid, part, corners, guides)
        if not moved.ok:
            return moved
        moved, kept = moved.value
        job.timer.lap("repel", 0.2)
        if len(moved.conflicts):
            return Attempt.failed(Conflict(Reason.CLOSE_CURVES, moved.conflicts))
        if len(corners.pin_keys):
            crowded = curve_clearance(job.tree, corners.pin_xy) < tol.MIN_CORNER_CLEARANCE * s
            if crowded.any():
                return Attempt.failed(Conflict(Reason.CROWDED_CORNERS, corners.pin_xy[crowded]))
        pre = cutter.preview(moved)
        plain, plain_pre = moved, pre
        if job.settings.quality == "paper":
            moved, pre = paper_bound_preview(
                moved, pre, cutter, kept, (corners.pin_keys, corners.pin_xy), bound, blocks
            )
        polys = cutter.cut(moved, kept, pre)
        if polys.conflicts and moved is not plain:
            # The preview's moves fail the cut: the paper's corners, and their step 1.
            moved, pre = plain, plain_pre
            polys = cutter.cut(moved, kept, pre)
        job.timer.lap("cut", 0.4)
        if not polys.conflicts or len(polys.retry_segments) == 0:
            break
        # Chords across a bend came too close to corners: repel from those chords as well.
        retry = polys.retry_segments
        guides = guides.plus(Guides(retry[:, 0], retry[:, 1], np.full(len(retry), delta * s)))
    if polys.conflicts:
        return Attempt.failed(*polys.conflicts)
    return Attempt.made((polys, moved, kept))


def _repelled(job: MeshJob, grid: Grid, part: LevelPart, corners: _Corners, guides: Guides):
    """The corners repelled (paper 2.2), the kept vertices' cells cleared, the pinned corners
    placed: ``(moved, kept)``, where ``kept`` drops the vertices that could not be cleared."""
    s, curves, delta = grid.size, job.curves, job.settings.delta
    kx, ky = unpack(corners.keys)
    moved = repel_corners(
        corners.keys,
        grid.xy(kx, ky),
        curves.starts,
        curves.ends,
        job.tree,
        s,
        job.settings.repel,
        delta,
        guides=guides,
        kept=corners.kept_xy,
        tips=part.tips,
        on_curve=tol.ON_CURVE_OF_EXTENT * job.dom.extent,
    )
    kept = part.kept
    if len(corners.kept_xy):
        idx = np.flatnonzero(part.kept)
        fixed = curves.fixed[idx]
        # Of the corners in one cell the one turning most stays; junctions, vertices at input
        # points and isolated points before any other.
        priority = np.concatenate(
            [np.where(fixed, np.inf, curves.turn[idx]), np.full(len(corners.free_points), np.inf)]
        )
        moved, demoted = clear_kept(
            moved,
            grid,
            corners.kept_xy,
            job.tree,
            delta,
            priority,
            (corners.pin_keys, corners.pin_xy),
        )
        kept = part.kept.copy()
        # Junctions, vertices at input points and isolated points cannot be demoted: where
        # the sides of their cell cannot be pushed away, they conflict.
        stuck = demoted[: len(idx)] & fixed
        if stuck.any() or demoted[len(idx) :].any():
            where = corners.kept_xy[np.flatnonzero(demoted)]
            return Attempt.failed(Conflict(Reason.CROWDED_CORNERS, where))
        kept[idx[demoted[: len(idx)]]] = False
    return Attempt.made((moved.pinned(corners.pin_keys, corners.pin_xy), kept))


def snapped_points(grid: Grid, points: np.ndarray):
    """Isolated points that become lattice corners, and the others.

    A point moves its nearest lattice corner onto itself when the four cells around that corner
    keep every angle within [``POINT_SNAP_MIN``, 180° − ``POINT_SNAP_MIN``] (a move of up to
    about (s/4, s/4)); the point is then a corner of four deformed cells and needs no split.
    The other points split their cell as in Fig. 6 (``spokes.py``). Two points at one corner
    are both left to the split (which then refines). Returns the pinned corners' keys and
    positions and the other points.
    """
    if len(points) == 0:
        z = np.zeros((0, 2))
        return np.zeros(0, np.int64), z, z
    rel = (points - grid.origin) / grid.size
    corner = np.rint(rel).astype(np.int64)
    a, b = (rel - corner).T
    worst = np.full(len(points), 90.0)
    # The four cells around a corner moved by (a, b), in units of s: each has the moved corner
    # and three fixed ones; their smallest angle decides.
    for sx in (1, -1):
        for sy in (1, -1):
            quad = np.stack(
                [
                    np.column_stack([a, b]),
                    np.tile([sx, 0.0], (len(a), 1)),
                    np.tile([sx, sy], (len(a), 1)),
                    np.tile([0.0, sy], (len(a), 1)),
                ],
                axis=1,
            )
            worst = np.minimum(worst, corner_deviations(quad).min(axis=1))
    near = worst >= tol.POINT_SNAP_MIN
    keys = pack(corner[:, 0], corner[:, 1])
    uniq, count = np.unique(keys[near], return_counts=True)
    near[near] = count[np.searchsorted(uniq, keys[near])] == 1
    return keys[near], points[near], points[~near]


def near_cells(grid: Grid, starts, ends, radius: float) -> np.ndarray:
    """``(k, 2)`` level-0 cells within ``radius`` (< s/2) of the segments ``starts → ends``.

    Points sampled every s/2 or less along each segment, from its start, lie in cells that
    are near. Any other near cell has a sample within ``radius`` + s/2 < s of it (the
    segment's nearest point to it is at most s/2 past a sample), so it is beside that sample's
    cell: the candidates are those neighbours, each measured against the segment it came
    from."""
    s = grid.size
    length = np.linalg.norm(ends - starts, axis=1)
    n = np.maximum(1, np.ceil(length / (0.5 * s)).astype(np.int64))
    seg = np.repeat(np.arange(len(starts)), n)
    t = (np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n)) / np.repeat(n, n)
    samples = starts[seg] + t[:, None] * (ends - starts)[seg]
    home = grid.cell_of(samples)
    inside = (home >= 0).all(axis=1) & (home < grid.n).all(axis=1)
    near = [np.unique(cell_keys(home[inside]))]
    pair_seg, pair_key = [], []
    for ox, oy in ((-1, -1), (0, -1), (1, -1), (-1, 0), (1, 0), (-1, 1), (0, 1), (1, 1)):
        cell = home + (ox, oy)
        lo = grid.xy(cell[:, 0], cell[:, 1])
        gap = np.maximum(np.maximum(lo - samples, samples - (lo + s)), 0.0)
        ok = (np.hypot(gap[:, 0], gap[:, 1]) <= radius + 0.5 * s) & (cell >= 0).all(axis=1)
        ok &= (cell < grid.n).all(axis=1)
        pair_seg.append(seg[ok])
        pair_key.append(cell_keys(cell[ok]))
    seg, keys = np.concatenate(pair_seg), np.concatenate(pair_key)
    fresh = ~np.isin(keys, near[0])
    seg, keys = seg[fresh], keys[fresh]
    order = np.lexsort((seg, keys))
    seg, keys = seg[order], keys[order]
    first = np.ones(len(keys), bool)
    first[1:] = (keys[1:] != keys[:-1]) | (seg[1:] != seg[:-1])
    seg, keys = seg[first], keys[first]
    lo = grid.xy(*unpack(keys))
    hit = segment_box_distance(starts[seg], ends[seg], lo, lo + s) <= radius
    near.append(keys[hit])
    return key_cells(np.unique(np.concatenate(near)))
