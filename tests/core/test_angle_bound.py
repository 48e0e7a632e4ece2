"""Issue 6: the angle guarantee of ``quality="tilt"`` on random smooth domains (hypothesis).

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
from core.quality import corner_angles

from .invariants import assert_valid_mesh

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
