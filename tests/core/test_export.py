"""Simulation formats (core/export.py): the named groups, and every format read back."""

from __future__ import annotations

import meshio
import numpy as np
import pytest

import core
from core.cli import main as cli_main
from core.export import mesh_groups, quad_measures, write_simulation
from core.geometry import components

from .conftest import load, sample_path
from .identity import cases as identity_cases

SAMPLES = ["two_circles", "crack", "countries", "annulus", "figure8"]
RANDOM = [c for c in identity_cases() if c.name.startswith("random/")][:12]


def _domain_and_mesh(name):
    fill = "union" if name in ("two_circles", "countries") else "evenodd"
    domain = core.Domain.load(sample_path(name)).validated(fill)
    return domain, core.quad_mesh(domain, size=domain.extent / 30)


def _random(case):
    dom = case.make()
    dom = dom if isinstance(dom, core.ValidDomain) else dom.validated(case.fill)
    opts = dict(case.options)
    frac = opts.pop("size_fraction")
    return dom, core.quad_mesh(dom, dom.extent * frac, **opts)


def _matched(points, vertices):
    """``(n,)``: the index in ``vertices`` of each of ``points`` (the same set, reordered)."""
    order_p = np.lexsort(points.T[::-1])
    order_v = np.lexsort(vertices.T[::-1])
    assert np.allclose(points[order_p], vertices[order_v])
    out = np.empty(len(points), np.int64)
    out[order_p] = order_v
    return out


def _edge_set(e):
    return {tuple(sorted(map(int, x))) for x in e}


def _all_edges(quads):
    e = np.stack([quads, np.roll(quads, -1, axis=1)], axis=2).reshape(-1, 2)
    return np.sort(e, axis=1), np.repeat(np.arange(len(quads)), 4)


def _check_groups(domain, mesh):
    g = mesh_groups(mesh, domain)
    # Regions partition the quads.
    idx = np.concatenate(list(g.regions.values()))
    assert np.array_equal(np.sort(idx), np.arange(mesh.n_quads))
    for name, q in g.regions.items():
        assert (mesh.regions[q] == int(name.split("_")[1])).all()
    # The boundary is the mesh's boundary; its loops split it into closed walks (connected,
    # every vertex of even degree: 4 where two lobes touch, as on the figure 8).
    assert _edge_set(g.edges["boundary"]) == _edge_set(mesh.boundary_edges)
    loops = [v for k, v in g.edges.items() if k.startswith("loop_")]
    assert sum(len(v) for v in loops) == len(mesh.boundary_edges)
    for e in loops:
        degree = np.bincount(e.ravel())
        assert (degree[degree > 0] % 2 == 0).all()
        label = components(e[:, 0], e[:, 1], mesh.n_vertices)[np.unique(e)]
        assert len(np.unique(label)) == 1
    # Borders are exactly the edges between quads of two regions.
    edges, owner = _all_edges(mesh.quads)
    key = {}
    for (a, b), q in zip(map(tuple, edges), owner):
        key.setdefault((int(a), int(b)), []).append(int(mesh.regions[q]))
    want = {}
    for e, r in key.items():
        if len(r) == 2 and r[0] != r[1]:
            want.setdefault(f"border_{min(r)}_{max(r)}", set()).add(e)
    got = {k: _edge_set(v) for k, v in g.edges.items() if k.startswith("border_")}
    assert got == want
    # Each hanging curve is covered by its edges: their length is the curve's, within the
    # chord error, and they are inner edges.
    arr = domain.arrangement
    for c, chain in enumerate(arr.chains):
        if arr.closed[c] or arr.left[c] != arr.right[c]:
            continue
        e = g.edges[f"curve_{c}"]
        length = np.linalg.norm(mesh.vertices[e[:, 0]] - mesh.vertices[e[:, 1]], axis=1).sum()
        true = np.linalg.norm(np.diff(chain, axis=0), axis=1).sum()
        assert 0.97 * true <= length <= true * (1 + 1e-9)
        assert not (_edge_set(e) & _edge_set(mesh.boundary_edges))
    return g


