"""Remembered results (``core/memo.py``): a row seen before gives the value it gave then, only
unseen rows are computed, and remembering changes no mesh — on the corpus's sharp-cornered
domains, where the tilt rounds cut each depth several times (its spokes and centres are what
is remembered)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

import core
from core.memo import Memo

from .corpus import cases
from .identity import mesh_hash


@settings(max_examples=30, deadline=None)
@given(st.lists(st.integers(0, 5), min_size=1, max_size=12), st.integers(0, 5))
def test_rows_compute_only_unseen_rows_and_repeat_the_seen(first, second_extra):
    memo, calls = Memo(), []
    table = np.arange(6.0)[:, None] * np.array([[1.0, -2.0, np.nan]])

    def double(fresh, inputs):
        calls.append(inputs[fresh, 0].tolist())
        return 2.0 * np.nan_to_num(inputs[fresh, :2]) + len(calls)  # differs per call

    rows = table[first]
    got = memo.rows("double", rows, lambda fresh: double(fresh, rows))
    # Each distinct row is computed once, in the first call; a repeat takes the first value.
    assert sorted(calls[0]) == sorted(set(calls[0])) == sorted(set(float(i) for i in first))
    for i, row in zip(first, got, strict=True):
        assert np.array_equal(row, got[first.index(i)])
    again = table[first + [second_extra]]
    got_again = memo.rows("double", again, lambda fresh: double(fresh, again))
    assert np.array_equal(got_again[: len(first)], got)
    new = second_extra not in first
    assert len(calls) == 1 + new and (not new or calls[1] == [float(second_extra)])


def test_remembering_changes_no_mesh(monkeypatch):
    """With the memo and with every row computed afresh (``Memo.rows`` forgetting), the same
    meshes to the last bit, both variants."""
    domains = [c for family in ("polygons", "stars") for c in cases(family, count=2)]
    remembered = {}
    for c in domains:
        valid = c.domain.validated(c.fill)
        for quality in ("paper", "tilt"):
            mesh = core.quad_mesh(valid, size=valid.extent / 30, quality=quality)
            remembered[c.name, quality] = mesh_hash(mesh, valid.extent, valid.bounds[:2])

    def forgetting(self, name, inputs, compute):
        return np.asarray(compute(np.arange(len(inputs))), np.float64).reshape(len(inputs), -1)

    monkeypatch.setattr(Memo, "rows", forgetting)
    for c in domains:
        valid = c.domain.validated(c.fill)
        for quality in ("paper", "tilt"):
            mesh = core.quad_mesh(valid, size=valid.extent / 30, quality=quality)
            assert mesh_hash(mesh, valid.extent, valid.bounds[:2]) == remembered[c.name, quality]
