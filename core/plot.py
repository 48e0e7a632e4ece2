"""PNG pictures of a mesh: coloured by region, beside angle and edge-ratio histograms.

Like the paper's Fig. 12f. Uses matplotlib's non-interactive Agg backend.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np


def plot_mesh(mesh, path: str | Path, title: str | None = None, dpi: int = 130) -> None:
    """Draw ``mesh`` into ``path``: the mesh (faces by region), angle and ratio histograms."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import PolyCollection

    from .quality import quality

    q = quality(mesh)
    fig = plt.figure(figsize=(12, 5.2))
    grid = fig.add_gridspec(2, 2, width_ratios=[1.6, 1.0])
    ax = fig.add_subplot(grid[:, 0])
    palette = np.array(
        [
            [0.62, 0.78, 0.92],
            [0.98, 0.80, 0.55],
            [0.70, 0.88, 0.65],
            [0.90, 0.70, 0.85],
            [0.85, 0.85, 0.60],
            [0.65, 0.85, 0.85],
        ]
    )
    colours = palette[mesh.regions % len(palette)]
    worst = q["angles"].min(axis=1) < 45.0 - 1e-6
    colours[worst] = [0.95, 0.35, 0.30]
    coll = PolyCollection(
        mesh.corners(),
        facecolors=colours,
        edgecolors="k",
        linewidths=0.15 if mesh.n_quads > 3000 else 0.35,
    )
    ax.add_collection(coll)
    ax.set_aspect("equal")
    ax.autoscale_view()
    ax.set_axis_off()
    ax.set_title(
        title
        or f"{q['E']} quads, {q['v']} vertices; θ ∈ [{q['theta_min']:.1f}°, {q['theta_max']:.1f}°]"
        " (red: below 45°)"
    )
    ah = fig.add_subplot(grid[0, 1])
    counts, edges = q["angle_hist"]
    ah.bar(edges[:-1], counts, width=np.diff(edges), align="edge", color="#4a7fb5")
    ah.axvspan(45, 135, color="g", alpha=0.08)
    ah.set_title("interior angles (°)")
    ah.set_yscale("log")
    rh = fig.add_subplot(grid[1, 1])
    counts, edges = q["ratio_hist"]
    rh.bar(edges[:-1], counts, width=np.diff(edges), align="edge", color="#b5794a")
    rh.set_title(f"edge ratio min/max (α_avg {q['alpha_avg']:.3f})")
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
