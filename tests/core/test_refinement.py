"""Refinement where the curves are not resolved at the requested size (issue 2; docs/design.md §6).

A circle with a circular hole that nearly touches it leaves a strip of the domain a few
thousandths wide. At the requested size that strip runs through cells whose chords would be
closer than ``MIN_CHORD_GAP`` × s, so the boundary cell size is halved until they are not — or,
below ``min_size``, the error names the place. Refinement is local, in both quality variants:
a zone around the strip only (``zones.py``), and where zones do not pay off, the band of
curves that needs it (``bands.py``): a circle far from the strip keeps the requested size.
"""

from __future__ import annotations

import functools
import logging
import math

import numpy as np
import pytest
import shapely
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import core
from core import tolerances as tol
from core.mesh import CUT, TRANSITION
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


#: Band refinement for every conflict (no zones): what the band tests are about.
BANDS = {"refinement": "bands"}


def _assert_paper_bounds(mesh):
    """Every quad within the bounds its kind keeps without refinement (docs/design.md section 0,
    paper section 3.2): cut [26.57°, 153.43°], deformed [48.67°, 148.8°], template [45°, 135°],
    and the template pieces at a zone's border within the cut quads' bound
    (``tol.transition_bounds``, which the zones' borders are held to)."""
    ang = corner_angles(mesh.corners())
    for origin, (lo, hi) in tol.transition_bounds(tol.DELTA).items():
        mine = ang[mesh.origin == origin]
        if len(mine):
            assert mine.min() >= lo - 1e-9 and mine.max() <= hi + 1e-9, (origin, mine.min())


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
    # the strip is resolved at the finest size
    assert tol.MIN_CHORD_GAP * mesh.stats["size_finest"] <= GAP
    ang = corner_angles(mesh.corners())
    if quality == "tilt":  # the curves are smooth (R = 0.5 ≥ 2 s once refined)
        assert ang.min() >= 45.0 - 1e-9 and ang.max() <= 135.0 + 1e-9
    else:
        _assert_paper_bounds(mesh)
    assert mesh.stats["refinement"] == "zones"


def test_a_narrow_place_refines_only_a_zone_around_it(nearly_touching):
    """The strip's cells are refined, not its two loops: a fraction of the curves' length is
    meshed finer, a fraction of band refinement's quads, and the loops away from the strip keep
    the requested size; the borders between sizes conform (``assert_valid_mesh``: no hanging
    node) and keep every bound the unrefined mesh keeps."""
    zoned = core.quad_mesh(nearly_touching, size=0.1)
    whole = core.quad_mesh(nearly_touching, size=0.1, **BANDS)
    assert_valid_mesh(zoned, nearly_touching)
    _assert_paper_bounds(zoned)
    assert zoned.stats["refinement"] == "zones" and whole.stats["refinement"] == "bands"
    assert zoned.stats["size_finest"] == whole.stats["size_finest"]
    assert zoned.stats["refined_length"] < 0.25 * whole.stats["refined_length"]
    assert zoned.n_quads < 0.4 * whole.n_quads
    far = _boundary_edge_lengths(zoned, lambda xy: xy[:, 0] < 0.3)
    assert np.median(far) > 0.04  # s = 0.1 gives boundary edges of about s/2
    near = _boundary_edge_lengths(zoned, lambda xy: np.hypot(xy[:, 0] - 1.0, xy[:, 1]) < 0.05)
    assert np.median(near) < zoned.stats["size_finest"]


def test_below_min_size_the_error_names_the_strip(nearly_touching):
    with pytest.raises(core.UnresolvedFeatureError) as err:
        core.quad_mesh(nearly_touching, size=0.1, min_size=0.1)
    message = str(err.value)
    x, y = (float(v) for v in message.split("near (")[1].split(")")[0].split(","))
    assert np.hypot(x - 1.0, y) < 0.2, message  # the strip is at (1, 0)
    assert "min_size" in message
    assert err.value.where == pytest.approx((x, y), abs=1e-5)  # for front ends to phrase


