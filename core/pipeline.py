"""The pipeline: the paper's step list, one stage per module (paper section 2).

1. validate the domain                                   (domain.py)
2. repel lattice corners near the curves, at δ = s/4     (repel.py, §2.2)
3. cut the cells near the curves into polygons           (cut.py, §2.3)
4. build the strongly balanced, graded quadtree around
   the cut/deformed cells D and their side neighbours    (quadtree.py, §2.1; notes B: C1, C2)
5. midpoint-subdivide every polygon of D                 (subdivide.py, §2.3)
6. mesh the other leaves with the 2-ref templates        (templates.py, §2.4)

D is found before the tree: repelling and cutting depend only on the curves and the lattice, so
the tree can be built once with every D cell and its side neighbours as required leaves
(constraints C1 and C2 of the notes hold by construction).

Refinement is local. Where the cut is not resolved at the cell size (curves closer than about
a cell, a curve tighter than a cell, two sharp vertices in one cell), the cells there get half
the cell size and are cut again, down to ``min_size``. Each depth (number of halvings) is cut
on its own lattice, which nests in the finest one, and the tree takes each depth's D cells at
their own level. Two ways to choose the cells (``docs/design.md`` section 6):

- *zones* (``refine.py``, ``_mesh_by_zones``): the cells around a narrow place (a neck, a thin
  strip, a small loop) and two rings more; the two cuts conform along a zone's border, and the
  quads there are held to the bounds the same quads keep elsewhere, or the zone grows;
- *bands* (``_mesh_by_bands``): the curves (chains and isolated points) closer than
  ``BAND_GAP`` cells to each other, refined whole; the graded template cells make the
  transitions between bands, and inside a band C1 holds as in the paper.

Zones are tried first (quality="paper", for narrow places); where they do not pay off or do
not resolve the input, bands refine instead, from the first failure on.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from contextlib import contextmanager
from dataclasses import dataclass
from functools import cached_property, partial
from typing import NamedTuple

import numpy as np
import shapely

from . import quadtree
from . import tolerances as tol
from .cut import (
    CLOSE_CURVES,
    CROWDED_FEATURE,
    LOOP_IN_CELL,
    OTHER_BAND,
    cut,
    preview_crossings,
    side_crossings,
)
from .domain import Domain, ValidDomain
from .errors import (
    Cancelled,
    InvalidOptionError,
    TooManyElementsError,
    UnresolvedFeatureError,
)
from .geometry import components, cross2, segment_tree
from .keys import NONGRID, cells_around, dilate, pack, unpack
from .mesh import CUT, DEFORMED, TEMPLATE, TRANSITION, QuadMesh, boundary_edges_of
from .quadtree import Grid
from .quality import corner_angles
from .refine import SAME_NODE, Zones, matched_nodes, transition_quads
from .repel import (
    clear_features,
    corner_positions,
    crossing_angles,
    curve_clearance,
    deepen_moves,
    tilt_moves,
)
from .repel import repel as repel_corners
from .subdivide import (
    polygon_centres,
    polygon_worst_angles,
    polygons_bad_at_a_vertex,
    subdivide,
)
from .templates import template_quads

log = logging.getLogger(__name__)

NOT_CONVEX = "a polygon around a sharp corner came out non-convex"
GRADED_INTO = "a finer part of the boundary grades into these cells"
BORDER_CORNER = "a corner where the cell size changes lies too close to a curve"
FEATURE_AT_BORDER = "a sharp corner or point lies where the cell size changes"
NOT_CONFORMING = "the cells of two sizes do not share their nodes here"
TRANSITION_ANGLE = "where the cell size changes, a quad's angles are worse than elsewhere"

#: Rounds of zone refinement (each recuts the depths that changed) before whole bands refine
#: instead: a place zones resolve takes 2-4 (one per halving, one or two to widen a border).
LOCAL_ROUNDS = 12

#: A zone whose border does not work out somewhere grows this many coarse cells outwards there.
WIDEN_RING = 2

#: How many times a cut whose chords pass too close to cell corners is retried at the same size,
#: with those chords added to the repelling geometry, before the size is halved.
CHORD_RETRIES = 2


def quad_mesh(
    domain: Domain | ValidDomain,
    size: float | None = None,
    *,
    repel: str = "grid",
    delta: float = tol.DELTA,
    grading: int = 1,
    sharp_angle: float = 30.0,
    fill: str = "evenodd",
    quality: str = "paper",
    min_size: float | None = None,
    max_elements: int = 5_000_000,
    progress: Callable[[str, float], None] | None = None,
) -> QuadMesh:
    """Mesh ``domain`` with all-quad elements of boundary size ``size``.

    Parameters
    ----------
    domain : Domain or ValidDomain
    size : float, optional
        Boundary cell size s (elements along the curves are about s/2). Default: extent / 40.
    repel : {"grid", "normal"}
        Grid-aligned (default) or geometry-normal repelling (paper 2.2).
    delta : float
        Repelling distance as a fraction of s; the paper uses 1/4.
    grading : int
        Rings of equal-size cells kept at each level away from the boundary (≥ 1).
    sharp_angle : float
        A curve vertex turning by more than this (degrees) is kept exactly as a mesh vertex.
    fill : {"evenodd", "union"}
        Which faces of the curves are meshed (ignored when ``domain`` is already validated):
        even-odd nesting (holes), or every bounded face as its own region.
    quality : {"paper", "tilt"}
        ``"paper"``: the paper's algorithm. ``"tilt"``: also tilt the sides that a curve crosses
        at less than 45° and place each polygon's centre where its quads' worst angle is best
        (ALGORITHM_NOTES.md E); better angles, about a third more time (docs/angle-bound.md).
    min_size : float, optional
        Smallest cell size refinement may reach (default s / 64). Refinement halves the cell
        size where the cut is not resolved: in a zone around a narrow place (quality="paper"),
        or for the band of curves (those within ``BAND_GAP`` cells of each other) there; it
        stops early at ``max_elements``. ``stats["refinement"]`` says which.
    max_elements : int
        Refuse, before any work, a request estimated to exceed this many quads.
    progress : callable(stage, fraction), optional
        Called after each stage; returning ``False`` cancels the work (``core.Cancelled``).
    """
    t_start = time.perf_counter()
    dom = domain if isinstance(domain, ValidDomain) else domain.validated(fill)
    t_validate = time.perf_counter() - t_start
    size = dom.extent / 40.0 if size is None else size
    _check_options(dom, size, repel, delta, grading, sharp_angle, min_size, max_elements)
    if quality not in ("paper", "tilt"):
        raise InvalidOptionError(f'quality must be "paper" or "tilt", got {quality!r}')
    min_size = size / 64.0 if min_size is None else min_size
    estimate = _estimate_elements(dom, size)
    if estimate > max_elements:
        raise TooManyElementsError(
            f"size {size:.6g} would give about {estimate:,.0f} quads, more than max_elements="
            f"{max_elements:,}; use a size of at least "
            f"{size * math.sqrt(estimate / max_elements):.6g} or raise max_elements"
        )

    curves = _Curves.of(dom)
    tree = segment_tree(curves.starts, curves.ends)
    region_of = _region_locator(dom)

    base = quadtree.grid_for(dom.bounds, float(size))
    settings = _Settings(repel, delta, grading, sharp_angle, quality)
    timer = _Timer(progress)
    job = _Job(dom, base, curves, tree, region_of, settings, timer, min_size, max_elements)
    first = job.cut(0, job.everything())
    if isinstance(first, _LevelCut):
        result = _finish(base, [first], region_of, settings, timer)
        failed = None if isinstance(result, QuadMesh) else result
    else:
        result, failed = None, (first, 0)
    refinement = {"refinements": 0, "size_finest": base.size, "refined_length": 0.0}
    if failed is not None:
        try:
            result, refinement = _mesh_by_zones(job, first, failed)
        except _UseBands as why:
            log.info("refining whole bands: %s", why)
            result, refinement = _mesh_by_bands(job, first, failed)
    stats = dict(result.stats)
    stats["t_validate"] = t_validate
    stats["t_total"] = time.perf_counter() - t_start
    stats["size_requested"] = float(size)
    stats.update(refinement)
    return QuadMesh(
        result.vertices,
        result.quads,
        result.regions,
        result.boundary_edges,
        result.size,
        stats,
        result.origin,
    )


class _UseBands(Exception):
    """Refinement zones do not pay off for this input (or do not resolve it): refine whole
    bands instead (``_mesh_by_bands``)."""


@dataclass(frozen=True)
class _Job:
    """What every refinement round needs: the domain, its curves and the options."""

    dom: ValidDomain
    base: Grid
    curves: object  # _Curves
    tree: shapely.STRtree
    region_of: Callable
    settings: object  # _Settings
    timer: object  # _Timer
    min_size: float
    max_elements: int

    @cached_property
    def memo(self) -> dict:
        """Results that refinement rounds would otherwise recompute, by key."""
        return {}

    @cached_property
    def bands(self) -> _Bands:
        """The curves grouped for band refinement (built on the first refinement only)."""
        return _Bands.of(self.dom)

    def everything(self) -> _ZoneScope:
        """The scope of the unrefined cut: every curve at depth 0."""
        return _ZoneScope(Zones(), None)

    def cut(self, d: int, scope):
        return _cut_level(
            self.dom,
            self.base,
            d,
            scope,
            self.curves,
            self.tree,
            self.region_of,
            self.settings,
            self.timer,
            self.memo,
        )


#: The conflicts that refinement zones handle: two curve pieces close together (a narrow neck,
#: a thin strip, a hole near its outline) and loops smaller than a cell, places that are small
#: by nature. A curve that bends too tightly for the size usually does so along much of its
#: length (the lake's shore), where whole bands are cheaper (docs/design.md section 6).
ZONE_REASONS = (CLOSE_CURVES, LOOP_IN_CELL)


@contextmanager
def without_zones():
    """While inside, every conflict refines whole bands (``ZONE_REASONS`` empty): what zones are
    measured against (``tools/refinement_report.py``, the README's refinement picture)."""
    global ZONE_REASONS
    reasons, ZONE_REASONS = ZONE_REASONS, ()
    try:
        yield
    finally:
        ZONE_REASONS = reasons


def _mesh_by_zones(job: _Job, first, failed):
    """Refine zones around the places that ``failed`` names until every depth is cut and the
    transitions keep their angles: ``(QuadMesh, refinement stats)``. Raises ``_UseBands`` where
    zones do not pay off: another kind of conflict, a zone over ``ZONE_SHARE`` of its band,
    more than ``LOCAL_ROUNDS`` rounds, or a place refining does not change."""
    if job.settings.quality == "tilt":
        # Its quads keep [45°, 135°]; the templated cut quads at a zone's border do not (the
        # thin strip of test_refinement: 12 rounds of widening, then bands anyway).
        raise _UseBands('quality="tilt" keeps [45°, 135°], which zone borders do not')
    if not all(reason in ZONE_REASONS for reason, _ in failed[0]):
        raise _UseBands(f"{failed[0][0][0]} (not a place zones refine)")
    zones = Zones()
    cuts = {0: ((zones.signature(0), id(None)), first)}
    levels = [first] if isinstance(first, _LevelCut) else []
    for _round in range(LOCAL_ROUNDS):
        zones = _refined_zones(job, zones, *failed)
        zones = _widened_before_cutting(job, zones, levels)

        def plan(d, levels, zones=zones):
            coarser = levels[-1] if levels else None
            return (zones.signature(d), id(coarser)), _ZoneScope(zones, coarser)

        levels, failed = _cut_depths(job, cuts, range(zones.depths), plan)
        if failed is None:
            result = _finish(job.base, levels, job.region_of, job.settings, job.timer, zones)
            if isinstance(result, QuadMesh):
                finest = zones.depths - 1
                return result, {
                    "refinement": "zones",
                    "refinements": finest,
                    "size_finest": job.base.size / 2.0**finest,
                    "refined_length": _refined_length(job.base, zones, job.curves),
                }
            failed = result
    raise _UseBands(f"not resolved after {LOCAL_ROUNDS} rounds of zones")


def _cut_depths(job: _Job, cuts: dict, depths, plan):
    """Cut each of ``depths`` in order, coarsest first, reusing ``cuts[d]`` (``(signature,
    cut)``) while its signature is unchanged; ``plan(d, levels so far) -> (signature, scope)``.
    Returns the levels cut and None, or those before the first failure and ``(conflicts, d)``."""
    levels: list[_LevelCut] = []
    for d in depths:
        signature, scope = plan(d, levels)
        if d not in cuts or cuts[d][0] != signature:
            cuts[d] = (signature, job.cut(d, scope))
        got = cuts[d][1]
        if not isinstance(got, _LevelCut):
            return levels, (got, d)
        levels.append(got)
    return levels, None


def _mesh_by_bands(job: _Job, first, failed):
    """Refine whole bands (items closer than ``BAND_GAP`` cells) where ``failed`` says, until
    every depth is cut: ``(QuadMesh, refinement stats)``."""
    bands = job.bands
    depth = np.zeros(bands.n, np.int64)  # halvings of the cell size, per chain and point
    cuts: dict[int, tuple[bytes, object]] = {0: (np.ones(bands.n, bool).tobytes(), first)}
    while True:
        depth = _refined_bands(job, depth, *failed)

        def plan(d, _levels, depth=depth):
            here = depth == d
            return here.tobytes(), _BandScope(here, bands)

        levels, failed = _cut_depths(job, cuts, np.unique(depth).tolist(), plan)
        if failed is None:
            result = _finish(job.base, levels, job.region_of, job.settings, job.timer)
            if isinstance(result, QuadMesh):
                return result, {
                    "refinement": "bands",
                    "refinements": int(depth.max()),
                    "size_finest": job.base.size / 2.0 ** int(depth.max()),
                    "refined_length": float(bands.length[depth > 0].sum()),
                }
            failed = result


@dataclass(frozen=True)
class _Settings:
    repel: str
    delta: float
    grading: int
    sharp_angle: float
    quality: str


@dataclass(frozen=True)
class _Bands:
    """The domain's curves as items refined independently: its chains, then its isolated points.

    Items closer than ``BAND_GAP`` cells of their size form one band (``band_of``); a band whose
    cut fails is refined as a whole, the others keep their size (local refinement).
    """

    geoms: np.ndarray  # (n,) shapely geometries
    n_chains: int
    length: np.ndarray  # (n,) curve length of each item (0 for a point)
    tree: shapely.STRtree  # over ``geoms``

    @classmethod
    def of(cls, dom: ValidDomain) -> _Bands:
        arr = dom.arrangement
        lines = [
            shapely.linestrings(np.vstack([c, c[:1]]) if closed else c)
            for c, closed in zip(arr.chains, arr.closed)
        ]
        points = list(shapely.points(np.reshape(dom.points, (-1, 2))))
        geoms = np.array(lines + points, dtype=object)
        length = np.asarray(shapely.length(geoms), np.float64)
        return cls(geoms, len(lines), length, shapely.STRtree(geoms))

    @property
    def n(self) -> int:
        return len(self.geoms)

    def nearest(self, at: np.ndarray) -> np.ndarray:
        """``(k,)``: the item nearest to each point of ``at (k, 2)``."""
        pair = self.tree.query_nearest(shapely.points(at), all_matches=False)
        out = np.empty(len(at), np.int64)
        out[pair[0]] = pair[1]
        return out

    def band_of(self, active: np.ndarray, at: np.ndarray, gap: float) -> np.ndarray:
        """``(n,) bool``: the items of the bands (among ``active`` items, grouped at ``gap``)
        that hold the item nearest to each point of ``at (k, 2)``."""
        idx = np.flatnonzero(active)
        sub = self.geoms[idx]
        t = shapely.STRtree(sub)
        a, b = t.query(sub, predicate="dwithin", distance=gap)
        label = components(a.astype(np.int64), b.astype(np.int64), len(idx))
        nearest = t.query_nearest(shapely.points(at))[1]
        out = np.zeros(self.n, bool)
        out[idx[np.isin(label, label[nearest])]] = True
        return out


class _BandScope(NamedTuple):
    """What one depth cuts with band refinement: the items ``here`` of ``bands``."""

    here: np.ndarray
    bands: _Bands


class _ZoneScope(NamedTuple):
    """What one depth cuts with zones: the cells ``zones`` meshes at it; ``coarser`` is the
    cut of the depth above (None at depth 0)."""

    zones: Zones
    coarser: object


@dataclass(frozen=True)
class _LevelCut:
    """The cut (and tilt) at one depth: cell size ``grid.size``."""

    depth: int
    grid: Grid
    polys: object  # cut.Polygons
    moved: object  # repel.Repelled
    centres: np.ndarray | None
    zone: object  # refine.CutZone


def _level_grid(base: Grid, depth: int) -> Grid:
    """``base`` with its cells halved ``depth`` times: same origin, so the lattices nest."""
    return Grid(origin=base.origin, size=base.size / 2.0**depth, levels=base.levels + depth)


def _segment_depths(base, zones, curves):
    """``(m,)``: the depth that meshes the middle of each curve segment."""
    finest = zones.depths - 1
    mid = (curves.starts + curves.ends) / 2
    return zones.depth_at(_level_grid(base, finest).cell_of(mid), finest)


def _refined_length(base, zones, curves) -> float:
    """Length of the curves meshed finer than the requested size."""
    if zones.depths == 1:
        return 0.0
    length = np.linalg.norm(curves.ends - curves.starts, axis=1)
    return float(length[_segment_depths(base, zones, curves) > 0].sum())


def _refined_zones(job: _Job, zones, conflicts, at_depth):
    """``zones`` with the places of ``conflicts`` (a list of ``(reason, xy)``, found at depth
    ``at_depth``, or None when found after the depths were joined) refined: the cells around
    them, and ``ZONE_RING`` more, one halving deeper.

    A conflict within ``ZONE_RING`` cells of a coarser depth is a transition that did not work
    out there: the zone grows outwards instead of going deeper. Raises ``_UseBands`` where a
    zone would cover more than ``ZONE_SHARE`` of its band's cells (its borders would cost more
    than it saves), where refining changes nothing, or past ``min_size`` or
    ``max_elements`` (band refinement then reports it)."""
    base, curves = job.base, job.curves
    reason, where = conflicts[0][0], np.reshape(conflicts[0][1], (-1, 2))[0]
    at = np.concatenate([np.reshape(xy, (-1, 2)) for _, xy in conflicts])
    if at_depth is None:
        finest = zones.depths - 1
        depth_of = zones.depth_at(_level_grid(base, finest).cell_of(at), finest)
        at_depth = int(depth_of.max())
        at = at[depth_of == at_depth]
    cells = _level_grid(base, at_depth).cell_of(at)
    border = zones.near_border(at_depth, cells)
    deeper = _grown_at(zones, at_depth, cells)
    fix = at_depth - 1 if border.any() else at_depth
    fix_grid = _level_grid(base, fix)
    band = _band_cells(job, fix_grid, at)
    refined = np.isin(pack(band[:, 0], band[:, 1]), deeper.refined_at(fix))
    if len(band) and refined.mean() > tol.ZONE_SHARE:
        raise _UseBands(f"a zone would cover most of its band at size {fix_grid.size:.6g}")
    if deeper.same_as(zones):
        raise _UseBands(f"refining does not change the cells near {where} ({reason})")
    finest = deeper.depths - 1
    length = np.linalg.norm(curves.ends - curves.starts, axis=1)
    seg_depth = _segment_depths(base, deeper, curves)
    finer = _estimate_elements(job.dom, base.size, float((length * 2.0**seg_depth).sum()))
    if finer > job.max_elements or base.size / 2.0**finest < job.min_size * (1.0 - 1e-12):
        raise _UseBands("past min_size or max_elements")
    log.info(
        "not resolved at size %.6g near %s (%s); %s",
        base.size / 2.0**at_depth,
        where,
        reason,
        "refining there" if (~border).any() else "widening the finer zone there",
    )
    return deeper


def _refined_bands(job: _Job, depth, conflicts, at_depth):
    """``depth`` with the bands that hold ``conflicts`` (a list of ``(reason, xy)``, found at
    ``at_depth``) one halving deeper; raises when that passes ``min_size`` or
    ``max_elements``."""
    dom, base, bands = job.dom, job.base, job.bands
    min_size, max_elements = job.min_size, job.max_elements
    reason, where = conflicts[0][0], np.reshape(conflicts[0][1], (-1, 2))[0]
    at = np.concatenate([np.reshape(xy, (-1, 2)) for _, xy in conflicts])
    if reason == OTHER_BAND:  # a coarser band's curve reaches finer cells: that band refines
        foreign = bands.nearest(at)
        if depth[foreign].min() < at_depth:
            at_depth = int(depth[foreign].min())
            at = at[depth[foreign] == at_depth]
    if at_depth is None:  # found after the depths were joined: the nearest curve's depth
        nearest = bands.nearest(at)
        at_depth = int(depth[nearest[0]])
        at = at[depth[nearest] == at_depth]
    s = base.size / 2.0**at_depth
    band = bands.band_of(depth == at_depth, at, tol.BAND_GAP * s)
    deeper = np.where(band, at_depth + 1, depth)
    finer = _estimate_elements(dom, base.size, float((bands.length * 2.0**deeper).sum()))
    if finer > max_elements:
        raise TooManyElementsError(
            f"the curves near ({where[0]:.6g}, {where[1]:.6g}) are not resolved at cell size "
            f"{s:.6g} ({reason}); refining further would give about {finer:,.0f} quads, more "
            f"than max_elements={max_elements:,}. Raise max_elements, or simplify the curve "
            "there"
        )
    if s / 2.0 < min_size * (1.0 - 1e-12):
        raise UnresolvedFeatureError(
            f"the curves near ({where[0]:.6g}, {where[1]:.6g}) are not resolved even at cell "
            f"size {s:.6g} (min_size {min_size:.6g}): {reason}. Lower size or min_size, or "
            "simplify the curve there"
        )
    log.info(
        "not resolved at size %.6g near %s (%s); refining %d of %d curves",
        s,
        where,
        reason,
        int(band.sum()),
        bands.n,
    )
    return deeper


def _band_cells(job: _Job, grid: Grid, at: np.ndarray) -> np.ndarray:
    """``(k, 2)``: the cells of ``grid`` near the curves and points of the bands (items closer
    than ``BAND_GAP`` cells) that hold the points ``at`` (remembered per band and size)."""
    bands = job.bands
    items = bands.band_of(np.ones(bands.n, bool), at, tol.BAND_GAP * grid.size)
    key = ("band", grid.size, items.tobytes())
    if key not in job.memo:
        seg = items[: bands.n_chains][job.curves.chain]
        points = np.reshape(job.dom.points, (-1, 2))[items[bands.n_chains :]]
        starts = np.concatenate([job.curves.starts[seg], points])
        ends = np.concatenate([job.curves.ends[seg], points])
        job.memo[key] = _near_cells(grid, starts, ends, job.tree, 0.45 * grid.size)
    return job.memo[key]


def _straddles_border(allowed, block: np.ndarray) -> np.ndarray:
    """``(k,) bool``: the kept vertices or points in the cells ``block (k, 2)`` whose block of
    5 × 5 cells (the cells a Fig. 6 split reaches: its moved cell may be a lattice cell's
    neighbour) has a cell that ``allowed(cells)`` refuses: the block would straddle a border."""
    inside = allowed(cells_around(block, 2)).reshape(len(block), 25)
    return ~inside.all(axis=1)


def _grown_at(zones: Zones, d: int, cells: np.ndarray) -> Zones:
    """``zones`` refined at the depth-``d`` ``cells``: one halving deeper there, or, within
    ``ZONE_RING`` of a coarser depth (a border that does not work out), ``WIDEN_RING`` coarse
    cells outwards."""
    border = zones.near_border(d, cells)
    grown = zones.refine(d, cells[~border]) if (~border).any() else zones
    if border.any():
        grown = grown.refine(d - 1, cells[border] >> 1, WIDEN_RING)
    return grown


def _widened_before_cutting(job: _Job, zones, levels, rounds: int = 8):
    """``zones`` grown where the next cut would fail at a border for reasons known before
    cutting; each such place would otherwise cost a round that recuts every depth.

    - A border corner stays where the coarser cut put it (refine.py, rule 1), so a border that a
      curve crosses near a coarse side's middle cannot be cut (``BORDER_CORNER``): predicted
      from the coarser depths' corners as this round cut them (three rounds on the lake's
      shoreline, when zones were tried for its bends).
    - A sharp corner or point splits the block of cells around it (Fig. 6), which must lie at
      one depth (``FEATURE_AT_BORDER``): one round per halving on a dumbbell's neck, whose ends
      are sharp corners."""
    base, tree = job.base, job.tree
    points = np.reshape(job.dom.points, (-1, 2))
    for _ in range(rounds):
        grown = zones
        for e in range(1, min(zones.depths, len(levels) + 1)):
            _, xy = _border_pins(_ZoneScope(grown, levels[e - 1]), e)
            if len(xy) == 0:
                continue
            fine = _level_grid(base, e)
            crowded = curve_clearance(tree, xy) < tol.MIN_CORNER_CLEARANCE * fine.size
            if crowded.any():
                grown = grown.refine(e - 1, fine.cell_of(xy[crowded]) >> 1)
        for e in range(grown.depths):
            grid = _level_grid(base, e)
            kept = job.curves.xy[job.curves.features(job.settings.sharp_angle, grid.size)]
            block = grid.cell_of(np.concatenate([kept, points]))
            block = block[grown.active(e, block)]
            split = _straddles_border(partial(grown.active, e), block)
            if split.any():
                grown = _grown_at(grown, e, block[split])
        if grown.same_as(zones):
            break
        zones = grown
    return zones


def _check_options(dom, size, repel, delta, grading, sharp_angle, min_size, max_elements):
    if not (isinstance(size, (int, float)) and math.isfinite(size) and size > 0):
        raise InvalidOptionError(f"size must be a positive number, got {size!r}")
    if dom.extent / size > tol.MAX_EXTENT_OVER_SIZE:
        raise InvalidOptionError(
            f"size {size:.6g} is absurdly small for a domain of extent {dom.extent:.6g} "
            f"(ratio {dom.extent / size:.3g} > {tol.MAX_EXTENT_OVER_SIZE:.3g}); use a larger size"
        )
    if repel not in ("grid", "normal"):
        raise InvalidOptionError(f'repel must be "grid" or "normal", got {repel!r}')
    if not 0.05 <= delta <= 0.4:
        raise InvalidOptionError(f"delta must be in [0.05, 0.4] (× size), got {delta!r}")
    if not (isinstance(grading, (int, np.integer)) and grading >= 1):
        raise InvalidOptionError(f"grading must be an integer >= 1, got {grading!r}")
    if not 0.0 < sharp_angle < 180.0:
        raise InvalidOptionError(f"sharp_angle must be in (0, 180) degrees, got {sharp_angle!r}")
    if min_size is not None and not (0 < min_size <= size):
        raise InvalidOptionError(f"min_size must be in (0, size], got {min_size!r}")
    if max_elements < 1:
        raise InvalidOptionError(f"max_elements must be positive, got {max_elements!r}")


def estimate_elements(domain: Domain | ValidDomain, size: float | None = None) -> float:
    """A generous estimate of the quads ``quad_mesh(domain, size)`` makes, before any work."""
    dom = domain if isinstance(domain, ValidDomain) else domain.validated()
    return _estimate_elements(dom, dom.extent / 40.0 if size is None else size)


def _estimate_elements(dom: ValidDomain, size: float, refined_length: float | None = None) -> float:
    """A generous estimate of the quad count, from the curves' length and the enclosed area.

    Measured on the samples, a mesh has 9–14 quads per boundary cell (length / size), slowly
    growing with the graded interior (log of area / (length × size)); this takes 16 and a
    generous log term, so it overestimates by about 1.5–2.5×. ``refined_length`` is the sum of
    each curve's length times 2**(its halvings of ``size``), when refinement is local.
    """
    length = dom.perimeter if refined_length is None else refined_length
    per_length = length / size
    depth = math.log2(1.0 + dom.area / max(dom.perimeter * size, 1e-300))
    return 16.0 * per_length * (1.0 + 0.1 * depth)


@dataclass(frozen=True)
class _Curves:
    """The chains of the arrangement as flat arrays, built once per domain.

    Segments: ``starts``, ``ends (m, 2)``, ``chain (m,)`` in curve order. Vertices: ``xy (V, 2)``,
    ``vchain (V,)``, ``param (V,)`` (segment index of the vertex: chain's first segment + local
    index), ``turn (V,)`` turning angle in degrees (``inf`` at the ends of open chains, which
    are junctions), ``junction (V,)`` an id shared by coincident chain ends (else −1), ``tip
    (V,)`` the chain ends no other chain end meets (the free ends of hanging curves), ``forced
    (V,)`` input points that lie on the curve, ``prev``/``next (V, 2)`` the neighbouring vertices
    (an open end uses its only neighbour).
    """

    starts: np.ndarray
    ends: np.ndarray
    chain: np.ndarray
    closed: np.ndarray
    left: np.ndarray
    right: np.ndarray
    xy: np.ndarray
    vchain: np.ndarray
    param: np.ndarray
    turn: np.ndarray
    junction: np.ndarray
    tip: np.ndarray
    forced: np.ndarray
    prev: np.ndarray
    next: np.ndarray

    @classmethod
    def of(cls, dom: ValidDomain) -> _Curves:
        arr = dom.arrangement
        starts, ends, chain = dom.segments()
        first_seg = np.searchsorted(chain, np.arange(len(arr.chains)))
        xy, vchain, param, turn, prev, nxt, is_end = [], [], [], [], [], [], []
        for i, (c, closed) in enumerate(zip(arr.chains, arr.closed)):
            n = len(c)
            p_prev = np.roll(c, 1, axis=0)
            p_next = np.roll(c, -1, axis=0)
            ends_ = np.zeros(n, bool)
            if not closed:
                p_prev[0], p_next[-1] = c[1], c[-2]
                ends_[[0, -1]] = True
            din, dout = c - p_prev, p_next - c
            if not closed:
                din[0], dout[-1] = dout[0], din[-1]
            t = np.degrees(np.abs(np.arctan2(cross2(din, dout), np.einsum("ij,ij->i", din, dout))))
            t[ends_] = np.inf
            xy.append(c)
            vchain.append(np.full(n, i))
            param.append(first_seg[i] + np.arange(n, dtype=np.float64))
            turn.append(t)
            prev.append(p_prev)
            nxt.append(p_next)
            is_end.append(ends_)
        xy = np.concatenate(xy)
        is_end = np.concatenate(is_end)
        junction = np.full(len(xy), -1, np.int64)
        tip = np.zeros(len(xy), bool)
        if is_end.any():
            _, jid, degree = np.unique(xy[is_end], axis=0, return_inverse=True, return_counts=True)
            junction[is_end] = jid.ravel()
            tip[is_end] = degree[jid.ravel()] == 1
        forced = np.zeros(len(xy), bool)
        if len(dom.kept):
            forced = np.isin(xy[:, 0] + 1j * xy[:, 1], dom.kept[:, 0] + 1j * dom.kept[:, 1])
        return cls(
            starts,
            ends,
            chain,
            arr.closed,
            arr.left,
            arr.right,
            xy,
            np.concatenate(vchain),
            np.concatenate(param),
            np.concatenate(turn),
            junction,
            tip,
            forced,
            np.concatenate(prev),
            np.concatenate(nxt),
        )

    def features(self, sharp_angle: float, s: float) -> np.ndarray:
        """``(V,) bool``: the vertices kept as mesh vertices at cell size ``s``.

        Junctions always; a vertex turning by more than ``sharp_angle`` unless another sharp
        vertex of its chain within ``FEATURE_MERGE`` × s turns more (Blender samples a font's
        corner as two or three kinks a thousandth apart: one corner at this scale), so the
        chords pass the dropped ones within a fraction of the cell.
        """
        sharp = (self.turn > sharp_angle) | self.forced
        keep = sharp.copy()
        idx = np.flatnonzero(sharp)  # sorted by chain, then along it
        if len(idx) < 2:
            return keep
        # Arc length of every vertex along its chain, and each chain's total length (closed
        # chains include the closing segment).
        step = np.zeros(len(self.xy))
        same = self.vchain[1:] == self.vchain[:-1]
        step[1:] = np.where(same, np.linalg.norm(np.diff(self.xy, axis=0), axis=1), 0.0)
        arc = np.cumsum(step)
        first_v = np.searchsorted(self.vchain, np.arange(len(self.closed)))
        arc -= arc[first_v[self.vchain]]
        last_v = np.r_[first_v[1:], len(self.xy)] - 1
        closing = np.linalg.norm(self.xy[last_v] - self.xy[first_v], axis=1)
        total = arc[last_v] + np.where(self.closed, closing, np.inf)
        ch = self.vchain[idx]
        nxt = np.r_[idx[1:], -1]
        last_in_chain = np.r_[ch[1:] != ch[:-1], True]
        first_in_chain = np.r_[True, ch[1:] != ch[:-1]]
        wrap_to = idx[first_in_chain][np.cumsum(first_in_chain) - 1]
        gap = np.where(
            last_in_chain,
            arc[wrap_to] + total[ch] - arc[idx],
            arc[np.maximum(nxt, 0)] - arc[idx],
        )
        new_run = gap >= tol.FEATURE_MERGE * s  # the gap after each sharp vertex
        # Run number within the chain: how many run breaks come before each sharp vertex.
        before = np.r_[0, np.cumsum(new_run)[:-1]]
        run = before - before[first_in_chain][np.cumsum(first_in_chain) - 1]
        # On a closed chain whose last gap is short, the last run continues into the first.
        chain_last = np.flatnonzero(last_in_chain)
        wraps = ~new_run[chain_last] & self.closed[ch[chain_last]]
        last_run = np.full(len(self.closed), -1)
        last_run[ch[chain_last[wraps]]] = run[chain_last[wraps]]
        run = np.where(run == last_run[ch], 0, run)
        order = np.lexsort((-self.turn[idx], run, ch))
        head = np.ones(len(order), bool)
        head[1:] = (run[order][1:] != run[order][:-1]) | (ch[order][1:] != ch[order][:-1])
        drop = np.ones(len(idx), bool)
        drop[order[head]] = False
        drop &= (self.junction[idx] < 0) & ~self.forced[idx]  # junctions stay
        keep[idx[drop]] = False
        return keep

    def guides(self, feature: np.ndarray, s: float, delta: float):
        """Horizontal and vertical segments of half-length s through every kept vertex, and the
        distance corners keep from them: δ, or ``STAR_CLEARANCE`` × s at a free end (``repel``).

        Each is oriented so that its right side points away from the bisector of the vertex's
        left wedge: the side a corner exactly on the guide moves to.
        """
        idx = np.flatnonzero(feature)
        if len(idx) == 0:
            z = np.zeros((0, 2))
            return z, z, np.zeros(0)
        v = self.xy[idx]
        din = v - self.prev[idx]
        dout = self.next[idx] - v
        din /= np.linalg.norm(din, axis=1, keepdims=True)
        dout /= np.linalg.norm(dout, axis=1, keepdims=True)
        bis = dout - din
        left_turn = cross2(din, dout) > 0
        bis = np.where(left_turn[:, None], bis, -bis)
        # At a hanging curve's free end (prev = next, its only neighbour) the corners on a guide
        # move to the side away from the curve, as the curve's own repelling moves those it
        # spans: the two never push one side's corners apart.
        tip = self.tip[idx]
        bis[tip] = dout[tip]
        ex, ey = np.array([s, 0.0]), np.array([0.0, s])
        # Horizontal guide: going +x its right is -y; vertical: going +y its right is +x.
        hx = np.where((bis[:, 1] >= 0)[:, None], 1.0, -1.0)
        vy = np.where((bis[:, 0] >= 0)[:, None], -1.0, 1.0)
        reach = np.where(tip, tol.STAR_CLEARANCE * s, delta * s)
        return (
            np.concatenate([v - hx * ex, v - vy * ey]),
            np.concatenate([v + hx * ex, v + vy * ey]),
            np.concatenate([reach, reach]),
        )


def _snapped_points(grid: Grid, points: np.ndarray):
    """Isolated points that become lattice corners, and the others.

    A point moves its nearest lattice corner onto itself when the four cells around that corner
    keep every angle within [``POINT_SNAP_MIN``, 180° − ``POINT_SNAP_MIN``] (a move of up to
    about (s/4, s/4)); the point is then a corner of four deformed cells and needs no split.
    The other points split their cell as in Fig. 6 (``cut._spokes``). Two points at one corner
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
            e = np.roll(quad, -1, axis=1) - quad
            f = -np.roll(e, 1, axis=1)
            cosang = np.einsum("ijk,ijk->ij", e, f) / (
                np.linalg.norm(e, axis=2) * np.linalg.norm(f, axis=2)
            )
            ang = np.degrees(np.arccos(np.clip(cosang, -1.0, 1.0)))
            worst = np.minimum(worst, np.minimum(ang, 180.0 - ang).min(axis=1))
    near = worst >= tol.POINT_SNAP_MIN
    keys = pack(corner[:, 0], corner[:, 1])
    uniq, count = np.unique(keys[near], return_counts=True)
    near[near] = count[np.searchsorted(uniq, keys[near])] == 1
    return keys[near], points[near], points[~near]


def _pinned(moved, keys: np.ndarray, xy: np.ndarray):
    """``moved`` with the corners ``keys`` placed at ``xy`` whatever repelling or tilting did."""
    if len(keys) == 0:
        return moved
    other = ~np.isin(moved.keys, keys)
    return type(moved)(
        keys=np.concatenate([moved.keys[other], keys]),
        xy=np.concatenate([moved.xy[other], xy]),
        conflicts=moved.conflicts,
    )


def _tilt_rounds(polys, moved, grid, tree, cut_with, pinned):
    """quality="tilt": rounds of tilting (and deepening once the crossings are straight), each
    measured on its own cut; returns the best round's ``(polys, moved, centres)`` (a late move
    may spoil a place that was fine; ``centres`` are its polygons' optimised centres, or None
    where they were not searched). ``cut_with(corners)`` cuts with the corners moved;
    ``pinned`` are the corners that stay on their isolated points.

    The plain cut is scored only when a round does not beat it outright: its quads at polygon
    vertices alone already put a lower bound on its score, without centres.
    """
    plain_polys, plain_moved = polys, moved
    plain_floor = polygons_bad_at_a_vertex(polys)
    measured = None  # (worst, centres) of ``polys``, once searched
    best = None
    settled = False  # the equal end moves have done what they can
    for _round in range(tol.TILT_ROUNDS):
        tilted = _tilted(polys, grid, moved, tree, settled)
        if tilted is moved and not settled:
            settled = True
            tilted = _tilted(polys, grid, moved, tree, True)
        if tilted is moved:
            # The crossings are as straight as they get: deepen the polygons still too flat
            # for their quads to reach 45°.
            if measured is None:
                measured = polygon_worst_angles(polys)
            tilted = deepen_moves(
                polys, measured[0], grid, moved, 45.0, tol.DEEPEN_STEP, tol.TILT_MAX_MOVE, tree
            )
        if tilted is moved:
            break
        tilted = _pinned(tilted, *pinned)
        again = cut_with(tilted)
        for _retry in range(tol.TILT_CONFLICT_RETRIES):
            if not again.conflicts:
                break
            # Where the moved corners make the cut fail, those near the failure go back.
            tilted = _reverted_near(tilted, moved, again.conflicts, grid)
            again = cut_with(tilted)
        if again.conflicts:  # still failing: keep the last good cut
            break
        plain_measured = measured if polys is plain_polys else None
        polys, moved = again, tilted
        measured = polygon_worst_angles(polys)
        score = _tilt_score(measured[0])
        if best is None:
            if score[0] >= plain_floor:  # not better for sure: score the plain cut itself
                if plain_measured is None:
                    plain_measured = polygon_worst_angles(plain_polys)
                best = (_tilt_score(plain_measured[0]), plain_polys, plain_moved, plain_measured)
            else:
                best = (score, polys, moved, measured)
                continue
        if score < best[0]:
            best = (score, polys, moved, measured)
    if best is None:  # no round was cut: the plain cut stands
        return plain_polys, plain_moved, None if measured is None else measured[1]
    return best[1], best[2], best[3][1]


def _paper_bound_preview(
    moved, pre, preview, grid, curves, kept, chains, tree, pinned, bound, blocks
):
    """quality="paper", before cutting: where the quads at a crossing would have a corner
    below ``bound`` = arctan(2δ/s) (notes E; a chord of a curved piece turns from the curve's
    tangent), tilt that side just past it with the tilt's moves (``repel.tilt_moves``).

    Measured on step 1 of the cut alone (``cut.preview_crossings``, which bounds the corner
    from both possible midpoint places), up to ``PAPER_PREVIEW_ROUNDS`` times; a round's moves
    change only the crossings in the cells around the corners they move, so the next round
    measures those cells alone. Every smooth sample and random smooth domain is in bound after
    it, so no full cut is repeated: on the lake at 160k quads it costs about 5 % of the run.
    The ``blocks`` of cells that kept corners and isolated points split (Fig. 6, sorted
    packed keys) are left as the paper makes them: their spokes are placed for the best
    angles, and a tilted side there can move a crossing next to the corner (measured: a 20.4°
    corner beside a star's tip). Returns the corners to cut with and their step 1 (``pre``
    itself where every crossing is in bound); ``preview(corners)`` computes the step 1 of the
    whole cut."""
    table = preview_crossings(pre, curves, kept, chains, exempt=blocks)
    start = moved
    changed_all = []
    for _round in range(tol.PAPER_PREVIEW_ROUNDS):
        if table is None:
            break
        phi = crossing_angles(table)
        if len(phi) == 0 or phi.min() >= bound:
            break
        tilted = tilt_moves(
            table, grid, moved, bound + tol.PAPER_CUT_MARGIN, tol.TILT_MAX_MOVE, bound, tree
        )
        if tilted is moved:
            break
        tilted = _pinned(tilted, *pinned)
        changed = _changed_corners(moved, tilted, grid)
        changed_all.append(changed)
        moved = tilted
        around = _with_corner_cells(np.zeros((0, 2), np.int64), changed)
        region = dilate(around, 1, grid.n)
        local = side_crossings(
            grid, np.column_stack(unpack(region)), moved.keys, moved.xy, curves, tree
        )
        table = preview_crossings(local, curves, kept, chains, region, blocks)
    if moved is start:
        return moved, pre
    return moved, preview(moved, (pre, np.unique(np.concatenate(changed_all))))


def _changed_corners(before, after, grid) -> np.ndarray:
    """Keys of the corners whose position differs between two ``Repelled``."""
    keys = np.union1d(before.keys, after.keys)
    xy = grid.xy(*unpack(keys))
    old, new = xy.copy(), xy.copy()
    old[np.searchsorted(keys, before.keys)] = before.xy
    new[np.searchsorted(keys, after.keys)] = after.xy
    return keys[np.any(old != new, axis=1)]


def _tilted(polys, grid, moved, tree, flip):
    """The tilt moves (``repel.tilt_moves``) of one round, with the tolerances' settings."""
    return tilt_moves(
        polys.crossings,
        grid,
        moved,
        tol.TILT_TARGET,
        tol.TILT_MAX_MOVE,
        tol.TILT_TRIGGER,
        tree,
        flip,
    )


