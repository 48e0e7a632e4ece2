"""The batch script, run as a separate process with the bpy wheel, as a user would."""

from __future__ import annotations

import subprocess
import sys

from .conftest import ROOT, bpy


def make_blend(path):
    bpy.ops.wm.read_homefile(use_empty=True)
    bpy.ops.curve.primitive_bezier_circle_add(radius=1.0)
    bpy.context.active_object.name = "Outline"
    bpy.ops.curve.primitive_bezier_curve_add()
    bpy.context.active_object.name = "OpenCurve"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))


def run(*args):
    return subprocess.run(
        [sys.executable, str(ROOT / "tools" / "blender_batch.py"), *args],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )


def test_batch_fills_and_saves(extension, tmp_path):
    src, out = tmp_path / "in.blend", tmp_path / "out.blend"
    make_blend(src)
    proc = run(str(src), "Outline", str(out), "--size", "0.1", "--extension", str(extension))
    assert proc.returncode == 0, proc.stderr
    bpy.ops.wm.open_mainfile(filepath=str(out))
    made = bpy.data.objects["Outline_quads"]
    sizes = [p.loop_total for p in made.data.polygons]
    assert len(sizes) > 100 and set(sizes) == {4}


def test_batch_failure_exits_nonzero(extension, tmp_path):
    src, out = tmp_path / "in.blend", tmp_path / "out.blend"
    make_blend(src)
    proc = run(str(src), "OpenCurve", str(out), "--extension", str(extension))
    assert proc.returncode == 1 and "is open" in proc.stderr and not out.exists()
    proc = run(str(src), "Missing", str(out), "--extension", str(extension))
    assert proc.returncode == 1 and "no object named 'Missing'" in proc.stderr
