"""Midpoint subdivision of the cut and deformed cells' polygons (paper 2.3, Fig. 5).

A polygon with vertices ``v_0 … v_{n-1}`` (counter-clockwise) becomes ``n`` quads that meet at
its centre ``c``; quad ``i`` is::

        v_{i+1}
          |
    m_i --+-- ... the quad at vertex v_i:  [v_i, m_i, c, m_{i-1}]
     |    |
    v_i--m_{i-1}

where ``m_i`` subdivides edge ``v_i v_{i+1}``. In half-edge form the quad of half-edge
``h = (u → v)`` is ``[v, mid(next(h)), c, mid(h)]``, so the whole stage is a handful of array
gathers. The midpoint of an edge is keyed by the edge (shared by the polygon on its other side,
or by the template leaf across an uncut side), so the result is conforming.

The centre is the vertex average (the paper's choice; its height above any edge is at least a
third of the polygon's, section 3.3.1).
"""

from __future__ import annotations

import numpy as np

from .cut import NONGRID, Polygons


def subdivide(
    poly: Polygons, key_base: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Quads of every polygon.

    Returns ``quads (q, 4)`` node keys, ``face (q,)`` polygon index of each quad, and the keys
    and positions ``(n_faces,)``, ``(n_faces, 2)`` of the new centres (keys from ``key_base``).
    """
    n = len(poly.tail)
    if n == 0:
        z = np.zeros((0, 4), np.int64)
        return z, np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros((0, 2))
    order = np.argsort(poly.node_keys)
    keys_sorted = poly.node_keys[order]
    tail_xy = poly.node_xy[order][np.searchsorted(keys_sorted, poly.tail)]
    cnt = np.bincount(poly.face, minlength=poly.n_faces).astype(np.float64)
    centre = (
        np.column_stack(
            [
                np.bincount(poly.face, tail_xy[:, 0], minlength=poly.n_faces),
                np.bincount(poly.face, tail_xy[:, 1], minlength=poly.n_faces),
            ]
        )
        / cnt[:, None]
    )
    centre_key = NONGRID + np.int64(key_base) + np.arange(poly.n_faces, dtype=np.int64)
    quads = np.column_stack([poly.head, poly.mid[poly.nxt], centre_key[poly.face], poly.mid])
    return quads, poly.face, centre_key, centre
