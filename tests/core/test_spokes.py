"""The Fig. 6 spokes (``core/spokes.py``): scoring each candidate set by the parts between
pairs of its wedge's rays, measured once per pair, gives the same worst corners as measuring
every set's parts — on the wedges the corpus's sharp-cornered domains make, both variants."""

from __future__ import annotations

import numpy as np
import pytest

import core
from core import spokes

from .corpus import cases


@pytest.mark.parametrize("quality", ["paper", "tilt"])
def test_parts_by_ray_pairs_equal_parts_by_set(monkeypatch, quality):
    compared = []
    choose = spokes._choose_in

    def checking(cand, w, star_xy, table, widest_part):
        rays, ray_end, _ok, _score, _used, wedge_rays = spokes._candidate_sets(cand, w, table)
        if wedge_rays is not None:
            each = spokes._worst_part_corner(cand, w, star_xy, rays, ray_end)
            by_pairs = spokes._worst_part_by_pairs(cand, w, star_xy, wedge_rays)
            assert np.array_equal(each, by_pairs)
            compared.append(len(w.star))
        return choose(cand, w, star_xy, table, widest_part)

    monkeypatch.setattr(spokes, "_choose_in", checking)
    for c in (c for family in ("polygons", "stars", "ltu") for c in cases(family, count=3)):
        valid = c.domain.validated(c.fill)
        core.quad_mesh(valid, size=valid.extent / 30, quality=quality)
    assert sum(compared) > 20  # wedges at kept corners were compared