def _tilt_score(worst: np.ndarray) -> tuple:
    """Orders tilt rounds: fewer polygons below 45°, then the better worst angle."""
    below = worst < 45.0 - 1e-9
    return (int(below.sum()), -float(worst.min()) if len(worst) else 0.0)


def _reverted_near(tilted, moved, conflicts, grid):
    """``tilted`` with every corner within ``TILT_CONFLICT_REACH`` cells of a conflict put back
    where ``moved`` has it (or on the lattice)."""
    where = np.concatenate([np.asarray(xy, np.float64).reshape(-1, 2) for _, xy in conflicts])
    near = dilate(grid.cell_of(where), tol.TILT_CONFLICT_REACH, grid.n)
    cx, cy = unpack(near)
    around = np.unique(np.concatenate([pack(cx + dx, cy + dy) for dx in (0, 1) for dy in (0, 1)]))
    back = np.isin(tilted.keys, around)
    keys, xy = tilted.keys[~back], tilted.xy[~back]
    old = np.isin(moved.keys, tilted.keys[back])
    return type(tilted)(
        keys=np.concatenate([keys, moved.keys[old]]),
        xy=np.concatenate([xy, moved.xy[old]]),
        conflicts=tilted.conflicts,
    )


def _point_guides(points: np.ndarray, s: float):
    """Horizontal and vertical guides of half-length s through isolated points, kept at
    ``STAR_CLEARANCE`` × s (see ``_Curves.guides``; a point has no wedge, so which side a
    corner on a guide takes is arbitrary)."""
    ex, ey = np.array([s, 0.0]), np.array([0.0, s])
    return (
        np.concatenate([points - ex, points - ey]),
        np.concatenate([points + ex, points + ey]),
        np.full(2 * len(points), tol.STAR_CLEARANCE * s),
    )


