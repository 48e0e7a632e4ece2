"""Simulation formats: the mesh with named groups, written through meshio.

A solver applies loads and boundary conditions by name, so every mesh written here carries:

- a 2-D group per region, ``region_<k>`` (its quads), or per name the input gives regions (a
  DXF layer, a curve's ``"name"``: ``names.py``), holding every region of that name;
- 1-D groups of edges: ``boundary`` (every boundary edge), ``loop_<c>`` (each closed boundary
  loop, numbered by its lowest vertex), ``border_<i>_<j>`` (the edges between regions i < j),
  ``curve_<c>`` (the edges on hanging curve c, numbered as the domain's chains);
- per quad: ``region``, ``min_angle`` (degrees) and ``scaled_jacobian`` (Verdict's quad scaled
  Jacobian: the least sine of its corner angles, 1 for a rectangle).

Formats (``write_simulation``): Gmsh ``.msh`` 4.1 (or 2.2) with physical groups (one entity
per group: a quad block per region, a line block per 1-D group, so an edge in several groups is
repeated once per group); ``.vtu`` and ``.xdmf`` (its arrays in an ``.h5`` file beside it, as
FEniCS reads it) with the quads and the lines, the cell data and a ``group`` tag per line (0 on
quads, then the 1-D groups in order); Abaqus ``.inp`` with ``CPS4`` plane-stress quads, an element set per region and a node
set per 1-D group (line elements would add stiffness there). meshio's Abaqus writer names quads
``CAX4P`` (its type table maps the last Abaqus name it knows to "quad"), so the element type is
written as ``CPS4`` here and read back as quads.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import shapely

from . import tolerances as tol
from .domain import ValidDomain
from .errors import InvalidOptionError
from .geometry import components
from .mesh import QuadMesh
from .quality import verdict_metrics

#: Output suffixes this module writes.
SIMULATION_SUFFIXES = (".msh", ".vtu", ".inp", ".xdmf")

#: The Abaqus element type of a plane quad (plane stress, full integration).
ABAQUS_QUAD = "CPS4"


@dataclass(frozen=True)
class MeshGroups:
    """The named groups of a mesh: ``regions`` name → quad indices, ``edges`` name → ``(m, 2)``
    vertex pairs, in a stable order (regions, boundary, loops, borders, curves)."""

    regions: dict
    edges: dict


def mesh_groups(mesh: QuadMesh, domain: ValidDomain) -> MeshGroups:
    """The regions, the boundary and its loops, the region borders and the hanging curves."""
    regions = _region_groups(mesh.regions, domain.region_names)
    edge, left, right = _edge_quads(mesh.quads)
    on_boundary = right < 0
    edges = {"boundary": edge[on_boundary]}
    b = edge[on_boundary]
    if len(b):
        label = components(b[:, 0], b[:, 1], mesh.n_vertices)[b[:, 0]]
        for i, lab in enumerate(np.unique(label)):
            edges[f"loop_{i}"] = b[label == lab]
    inner = ~on_boundary
    ra, rb = mesh.regions[left[inner]], mesh.regions[right[inner]]
    lo, hi = np.minimum(ra, rb), np.maximum(ra, rb)
    for i, j in sorted({(int(a), int(c)) for a, c in zip(lo[lo != hi], hi[lo != hi])}):
        edges[f"border_{i}_{j}"] = edge[inner][(lo == i) & (hi == j)]
    same = edge[inner][lo == hi]
    edges.update(_hanging_curve_edges(mesh, domain, same))
    return MeshGroups(regions, edges)


def _region_groups(labels: np.ndarray, names: tuple) -> dict:
    """Group name → quads: ``region_<k>``, or the region's name (a name shared by regions is
    one group; a name that another group has already, as "region_0" or "boundary" may be, is
    written "named_<name>")."""
    generated = {f"region_{k}" for k in range(len(names))} | {"boundary"}
    groups: dict = {}  # name -> region labels
    for k in np.unique(labels).tolist():
        name = names[k] if k < len(names) and names[k] is not None else None
        if name is not None and (name in generated or name.startswith(("loop_", "border_"))):
            name = f"named_{name}"
        key = f"region_{k}" if name is None else name
        groups.setdefault(key, []).append(k)
    return {key: np.flatnonzero(np.isin(labels, ks)) for key, ks in groups.items()}


def _edge_quads(quads: np.ndarray):
    """Every edge once (smaller vertex first) and its two quads (``right`` −1 on the
    boundary)."""
    e = np.sort(np.stack([quads, np.roll(quads, -1, axis=1)], axis=2).reshape(-1, 2), axis=1)
    owner = np.repeat(np.arange(len(quads)), 4)
    n = np.int64(quads.max() + 1) if quads.size else np.int64(1)
    key = e[:, 0].astype(np.int64) * n + e[:, 1]
    order = np.argsort(key, kind="stable")
    key, e, owner = key[order], e[order], owner[order]
    first = np.ones(len(key), bool)
    first[1:] = key[1:] != key[:-1]
    starts = np.flatnonzero(first)
    pair = np.r_[starts[1:], len(key)] - starts == 2
    right = np.full(len(starts), -1)
    right[pair] = owner[starts[pair] + 1]
    return e[starts], owner[starts], right


def _hanging_curve_edges(mesh: QuadMesh, domain: ValidDomain, candidates: np.ndarray) -> dict:
    """``curve_<c>`` → the ``candidates`` edges (inside one region) that lie on hanging chain c:
    both ends on it and the edge's middle within a quarter of its length (a chord piece
    bends off its curve by much less)."""
    arr = domain.arrangement
    hanging = [
        c for c in range(len(arr.chains)) if not arr.closed[c] and arr.left[c] == arr.right[c]
    ]
    if not hanging or len(candidates) == 0:
        return {}
    lines = np.array([shapely.linestrings(arr.chains[c]) for c in hanging], dtype=object)
    tree = shapely.STRtree(lines)
    eps = tol.ON_INPUT_CURVE * domain.extent
    a, b = mesh.vertices[candidates[:, 0]], mesh.vertices[candidates[:, 1]]
    ia, ca = tree.query(shapely.points(a), predicate="dwithin", distance=eps)
    ib, cb = tree.query(shapely.points(b), predicate="dwithin", distance=eps)
    n = len(hanging)
    both = np.intersect1d(ia * n + ca, ib * n + cb)
    edge, chain = both // n, both % n
    mid = shapely.points((a[edge] + b[edge]) / 2.0)
    near = shapely.distance(mid, lines[chain]) <= 0.25 * np.linalg.norm(a[edge] - b[edge], axis=1)
    edge, chain = edge[near], chain[near]
    return {f"curve_{hanging[k]}": candidates[edge[chain == k]] for k in np.unique(chain)}


def quad_measures(mesh: QuadMesh) -> dict:
    """Per quad: ``min_angle`` (degrees) and ``scaled_jacobian`` (Verdict's: the least sine of
    its corner angles, 1 for a rectangle; ``quality.verdict_metrics``)."""
    metrics = verdict_metrics(mesh.corners())
    return {key: metrics[key] for key in ("min_angle", "scaled_jacobian")}


def write_simulation(
    mesh: QuadMesh, domain: ValidDomain, path: str | Path, msh_version: str = "4.1"
) -> None:
    """Write ``mesh`` with its groups (module docstring) by the suffix of ``path``."""
    try:
        import meshio
    except ImportError as err:  # an optional dependency: pip install quadmesh[formats]
        raise InvalidOptionError(
            f"{path}: writing simulation formats needs meshio; install it with "
            "`pip install meshio` (or quadmesh[formats])"
        ) from err

    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in SIMULATION_SUFFIXES:
        raise InvalidOptionError(
            f"{path}: not a simulation format; use one of {SIMULATION_SUFFIXES}"
        )
    if msh_version not in ("4.1", "2.2"):
        raise InvalidOptionError(f"msh_version must be '4.1' or '2.2', not {msh_version!r}")
    groups = mesh_groups(mesh, domain)
    points = np.column_stack([mesh.vertices, np.zeros(mesh.n_vertices)])
    if suffix == ".inp":
        _write_abaqus(meshio, mesh, groups, points, path)
        return
    measures = quad_measures(mesh)
    names = list(groups.edges)
    cells = [("quad", mesh.quads)] + [("line", groups.edges[name]) for name in names]
    if suffix == ".msh":
        out = _gmsh_mesh(meshio, mesh, groups, points, measures)
        fmt = "gmsh" if msh_version == "4.1" else "gmsh22"
        meshio.write(path, out, file_format=fmt, binary=False)
        return
    n_lines = [len(groups.edges[name]) for name in names]
    cell_data = {
        "region": [mesh.regions] + [np.full(k, -1) for k in n_lines],
        "group": [np.zeros(mesh.n_quads, np.int64)]
        + [np.full(k, g + 1) for g, k in enumerate(n_lines)],
    }
    for key, value in measures.items():
        cell_data[key] = [value] + [np.full(k, np.nan) for k in n_lines]
    out = meshio.Mesh(points, cells, cell_data=cell_data)
    if suffix == ".xdmf":
        meshio.xdmf.write(path, out)  # heavy data in OUT.h5 beside it (h5py)
    else:
        meshio.write(path, out, file_format="vtu")


def _gmsh_mesh(meshio, mesh, groups: MeshGroups, points, measures):
    """The meshio mesh for Gmsh: one entity per group (a quad block per region, a line block
    per 1-D group), each with its physical group (tags 1.. for the regions, then the 1-D
    groups). Every node is classified on one entity (``gmsh:dim_tags``): a 1-D group's nodes on
    the last group that has them, the others on a region, and every entity keeps at least one."""
    blocks, dims = [], []
    for idx in groups.regions.values():
        blocks.append(("quad", mesh.quads[idx]))
        dims.append(2)
    for edges in groups.edges.values():
        blocks.append(("line", edges))
        dims.append(1)
    owner = np.zeros(mesh.n_vertices, np.int64)
    for tag, (_kind, cells) in enumerate(blocks):
        owner[cells.ravel()] = tag
    for tag, (_kind, cells) in enumerate(blocks):
        if not np.any(owner == tag):
            counts = np.bincount(owner, minlength=len(blocks))
            free = cells.ravel()[counts[owner[cells.ravel()]] > 1]
            owner[free[0]] = tag
    tags = np.arange(1, len(blocks) + 1)
    dim_tags = np.column_stack([np.asarray(dims)[owner], tags[owner]])
    names = [*groups.regions, *groups.edges]
    physical = [np.full(len(cells), tag) for tag, (_k, cells) in zip(tags, blocks)]
    return meshio.Mesh(
        points,
        blocks,
        point_data={"gmsh:dim_tags": dim_tags},
        cell_data={"gmsh:physical": physical, "gmsh:geometrical": physical},
        field_data={name: np.array([tag, dim]) for name, tag, dim in zip(names, tags, dims)},
    )


def _write_abaqus(meshio, mesh, groups: MeshGroups, points, path: Path) -> None:
    """Quads as ``CPS4``, an element set per region, a node set per 1-D group."""
    out = meshio.Mesh(
        points,
        [("quad", mesh.quads)],
        cell_sets={name: [idx] for name, idx in groups.regions.items()},
        point_sets={name: np.unique(e) for name, e in groups.edges.items()},
    )
    meshio.abaqus.write(path, out)
    # The one element block is the quads: name its type (meshio's is CAX4P).
    lines = path.read_text().splitlines(keepends=True)
    lines = [
        f"*ELEMENT, TYPE={ABAQUS_QUAD}\n" if ln.startswith("*ELEMENT, TYPE=") else ln
        for ln in lines
    ]
    path.write_text("".join(lines))
