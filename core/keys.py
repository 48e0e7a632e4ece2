"""Integer keys: the exact topology every stage shares (ARCHITECTURE.md section 2).

Points of the lattice and of the *doubled* lattice (units of s/2, where cell sides have their
middles) are packed into one int64 each: ``pack(ix, iy) = ix * 2**32 + iy``. A cell is keyed by
its lower-left corner. Nodes that are not on the doubled lattice — crossings, kept vertices,
midpoints of partial sides and chords, polygon centres — get keys at or above ``NONGRID``, so
the two key spaces never meet. Floats never decide topology: two nodes are one when their keys
are equal.

This module holds the packing, the cell neighbourhoods (``dilate``, ``cells_around``) and the
one sorted lookup every stage uses (``KeyTable``).
"""

from __future__ import annotations

import numpy as np

#: Multiplier packing an (x, y) pair of non-negative integer coordinates into one int64 key.
KEY = np.int64(1) << 32

#: Keys at or above this are nodes that are not on the doubled lattice (crossings, kept
#: vertices, midpoints of partial sides and chords, polygon centres).
NONGRID = np.int64(1) << 62


def pack(ix: np.ndarray, iy: np.ndarray) -> np.ndarray:
    """One int64 key per integer point: ``ix * 2**32 + iy`` (coordinates must be < 2**31)."""
    return np.asarray(ix, dtype=np.int64) * KEY + np.asarray(iy, dtype=np.int64)


def unpack(key: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The ``(ix, iy)`` integer coordinates of packed keys (the inverse of ``pack``)."""
    key = np.asarray(key, dtype=np.int64)
    return key // KEY, key % KEY


def grid_key(ix2: np.ndarray, iy2: np.ndarray) -> np.ndarray:
    """Key of a point of the doubled lattice (coordinates in units of s/2: lattice corners
    have even coordinates, side middles one odd, cell centres two)."""
    return pack(ix2, iy2)


def cell_keys(cells: np.ndarray) -> np.ndarray:
    """``(k,)`` keys of the cells ``(k, 2)``."""
    cells = np.asarray(cells, np.int64).reshape(-1, 2)
    return pack(cells[:, 0], cells[:, 1])


def key_cells(keys: np.ndarray) -> np.ndarray:
    """``(k, 2)`` cells of the keys ``(k,)`` (the inverse of ``cell_keys``)."""
    return np.column_stack(unpack(keys))


def unique_cells(cells: np.ndarray) -> np.ndarray:
    """``np.unique(cells, axis=0)`` through packed keys (same order, several times faster;
    keys need non-negative coordinates, which cells inside the grid have)."""
    if len(cells) == 0 or cells.min() < 0:
        return np.unique(cells, axis=0)
    return key_cells(np.unique(cell_keys(cells)))


def dilate(cells: np.ndarray, ring: int, limit: int) -> np.ndarray:
    """Sorted unique keys of every cell within ``ring`` (Chebyshev) of ``cells (k, 2)``, clipped
    to ``[0, limit)`` in both coordinates."""
    offs = np.arange(-ring, ring + 1)
    dx, dy = np.meshgrid(offs, offs, indexing="ij")
    x = (cells[:, 0:1] + dx.ravel()[None, :]).ravel()
    y = (cells[:, 1:2] + dy.ravel()[None, :]).ravel()
    ok = (x >= 0) & (y >= 0) & (x < limit) & (y < limit)
    return np.unique(pack(x[ok], y[ok]))


def cells_around(cells: np.ndarray, ring: int) -> np.ndarray:
    """``(k * (2 ring + 1)², 2)``: the cells within ``ring`` (Chebyshev) of each of
    ``cells (k, 2)``, cell by cell (unclipped, with repeats; reshape to
    ``(k, (2 ring + 1)², 2)``)."""
    span = np.arange(-ring, ring + 1)
    offsets = np.stack(np.meshgrid(span, span, indexing="ij"), -1).reshape(1, -1, 2)
    return (np.asarray(cells, np.int64).reshape(-1, 1, 2) + offsets).reshape(-1, 2)


def corner_cells(corner_keys: np.ndarray) -> np.ndarray:
    """``(4k, 2)``: the four cells around each lattice corner (the cells it is a corner of)."""
    mx, my = unpack(corner_keys)
    return np.column_stack(
        [
            np.concatenate([mx - a for a in (0, 1) for _ in (0, 1)]),
            np.concatenate([my - b for _ in (0, 1) for b in (0, 1)]),
        ]
    )


def cell_corner_keys(cells: np.ndarray) -> np.ndarray:
    """Sorted unique keys of every lattice corner of ``cells (k, 2)``."""
    cx, cy = cells[:, 0], cells[:, 1]
    return np.unique(np.concatenate([pack(cx + dx, cy + dy) for dx in (0, 1) for dy in (0, 1)]))


class KeyTable:
    """Values looked up by integer key: one stable sort, then a binary search per query.

    ``keys (n,)`` may repeat only where their values agree (the stable sort keeps the first).
    """

    def __init__(self, keys: np.ndarray, values: np.ndarray | None = None):
        keys = np.asarray(keys, np.int64)
        order = np.argsort(keys, kind="stable")
        self.keys = keys[order]
        self.values = None if values is None else np.asarray(values)[order]

    @classmethod
    def of_sorted(cls, keys: np.ndarray, values: np.ndarray | None = None) -> KeyTable:
        """A table over ``keys`` already sorted (no sort again)."""
        table = cls.__new__(cls)
        table.keys, table.values = np.asarray(keys, np.int64), values
        return table

    def __len__(self) -> int:
        return len(self.keys)

    def find(self, queries: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(position, hit)``: where each query is in the sorted keys, and whether it is there
        (the position is clipped into range where it is not)."""
        queries = np.asarray(queries, np.int64)
        if len(self.keys) == 0:
            return np.zeros(queries.shape, np.int64), np.zeros(queries.shape, bool)
        pos = np.minimum(np.searchsorted(self.keys, queries), len(self.keys) - 1)
        return pos, self.keys[pos] == queries

    def contains(self, queries: np.ndarray) -> np.ndarray:
        """``(k,) bool``: which queries are keys of the table."""
        return self.find(queries)[1]

    def get(self, queries: np.ndarray, default: np.ndarray) -> np.ndarray:
        """The value of each query, ``default`` (same leading shape) where it is not a key."""
        out = np.array(default, copy=True)
        pos, hit = self.find(queries)
        out[hit] = self.values[pos[hit]]
        return out

    def __getitem__(self, queries: np.ndarray) -> np.ndarray:
        """The values of queries that are all keys of the table."""
        pos, hit = self.find(queries)
        assert hit.all(), "a key has no value"
        return self.values[pos]