@pytest.mark.parametrize("quality", ["paper", "tilt"])
def test_the_element_budget_not_a_level_count_limits_refinement(quality):
    """A hole 1/1000 of the size from its outline needs cells finer than size / 64 (the old
    default cap): without a min_size it is meshed (valid, with cells that fine near the strip
    only), the user's min_size = size / 64 refuses it with the place, and a budget it does not
    fit in refuses it with the estimate."""
    size, gap = 0.1, 0.1 / 1000
    hole = _circle(0.5 - gap, 0.5)[::-1]
    domain = core.Domain(curves=[_circle(0.0), hole]).validated()
    mesh = core.quad_mesh(domain, size, quality=quality)
    assert_valid_mesh(mesh, domain)
    assert mesh.stats["size_finest"] < size / 64
    with pytest.raises(core.UnresolvedFeatureError, match="min_size"):
        core.quad_mesh(domain, size, quality=quality, min_size=size / 64)
    with pytest.raises(core.TooManyElementsError, match="max_elements"):
        core.quad_mesh(domain, size, quality=quality, max_elements=mesh.n_quads // 2)


def test_refinement_stops_at_max_elements(nearly_touching):
    """The error carries the numbers a front end phrases (Blender's words): the estimate, the
    limit, the place, and no size that would fit (the size is not what passed the limit)."""
    with pytest.raises(core.TooManyElementsError, match="max_elements") as err:
        core.quad_mesh(nearly_touching, size=0.1, max_elements=2_000)
    assert err.value.estimate > err.value.limit == 2_000
    assert err.value.size_needed is None and np.hypot(*np.subtract(err.value.where, (1, 0))) < 0.2


#: Away from a zone's borders its mesh is the paper's cut at each depth, which in a strip with
#: two chords in a cell (curves closer than 3 s: outside the angle claims, docs/angle-bound.md)
#: can be a little worse than the band mesh's cells at another place: measured 24.8° against
#: 25.2° on one of the random holes below.
STRIP_SLACK = 1.0


def _assert_no_worse_than_bands(zoned, whole):
    """The template pieces at a zone's borders keep the cut quads' bound (docs/design.md section 0), and the
    whole zone mesh is within the band mesh's range or that bound, whichever is wider, up to
    ``STRIP_SLACK``."""
    bound = math.degrees(math.atan(2.0 * tol.DELTA))
    z, w = corner_angles(zoned.corners()), corner_angles(whole.corners())
    at_borders = z[zoned.origin == TRANSITION]
    if len(at_borders):
        assert at_borders.min() >= bound - 1e-9 and at_borders.max() <= 180.0 - bound + 1e-9
    assert z.min() >= min(w.min(), bound) - STRIP_SLACK
    assert z.max() <= max(w.max(), 180.0 - bound) + STRIP_SLACK


@pytest.mark.parametrize("width", [0.01, 0.004])
def test_a_narrow_neck_of_one_loop_refines_only_around_the_neck(width):
    """Two disks joined by a neck 0.4 long and ``width`` wide: one loop, so band refinement
    refines all of it; a zone refines the neck and its ends (sharp corners) only."""
    shape = shapely.union_all(
        [
            shapely.Point(-1, 0).buffer(0.8, 64),
            shapely.Point(1, 0).buffer(0.8, 64),
            shapely.box(-1, -width / 2, 1, width / 2),
        ]
    )
    domain = core.Domain(curves=[np.asarray(shape.exterior.coords)[:-1]]).validated()
    zoned = core.quad_mesh(domain, size=0.1)
    assert_valid_mesh(zoned, domain)
    whole = core.quad_mesh(domain, size=0.1, **BANDS)
    _assert_no_worse_than_bands(zoned, whole)
    assert zoned.stats["refinement"] == "zones"
    assert zoned.stats["size_finest"] == whole.stats["size_finest"] < 0.1
    assert zoned.stats["refined_length"] < 0.25 * shape.length
    assert zoned.n_quads < 0.4 * whole.n_quads


@pytest.mark.parametrize("quality", ["paper", "tilt"])
def test_refinement_stays_with_the_curves_that_need_it(quality):
    """Band refinement: a unit circle 3 units away from the strip keeps the requested size;
    the strip's curves refine; the mesh costs fewer quads than refining everything to the
    strip's size."""
    domain = core.Domain(curves=[*_strip_curves(), _circle(5.0)]).validated()
    mesh = core.quad_mesh(domain, size=0.1, quality=quality, **BANDS)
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
    with caplog.at_level(logging.INFO, logger="core"):
        mesh = core.quad_mesh(domain, size=0.1, grading=4, quality=quality, **BANDS)
    assert_valid_mesh(mesh, domain)
    assert "grades into these cells" in caplog.text
    assert mesh.size < 0.1  # the neighbouring circle refined too


@pytest.mark.parametrize("quality", ["paper", "tilt"])
def test_a_coarse_curve_in_finer_cells_refines_its_band(quality, monkeypatch, caplog):
    """With bands allowed far closer than a cell (BAND_GAP 0.5), a circle 0.05 from the strip's
    outline is a band of its own: the strip's refined cells then hold a piece of that circle,
    the cut reports it, and the circle is refined with the strip rather than meshed twice.
    (At 0.1 from it the circle stays out of the strip's cells, and the tree finds the two
    sizes instead, as in the test above.)"""
    monkeypatch.setattr(tol, "BAND_GAP", 0.5)
    domain = core.Domain(curves=[*_strip_curves(), _circle(2.05)]).validated()
    with caplog.at_level(logging.INFO, logger="core"):
        mesh = core.quad_mesh(domain, size=0.1, quality=quality, **BANDS)
    assert_valid_mesh(mesh, domain)
    assert "two cell sizes" in caplog.text
    assert mesh.size < 0.1


#: A hole of random radius within ``gap`` of its outline in a random direction, at a size.
NEAR_HOLES = dict(
    radius=st.floats(0.25, 0.6),
    gap=st.floats(0.002, 0.012),
    direction=st.floats(0.0, 2 * np.pi),
    size=st.sampled_from([0.1, 0.07, 0.05]),
)


def _hole_near_outline(radius: float, gap: float, direction: float):
    centre = (1.0 - radius - gap) * np.array([np.cos(direction), np.sin(direction)])
    hole = centre + radius * np.column_stack([np.cos(T), np.sin(T)])
    return core.Domain(curves=[_circle(0.0), hole[::-1]]).validated()


@settings(
    max_examples=25, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow]
)
@given(**NEAR_HOLES)
def test_random_narrow_places_refine_in_zones(radius, gap, direction, size):
    """A hole of random radius within ``gap`` of its outline in a random direction: the zone
    mesh keeps every invariant, costs no more quads than band refinement, and keeps its
    angles (``_assert_no_worse_than_bands``); where bands need not refine, zones refine only
    to bring cut quads into the bound."""
    domain = _hole_near_outline(radius, gap, direction)
    zoned = core.quad_mesh(domain, size=size)
    assert_valid_mesh(zoned, domain)
    if zoned.stats["refinements"] == 0:
        # Unrefined only where the strip is about as wide as the chords must keep apart.
        assert gap >= 0.5 * tol.MIN_CHORD_GAP * size, (gap, size)
        return
    whole = core.quad_mesh(domain, size=size, **BANDS)
    if whole.stats["refinements"] == 0:
        # The cut resolves at this size, but some cut quads miss the bound: only zones refine
        # for that (zones.angle_misses), and they leave fewer such quads.
        assert 0 <= _cut_quads_out_of_bound(zoned) < _cut_quads_out_of_bound(whole)
        return
    assert zoned.n_quads <= whole.n_quads
    _assert_no_worse_than_bands(zoned, whole)


