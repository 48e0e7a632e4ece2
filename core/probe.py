"""Probes: a small window of cells cut on its own, to learn before a zone round what it would find.

With the paper variant a kept vertex whose Fig. 6 block a zone border would cut through is
demoted at that depth (``zonemap.demoted_at_borders``): chords carry it, as they carry all
detail below the cell. Where they cannot — the curve leaves its chord by most of a cell, dips
through a cell side, or comes too close to another piece once the corner is gone — the next
round's cut says so, the zone grows there, its new border demotes the next vertex, and so on,
one round (every depth whose part changed cut again) per vertex. On a seeded domain with
hanging curves that walk took the zone from 1,781 quads to 7,776 (session 18).

A *probe* asks first: the cells within ``PROBE_RING`` of the vertices to be demoted, cut as the
only part of that depth (``WindowScope``: no coarser depth and so no pinned border; the window's
edge is nobody's border) with those vertices demoted. A conflict within ``PROBE_NEAR`` cells of
one says it cannot be demoted (``undemotable``): the zone grows over its block before cutting,
as over a junction's (``zones.widened_before_cutting``). The window's edge is the probe's own
(curves leave it; kept vertices and points whose block it cuts through are carried by chords
there), so conflicts farther from the vertices do not count; a probe that fails only there says
nothing, and the rounds find out, as before. Each vertex is probed once per depth: the answer
does not depend on the zones.
"""

from __future__ import annotations

import numpy as np

from .conflicts import Attempt
from .cut import straddles_border
from .keys import KeyTable, cell_keys, dilate, key_cells
from .level import LevelPart, MeshJob, cut_level
from .quadtree import Grid
from .zonemap import ZONE_POLICY, CutZone

#: A probe cuts the cells within this many cells of the vertices it asks about: room for their
#: Fig. 6 blocks (two cells), away from the window's edge.
PROBE_RING = 3

#: A probe's conflict within this many cells of a vertex says it cannot be demoted.
PROBE_NEAR = 1.5


def undemotable(job: MeshJob, d: int, idx: np.ndarray) -> np.ndarray:
    """Of the vertices ``idx`` (kept at depth ``d``'s size, to be demoted at a border), those
    whose chords at depth d do not resolve the curve: a probe cut with them demoted has a
    conflict near them. Remembered per depth and vertex (the answer does not depend on the
    zones), so each vertex is probed once."""
    known: dict[int, bool] = job.memo.get(("undemotable", d), dict)
    fresh = np.array([i for i in idx.tolist() if i not in known], np.int64)
    if len(fresh):
        grid = job.base.halved(d)
        xy = job.curves.xy[fresh]
        got = cut_level(job, d, WindowScope(_window_around(grid, xy), fresh))
        bad = _near(got, xy, PROBE_NEAR * grid.size) if not got.ok else np.zeros(len(xy), bool)
        known.update(zip(fresh.tolist(), bad.tolist()))
    return np.array([i for i in idx.tolist() if known[i]], np.int64)


def _window_around(grid: Grid, at: np.ndarray) -> np.ndarray:
    """Sorted keys of the cells of ``grid`` within ``PROBE_RING`` of the points ``at``."""
    return dilate(grid.cell_of(at), PROBE_RING, np.iinfo(np.int32).max)


def _near(got: Attempt, at: np.ndarray, reach: float) -> np.ndarray:
    """``(k,) bool``: the points ``at`` within ``reach`` (Chebyshev) of one of ``got``'s
    conflicts."""
    where = got.places()
    gap = np.abs(at[:, None, :] - where[None, :, :]).max(axis=2)
    return (gap <= reach).any(axis=1)


class WindowScope:
    """The part of the curves in the ``window`` (sorted keys of cells of the depth it is cut
    at) as that depth's only part, without a border: nothing is pinned; the vertices
    ``demoted`` and the kept vertices and points whose Fig. 6 block the window's edge cuts
    through are carried by chords."""

    def __init__(self, window: np.ndarray, demoted: np.ndarray):
        self.window, self.demoted = window, demoted
        self._member = KeyTable.of_sorted(window)

    def allowed(self, cells: np.ndarray) -> np.ndarray:
        return self._member.contains(cell_keys(np.asarray(cells, np.int64).reshape(-1, 2)))

    def part(self, job: MeshJob, grid: Grid, d: int) -> LevelPart:
        curves, allowed = job.curves, self.allowed
        zone = CutZone(allowed, np.zeros(0, np.int64), np.zeros(0, np.int64))
        lo = grid.origin + key_cells(self.window) * grid.size
        cells = job.cells_near_boxes(grid, lo, lo + grid.size)
        kept = job.kept(grid.size).copy()
        kept[self.demoted] = False
        idx = np.flatnonzero(kept)
        block = grid.cell_of(curves.xy[idx])
        reach = ZONE_POLICY[job.settings.quality].block_reach
        kept[idx] = allowed(block) & ~straddles_border(allowed, block, reach)
        points = np.reshape(job.dom.points, (-1, 2))
        if len(points):
            block = grid.cell_of(points)
            points = points[allowed(block) & ~straddles_border(allowed, block, reach)]
        chains = allowed(grid.cell_of(curves.xy[curves.first_vertex]))
        return LevelPart(
            cells[allowed(cells)], kept, points, chains, curves.xy[curves.tip], None, zone
        )

    def border_pins(self, d: int) -> tuple[np.ndarray, np.ndarray]:
        return np.zeros(0, np.int64), np.zeros((0, 2))