def _region_locator(dom: ValidDomain):
    """``region_of(xy (k, 2)) -> (k,) int``: the region holding each point, −1 if none."""
    regions = np.asarray(dom.arrangement.regions, dtype=object)
    for r in regions:
        shapely.prepare(r)
    tree = shapely.STRtree(regions)

    def region_of(xy: np.ndarray) -> np.ndarray:
        out = np.full(len(xy), -1, np.int64)
        if len(xy) == 0:
            return out
        # Bounding boxes first (the tree), then the exact test on each region's prepared
        # polygon: a "within" predicate in the tree query would not use the preparation, and a
        # lake of 33k vertices then costs seconds.
        pi, ri = tree.query(shapely.points(xy))
        order = np.argsort(ri, kind="stable")
        pi, ri = pi[order], ri[order]
        bounds = np.flatnonzero(np.diff(np.concatenate([[-1], ri, [len(regions)]])))
        for a, b in zip(bounds[:-1], bounds[1:]):
            if a == b:
                continue
            pts = pi[a:b]
            inside = shapely.contains_xy(regions[ri[a]], xy[pts, 0], xy[pts, 1])
            out[pts[inside]] = ri[a]
        return out

    return region_of


def _near_cells_memo(memo, grid: Grid, on_seg, curves, tree, d_abs: float) -> np.ndarray:
    """``_near_cells`` of the segments ``on_seg`` within δ, remembered in ``memo`` when they are
    all of them (every refinement round cuts depth 0 again, with every curve)."""
    key = ("near", grid.size, d_abs) if on_seg.all() else None
    if memo is not None and key in memo:
        return memo[key]
    cells = _near_cells(
        grid, curves.starts[on_seg], curves.ends[on_seg], tree, d_abs * (1.0 + 1e-6)
    )
    if memo is not None and key is not None:
        memo[key] = cells
    return cells


