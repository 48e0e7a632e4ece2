"""The command line (kept exactly: other tools call it), the writers and the SVG reader."""

from __future__ import annotations

import ast
import io
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import core
from core import cli as cli_module
from core.cli import main
from core.geometry import components
from core.mesh import TEMPLATE
from core.quality import boundary_size, corner_angles

from .conftest import SAMPLES, sample_path
from .invariants import assert_valid_mesh

ROOT = Path(__file__).resolve().parents[2]


def test_cli_writes_json_obj_png_and_reports(tmp_path, capsys):
    for ext in ("json", "obj", "png"):
        out = tmp_path / f"m.{ext}"
        rc = main(
            ["mesh", str(SAMPLES / "flower.json"), "--size", "0.1", "-o", str(out), "--report"]
        )
        assert rc == 0 and out.stat().st_size > 0
    text = capsys.readouterr().out
    assert "theta_min=" in text and "alpha_avg=" in text and "timings:" in text
    data = json.loads((tmp_path / "m.json").read_text())
    assert set(data) == {"vertices", "quads", "regions"}
    assert all(len(q) == 4 for q in data["quads"])
    obj = (tmp_path / "m.obj").read_text().splitlines()
    faces = [line for line in obj if line.startswith("f ")]
    assert len(faces) == len(data["quads"]) and all(len(f.split()) == 5 for f in faces)
    assert main(["report", str(tmp_path / "m.json")]) == 0


def test_cli_options_reach_the_core(tmp_path):
    """--quality and --fill change the mesh as they do through the API (they were once parsed
    and then dropped)."""
    out = tmp_path / "m.json"
    assert main(["mesh", str(SAMPLES / "flower.json"), "--size", "0.05", "-o", str(out)]) == 0
    plain = core.QuadMesh.from_json(out)
    argv = ["mesh", str(SAMPLES / "flower.json"), "--size", "0.05", "-o", str(out)]
    assert main(argv + ["--quality", "tilt"]) == 0
    tilted = core.QuadMesh.from_json(out)
    assert core.quality(plain)["theta_min"] < 45.0 - 1e-6
    assert core.quality(tilted)["theta_min"] >= 45.0 - 1e-6
    assert core.quality(tilted)["theta_max"] <= 135.0 + 1e-6
    argv = ["mesh", str(SAMPLES / "two_circles.json"), "--size", "0.1", "-o", str(out)]
    assert main(argv) == 0  # even-odd: the lens is inside both circles, a hole
    assert len(np.unique(core.QuadMesh.from_json(out).regions)) == 2
    assert main(argv + ["--fill", "union"]) == 0
    assert len(np.unique(core.QuadMesh.from_json(out).regions)) == 3


def test_cli_size_options_reach_the_core(tmp_path):
    """--max-size and --size-from-curvature give the meshes the API gives."""
    circle = str(SAMPLES / "circle.json")
    domain = core.Domain.from_json(circle)
    for flag, option, value in (
        ("--max-size", "max_size", 0.2),
        ("--size-from-curvature", "size_from_curvature", 256),
    ):
        out = tmp_path / "m.json"
        assert main(["mesh", circle, "--size", "0.1", "-o", str(out), flag, str(value)]) == 0
        api = core.quad_mesh(domain, 0.1, **{option: value})
        assert core.QuadMesh.from_json(out).n_quads == api.n_quads
        assert api.n_quads > core.quad_mesh(domain, 0.1).n_quads


def test_cli_refinement_option_reaches_the_core(tmp_path, capsys):
    """A hole a hair from its outline refines: in a zone by default, whole loops with
    --refinement bands (more quads), as ``--report`` says."""
    t = np.linspace(0.0, 2 * np.pi, 200, endpoint=False)
    ring = np.column_stack([np.cos(t), np.sin(t)])
    hole = (np.array([0.495, 0.0]) + 0.5 * ring)[::-1]
    domain = tmp_path / "strip.json"
    domain.write_text(json.dumps({"curves": [ring.tolist(), hole.tolist()]}))
    counts = {}
    for way in ("auto", "bands"):
        out = tmp_path / f"{way}.json"
        argv = ["mesh", str(domain), "--size", "0.1", "-o", str(out), "--report"]
        assert main(argv + ["--refinement", way]) == 0
        counts[way] = len(core.QuadMesh.from_json(out).quads)
        assert f"by {'zones' if way == 'auto' else 'bands'}" in capsys.readouterr().out
    assert counts["auto"] < counts["bands"]


def test_cli_bad_input_exits_nonzero_with_message(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"curves": [{"points": [[0, 0], [1, 0], [2, 0]]}]}))
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "core",
            "mesh",
            str(bad),
            "--size",
            "0.1",
            "-o",
            str(tmp_path / "o.json"),
        ],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    assert proc.returncode == 2
    assert "curve 0 encloses zero area" in proc.stderr
    assert not (tmp_path / "o.json").exists()


