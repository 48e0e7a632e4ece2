"""Hanging curves, isolated points, sharp features, pinched and self-crossing loops (issue 3).

Paper section 2.3.1 and Fig. 6: a kept vertex (a sharp corner, a junction, a hanging curve's
free end) or an isolated point is a mesh vertex exactly, and its cell is split around it first.
Open curves inside a region are carried on mesh edges without splitting the region.
"""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from hypothesis import assume, given, settings
from hypothesis import strategies as st

import core
from core import Curve, Domain
from core import tolerances as tol
from core.curves import Curves
from core.domain import circle
from core.geometry import point_line_distance
from core.keys import cell_keys, key_cells
from core.quadtree import Grid
from core.quality import corner_angles
from core.repel import CornerPositions, Repelled, clear_kept

from .conftest import square
from .invariants import assert_valid_mesh, quad_areas

SIZES = (0.1, 0.05, 0.02)


def meshed(curves, size, points=(), fill="evenodd", **kw):
    d = Domain(curves=curves, points=points).validated(fill)
    m = core.quad_mesh(d, size=size, **kw)
    assert_valid_mesh(m, d)
    return d, m


def edge_length_on_segment(mesh, a, b, eps=1e-9):
    """Total length of mesh edges lying on the straight segment a → b."""
    q = mesh.quads
    e = np.unique(
        np.sort(np.stack([q, np.roll(q, -1, axis=1)], axis=2).reshape(-1, 2), axis=1), axis=0
    )
    p, r = mesh.vertices[e[:, 0]], mesh.vertices[e[:, 1]]
    d = (b - a) / np.linalg.norm(b - a)
    off = lambda x: np.abs((x - a)[:, 0] * d[1] - (x - a)[:, 1] * d[0])  # noqa: E731
    on = (off(p) < eps) & (off(r) < eps)
    return float(np.linalg.norm(p[on] - r[on], axis=1).sum())


def angles_at(mesh, xy):
    """Angles of the quad corners at the mesh vertex at ``xy`` (input coordinates are rounded
    to 1e-10 × extent, so within that)."""
    gap = np.abs(mesh.vertices - xy).max(axis=1)
    assert gap.min() <= 1e-9, f"no mesh vertex at {xy}"
    v = int(np.argmin(gap))
    ang = corner_angles(mesh.corners())
    return ang[mesh.quads == v]


@pytest.mark.parametrize("size", SIZES)
def test_square_with_a_crack(size):
    crack = np.array([[0.2, 0.5], [0.55, 0.6]])
    d, m = meshed([square(), Curve(crack, closed=False)], size)
    assert d.arrangement.n_regions == 1 and set(m.regions.tolist()) == {0}
    assert quad_areas(m).sum() == pytest.approx(1.0)
    # Carried on both sides: the edges along the crack add up to its length.
    assert edge_length_on_segment(m, *crack) == pytest.approx(np.linalg.norm(crack[1] - crack[0]))
    # The free ends are vertices, surrounded by quads (their angles add up to 360°).
    for tip in crack:
        assert angles_at(m, tip).sum() == pytest.approx(360.0)


@pytest.mark.parametrize("size", SIZES)
def test_cracks_from_the_boundary_and_across_do_not_split_the_region(size):
    inward = Curve(np.array([[0.0, 0.5], [0.6, 0.55]]), closed=False)
    across = Curve(np.array([[-0.2, 0.3], [1.2, 0.7]]), closed=False)  # clipped to the square
    d, m = meshed([square(), inward, across], size)
    assert d.arrangement.n_regions == 1 and set(m.regions.tolist()) == {0}
    inside = np.array([[0.0, 0.3 + 0.4 * 0.2 / 1.4], [1.0, 0.7 - 0.4 * 0.2 / 1.4]])
    assert edge_length_on_segment(m, *inside) == pytest.approx(
        np.linalg.norm(inside[1] - inside[0])
    )


def test_curved_crack_in_a_circle():
    x = np.linspace(-0.6, 0.6, 50)
    d, m = meshed([circle(1.0, 128), Curve(np.column_stack([x, 0.3 * np.sin(5 * x)]), False)], 0.05)
    assert set(m.regions.tolist()) == {0}