def _near_cells(grid: Grid, starts, ends, tree, radius: float) -> np.ndarray:
    """``(k, 2)`` level-0 cells within ``radius`` (< s/2) of the segments."""
    s = grid.size
    length = np.linalg.norm(ends - starts, axis=1)
    n = np.maximum(1, np.ceil(length / (0.5 * s)).astype(np.int64))
    seg = np.repeat(np.arange(len(starts)), n)
    t = (np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n)) / np.repeat(n, n)
    pts = starts[seg] + t[:, None] * (ends - starts)[seg]
    c = grid.cell_of(pts)
    keys = dilate(c, 1, grid.n)
    cx, cy = unpack(keys)
    lo = grid.xy(cx, cy)
    boxes = shapely.box(lo[:, 0], lo[:, 1], lo[:, 0] + s, lo[:, 1] + s)
    hit, _ = tree.query(boxes, predicate="dwithin", distance=radius)
    hit = np.unique(hit)
    return np.column_stack([cx[hit], cy[hit]])


class _Timer:
    def __init__(self, progress):
        self.stats: dict = {}
        self.t = time.perf_counter()
        self.progress = progress

    def lap(self, name: str, fraction: float) -> None:
        now = time.perf_counter()
        self.stats["t_" + name] = self.stats.get("t_" + name, 0.0) + now - self.t
        self.t = now
        if self.progress is not None and self.progress(name, fraction) is False:
            raise Cancelled(f"meshing was cancelled during the {name} stage")