def test_svg_reader_applies_transforms_and_flips_y(tmp_path):
    svg = tmp_path / "t.svg"
    svg.write_text(
        '<svg xmlns="http://www.w3.org/2000/svg" width="100" height="100">'
        '<g transform="translate(10,20) scale(2)"><rect x="0" y="0" width="10" height="5" '
        'fill="black"/></g><rect width="100" height="100" fill="none"/></svg>'
    )
    d = core.Domain.from_svg(svg)
    assert len(d.curves) == 1, "the invisible frame is skipped"
    p = d.curves[0].points
    assert np.allclose(p.min(axis=0), [10, -30]) and np.allclose(p.max(axis=0), [30, -20])


@pytest.mark.parametrize("quality", ["paper", "tilt"])
def test_real_svg_icon_meshes(quality):
    """matplotlib's home icon, read through svgelements: two separate outlines (the house and
    its roof). The mesh keeps every invariant (area, curves carried, conforming), has a region
    for each, bounded by exactly two loops. Its rounded corners bend tighter than a cell at
    extent / 30: the paper variant carries them by chords (detail below the cell), the tilt
    variant refines around them in zones for its angle bound (two halvings at most); either
    way half of the boundary lies on edges of 0.35-0.65 of the size asked, and the template
    cells are within [45°, 135°]."""
    d = core.Domain.load(sample_path("home_icon")).validated()
    assert len(d.loops) == 2
    s = d.extent / 30
    mesh = core.quad_mesh(d, size=s, quality=quality)
    assert_valid_mesh(mesh, d)
    assert set(mesh.regions.tolist()) == {0, 1}
    e = mesh.boundary_edges
    loops = components(e[:, 0], e[:, 1], mesh.n_vertices)[np.unique(e)]
    assert len(np.unique(loops)) == 2
    assert mesh.stats["refinements"] <= 2
    assert mesh.stats.get("refinement") != "bands"
    assert 0.35 <= boundary_size(mesh) / s <= 0.65
    ang = corner_angles(mesh.corners())[mesh.origin == TEMPLATE]
    assert len(ang) and ang.min() >= 45.0 - 1e-9 and ang.max() <= 135.0 + 1e-9


def test_core_never_imports_blender():
    banned = {"bpy", "bmesh", "mathutils"}
    for path in (ROOT / "core").rglob("*.py"):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name.split(".")[0] for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                names = [node.module.split(".")[0]]
            assert not banned & set(names), f"{path} imports {names}"


def test_report_json_is_machine_readable(tmp_path, capsys):
    """--report --json: one JSON object with the Table-1 figures, the sizes and the Verdict
    metrics; `report --json` gives the same figures for a written mesh."""
    out = tmp_path / "m.json"
    args = ["mesh", str(sample_path("lshape")), "--size", "0.1", "-o", str(out)]
    assert main([*args, "--report", "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["E"] > 0 and 0 < rep["theta_min"] <= rep["theta_max"] < 180
    assert rep["size_requested"] == 0.1 and 0.35 <= rep["boundary_size"] / 0.1 <= 0.65
    assert set(rep["verdict"]) >= {"scaled_jacobian", "aspect_ratio", "skew", "taper"}
    assert main(["report", str(out), "--json"]) == 0
    again = json.loads(capsys.readouterr().out)
    assert again["E"] == rep["E"] and again["verdict"] == rep["verdict"]


def test_exit_codes_tell_bad_input_from_internal_errors(tmp_path, monkeypatch, capsys):
    """2 for what the user can fix, 1 (with a traceback) for a bug."""
    bad = tmp_path / "open.json"
    bad.write_text(json.dumps({"curves": [{"points": [[0, 0], [1, 1]]}]}))
    assert main(["mesh", str(bad), "-o", str(tmp_path / "o.json")]) == 2
    assert capsys.readouterr().err.startswith("error: ")

    def broken(*_args, **_kwargs):
        raise RuntimeError("a bug")

    monkeypatch.setattr(cli_module, "quad_mesh", broken)
    code = main(["mesh", str(sample_path("square")), "-o", str(tmp_path / "o.json")])
    err = capsys.readouterr().err
    assert code == 1 and "internal error: RuntimeError: a bug" in err and "Traceback" in err


class _Terminal(io.StringIO):
    def isatty(self):
        return True


def test_progress_bar_on_a_terminal_only(monkeypatch, tmp_path):
    """A bar on a terminal that never goes back, ends its line; nothing in a pipe or with
    --quiet."""
    tty = _Terminal()
    monkeypatch.setattr(sys, "stderr", tty)
    args = ["mesh", str(sample_path("flower")), "--size", "0.05", "-o", str(tmp_path / "f.json")]
    assert main(args) == 0
    frames = [f for f in tty.getvalue().split("\r") if f]
    assert frames and all(f.startswith("[") for f in frames) and tty.getvalue().endswith("\n")
    shown = [int(f.split("]")[1].split("%")[0]) for f in frames]
    assert shown == sorted(shown) and shown[-1] == 100
    quiet = _Terminal()
    monkeypatch.setattr(sys, "stderr", quiet)
    assert main([*args, "--quiet"]) == 0 and quiet.getvalue() == ""
    pipe = io.StringIO()
    monkeypatch.setattr(sys, "stderr", pipe)
    assert main(args) == 0 and pipe.getvalue() == ""
