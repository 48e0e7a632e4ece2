"""From an outline to a solved field: ``python tools/simulation_demo.py`` (docs/simulation.md).

Meshes the face sample (an outline with two eyes and a mouth as holes) with ``max_size = size``,
writes it as Gmsh 4.1 with its named groups, reads that file back with meshio, solves
-Δu = 1 with u = 0 on every boundary loop (found by name) using scikit-fem's Q1 elements, and
draws the mesh and the field to ``docs/images/poisson.png``.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import meshio  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import PolyCollection  # noqa: E402
from skfem import Basis, BilinearForm, ElementQuad1, LinearForm, MeshQuad1, asm, condense, solve  # noqa: E402
from skfem.helpers import dot, grad  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import core  # noqa: E402
from core.export import write_simulation  # noqa: E402

SIZE = 0.05


@BilinearForm
def laplace(u, v, _):
    return dot(grad(u), grad(v))


@LinearForm
def unit_load(v, _):
    return v


def solved(path: Path):
    """Read the .msh back and solve on it: the quads, the points, the field, the fixed nodes."""
    msh = meshio.read(path)
    quads = np.concatenate([b.data for b in msh.cells if b.type == "quad"])
    tags = {int(v[0]): name for name, v in msh.field_data.items()}
    fixed = []
    for block, phys in zip(msh.cells, msh.cell_data["gmsh:physical"]):
        if block.type == "line":
            names = {tags[int(t)] for t in np.unique(phys)}
            if any(n.startswith("loop_") for n in names):  # the boundary loops, by name
                fixed.append(block.data.ravel())
    points = msh.points[:, :2]
    fem = MeshQuad1(np.ascontiguousarray(points.T), np.ascontiguousarray(quads.T))
    basis = Basis(fem, ElementQuad1())
    boundary = np.unique(np.concatenate(fixed))
    u = solve(*condense(asm(laplace, basis), asm(unit_load, basis), D=boundary))
    return quads, points, u, len(boundary)


def draw(quads, points, u, out: Path) -> None:
    fig, ax = plt.subplots(figsize=(7, 7.5), dpi=110)
    polys = PolyCollection(
        points[quads], array=u[quads].mean(axis=1), cmap="viridis", edgecolors="k", linewidths=0.15
    )
    ax.add_collection(polys)
    ax.autoscale_view()
    ax.set_aspect("equal")
    ax.axis("off")
    fig.colorbar(polys, ax=ax, shrink=0.7, label="u  (−Δu = 1, u = 0 on every boundary loop)")
    ax.set_title(f"face sample, size = max_size = {SIZE}: {len(quads):,} quads, Q1 (scikit-fem)")
    fig.savefig(out, bbox_inches="tight")
    plt.close(fig)


def main() -> None:
    domain = core.Domain.load(ROOT / "samples" / "face.json").validated()
    mesh = core.quad_mesh(domain, size=SIZE, max_size=SIZE)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "face.msh"
        write_simulation(mesh, domain, path)
        quads, points, u, n_fixed = solved(path)
    out = ROOT / "docs" / "images" / "poisson.png"
    draw(quads, points, u, out)
    print(f"{len(quads):,} quads, {n_fixed} boundary nodes fixed, max u = {u.max():.5f}: {out}")


if __name__ == "__main__":
    main()