def _with_corner_cells(cells: np.ndarray, moved_keys: np.ndarray) -> np.ndarray:
    """``cells`` and the four cells around every moved corner: all are deformed, so the cut
    must see them."""
    mx, my = unpack(moved_keys)
    around = np.column_stack(
        [
            np.concatenate([mx - a for a in (0, 1) for _ in (0, 1)]),
            np.concatenate([my - b for _ in (0, 1) for b in (0, 1)]),
        ]
    )
    return _unique_cells(np.concatenate([cells, around]))


def _unique_cells(cells: np.ndarray) -> np.ndarray:
    """``np.unique(cells, axis=0)`` through packed keys (same order, several times faster;
    keys need non-negative coordinates, which cells inside the grid have)."""
    if len(cells) == 0 or cells.min() < 0:
        return np.unique(cells, axis=0)
    return np.column_stack(unpack(np.unique(pack(cells[:, 0], cells[:, 1]))))


def _cut_level(dom, base, d, scope, curves, tree, region_of, settings, timer, memo=None):
    """Repel, cut (and tilt) depth ``d``'s part of the curves: a ``_LevelCut``, or the
    conflicts (a list of ``(reason, xy)``) where it is not resolved.

    ``scope`` says which part: ``_BandScope`` (the items ``here`` of ``bands``, whole curves)
    or ``_ZoneScope`` (the cells ``zones`` meshes at depth d; ``coarser`` is the cut of depth
    d − 1, whose border corners this one keeps)."""
    grid = _level_grid(base, d)
    s = grid.size
    delta = settings.delta
    d_abs = delta * s
    starts, ends = curves.starts, curves.ends
    feature = curves.features(settings.sharp_angle, s)
    points = np.reshape(dom.points, (-1, 2))
    if isinstance(scope, _BandScope):
        zone = None
        chains = scope.here[: scope.bands.n_chains]
        points = points[scope.here[scope.bands.n_chains :]]
        feature &= chains[curves.vchain]
        tips = curves.xy[curves.tip & chains[curves.vchain]]
        preview_chains = chains  # a curve of another band fails the preview as the cut
        on_seg = chains[curves.chain]
        cells = _near_cells_memo(memo, grid, on_seg, curves, tree, d_abs)
    else:
        zones = scope.zones
        zone = zones.cut_zone(d)
        if d == 0:
            near = np.arange(len(starts))
        else:  # only the curves in the finer zone
            zc = np.column_stack(unpack(zones.refined[d - 1]))
            lo = base.origin + zc * (2.0 * s)
            boxes = shapely.box(lo[:, 0], lo[:, 1], lo[:, 0] + 2.0 * s, lo[:, 1] + 2.0 * s)
            near = np.unique(tree.query(boxes, predicate="dwithin", distance=s)[1])
        on_seg = np.zeros(len(starts), bool)
        on_seg[near] = True
        cells = _near_cells_memo(memo, grid, on_seg, curves, tree, d_abs)
        cells = cells[zone.allowed(cells)]
        feature[feature] = zone.allowed(grid.cell_of(curves.xy[feature]))
        points = points[zone.allowed(grid.cell_of(points))] if len(points) else points
        # A closed chain that crosses no cell here is a loop inside one cell only if it starts
        # in a cell of this depth (otherwise another depth meshes it).
        first_vertex = np.searchsorted(curves.vchain, np.arange(len(curves.closed)))
        chains = zone.allowed(grid.cell_of(curves.xy[first_vertex]))
        tips = curves.xy[curves.tip]
        preview_chains = None  # curves may leave into another depth's cells
    # Kept vertices and isolated points split their cell and the cells beside it (cut._spokes):
    # the block of cells around them must be cut, at this depth.
    around_of = np.concatenate([curves.xy[feature], points])
    around = np.zeros(0, np.int64)
    if len(around_of):
        block = grid.cell_of(around_of)
        if zone is not None:
            at_border = _straddles_border(zone.allowed, block)
            if at_border.any():
                return [(FEATURE_AT_BORDER, around_of[at_border])]
        around = dilate(block, 2, grid.n)
        cells = _unique_cells(np.concatenate([cells, np.column_stack(unpack(around))]))
    if zone is not None and len(zone.forced):
        cells = _unique_cells(np.concatenate([cells, np.column_stack(unpack(zone.forced))]))
    # Candidate corners: every corner of those cells.
    cx, cy = cells[:, 0], cells[:, 1]
    ck = np.unique(np.concatenate([pack(cx + dx, cy + dy) for dx in (0, 1) for dy in (0, 1)]))
    kx, ky = unpack(ck)
    pin_keys, pin_xy, stars = _snapped_points(grid, points)
    border_keys, border_xy = _border_pins(scope, d)
    if len(border_keys):
        crowded = curve_clearance(tree, border_xy) < tol.MIN_CORNER_CLEARANCE * s
        if crowded.any():
            return [(BORDER_CORNER, border_xy[crowded])]
        other = ~np.isin(pin_keys, border_keys)
        pin_keys = np.concatenate([pin_keys[other], border_keys])
        pin_xy = np.concatenate([pin_xy[other], border_xy])
    guides = curves.guides(feature, s, delta)
    if len(stars):
        guides = tuple(np.concatenate([g, pg]) for g, pg in zip(guides, _point_guides(stars, s)))
    feature_xy = np.concatenate([curves.xy[feature], stars])

    def cells_for(corners):
        """The cells to cut with ``corners`` moved: they and the cells around them, of this
        depth."""
        with_corners = _with_corner_cells(cells, corners.keys)
        return with_corners if zone is None else with_corners[zone.allowed(with_corners)]

    def cut_with(corners, kept, pre=None):
        """The cut with the corners ``corners`` moved (they and the cells around them);
        ``pre`` is its step 1 when already done (``preview``), with its cells."""
        return cut(
            grid,
            cells_for(corners) if pre is None else pre.cells,
            corners.keys,
            corners.xy,
            curves,
            kept,
            tree,
            region_of,
            stars,
            chains,
            pre,
            zone,
        )

    def preview(corners, since=None):
        """Step 1 of ``cut_with(corners)``: its crossings, to measure before cutting
        (``since``: an earlier step 1 and the corners changed after it, to update)."""
        return side_crossings(
            grid,
            cells_for(corners),
            corners.keys,
            corners.xy,
            curves,
            tree,
            since,
        )

    bound = math.degrees(math.atan(2.0 * delta))  # notes E: the cut-corner bound

    for _attempt in range(1 + CHORD_RETRIES):
        moved = repel_corners(
            ck,
            grid.xy(kx, ky),
            starts,
            ends,
            tree,
            s,
            settings.repel,
            delta,
            guides=guides,
            features=feature_xy,
            tips=tips,
        )
        kept = feature
        if len(feature_xy):
            moved, demoted = clear_features(moved, grid, feature_xy, tree, delta)
            kept = feature.copy()
            # Junctions, forced vertices and isolated points cannot be demoted: where the
            # sides of their cell cannot be pushed away, they conflict.
            idx = np.flatnonzero(feature)
            stuck = demoted[: len(idx)] & ((curves.junction[idx] >= 0) | curves.forced[idx])
            if stuck.any() or demoted[len(idx) :].any():
                return [(CROWDED_FEATURE, feature_xy[np.flatnonzero(demoted)])]
            kept[idx[demoted[: len(idx)]]] = False
        moved = _pinned(moved, pin_keys, pin_xy)
        timer.lap("repel", 0.2)
        if len(moved.conflicts):
            return [(CLOSE_CURVES, moved.conflicts)]
        if len(pin_keys):
            crowded = curve_clearance(tree, pin_xy) < tol.MIN_CORNER_CLEARANCE * s
            if crowded.any():
                return [(CROWDED_FEATURE, pin_xy[crowded])]
        pre = preview(moved)
        plain, plain_pre = moved, pre
        if settings.quality == "paper":
            moved, pre = _paper_bound_preview(
                moved,
                pre,
                preview,
                grid,
                curves,
                kept,
                preview_chains,
                tree,
                (pin_keys, pin_xy),
                bound,
                around,
            )
        polys = cut_with(moved, kept, pre)
        if polys.conflicts and moved is not plain:
            # The preview's moves fail the cut: the paper's corners, and their step 1.
            moved, pre = plain, plain_pre
            polys = cut_with(moved, kept, pre)
        timer.lap("cut", 0.4)
        if not polys.conflicts or len(polys.retry_segments) == 0:
            break
        # Chords across a bend came too close to corners: repel from those chords as well.
        guides = (
            np.concatenate([guides[0], polys.retry_segments[:, 0]]),
            np.concatenate([guides[1], polys.retry_segments[:, 1]]),
            np.concatenate([guides[2], np.full(len(polys.retry_segments), d_abs)]),
        )
    if polys.conflicts:
        return polys.conflicts
    centres = None
    if settings.quality == "tilt":
        polys, moved, centres = _tilt_rounds(
            polys, moved, grid, tree, lambda corners: cut_with(corners, kept), (pin_keys, pin_xy)
        )
        timer.lap("tilt", 0.45)
    return _LevelCut(d, grid, polys, moved, centres, zone)


