"""DXF input (core/dxf.py): drawings written with ezdxf, read back as domains and meshed."""

from __future__ import annotations

import math
import subprocess
import sys

import ezdxf
import meshio
import numpy as np
import pytest
import shapely

import core
from core.errors import QuadMeshWarning
from core.export import write_simulation

from .invariants import assert_valid_mesh


def _save(doc, tmp_path, name="drawing.dxf"):
    path = tmp_path / name
    doc.saveas(path)
    return path


def _area(domain: core.ValidDomain) -> float:
    return sum(r.area for r in domain.arrangement.regions)


def test_plate_with_holes_from_mixed_entities(tmp_path):
    """A 4 × 2 plate with rounded corners drawn as LINEs and ARCs end to end (in no particular
    order, some reversed), a CIRCLE hole, a closed LWPOLYLINE slot whose ends are bulges (half
    circles), an ELLIPSE hole and a closed SPLINE hole: one region with four holes, of the area
    the drawing has."""
    doc = ezdxf.new()
    msp = doc.modelspace()
    r = 0.3
    msp.add_line((r, 0), (4 - r, 0))
    msp.add_line((4, 2 - r), (4, r))  # reversed
    msp.add_line((4 - r, 2), (r, 2))
    msp.add_arc((4 - r, r), r, 270, 360)
    msp.add_line((0, r), (0, 2 - r))
    msp.add_arc((r, r), r, 180, 270)
    msp.add_arc((4 - r, 2 - r), r, 0, 90)
    msp.add_arc((r, 2 - r), r, 90, 180)
    msp.add_circle((1.0, 1.0), 0.3)
    # a slot 0.8 long, 0.3 wide, its two ends half circles (bulge 1)
    msp.add_lwpolyline(
        [(2.0, 0.85, 0, 0, 0), (2.8, 0.85, 0, 0, 1), (2.8, 1.15, 0, 0, 0), (2.0, 1.15, 0, 0, 1)],
        format="xyseb",
        close=True,
    )
    msp.add_ellipse((3.4, 0.5), major_axis=(0.2, 0), ratio=0.5)
    t = np.linspace(0, 2 * np.pi, 9)[:-1]
    ring = np.column_stack([1.0 + 0.2 * np.cos(t) + 2.0, 1.6 + 0.12 * np.sin(t)])
    msp.add_spline(fit_points=[*map(tuple, ring), tuple(ring[0])])
    domain = core.Domain.load(_save(doc, tmp_path)).validated()
    assert len(domain.loops) == 5  # the outline, then the circle, slot, ellipse and spline
    assert domain.arrangement.n_regions == 1
    plate = 4 * 2 - (4 - math.pi) * r**2
    holes = math.pi * 0.3**2 + (0.8 * 0.3 + math.pi * 0.15**2) + math.pi * 0.2 * 0.1
    spline = shapely.Polygon(ring).area  # the spline through the ring's points is a bit larger
    assert _area(domain) == pytest.approx(plate - holes - spline, rel=0.01)
    mesh = core.quad_mesh(domain, size=0.1)
    assert_valid_mesh(mesh, domain)


def test_open_line_is_a_hanging_curve_and_points_are_kept(tmp_path):
    """A closed square with a LINE inside it (a crack) and a POINT: the line is carried by the
    mesh as a hanging curve, the point is a mesh vertex."""
    doc = ezdxf.new()
    msp = doc.modelspace()
    msp.add_lwpolyline([(0, 0), (2, 0), (2, 2), (0, 2)], close=True)
    msp.add_line((0.5, 0.5), (1.5, 1.2))
    msp.add_point((1.5, 0.5))
    domain = core.Domain.load(_save(doc, tmp_path)).validated()
    assert len(domain.loops) == 1 and len(domain.open_curves) == 1
    assert np.allclose(domain.points, [[1.5, 0.5]])
    mesh = core.quad_mesh(domain, size=0.2)
    assert_valid_mesh(mesh, domain)
    assert np.min(np.linalg.norm(mesh.vertices - [1.5, 0.5], axis=1)) < 1e-9


def test_block_references_are_exploded_with_their_transform(tmp_path):
    """A block holding a unit circle, inserted twice, scaled 0.2 and moved: two holes."""
    doc = ezdxf.new()
    block = doc.blocks.new("HOLE")
    block.add_circle((0, 0), 1.0)
    msp = doc.modelspace()
    msp.add_lwpolyline([(0, 0), (3, 0), (3, 1), (0, 1)], close=True)
    msp.add_blockref("HOLE", (1, 0.5), dxfattribs={"xscale": 0.2, "yscale": 0.2})
    msp.add_blockref("HOLE", (2, 0.5), dxfattribs={"xscale": 0.2, "yscale": 0.2})
    domain = core.Domain.load(_save(doc, tmp_path)).validated()
    assert len(domain.loops) == 3
    assert _area(domain) == pytest.approx(3 - 2 * math.pi * 0.04, rel=1e-3)


def test_unsupported_entities_are_named_in_a_warning(tmp_path):
    doc = ezdxf.new()
    msp = doc.modelspace()
    msp.add_circle((0, 0), 1.0)
    msp.add_text("label")
    msp.add_text("another")
    msp.add_mtext("notes")
    with pytest.warns(QuadMeshWarning, match="2 TEXT") as record:
        domain = core.Domain.load(_save(doc, tmp_path))
    assert "1 MTEXT" in str(record[0].message)
    assert len(domain.validated().loops) == 1


def test_nothing_closed_gets_the_same_error_as_json(tmp_path):
    """Only open lines: the error JSON input gets (nothing to mesh, which curve is open)."""
    doc = ezdxf.new()
    doc.modelspace().add_line((0, 0), (1, 1))
    domain = core.Domain.load(_save(doc, tmp_path))
    with pytest.raises(core.InvalidDomainError, match="nothing to mesh"):
        domain.validated()


