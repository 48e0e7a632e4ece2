"""``make demo``: mesh the sample domains, write pictures to ``out/``, print Table-1 rows.

The sizes are chosen so that the paper's five domains come out near the element counts of the
paper's Table 1; the table printed is Markdown, ready for the README.
"""

from __future__ import annotations

import time
from pathlib import Path

import core
from core.mesh import ORIGIN_NAMES
from core.quality import corner_angles

ROOT = Path(__file__).resolve().parent.parent
SAMPLES = ROOT / "samples"
OUT = ROOT / "out"

#: (sample, size as a fraction of the extent, the paper's Table-1 row or None)
RUNS = [
    ("flower", 1 / 85, (4150, 4130, 45, 135, 0.107, 0.705)),
    ("face", 1 / 70, (3580, 3496, 45, 135, 0.332, 0.714)),
    ("cat", 1 / 95, (5466, 5417, 45, 135, 0.132, 0.709)),
    ("lake", 1 / 970, (153997, 153964, 45, 135, 0.064, 0.718)),
    ("two_circles", 1 / 88, (3220, 3190, 45, 135, 0.108, 0.690)),
    ("circle", 1 / 40, None),
    ("annulus", 1 / 40, None),
    ("square", 1 / 20, None),
    ("lshape", 1 / 20, None),
    ("text", 1 / 120, None),
    ("home_icon", 1 / 60, None),
    # Issue 3: hanging curves and points, 36° tips, a shared border, a pinch, a self-crossing.
    ("crack", 1 / 20, None),
    ("star", 1 / 40, None),
    ("countries", 1 / 40, None),
    ("pinched", 1 / 20, None),
    ("figure8", 1 / 40, None),
]

#: Samples meshed with fill "union" (every face its own region); the others use "evenodd".
UNION = {"two_circles", "countries"}

#: The panels of docs/images/features.png: (sample, size as a fraction of the extent).
FEATURES = [("crack", 1 / 20), ("star", 1 / 30), ("countries", 1 / 30), ("figure8", 1 / 40)]


