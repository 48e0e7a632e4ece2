"""Sizes given to curves and points (the domain JSON's ``"size"``): finer boundary cells there,
graded to the mesh's size elsewhere."""

from __future__ import annotations

import numpy as np
import pytest

import core

from .invariants import assert_valid_mesh

T = np.linspace(0, 2 * np.pi, 256, endpoint=False)
CIRCLE = np.column_stack([np.cos(T), np.sin(T)])


def _weighted_median(length: np.ndarray) -> float:
    """Half of the length lies on edges no longer than this (issue 16's measure)."""
    length = np.sort(length)
    cum = np.cumsum(length)
    return float(length[np.searchsorted(cum, cum[-1] / 2)])


def _edge_lengths(mesh, near):
    e = mesh.boundary_edges
    a, b = mesh.vertices[e[:, 0]], mesh.vertices[e[:, 1]]
    on = near((a + b) / 2)
    return np.linalg.norm(a - b, axis=1)[on], np.linalg.norm(a - b, axis=1)[~on]


@pytest.mark.parametrize("quality", ["paper", "tilt"])
@pytest.mark.parametrize("ratio", [2, 4, 8])
def test_a_sized_hole_is_meshed_at_its_size(quality, ratio):
    """A hole given size s / ratio: its boundary edges are about half that (length-weighted
    median within 0.35–0.65 of it), the outline keeps half the mesh's size; the mesh keeps
    every invariant."""
    s = 0.1
    hole = (0.3 * CIRCLE + [0.3, 0.0])[::-1]
    data = {"curves": [{"points": CIRCLE.tolist()}, {"points": hole.tolist(), "size": s / ratio}]}
    domain = core.Domain.from_dict(data).validated()
    mesh = core.quad_mesh(domain, size=s, quality=quality)
    assert_valid_mesh(mesh, domain)
    hole_edges, outline = _edge_lengths(
        mesh, lambda xy: np.abs(np.linalg.norm(xy - [0.3, 0.0], axis=1) - 0.3) < 0.05
    )
    assert 0.35 * s / ratio <= _weighted_median(hole_edges) <= 0.65 * s / ratio
    assert 0.35 * s <= _weighted_median(outline) <= 0.65 * s


def test_a_sized_point_gets_small_quads_around_it():
    data = {
        "curves": [CIRCLE.tolist()],
        "points": [[-0.5, 0.0], {"point": [0.2, 0.5], "size": 0.02}],
    }
    domain = core.Domain.from_dict(data).validated()
    mesh = core.quad_mesh(domain, size=0.1)
    assert_valid_mesh(mesh, domain)
    for point, largest in (([0.2, 0.5], 0.02), ([-0.5, 0.0], 0.1)):
        v = np.argmin(np.linalg.norm(mesh.vertices - point, axis=1))
        corners = mesh.corners()[(mesh.quads == v).any(axis=1)]
        width = (corners.max(axis=1) - corners.min(axis=1)).max(axis=1)
        assert len(width) and width.max() <= largest
    assert width.max() > 0.02  # the plain point keeps the mesh's size


def test_a_size_at_or_above_the_mesh_size_changes_nothing():
    plain = core.Domain(curves=[CIRCLE]).validated()
    sized = core.Domain.from_dict({"curves": [{"points": CIRCLE.tolist(), "size": 0.5}]})
    a, b = core.quad_mesh(plain, size=0.1), core.quad_mesh(sized.validated(), size=0.1)
    assert np.array_equal(a.quads, b.quads) and np.array_equal(a.vertices, b.vertices)


def test_sizes_survive_the_json_round_trip(tmp_path):
    data = {
        "curves": [{"points": CIRCLE.tolist(), "closed": True, "size": 0.05}],
        "points": [[0.1, 0.1], {"point": [0.2, 0.2], "size": 0.01}],
    }
    domain = core.Domain.from_dict(data)
    back = core.Domain.from_dict(domain.to_dict())
    assert back.curves[0].size == 0.05
    assert np.isnan(back.point_sizes[0]) and back.point_sizes[1] == 0.01


@pytest.mark.parametrize("size", [0, -1, "fine", float("nan")])
def test_a_bad_size_is_a_clear_error(size):
    with pytest.raises(core.InvalidDomainError, match='curve 0: "size" must be a positive'):
        core.Domain.from_dict({"curves": [{"points": CIRCLE.tolist(), "size": size}]})


def test_a_size_below_min_size_is_a_clear_error():
    """A curve asking for less than the user's ``min_size`` is refused; without a ``min_size``
    (no cap but the element budget) it gets its size."""
    domain = core.Domain.from_dict({"curves": [{"points": CIRCLE.tolist(), "size": 0.001}]})
    with pytest.raises(core.QuadMeshError, match="below min_size"):
        core.quad_mesh(domain.validated(), size=0.1, min_size=0.1 / 64)
    mesh = core.quad_mesh(domain.validated(), size=0.1)
    assert mesh.stats["size_finest"] <= 0.001


def test_the_quick_estimate_bounds_the_checked_one():
    """``quick_estimate`` (no validation: what Blender's sidebar shows) is never below the
    estimate ``max_elements`` is checked against, and within 3× of it, on every sample and on
    seeded random domains, graded and with ``max_size``."""
    from .conftest import SHARP, SMOOTH, sample_path
    from .identity import cases

    fills = {"two_circles": "union", "countries": "union"}
    domains = [(core.Domain.load(sample_path(n)), fills.get(n, "evenodd")) for n in SMOOTH + SHARP]
    domains += [(c.make(), c.fill) for c in cases() if c.name.startswith("random/")][:30]
    for domain, fill in domains:
        if isinstance(domain, core.ValidDomain):
            continue
        valid = domain.validated(fill)
        for size, max_size in ((valid.extent / 40, None), (valid.extent / 80, valid.extent / 20)):
            quick = core.quick_estimate(domain, size, max_size)
            checked = core.estimate_elements(valid, size, max_size)
            assert checked * (1 - 1e-9) <= quick <= 3 * checked
