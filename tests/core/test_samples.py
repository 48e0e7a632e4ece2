"""Every sample domain at three sizes: the invariants, and the angle bounds of paper section 3."""

from __future__ import annotations

import math

import numpy as np
import pytest

import core
from core import tolerances as tol
from core.mesh import DEFORMED, TEMPLATE
from core.quality import corner_angles

from .conftest import SHARP, SIZES, SMOOTH
from .invariants import assert_valid_mesh, crossing_corner_angles

CASES = [(name, i) for name in SMOOTH + SHARP for i in range(3)]


@pytest.fixture(scope="module")
def meshes(domains):
    cache = {}

    def get(name, i):
        if (name, i) not in cache:
            d = domains[name]
            cache[(name, i)] = core.quad_mesh(d, size=d.extent * SIZES[name][i])
        return cache[(name, i)]

    return get


@pytest.mark.parametrize("name,i", CASES)
def test_sample_mesh_is_valid(domains, meshes, name, i):
    mesh = meshes(name, i)
    assert_valid_mesh(mesh, domains[name])
    assert mesh.size <= domains[name].extent * SIZES[name][i] * (1 + 1e-12)


@pytest.mark.parametrize("name", SMOOTH + SHARP)
def test_template_quads_are_within_45_135(meshes, name):
    # At the coarsest size every cell of a thin glyph may be cut: count over the three sizes.
    ang = np.concatenate(
        [
            corner_angles(meshes(name, i).corners())[meshes(name, i).origin == TEMPLATE]
            for i in range(3)
        ]
    )
    assert len(ang) > 0
    assert ang.min() >= 45.0 - 1e-9 and ang.max() <= 135.0 + 1e-9


@pytest.mark.parametrize("name,i", [(n, i) for n in SMOOTH for i in range(3)])
def test_smooth_domains_meet_the_papers_deformed_bound(domains, meshes, name, i):
    """Deformed uncut cells stay within the paper's bound for moved squares (section 3.2,
    boundary-normal moves, which bound the grid-aligned ones and the fallback moves near bends:
    [48.67°, 148.8°]; midpoint subdivision only improves on it)."""
    mesh = meshes(name, i)
    ang = corner_angles(mesh.corners())
    deformed = ang[mesh.origin == DEFORMED]
    if len(deformed):
        assert deformed.min() >= 48.67 and deformed.max() <= 148.8
    assert ang.max() < 180.0


@pytest.mark.parametrize("name,i", CASES)
def test_cut_corners_meet_the_cut_corner_bound(domains, meshes, name, i):
    """Where a curve crosses a cell side, the quads' corners are within [arctan(2δ/s),
    180° − arctan(2δ/s)] = [26.57°, 153.43°] (docs/design.md section 0), also where the chord
    turns from the curve inside a curved cell (the paper variant tilts those sides just past
    the bound, tilt.paper_bound_preview; before it: 22.2° on the lake, 25.1° on the
    flower). The blocks of cells that sharp corners split are left out (their spokes set the
    angles there; the star's coarsest mesh is all such blocks)."""
    mesh = meshes(name, i)
    nodes = assert_valid_mesh(mesh, domains[name])["boundary_nodes"]
    ang = crossing_corner_angles(mesh, domains[name], nodes)
    bound = math.degrees(math.atan(2.0 * tol.DELTA))
    assert len(ang) > 0 or name in SHARP
    if len(ang):
        assert ang.min() >= bound - 1e-9 and ang.max() <= 180.0 - bound + 1e-9


@pytest.mark.parametrize("name,i", [(n, i) for n in SMOOTH for i in range(3)])
def test_tilt_variant_is_valid_and_within_45_135(domains, name, i):
    """quality="tilt" (docs/design.md section 0, docs/angle-bound.md) keeps every invariant and puts
    every angle of every smooth sample in [45°, 135°], at all three sizes — the lake too, whose
    shoreline kinks less than a cell apart (outside the guarantee's precondition): the smoothing
    of docs/design.md section 5d brings its last quads in (35.97°–141.35° before it)."""
    d = domains[name]
    tilted = core.quad_mesh(d, size=d.extent * SIZES[name][i], quality="tilt")
    assert_valid_mesh(tilted, d)
    ang = corner_angles(tilted.corners())
    assert ang.min() >= 45.0 - 1e-9 and ang.max() <= 135.0 + 1e-9


def _outside_45_135(mesh) -> int:
    ang = corner_angles(mesh.corners())
    return int(((ang < 45.0 - 1e-9) | (ang > 135.0 + 1e-9)).any(axis=1).sum())


@pytest.mark.parametrize("name,i", [(n, i) for n in SHARP for i in range(3)])
def test_tilt_variant_on_sharp_samples_is_valid_and_leaves_no_more_quads_out_of_bound(
    domains, meshes, name, i
):
    """Sharp corners are outside the guarantee (they keep their input angle, and the Fig. 6
    spokes set the worst angles next to them), but the tilt still straightens every crossing
    away from them: the mesh stays valid, and no more quads fall outside [45°, 135°] than with
    the paper's variant (measured: 5–30× fewer on most of these samples)."""
    d = domains[name]
    tilted = core.quad_mesh(d, size=d.extent * SIZES[name][i], quality="tilt")
    assert_valid_mesh(tilted, d)
    assert _outside_45_135(tilted) <= _outside_45_135(meshes(name, i))
