"""The vectorised geometry kernels against shapely, on seeded random inputs."""

from __future__ import annotations

import numpy as np
import pytest
import shapely

from core.geometry import segment_box_distance
from core.level import near_cells
from core.quadtree import Grid


@pytest.mark.parametrize("seed", range(5))
def test_segment_box_distance_is_shapelys(seed):
    """Segments crossing, touching, inside and outside boxes, axis-parallel and degenerate."""
    rng = np.random.default_rng(seed)
    n = 4000
    a = rng.uniform(-2, 2, (n, 2))
    b = a + rng.normal(0, 1, (n, 2))
    b[:200] = a[:200]  # points
    b[200:400, 0] = a[200:400, 0]  # vertical
    b[400:600, 1] = a[400:600, 1]  # horizontal
    lo = rng.uniform(-1, 0, (n, 2))
    hi = lo + rng.uniform(0.05, 1, (n, 2))
    got = segment_box_distance(a, b, lo, hi)
    boxes = shapely.box(lo[:, 0], lo[:, 1], hi[:, 0], hi[:, 1])
    want = shapely.distance(shapely.linestrings(np.stack([a, b], axis=1)), boxes)
    assert np.allclose(got, want, atol=1e-12)


@pytest.mark.parametrize("seed", range(6))
def test_near_cells_are_the_cells_within_the_radius(seed):
    """Every cell within the radius of a segment, and no other: random polylines with segments
    from a hundredth of a cell to several cells long, radii up to just under half a cell."""
    rng = np.random.default_rng(seed)
    grid = Grid(np.zeros(2), 1.0, 7)
    steps = rng.normal(0, 1, (300, 2)) * rng.choice([0.01, 0.3, 3.0], (300, 1))
    pts = np.clip(40 + np.cumsum(steps, axis=0), 1, grid.n - 1)
    starts, ends = pts[:-1], pts[1:]
    radius = rng.uniform(0.05, 0.49)
    got = near_cells(grid, starts, ends, radius)
    x, y = np.meshgrid(np.arange(grid.n), np.arange(grid.n), indexing="ij")
    cells = np.column_stack([x.ravel(), y.ravel()])
    lo = grid.xy(cells[:, 0], cells[:, 1])
    boxes = shapely.box(lo[:, 0], lo[:, 1], lo[:, 0] + 1, lo[:, 1] + 1)
    lines = shapely.multilinestrings(list(np.stack([starts, ends], axis=1)))
    near = shapely.distance(boxes, lines) <= radius
    want = cells[near]
    assert {tuple(c) for c in got} == {tuple(c) for c in want}
