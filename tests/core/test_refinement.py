"""Refinement where the curves are not resolved at the requested size (issue 2; docs/design.md §6).

A circle with a circular hole that nearly touches it leaves a strip of the domain a few
thousandths wide. At the requested size that strip runs through cells whose chords would be
closer than ``MIN_CHORD_GAP`` × s, so the boundary cell size is halved until they are not — or,
below ``min_size``, the error names the place.
"""

from __future__ import annotations

import numpy as np
import pytest

import core
from core import tolerances as tol
from core.quality import corner_angles

from .invariants import assert_valid_mesh

GAP = 0.005  # between the hole and the outline, at (1, 0)


@pytest.fixture(scope="module")
def nearly_touching():
    t = np.linspace(0.0, 2 * np.pi, 400, endpoint=False)
    outer = np.column_stack([np.cos(t), np.sin(t)])
    centre = 1.0 - 0.5 - GAP
    hole = np.column_stack([centre + 0.5 * np.cos(t), 0.5 * np.sin(t)])[::-1]
    return core.Domain(curves=[outer, hole]).validated()


@pytest.mark.parametrize("quality", ["paper", "tilt"])
def test_a_thin_strip_is_refined_until_its_chords_keep_apart(nearly_touching, quality):
    mesh = core.quad_mesh(nearly_touching, size=0.1, quality=quality)
    assert_valid_mesh(mesh, nearly_touching)
    assert mesh.stats["refinements"] >= 1
    assert tol.MIN_CHORD_GAP * mesh.size <= GAP  # the strip is resolved at the size used
    ang = corner_angles(mesh.corners())
    if quality == "tilt":  # the curves are smooth (R = 0.5 ≥ 2 s once refined)
        assert ang.min() >= 45.0 - 1e-9 and ang.max() <= 135.0 + 1e-9
    else:
        assert ang.min() > 20.0


def test_below_min_size_the_error_names_the_strip(nearly_touching):
    with pytest.raises(core.UnresolvedFeatureError) as err:
        core.quad_mesh(nearly_touching, size=0.1, min_size=0.1)
    message = str(err.value)
    x, y = (float(v) for v in message.split("near (")[1].split(")")[0].split(","))
    assert np.hypot(x - 1.0, y) < 0.2, message  # the strip is at (1, 0)
    assert "min_size" in message


def test_refinement_stops_at_max_elements(nearly_touching):
    with pytest.raises(core.TooManyElementsError, match="max_elements"):
        core.quad_mesh(nearly_touching, size=0.1, max_elements=2_000)
