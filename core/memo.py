"""Results remembered within one ``quad_mesh`` call (docs/design.md section 9).

Refinement rounds cut depth 0 again, and the tilt rounds (``tilt.tilt_rounds``) cut a depth
up to ``TILT_ROUNDS`` times with a few corners moved: most of what a round computes was
computed by the one before. ``Memo.get`` remembers whole results by key; ``Memo.rows``
remembers, row by row, the results of a computation whose every output row depends on its
input row alone (the spokes chosen in one wedge of a kept vertex, ``spokes._choose_spokes``; the
centre searched for one polygon, ``subdivide.polygon_worst_angles``), keyed by the row's exact
bytes: a row seen before gives the value it gave then, bit for bit, so remembering changes no
mesh.
"""

from __future__ import annotations

from collections.abc import Callable, Hashable

import numpy as np


class Memo:
    """Remembered results, by key; one per ``quad_mesh`` call."""

    def __init__(self):
        self._values: dict = {}
        self._rows: dict[Hashable, dict[bytes, np.ndarray]] = {}

    def get(self, key: Hashable, compute: Callable[[], object]):
        """The value for ``key``, computed once."""
        if key not in self._values:
            self._values[key] = compute()
        return self._values[key]

    def rows(
        self, name: Hashable, inputs: np.ndarray, compute: Callable[[np.ndarray], np.ndarray]
    ) -> np.ndarray:
        """``(n, c)`` float results for the ``inputs (n, m)`` float rows: ``compute(fresh)``
        gives ``(k, c)`` for the row indices ``fresh (k,)`` of the distinct rows not seen
        before under ``name`` (it is called once, or not at all when every row was seen).
        Each result row must depend on its input row alone."""
        table = self._rows.setdefault(name, {})
        keys = row_keys(inputs)
        if not keys:
            return np.asarray(compute(np.zeros(0, np.int64)), np.float64)
        first_at: dict[bytes, int] = {}
        for i, k in enumerate(keys):
            if k not in table:
                first_at.setdefault(k, i)
        if first_at:
            fresh = np.fromiter(first_at.values(), np.int64, len(first_at))
            made = np.asarray(compute(fresh), np.float64).reshape(len(fresh), -1)
            table.update(zip(first_at, made, strict=True))
        return np.array([table[k] for k in keys])


def row_keys(inputs: np.ndarray) -> list[bytes]:
    """Each row's exact bytes (``(n, m)`` float64 rows; NaN padding compares equal)."""
    a = np.ascontiguousarray(inputs, np.float64)
    if a.shape[0] == 0:
        return []
    return a.view(np.dtype((np.void, a.shape[1] * a.itemsize))).ravel().tolist()