def _border_pins(scope, d):
    """The corners of depth d on its border with depth d − 1 and where they stay: a coarse
    lattice corner where the coarser cut put it, a coarse side's middle exactly between that
    side's ends (refine.py, rule 1). None for bands (they do not touch)."""
    if d == 0 or isinstance(scope, _BandScope):
        return np.zeros(0, np.int64), np.zeros((0, 2))
    corner, a, b = scope.zones.border_corners(d)
    at = corner_positions(scope.coarser.grid, scope.coarser.moved)
    return pack(corner[:, 0], corner[:, 1]), (at(a) + at(b)) / 2.0


def _finish(base, levels, region_of, settings, timer, zones=None):
    """The quadtree around every depth's cut cells, their subdivision, the transitions between
    depths (``zones``, when they refine), the templates and the assembly: a QuadMesh, or
    ``(conflicts, depth)`` (depth None when not known) where it must refine.

    Depth d's lattice nests in the finest one (depth K) with a scale of 2**(K − d): its
    doubled-lattice keys are scaled onto the finest doubled lattice, and its other keys are
    offset so that the depths never share one, except where ``refine.matched_nodes`` joins a
    zone's border nodes. Bands are apart: the cut refuses another band's curve
    (``OTHER_BAND``) and the tree reports cells graded into (``GRADED_INTO``).
    """
    finest = max(lc.depth for lc in levels)
    grid = _level_grid(base, finest)
    required = {}
    for lc in levels:
        dx_, dy_ = unpack(lc.polys.d_cells)
        nb = np.concatenate(
            [
                np.column_stack([dx_ + ox, dy_ + oy])
                for ox, oy in ((0, 0), (1, 0), (-1, 0), (0, 1), (0, -1))
            ]
        )
        if zones is not None:  # a neighbour meshed at another depth is a transition
            nb = nb[zones.active(lc.depth, nb)]
        required[finest - lc.depth] = nb
    leaves, unmet = quadtree.build_leveled(grid, required, settings.grading)
    timer.lap("quadtree", 0.5)
    for level, keys in sorted(unmet.items(), reverse=True):
        if len(keys):  # a finer depth's grading reached these cells: they refine too
            ux, uy = unpack(keys)
            at = grid.xy((ux + 0.5) * 2**level, (uy + 0.5) * 2**level)
            return [(GRADED_INTO, at)], finest - level

    tilt = settings.quality == "tilt"
    parts = []
    offset = np.int64(0)
    for lc in levels:
        polys = lc.polys
        extra = polys.node_keys[polys.node_keys >= NONGRID]
        key_base = int(extra.max() - NONGRID) + 1 if len(extra) else 0
        centres = lc.centres
        if centres is None and zones is not None and len(lc.zone.transition_sides):
            # The quads at a border side's middle are templated (refine.py, rule 3): their
            # polygon's centre is placed for their angles, as the tilt variant places all.
            at_border = np.isin(polys.mid, lc.zone.transition_sides)
            only = np.bincount(polys.face[at_border], minlength=polys.n_faces) > 0
            centres = polygon_centres(polys, True, only) if only.any() else None
        sub_quads, sub_face, centre_keys, centre_xy = subdivide(
            polys, key_base, optimise=tilt, centre=centres
        )
        on_finest = _key_scaler(finest - lc.depth, offset)
        d_x, d_y = unpack(polys.d_cells)
        scale = 1 << (finest - lc.depth)
        parts.append(
            {
                "node_keys": on_finest(polys.node_keys),
                "node_xy": polys.node_xy,
                "chord_mid_keys": on_finest(polys.chord_mid_keys),
                "chord_mid_plain": polys.chord_mid_plain,
                "quads": on_finest(sub_quads),
                "centre_keys": on_finest(centre_keys),
                "centre_xy": centre_xy,
                "regions": polys.face_region[sub_face],
                "cut": polys.face_cut[sub_face],
                "templated": np.zeros(len(sub_quads), bool),
                "d_leaves": pack(d_x * scale, d_y * scale),
            }
        )
        offset += np.int64(key_base + polys.n_faces)
    if zones is not None:  # bands never touch: nothing to join
        for d in range(1, finest + 1):
            offset = _join_depths(parts[d - 1], parts[d], levels[d - 1], finest, grid, offset)
            if isinstance(offset, list):
                return offset, d
    nodes = {f: np.concatenate([p[f] for p in parts]) for f in parts[0]}
    timer.lap("subdivide", 0.7)

    def region_of_lattice(xy):
        return region_of(grid.origin + xy * grid.size)

    t_quads, t_regions, t_stats = template_quads(
        leaves, grid.levels, nodes["d_leaves"], region_of_lattice
    )
    timer.lap("templates", 0.9)

    known = _Known(*(nodes[f] for f in _Known._fields))
    mesh = _assemble(
        grid, known, nodes["quads"], nodes["centre_keys"], nodes["centre_xy"], t_quads, tilt
    )
    if isinstance(mesh, np.ndarray):
        return [(NOT_CONVEX, mesh)], None
    vertices, quads = mesh
    edges = boundary_edges_of(quads)
    subdivided = np.where(nodes["templated"], TRANSITION, np.where(nodes["cut"], CUT, DEFORMED))
    origin = np.concatenate([subdivided, np.full(len(t_quads), TEMPLATE)]).astype(np.int8)
    if finest > 0 and zones is not None:
        hanging = _hanging_nodes(vertices, edges, SAME_NODE * grid.size)
        if len(hanging):
            return [(NOT_CONFORMING, hanging)], None
        worse = _transition_angle_conflicts(base, zones, vertices, quads, origin, settings)
        if worse is not None:
            return [(TRANSITION_ANGLE, worse[1])], worse[0]
    timer.lap("assemble", 1.0)
    stats = dict(timer.stats)
    stats.update(t_stats)
    stats.update(
        {
            "subdivided_cells": int(len(nodes["d_leaves"])),
            "polygons": int(sum(lc.polys.n_faces for lc in levels)),
            "leaves": int(len(leaves)),
            "moved_corners": int(sum(len(lc.moved.keys) for lc in levels)),
        }
    )
    regions = np.concatenate([nodes["regions"], t_regions]).astype(np.int64)
    coarsest = base.size / 2.0 ** min(lc.depth for lc in levels)
    return QuadMesh(vertices, quads, regions, edges, coarsest, stats, origin)


