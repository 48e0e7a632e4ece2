"""Connected regions (the paper's title): curves are two-sided, each face its own region."""

from __future__ import annotations

import numpy as np
import pytest

import core
from core.domain import circle

from .conftest import square
from .invariants import assert_valid_mesh, quad_areas


def regions_of(curves, fill, size):
    d = core.Domain(curves=curves).validated(fill)
    mesh = core.quad_mesh(d, size=size)
    assert_valid_mesh(mesh, d)
    return d, mesh


@pytest.mark.parametrize("size", [0.2, 0.1, 0.05])
def test_two_circles_union_gives_lens_and_two_crescents(size):
    d, mesh = regions_of([circle(1.0, 128), circle(1.0, 128, (1.0, 0.0))], "union", size)
    assert d.arrangement.n_regions == 3
    areas = [f.area for f in d.arrangement.regions]
    lens = 2 * np.arccos(0.5) - 0.5 * np.sqrt(3)  # two circular segments of radius 1, 1 apart
    assert min(areas) == pytest.approx(lens, rel=0.01)
    assert sorted(np.unique(mesh.regions).tolist()) == [0, 1, 2]
    a = quad_areas(mesh)
    for r, face in enumerate(d.arrangement.regions):
        assert a[mesh.regions == r].sum() == pytest.approx(face.area, rel=0.01)


def test_two_circles_evenodd_leaves_the_lens_empty():
    d, mesh = regions_of([circle(1.0, 128), circle(1.0, 128, (1.0, 0.0))], "evenodd", 0.1)
    assert d.arrangement.n_regions == 2
    c = mesh.corners().mean(axis=1)
    in_lens = (np.hypot(c[:, 0], c[:, 1]) < 0.95) & (np.hypot(c[:, 0] - 1, c[:, 1]) < 0.95)
    assert not in_lens.any()


def test_region_ids_do_not_depend_on_input_order():
    a = [circle(1.0, 96), circle(0.7, 96, (1.2, 0.0))]
    _, m1 = regions_of(a, "union", 0.1)
    _, m2 = regions_of(a[::-1], "union", 0.1)
    for r in range(3):
        assert quad_areas(m1)[m1.regions == r].sum() == pytest.approx(
            quad_areas(m2)[m2.regions == r].sum(), rel=1e-6
        )


def test_union_of_a_square_with_a_hole_meshes_the_hole_as_a_region():
    d, mesh = regions_of([square(2.0), square(1.0, (0.5, 0.5))], "union", 0.1)
    assert d.arrangement.n_regions == 2
    assert quad_areas(mesh)[mesh.regions == 1].sum() == pytest.approx(1.0)
    assert quad_areas(mesh)[mesh.regions == 0].sum() == pytest.approx(3.0)


def test_three_overlapping_circles():
    curves = [circle(1.0, 128, (0.6 * np.cos(t), 0.6 * np.sin(t))) for t in (0.0, 2.1, 4.2)]
    d, mesh = regions_of(curves, "union", 0.1)
    assert d.arrangement.n_regions == 7