@pytest.mark.parametrize("size", SIZES)
def test_twenty_scattered_points_in_a_circle_are_vertices(size):
    rng = np.random.default_rng(1)
    r, a = np.sqrt(rng.uniform(0, 0.8, 20)), rng.uniform(0, 2 * np.pi, 20)
    pts = np.column_stack([r * np.cos(a), r * np.sin(a)])
    d, m = meshed([circle(1.0, 128)], size, points=pts)
    assert len(d.points) == 20
    for p in pts:  # assert_valid_mesh checks each is a vertex; each is also surrounded
        assert angles_at(m, p).sum() == pytest.approx(360.0)


def test_a_point_on_a_curve_becomes_a_kept_vertex():
    d, m = meshed([square()], 0.1, points=[[0.5, 0.0], [0.5, 0.5]])
    assert len(d.kept) == 1 and len(d.points) == 1
    assert angles_at(m, np.array([0.5, 0.0])).sum() == pytest.approx(180.0)
    ang = corner_angles(m.corners())
    assert ang.min() >= 45.0 - 1e-9 and ang.max() <= 135.0 + 1e-9  # measured: exactly


def star(n=5, tip_deg=36.0):
    """A regular star polygon whose outer tips have angle ``tip_deg``."""
    tip = np.radians(tip_deg)
    # Tip at (0, 1), inner vertices at radius r, angle pi/n off: solve the tip angle for r.
    lo, hi = 1e-3, 1.0
    for _ in range(80):
        r = 0.5 * (lo + hi)
        a1 = np.array([r * np.sin(np.pi / n), r * np.cos(np.pi / n)]) - [0.0, 1.0]
        got = 2 * np.arctan2(abs(a1[0]), abs(a1[1]))
        lo, hi = (r, hi) if got < tip else (lo, r)
    ang = np.pi / 2 + np.arange(2 * n) * np.pi / n
    rad = np.where(np.arange(2 * n) % 2 == 0, 1.0, r)
    return np.column_stack([rad * np.cos(ang), rad * np.sin(ang)])


@pytest.mark.parametrize("size", SIZES)
def test_star_tips_keep_the_input_angle(size):
    outline = star()
    d, m = meshed([outline], size)
    for tip in outline[::2]:
        at = angles_at(m, tip)
        assert at.sum() == pytest.approx(36.0, abs=1e-6)
        assert len(at) == 1  # one quad fills the tip: its angle is the input angle
    # Elsewhere the worst angle is measured, not bounded by the input (docs/design.md §12).
    ang = corner_angles(m.corners())
    assert ang.min() >= 10.0 and ang.max() <= 170.0


@pytest.mark.parametrize("size", SIZES)
def test_two_countries_sharing_a_border(size):
    y = np.linspace(-1, 1, 40)
    border = np.column_stack([0.1 * np.sin(3 * y), y])
    west = np.vstack([[-1, -1], border[:-1], [-1, 1]])  # border[0] = (0,-1)… border[-1] = (0,1)
    west = np.vstack([[-1, -1], border, [-1, 1]])
    east = np.vstack([border[::-1], [1, -1], [1, 1]])[
        [*range(len(border)), len(border), len(border) + 1]
    ]
    east = np.vstack([[1, -1], [1, 1], border[::-1]])
    d, m = meshed([west, east], size, fill="union")
    assert d.arrangement.n_regions == 2
    assert quad_areas(m).sum() == pytest.approx(4.0, rel=1e-9)
    for r in (0, 1):
        assert quad_areas(m)[m.regions == r].sum() == pytest.approx(2.0, abs=0.02)


@pytest.mark.parametrize("fill", ["evenodd", "union"])
def test_squares_touching_at_a_corner(fill):
    d, m = meshed([square(), square(1.0, (1.0, 1.0))], 0.1, fill=fill)
    assert d.arrangement.n_regions == 2
    assert angles_at(m, np.array([1.0, 1.0])).sum() == pytest.approx(180.0)  # 90° + 90°
    assert set(m.regions.tolist()) == {0, 1}


