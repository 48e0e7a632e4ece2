"""The quadtree is strongly balanced, tiles its root, and keeps every required cell at level 0."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from core import quadtree


@given(
    st.lists(st.tuples(st.integers(0, 63), st.integers(0, 63)), min_size=1, max_size=40),
    st.integers(1, 3),
)
@settings(max_examples=60, deadline=None, derandomize=True)
def test_strongly_balanced_tiling(cells, grading):
    grid = quadtree.Grid(origin=np.zeros(2), size=1.0, levels=6)
    req = np.array(cells, dtype=np.int64)
    leaves = quadtree.build(grid, req, grading)
    w = leaves.width
    assert (w * w).sum() == 64 * 64, "leaves do not tile the root"
    # Every required cell is a level-0 leaf.
    lk = set(zip(leaves.ix[leaves.level == 0].tolist(), leaves.iy[leaves.level == 0].tolist()))
    assert set(map(tuple, req.tolist())) <= lk
    # Strong balance: leaves that touch (even at a corner) differ by at most one level.
    owner = np.full((64, 64), -1)
    for k in range(len(leaves)):
        owner[leaves.ix[k] : leaves.ix[k] + w[k], leaves.iy[k] : leaves.iy[k] + w[k]] = (
            leaves.level[k]
        )
    a = owner
    for dx, dy in ((1, 0), (0, 1), (1, 1), (1, -1)):
        x0, x1 = max(0, -dx), 64 - max(0, dx)
        y0, y1 = max(0, -dy), 64 - max(0, dy)
        diff = np.abs(a[x0:x1, y0:y1] - a[x0 + dx : x1 + dx, y0 + dy : y1 + dy])
        assert diff.max() <= 1