def _transition_angle_conflicts(base, zones, vertices, quads, origin, settings):
    """Where two depths meet (refine.py), the quads of the cells on either side of the border
    must keep the angles the same quads have elsewhere (``tol.transition_bounds``); otherwise
    ``(depth, centres (k, 2))``: the finer depth and the centres of the quads that do not, so
    that the zone grows outwards there (to where the curves are calmer) or, past
    ``ZONE_SHARE`` of its band, its whole band refines as without zones. None when all do."""
    corners = vertices[quads]
    centre = corners.mean(axis=1)
    ang = corner_angles(corners)
    bounds = tol.transition_bounds(settings.delta)
    lo, hi = np.array([bounds[o] for o in (CUT, DEFORMED, TEMPLATE, TRANSITION)])[origin].T
    bad = (ang.min(axis=1) < lo - 1e-9) | (ang.max(axis=1) > hi + 1e-9)
    if not bad.any():
        return None
    for e in range(1, zones.depths):
        coarse = _level_grid(base, e - 1)
        refined = zones.refined[e - 1]
        rc = np.column_stack(unpack(refined))
        outside = dilate(rc, 1, coarse.n)
        outside = outside[~np.isin(outside, refined)]
        inside = dilate(np.column_stack(unpack(outside)), 1, coarse.n)
        ring = np.union1d(outside, inside[np.isin(inside, refined)])
        cells = coarse.cell_of(centre[bad])
        here = np.isin(pack(cells[:, 0], cells[:, 1]), ring)
        if here.any():
            return e, centre[bad][here]
    return None