@pytest.mark.parametrize("name", SAMPLES)
def test_groups_of_samples(name):
    _check_groups(*_domain_and_mesh(name))


@pytest.mark.parametrize("case", RANDOM, ids=[c.name for c in RANDOM])
def test_groups_of_random_domains(case):
    try:
        domain, mesh = _random(case)
    except core.QuadMeshError:
        pytest.skip("the identity record refuses this one")
    _check_groups(domain, mesh)


def test_scaled_jacobian_is_verdicts():
    """Verdict's quad scaled Jacobian, computed independently: the least, over the corners, of
    the cross product of the two edges leaving the corner over their lengths."""
    domain, mesh = _domain_and_mesh("crack")
    c = mesh.corners()
    e1 = np.roll(c, -1, axis=1) - c
    e2 = np.roll(c, 1, axis=1) - c
    cross = e1[..., 0] * e2[..., 1] - e1[..., 1] * e2[..., 0]
    sj = (cross / (np.linalg.norm(e1, axis=2) * np.linalg.norm(e2, axis=2))).min(axis=1)
    assert np.allclose(quad_measures(mesh)["scaled_jacobian"], sj)
    assert (sj > 0).all()


@pytest.mark.parametrize("version", ["4.1", "2.2"])
@pytest.mark.parametrize("name", ["two_circles", "crack"])
def test_gmsh_file_has_every_group_by_name(tmp_path, name, version):
    domain, mesh = _domain_and_mesh(name)
    groups = mesh_groups(mesh, domain)
    path = tmp_path / "out.msh"
    write_simulation(mesh, domain, path, version)
    back = meshio.read(path)
    # MSH 4.1 lists nodes by entity: match them to the mesh's vertices by position.
    original = _matched(back.points[:, :2], mesh.vertices)
    names = {**groups.regions, **groups.edges}
    assert set(back.field_data) == set(names)
    tag_of = {int(v[0]): (k, int(v[1])) for k, v in back.field_data.items()}
    per_group = {}
    for block, tags in zip(back.cells, back.cell_data["gmsh:physical"]):
        for t in np.unique(tags):
            name_, dim = tag_of[int(t)]
            assert dim == (2 if block.type == "quad" else 1)
            per_group.setdefault(name_, []).append(original[block.data[tags == t]])
    for name_, want in groups.regions.items():
        got = np.concatenate(per_group[name_])
        assert {tuple(q) for q in got} == {tuple(q) for q in mesh.quads[want]}
    for name_, want in groups.edges.items():
        assert _edge_set(np.concatenate(per_group[name_])) == _edge_set(want)


@pytest.mark.parametrize("suffix", [".vtu", ".xdmf"])
def test_vtu_and_xdmf_carry_the_cell_data(tmp_path, suffix):
    domain, mesh = _domain_and_mesh("two_circles")
    path = tmp_path / f"out{suffix}"
    write_simulation(mesh, domain, path)
    back = meshio.read(path)
    quads = [i for i, b in enumerate(back.cells) if b.type == "quad"]
    assert len(quads) == 1 and np.array_equal(back.cells[quads[0]].data, mesh.quads)
    assert np.array_equal(back.cell_data["region"][quads[0]], mesh.regions)
    measures = quad_measures(mesh)
    for key in ("min_angle", "scaled_jacobian"):
        assert np.allclose(back.cell_data[key][quads[0]], measures[key])
    n_lines = sum(len(b.data) for b in back.cells if b.type == "line")
    assert n_lines == sum(len(e) for e in mesh_groups(mesh, domain).edges.values())


def test_abaqus_file_has_plane_quads_element_and_node_sets(tmp_path):
    """Quads are CPS4 (meshio's own writer would call them CAX4P), regions element sets,
    the 1-D groups node sets."""
    domain, mesh = _domain_and_mesh("two_circles")
    groups = mesh_groups(mesh, domain)
    path = tmp_path / "out.inp"
    write_simulation(mesh, domain, path)
    text = path.read_text()
    assert "*ELEMENT, TYPE=CPS4\n" in text and "CAX4P" not in text
    back = meshio.read(path)
    assert [b.type for b in back.cells] == ["quad"]
    assert np.array_equal(back.cells[0].data, mesh.quads)
    for name, idx in groups.regions.items():
        assert np.array_equal(np.sort(back.cell_sets[name][0]), idx)
    for name, e in groups.edges.items():
        assert np.array_equal(np.sort(back.point_sets[name]), np.unique(e))