def test_an_empty_drawing_is_a_clear_error(tmp_path):
    path = _save(ezdxf.new(), tmp_path)
    with pytest.raises(core.InvalidDomainError, match="holds no lines, arcs"):
        core.Domain.load(path)


def test_a_file_that_is_not_dxf_is_a_clear_error(tmp_path):
    path = tmp_path / "broken.dxf"
    path.write_text("this is not a drawing")
    with pytest.raises(core.InvalidDomainError, match="not a readable DXF file"):
        core.Domain.load(path)


def test_a_tilted_drawing_is_refused_with_its_z_range(tmp_path):
    doc = ezdxf.new()
    doc.modelspace().add_lwpolyline([(0, 0), (1, 0), (1, 1)], close=True)
    doc.modelspace().add_line((0, 0, 0), (1, 1, 0.5))
    with pytest.raises(core.InvalidDomainError, match="not flat"):
        core.Domain.load(_save(doc, tmp_path))


def test_cli_reads_dxf_and_prints_the_warning(tmp_path):
    doc = ezdxf.new()
    msp = doc.modelspace()
    msp.add_circle((0, 0), 1.0)
    msp.add_text("label")
    path = _save(doc, tmp_path)
    out = tmp_path / "m.json"
    run = subprocess.run(
        [sys.executable, "-m", "core", "mesh", str(path), "--size", "0.2", "-o", str(out)],
        capture_output=True,
        text=True,
        cwd=str(__import__("pathlib").Path(__file__).resolve().parents[2]),
    )
    assert run.returncode == 0, run.stderr
    assert "warning:" in run.stderr and "1 TEXT" in run.stderr
    assert out.exists()


@pytest.mark.parametrize("seed", range(8))
def test_random_polygons_drawn_as_shuffled_lines(tmp_path, seed):
    """A random star-shaped polygon drawn as one LINE per side, shuffled and some reversed, with
    a random polygon hole the same way: joined back into the two loops, same area."""
    rng = np.random.default_rng(seed)

    def star(n, r0, r1, centre):
        t = np.sort(rng.uniform(0, 2 * np.pi, n))
        r = rng.uniform(r0, r1, n)
        return np.column_stack([centre[0] + r * np.cos(t), centre[1] + r * np.sin(t)])

    outer, hole = star(rng.integers(5, 30), 2.0, 3.0, (0, 0)), star(6, 0.3, 0.6, (0.2, 0.1))
    doc = ezdxf.new()
    msp = doc.modelspace()
    sides = [(p, q) for ring in (outer, hole) for p, q in zip(ring, np.roll(ring, -1, axis=0))]
    for k in rng.permutation(len(sides)):
        p, q = sides[k]
        msp.add_line(*((q, p) if rng.random() < 0.5 else (p, q)))
    domain = core.Domain.load(_save(doc, tmp_path)).validated()
    assert len(domain.loops) == 2
    want = shapely.Polygon(outer).area - shapely.Polygon(hole).area
    assert _area(domain) == pytest.approx(want, rel=1e-9)


def test_layers_name_the_regions_they_bound(tmp_path):
    """A plate on layer "steel" with an insert on layer "rubber" drawn as LINEs end to end, a
    loop on the default layer inside the plate, filled by union: each face is named by the
    innermost named curve around it; the .msh file has the names as physical groups (the two
    steel faces one group), read back by meshio."""
    doc = ezdxf.new()
    msp = doc.modelspace()
    msp.add_lwpolyline([(0, 0), (4, 0), (4, 2), (0, 2)], close=True, dxfattribs={"layer": "steel"})
    square = [(1, 0.5), (2, 0.5), (2, 1.5), (1, 1.5)]
    for p, q in zip(square, square[1:] + square[:1]):
        msp.add_line(p, q, dxfattribs={"layer": "rubber"})
    msp.add_circle((3.0, 1.0), 0.4)  # layer "0": no name, so the steel around it names it
    domain = core.Domain.load(_save(doc, tmp_path)).validated("union")
    names = sorted(zip(domain.region_names, [r.area for r in domain.arrangement.regions]))
    assert [n for n, _ in names] == ["rubber", "steel", "steel"]
    assert names[0][1] == pytest.approx(1.0)
    mesh = core.quad_mesh(domain, size=0.1)
    out = tmp_path / "plate.msh"
    write_simulation(mesh, domain, out)
    back = meshio.read(out)
    assert {"steel", "rubber"} <= set(back.field_data)
    assert not any(k.startswith("region_") for k in back.field_data)
    tag = {name: int(v[0]) for name, v in back.field_data.items() if int(v[1]) == 2}
    quads = {
        name: sum(
            len(c.data)
            for c, p in zip(back.cells, back.cell_data["gmsh:physical"])
            if c.type == "quad" and (p == t).all()
        )
        for name, t in tag.items()
    }
    rubber = np.isin(mesh.regions, [k for k, n in enumerate(domain.region_names) if n == "rubber"])
    assert quads["rubber"] == rubber.sum() and quads["steel"] == (~rubber).sum()


def test_a_loop_joined_from_pieces_on_two_layers_has_no_name(tmp_path):
    doc = ezdxf.new()
    msp = doc.modelspace()
    square = [(0, 0), (1, 0), (1, 1), (0, 1)]
    for k, (p, q) in enumerate(zip(square, square[1:] + square[:1])):
        msp.add_line(p, q, dxfattribs={"layer": "a" if k else "b"})
    domain = core.Domain.load(_save(doc, tmp_path)).validated()
    assert domain.region_names == ()