@settings(
    max_examples=12, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow]
)
@given(**NEAR_HOLES)
def test_random_narrow_places_keep_45_135_with_tilt(radius, gap, direction, size):
    """The same holes near their outline with quality="tilt": smooth curves, so every angle
    within [45°, 135°] — where the strip between them is too narrow for the cells, zones
    refine around it (their borders held to that bound after smoothing) and, where the cut is
    resolved but squeezes quads between the two curves, refine there too
    (``zones.angle_misses``); whole bands (the fallback) leave 22 of 40 such domains outside
    the bound."""
    domain = _hole_near_outline(radius, gap, direction)
    mesh = core.quad_mesh(domain, size=size, quality="tilt")
    assert_valid_mesh(mesh, domain)
    ang = corner_angles(mesh.corners())
    assert ang.min() >= 45.0 - 1e-9 and ang.max() <= 135.0 + 1e-9, (ang.min(), ang.max())
    assert mesh.stats.get("refinement") in (None, "zones")


@pytest.mark.parametrize("seed", range(8))
def test_whole_bands_with_tilt_refine_for_its_bound(seed):
    """Dumbbells (two disks of radius 0.8 joined by a neck 0.4 long and of random width, one
    loop: bands refine all of it) with whole-band refinement only and quality="tilt": a band
    mesh, or the unrefined one, that leaves quads outside [45°, 135°] after smoothing refines
    its band again while each round at least halves them (``bands.mesh_by_bands``), which
    brings every angle into the bound (before, the neck's corners kept 11°-20° by bands; 5 of
    these 8 seeded draws fail without the rule)."""
    domain, width, size = _dumbbell(seed)
    mesh = _dumbbell_by_bands(seed)
    assert_valid_mesh(mesh, domain)
    ang = corner_angles(mesh.corners())
    assert ang.min() >= 45.0 - 1e-9 and ang.max() <= 135.0 + 1e-9, (width, ang.min(), ang.max())


