"""Size control inside the domain: ``max_size`` and a size field, as the cells the quadtree must
split (paper 2.1's tree, made finer where the user asks).

The paper grades the tree: cells double away from the curves. A solver often needs more: an
upper bound on every cell (``max_size``), or sizes that vary over the domain — a refinement box,
a size growing with the distance to a feature (``size_field(xy) -> sizes``). Both become, level
by level from the root down, the cells that must split: a cell meeting the domain splits where
the smallest size asked at its sample points (``SAMPLES``) is below its width. Its children then exist, as required
cells would, but may split further (``quadtree.build_leveled``'s ``at_most``), and the grading
rings keep the tree strongly balanced around them. Sizes are never asked below the boundary
cell size ``size``: the curves' cells set the finest size (docs/simulation.md).

Along the curves, sizes come from the input (a curve's or a point's ``"size"``) and from the
curves' own bending (``size_from_curvature``, the paper's future work): both become halvings of
``size`` per chain of the arrangement (``item_depths``), which band refinement cuts.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import shapely

from . import tolerances as tol
from .geometry import cross2
from .quadtree import Grid

#: The size field is sampled on this many points a side of each cell (corners included): the
#: smallest size among them decides whether the cell splits, so a refinement box narrower than
#: a quarter of a cell can be missed at that level (give such a box as a field that grows away
#: from it, as a distance does).
SAMPLES = 5

#: A boundary edge is about this fraction of its cell's width (measured on circles at every
#: size: 0.39-0.44; the cut's chords are half-sides of subdivided cells, which a curve crosses
#: at every angle): ``size_from_curvature`` turns elements per turn into cell sizes with it.
EDGE_PER_CELL = 0.41

#: Without a ``min_size``, curvature asks at most this many times finer than ``size``.
CURVATURE_DEPTH = 64

if TYPE_CHECKING:
    from .level import MeshJob


def split_cells(job: MeshJob, grid: Grid) -> dict[int, np.ndarray]:
    """``{level: (k, 2) cells}`` of ``grid``'s tree (finest units) that must exist because a
    coarser cell is wider than the size asked there; empty without ``max_size`` or a field."""
    settings = job.settings
    if settings.max_size is None and settings.size_field is None:
        return {}
    domain = job.dom.region  # the meshed area, prepared by validation
    floor = settings.size * (1.0 - 1e-9)
    exist, cells = {}, np.array([[0, 0], [1, 0], [0, 1], [1, 1]], np.int64)
    for level in range(grid.levels - 1, 0, -1):
        width = grid.size * 2.0**level
        if width <= floor:
            break
        lo = grid.origin + cells * width
        cells = cells[shapely.intersects(shapely.box(*lo.T, *(lo + width).T), domain)]
        asked = asked_sizes(settings, _samples(grid.origin + cells * width, width))
        asked = asked.reshape(len(cells), -1).min(axis=1)
        split = cells[np.maximum(asked, settings.size) < width * (1.0 - 1e-9)]
        if len(split) == 0:
            break
        cells = (2 * split[:, None, :] + np.array([[0, 0], [1, 0], [0, 1], [1, 1]])).reshape(-1, 2)
        exist[level - 1] = cells
    return exist


def _samples(lower_left: np.ndarray, width: float) -> np.ndarray:
    """``(k * SAMPLES², 2)``: each cell's points on a SAMPLES × SAMPLES grid, corners included."""
    t = np.linspace(0.0, 1.0, SAMPLES)
    offsets = np.stack(np.meshgrid(t, t, indexing="ij"), axis=-1).reshape(-1, 2) * width
    return (lower_left[:, None, :] + offsets[None, :, :]).reshape(-1, 2)


def asked_sizes(settings, xy: np.ndarray) -> np.ndarray:
    """``(k,)``: the largest cell size asked at each point."""
    asked = np.full(len(xy), np.inf)
    if settings.max_size is not None:
        asked[:] = settings.max_size
    if settings.size_field is not None and len(xy):
        field = np.asarray(settings.size_field(xy), np.float64).reshape(-1)
        if field.shape != (len(xy),) or not np.isfinite(field).all() or (field <= 0).any():
            from .errors import InvalidOptionError

            raise InvalidOptionError(
                "size_field must return one positive, finite size per point: given "
                f"{len(xy)} points it returned {field.shape[0]} values"
                + ("" if field.shape != (len(xy),) else ", not all positive and finite")
            )
        asked = np.minimum(asked, field)
    return asked


def size_hints(curves, points: np.ndarray, point_sizes: np.ndarray) -> tuple:
    """``(geometry, size)`` for every input curve and point given a size, as shapely geometry:
    the arrangement nodes and splits the curves, so its chains find their size by where they
    lie (``item_depths``)."""
    hints = []
    for c in curves:
        if c.size is not None:
            ring = np.vstack([c.points, c.points[:1]]) if c.closed else c.points
            hints.append((shapely.linestrings(ring), c.size))
    for xy, size in zip(points, point_sizes):
        if np.isfinite(size):
            hints.append((shapely.points(xy), float(size)))
    return tuple(hints)


def item_depths(job: MeshJob, n_chains: int, point_xy: np.ndarray) -> np.ndarray:
    """``(n_chains + p,)``: halvings of ``size`` that each chain of the arrangement and each
    isolated point asks for, by its size hint (0 without one; a size above ``size`` asks for
    nothing) and by its bending (``size_from_curvature``): a chain takes the smallest size of
    the hinted curves its middle lies on, a point the size given it."""
    depth = _hinted_depths(job, n_chains, point_xy)
    if job.settings.size_from_curvature is not None:
        depth[:n_chains] = np.maximum(depth[:n_chains], curvature_depths(job))
    return depth