@pytest.mark.parametrize("version", ["4.1", "2.2"])
def test_gmsh_itself_reads_the_groups(tmp_path, version):
    """Gmsh (the judge, not a runtime dependency) opens the file and finds every physical
    group, by name and dimension, with as many elements as the group has."""
    import gmsh

    domain, mesh = _domain_and_mesh("two_circles")
    groups = mesh_groups(mesh, domain)
    path = tmp_path / "out.msh"
    write_simulation(mesh, domain, path, version)
    gmsh.initialize(["-v", "0"])
    try:
        gmsh.open(str(path))
        found = {}
        for dim, tag in gmsh.model.getPhysicalGroups():
            count = 0
            for entity in gmsh.model.getEntitiesForPhysicalGroup(dim, tag):
                count += sum(len(t) for t in gmsh.model.mesh.getElements(dim, entity)[1])
            found[gmsh.model.getPhysicalName(dim, tag)] = (dim, count)
    finally:
        gmsh.finalize()
    want = {name: (2, len(q)) for name, q in groups.regions.items()}
    want.update({name: (1, len(e)) for name, e in groups.edges.items()})
    assert found == want


def test_cli_writes_msh_22(tmp_path):
    out = tmp_path / "crack.msh"
    code = cli_main(["mesh", str(sample_path("crack")), "-o", str(out), "--msh-version", "2.2"])
    assert code == 0
    assert out.read_text().startswith("$MeshFormat\n2.2")
    assert "loop_0" in meshio.read(out).field_data


def test_unknown_simulation_suffix_is_a_clear_error(tmp_path):
    domain = load("square")
    mesh = core.quad_mesh(domain, size=0.2)
    with pytest.raises(core.QuadMeshError, match="simulation format"):
        write_simulation(mesh, domain, tmp_path / "out.stl")


def test_named_curves_name_their_regions_in_every_format(tmp_path):
    """Curves named in the domain JSON (``"name"``): a region takes the innermost name around
    it, regions sharing a name are one group, an unnamed region keeps ``region_<k>``, a name
    that is a generated group's is prefixed; the names survive the JSON round trip and reach
    the Abaqus element sets."""
    square = lambda x0, y0, w: [[x0, y0], [x0 + w, y0], [x0 + w, y0 + w], [x0, y0 + w]]  # noqa: E731
    data = {
        "curves": [
            {"points": square(0, 0, 6), "name": "air"},
            {"points": square(1, 1, 1), "name": "coil"},
            {"points": square(4, 4, 1), "name": "coil"},
            {"points": square(1, 4, 1), "name": "boundary"},
            square(4, 1, 1),
        ]
    }
    domain = core.Domain.from_dict(data)
    back = core.Domain.from_dict(domain.to_dict())
    assert [c.name for c in back.curves] == [c.name for c in domain.curves]
    domain = domain.validated("union")
    mesh = core.quad_mesh(domain, size=0.25)
    groups = mesh_groups(mesh, domain)
    assert set(groups.regions) == {"air", "coil", "named_boundary"}
    coil = [k for k, n in enumerate(domain.region_names) if n == "coil"]
    assert len(coil) == 2
    assert np.array_equal(groups.regions["coil"], np.flatnonzero(np.isin(mesh.regions, coil)))
    assert sum(len(v) for v in groups.regions.values()) == mesh.n_quads
    path = tmp_path / "named.inp"
    write_simulation(mesh, domain, path)
    assert {"air", "coil", "named_boundary"} <= set(meshio.read(path).cell_sets)


def test_a_name_that_is_not_a_string_is_a_clear_error():
    with pytest.raises(core.InvalidDomainError, match='curve 0: "name" must be a string'):
        core.Domain.from_dict({"curves": [{"points": [[0, 0], [1, 0], [0, 1]], "name": 3}]})