def _dumbbell(seed: int):
    """Two disks of radius 0.8 joined by a neck 0.4 long of random width (one loop), and a
    size: ``(domain, width, size)``."""
    rng = np.random.default_rng(5000 + seed)
    width, size = rng.uniform(0.004, 0.06), float(rng.choice([0.1, 0.07]))
    disks = [shapely.Point(x, 0).buffer(0.8, 64) for x in (-1.0, 1.0)]
    neck = shapely.box(-1.0, -width / 2, 1.0, width / 2)
    outline = np.asarray(shapely.union_all([*disks, neck]).exterior.coords)[:-1]
    return core.Domain(curves=[outline]).validated(), width, size


@functools.cache
def _dumbbell_by_bands(seed: int) -> core.QuadMesh:
    """The dumbbell of ``seed`` meshed with tilt by bands alone (both tests below read it)."""
    domain, _width, size = _dumbbell(seed)
    return core.quad_mesh(domain, size=size, quality="tilt", refinement="bands")


def test_band_rounds_for_misses_stop_at_the_soft_limit(monkeypatch):
    """Refining whole bands for the tilt's misses is soft (``tol.MAX_SOFT_QUADS``): with the
    limit at 0 no such round is taken, and each of the seeded dumbbells above gives the band
    mesh its conflicts need — valid, never a refusal, with no more quads or halvings than
    without the limit, and fewer on the draws whose misses refined it (5 of the 8)."""
    meshes = []
    for seed in range(8):
        domain, _width, size = _dumbbell(seed)
        free = _dumbbell_by_bands(seed)
        with monkeypatch.context() as patch:
            patch.setattr(tol, "MAX_SOFT_QUADS", 0)
            held = core.quad_mesh(domain, size=size, quality="tilt", refinement="bands")
        assert_valid_mesh(held, domain)
        assert held.n_quads <= free.n_quads
        assert held.stats["refinements"] <= free.stats["refinements"]
        meshes.append((held.n_quads, free.n_quads))
    assert sum(held < free for held, free in meshes) >= 1, meshes


def _cut_quads_out_of_bound(mesh) -> int:
    """Cut and transition quads outside the cut-corner bound (the domains here have no sharp
    corner, so this is every such quad the paper variant answers for)."""
    bound = math.degrees(math.atan(2.0 * tol.DELTA))
    ang = corner_angles(mesh.corners())[np.isin(mesh.origin, [CUT, TRANSITION])]
    return int(((ang.min(axis=1) < bound - 1e-9) | (ang.max(axis=1) > 180 - bound + 1e-9)).sum())


