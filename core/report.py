"""What ``--report`` says about a mesh: one dictionary (``mesh_report``, what ``--report --json``
prints) and its text (``report_text``); and the progress bar the command line draws.

The figures: the paper's Table-1 row (section 4), the irregular interior vertices, the worst
angle (the one farthest from 90°), the quad it is in and the stage that made it, how the size
was used and refined, the boundary's size, how far the chords carry the curves from their own
vertices and how many sharp vertices are mesh vertices (docs/design.md section 5c), Verdict's
quad metrics with their acceptable ranges, and the time of each stage.
"""

from __future__ import annotations

import math

import numpy as np

from .mesh import ORIGIN_NAMES, QuadMesh
from .quality import VERDICT_ACCEPTABLE, boundary_size, corner_angles, quality, verdict_summary


def mesh_report(mesh: QuadMesh) -> dict:
    """Every figure of the report, as plain numbers and strings (JSON-ready)."""
    q = quality(mesh)
    out = {key: q[key] for key in ("v", "E", "theta_min", "theta_max", "alpha_min", "alpha_avg")}
    out["irregular"] = q["irregular"]
    if mesh.origin is not None and mesh.n_quads:
        # The worst angle is the one farthest from 90°, the smallest or the largest.
        angles = corner_angles(mesh.corners())
        off = np.abs(angles - 90.0)
        worst = int(np.argmax(off.max(axis=1)))
        out["worst_angle"] = float(angles[worst, np.argmax(off[worst])])
        out["worst_angle_made_by"] = ORIGIN_NAMES[int(mesh.origin[worst])]
        out["worst_angle_at"] = mesh.vertices[mesh.quads[worst]].mean(axis=0).tolist()
    st = mesh.stats
    if st:
        out["size_used"] = mesh.size
        out["size_requested"] = st.get("size_requested", mesh.size)
        out["size_finest"] = st.get("size_finest", mesh.size)
        out["refinements"] = st.get("refinements", 0)
        out["refinement"] = st.get("refinement")
        out["refined_length"] = st.get("refined_length", 0.0)
        if st.get("curve_length"):
            out["refined_share"] = st["refined_length"] / st["curve_length"]
        out["boundary_size"] = boundary_size(mesh)
        for key in ("curve_deviation", "corners", "corners_kept"):
            if key in st:
                out[key] = st[key]
        out["timings"] = {k[2:]: v for k, v in st.items() if k.startswith("t_")}
    if mesh.n_quads:
        out["verdict"] = {
            name: {
                "min": lo,
                "mean": mean,
                "max": hi,
                "acceptable": list(VERDICT_ACCEPTABLE[name]),
                "share_acceptable": 1.0 - outside,
            }
            for name, (lo, mean, hi, outside) in verdict_summary(mesh).items()
        }
    return out


def report_text(rep: dict) -> str:
    """The report as lines a person reads."""
    lines = [
        f"v={rep['v']} E={rep['E']} theta_min={rep['theta_min']:.2f} "
        f"theta_max={rep['theta_max']:.2f} alpha_min={rep['alpha_min']:.3f} "
        f"alpha_avg={rep['alpha_avg']:.3f}",
        f"irregular interior vertices: {rep['irregular']}",
    ]
    if "worst_angle_made_by" in rep:
        x, y = rep["worst_angle_at"]
        lines.append(
            f"worst angle: {rep['worst_angle']:.2f}° in the quad at ({x:.6g}, {y:.6g}), "
            f"made by {rep['worst_angle_made_by']}"
        )
    if "size_used" in rep:
        lines += _size_lines(rep)
    if "verdict" in rep:
        lines.append("Verdict metrics (min / mean / max, acceptable range: share of quads in it):")
        for name, m in rep["verdict"].items():
            a, b = m["acceptable"]
            lines.append(
                f"  {name.replace('_', ' ')}: {m['min']:.4g} / {m['mean']:.4g} / {m['max']:.4g}, "
                f"[{a:g}, {b:g}]: {m['share_acceptable']:.1%}"
            )
    if "timings" in rep:
        times = ", ".join(f"{k} {v * 1000:.1f} ms" for k, v in rep["timings"].items())
        lines.append("timings: " + times)
    return "\n".join(lines)


def _size_lines(rep: dict) -> list[str]:
    note = f"size used {rep['size_used']:.6g}"
    if rep["size_used"] < rep["size_requested"]:
        note += f" (refined from {rep['size_requested']:.6g}"
        note += f" by {rep['refinement']})" if rep["refinement"] else ")"
    if rep["size_finest"] < rep["size_used"]:
        note += (
            f", refined {rep['refinements']}x to {rep['size_finest']:.6g} near "
            f"{rep['refined_length']:.6g} of the curves' length"
        )
        if "refined_share" in rep:
            note += f" ({rep['refined_share']:.1%})"
        if rep["refinement"]:  # zones around the places, or whole bands of curves
            note += f" (by {rep['refinement']})"
    half, asked = rep["boundary_size"], rep["size_requested"]
    lines = [
        note,
        f"half of the boundary length is on edges up to {half:.6g} "
        f"({half / asked:.2f} of the size asked; 0.5 where nothing refined)",
    ]
    if "curve_deviation" in rep:
        lines.append(
            f"the mesh's boundary passes within {rep['curve_deviation']:.6g} of every vertex "
            f"of the curves ({rep['curve_deviation'] / asked:.3g} of the size asked)"
        )
    if rep.get("corners") and rep["corners_kept"] == rep["corners"]:
        lines.append(f"all {rep['corners']:,} sharp vertices of the curves are mesh vertices")
    elif rep.get("corners"):
        lines.append(
            f"{rep['corners_kept']:,} of the curves' {rep['corners']:,} sharp vertices are mesh "
            "vertices; the others are detail finer than the cell, carried by chords"
        )
    return lines


class ProgressBar:
    """``progress(stage, fraction)`` for ``quad_mesh`` that draws a bar on ``stream`` when it
    is a terminal (nothing in a pipe or a file, where scripts read stderr); ``close`` ends the
    line. Refinement repeats the stages, so the bar never goes back: it shows the furthest
    fraction reached, and the stage now running."""

    WIDTH = 30

    def __init__(self, stream):
        self.stream = stream
        self.shown = stream.isatty() if hasattr(stream, "isatty") else False
        self.best = 0.0

    def __call__(self, stage: str, fraction: float) -> None:
        if not self.shown:
            return
        self.best = max(self.best, min(max(fraction, 0.0), 1.0))
        filled = math.floor(self.best * self.WIDTH)
        bar = "#" * filled + "-" * (self.WIDTH - filled)
        self.stream.write(f"\r[{bar}] {self.best:4.0%} {stage:<12}")
        self.stream.flush()

    def close(self) -> None:
        if self.shown and self.best > 0:
            self.stream.write("\n")
            self.stream.flush()
