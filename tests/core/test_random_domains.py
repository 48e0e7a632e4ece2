"""Seeded random domains (hypothesis): star-shaped loops and loops with holes.

Each generated domain must mesh, and the mesh must pass every invariant.
"""

from __future__ import annotations

import math

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import core

from .invariants import assert_valid_mesh

SETTINGS = settings(
    max_examples=150, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow]
)


@st.composite
def smooth_star(draw, n=160):
    """A smooth star-shaped loop r(t) = 1 + Σ a_k cos(k t + φ_k), k ≤ 6, |Σ a_k| ≤ 0.45."""
    k = draw(st.integers(1, 6))
    amps = draw(st.lists(st.floats(0.0, 0.45 / k), min_size=k, max_size=k))
    phases = draw(st.lists(st.floats(0.0, 2 * math.pi), min_size=k, max_size=k))
    t = np.linspace(0, 2 * math.pi, n, endpoint=False)
    r = 1.0 + sum(a * np.cos((i + 1) * t + p) for i, (a, p) in enumerate(zip(amps, phases)))
    scale = draw(st.floats(0.5, 50.0))
    cx, cy = draw(st.floats(-100, 100)), draw(st.floats(-100, 100))
    return np.column_stack([cx + scale * r * np.cos(t), cy + scale * r * np.sin(t)]), scale


@given(smooth_star(), st.floats(1 / 60, 1 / 8), st.sampled_from(["grid", "normal"]))
@SETTINGS
def test_random_star_domains(star, frac, repel):
    loop, scale = star
    domain = core.Domain(curves=[loop]).validated()
    mesh = core.quad_mesh(domain, size=frac * domain.extent, repel=repel)
    assert_valid_mesh(mesh, domain)


@st.composite
def with_holes(draw):
    """A circle of radius 1 with 1–4 disjoint elliptic holes well inside it."""
    holes = []
    for _ in range(draw(st.integers(1, 4))):
        r = draw(st.floats(0.08, 0.3))
        cx, cy = draw(st.floats(-0.6, 0.6)), draw(st.floats(-0.6, 0.6))
        ecc = draw(st.floats(0.6, 1.0))
        if math.hypot(cx, cy) + r > 0.85:
            continue
        if any(math.hypot(cx - hx, cy - hy) < r + hr + 0.12 for hx, hy, hr in holes):
            continue
        holes.append((cx, cy, r))
        del ecc
    t = np.linspace(0, 2 * math.pi, 96, endpoint=False)
    loops = [np.column_stack([np.cos(t), np.sin(t)])]
    for cx, cy, r in holes:
        loops.append(np.column_stack([cx + r * np.cos(t), cy + 0.8 * r * np.sin(t)]))
    return loops


@given(with_holes(), st.floats(1 / 50, 1 / 10))
@SETTINGS
def test_random_domains_with_holes(loops, frac):
    domain = core.Domain(curves=loops).validated()
    mesh = core.quad_mesh(domain, size=frac * domain.extent)
    info = assert_valid_mesh(mesh, domain)
    assert info["area"] < math.pi
