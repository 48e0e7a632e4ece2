"""The zones' map: which cells each depth meshes, and what its cut must do at a border.

The paper refines the quadtree until every cut is resolved, and its constraint C1 (docs/design.md
section 0) keeps every midpoint-subdivided cell at one level, so its refinement is global along
the boundary. Here the cells of depth d (cell size s / 2**d) that hold an unresolved place are
*refined*: they, and the cells around them, are cut at depth d + 1 instead (``Zones``). Each
depth is cut on its own lattice, which nests in the finest one; where depth d meets depth d + 1
the two cuts must conform, which takes three rules (docs/design.md section 6a):

1. *Pinned corners.* The finer cut's corners on the zone's border are not repelled: a coarse
   lattice corner keeps the coarse cut's position, the middle M of a coarse side sits exactly
   between that side's two (moved) ends (``ZoneScope.border_pins``). The two cuts then see the
   same straight sides, so a curve crosses a border side at the same point in both
   (``transitions.matched_nodes`` gives them one key).
2. *Subdivided on both sides.* Every cell beside the border is subdivided, on either side
   (``CutZone.subdivided``), so every border side has subdivided polygons on both of its sides.
3. *Templates on the coarse quads.* On the coarse side, M is the midpoint node of the piece of
   the border side that holds it (``cut`` with ``CutZone.transition_sides``); the two coarse
   quads that meet at M are split by the two-refinement template for two adjacent split sides
   (paper section 2.5, ``transitions.py``).

Zones nest with a margin: every cell within ``ZONE_RING`` cells of a refined cell is itself at
that depth or deeper, so depths that are two apart never touch and the subdivided rings on
either side of a border never coincide. A kept vertex whose Fig. 6 block a border would cut
through is demoted at that depth (``demoted_at_borders``): any with the paper variant, a kink
turning less than ``DEMOTABLE_TURN`` with tilt.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import partial

import numpy as np

from . import tolerances as tol
from .conflicts import Reason
from .cut import SPLIT_REACH, straddles_border
from .keys import KeyTable, cell_keys, cells_around, dilate, grid_key, key_cells, pack
from .level import LevelCut, LevelPart, MeshJob
from .quadtree import Grid
from .repel import CornerPositions

#: Cells within this many cells of a refined cell are refined with it (a refined place is
#: resolved with some room around it), and the margin that keeps zones nested.
ZONE_RING = 2


@dataclass(frozen=True)
class ZonePolicy:
    """What refines in zones with one quality variant: the conflict ``reasons`` zones handle
    (any other goes to bands), which kept vertices whose Fig. 6 block would straddle a zone
    border are demoted there (carried by chords) instead of the zone growing over their block
    — those turning by less than ``demote_below`` degrees at the cell's scale (inf: all but
    junctions and input points) —, the ``block_reach`` of that block (the cells within it of
    the vertex's cell), the ``rounds`` of zone refinement (each cuts again the depths that
    changed) before whole bands refine instead, and of those the ``miss_rounds`` after the
    first mesh, which refine for its angle misses (``zones.angle_misses``)."""

    reasons: tuple[Reason, ...]
    demote_below: float
    block_reach: int
    rounds: int
    miss_rounds: int


#: Both variants refine every conflict kind in zones (issues 15 item 2 and 16 item 1). The
#: paper variant's bound at a demoted vertex is the cut quads' own, which the angle check
#: holds (``angle_misses``), so a border may pass between two kept vertices' blocks; growing
#: the zone over each block it met made zones percolate along shorelines with a corner every
#: two cells. The tilt variant keeps [45°, 135°] at every corner, which a chord through a
#: demoted corner does not (the text at 1/50: 7 quads out of it instead of 0), so it demotes
#: only kinks (``DEMOTABLE_TURN``: a shoreline's, not a glyph's corners; without, its zones on
#: Skye at extent / 80 grew into bands, 565,754 quads) and its zones grow over the other
#: blocks they meet, as far as its split reaches (one
#: cell around the star's: ``cut.SPLIT_REACH``; with two, every cell the split could reach
#: wherever repelling moves the star, a zone on text grew from corner to corner over the
#: word and went to bands). The paper variant keeps the wider block (``block_reach``) for
#: its demotion: demoting only where the split itself would straddle a border kept the
#: corners of a headland a cell from a border whose tip then dipped across it, and neither
#: depth meshed the tip (Hispaniola at extent / 80; docs/design.md section 6a).
#: Rounds: a place zones resolve takes 2-4 (one per halving, one or two to widen a border);
#: with every kind in zones each border finds the places of its own (an excursion, a border
#: corner, a transition's angle) and a real shoreline takes 13-30 rounds (Skye and Hispaniola
#: at extent / 80 to / 320), which 12 cut short into bands. The tilt variant takes 40 too
#: (with 12, Hispaniola at extent / 80 and / 160 ran out before its first mesh and went to
#: bands, 1,533,296 quads), but only 12 once it has a mesh (``miss_rounds``): those rounds
#: chase angle misses, and with 40 of them a random polygon arrangement went from 6,843 quads
#: to 33,459.
ZONE_POLICY = {
    "paper": ZonePolicy(
        tuple(Reason), demote_below=math.inf, block_reach=2, rounds=40, miss_rounds=40
    ),
    "tilt": ZonePolicy(
        tuple(Reason),
        demote_below=tol.DEMOTABLE_TURN,
        block_reach=SPLIT_REACH,
        rounds=40,
        miss_rounds=12,
    ),
}

_SIDES = ((0, -1), (1, 0), (0, 1), (-1, 0))  # S, E, N, W neighbours


def _is_refined(refined: np.ndarray, keys: np.ndarray) -> np.ndarray:
    """``(k,) bool``: which cell ``keys`` are in ``refined`` (sorted, as ``Zones`` keeps it):
    a binary search, where ``np.isin`` sorts both on every call (zones are asked thousands
    of times a round)."""
    return KeyTable.of_sorted(refined).contains(keys)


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
        return _is_refined(self.refined_at(d - 1), pack(cells[:, 0] >> 1, cells[:, 1] >> 1))

    def active(self, d: int, cells: np.ndarray) -> np.ndarray:
        """``(k,) bool``: depth-d cells meshed at depth d."""
        cells = np.asarray(cells, np.int64).reshape(-1, 2)
        return self.in_region(d, cells) & ~_is_refined(self.refined_at(d), cell_keys(cells))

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
            out = ~_is_refined(self.refined_at(d - 1), cell_keys(nb))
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
            cells = job.near_cells(grid, np.ones(len(curves.starts), bool))
        else:  # only the curves in the finer zone
            lo = job.base.origin + key_cells(self.zones.refined[d - 1]) * (2.0 * s)
            cells = job.cells_near_boxes(grid, lo, lo + 2.0 * s)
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


def demoted_at_borders(job: MeshJob, zones: Zones, d: int) -> np.ndarray:
    """Indices of the vertices kept at depth ``d``'s size, in its cells, that the variant
    demotes (``ZonePolicy.demote_below``) and whose Fig. 6 block would straddle a border of
    ``zones``: they are not
    corners at this depth but carried by chords, like the other detail below the cell
    (docs/design.md section 5c). A border can then pass between two kept vertices' blocks,
    where growing the zone over each block it meets made it percolate along a shoreline with
    a corner every two cells (Skye's first zone of 75 cells grew to 2,021). Junctions and
    points on a curve are never demoted: the zone grows over their blocks
    (``widened_before_cutting``)."""
    below = ZONE_POLICY[job.settings.quality].demote_below
    if not zones.refined or below <= 0:
        return np.zeros(0, np.int64)
    grid = job.base.halved(d)
    curves = job.curves
    idx = np.flatnonzero(job.demotable(grid.size, below))
    block = grid.cell_of(curves.xy[idx])
    mine = zones.active(d, block)
    idx, block = idx[mine], block[mine]
    reach = ZONE_POLICY[job.settings.quality].block_reach
    return idx[straddles_border(partial(zones.active, d), block, reach)]
