"""Mesh quality: the paper's Table-1 figures, histograms and irregular vertices (paper 4), and
the metrics simulation people check (Verdict's, as VTK, ParaView and Cubit compute them).

All metrics are vectorised over the ``(F, 4, 2)`` quad soup and return ``(F,)`` or ``(F, 4)``
arrays. θ are interior angles in degrees; α is an element's shortest over its longest edge.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .geometry import corner_angles, edge_ratios

if TYPE_CHECKING:
    from .mesh import QuadMesh


def min_angles(mesh: QuadMesh) -> np.ndarray:
    """``(F,)`` smallest interior angle of each quad (degrees), for convex quads.

    The smallest angle has the largest cosine, so one ``arccos`` per quad suffices; plain
    per-coordinate arrays keep it at ~0.2 s for the million quads the Blender add-on writes.
    """
    x, y = mesh.vertices[:, 0][mesh.quads], mesh.vertices[:, 1][mesh.quads]
    ex, ey = np.roll(x, -1, axis=1) - x, np.roll(y, -1, axis=1) - y
    inv = 1.0 / np.hypot(ex, ey)
    ex *= inv
    ey *= inv
    cos = -(ex * np.roll(ex, 1, axis=1) + ey * np.roll(ey, 1, axis=1))
    return np.degrees(np.arccos(np.clip(cos.max(axis=1), -1.0, 1.0)))


def boundary_size(mesh: QuadMesh) -> float:
    """The size the boundary was meshed at: half of the boundary's length lies on edges no
    longer than this (the length-weighted median boundary edge; about half the cell size where
    nothing refined)."""
    e = mesh.boundary_edges
    if len(e) == 0:
        return float("nan")
    length = np.sort(np.linalg.norm(mesh.vertices[e[:, 0]] - mesh.vertices[e[:, 1]], axis=1))
    cum = np.cumsum(length)
    return float(length[np.searchsorted(cum, cum[-1] / 2.0)])


def quality(mesh: QuadMesh, bins: int = 36) -> dict:
    """The Table-1 row and distributions of a mesh.

    Keys: ``v``, ``E``, ``theta_min``, ``theta_max``, ``alpha_min``, ``alpha_avg``,
    ``irregular`` (interior vertices whose valence is not 4), ``angle_hist`` and
    ``ratio_hist`` (``(counts, edges)``), ``angles (F, 4)``, ``ratios (F,)``, ``timings``.
    """
    c = mesh.corners()
    ang = corner_angles(c)
    ratio = edge_ratios(c)
    valence = np.bincount(mesh.quads.ravel(), minlength=mesh.n_vertices)
    on_boundary = np.zeros(mesh.n_vertices, bool)
    on_boundary[mesh.boundary_edges.ravel()] = True
    irregular = int(np.count_nonzero((valence != 4) & ~on_boundary & (valence > 0)))
    return {
        "v": mesh.n_vertices,
        "E": mesh.n_quads,
        "theta_min": float(ang.min()) if ang.size else float("nan"),
        "theta_max": float(ang.max()) if ang.size else float("nan"),
        "alpha_min": float(ratio.min()) if ratio.size else float("nan"),
        "alpha_avg": float(ratio.mean()) if ratio.size else float("nan"),
        "irregular": irregular,
        "angle_hist": np.histogram(ang, bins=bins, range=(0.0, 180.0)),
        "ratio_hist": np.histogram(ratio, bins=20, range=(0.0, 1.0)),
        "angles": ang,
        "ratios": ratio,
        "timings": {k: v for k, v in mesh.stats.items() if k.startswith("t_")},
    }


#: Verdict's quad metrics (the definitions of Sandia's Verdict library, which VTK, ParaView and
#: Cubit use) and the ranges its manual calls acceptable.
VERDICT_ACCEPTABLE = {
    "scaled_jacobian": (0.3, 1.0),
    "aspect_ratio": (1.0, 1.3),
    "skew": (0.0, 0.5),
    "taper": (0.0, 0.7),
    "min_angle": (45.0, 90.0),
    "max_angle": (90.0, 135.0),
}


def verdict_metrics(corners: np.ndarray) -> dict:
    """Per quad of ``corners (F, 4, 2)``, Verdict's definitions:

    - ``scaled_jacobian``: the least, over the corners, of the cross product of the two edges
      leaving it over their lengths (the sine of the corner angle; 1 for a rectangle, ≤ 0
      where a quad folds);
    - ``aspect_ratio``: ½ · longest edge · perimeter / (|e0 × e1| + |e2 × e3|) (1 for a square);
    - ``skew``: |cos| of the angle between the principal axes X1 = P1 + P2 − P0 − P3 and
      X2 = P2 + P3 − P0 − P1 (0 for a rectangle);
    - ``taper``: |P0 − P1 + P2 − P3| / min(|X1|, |X2|) (0 for a parallelogram);
    - ``min_angle``, ``max_angle``: degrees.
    """
    p0, p1, p2, p3 = (corners[:, k] for k in range(4))
    edges = np.roll(corners, -1, axis=1) - corners
    length = np.linalg.norm(edges, axis=2)
    ang = corner_angles(corners)
    sine = np.sin(np.radians(ang))
    cross01 = np.abs(_cross(edges[:, 0], edges[:, 1]))
    cross23 = np.abs(_cross(edges[:, 2], edges[:, 3]))
    x1, x2 = p1 + p2 - p0 - p3, p2 + p3 - p0 - p1
    n1, n2 = np.linalg.norm(x1, axis=1), np.linalg.norm(x2, axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        skew = np.abs(np.einsum("ij,ij->i", x1, x2)) / (n1 * n2)
        taper = np.linalg.norm(p0 - p1 + p2 - p3, axis=1) / np.minimum(n1, n2)
        aspect = 0.5 * length.max(axis=1) * length.sum(axis=1) / (cross01 + cross23)
    return {
        "scaled_jacobian": sine.min(axis=1),
        "aspect_ratio": aspect,
        "skew": skew,
        "taper": taper,
        "min_angle": ang.min(axis=1),
        "max_angle": ang.max(axis=1),
    }


def _cross(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    return u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]


def verdict_summary(mesh: QuadMesh) -> dict:
    """Per Verdict metric: ``(min, mean, max, share of quads outside its acceptable range)``."""
    out = {}
    for name, value in verdict_metrics(mesh.corners()).items():
        lo, hi = VERDICT_ACCEPTABLE[name]
        outside = float(np.mean((value < lo - 1e-9) | (value > hi + 1e-9))) if len(value) else 0.0
        out[name] = (float(value.min()), float(value.mean()), float(value.max()), outside)
    return out
