"""Local refinement: zones of finer cells where the curves need them, and the transitions.

The paper refines the quadtree until every cut is resolved, and its constraint C1 (docs/design.md section 0) keeps
every midpoint-subdivided cell at one level, so its refinement is global along the boundary.
Here the cells of depth d (cell size s / 2**d) that hold an unresolved place are *refined*:
they, and the cells around them, are cut at depth d + 1 instead (``Zones``). Each depth is cut on
its own lattice, which nests in the finest one; where depth d meets depth d + 1 the two cuts
must conform, which takes three rules (docs/design.md section 6):

1. *Pinned corners.* The finer cut's corners on the zone's border are not repelled: a coarse
   lattice corner keeps the coarse cut's position, the middle M of a coarse side sits exactly
   between that side's two (moved) ends. The two cuts then see the same straight sides, so a
   curve crosses a border side at the same point in both (``transitions.matched_nodes`` gives them one key).
2. *Subdivided on both sides.* Every cell beside the border is subdivided, on either side
   (``CutZone.subdivided``), so every border side has subdivided polygons on both of its sides.
3. *Templates on the coarse quads.* On the coarse side, M is the midpoint node of the piece of
   the border side that holds it (``cut`` with ``CutZone.transition_sides``); on the fine side,
   the two fine pieces have their own midpoints, which would hang on the coarse quads. The two
   coarse quads that meet at M (``[v, M, c, m]`` and ``[v', m', c, M]``, with c the polygon's
   centre) are each split by the two-refinement template for two adjacent split sides (section 0):
   the border half-side at its fine midpoint, the shared edge M–c at its middle. Both quads then
   have two adjacent split sides (four where a quad has M on two sides), so no parity problem
   remains and the result is conforming (``transitions.py``). A cut quad is far from the
   square the template is drawn for, so each template's centre is placed where its pieces'
   worst angle is best, and the assembly holds the quads beside a border to
   the bounds the same quads keep elsewhere (``tolerances.transition_bounds``): where they miss
   them, the zone grows outwards, to where the curves are calmer.

Zones nest with a margin: every cell within two cells of a refined cell is itself at that depth
or deeper, so depths that are two apart never touch and the subdivided rings on either side of a
border never coincide.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import partial

import numpy as np
import shapely

from . import tolerances as tol
from .assemble import Refined, finish
from .bands import bands_of
from .conflicts import Attempt, Conflict, Reason
from .curves import Curves
from .geometry import corner_angles
from .keys import cell_keys, cells_around, dilate, grid_key, key_cells, pack
from .level import LevelCut, LevelPart, MeshJob, cut_depths, straddles_border
from .mesh import CUT, DEFORMED, TRANSITION
from .options import estimated_quads
from .quadtree import Grid
from .repel import CornerPositions, curve_clearance

log = logging.getLogger(__name__)

#: Cells within this many cells of a refined cell are refined with it (a refined place is
#: resolved with some room around it), and the margin that keeps zones nested.
ZONE_RING = 2

#: Rounds of zone refinement (each recuts the depths that changed) before whole bands refine
#: instead: a place zones resolve takes 2-4 (one per halving, one or two to widen a border).
LOCAL_ROUNDS = 12

#: A zone whose border does not work out somewhere grows this many coarse cells outwards there.
WIDEN_RING = 2

#: Refining for quads outside the angle bound stops after this many rounds in a row that leave
#: no fewer of them (a halving can add a few misses on the way to removing them: 8 -> 10 -> 0
#: on a hole near its outline with tilt). Bands, whose rounds double a whole band's quads,
#: refine for them only while each round at least halves them (``bands.mesh_by_bands``).
STALE_ROUNDS = 2


@dataclass(frozen=True)
class ZonePolicy:
    """What refines in zones with one quality variant: the conflict ``reasons`` zones handle
    (any other goes to bands), and whether a kept vertex whose Fig. 6 block would straddle a
    zone border is demoted there (``demote_at_borders``, carried by chords) instead of the
    zone growing over its block."""

    reasons: tuple[Reason, ...]
    demote_at_borders: bool


#: The paper variant refines every conflict kind in zones (issue 16 item 1): its bound at a
#: demoted vertex is the cut quads' own, which the angle check holds (``angle_misses``), so a
#: border may pass between two kept vertices' blocks; growing the zone over each block it met
#: made zones percolate along shorelines with a corner every two cells, and bands refine
#: whole shorelines. The tilt variant keeps [45°, 135°] at every corner, which a chord through
#: a demoted corner does not (the text at 1/50 with tilt: 7 quads out of it instead of 0), so
#: it keeps its corners and its zones only for narrow places — two curve pieces closer than a
#: cell, loops smaller than one — and its angle misses (docs/design.md section 6a).
ZONE_POLICY = {
    "paper": ZonePolicy(tuple(Reason), demote_at_borders=True),
    "tilt": ZonePolicy(
        (Reason.CLOSE_CURVES, Reason.LOOP_IN_CELL, Reason.ANGLE_BOUND), demote_at_borders=False
    ),
}

_SIDES = ((0, -1), (1, 0), (0, 1), (-1, 0))  # S, E, N, W neighbours


def _dilated(keys: np.ndarray, ring: int) -> np.ndarray:
    """Keys of every cell within ``ring`` (Chebyshev) of the cells ``keys``."""
    if len(keys) == 0:
        return keys
    return dilate(key_cells(keys), ring, np.iinfo(np.int32).max)


@dataclass(frozen=True)
class CutZone:
    """What the cut at one depth may do (``cut.cut``'s ``zone``).

    ``allowed(cells (k, 2)) -> (k,) bool``: the cells this depth meshes; ``subdivided``: keys
    of cells it subdivides even when they are neither cut nor deformed (beside a border);
    ``transition_sides``: doubled-lattice keys of its sides with finer cells across.
    """

    allowed: Callable[[np.ndarray], np.ndarray]
    subdivided: np.ndarray
    transition_sides: np.ndarray


@dataclass(frozen=True)
class Zones:
    """``refined[d]``: sorted keys of the depth-d cells that are cut at depth d + 1 instead."""

    refined: tuple = ()

    @property
    def depths(self) -> int:
        return len(self.refined) + 1

    def refined_at(self, d: int) -> np.ndarray:
        """Sorted keys of the depth-d cells cut at depth d + 1 (none past the finest)."""
        return self.refined[d] if d < len(self.refined) else np.zeros(0, np.int64)

    def signature(self, d: int) -> tuple:
        """What the cut at depth d depends on, besides the coarser depths' cuts."""
        above = self.refined_at(d - 1).tobytes() if d else b""
        return (above, self.refined_at(d).tobytes())

    def in_region(self, d: int, cells: np.ndarray) -> np.ndarray:
        """``(k,) bool``: depth-d cells inside the area meshed at depth d or deeper."""
        cells = np.asarray(cells, np.int64).reshape(-1, 2)
        if d == 0:
            return np.ones(len(cells), bool)
        return np.isin(pack(cells[:, 0] >> 1, cells[:, 1] >> 1), self.refined_at(d - 1))

    def active(self, d: int, cells: np.ndarray) -> np.ndarray:
        """``(k,) bool``: depth-d cells meshed at depth d."""
        cells = np.asarray(cells, np.int64).reshape(-1, 2)
        return self.in_region(d, cells) & ~np.isin(cell_keys(cells), self.refined_at(d))

    def depth_at(self, cells_finest: np.ndarray, finest: int) -> np.ndarray:
        """``(k,)``: the depth that meshes each finest-depth cell."""
        cells_finest = np.asarray(cells_finest, np.int64).reshape(-1, 2)
        out = np.zeros(len(cells_finest), np.int64)
        for d in range(1, min(self.depths, finest + 1)):
            shift = finest - d
            here = self.in_region(d, cells_finest >> shift)
            out[here] = d
        return out

    def cut_zone(self, d: int) -> CutZone:
        refined = self.refined_at(d)
        subdivided, sides = [], []
        # Outer ring: this depth's cells beside its refined cells, and the sides between.
        rc = key_cells(refined)
        for ox, oy in _SIDES:
            nb = rc + (ox, oy)
            ok = self.active(d, nb)
            subdivided.append(cell_keys(nb[ok]))
            x2, y2 = 2 * rc[ok, 0] + 1 + ox, 2 * rc[ok, 1] + 1 + oy
            sides.append(grid_key(x2, y2))
        # Inner ring: this depth's cells beside the coarser depth's cells.
        if d >= 1:
            inner = self._border_cells(d)
            subdivided.append(cell_keys(inner[self.active(d, inner)]))

        def allowed(cells, d=d):
            return self.active(d, cells)

        return CutZone(
            allowed=allowed,
            subdivided=(
                np.unique(np.concatenate(subdivided)) if subdivided else np.zeros(0, np.int64)
            ),
            transition_sides=np.unique(np.concatenate(sides)) if sides else np.zeros(0, np.int64),
        )

    def _border_cells(self, d: int) -> np.ndarray:
        """``(k, 2)``: depth-d cells of the region beside a cell outside it."""
        parents = key_cells(self.refined_at(d - 1))
        kids = np.concatenate([2 * parents + (a, b) for a in (0, 1) for b in (0, 1)])
        border = np.zeros(len(kids), bool)
        for ox, oy in _SIDES:
            border |= ~self.in_region(d, kids + (ox, oy))
        return kids[border]

    def border_corners(self, d: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The depth-d lattice corners on the border with depth d − 1: ``(k, 2)`` corners and,
        per corner, the two depth-(d − 1) lattice corners whose middle it is (the same one
        twice for a coarse corner)."""
        rc = key_cells(self.refined_at(d - 1))
        ends_a, ends_b = [], []
        for ox, oy in _SIDES:
            nb = rc + (ox, oy)
            out = ~np.isin(cell_keys(nb), self.refined_at(d - 1))
            c = rc[out]
            # The side of c facing (ox, oy), as its two lattice corners.
            if (ox, oy) == (0, -1):
                a, b = c, c + (1, 0)
            elif (ox, oy) == (1, 0):
                a, b = c + (1, 0), c + (1, 1)
            elif (ox, oy) == (0, 1):
                a, b = c + (0, 1), c + (1, 1)
            else:
                a, b = c, c + (0, 1)
            ends_a.append(a)
            ends_b.append(b)
        a = np.concatenate(ends_a)
        b = np.concatenate(ends_b)
        corner = np.concatenate([2 * a, a + b, 2 * b])
        pa = np.concatenate([a, a, b])
        pb = np.concatenate([a, b, b])
        _, first = np.unique(cell_keys(corner), return_index=True)
        return corner[first], pa[first], pb[first]

    def refine(self, d: int, cells: np.ndarray, ring: int = ZONE_RING) -> Zones:
        """Zones with the depth-d ``cells (k, 2)`` and the cells within ``ring`` of them
        refined."""
        cells = np.asarray(cells, np.int64).reshape(-1, 2)
        add = _dilated(cell_keys(cells), ring)
        add = add[self.active(d, key_cells(add))]
        refined = [*self.refined] + [np.zeros(0, np.int64)] * (d + 1 - len(self.refined))
        refined[d] = np.union1d(refined[d], add)
        # Nesting: every cell within ZONE_RING of a refined cell is in the region of its depth.
        for e in range(len(refined) - 1, 0, -1):
            need = key_cells(_dilated(refined[e], ZONE_RING))
            refined[e - 1] = np.union1d(refined[e - 1], cell_keys(need >> 1))
        while refined and len(refined[-1]) == 0:
            refined.pop()
        return Zones(tuple(refined))

    def same_as(self, other: Zones) -> bool:
        """Whether ``other`` refines the same cells."""
        return len(self.refined) == len(other.refined) and all(
            np.array_equal(a, b) for a, b in zip(self.refined, other.refined)
        )

    def near_border(self, d: int, cells: np.ndarray) -> np.ndarray:
        """``(k,) bool``: depth-d cells within ZONE_RING cells of the coarser depth's cells."""
        cells = np.asarray(cells, np.int64).reshape(-1, 2)
        if d == 0:
            return np.zeros(len(cells), bool)
        around = cells_around(cells, ZONE_RING)
        inside = self.in_region(d, around).reshape(len(cells), (2 * ZONE_RING + 1) ** 2)
        return ~inside.all(axis=1)


@dataclass(frozen=True)
class ZoneScope:
    """What one depth cuts with zones: the cells ``zones`` meshes at it; ``coarser`` is the
    cut of the depth above (None at depth 0), whose border corners this one keeps."""

    zones: Zones
    coarser: LevelCut | None

    def part(self, job: MeshJob, grid: Grid, d: int) -> LevelPart:
        """Depth d's curves and cells: the curves in its zone, the kept vertices and points in
        its cells; a closed chain is a loop inside one cell only if it starts in one of them
        (otherwise another depth meshes it); curves may leave into another depth's cells."""
        curves, s = job.curves, grid.size
        zone = self.zones.cut_zone(d)
        if d == 0:
            near = np.arange(len(curves.starts))
        else:  # only the curves in the finer zone
            zc = key_cells(self.zones.refined[d - 1])
            lo = job.base.origin + zc * (2.0 * s)
            boxes = shapely.box(lo[:, 0], lo[:, 1], lo[:, 0] + 2.0 * s, lo[:, 1] + 2.0 * s)
            near = np.unique(job.tree.query(boxes, predicate="dwithin", distance=s)[1])
        on_seg = np.zeros(len(curves.starts), bool)
        on_seg[near] = True
        cells = job.near_cells(grid, on_seg)
        cells = cells[zone.allowed(cells)]
        kept = job.kept(s).copy()
        kept[kept] = zone.allowed(grid.cell_of(curves.xy[kept]))
        kept[demoted_at_borders(job, self.zones, d)] = False
        points = np.reshape(job.dom.points, (-1, 2))
        points = points[zone.allowed(grid.cell_of(points))] if len(points) else points
        chains = zone.allowed(grid.cell_of(curves.xy[curves.first_vertex]))
        return LevelPart(cells, kept, points, chains, curves.xy[curves.tip], None, zone)

    def border_pins(self, d: int) -> tuple[np.ndarray, np.ndarray]:
        """The corners of depth d on its border with depth d − 1 and where they stay: a coarse
        lattice corner where the coarser cut put it, a coarse side's middle exactly between
        that side's ends (rule 1)."""
        if d == 0:
            return np.zeros(0, np.int64), np.zeros((0, 2))
        corner, a, b = self.zones.border_corners(d)
        at = CornerPositions(self.coarser.grid, self.coarser.moved)
        return pack(corner[:, 0], corner[:, 1]), (at(a) + at(b)) / 2.0


def mesh_by_zones(
    job: MeshJob, first: Attempt, failure: Attempt, best: Refined | None = None
) -> Refined | None:
    """Refine zones around the places ``failure`` names until every depth is cut, the
    transitions keep their angles and the cut quads keep the variant's bound
    (``angle_misses``), in either quality variant. None where zones do not pay off (logged):
    another kind of conflict (``ZONE_POLICY``), a zone over ``ZONE_SHARE`` of its band, more
    than ``LOCAL_ROUNDS`` rounds, or a place refining does not change; whole bands refine
    instead.

    A mesh that only misses the angle bound somewhere is kept (``best``: the unrefined one to
    start with, whose misses ``failure`` names): where zones cannot do better, it is the
    answer, never a refusal. Refining for misses goes on until ``STALE_ROUNDS`` rounds in a row
    leave no fewer of them (a miss that halvings do not remove is not the cells' size: two
    curves meeting at a small angle just outside a kept vertex's block, say)."""
    reasons = ZONE_POLICY[job.settings.quality].reasons
    if not all(c.reason in reasons for c in failure.conflicts):
        return best or _use_bands(f"{failure.reason} (not a place zones refine)")
    misses = len(failure.places()) if best is not None else math.inf
    zones = Zones()
    cuts = {0: ((zones.signature(0), id(None)), first)}
    levels = [first.value] if first.ok else []
    stale = 0
    for _round in range(LOCAL_ROUNDS):
        zones = refined_zones(job, zones, failure)
        if zones is None:
            return best
        zones = widened_before_cutting(job, zones, levels)

        def plan(d, levels, zones=zones):
            coarser = levels[-1] if levels else None
            return (zones.signature(d), id(coarser)), ZoneScope(zones, coarser)

        levels, failure = cut_depths(job, cuts, range(zones.depths), plan)
        if failure is None:
            result = finish(job, levels, zones)
            if not result.ok:
                failure = result
                continue
            failure = angle_misses(job, result.value)
            left = 0 if failure.ok else len(failure.places())
            if left >= misses:
                stale += 1
                log.info("refining leaves %d quads outside the angle bound, not fewer", left)
                if stale >= STALE_ROUNDS:
                    return best
                continue
            stale = 0
            finest = zones.depths - 1
            best = Refined(
                result.value,
                "zones",
                finest,
                job.base.size / 2.0**finest,
                refined_length(job.base, zones, job.curves),
            )
            misses = left
            if failure.ok:
                return best
    return best or _use_bands(f"not resolved after {LOCAL_ROUNDS} rounds of zones")


def angle_misses(job: MeshJob, mesh) -> Attempt[None]:
    """The quads outside the variant's bound where refining can bring them in: an
    ``ANGLE_BOUND`` conflict at their centres, so that the cells there refine (zones), as
    they would for a conflict.

    - Paper variant: the cut and transition quads outside its cut-corner bound (docs/design.md
      section 0). Such a quad is resolved by the cut but the curve bends too tightly through
      it for the size, or a crossing falls a sliver from a kept corner (a halving moves it to
      another fraction of the cell): the blocks of cells that kept corners split are looked
      at too, although the paper gives them no bound (docs/angle-bound.md).
    - Tilt variant: every quad not from a template outside [45°, 135°] after smoothing,
      the split blocks included (a kept corner's spokes, placed for their quads' angles, and a
      crossing or another corner a fraction of a cell from it).

    In both, a quad's angle that fills an input corner below the bound on its own (both its
    edges on the curves) is that corner's own angle, which no refinement changes: it is left."""
    if mesh.origin is None:
        return Attempt.made(None)
    quality = job.settings.quality
    lo, hi = tol.transition_bounds(job.settings.delta, quality)[CUT]
    looked = (mesh.origin == CUT) | (mesh.origin == TRANSITION)
    if quality == "tilt":
        looked |= mesh.origin == DEFORMED
    corners = mesh.vertices[mesh.quads[looked]]
    ang = corner_angles(corners)
    out = (ang < lo - 1e-9) | (ang > hi + 1e-9)
    out[out] &= ~_fills_an_input_corner(job, corners, out, ang < lo - 1e-9)
    centre = corners[out.any(axis=1)].mean(axis=1)
    if len(centre) == 0:
        return Attempt.made(None)
    return Attempt.failed(Conflict(Reason.ANGLE_BOUND, centre))


def _fills_an_input_corner(job: MeshJob, corners, out, acute) -> np.ndarray:
    """For the quad corners ``out (k, 4) bool`` of ``corners (k, 4, 2)``: which are ``acute``
    and have both of their edges on the input curves (within ``ON_INPUT_CURVE`` of the
    extent), in ``out``'s order."""
    quad, at = np.nonzero(out)
    here = corners[quad, at]
    after = corners[quad, (at + 1) % 4]
    before = corners[quad, (at - 1) % 4]
    mids = np.concatenate([(here + after) / 2, (here + before) / 2])
    reach = tol.ON_INPUT_CURVE * job.dom.extent
    hit = np.zeros(len(mids), bool)
    hit[job.tree.query(shapely.points(mids), predicate="dwithin", distance=reach)[0]] = True
    on_curves = hit[: len(quad)] & hit[len(quad) :]
    return acute[quad, at] & on_curves


def _use_bands(why: str) -> None:
    log.info("refining whole bands: %s", why)
    return None


def refined_zones(job: MeshJob, zones: Zones, failure: Attempt) -> Zones | None:
    """``zones`` with the places of ``failure`` refined: the cells around them, and
    ``ZONE_RING`` more, one halving deeper.

    A conflict within ``ZONE_RING`` cells of a coarser depth is a transition that did not work
    out there: the zone grows outwards instead of going deeper. None (bands instead, which
    report a refusal) where a zone would cover more than ``ZONE_SHARE`` of its band's cells
    (its borders would cost more than it saves), where refining changes nothing, or past
    ``min_size`` or ``max_elements``."""
    base, curves = job.base, job.curves
    reason, where = failure.reason, failure.first_place
    at, at_depth = failure.places(), failure.depth
    if at_depth is None:
        finest = zones.depths - 1
        depth_of = zones.depth_at(base.halved(finest).cell_of(at), finest)
        at_depth = int(depth_of.max())
        at = at[depth_of == at_depth]
    cells = base.halved(at_depth).cell_of(at)
    border = zones.near_border(at_depth, cells)
    deeper = grown_at(zones, at_depth, cells)
    fix = at_depth - 1 if border.any() else at_depth
    fix_grid = base.halved(fix)
    if zone_share(job, deeper, fix, at) > tol.ZONE_SHARE:
        return _use_bands(f"a zone would cover most of its band at size {fix_grid.size:.6g}")
    if deeper.same_as(zones):
        return _use_bands(f"refining does not change the cells near {where} ({reason})")
    finest = deeper.depths - 1
    length = np.linalg.norm(curves.ends - curves.starts, axis=1)
    seg_depth = segment_depths(base, deeper, curves)
    finer = estimated_quads(job.dom, base.size, float((length * 2.0**seg_depth).sum()))
    settings = job.settings
    if finer > settings.max_elements or base.size / 2.0**finest < settings.min_size * (1.0 - 1e-12):
        return _use_bands("past min_size or max_elements")
    log.info(
        "not resolved at size %.6g near %s (%s); %s",
        base.size / 2.0**at_depth,
        where,
        reason,
        "refining there" if (~border).any() else "widening the finer zone there",
    )
    return deeper


def grown_at(zones: Zones, d: int, cells: np.ndarray) -> Zones:
    """``zones`` refined at the depth-``d`` ``cells``: one halving deeper there, or, within
    ``ZONE_RING`` of a coarser depth (a border that does not work out), ``WIDEN_RING`` coarse
    cells outwards."""
    border = zones.near_border(d, cells)
    grown = zones.refine(d, cells[~border]) if (~border).any() else zones
    if border.any():
        grown = grown.refine(d - 1, cells[border] >> 1, WIDEN_RING)
    return grown


def widened_before_cutting(job: MeshJob, zones: Zones, levels, rounds: int = 64) -> Zones:
    """``zones`` grown where the next cut would fail at a border for reasons known before
    cutting; each such place would otherwise cost a round that recuts every depth.

    - A border corner stays where the coarser cut put it (rule 1), so a border that a curve
      crosses near a coarse side's middle cannot be cut (``BORDER_CORNER``): predicted from
      the coarser depths' corners as this round cut them.
    - A sharp corner or point splits the block of cells around it (Fig. 6), which must lie at
      one depth (``CORNER_AT_BORDER``): a neck whose ends are sharp corners would otherwise
      take one round per halving. With the paper variant only junctions and points on a curve
      count: its other kept vertices there are demoted instead (``demoted_at_borders``)."""
    base, tree = job.base, job.tree
    points = np.reshape(job.dom.points, (-1, 2))
    for _ in range(rounds):
        grown = zones
        for e in range(1, min(zones.depths, len(levels) + 1)):
            _, xy = ZoneScope(grown, levels[e - 1]).border_pins(e)
            if len(xy) == 0:
                continue
            fine = base.halved(e)
            crowded = curve_clearance(tree, xy) < tol.MIN_CORNER_CLEARANCE * fine.size
            if crowded.any():
                grown = grown.refine(e - 1, fine.cell_of(xy[crowded]) >> 1)
        for e in range(grown.depths):
            grid = base.halved(e)
            kept = job.kept(grid.size)
            if ZONE_POLICY[job.settings.quality].demote_at_borders:
                kept = kept & job.curves.fixed
            block = grid.cell_of(np.concatenate([job.curves.xy[kept], points]))
            block = block[grown.active(e, block)]
            split = straddles_border(partial(grown.active, e), block)
            if split.any():
                grown = grown_at(grown, e, block[split])
        if grown.same_as(zones):
            break
        zones = grown
    return zones


def demoted_at_borders(job: MeshJob, zones: Zones, d: int) -> np.ndarray:
    """With the paper variant (``ZONE_POLICY``): indices of the vertices kept at depth ``d``'s
    size, in its cells, whose Fig. 6 block would straddle a border of ``zones``: they are not
    corners at this depth but carried by chords, like the other detail below the cell
    (docs/design.md section 5c). A border can then pass between two kept vertices' blocks,
    where growing the zone over each block it meets made it percolate along a shoreline with
    a corner every two cells (Skye's first zone of 75 cells grew to 2,021). Junctions and
    points on a curve are never demoted: the zone grows over their blocks
    (``widened_before_cutting``)."""
    if not zones.refined or not ZONE_POLICY[job.settings.quality].demote_at_borders:
        return np.zeros(0, np.int64)
    grid = job.base.halved(d)
    curves = job.curves
    idx = np.flatnonzero(job.kept(grid.size) & ~curves.fixed)
    block = grid.cell_of(curves.xy[idx])
    mine = zones.active(d, block)
    idx, block = idx[mine], block[mine]
    return idx[straddles_border(partial(zones.active, d), block)]


def zone_share(job: MeshJob, zones: Zones, d: int, at: np.ndarray) -> float:
    """The share of the curve length of the bands (items closer than ``BAND_GAP`` cells at
    depth ``d``) that hold the points ``at`` that ``zones`` mesh deeper than ``d``."""
    bands = bands_of(job)
    gap = tol.BAND_GAP * job.base.halved(d).size
    items = job.memo.get(
        ("band", gap, at.tobytes()), lambda: bands.band_of(np.ones(bands.n, bool), at, gap)
    )
    curves = job.curves
    depth = segment_depths(job.base, zones, curves)
    here = items[: bands.n_chains][curves.chain]
    length = np.linalg.norm(curves.ends - curves.starts, axis=1)
    total = float(length[here].sum())
    return float(length[here & (depth > d)].sum()) / total if total > 0 else 0.0


def segment_depths(base: Grid, zones: Zones, curves: Curves) -> np.ndarray:
    """``(m,)``: the depth that meshes the middle of each curve segment."""
    finest = zones.depths - 1
    mid = (curves.starts + curves.ends) / 2
    return zones.depth_at(base.halved(finest).cell_of(mid), finest)


def refined_length(base: Grid, zones: Zones, curves: Curves) -> float:
    """Length of the curves meshed finer than the requested size."""
    if zones.depths == 1:
        return 0.0
    length = np.linalg.norm(curves.ends - curves.starts, axis=1)
    return float(length[segment_depths(base, zones, curves) > 0].sum())