@pytest.mark.parametrize("size", SIZES)
def test_figure_eight(size):
    t = np.linspace(0, 2 * np.pi, 200, endpoint=False)
    lemniscate = np.column_stack([np.cos(t), np.sin(t) * np.cos(t)]) / (1 + np.sin(t) ** 2)[:, None]
    d, m = meshed([lemniscate], size)
    assert d.arrangement.n_regions == 2
    # The lobes meet at the crossing at right angles (the polyline's chords: within 1°).
    assert angles_at(m, np.array([0.0, 0.0])).sum() == pytest.approx(180.0, abs=1.0)
    lobes = [quad_areas(m)[m.regions == r].sum() for r in (0, 1)]
    assert lobes[0] == pytest.approx(lobes[1], rel=1e-3)
    assert sum(lobes) == pytest.approx(1.0, rel=0.01)  # the lemniscate of a = 1 encloses 1


def test_thin_lobe_at_a_self_crossing():
    """Found by fuzzing: a chord ending at a junction at the end of an open chain searched one
    segment past the chain's end for its midpoint on the curve, wrapped to the chain's first
    segment and put the midpoint on another chord (a T-junction)."""
    outline = np.array([[1.0, 0.25], [0.65625, 0.8125], [0.78125, 0.625], [0.0, 0.0]])
    box = square(1.5, (-0.25, -0.25))
    stub = Curve(np.array([[0.0, 0.0], [0.0, 0.125]]), closed=False)
    meshed([box, outline, stub], 0.1)


def _sawtooth_square(side: float, period: float, amplitude: float) -> np.ndarray:
    """A square of ``side`` whose edges carry a sawtooth of ``period`` and ``amplitude``
    (outwards), counter-clockwise: the vertices turn by 2·atan(2·amplitude / period)."""
    teeth = int(round(side / period))
    t = np.arange(2 * teeth) / (2 * teeth)
    bump = np.where(np.arange(2 * teeth) % 2 == 1, amplitude, 0.0)
    edges = []
    for (ax, ay), (dx, dy) in (
        ((0, 0), (1, 0)),
        ((1, 0), (0, 1)),
        ((1, 1), (-1, 0)),
        ((0, 1), (0, -1)),
    ):
        nx, ny = dy, -dx  # outward normal of a counter-clockwise edge
        edges.append(
            np.column_stack([ax + dx * t + nx * bump / side, ay + dy * t + ny * bump / side]) * side
        )
    return np.concatenate(edges)


@settings(max_examples=25, deadline=None)
@given(
    period=st.floats(0.004, 0.02),
    ratio=st.floats(0.35, 0.6),
    cells=st.floats(8.0, 20.0),
)
def test_a_zigzag_finer_than_a_cell_is_no_corner(period, ratio, cells):
    """Corners are measured at the cell's scale (docs/design.md section 5c): a square whose
    edges zigzag with teeth much smaller than the cell keeps one vertex at each of its four
    corners (a few where its teeth make the corner two kinks further apart than KEPT_MERGE)
    and none along its edges, though nearly every vertex turns by more than 30°; at a cell
    size below the teeth's period the teeth are corners again."""
    loop = _sawtooth_square(1.0, period, ratio * period)
    curves = Curves.of(Domain(curves=[Curve(loop)]).validated())
    assert (curves.turn > 30.0).mean() > 0.95
    s = cells * period
    kept = curves.xy[curves.kept(30.0, s)]
    corners = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
    dist = np.linalg.norm(kept[:, None, :] - corners[None], axis=2)
    assert (dist.min(axis=1) < s).all(), "a vertex along an edge is kept"
    assert len(set(dist.argmin(axis=1))) == 4, "a corner is lost"
    assert len(kept) <= 4 * (1 + 2 * tol.KEPT_SCALE / tol.KEPT_MERGE)
    fine = curves.kept(30.0, period / 2.0)
    assert fine.sum() > 0.5 * len(loop) * 0.25  # most tooth tips are corners at that size


@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(0, 10**6),
    n=st.integers(4, 9),
)
def test_a_clean_polygon_keeps_every_corner(seed, n):
    """A star-shaped polygon (convex or not) keeps every corner that turns by more than 35°
    at a cell size of half its shortest edge."""
    rng = np.random.default_rng(seed)
    angles = np.sort(rng.uniform(0.0, 2 * np.pi, n))
    assume(np.diff(angles, append=angles[0] + 2 * np.pi).max() < 0.9 * np.pi)  # star-shaped
    radius = rng.uniform(0.6, 1.0, n)
    pts = np.column_stack([radius * np.cos(angles), radius * np.sin(angles)])
    curves = Curves.of(Domain(curves=[Curve(pts)]).validated())
    edge = np.linalg.norm(np.roll(pts, -1, axis=0) - pts, axis=1).min()
    turning = curves.turn > 35.0
    assume(turning.any() and edge > 0.05)
    s = edge / 2.0
    kept = curves.kept(30.0, s)
    assert kept[turning].all()