class _Known(NamedTuple):
    """The node positions the cuts computed and their chord midpoints, on the finest keys
    (what ``_assemble`` reads of a ``Polygons``)."""

    node_keys: np.ndarray
    node_xy: np.ndarray
    chord_mid_keys: np.ndarray
    chord_mid_plain: np.ndarray


def _key_scaler(halvings: int, offset: np.int64):
    """Keys of a depth ``halvings`` coarser than the finest, on the finest depth's keys."""
    scale = np.int64(1) << np.int64(halvings)

    def on_finest(keys):
        keys = np.asarray(keys, np.int64)
        kx, ky = unpack(keys)
        return np.where(keys < NONGRID, pack(kx * scale, ky * scale), keys + offset)

    return on_finest


def _join_depths(coarse, fine, coarse_cut, finest, grid, offset):
    """Make depth d − 1 (``coarse``) and depth d (``fine``) conform along their border, in
    place (refine.py, rules 1 and 3): the nodes both cuts made there get one key, and the
    coarse quads at the border sides' middles are templated. Returns the next free key offset,
    or the conflicts where the two do not fit."""
    eps = SAME_NODE * grid.size
    fk, ck = matched_nodes(
        fine["node_keys"], fine["node_xy"], coarse["node_keys"], coarse["node_xy"], eps
    )
    if len(fk):
        order = np.argsort(fk)
        fk, ck = fk[order], ck[order]

        def joined(keys):
            pos = np.minimum(np.searchsorted(fk, keys), len(fk) - 1)
            return np.where(fk[pos] == keys, ck[pos], keys)

        drop = np.isin(fine["node_keys"], fk)
        fine["node_keys"] = fine["node_keys"][~drop]
        fine["node_xy"] = fine["node_xy"][~drop]
        fine["quads"] = joined(fine["quads"])
    middles = _key_scaler(finest - coarse_cut.depth, 0)(coarse_cut.zone.transition_sides)
    position = _positions_of(grid, coarse, fine)
    which, new_quads, parent, new_keys, new_xy, missing = transition_quads(
        coarse["quads"], middles, position, (fine["node_keys"], fine["node_xy"]), eps, offset
    )
    if len(missing):
        return [(NOT_CONFORMING, missing)]
    keep = np.ones(len(coarse["quads"]), bool)
    keep[which] = False
    src = np.concatenate([np.flatnonzero(keep), which[parent]])
    coarse["quads"] = np.concatenate([coarse["quads"][keep], new_quads])
    coarse["regions"] = coarse["regions"][src]
    coarse["cut"] = coarse["cut"][src]
    coarse["templated"] = np.concatenate([coarse["templated"][keep], np.ones(len(new_quads), bool)])
    coarse["centre_keys"] = np.concatenate([coarse["centre_keys"], new_keys])
    coarse["centre_xy"] = np.concatenate([coarse["centre_xy"], new_xy])
    return offset + np.int64(len(new_keys))


def _positions_of(grid, *parts):
    """``position(keys) -> (k, 2)`` over the nodes of ``parts`` (finest keys), lattice keys
    elsewhere at their lattice position."""
    k = np.concatenate([p[f] for p in parts for f in ("node_keys", "centre_keys")])
    xy = np.concatenate([p[f] for p in parts for f in ("node_xy", "centre_xy")])
    order = np.argsort(k, kind="stable")
    k, xy = k[order], xy[order]

    def position(keys):
        out = np.empty((len(keys), 2))
        lattice = keys < NONGRID
        x2, y2 = unpack(keys[lattice])
        out[lattice] = grid.origin + np.column_stack([x2, y2]) * (grid.size / 2.0)
        pos = np.minimum(np.searchsorted(k, keys), len(k) - 1)
        hit = k[pos] == keys
        out[hit] = xy[pos[hit]]
        assert (hit | lattice).all(), "a node has no position"
        return out

    return position


def _hanging_nodes(vertices, edges, eps) -> np.ndarray:
    """Positions of vertices that lie inside one of the ``edges`` used by one quad only (a
    T-junction)."""
    if len(edges) == 0:
        return np.zeros((0, 2))
    lines = shapely.linestrings(np.stack([vertices[edges[:, 0]], vertices[edges[:, 1]]], axis=1))
    on = np.unique(edges)
    vi, ei = shapely.STRtree(lines).query(
        shapely.points(vertices[on]), predicate="dwithin", distance=eps
    )
    v = on[vi]
    inside = (v != edges[ei, 0]) & (v != edges[ei, 1])
    return vertices[np.unique(v[inside])]


def _assemble(grid, polys, sub_quads, centre_keys, centre_xy, t_quads, straighten=False):
    """Number the nodes, place them, and check every quad is strictly convex and CCW.

    With ``straighten`` (quality="tilt"), a chord midpoint moved onto the curve goes back to
    the chord's middle wherever that gives its quads a better worst angle."""
    all_q = np.concatenate([sub_quads, t_quads])
    keys, inv = np.unique(all_q.ravel(), return_inverse=True)
    quads = inv.reshape(-1, 4).astype(np.int64)
    xy = np.empty((len(keys), 2))
    lattice = keys < NONGRID
    X2, Y2 = unpack(keys[lattice])
    xy[lattice] = grid.origin + np.column_stack([X2, Y2]) * (grid.size / 2.0)
    known_k = np.concatenate([polys.node_keys, centre_keys])
    known_xy = np.concatenate([polys.node_xy, centre_xy])
    o = np.argsort(known_k, kind="stable")
    known_k, known_xy = known_k[o], known_xy[o]
    pos = np.minimum(np.searchsorted(known_k, keys), len(known_k) - 1) if len(known_k) else None
    if pos is not None:
        hit = known_k[pos] == keys
        xy[hit] = known_xy[pos[hit]]
        missing = ~hit & ~lattice
        assert not missing.any(), "a node has no position"
    bad = _non_convex(xy[quads])
    vid, plain = _chord_midpoints(keys, polys)
    if bad.any() and len(vid):
        # A chord midpoint moved onto a strongly curved piece of curve can fold a thin polygon's
        # quads: fall back to the straight midpoint there.
        fold = np.isin(vid, quads[bad])
        xy[vid[fold]] = plain[fold]
        bad = _non_convex(xy[quads])
    if bad.any():
        return xy[quads][bad].mean(axis=1)
    if straighten and len(vid):
        _straighten_midpoints(xy, quads, vid, plain)
    return xy, quads


def _chord_midpoints(keys: np.ndarray, polys) -> tuple[np.ndarray, np.ndarray]:
    """The mesh vertices (indices into the sorted node ``keys``) that are chord midpoints, and
    their straight positions (the chord's middle)."""
    order = np.argsort(polys.chord_mid_keys)
    ck, plain = polys.chord_mid_keys[order], polys.chord_mid_plain[order]
    idx = np.searchsorted(keys, ck)
    present = (idx < len(keys)) & (keys[np.minimum(idx, len(keys) - 1)] == ck)
    return idx[present], plain[present]


def _straighten_midpoints(xy, quads, vid, plain):
    """Put back on its chord every curved chord midpoint whose quads are better for it.

    Where the curve bends sharply within a cell the midpoint on the curve can flatten the quads
    beside it (measured: the two circles at their coarsest size, θmax 139.2° → 135.0° next to
    their reflex corners); on the chord the polygon is convex and its quads keep their
    subdivision angles. Each midpoint is decided by the worst
    ``min(θ, 180° − θ)`` of the quads that use it (in place on ``xy``; ``vid``, ``plain`` from
    ``_chord_midpoints``)."""
    uses = np.isin(quads, vid)
    fq = np.flatnonzero(uses.any(axis=1))
    sub = quads[fq]

    def worst_per_midpoint(pos):
        ang = corner_angles(pos[sub])
        w = np.minimum(ang, 180.0 - ang).min(axis=1)
        out = np.full(len(pos), 90.0)
        np.minimum.at(out, sub[uses[fq]], np.repeat(w, uses[fq].sum(axis=1)))
        return out[vid]

    curved = worst_per_midpoint(xy)
    trial = xy.copy()
    trial[vid] = plain
    straight = worst_per_midpoint(trial)
    better = (straight > curved + 1e-9) & (curved < 45.0)
    xy[vid[better]] = plain[better]


def _non_convex(c: np.ndarray) -> np.ndarray:
    """``(F,) bool``: quads ``(F, 4, 2)`` with a corner that is not strictly convex and CCW."""
    e = np.roll(c, -1, axis=1) - c
    f = np.roll(e, -1, axis=1)
    turn = e[..., 0] * f[..., 1] - e[..., 1] * f[..., 0]
    scale = np.linalg.norm(e, axis=2) * np.linalg.norm(f, axis=2)
    return np.any(turn <= tol.MIN_SIN_ANGLE * scale, axis=1)
