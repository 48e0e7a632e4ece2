"""Issue 6: the angle guarantee of ``quality="tilt"`` on random smooth domains (hypothesis);
issue 2: the cut-corner bound of the paper's own analysis for ``quality="paper"``.

The claim (docs/angle-bound.md): on a domain of smooth closed curves whose radius of curvature
is at least twice the boundary cell size s, and whose loops keep at least 3 s apart, every
angle of the mesh is in [45°, 135°]. The domains here are what a user draws: a smooth
star-shaped outline (five Fourier modes), at a random orientation against the grid and a random
place, half of them with a smooth hole; s is drawn at random and lowered to R_min / 2 where the
curves bend more tightly.
"""

from __future__ import annotations

import math

import numpy as np
import shapely
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import core
from core import tolerances as tol
from core.quality import corner_angles

from .invariants import assert_valid_mesh, crossing_corner_angles

#: Points per loop: fine enough that the polyline's turning per vertex is far below the sharp
#: angle, so the curve counts as smooth.
SAMPLES = 400

SETTINGS = settings(
    max_examples=500, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow]
)

modes = st.lists(
    st.tuples(st.floats(-0.12, 0.12), st.floats(0.0, 2 * math.pi)), min_size=4, max_size=4
)


def fourier_loop(coeffs, centre, scale) -> np.ndarray:
    """r(t) = 1 + Σ_k a_k / k · cos(k t + φ_k), k = 2…5, counter-clockwise."""
    t = np.linspace(0.0, 2 * math.pi, SAMPLES, endpoint=False)
    r = 1.0 + sum(a / k * np.cos(k * t + p) for k, (a, p) in enumerate(coeffs, start=2))
    return np.column_stack([centre[0] + scale * r * np.cos(t), centre[1] + scale * r * np.sin(t)])


def min_radius(loop: np.ndarray) -> float:
    """Smallest radius of the circles through three consecutive vertices."""
    a, b, c = np.roll(loop, 1, axis=0), loop, np.roll(loop, -1, axis=0)
    ab, bc, ca = (np.linalg.norm(d, axis=1) for d in (b - a, c - b, a - c))
    cross = np.abs((b - a)[:, 0] * (c - b)[:, 1] - (b - a)[:, 1] * (c - b)[:, 0])
    return float((ab * bc * ca / np.maximum(2.0 * cross, 1e-300)).min())


@st.composite
def smooth_domain(draw):
    """``(Domain, s)`` within the claim's preconditions."""
    loops = [fourier_loop(draw(modes), (0.0, 0.0), 1.0)]
    if draw(st.booleans()):
        centre = (draw(st.floats(-0.2, 0.2)), draw(st.floats(-0.2, 0.2)))
        loops.append(fourier_loop(draw(modes), centre, draw(st.floats(0.2, 0.4)))[::-1])
    s = min(draw(st.floats(0.03, 0.15)), min(min_radius(p) for p in loops) / 2.0)
    if len(loops) == 2:
        gap = shapely.LinearRing(loops[0]).distance(shapely.LinearRing(loops[1]))
        if gap < 3.0 * s:
            loops = loops[:1]
    turn = draw(st.floats(0.0, math.pi))
    rot = np.array([[math.cos(turn), -math.sin(turn)], [math.sin(turn), math.cos(turn)]])
    shift = np.array([draw(st.floats(-1.0, 1.0)), draw(st.floats(-1.0, 1.0))])
    return core.Domain(curves=[p @ rot.T + shift for p in loops]), s


@given(smooth_domain())
@SETTINGS
def test_every_angle_is_within_45_135_on_random_smooth_domains(case):
    domain, s = case
    valid = domain.validated()
    mesh = core.quad_mesh(valid, size=s, quality="tilt")
    assert_valid_mesh(mesh, valid)
    ang = corner_angles(mesh.corners())
    assert ang.min() >= 45.0 - 1e-9, f"θmin {ang.min():.3f}° at size {s:.4g}"
    assert ang.max() <= 135.0 + 1e-9, f"θmax {ang.max():.3f}° at size {s:.4g}"


#: The cut-corner bound for the paper's variant (docs/design.md section 0): arctan(2δ/s) and its supplement.
CUT_BOUND = math.degrees(math.atan(2.0 * tol.DELTA))


@given(smooth_domain())
@settings(
    max_examples=150, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow]
)
def test_paper_variant_cut_corners_meet_the_cut_corner_bound_on_random_smooth_domains(case):
    """quality="paper": every quad corner at a crossing of a curve and a cell side is within
    [arctan(2δ/s), 180° − arctan(2δ/s)] = [26.57°, 153.43°], the bound of the paper's own
    analysis for a straight curve, also where the chords of a curved one turn from it."""
    domain, s = case
    valid = domain.validated()
    mesh = core.quad_mesh(valid, size=s)
    nodes = assert_valid_mesh(mesh, valid)["boundary_nodes"]
    ang = crossing_corner_angles(mesh, valid, nodes)
    assert len(ang) > 0
    assert ang.min() >= CUT_BOUND - 1e-9, f"cut corner {ang.min():.3f}° at size {s:.4g}"
    assert ang.max() <= 180.0 - CUT_BOUND + 1e-9, f"cut corner {ang.max():.3f}° at size {s:.4g}"