def _kinked_outline_near_hole(seed: int, s: float, gap: float) -> core.ValidDomain:
    """A unit circle kinked about once per cell of size ``s`` (every vertex a corner at that
    scale, zigzagging 0.15-0.35 s in and out: a digitised shoreline) with a hole of radius 0.4
    within ``gap`` of its innermost kinks in a random direction."""
    rng = np.random.default_rng(seed)
    n = int(2 * np.pi / s)
    t = np.linspace(0, 2 * np.pi, n, endpoint=False) + rng.uniform(-0.2, 0.2, n) * (2 * np.pi / n)
    r = 1.0 + np.where(np.arange(n) % 2 == 0, 1, -1) * rng.uniform(0.15, 0.35, n) * s
    outline = np.column_stack([r * np.cos(t), r * np.sin(t)])
    direction = rng.uniform(0, 2 * np.pi)
    centre = (1.0 - 0.35 * s - 0.4 - gap) * np.array([np.cos(direction), np.sin(direction)])
    hole = centre + 0.4 * np.column_stack([np.cos(T), np.sin(T)])
    return core.Domain(curves=[outline, hole[::-1]]).validated()


@settings(max_examples=6, deadline=None, derandomize=True)
@given(seed=st.integers(0, 10_000))
def test_a_kinked_shoreline_refines_only_around_its_narrow_place(seed):
    """A shoreline with a kept corner every cell or two and one narrow place (a hole near it):
    with the paper variant the zone around the narrow place stays there — the kept vertices
    whose Fig. 6 block its border would cut through are carried by chords at that depth
    (``zonemap.demoted_at_borders``) instead of the zone growing over block after block along the
    shore (before: 0.83-1.0 of the curves' length meshed finer, by bands or zones) — and the
    mesh keeps every invariant and the paper variant's bound on cornered outlines (its kinks
    turn by at most about 60°, so no input angle is below it)."""
    domain = _kinked_outline_near_hole(seed, s=0.05, gap=0.004)
    mesh = core.quad_mesh(domain, size=0.05, quality="paper")
    assert_valid_mesh(mesh, domain)
    ang = corner_angles(mesh.corners())
    lo = tol.variant_bound("paper", tol.DELTA)
    assert ang.min() >= lo - 1e-9 and ang.max() <= 180.0 - lo + 1e-9, (ang.min(), ang.max())
    assert mesh.stats.get("refinement") in (None, "zones")
    # The curves within a few cells of the gap: about 0.15 of their length.
    assert mesh.stats["refined_length"] < 0.3 * mesh.stats["curve_length"]


def test_a_border_side_without_its_fine_midpoint_is_a_conflict_not_a_crash():
    """Where the finer cut has no node at the middle of a border half-side, the two cuts do not
    conform there: ``transition_quads`` reports the place (``NOT_CONFORMING``, refined by the
    zone rounds) instead of templating a quad with one split side, which has no template."""
    from core.keys import NONGRID
    from core.transitions import transition_quads

    # One coarse quad [v, M, c, m] with M the middle of a border side.
    keys = NONGRID + np.arange(4, dtype=np.int64)
    xy = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    where = dict(zip(keys.tolist(), xy))

    def position(k):
        return np.array([where[int(v)] for v in k])

    none = (np.zeros(0, np.int64), np.zeros((0, 2)))
    got = transition_quads(keys[None], keys[1:2], position, none, 1e-9, 100)
    np.testing.assert_allclose(got.missing, [[0.5, 0.0]])
    assert len(got.quads) == 0
    fine = (np.array([NONGRID + 50]), np.array([[0.5, 0.0]]))
    got = transition_quads(keys[None], keys[1:2], position, fine, 1e-9, 100)
    assert len(got.missing) == 0 and len(got.quads) > 1