def curvature_depths(job: MeshJob) -> np.ndarray:
    """``(n_chains,)``: the halvings of ``size`` each chain needs for about
    ``size_from_curvature`` boundary edges per full turn (2π) of its bending, at most down to
    ``min_size``, or ``size / CURVATURE_DEPTH`` where the user gave none (a polyline's vertex
    turns by the same angle at every scale, so a polygon the sharp angle does not keep would ask
    for ever finer cells; as Gmsh's ``Mesh.MeshSizeFromCurvature`` has ``MeshSizeMin``).

    A cell of width h carries about ``EDGE_PER_CELL`` · h of curve per edge, so where the curve
    turns by κ per unit length a turn of 2π gets 2π / (κ · EDGE_PER_CELL · h) edges: h must be
    at most 2π / (κ · EDGE_PER_CELL · N). The bending is measured at the scale of the cell
    (``_ChainBends.curvature``), so a wiggle far smaller than the cell does not ask for the
    finest size, and the vertices kept as corners (turning by more than ``sharp_angle``, chain
    ends) do not count: a corner is not a bend. A chain refines as a
    whole, at the depth of its tightest bend (band refinement: docs/simulation.md).
    """
    settings, curves = job.settings, job.curves
    n = settings.size_from_curvature
    finest = settings.min_size if settings.min_size_given else settings.size / CURVATURE_DEPTH
    deepest = int(np.floor(np.log2(settings.size / finest) + 1e-9))
    bend = curves.turn <= settings.sharp_angle  # not a corner, nor a chain end (inf)
    bounds = np.append(curves.first_vertex, len(curves.xy))  # vertices are in chain order
    depth = np.zeros(len(curves.first_vertex), np.int64)
    for chain in range(len(depth)):
        at = slice(bounds[chain], bounds[chain + 1])
        bends = _ChainBends(curves.xy[at], bend[at], bool(curves.closed[chain]))
        d = 0
        while d < deepest:
            h = settings.size / 2.0**d
            if bends.curvature(h) * EDGE_PER_CELL * h * n <= 2.0 * np.pi:
                break
            d += 1
        depth[chain] = d
    return depth


class _ChainBends:
    """One chain as a function of arc length, for its bending at a scale."""

    def __init__(self, xy: np.ndarray, bend: np.ndarray, closed: bool):
        self.ring = np.vstack([xy, xy[:1]]) if closed else xy
        step = np.linalg.norm(np.diff(self.ring, axis=0), axis=1)
        self.arc = np.concatenate([[0.0], np.cumsum(step)])
        self.length = float(self.arc[-1])
        corners = self.arc[: len(xy)][~bend]
        self.corners = np.concatenate([corners - self.length, corners, corners + self.length])
        self.closed = closed

    def _at(self, t: np.ndarray) -> np.ndarray:
        if self.closed:
            t = np.mod(t, self.length)
        return np.column_stack([np.interp(t, self.arc, self.ring[:, i]) for i in (0, 1)])

    def curvature(self, h: float) -> float:
        """The largest bending per unit length at the scale ``h`` (the chain's length where it
        is shorter): the turn between the chords over the half-windows before and after points
        every h / 4 along the chain, over h / 2. A wiggle much smaller than h moves the chords'
        ends, not their directions; a window holding a corner is not measured."""
        h = min(h, self.length)
        if h <= 0.0:
            return 0.0
        if self.closed:
            t = np.arange(0.0, self.length, h / 4.0)
        else:  # windows stay on the chain
            t = np.linspace(h / 2.0, self.length - h / 2.0, max(int(4.0 * self.length / h), 1))
        before, here, after = self._at(t - h / 2.0), self._at(t), self._at(t + h / 2.0)
        din, dout = here - before, after - here
        turn = np.abs(np.arctan2(cross2(din, dout), np.einsum("ij,ij->i", din, dout)))
        lo = np.searchsorted(self.corners, t - h / 2.0, side="right")
        hi = np.searchsorted(self.corners, t + h / 2.0, side="left")
        turn = turn[lo == hi]  # no corner inside the window
        return float(turn.max() / (h / 2.0)) if len(turn) else 0.0


def _hinted_depths(job: MeshJob, n_chains: int, point_xy: np.ndarray) -> np.ndarray:
    """``(n_chains + p,)``: the halvings the size hints of curves and points ask for."""
    hints = job.dom.size_hints
    depth = np.zeros(n_chains + len(point_xy), np.int64)
    if not hints:
        return depth
    chains = job.dom.arrangement.chains
    # The middle of each chain's middle segment: never a junction, where other curves meet.
    middles = [(c[len(c) // 2 - 1] + c[len(c) // 2]) / 2.0 for c in chains]
    probes = np.concatenate([np.reshape(middles, (-1, 2)), point_xy])
    geoms = np.array([g for g, _ in hints], dtype=object)
    sizes = np.array([h for _, h in hints])
    near = tol.ON_INPUT_CURVE * job.dom.extent
    tree = shapely.STRtree(geoms)
    i, j = tree.query(shapely.points(probes), predicate="dwithin", distance=near)
    want = np.full(len(probes), np.inf)
    np.minimum.at(want, i, sizes[j])
    asked = np.isfinite(want)
    halvings = np.ceil(np.log2(job.settings.size / want[asked]) - 1e-9)
    depth[asked] = np.maximum(halvings, 0).astype(np.int64)
    return depth
