"""A depth's zones in pieces (``core/pieces.py``): separate parts of a zone are cut apart, a
round cuts again only the parts it changed, and the joined cut is a valid depth (issue 16 item
1; docs/design.md section 6a)."""

from __future__ import annotations

from collections import Counter

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import core
import core.pieces as pieces
from core.keys import cell_keys, key_cells
from core.zonemap import Zones

from .invariants import assert_valid_mesh

T = np.linspace(0.0, 2 * np.pi, 400, endpoint=False)


def _reachable(cells: np.ndarray, start: int, reach: int) -> set[int]:
    """The cells joined to ``cells[start]`` through steps of at most ``reach`` (Chebyshev)."""
    seen, todo = {start}, [start]
    while todo:
        here = cells[todo.pop()]
        near = np.flatnonzero(np.abs(cells - here).max(axis=1) <= reach)
        for j in near.tolist():
            if j not in seen:
                seen.add(j)
                todo.append(j)
    return seen


@settings(max_examples=60, deadline=None, derandomize=True)
@given(
    cells=st.lists(
        st.tuples(st.integers(0, 40), st.integers(0, 40)), min_size=1, max_size=80, unique=True
    ),
    finer=st.lists(st.integers(0, 10_000), max_size=40),
)
def test_the_pieces_of_a_depth_are_its_connected_parts(cells, finer):
    """The pieces partition the depth's region: each is one connected part (steps of at most
    ``PIECE_GAP`` coarse cells), cells of two pieces are further apart than that, and each
    piece holds exactly the finer cells inside it."""
    region = np.unique(cell_keys(np.array(cells)))
    coarse = key_cells(region)
    kids = np.array([[2 * x + (i & 1), 2 * y + (i >> 1)] for x, y in coarse for i in range(4)])
    fine = np.unique(cell_keys(kids[np.unique(np.array(finer, int) % len(kids))]))
    zones = Zones((np.zeros(0, np.int64), region, fine))
    got = pieces.zone_pieces(zones, 2)
    held = np.concatenate([p.refined_at(1) for p in got])
    assert np.array_equal(np.sort(held), region)
    assert np.array_equal(np.sort(np.concatenate([p.refined_at(2) for p in got])), fine)
    for p in got:
        mine = key_cells(p.refined_at(1))
        index = np.flatnonzero(np.isin(region, p.refined_at(1)))
        assert _reachable(coarse, int(index[0]), pieces.PIECE_GAP) == set(index.tolist())
        others = key_cells(np.setdiff1d(region, p.refined_at(1)))
        if len(others):
            gap = np.abs(mine[:, None, :] - others[None, :, :]).max(axis=2)
            assert gap.min() > pieces.PIECE_GAP
        parents = cell_keys(key_cells(p.refined_at(2)) >> 1)
        assert np.isin(parents, p.refined_at(1)).all()


def _two_holes(direction: float, wide: float, narrow: float) -> core.ValidDomain:
    """A unit circle with two holes of radius 0.25 near it on opposite sides: one ``wide``
    from the outline (resolved in a round or two), one ``narrow`` (several halvings)."""
    holes = []
    for angle, gap in ((direction, wide), (direction + np.pi, narrow)):
        centre = (1.0 - 0.25 - gap) * np.array([np.cos(angle), np.sin(angle)])
        holes.append((centre + 0.25 * np.column_stack([np.cos(T), np.sin(T)]))[::-1])
    outline = np.column_stack([np.cos(T), np.sin(T)])
    return core.Domain(curves=[outline, *holes]).validated()


@settings(
    max_examples=6, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow]
)
@given(
    direction=st.floats(0.0, 2 * np.pi),
    wide=st.floats(0.0025, 0.004),
    narrow=st.floats(0.0004, 0.0008),
)
def test_a_round_cuts_again_only_the_pieces_it_changes(direction, wide, narrow):
    """Two narrow places on opposite sides of a circle, one needing a halving or two, the
    other five: a piece of the zone at the first is cut again only when its own cells change,
    never for its border pins alone, whatever the coarser depths' cuts did elsewhere in the
    rounds the other place takes (their cuts and corners are local). The mesh keeps every
    invariant."""
    wide_at = (1.0 - 0.25 - wide) * np.array([np.cos(direction), np.sin(direction)])
    last, recut_for_pins, cuts = {}, [], Counter()
    original = pieces.cut_level

    def watched(job, d, scope):
        cuts[d] += 1
        if d == 0:
            return original(job, d, scope)
        cells = key_cells(scope.zones.refined_at(d - 1))
        centre = job.base.halved(d - 1).xy(cells[:, 0] + 0.5, cells[:, 1] + 0.5).mean(axis=0)
        if np.linalg.norm(centre - wide_at) < 0.5:
            name = pieces.piece_name(scope.zones, scope, d)
            if d in last and last[d][:2] == name[:2]:
                recut_for_pins.append(d)
            last[d] = name
        return original(job, d, scope)

    domain = _two_holes(direction, wide, narrow)
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(pieces, "cut_level", watched)
        mesh = core.quad_mesh(domain, size=0.05, quality="paper")
    assert_valid_mesh(mesh, domain)
    assert mesh.stats["refinement"] == "zones"
    assert last, "the wide place refines in a zone of its own"
    assert sum(n for d, n in cuts.items() if d) >= 4, "the narrow place takes rounds"
    assert not recut_for_pins, recut_for_pins
