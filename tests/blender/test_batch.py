"""``blender --command quadmesh``: the command the extension registers, called as Blender calls
it (in this process), and through ``tools/blender_batch.py`` as a separate process."""

from __future__ import annotations

import importlib
import subprocess
import sys
from pathlib import Path

from .conftest import MODULE, ROOT, bpy

DATA = Path(__file__).resolve().parents[1] / "data"


def command():
    return importlib.import_module(MODULE + ".command")


def make_blend(path):
    bpy.ops.wm.read_homefile(use_empty=True)
    bpy.ops.curve.primitive_bezier_circle_add(radius=1.0)
    bpy.context.active_object.name = "Outline"
    bpy.ops.curve.primitive_bezier_circle_add(radius=0.5, location=(3, 0, 0))
    bpy.context.active_object.name = "Small"
    bpy.ops.curve.primitive_bezier_curve_add()
    bpy.context.active_object.name = "OpenCurve"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))


def quads_of(path, name):
    bpy.ops.wm.open_mainfile(filepath=str(path))
    return [p.loop_total for p in bpy.data.objects[name].data.polygons]


def test_the_command_is_registered_and_fills_named_objects(extension, tmp_path, capsys):
    """The add-on registered the command; it fills the named objects with the given options
    and saves a .blend holding the results (all quads) beside the unchanged inputs."""
    assert command().REGISTRATION.handle is not None
    src, out = tmp_path / "in.blend", tmp_path / "out.blend"
    make_blend(src)
    argv = ["fill", str(src), "--objects", "Outline", "Small", "--size", "0.1", "-o", str(out)]
    assert command().main(argv) == 0
    printed = capsys.readouterr().out
    assert "Outline_quads:" in printed and "Small_quads:" in printed
    sizes = quads_of(out, "Outline_quads")
    assert len(sizes) > 100 and set(sizes) == {4}
    assert bpy.data.objects["Outline_quads"].quadmesh.source.name == "Outline"
    assert "OpenCurve_quads" not in bpy.data.objects


def test_the_command_imports_an_svg(extension, tmp_path, capsys):
    out = tmp_path / "icon.blend"
    argv = ["fill", str(DATA / "home_icon.svg"), "--quality", "paper", "-o", str(out)]
    assert command().main(argv) == 0
    bpy.ops.wm.open_mainfile(filepath=str(out))
    made = [ob for ob in bpy.data.objects if ob.name.endswith("_quads")]
    assert made and all({p.loop_total for p in ob.data.polygons} == {4} for ob in made)


def test_bad_input_exits_2_and_saves_nothing(extension, tmp_path, capsys):
    src, out = tmp_path / "in.blend", tmp_path / "out.blend"
    make_blend(src)
    cases = [
        (["fill", str(src), "--objects", "OpenCurve", "-o", str(out)], "is open (not cyclic)"),
        (["fill", str(src), "--objects", "Missing", "-o", str(out)], "no object named 'Missing'"),
        (["fill", str(tmp_path / "none.blend"), "-o", str(out)], "no such file"),
        (["fill", str(src), "--size", "-1", "-o", str(out)], "--size must be 0"),
        (
            ["fill", str(src), "--objects", "Outline", "--edges-per-turn", "2", "-o", str(out)],
            "Edges per Turn must be 0",
        ),
    ]
    for argv, message in cases:
        code = command().main(argv)
        err = capsys.readouterr().err
        assert code == 2, err
        assert message in err, err
        assert not out.exists()
    assert command().main(["fill"]) == 2  # argparse's usage error
    assert command().main(["--help"]) == 0


def test_the_wrapper_runs_the_command_with_the_bpy_wheel(extension, tmp_path):
    src, out = tmp_path / "in.blend", tmp_path / "out.blend"
    make_blend(src)
    run = [sys.executable, str(ROOT / "tools" / "blender_batch.py"), "--extension", str(extension)]
    argv = ["fill", str(src), "--objects", "Outline", "--size", "0.1", "-o", str(out)]
    proc = subprocess.run(run + argv, capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    assert set(quads_of(out, "Outline_quads")) == {4}
    bad = subprocess.run(run + ["fill", str(src), "--objects", "OpenCurve", "-o", str(out) + "x"],
                         capture_output=True, text=True, cwd=ROOT)  # fmt: skip
    assert bad.returncode == 2 and "is open" in bad.stderr