@pytest.mark.parametrize("quality", ["paper", "tilt"])
@pytest.mark.parametrize("period, ratio", [(0.01, 0.4), (0.0125, 0.55), (0.008, 0.35)])
def test_a_zigzag_outline_meshes_at_the_size_asked(period, ratio, quality):
    """Detail smaller than a cell is carried by chords (issue 16 item 2): the zigzag square
    meshes unrefined at 8–12 teeth per cell, every boundary vertex on the zigzag, half of the
    boundary on edges of half the size asked. What the report says of it is what it is: the
    boundary passes within ``curve_deviation`` of every tooth (measured here; within the chord
    check's quarter cell, about two teeth high next to a corner), and of the teeth, which
    nearly all turn more than 30°, few are mesh vertices: the square's corners and the tips
    that a chord's midpoint lands on."""
    from core.quality import boundary_size

    amplitude = ratio * period
    loop = _sawtooth_square(1.0, period, amplitude)
    s = 10 * period
    d, m = meshed([Curve(loop)], s, quality=quality)
    assert m.stats["refinements"] == 0
    assert 0.35 <= boundary_size(m) / s <= 0.65
    edges = shapely.STRtree(shapely.linestrings(m.vertices[m.boundary_edges]))
    _, dist = edges.query_nearest(shapely.points(loop), return_distance=True)
    assert m.stats["curve_deviation"] == pytest.approx(dist.max(), abs=1e-9)  # validation snaps
    assert amplitude / 2 < m.stats["curve_deviation"] <= tol.MAX_CHORD_DEVIATION * s
    assert m.stats["corners"] > 0.95 * len(loop)
    assert 4 <= m.stats["corners_kept"] < 0.2 * m.stats["corners"]


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 10**6),
    n=st.integers(2, 40),
    pins=st.integers(0, 8),
)
def test_corners_closer_than_a_cell_are_one_corner(seed, n, pins):
    """Issue 16 item 2's policy, on random kept vertices in a few cells (a fifth of them fixed:
    junctions, input points), a curve through them and pinned corners nearby: of the vertices
    in one cell only the one of highest priority (the one turning most) stays a corner, and
    every one that stays keeps ``MIN_KEPT_CLEARANCE`` from its cell's sides once every push
    and pin is done (fixed ones two to a cell are left to the cut, which refines them)."""
    rng = np.random.default_rng(seed)
    grid = Grid(origin=np.zeros(2), size=1.0, levels=4)
    xy = rng.uniform(2.0, 8.0, (n, 2))
    priority = np.where(rng.random(n) < 0.2, np.inf, rng.uniform(30.0, 180.0, n))
    tree = shapely.STRtree([shapely.linestrings(xy[np.argsort(xy[:, 0])])])
    pin_keys = np.unique(cell_keys(rng.integers(2, 9, (pins, 2))))
    pin_cells = key_cells(pin_keys)
    pin_xy = grid.xy(pin_cells[:, 0], pin_cells[:, 1]) + rng.uniform(-0.2, 0.2, (len(pin_keys), 2))
    unmoved = Repelled(np.zeros(0, np.int64), np.zeros((0, 2)), np.zeros((0, 2)))
    moved, demoted = clear_kept(unmoved, grid, xy, tree, tol.DELTA, priority, (pin_keys, pin_xy))
    corner_xy = CornerPositions(grid, moved.pinned(pin_keys, pin_xy))
    cell = grid.cell_of(xy)
    key = cell_keys(cell)
    stays = ~demoted & np.isfinite(priority)
    for k in np.unique(key[stays]):
        here = key == k
        assert (stays & here).sum() == 1, "two corners stay in one cell"
        assert priority[stays & here][0] == priority[here].max(), "not the one turning most"
    quad = [corner_xy(cell + o) for o in ([0, 0], [1, 0], [1, 1], [0, 1])]
    clearance = np.min(
        [point_line_distance(xy, quad[i], quad[(i + 1) % 4]) for i in range(4)], axis=0
    )
    assert (clearance[stays] >= tol.MIN_KEPT_CLEARANCE * grid.size - 1e-12).all()
