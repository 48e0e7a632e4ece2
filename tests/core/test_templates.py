"""The two-refinement templates as data (paper 2.4, docs/design.md section 0): each entry
checked on its own."""

from __future__ import annotations

import numpy as np
import pytest

from core.quality import corner_angles
from core.templates import E_BIT, N_BIT, NODE_OFFSET, S_BIT, TEMPLATES, W_BIT

# Side bits → the local midpoint node on that side (mS=4, mE=5, mN=6, mW=7).
SIDE_NODE = {S_BIT: 4, E_BIT: 5, N_BIT: 6, W_BIT: 7}


def quads_of(bits):
    loc = np.asarray(TEMPLATES[bits])
    return NODE_OFFSET[loc].astype(float) / 2.0  # unit square, (q, 4, 2)


def test_exactly_the_eight_even_patterns():
    even = [b for b in range(16) if bin(b).count("1") % 2 == 0]
    assert sorted(TEMPLATES) == even


@pytest.mark.parametrize("bits", sorted(TEMPLATES))
def test_template_tiles_the_square_ccw_within_45_135(bits):
    c = quads_of(bits)
    x, y = c[..., 0], c[..., 1]
    area = 0.5 * (x * np.roll(y, -1, axis=1) - np.roll(x, -1, axis=1) * y).sum(axis=1)
    assert np.all(area > 0), "not counter-clockwise"
    assert area.sum() == pytest.approx(1.0)
    ang = corner_angles(c)
    assert ang.min() >= 45 - 1e-9 and ang.max() <= 135 + 1e-9


@pytest.mark.parametrize("bits", sorted(TEMPLATES))
def test_template_uses_exactly_the_split_sides(bits):
    used = set(np.asarray(TEMPLATES[bits]).ravel().tolist())
    for bit, node in SIDE_NODE.items():
        assert (node in used) == bool(bits & bit)


#: The square's sides as local nodes (start corner, midpoint, end corner), counter-clockwise.
SIDES = {S_BIT: (0, 4, 1), E_BIT: (1, 5, 2), N_BIT: (2, 6, 3), W_BIT: (3, 7, 0)}


@pytest.mark.parametrize("bits", sorted(TEMPLATES))
def test_template_is_conforming_inside(bits):
    """Inside the square every edge is shared by two quads, once each way; the edges used once
    are exactly the square's sides, split at the midpoint of each split side; and no node lies
    inside another quad's edge (no hanging node)."""
    q = np.asarray(TEMPLATES[bits])
    directed = {(int(a), int(b)) for a, b in zip(q.ravel(), np.roll(q, -1, axis=1).ravel())}
    assert len(directed) == 4 * len(q), "a directed edge is used twice"
    once = {e for e in directed if e[::-1] not in directed}
    expected = set()
    for bit, (a, m, b) in SIDES.items():
        expected |= {(a, m), (m, b)} if bits & bit else {(a, b)}
    assert once == expected
    xy = NODE_OFFSET.astype(float) / 2.0
    used = np.unique(q)
    for a, b in directed:
        pa, pb = xy[a], xy[b]
        for v in used:
            if v in (a, b):
                continue
            t = np.dot(xy[v] - pa, pb - pa) / np.dot(pb - pa, pb - pa)
            off = np.cross(pb - pa, xy[v] - pa)
            assert not (0 < t < 1 and abs(off) < 1e-12), f"node {v} hangs on edge {a}-{b}"
