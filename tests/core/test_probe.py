"""Probes (``core/probe.py``): a window of cells cut alone says what the whole depth's cut says
near the vertices it asks about (docs/design.md section 6a)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

import core
from core.keys import pack
from core.level import cut_level
from core.options import Settings, StageTimer
from core.pipeline import mesh_job
from core.probe import PROBE_NEAR, WindowScope, undemotable

SIZE = 0.1


def _notched_square(tip_x: float, depth: float, width: float, kink: float) -> core.ValidDomain:
    """A 2 × 2 square with a triangular notch ``depth`` × ``width`` (× SIZE) into its bottom
    side, its tip at ``tip_x``, and its top side bent by ``kink`` degrees at its middle."""
    tip = np.array([tip_x, depth * SIZE])
    half = width * SIZE / 2.0
    drop = np.tan(np.radians(kink / 2.0))
    pts = [[0, 0], [tip_x - half, 0], tip, [tip_x + half, 0], [2, 0], [2, 2 - drop]]
    pts += [[1, 2], [0, 2 - drop]]
    return core.Domain(curves=[np.array(pts, float)]).validated()


def _job(domain):
    options = dict(repel="grid", delta=0.25, grading=1, sharp_angle=30.0, quality="paper")
    options.update(refinement="auto", min_size=None, max_size=None, size_field=None)
    options.update(size_from_curvature=None, max_elements=5_000_000)
    return mesh_job(domain, Settings.checked(domain, SIZE, **options), StageTimer(None))


def _near_conflicts(got, xy: np.ndarray) -> np.ndarray:
    if got.ok:
        return np.zeros(len(xy), bool)
    gap = np.abs(xy[:, None, :] - got.places()[None, :, :]).max(axis=2)
    return (gap <= PROBE_NEAR * SIZE).any(axis=1)


@settings(max_examples=25, deadline=None, derandomize=True)
@given(
    tip_x=st.floats(0.8, 1.2),
    depth=st.floats(0.5, 4.0),
    width=st.floats(0.8, 2.5),
    kink=st.floats(32.0, 80.0),
)
def test_a_probe_window_says_what_the_whole_cut_says_near_its_vertices(tip_x, depth, width, kink):
    """With the notch's and the kink's vertices demoted, the probe's window has a conflict near
    a vertex exactly where the whole depth's cut (every cell of the domain, same demoted
    vertices) has one: the window is wide enough that its own edge changes nothing there. A
    notch deeper than the cell is not carried by chords at some positions (excursions, tight
    bends), a kink of at most 80° on a straight side always is."""
    domain = _notched_square(tip_x, depth, width, kink)
    job = _job(domain)
    curves = job.curves
    idx = np.flatnonzero(job.kept(SIZE) & ~curves.fixed)
    corner = (curves.xy[idx] % 2.0 == 0.0).all(axis=1)  # the square's own corners stay kept
    idx = idx[~corner]
    xy = curves.xy[idx]
    n = job.base.n
    ix, iy = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    whole = np.sort(pack(ix.ravel(), iy.ravel()))
    full = cut_level(job, 0, WindowScope(whole, idx))
    expected = set(idx[_near_conflicts(full, xy)].tolist())
    assert set(undemotable(job, 0, idx).tolist()) == expected
    top = xy[:, 1] > 1.0
    assert not (set(idx[top].tolist()) & expected), "a kink on a straight side needs no corner"
