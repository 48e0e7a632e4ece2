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
    a = _owner_levels(leaves, 64)
    for dx, dy in ((1, 0), (0, 1), (1, 1), (1, -1)):
        x0, x1 = max(0, -dx), 64 - max(0, dx)
        y0, y1 = max(0, -dy), 64 - max(0, dy)
        diff = np.abs(a[x0:x1, y0:y1] - a[x0 + dx : x1 + dx, y0 + dy : y1 + dy])
        assert diff.max() <= 1


def _owner_levels(leaves, n):
    """``(n, n)``: the level of the leaf covering each finest cell (every cell exactly once)."""
    owner = np.full((n, n), -1)
    w = leaves.width
    for k in range(len(leaves)):
        block = owner[leaves.ix[k] : leaves.ix[k] + w[k], leaves.iy[k] : leaves.iy[k] + w[k]]
        assert (block == -1).all(), "two leaves overlap"
        block[...] = leaves.level[k]
    assert (owner >= 0).all(), "the leaves leave a gap"
    return owner


@given(
    st.lists(st.tuples(st.integers(0, 63), st.integers(0, 63)), min_size=1, max_size=20),
    st.lists(st.tuples(st.integers(0, 15), st.integers(0, 15)), min_size=1, max_size=10),
    st.integers(1, 3),
)
@settings(max_examples=60, deadline=None, derandomize=True)
def test_leveled_tree_keeps_or_reports_every_required_cell(fine, coarse, grading):
    """Required cells at levels 0 and 2: each is a leaf at its level, or reported as split —
    and a reported one really was split (a finer required cell graded into it)."""
    grid = quadtree.Grid(origin=np.zeros(2), size=1.0, levels=6)
    fine_req, coarse_req = np.array(fine, np.int64), np.array(coarse, np.int64)
    leaves, unmet = quadtree.build_leveled(grid, {0: fine_req, 2: coarse_req}, grading)
    owner = _owner_levels(leaves, 64)
    assert (owner[fine_req[:, 0], fine_req[:, 1]] == 0).all()
    reported = set(map(tuple, np.column_stack(quadtree.unpack(unmet[2])).tolist()))
    for cx, cy in coarse_req.tolist():
        leaf_there = (owner[4 * cx : 4 * cx + 4, 4 * cy : 4 * cy + 4] == 2).all()
        assert leaf_there != ((cx, cy) in reported)
    assert len(unmet[0]) == 0


def test_leveled_tree_reports_a_coarse_cell_next_to_a_fine_one():
    grid = quadtree.Grid(origin=np.zeros(2), size=1.0, levels=5)
    far = quadtree.build_leveled(grid, {0: np.array([[2, 2]]), 2: np.array([[5, 5]])})[1]
    near = quadtree.build_leveled(grid, {0: np.array([[2, 2]]), 2: np.array([[1, 0]])})[1]
    assert len(far[2]) == 0
    assert quadtree.unpack(near[2])[0].tolist() == [1]
