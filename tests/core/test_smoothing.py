"""Angle smoothing (``core/smoothing.py``): on jittered grids of quads (hypothesis), the moved
mesh is still a convex, counter-clockwise tiling of the same square, its boundary vertices stay
on their sides (sliding along them) and its corners in place, no quad ends worse than the worst
one it started with, the quads out of bound do not grow in number, and a mesh already within
the bound does not move."""

from __future__ import annotations

import numpy as np
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from core.geometry import corner_angles
from core.smoothing import Freedom, corner_deviation, smoothed


def _grid(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """An n × n grid of unit quads: vertices, quads (counter-clockwise), boundary mask."""
    i, j = np.meshgrid(np.arange(n + 1), np.arange(n + 1), indexing="ij")
    xy = np.column_stack([i.ravel(), j.ravel()]).astype(float)
    at = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    a, b = at[:-1, :-1].ravel(), at[1:, :-1].ravel()
    c, d = at[1:, 1:].ravel(), at[:-1, 1:].ravel()
    quads = np.column_stack([a, b, c, d])
    edge = (xy[:, 0] == 0) | (xy[:, 0] == n) | (xy[:, 1] == 0) | (xy[:, 1] == n)
    return xy, quads, edge


def _freedom(xy: np.ndarray, n: int, slide: bool):
    """The square's corners pinned; its other boundary vertices pinned too, or sliding along
    their side (``slide``); interior vertices free."""
    x, y = xy[:, 0], xy[:, 1]
    on_x, on_y = (x == 0) | (x == n), (y == 0) | (y == n)
    rail = np.full((len(xy), 2, 2), np.nan)
    side = on_x & ~on_y  # x = 0 or n: the rail runs from y = 0 to y = n
    rail[side, 0] = np.column_stack([x[side], np.zeros(side.sum())])
    rail[side, 1] = np.column_stack([x[side], np.full(side.sum(), n)])
    side = on_y & ~on_x
    rail[side, 0] = np.column_stack([np.zeros(side.sum()), y[side]])
    rail[side, 1] = np.column_stack([np.full(side.sum(), n), y[side]])
    pinned = (on_x & on_y) if slide else (on_x | on_y)
    if not slide:
        rail[:] = np.nan

    def freedom(at):
        return Freedom(pinned[at], rail[at, 0], rail[at, 1])

    return freedom


def _jittered(n: int, amount: float, seed: int):
    xy, quads, edge = _grid(n)
    rng = np.random.default_rng(seed)
    moved = xy + rng.uniform(-amount, amount, xy.shape) * ~edge[:, None]
    return moved, quads, edge


def _area(xy, quads) -> np.ndarray:
    c = xy[quads]
    x, y = c[..., 0], c[..., 1]
    return 0.5 * (x * np.roll(y, -1, axis=1) - np.roll(x, -1, axis=1) * y).sum(axis=1)


@settings(max_examples=40, deadline=None)
@given(
    n=st.integers(3, 9),
    amount=st.floats(0.05, 0.45),
    seed=st.integers(0, 10_000),
    bound=st.sampled_from([45.0, 26.565]),
    slide=st.booleans(),
)
def test_smoothing_keeps_a_valid_tiling_and_never_worsens(n, amount, seed, bound, slide):
    xy, quads, edge = _jittered(n, amount, seed)
    before = corner_deviation(xy[quads]).max(axis=1)
    if not np.isfinite(before).all():
        return  # a jitter this large folded a quad: not a mesh the core returns
    out = smoothed(xy, quads, _freedom(xy, n, slide), bound)
    after = corner_deviation(out.vertices[quads]).max(axis=1)
    assert np.isfinite(after).all()  # every quad strictly convex and counter-clockwise
    moved = out.vertices
    corner = np.isin(xy, (0, n)).all(axis=1)
    assert np.array_equal(moved[corner], xy[corner])  # the corners do not move
    for k in (0, 1):  # a vertex on a side stays on it
        on = np.isin(xy[:, k], (0, n))
        assert np.array_equal(moved[on, k], xy[on, k])
    if not slide:
        assert np.array_equal(moved[edge], xy[edge])
    assert moved.min() >= 0 and moved.max() <= n
    assert np.isclose(_area(moved, quads).sum(), n * n)  # the same area, tiled
    assert after.max() <= before.max() + 1e-9
    allowed = 90.0 - bound
    assert (after > allowed + 1e-9).sum() <= (before > allowed + 1e-9).sum()


@settings(max_examples=20, deadline=None)
@given(n=st.integers(3, 9), seed=st.integers(0, 10_000))
def test_smoothing_brings_mild_jitter_into_the_bound(n, seed):
    """A grid jittered by up to a quarter of a cell that leaves [45°, 135°] somewhere: its
    free vertices have room to bring every quad back."""
    xy, quads, edge = _jittered(n, 0.25, seed)
    before = corner_angles(xy[quads])
    assume(before.min() < 45.0 or before.max() > 135.0)  # about half of them
    out = smoothed(xy, quads, _freedom(xy, n, False), 45.0)
    angles = corner_angles(out.vertices[quads])
    assert angles.min() >= 45.0 - 1e-9 and angles.max() <= 135.0 + 1e-9


def test_a_mesh_within_the_bound_does_not_move():
    xy, quads, edge = _jittered(6, 0.1, 1)  # every angle within about 78°-102°
    out = smoothed(xy, quads, _freedom(xy, 6, True), 45.0)
    assert out.moves == 0 and np.array_equal(out.vertices, xy)