@settings(max_examples=10, deadline=None, derandomize=True)
@given(
    outer=st.tuples(st.floats(0.05, 0.95), st.floats(0.05, 0.95)),
    inner=st.tuples(st.floats(0.05, 0.95), st.floats(0.05, 0.95)),
)
def test_transition_angles_are_reported_at_every_border_at_once(outer, inner):
    """A sliver beside each of two nested borders (depth 0 | 1 and depth 1 | 2) is one
    failure naming both, each place with the depth of its border (``Conflict.depth``), which
    the zone rounds refine in one round (``Attempt.by_depth``): before, the check stopped at
    the first border, and each border cost a round of its own (recut and assembly)."""
    from core.conflicts import Reason
    from core.keys import cell_keys
    from core.mesh import CUT
    from core.quadtree import Grid
    from core.transitions import transition_angle_conflicts
    from core.zonemap import Zones

    def block(lo, hi):
        x, y = np.meshgrid(np.arange(lo, hi), np.arange(lo, hi), indexing="ij")
        return np.sort(cell_keys(np.column_stack([x.ravel(), y.ravel()])))

    base = Grid(origin=np.zeros(2), size=1.0, levels=6)
    zones = Zones((block(2, 10), block(8, 12)))  # depth-1 cells 8..11: parents 4..5
    # A sliver (18.4° and 161.6°) in a depth-0 cell just outside the depth-1 zone, and one in
    # a depth-1 cell just outside the depth-2 zone (and away from the first border).
    sliver = np.array([[0.0, 0.0], [1.0, 0.0], [1.3, 0.1], [0.3, 0.1]]) * 0.2
    at = np.array([[1.0 + outer[0], 5.0 + outer[1]], [(7.0 + inner[0]) / 2, (9.0 + inner[1]) / 2]])
    vertices = np.concatenate([sliver - sliver.mean(axis=0) + p for p in at])
    quads = np.arange(8).reshape(2, 4)
    got = transition_angle_conflicts(base, zones, vertices, quads, np.full(2, CUT), 0.25)
    assert not got.ok and {c.reason for c in got.conflicts} == {Reason.TRANSITION_ANGLE}
    parts = {p.depth: p.places() for p in got.by_depth()}
    assert sorted(parts) == [1, 2]
    np.testing.assert_allclose(parts[1], at[:1])
    np.testing.assert_allclose(parts[2], at[1:])


@settings(max_examples=5, deadline=None, derandomize=True)
@given(seed=st.integers(0, 10_000), size=st.sampled_from([0.05, 0.1]))
def test_tilt_on_a_kinked_shoreline_keeps_the_paper_bound_outside_kept_corners(seed, size):
    """Issue 16 item 6: where the tilt variant cannot reach [45°, 135°] on a kinked shoreline
    (a corner every cell or two, a hole near it), it still holds the paper variant's
    [26.57°, 153.43°] outside the kept corners' cells: every quad beyond that bound lies within
    1.5 cells of a vertex kept at some depth's size (the block its Fig. 6 split reaches), at
    that depth (measured 0.1-0.36 of the finest cell on four seeds)."""
    from core.curves import Curves

    domain = _kinked_outline_near_hole(seed, s=size, gap=0.004)
    mesh = core.quad_mesh(domain, size=size, quality="tilt")
    assert_valid_mesh(mesh, domain)
    lo = tol.variant_bound("paper", tol.DELTA)
    ang = corner_angles(mesh.corners())
    beyond = ((ang < lo - 1e-9) | (ang > 180.0 - lo + 1e-9)).any(axis=1)
    centre = mesh.corners()[beyond].mean(axis=1)
    curves = Curves.of(domain)
    depths = int(round(math.log2(size / mesh.stats["size_finest"]))) + 1
    reach = np.full(len(centre), np.inf)  # in cells of the depth whose kept vertex is nearest
    for d in range(depths):
        cell = size / 2.0**d
        kept = curves.xy[curves.kept(30.0, cell)]
        gap = np.linalg.norm(centre[:, None] - kept[None], axis=2).min(axis=1, initial=np.inf)
        reach = np.minimum(reach, gap / cell)
    assert (reach <= 1.5).all(), (reach, centre)