def main() -> None:
    OUT.mkdir(exist_ok=True)
    print(
        "| domain | size | v | E | θmin | θmax | αmin | αavg | worst angle from | time | paper (v, E, θmin, θmax, αmin, αavg) |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for name, frac, paper in RUNS:
        path = SAMPLES / (f"{name}.svg" if name == "home_icon" else f"{name}.json")
        domain = core.Domain.load(path).validated("union" if name in UNION else "evenodd")
        size = domain.extent * frac
        t = time.perf_counter()
        mesh = core.quad_mesh(domain, size=size)
        elapsed = time.perf_counter() - t
        q = core.quality(mesh)
        worst = ORIGIN_NAMES[int(mesh.origin[corner_angles(mesh.corners()).min(axis=1).argmin()])]
        mesh.write(OUT / f"{name}.png")
        mesh.write(OUT / f"{name}.json")
        used = f"{mesh.size:.4g}" + (f" (asked {size:.4g})" if mesh.size < size else "")
        if mesh.stats["size_finest"] < mesh.size:
            used += f", locally {mesh.stats['size_finest']:.4g}"
        ref = ", ".join(str(x) for x in paper) if paper else ""
        print(
            f"| {name} | {used} | {q['v']} | {q['E']} | {q['theta_min']:.1f}° | "
            f"{q['theta_max']:.1f}° | {q['alpha_min']:.3f} | {q['alpha_avg']:.3f} | {worst} | "
            f"{elapsed * 1000:.0f} ms | {ref} |"
        )
    features_picture(OUT / "features.png")
    angles_picture(OUT / "angles.png")
    refinement_picture(OUT / "refinement.png")
    zone_border_picture(OUT / "zone-border.png")
    print(f"\npictures and meshes in {OUT.relative_to(ROOT)}/")


def _frame(ax, title: str) -> None:
    """A mesh panel: equal axes fitted to the mesh, no ticks, a title."""
    ax.set_aspect("equal")
    ax.autoscale_view()
    ax.set_axis_off()
    ax.set_title(title)


def _save(fig, path: Path, pad: float, dpi: int) -> None:
    import matplotlib.pyplot as plt

    fig.tight_layout(pad=pad)
    fig.savefig(path, dpi=dpi)
    plt.close(fig)


def features_picture(path: Path) -> None:
    """Four feature samples side by side: the curves in red, each region its own colour."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np
    from matplotlib.collections import PolyCollection

    palette = np.array([[0.62, 0.78, 0.92], [0.98, 0.80, 0.55], [0.70, 0.88, 0.65]])
    fig, axes = plt.subplots(1, len(FEATURES), figsize=(4.2 * len(FEATURES), 4.8))
    for ax, (name, frac) in zip(axes, FEATURES):
        domain = core.Domain.load(SAMPLES / f"{name}.json").validated(
            "union" if name in UNION else "evenodd"
        )
        mesh = core.quad_mesh(domain, size=domain.extent * frac)
        q = core.quality(mesh)
        colours = palette[mesh.regions % len(palette)]
        ax.add_collection(
            PolyCollection(mesh.corners(), facecolors=colours, edgecolors="k", linewidths=0.3)
        )
        for chain, closed in zip(domain.arrangement.chains, domain.arrangement.closed):
            xy = np.vstack([chain, chain[:1]]) if closed else chain
            ax.plot(xy[:, 0], xy[:, 1], color="#c0392b", lw=1.2)
        if len(domain.points):
            ax.plot(domain.points[:, 0], domain.points[:, 1], "o", color="#c0392b", ms=3)
        _frame(ax, f"{name}: {q['E']} quads, θ ∈ [{q['theta_min']:.0f}°, {q['theta_max']:.0f}°]")
    _save(fig, path, 1.5, 90)


#: docs/images/angles.png: the flower meshed by both variants, size as a fraction of its extent.
ANGLES = ("flower", 1 / 30)


def angles_picture(path: Path) -> None:
    """The paper variant beside quality="tilt": quads coloured by their worst angle (red below
    45° or above 135°), and the histograms of every angle."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np
    from matplotlib.collections import PolyCollection

    name, frac = ANGLES
    domain = core.Domain.load(SAMPLES / f"{name}.json").validated()
    fig, axes = plt.subplots(2, 2, figsize=(10, 8.6), gridspec_kw={"height_ratios": [3, 1]})
    for col, quality in enumerate(("paper", "tilt")):
        mesh = core.quad_mesh(domain, size=domain.extent * frac, quality=quality)
        ang = corner_angles(mesh.corners())
        worst = np.minimum(ang.min(axis=1), 180.0 - ang.max(axis=1))
        outside = worst < 45.0 - 1e-9
        colours = plt.cm.Greys(0.15 + 0.5 * (1.0 - np.clip(worst, 0, 90) / 90.0))
        colours[outside] = (0.85, 0.2, 0.15, 1.0)
        ax = axes[0, col]
        ax.add_collection(
            PolyCollection(mesh.corners(), facecolors=colours, edgecolors="k", linewidths=0.25)
        )
        _frame(
            ax,
            f'quality="{quality}": {len(mesh.quads)} quads, θ ∈ [{ang.min():.1f}°, '
            f"{ang.max():.1f}°]\n{int(outside.sum())} quads outside [45°, 135°] (red)",
        )
        h = axes[1, col]
        h.hist(ang.ravel(), bins=np.arange(0, 181, 2.5), color="#555")
        for bound in (45, 135):
            h.axvline(bound, color=(0.85, 0.2, 0.15), lw=1)
        h.set_yscale("log")
        h.set_xlim(0, 180)
        h.set_xlabel("quad corner angle (degrees)")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _strip_and_circle():
    """A unit circle with a hole 0.005 from it at (1, 0), and a unit circle 3 units away."""
    import numpy as np

    t = np.linspace(0.0, 2 * np.pi, 400, endpoint=False)

    def circle(x, r=1.0):
        return np.column_stack([x + r * np.cos(t), r * np.sin(t)])

    return core.Domain(curves=[circle(0.0), circle(0.495, 0.5)[::-1], circle(5.0)]).validated()


def refinement_picture(path: Path) -> None:
    """docs/images/refinement.png: refinement zones around the strip (the default), whole-band
    refinement (the strip's two loops), and the strip's size everywhere; quads shaded by size."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np
    from matplotlib.collections import PolyCollection

    domain = _strip_and_circle()
    zoned = core.quad_mesh(domain, size=0.1)
    finest = zoned.stats["size_finest"]
    banded = core.quad_mesh(domain, size=0.1, refinement="bands")
    everywhere = core.quad_mesh(domain, size=finest)
    fig, axes = plt.subplots(3, 1, figsize=(11, 9.6))
    for ax, mesh, label in (
        (axes[0], zoned, f"size 0.1, refined to {finest:g} in a zone around the strip"),
        (axes[1], banded, f"size 0.1, the strip's two loops refined to {finest:g}"),
        (axes[2], everywhere, f"size {finest:g} everywhere"),
    ):
        c = mesh.corners()
        x, y = c[..., 0], c[..., 1]
        area = 0.5 * np.abs((x * np.roll(y, -1, axis=1) - y * np.roll(x, -1, axis=1)).sum(axis=1))
        shade = np.clip(np.log2(np.sqrt(area) / (finest / 4)) / 6.0, 0.0, 1.0)
        colours = plt.cm.Blues(0.15 + 0.6 * shade)
        ax.add_collection(PolyCollection(c, facecolors=colours, edgecolors="k", linewidths=0.12))
        _frame(ax, f"{label}: {mesh.n_quads:,} quads")
    _save(fig, path, 0.8, 110)


def zone_border_picture(path: Path) -> None:
    """docs/images/zone-border.png: where the strip's zone ends, quads coloured by the stage that
    made them, the template pieces at the border in orange; beside it, every angle's histogram."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np
    from matplotlib.collections import PolyCollection

    from core.mesh import CUT, DEFORMED, TEMPLATE, TRANSITION

    mesh = core.quad_mesh(_strip_and_circle(), size=0.1)
    c = mesh.corners()
    centre = c.mean(axis=1)
    x0, y0, r = 0.9, 0.2, 0.17
    near = (np.abs(centre[:, 0] - x0) < r) & (np.abs(centre[:, 1] - y0) < r)
    colour = {CUT: "#9ecae1", DEFORMED: "#c7e9c0", TEMPLATE: "#f0f0f0", TRANSITION: "#fdae6b"}
    fig, (ax, hist) = plt.subplots(1, 2, figsize=(11, 5.2), gridspec_kw={"width_ratios": [3, 2]})
    faces = [colour[int(o)] for o in mesh.origin[near]]
    ax.add_collection(PolyCollection(c[near], facecolors=faces, edgecolors="k", linewidths=0.3))
    ax.set_xlim(x0 - r, x0 + r)
    ax.set_ylim(y0 - r, y0 + r)
    ax.set_aspect("equal")
    ax.set_axis_off()
    ax.set_title("a zone's border in the strip: its template pieces in orange")
    ang = corner_angles(c)
    hist.hist(ang.ravel(), bins=np.arange(0, 181, 2.5), color="#6baed6")
    hist.hist(ang[mesh.origin == TRANSITION].ravel(), bins=np.arange(0, 181, 2.5), color="#e6550d")
    hist.set_yscale("log")
    hist.set_xlabel("quad angle (°); orange: the border pieces'")
    hist.set_title(f"{mesh.n_quads:,} quads: {ang.min():.1f}°–{ang.max():.1f}°")
    _save(fig, path, 0.6, 110)


if __name__ == "__main__":
    main()