def test_crossing_preview_bounds_the_cut_and_is_exact_on_a_region(domains):
    """The paper variant measures crossings before cutting (``preview_crossings``): on the
    flower its table has the cut's crossings, its angle is never above the cut's (it bounds
    the corner from both places the cut may put a chord's midpoint), and on a region of cells
    it gives the whole table's angles for every crossing it keeps."""
    from core.crossings import preview_crossings, side_crossings
    from core.curves import Curves
    from core.cut import cut
    from core.geometry import segment_tree
    from core.keys import cell_corner_keys, corner_cells, dilate, unique_cells, unpack
    from core.level import near_cells
    from core.quadtree import grid_for
    from core.repel import Repelled, repel
    from core.tilt import crossing_angles

    flower = domains["flower"]
    size = flower.extent * 0.00833
    curves = Curves.of(flower)
    tree = segment_tree(curves.starts, curves.ends)
    grid = grid_for(flower.bounds, size)
    delta = tol.DELTA * size
    cells = near_cells(grid, curves.starts, curves.ends, delta * (1.0 + 1e-6))
    keys = cell_corner_keys(cells)
    moved = repel(keys, grid.xy(*unpack(keys)), curves.starts, curves.ends, tree, size)
    kept = curves.kept(30.0, size)
    cells = unique_cells(np.concatenate([cells, corner_cells(moved.keys)]))
    pre = side_crossings(grid, cells, moved.keys, moved.xy, curves, tree)
    polys = cut(
        grid,
        pre.cells,
        moved.keys,
        moved.xy,
        curves,
        kept,
        tree,
        flower.region_locator(),
        pre=pre,
    )
    assert not polys.conflicts
    table = preview_crossings(pre, curves, kept)
    exact = polys.crossings
    key = {tuple(np.round(x, 12)): i for i, x in enumerate(table.x)}
    match = np.array([key[tuple(np.round(x, 12))] for x in exact.x])
    assert len(match) == len(table.x) > 100
    assert np.all(crossing_angles(table)[match] <= crossing_angles(exact) + 1e-9)
    assert (crossing_angles(table)[match] < crossing_angles(exact) - 1e-6).any()

    # A block of cells around a third of the crossings: kept ones read as in the whole table.
    region = dilate(grid.cell_of(table.x[::3]), 1, grid.n)
    local = side_crossings(
        grid, np.column_stack(unpack(region)), moved.keys, moved.xy, curves, tree
    )
    part = preview_crossings(local, curves, kept, None, region)
    assert 0 < len(part.x) < len(table.x)
    at = np.array([key[tuple(np.round(x, 12))] for x in part.x])
    np.testing.assert_allclose(crossing_angles(part), crossing_angles(table)[at], atol=1e-9)

    # Updating step 1 after moving some corners gives what computing it afresh gives.
    some = moved.keys[::7]
    shifted = Repelled(
        keys=np.concatenate([moved.keys, some + 1]),  # and corners not moved before
        xy=np.concatenate([moved.xy, grid.xy(*unpack(some + 1)) + 0.05 * grid.size]),
        conflicts=moved.conflicts,
    )
    changed = np.unique(some + 1)
    # more cells than ``pre``'s: those around every moved corner
    cells_now = unique_cells(np.concatenate([pre.cells, corner_cells(shifted.keys)]))
    args = (grid, cells_now, shifted.keys, shifted.xy, curves, tree)
    fresh, updated = side_crossings(*args), side_crossings(*args, since=(pre, changed))
    for name in ("side_key", "a_xy", "b_xy", "si", "gj", "u", "cx"):
        np.testing.assert_array_equal(getattr(updated, name), getattr(fresh, name), err_msg=name)
    # and with fewer cells than ``pre``'s: the dropped sides' crossings go with them
    fewer = pre.cells[::2]
    args = (grid, fewer, shifted.keys, shifted.xy, curves, tree)
    fresh, updated = side_crossings(*args), side_crossings(*args, since=(pre, changed))
    assert 0 < len(fresh.si) < len(pre.si)
    for name in ("side_key", "a_xy", "b_xy", "si", "gj", "u", "cx"):
        np.testing.assert_array_equal(getattr(updated, name), getattr(fresh, name), err_msg=name)


def test_folded_polygons_are_those_no_centre_unfolds(monkeypatch):
    """``subdivide.folded_polygons`` searches only the polygons whose vertex average folds a
    quad: on the cuts of glyphs whose tight bends fold polygons (the tilt variant refines
    those cells before its rounds, ``level.cut_level``) it finds exactly the polygons the full
    centre search leaves folded, and some cut has one."""
    import core.level
    from core.subdivide import folded_polygons, polygon_worst_angles

    from .corpus import cases

    seen = []

    def recording(polys, memo=None):
        seen.append(polys)
        return folded_polygons(polys, memo)

    monkeypatch.setattr(core.level, "folded_polygons", recording)
    glyphs = list(cases("glyphs"))
    for case in (glyphs[0], glyphs[6]):
        valid = case.domain.validated(case.fill)
        core.quad_mesh(valid, size=valid.extent / 30, quality="tilt")
    folds = 0
    for polys in seen:
        worst, centres = polygon_worst_angles(polys)
        found = folded_polygons(polys)
        np.testing.assert_array_equal(found, centres[worst <= 0.0])
        folds += len(found)
    assert folds > 0 and len(seen) > 4
