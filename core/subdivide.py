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
    poly: Polygons, key_base: int, optimise: bool = False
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
    if optimise:
        head_xy = poly.node_xy[order][np.searchsorted(keys_sorted, poly.head)]
        mid_xy = poly.node_xy[order][np.searchsorted(keys_sorted, poly.mid)]
        centre = _best_centres(centre, poly.face, poly.n_faces, head_xy, mid_xy[poly.nxt], mid_xy)
    centre_key = NONGRID + np.int64(key_base) + np.arange(poly.n_faces, dtype=np.int64)
    quads = np.column_stack([poly.head, poly.mid[poly.nxt], centre_key[poly.face], poly.mid])
    return quads, poly.face, centre_key, centre


def _quad_score(v, m1, c, m0) -> np.ndarray:
    """Angle score and edge ratio of quads ``[v, m1, c, m0]`` (all ``(k, 2)``).

    The score is the worst ``min(θ, 180° − θ)`` over the corners: positive only for strictly
    convex quads, 45 for a quad within [45°, 135°]. The ratio is shortest / longest edge.
    """
    pts = np.stack([v, m1, c, m0], axis=1)
    prev = np.roll(pts, 1, axis=1) - pts
    nxt = np.roll(pts, -1, axis=1) - pts
    cross = nxt[..., 0] * prev[..., 1] - nxt[..., 1] * prev[..., 0]
    dot = np.einsum("kjd,kjd->kj", nxt, prev)
    ang = np.degrees(np.arctan2(cross, dot))
    ang = np.where(ang < 0, ang + 360.0, ang)
    length = np.linalg.norm(nxt, axis=2)
    ratio = length.min(axis=1) / np.maximum(length.max(axis=1), 1e-300)
    return np.minimum(ang, 180.0 - ang).min(axis=1), ratio


def _best_centres(base, face, n_faces, v, m1, m0, rounds=((0.15, 2), (0.04, 2))):
    """Per polygon, the centre near ``base`` that maximises its quads' worst score.

    Candidates are grids of offsets around the current best, scaled by the polygon's size
    (the mean distance from ``base`` to its vertices); every polygon is scored at once for each
    candidate offset, so the loop runs over the few offsets only.
    """
    size = np.zeros(n_faces)
    np.add.at(size, face, np.linalg.norm(v - base[face], axis=1))
    size /= np.maximum(np.bincount(face, minlength=n_faces), 1)
    best = base.copy()
    best_score = np.full(n_faces, np.inf)
    base_ratio = np.full(n_faces, np.inf)
    score0, ratio0 = _quad_score(v, m1, best[face], m0)
    np.minimum.at(best_score, face, score0)
    np.minimum.at(base_ratio, face, ratio0)
    # A centre may not buy a better angle with a sliver edge: it must keep at least half the
    # polygon's worst edge ratio at the vertex average.
    floor = 0.5 * base_ratio
    for step, reach in rounds:
        centre = best.copy()
        for i in range(-reach, reach + 1):
            for j in range(-reach, reach + 1):
                if i == 0 and j == 0:
                    continue
                cand = centre + (step * size)[:, None] * np.array([i, j], dtype=np.float64)
                sc, ra = _quad_score(v, m1, cand[face], m0)
                score = np.full(n_faces, np.inf)
                ratio = np.full(n_faces, np.inf)
                np.minimum.at(score, face, sc)
                np.minimum.at(ratio, face, ra)
                better = (score > best_score + 1e-9) & (ratio >= floor)
                best[better] = cand[better]
                best_score[better] = score[better]
    return best
