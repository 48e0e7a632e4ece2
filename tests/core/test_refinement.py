"""Refinement where the curves are not resolved at the requested size (issue 2; docs/design.md §6).

A circle with a circular hole that nearly touches it leaves a strip of the domain a few
thousandths wide. At the requested size that strip runs through cells whose chords would be
closer than ``MIN_CHORD_GAP`` × s, so the boundary cell size is halved until they are not — or,
below ``min_size``, the error names the place. Refinement is local to the band of curves that
needs it: a circle far from the strip keeps the requested size.
"""

from __future__ import annotations

import logging

import numpy as np
import pytest

import core
from core import tolerances as tol
from core.quality import corner_angles

from .invariants import assert_valid_mesh

GAP = 0.005  # between the hole and the outline, at (1, 0)
T = np.linspace(0.0, 2 * np.pi, 400, endpoint=False)


def _circle(x: float, r: float = 1.0) -> np.ndarray:
    return np.column_stack([x + r * np.cos(T), r * np.sin(T)])


def _strip_curves() -> list[np.ndarray]:
    """The unit circle and a hole of radius 0.5 that comes within GAP of it at (1, 0)."""
    return [_circle(0.0), _circle(1.0 - 0.5 - GAP, 0.5)[::-1]]


@pytest.fixture(scope="module")
def nearly_touching():
    return core.Domain(curves=_strip_curves()).validated()


def _boundary_edge_lengths(mesh, on):
    """Lengths of the boundary edges whose middle satisfies ``on(xy (k, 2)) -> (k,) bool``."""
    e = mesh.boundary_edges
    length = np.linalg.norm(mesh.vertices[e[:, 0]] - mesh.vertices[e[:, 1]], axis=1)
    return length[on(mesh.vertices[e].mean(axis=1))]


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


@pytest.mark.parametrize("quality", ["paper", "tilt"])
def test_refinement_stays_with_the_curves_that_need_it(quality):
    """A unit circle 3 units away from the strip keeps the requested size; the strip's curves
    refine; the mesh costs fewer quads than refining everything to the strip's size."""
    domain = core.Domain(curves=[*_strip_curves(), _circle(5.0)]).validated()
    mesh = core.quad_mesh(domain, size=0.1, quality=quality)
    assert_valid_mesh(mesh, domain)
    finest = mesh.stats["size_finest"]
    assert mesh.stats["refinements"] >= 2 and finest <= 0.1 / 4
    assert mesh.size == 0.1  # the coarsest boundary size in the mesh
    assert np.median(_boundary_edge_lengths(mesh, lambda xy: xy[:, 0] > 3.0)) > 0.04
    assert np.median(_boundary_edge_lengths(mesh, lambda xy: xy[:, 0] < 2.0)) < finest
    everywhere = core.quad_mesh(domain, size=finest, quality=quality)
    assert mesh.n_quads < 0.75 * everywhere.n_quads
    assert mesh.stats["refined_length"] == pytest.approx(2 * np.pi * 1.5, rel=1e-3)


@pytest.mark.parametrize("quality", ["paper", "tilt"])
def test_a_finer_band_grading_into_a_coarser_one_refines_it(quality, monkeypatch, caplog):
    """With bands allowed closer than their cells reach (BAND_GAP lowered to 2), the strip's
    refined cells and their wide grading rings reach the neighbouring circle's cells: the
    quadtree reports them, and that circle is refined as well instead of losing a leaf."""
    monkeypatch.setattr(tol, "BAND_GAP", 2.0)
    domain = core.Domain(curves=[*_strip_curves(), _circle(2.3)]).validated()
    with caplog.at_level(logging.INFO, logger="core.pipeline"):
        mesh = core.quad_mesh(domain, size=0.1, grading=4, quality=quality)
    assert_valid_mesh(mesh, domain)
    assert "grades into these cells" in caplog.text
    assert mesh.size < 0.1  # the neighbouring circle refined too


@pytest.mark.parametrize("quality", ["paper", "tilt"])
def test_a_coarse_curve_in_finer_cells_refines_its_band(quality, monkeypatch, caplog):
    """With bands allowed far closer than a cell (BAND_GAP 0.5), a circle 0.1 from the strip's
    outline is a band of its own: the strip's refined cells then hold a piece of that circle,
    the cut reports it, and the circle is refined with the strip rather than meshed twice."""
    monkeypatch.setattr(tol, "BAND_GAP", 0.5)
    domain = core.Domain(curves=[*_strip_curves(), _circle(2.1)]).validated()
    with caplog.at_level(logging.INFO, logger="core.pipeline"):
        mesh = core.quad_mesh(domain, size=0.1, quality=quality)
    assert_valid_mesh(mesh, domain)
    assert "two cell sizes" in caplog.text
    assert mesh.size < 0.1
