"""Verdict's quad metrics (core.quality.verdict_metrics): known quads, and the properties of
the definitions on random convex quads."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import core
from core.cli import main as cli_main
from core.quality import VERDICT_ACCEPTABLE, verdict_metrics, verdict_summary

from .conftest import sample_path


def _one(points) -> dict:
    return {k: float(v[0]) for k, v in verdict_metrics(np.asarray([points], float)).items()}


@pytest.mark.parametrize(
    ("quad", "want"),
    [
        # unit square: the ideal
        (
            [(0, 0), (1, 0), (1, 1), (0, 1)],
            dict(scaled_jacobian=1, aspect_ratio=1, skew=0, taper=0, min_angle=90, max_angle=90),
        ),
        # 2 x 1 rectangle: aspect ½ · 2 · 6 / (2 + 2)
        ([(0, 0), (2, 0), (2, 1), (0, 1)], dict(scaled_jacobian=1, aspect_ratio=1.5, skew=0)),
        # rhombus with 60° corners: skew |cos 60°|, no taper, scaled Jacobian sin 60°
        (
            [(0, 0), (1, 0), (1.5, np.sqrt(3) / 2), (0.5, np.sqrt(3) / 2)],
            dict(scaled_jacobian=np.sqrt(3) / 2, skew=0.5, taper=0, min_angle=60, max_angle=120),
        ),
        # symmetric trapezoid: X1 = (3, 0), X2 = (0, 2), P0 - P1 + P2 - P3 = (-1, 0)
        ([(0, 0), (2, 0), (1.5, 1), (0.5, 1)], dict(skew=0, taper=0.5)),
    ],
)
def test_known_quads(quad, want):
    got = _one(quad)
    for key, value in want.items():
        assert got[key] == pytest.approx(value, abs=1e-12), key


corner_angles = st.lists(
    st.floats(0.0, 2 * np.pi, allow_nan=False), min_size=4, max_size=4, unique=True
)


@settings(max_examples=200, deadline=None, derandomize=True)
@given(
    t=corner_angles,
    radii=st.lists(st.floats(0.3, 3.0), min_size=4, max_size=4),
    angle=st.floats(0, 2 * np.pi),
    scale=st.floats(0.01, 100.0),
    shift=st.tuples(st.floats(-50, 50), st.floats(-50, 50)),
)
def test_similarity_invariance_and_ranges(t, radii, angle, scale, shift):
    """A quad with its corners on rays at sorted angles (counter-clockwise, not always convex)
    moved by a similarity keeps every metric; skew, taper, the scaled Jacobian and the angles
    do not depend on which corner is first (the aspect ratio's two cross products do); the
    scaled Jacobian is the least corner sine."""
    t = np.sort(t)
    quad = np.column_stack([np.cos(t), np.sin(t)]) * np.asarray(radii)[:, None]
    area = 0.5 * np.sum(quad[:, 0] * np.roll(quad[:, 1], -1) - np.roll(quad[:, 0], -1) * quad[:, 1])
    edges = np.linalg.norm(np.roll(quad, -1, axis=0) - quad, axis=1)
    if area < 1e-3 or edges.min() < 1e-2:  # a degenerate quad: no angle to measure
        return
    rot = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    moved = scale * quad @ rot.T + np.asarray(shift)
    a, b = _one(quad), _one(moved)
    for key in a:
        assert b[key] == pytest.approx(a[key], rel=1e-6, abs=1e-9), key
    shifted = _one(np.roll(quad, 1, axis=0))
    for key in ("skew", "taper", "scaled_jacobian", "min_angle", "max_angle"):
        assert shifted[key] == pytest.approx(a[key], rel=1e-6, abs=1e-9), key
    e1 = np.roll(quad, -1, axis=0) - quad
    e2 = np.roll(quad, 1, axis=0) - quad
    sines = (e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]) / (
        np.linalg.norm(e1, axis=1) * np.linalg.norm(e2, axis=1)
    )
    assert a["scaled_jacobian"] == pytest.approx(sines.min(), abs=1e-9)
    assert 0 <= a["skew"] <= 1 and a["taper"] >= 0 and a["aspect_ratio"] >= 1 - 1e-9


def test_summary_and_report_on_a_tilt_mesh(capsys, tmp_path):
    """quality="tilt" keeps [45°, 135°], so every quad is in Verdict's acceptable angle ranges
    and its scaled Jacobian at least sin 45°; --report prints each metric with its range."""
    domain = core.Domain.load(sample_path("flower")).validated()
    mesh = core.quad_mesh(domain, size=0.05, quality="tilt")
    summary = verdict_summary(mesh)
    assert set(summary) == set(VERDICT_ACCEPTABLE)
    assert summary["min_angle"][3] == 0 and summary["max_angle"][3] == 0
    assert summary["scaled_jacobian"][0] >= np.sin(np.radians(45)) - 1e-9
    args = ["mesh", str(sample_path("flower")), "--size", "0.05", "--quality", "tilt"]
    assert cli_main([*args, "-o", str(tmp_path / "f.json"), "--report"]) == 0
    out = capsys.readouterr().out
    for name, (lo, hi) in VERDICT_ACCEPTABLE.items():
        assert f"{name.replace('_', ' ')}: " in out and f"[{lo:g}, {hi:g}]: " in out
    assert "min angle: 45 / " in out and "[45, 90]: 100.0%" in out


@pytest.mark.parametrize(
    "name, quality", [("star", "paper"), ("countries", "tilt"), ("text", "paper")]
)
def test_the_report_says_where_the_worst_angle_is(name, quality, capsys, tmp_path):
    """--report names the angle farthest from 90° (smallest or largest), the quad it is in
    (its centre lies inside that quad, whose angles include it) and the stage that made it."""
    import shapely

    from core.quality import corner_angles

    domain = core.Domain.load(sample_path(name)).validated()
    size = domain.extent / 60
    mesh = core.quad_mesh(domain, size=size, quality=quality)
    angles = corner_angles(mesh.corners())
    farthest = angles.flat[np.argmax(np.abs(angles - 90.0))]
    args = ["mesh", str(sample_path(name)), "--size", f"{size!r}", "--quality", quality]
    assert cli_main([*args, "-o", str(tmp_path / "m.json"), "--report"]) == 0
    line = next(x for x in capsys.readouterr().out.splitlines() if x.startswith("worst angle:"))
    assert f"worst angle: {farthest:.2f}° in the quad at (" in line and "made by " in line
    x, y = (float(v) for v in line.split("(")[1].split(")")[0].split(","))
    holds = shapely.contains_xy(shapely.polygons(mesh.corners()), x, y)
    assert (np.abs(angles[holds] - farthest) < 1e-9).any(axis=1).any()


@pytest.mark.parametrize("name", ["text", "star", "flower", "countries"])
def test_the_report_says_how_closely_the_curves_are_carried(name, capsys, tmp_path):
    """--report --json gives the farthest distance of a curve's vertex from the mesh's edges on
    the curves (the boundary and the borders between regions) and how many of the curves'
    sharp vertices are mesh vertices: measured here on the mesh it wrote, they agree; --report
    says them in words."""
    import json

    import shapely

    from core.curves import Curves
    from core.mesh import border_edges_of

    domain = core.Domain.load(sample_path(name)).validated()
    size = domain.extent / 60
    out = tmp_path / "m.json"
    args = ["mesh", str(sample_path(name)), "--size", f"{size!r}", "-o", str(out)]
    assert cli_main([*args, "--report", "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    mesh = core.quad_mesh(domain, size=size)
    curves = Curves.of(domain)
    edges = border_edges_of(mesh.quads, mesh.regions, mesh.boundary_edges)
    tree = shapely.STRtree(shapely.linestrings(mesh.vertices[edges]))
    _, dist = tree.query_nearest(shapely.points(curves.xy), return_distance=True)
    assert rep["curve_deviation"] == pytest.approx(dist.max(), rel=1e-9, abs=1e-12)
    sharp = curves.xy[curves.turn > 30.0]
    gap = np.linalg.norm(sharp[:, None, :] - mesh.vertices[None], axis=2).min(axis=1)
    assert rep["corners"] == len(sharp)
    assert rep["corners_kept"] == int((gap < 1e-9 * domain.extent).sum())
    assert cli_main([*args, "--report"]) == 0
    text = capsys.readouterr().out
    assert "the mesh's boundary passes within" in text
    assert ("sharp vertices" in text) == (len(sharp) > 0)
