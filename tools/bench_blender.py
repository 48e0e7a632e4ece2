"""``make bench`` (Blender part): the operator end to end at ~1M quads, and the mesh write alone.

Installs the built linux-x64 extension into a temporary user folder of the ``bpy`` wheel, fills
a Bézier circle at a size giving about a million quads (median of 3, both quality variants),
and times ``bridge.write_mesh`` alone on the same core mesh (median of 3). Writes (or
replaces) the "In Blender" section of ``docs/benchmarks.md``.
"""

from __future__ import annotations

import importlib
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
os.environ.setdefault("BLENDER_USER_RESOURCES", tempfile.mkdtemp(prefix="quadmesh-bench-"))

import bpy  # noqa: E402  (after BLENDER_USER_RESOURCES, so nothing is written to ~)
from build_extension import install_built  # noqa: E402  (a sibling script)

MODULE = "bl_ext.user_default.quadmesh"


def main() -> int:
    if not install_built(bpy):
        return 1
    bridge = importlib.import_module(MODULE + ".bridge")
    core = importlib.import_module(MODULE + ".core")
    size = 0.00018  # a radius-2 Bézier circle at this size gives about a million quads
    rows = []
    for quality in ("tilt", "paper"):
        op_times, counts = [], []
        for _ in range(3):
            bpy.ops.wm.read_homefile(use_empty=True)
            bpy.ops.curve.primitive_bezier_circle_add(radius=2.0)
            t = time.perf_counter()
            bpy.ops.object.quadmesh_fill(size=size, quality=quality, max_elements=5_000_000)
            op_times.append(time.perf_counter() - t)
            counts.append(len(bpy.context.active_object.data.polygons))
        rows.append((quality, counts[0], statistics.median(op_times)))
    circle = next(ob for ob in bpy.data.objects if ob.type == "CURVE")
    outline = bridge.read_outline(circle, bpy.context.evaluated_depsgraph_get())
    mesh = core.quad_mesh(outline.domain, size, max_elements=5_000_000)
    write_times = []
    for _ in range(3):
        t = time.perf_counter()
        bridge.write_mesh(circle, outline, mesh)
        write_times.append(time.perf_counter() - t)
    wr = statistics.median(write_times)

    def verdict(seconds, target):
        return f"{'meets' if seconds <= target else 'misses'} the {target:g} s target"

    lines = [
        "",
        "## In Blender (bpy 5.0.1 wheel, headless)",
        "",
        "A radius-2 Bézier circle filled by the operator (read, mesh, write, report), median of",
        "3, with the add-on's default quality (`tilt`) and the paper variant; and",
        "`bridge.write_mesh` alone on the same core mesh (issue-5 targets: 12 s and 1 s).",
        "",
        "| what | quads | median of 3 | |",
        "|---|---|---|---|",
    ]
    for quality, count, seconds in rows:
        lines.append(
            f"| operator end to end, quality={quality} | {count:,} | {seconds:.2f} s | "
            f"{verdict(seconds, 12.0)} |"
        )
    lines.append(
        f"| mesh write alone (bulk foreach_set, face and edge attributes) | {mesh.n_quads:,} | "
        f"{wr:.2f} s | {verdict(wr, 1.0)} |"
    )
    print("\n".join(lines))
    out = ROOT / "docs" / "benchmarks.md"
    if out.exists():
        text = out.read_text()
        text = text.split("\n## In Blender")[0].rstrip("\n") + "\n"  # replace an older run's
        out.write_text(text + "\n".join(lines) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
