"""``size_from_curvature``: about N boundary edges per full turn of a curve's bending, corners
and wiggles finer than a cell not counted, within [min_size, size]."""

from __future__ import annotations

import numpy as np
import pytest

import core
from core.geometry import corner_angles

from .invariants import assert_valid_mesh

SQUARE = [[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]]


def _circle(radius: float, centre, n: int = 512, wiggle: float = 0.0) -> list:
    t = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)[::-1]  # a hole: clockwise
    r = radius + wiggle * np.where(np.arange(n) % 2, 1.0, -1.0)
    return np.column_stack([centre[0] + r * np.cos(t), centre[1] + r * np.sin(t)]).tolist()


def _edges_on_circle(mesh: core.QuadMesh, radius: float, centre) -> int:
    e = mesh.boundary_edges
    middle = (mesh.vertices[e[:, 0]] + mesh.vertices[e[:, 1]]) / 2.0
    return int((np.abs(np.linalg.norm(middle - centre, axis=1) - radius) < 0.1 * radius).sum())


@pytest.mark.parametrize("quality", ["paper", "tilt"])
@pytest.mark.parametrize("seed", range(8))
def test_a_hole_gets_about_n_edges_per_turn(seed, quality):
    """A round hole of random radius and place, N random: its boundary has at least N edges
    and at most 3 N (a power-of-two cell size lands within a factor of two of the size asked,
    a small circle in a cell takes a few more), or the count at ``size`` where that is already
    finer; the mesh keeps every invariant and, with tilt, [45°, 135°]."""
    rng = np.random.default_rng(seed)
    radius = rng.uniform(0.05, 0.4)
    centre = rng.uniform(-0.4, 0.4, 2)
    per_turn = int(rng.integers(8, 49))
    data = {"curves": [SQUARE, _circle(radius, centre)]}
    domain = core.Domain.from_dict(data).validated()
    size = 0.5
    plain = core.quad_mesh(domain, size, quality=quality)
    mesh = core.quad_mesh(domain, size, quality=quality, size_from_curvature=per_turn)
    assert_valid_mesh(mesh, domain)
    edges = _edges_on_circle(mesh, radius, centre)
    assert edges >= per_turn
    assert edges <= max(3 * per_turn, _edges_on_circle(plain, radius, centre))
    if quality == "tilt":
        angles = corner_angles(mesh.corners())
        assert angles.min() >= 45.0 - 1e-6 and angles.max() <= 135.0 + 1e-6


def test_corners_are_not_bends():
    """A polygon whose every vertex is a corner asks for nothing finer, however large N."""
    domain = core.Domain.from_dict({"curves": [SQUARE]}).validated()
    plain = core.quad_mesh(domain, 0.25)
    mesh = core.quad_mesh(domain, 0.25, size_from_curvature=200)
    assert np.array_equal(plain.quads, mesh.quads)


@pytest.mark.parametrize("seed", range(4))
def test_wiggles_finer_than_a_cell_do_not_refine(seed):
    """A circle sampled with a zigzag of amplitude 1/1000 of its radius (a noisy scan) asks for
    the clean circle's size: the bending is measured at the cell's scale."""
    rng = np.random.default_rng(seed)
    radius, per_turn = rng.uniform(0.2, 0.5), int(rng.integers(8, 33))
    clean = core.Domain.from_dict({"curves": [SQUARE, _circle(radius, (0, 0))]}).validated()
    noisy = {"curves": [SQUARE, _circle(radius, (0, 0), wiggle=radius / 1000)]}
    noisy = core.Domain.from_dict(noisy).validated()
    sizes = [
        core.quad_mesh(d, 0.5, size_from_curvature=per_turn).stats["size_finest"]
        for d in (clean, noisy)
    ]
    assert sizes[0] == sizes[1]


def test_min_size_bounds_the_refinement():
    """A tight circle asking for more than ``min_size`` allows stops at ``min_size``."""
    domain = core.Domain.from_dict({"curves": [SQUARE, _circle(0.05, (0, 0))]}).validated()
    mesh = core.quad_mesh(domain, 0.5, min_size=0.5 / 4, size_from_curvature=400)
    assert_valid_mesh(mesh, domain)
    assert mesh.stats["size_finest"] == pytest.approx(0.5 / 4)


@pytest.mark.parametrize("bad", [2, 0, 3.5, "many"])
def test_a_bad_count_is_a_clear_error(bad):
    domain = core.Domain.from_dict({"curves": [SQUARE]})
    with pytest.raises(core.InvalidOptionError, match="size_from_curvature must be an integer"):
        core.quad_mesh(domain, 0.25, size_from_curvature=bad)
