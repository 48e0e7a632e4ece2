"""Quadtree: a strongly balanced, graded quadtree on integer cell coordinates (paper 2.1).

Cells are addressed by integer coordinates in units of the finest cell (level 0, size ``s``):
a leaf ``(ix, iy, level)`` covers ``[ix, ix + 2**level] × [iy, iy + 2**level]`` in those units,
with ``ix`` and ``iy`` multiples of ``2**level``. Topology (neighbours, shared sides, midpoints)
therefore uses exact integer keys, never floats.

Construction is bottom-up and vectorised. ``split[k]`` is the set of level-``k`` cells that are
split. Level-1 cells holding a required level-0 cell are split; then, level by level, a level-k
cell is split when it holds a split cell **or a split cell's neighbour** within ``grading``
cells. Taking the 8-neighbourhood makes the tree *strongly* balanced (leaves that share even a
corner differ by at most one level, Fig. 3c): if a level-k cell is split, all eight level-k cells
around it exist, so every leaf touching its children has level ≤ k. A larger ``grading`` widens
each ring of equal-size cells, so cells grow more slowly away from the boundary.

``build_leveled`` takes required leaves at several levels (local refinement: each band of the
boundary at its own level) and reports the required cells that grading from finer ones split.

Invariant handed on: every required cell is a leaf, or reported; the leaves tile the root
square; the tree is strongly balanced.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .keys import dilate, pack, unpack


@dataclass(frozen=True)
class Grid:
    """Where the integer lattice sits: point ``(i, j)`` is at ``origin + (i, j) * size``.

    ``levels`` is the root level: the root square has ``2**levels`` finest cells a side.
    """

    origin: np.ndarray
    size: float
    levels: int

    @property
    def n(self) -> int:
        return 1 << self.levels

    def xy(self, ix, iy) -> np.ndarray:
        """``(k, 2) float64`` positions of integer lattice points (in finest units)."""
        return self.origin + np.column_stack([ix, iy]).astype(np.float64) * self.size

    def halved(self, times: int) -> Grid:
        """This grid with its cells halved ``times`` times: same origin, so the lattices nest
        (local refinement cuts each depth on its own lattice)."""
        return Grid(origin=self.origin, size=self.size / 2.0**times, levels=self.levels + times)

    def cell_of(self, xy: np.ndarray) -> np.ndarray:
        """``(k, 2) int64`` level-0 cells holding each point (floor of lattice coordinates)."""
        return np.floor((np.asarray(xy) - self.origin) / self.size).astype(np.int64)


def grid_for(bounds: tuple, size: float, margin_cells: int = 3) -> Grid:
    """The smallest power-of-two root square of cells ``size`` covering ``bounds`` plus a margin.

    The margin keeps every cell the geometry touches (and its repelled corners and buffer
    neighbours) strictly inside the root, so no meshed cell ever lies on the root's border.
    """
    x0, y0, x1, y1 = bounds
    span = max(x1 - x0, y1 - y0) / size + 2 * margin_cells
    levels = max(2, int(np.ceil(np.log2(max(span, 1.0)))))
    n = 1 << levels
    centre = np.array([(x0 + x1) / 2, (y0 + y1) / 2])
    origin = centre - (n / 2) * size
    return Grid(origin=origin, size=float(size), levels=levels)


@dataclass(frozen=True)
class Leaves:
    """Leaves of the quadtree: ``ix, iy`` lower-left corner (finest units), ``level``; ``(k,)``."""

    ix: np.ndarray
    iy: np.ndarray
    level: np.ndarray

    def __len__(self) -> int:
        return len(self.ix)

    @property
    def width(self) -> np.ndarray:
        return np.left_shift(np.int64(1), self.level.astype(np.int64))


def build(grid: Grid, required: np.ndarray, grading: int = 1) -> Leaves:
    """Build the strongly balanced tree whose level-0 leaves include every ``required`` cell.

    Parameters
    ----------
    grid : Grid
    required : (k, 2) int64
        Level-0 cells that must be leaves.
    grading : int
        Width, in cells of each level, of the ring of equal-size cells kept around finer ones;
        1 is the strong-balance minimum (fastest growth).
    """
    return build_leveled(grid, {0: required}, grading)[0]


def build_leveled(
    grid: Grid,
    required: dict[int, np.ndarray],
    grading: int = 1,
    at_most: dict[int, np.ndarray] | None = None,
) -> tuple[Leaves, dict[int, np.ndarray]]:
    """Build the strongly balanced tree with required leaves at several levels.

    ``required[k]`` are ``(m, 2)`` cells of level k, in units of that level's cells (cell
    ``(i, j)`` of level k has its lower-left corner at ``(i, j) * 2**k`` finest units). Each
    required cell's parent is split, so the cell exists; it is a leaf unless a finer required
    cell nearby forces it to split too (grading). ``at_most[k]``: level-k cells that exist
    too (their parents split) but may split further — the cells a largest size splits
    (``sizing.py``), which the grading rings then keep balanced. Returns the leaves and, per level, the keys of the
    required cells that were split (empty where every required cell is a leaf): the caller must
    resolve those (local refinement makes the coarser cells finer, ``pipeline``).
    """
    if grading < 1:
        raise ValueError("grading must be >= 1")
    want = {}
    for k, cells in required.items():
        cells = np.asarray(cells, dtype=np.int64).reshape(-1, 2)
        want[k] = np.unique(pack(cells[:, 0], cells[:, 1]))
    exist = dict(want)
    for k, cells in (at_most or {}).items():
        cells = np.asarray(cells, dtype=np.int64).reshape(-1, 2)
        keys = pack(cells[:, 0], cells[:, 1])
        exist[k] = np.union1d(exist[k], keys) if k in exist else np.unique(keys)
    split = {}
    for k in range(0, grid.levels):
        parts = []
        if k in exist:
            wx, wy = unpack(exist[k])
            parts.append(pack(wx // 2, wy // 2))
        if k >= 1 and len(split[k]):
            cx, cy = unpack(split[k])
            ring = dilate(np.column_stack([cx, cy]), grading, grid.n >> k)
            px, py = unpack(ring)
            parts.append(pack(px // 2, py // 2))
        split[k + 1] = np.unique(np.concatenate(parts)) if parts else np.zeros(0, np.int64)
    split[grid.levels] = np.array([0], dtype=np.int64)  # the root always splits
    split[0] = np.zeros(0, np.int64)  # level-0 cells never split
    unmet = {k: w[np.isin(w, split[k])] for k, w in want.items()}

    out_x, out_y, out_l = [], [], []
    for k in range(0, grid.levels):
        parents = split[k + 1]
        px, py = unpack(parents)
        cx = (px[:, None] * 2 + np.array([0, 1, 0, 1])[None, :]).ravel()
        cy = (py[:, None] * 2 + np.array([0, 0, 1, 1])[None, :]).ravel()
        ckeys = pack(cx, cy)
        if k >= 1:
            is_leaf = ~np.isin(ckeys, split[k], assume_unique=False)
            cx, cy = cx[is_leaf], cy[is_leaf]
        w = 1 << k
        out_x.append(cx * w)
        out_y.append(cy * w)
        out_l.append(np.full(len(cx), k, dtype=np.int64))
    leaves = Leaves(ix=np.concatenate(out_x), iy=np.concatenate(out_y), level=np.concatenate(out_l))
    return leaves, unmet
