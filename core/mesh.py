"""Output: the :class:`QuadMesh` data model and its writers (JSON, OBJ, PNG).

Vertex numbering of a quad, counter-clockwise::

    q[3] ---- q[2]
     |          |
    q[0] ---- q[1]
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

#: Values of :attr:`QuadMesh.origin`.
CUT, DEFORMED, TEMPLATE, TRANSITION = 0, 1, 2, 3
ORIGIN_NAMES = {
    CUT: "cut cell subdivision",
    DEFORMED: "deformed cell subdivision",
    TEMPLATE: "template",
    TRANSITION: "template at a refinement zone's border",
}


@dataclass(frozen=True)
class QuadMesh:
    """An all-quad mesh.

    Attributes
    ----------
    vertices : (V, 2) float64
    quads : (F, 4) int64, counter-clockwise vertex indices
    regions : (F,) int64, region id of each face (0 for a single region)
    boundary_edges : (B, 2) int64, edges used by exactly one quad (oriented as in their quad)
    size : float, the largest boundary cell size used (smaller than asked when every band of
        curves refined; ``stats["size_finest"]`` is the smallest, where refinement was local)
    stats : dict, per-stage timings (seconds) and counters
    origin : (F,) int8, the stage that made each quad: ``CUT`` (subdivided polygon of a cut
        cell), ``DEFORMED`` (subdivided uncut cell with moved corners), ``TEMPLATE``, or
        ``TRANSITION`` (a template piece of a subdivided quad where two cell sizes meet,
        ``core/transitions.py``)
    """

    vertices: np.ndarray
    quads: np.ndarray
    regions: np.ndarray
    boundary_edges: np.ndarray
    size: float
    stats: dict = field(default_factory=dict)
    origin: np.ndarray | None = None

    @property
    def n_vertices(self) -> int:
        return len(self.vertices)

    @property
    def n_quads(self) -> int:
        return len(self.quads)

    def corners(self) -> np.ndarray:
        """``(F, 4, 2)`` corner positions of every quad."""
        return self.vertices[self.quads]

    # -- writers --------------------------------------------------------------------------
    def to_dict(self) -> dict:
        return {
            "vertices": self.vertices.tolist(),
            "quads": self.quads.tolist(),
            "regions": self.regions.tolist(),
        }

    def write(self, path: str | Path) -> None:
        """Write by extension: ``.json``, ``.obj`` or ``.png``."""
        path = Path(path)
        suffix = path.suffix.lower()
        if suffix == ".json":
            path.write_text(json.dumps(self.to_dict()))
        elif suffix == ".obj":
            write_obj(self, path)
        elif suffix == ".png":
            from .plot import plot_mesh

            plot_mesh(self, path)
        else:
            from .errors import InvalidOptionError

            raise InvalidOptionError(
                f"{path}: unknown output format {suffix!r}; use .json, .obj or .png"
            )

    @classmethod
    def from_json(cls, path: str | Path) -> QuadMesh:
        data = json.loads(Path(path).read_text())
        v = np.asarray(data["vertices"], dtype=np.float64).reshape(-1, 2)
        q = np.asarray(data["quads"], dtype=np.int64).reshape(-1, 4)
        r = np.asarray(data.get("regions", np.zeros(len(q))), dtype=np.int64)
        return cls(v, q, r, boundary_edges_of(q), float("nan"))


def border_edges_of(quads: np.ndarray, regions: np.ndarray, boundary: np.ndarray) -> np.ndarray:
    """``(b, 2)`` edges on a curve: the ``boundary`` edges and the edges between quads of
    different regions, each once with its smaller vertex first, sorted.

    Only edges whose two vertices both touch more than one region can separate regions, so
    the pairing sort runs on those few edges, not on all of them.
    """
    b = np.sort(np.asarray(boundary, dtype=np.int64).reshape(-1, 2), axis=1)
    if len(quads) and regions.min() != regions.max():
        n = int(quads.max()) + 1
        corner_region = np.repeat(regions, 4)
        lo = np.full(n, np.iinfo(np.int64).max)
        hi = np.full(n, np.iinfo(np.int64).min)
        np.minimum.at(lo, quads.ravel(), corner_region)
        np.maximum.at(hi, quads.ravel(), corner_region)
        mixed = lo != hi
        e = np.stack([quads, np.roll(quads, -1, axis=1)], axis=2).reshape(-1, 2)
        cand = mixed[e[:, 0]] & mixed[e[:, 1]]
        e, r = np.sort(e[cand], axis=1).astype(np.int64), corner_region[cand]
        key = e[:, 0] * n + e[:, 1]
        o = np.lexsort((r, key))
        key, r, e = key[o], r[o], e[o]
        first = np.ones(len(key), bool)
        first[1:] = key[1:] != key[:-1]
        last = np.ones(len(key), bool)
        last[:-1] = key[1:] != key[:-1]
        differ = first & ~last & (r != np.roll(r, -1))  # two quads, two regions
        b = np.concatenate([b, e[differ]])
    if len(b) == 0:
        return b
    n = np.int64(b.max()) + 1
    key = np.unique(b[:, 0] * n + b[:, 1])  # row-wise np.unique(axis=0) is several times slower
    return np.column_stack([key // n, key % n])


def boundary_edges_of(quads: np.ndarray) -> np.ndarray:
    """Edges used by exactly one quad, ``(B, 2)``, oriented as in that quad."""
    e = np.stack([quads, np.roll(quads, -1, axis=1)], axis=2).reshape(-1, 2).astype(np.int64)
    n = np.int64(quads.max() + 1) if quads.size else np.int64(1)
    key = np.minimum(e[:, 0], e[:, 1]) * n + np.maximum(e[:, 0], e[:, 1])
    order = np.argsort(key, kind="stable")
    k = key[order]
    single = np.ones(len(k), bool)
    single[1:] &= k[1:] != k[:-1]
    single[:-1] &= k[:-1] != k[1:]
    return e[np.sort(order[single])]


def write_obj(mesh: QuadMesh, path: Path) -> None:
    lines = ["# QuadMesh all-quad mesh", f"# {mesh.n_vertices} vertices, {mesh.n_quads} quads"]
    lines += [f"v {x:.17g} {y:.17g} 0" for x, y in mesh.vertices]
    lines += ["f " + " ".join(str(i + 1) for i in q) for q in mesh.quads]
    path.write_text("\n".join(lines) + "\n")
