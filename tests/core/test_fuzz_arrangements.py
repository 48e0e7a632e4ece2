"""Fuzzing (hypothesis) of arrangements: random overlapping polygons and segment soups.

Issue 3: whatever the curves do — cross, touch, overlap, share pieces, hang inside or outside,
cross themselves — the result is a valid mesh or a ``QuadMeshError``, never an exception of
another type, a hang, or an invalid mesh. Coordinates are drawn on a coarse lattice as well as
freely, so that collinear overlaps, shared vertices and curves on grid lines happen often.
"""

from __future__ import annotations

import math

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import core
from core import Curve, QuadMeshError
from core import tolerances as tol

from .invariants import assert_valid_mesh, crossing_corner_angles

SETTINGS = settings(
    max_examples=120, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow]
)

#: Both variants: the Blender add-on meshes with "tilt" by default, whose corner moves must be
#: as robust on arbitrary arrangements as the paper's repelling.
QUALITY = st.sampled_from(["paper", "tilt"])

#: Keeps every example fast: a mesh that would be larger is refused with a QuadMeshError.
MAX_ELEMENTS = 40_000

coordinate = st.one_of(
    st.integers(0, 8).map(lambda k: k / 8.0),  # lattice: shared points, overlaps, grid lines
    st.floats(0.0, 1.0, allow_nan=False, allow_subnormal=False),
)
point = st.tuples(coordinate, coordinate)


@st.composite
def polygon(draw):
    """A random polygon of 3–7 points, possibly self-crossing, possibly degenerate."""
    pts = draw(st.lists(point, min_size=3, max_size=7))
    return np.asarray(pts, dtype=np.float64)


@st.composite
def segment_soup(draw):
    """1–6 random open polylines of 2–4 points."""
    lines = draw(st.lists(st.lists(point, min_size=2, max_size=4), min_size=1, max_size=6))
    return [Curve(np.asarray(line, dtype=np.float64), closed=False) for line in lines]


def mesh_or_error(domain: core.Domain, fill: str, size: float, quality: str) -> None:
    try:
        valid = domain.validated(fill)
        mesh = core.quad_mesh(valid, size=size, max_elements=MAX_ELEMENTS, quality=quality)
    except QuadMeshError as exc:
        assert str(exc), "a QuadMeshError must say what is wrong"
        return
    assert_valid_mesh(mesh, valid)


@given(
    st.lists(polygon(), min_size=1, max_size=4),
    st.sampled_from(["evenodd", "union"]),
    st.sampled_from([0.1, 0.05]),
    QUALITY,
)
@SETTINGS
def test_overlapping_polygons(polys, fill, size, quality):
    mesh_or_error(core.Domain(curves=polys), fill, size, quality)


@given(
    polygon(),
    segment_soup(),
    st.lists(point, max_size=5),
    st.sampled_from(["evenodd", "union"]),
    st.sampled_from([0.1, 0.05]),
    QUALITY,
)
@SETTINGS
def test_segment_soups_inside_a_polygon(outline, soup, points, fill, size, quality):
    square = np.array([[-0.25, -0.25], [1.25, -0.25], [1.25, 1.25], [-0.25, 1.25]])
    curves = [square, outline, *soup]
    mesh_or_error(core.Domain(curves=curves, points=points), fill, size, quality)


@given(st.lists(polygon(), min_size=1, max_size=4), st.sampled_from([0.1, 0.05]))
@settings(
    max_examples=60, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow]
)
def test_paper_cut_corners_away_from_kept_corners_meet_the_cut_corner_bound(polys, size):
    """quality="paper" on random polygons: outside the blocks of cells that kept corners split,
    every quad corner where a curve crosses a cell side is within the cut-corner bound."""
    try:
        valid = core.Domain(curves=polys).validated("union")
        mesh = core.quad_mesh(valid, size=size, max_elements=MAX_ELEMENTS)
    except QuadMeshError:
        return
    ang = crossing_corner_angles(mesh, valid, assert_valid_mesh(mesh, valid)["boundary_nodes"])
    bound = math.degrees(math.atan(2.0 * tol.DELTA))
    if len(ang):
        assert ang.min() >= bound - 1e-9 and ang.max() <= 180.0 - bound + 1e-9


#: At least this share of the seeded arrangements below must mesh (the rest may be refused
#: with a QuadMeshError: degenerate input, or more than MAX_ELEMENTS quads). Today 36 of the 80
#: mesh; 37 would need more than MAX_ELEMENTS quads (crossings a hair apart refine deeply) and
#: 7 are degenerate.
MESHED_FLOOR = 0.4


def _seeded_arrangement(seed: int) -> tuple[core.Domain, str]:
    """The generators above, drawn with a seed: 1–4 random polygons, or a polygon with a soup
    of open polylines and points inside a square; coordinates on a lattice 40 % of the time."""
    rng = np.random.default_rng(seed)

    def pts(n):
        xy = rng.random((n, 2))
        lattice = rng.random(n) < 0.4
        xy[lattice] = np.round(xy[lattice] * 8) / 8
        return xy

    fill = ("evenodd", "union")[seed % 2]
    if seed % 4 < 2:
        return core.Domain(
            curves=[pts(int(rng.integers(3, 8))) for _ in range(rng.integers(1, 5))]
        ), fill
    square = np.array([[-0.25, -0.25], [1.25, -0.25], [1.25, 1.25], [-0.25, 1.25]])
    soup = [Curve(pts(int(rng.integers(2, 5))), closed=False) for _ in range(rng.integers(1, 7))]
    points = pts(int(rng.integers(0, 6)))
    return core.Domain(curves=[square, pts(int(rng.integers(3, 8))), *soup], points=points), fill


def test_most_fuzzed_arrangements_mesh():
    """The fuzz tests pass on any QuadMeshError; this one asserts that refusals stay the
    exception: of 80 seeded arrangements (both generators, both fills, both variants), at least
    ``MESHED_FLOOR`` mesh, and each of those is valid."""
    meshed = 0
    for seed in range(80):
        domain, fill = _seeded_arrangement(seed)
        try:
            valid = domain.validated(fill)
            quality = ("paper", "tilt")[(seed // 2) % 2]
            mesh = core.quad_mesh(valid, size=0.1, max_elements=MAX_ELEMENTS, quality=quality)
        except QuadMeshError:
            continue
        assert_valid_mesh(mesh, valid)
        meshed += 1
    assert meshed >= MESHED_FLOOR * 80, f"only {meshed} of 80 meshed"
