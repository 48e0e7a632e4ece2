"""The pipeline: the paper's step list, one stage per module (paper section 2).

1. validate the domain; its curves as flat arrays        (domain.py, curves.py)
2. repel lattice corners near the curves, at δ = s/4     (level.py → repel.py, §2.2)
3. cut the cells near the curves into polygons           (level.py → cut.py, §2.3)
4. build the strongly balanced, graded quadtree around
   the cut/deformed cells D and their side neighbours    (assemble.py → quadtree.py, §2.1)
5. midpoint-subdivide every polygon of D                 (assemble.py → subdivide.py, §2.3)
6. mesh the other leaves with the 2-ref templates        (assemble.py → templates.py, §2.4)

D is found before the tree: repelling and cutting depend only on the curves and the lattice, so
the tree can be built once with every D cell and its side neighbours as required leaves
(constraints C1 and C2 of docs/design.md section 0 hold by construction).

7. where the cut is not resolved at the size (curves closer than about a cell, a curve tighter
   than a cell, crowded sharp corners), refine locally and repeat 2–6 for the finer depths:
   a zone of cells around a narrow place (zones.py), or else the band of curves there
   (bands.py); docs/design.md section 6.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import replace
from functools import partial

import numpy as np
import shapely

from . import quadtree
from . import tolerances as tol
from .assemble import Refined, finish
from .bands import mesh_by_bands
from .curves import Curves
from .domain import Domain, ValidDomain, polyline_length
from .errors import InvalidOptionError, QuadMeshError
from .geometry import segment_tree
from .keys import pack
from .level import MeshJob, cut_level
from .memo import Memo
from .mesh import QuadMesh, border_edges_of
from .options import Settings, StageTimer, estimated_quads, quads_for
from .sizing import item_depths
from .zonemap import Zones, ZoneScope
from .zones import angle_misses, mesh_by_zones, misses_of, strays


def quad_mesh(
    domain: Domain | ValidDomain,
    size: float | None = None,
    *,
    repel: str = "grid",
    delta: float = tol.DELTA,
    grading: int = 1,
    sharp_angle: float = 30.0,
    fill: str = "evenodd",
    quality: str = "paper",
    refinement: str = "auto",
    min_size: float | None = None,
    max_size: float | None = None,
    size_field: Callable[[np.ndarray], np.ndarray] | None = None,
    size_from_curvature: int | None = None,
    max_elements: int = 5_000_000,
    progress: Callable[[str, float], bool | None] | None = None,
) -> QuadMesh:
    """Mesh ``domain`` with all-quad elements of boundary size ``size``.

    Parameters
    ----------
    domain : Domain or ValidDomain
    size : float, optional
        Boundary cell size s (elements along the curves are about s/2). Default: extent / 40.
    repel : {"grid", "normal"}
        Grid-aligned (default) or geometry-normal repelling (paper 2.2).
    delta : float
        Repelling distance as a fraction of s; the paper uses 1/4.
    grading : int
        Rings of equal-size cells kept at each level away from the boundary (≥ 1).
    sharp_angle : float
        A curve vertex turning by more than this (degrees) is kept exactly as a mesh vertex.
    fill : {"evenodd", "union"}
        Which faces of the curves are meshed (ignored when ``domain`` is already validated):
        even-odd nesting (holes), or every bounded face as its own region.
    quality : {"paper", "tilt"}
        ``"paper"``: the paper's algorithm. ``"tilt"``: also tilt the sides that a curve crosses
        at less than 45° and place each polygon's centre where its quads' worst angle is best
        (docs/design.md section 9); better angles, about twice the time (docs/angle-bound.md).
    refinement : {"auto", "bands"}
        Where the cut is not resolved at the size: ``"auto"`` refines a zone around a narrow
        place where that pays off, else the band of curves there;
        ``"bands"`` always refines whole bands.
    min_size : float, optional
        Smallest cell size refinement may reach, a cap of the user's. By default refinement
        goes as deep as the curves need while the estimate stays within ``max_elements`` (the
        element budget), and is refused beyond it with the place. ``stats["refinement"]``
        says how it refined.
    max_size : float, optional
        No quadtree cell inside the domain wider than this (≥ ``size``), so no quad either:
        ``max_size = size`` makes every cell the boundary cell size (for a solver that needs
        the interior as fine as the boundary). Default: graded, cells grow away from the curves.
    size_field : callable((k, 2) points) -> (k,) sizes, optional
        The largest cell size wanted at each point inside the domain (a refinement box, a size
        growing with the distance to a feature), sampled at the quadtree cells' centres; never
        below ``size``, combined with ``max_size`` by the minimum (``sizing.py``).
    size_from_curvature : int, optional
        About this many boundary edges per full turn (2π) of a curve's bending: each curve
        between junctions is cut at the size its tightest bend needs, within [``min_size``
        (default s / 64), ``size``]; corners (turning by more than ``sharp_angle``) are not
        bends.
    max_elements : int
        Refuse, before any work, a request estimated to exceed this many quads.
    progress : callable(stage, fraction), optional
        Called after each stage; returning ``False`` cancels the work (``core.Cancelled``).
    """
    t_start = time.perf_counter()
    dom = domain if isinstance(domain, ValidDomain) else domain.validated(fill)
    t_validate = time.perf_counter() - t_start
    options = dict(repel=repel, delta=delta, grading=grading, sharp_angle=sharp_angle)
    options.update(quality=quality, refinement=refinement, min_size=min_size, max_size=max_size)
    options.update(size_field=size_field, size_from_curvature=size_from_curvature)
    settings = Settings.checked(dom, size, max_elements=max_elements, **options)
    job = mesh_job(dom, settings, StageTimer(progress))
    result, refinement_stats = _mesh(job)
    stats = dict(result.stats)
    t_fit = time.perf_counter()
    stats.update(curve_fit(job, result))
    stats["t_fit"] = time.perf_counter() - t_fit
    stats["t_validate"] = t_validate
    stats["t_total"] = time.perf_counter() - t_start
    stats["size_requested"] = settings.size
    stats.update(refinement_stats)
    stats["curve_length"] = job.curves.length
    return QuadMesh(
        result.vertices,
        result.quads,
        result.regions,
        result.boundary_edges,
        result.size,
        stats,
        result.origin,
    )


def mesh_job(dom: ValidDomain, settings: Settings, timer: StageTimer) -> MeshJob:
    """What every depth's cut needs, built once: the curves, their segment tree, the region
    locator and the lattice of the requested size."""
    curves = Curves.of(dom)
    tree = segment_tree(curves.starts, curves.ends)
    base = quadtree.grid_for(dom.bounds, settings.size)
    return MeshJob(dom, base, curves, tree, dom.region_locator(), settings, timer, Memo())


def _mesh(job: MeshJob) -> tuple[QuadMesh, dict]:
    """Steps 2–6 at the requested size; where they fail, step 7 (zones, else bands). Returns
    the mesh and the refinement's statistics."""
    asked = item_depths(job, len(job.dom.arrangement.chains), np.reshape(job.dom.points, (-1, 2)))
    if asked.any():  # curves or points given finer sizes: their bands start at those depths
        _check_asked(job, asked)
        refined = mesh_by_bands(job, None, None, asked)
        return refined.mesh, refined.stats()
    first = cut_level(job, 0, ZoneScope(Zones(), None))
    failure, unrefined = first, None
    if first.ok:
        meshed = finish(job, [first.value])
        failure = meshed
        if meshed.ok:
            unrefined = Refined(meshed.value, None, 0, job.base.size, 0.0)
            failure = angle_misses(job, meshed.value)
            if failure.ok:
                return unrefined.mesh, unrefined.stats()
    # The tilt variant's bound is checked after smoothing, and a halving often brings a band's
    # last quads into it; the paper variant's misses in bands are the kinked shorelines' and
    # the input's own (a whole band's halving did not halve them): its band meshes stand.
    misses = partial(angle_misses, job) if job.settings.quality == "tilt" else None
    if job.settings.refinement == "bands":
        if unrefined is not None and misses is None:
            return unrefined.mesh, unrefined.stats()
        refined = mesh_by_bands(job, first, failure, misses=misses, start=unrefined)
        return refined.mesh, refined.stats()
    refined = mesh_by_zones(job, first, failure, unrefined)
    if refined is None:
        refined = mesh_by_bands(job, first, failure, misses=misses)
    elif misses is not None:
        refined = _bands_where_zones_miss(job, refined, misses, first, failure)
    return refined.mesh, refined.stats()


def _bands_where_zones_miss(job: MeshJob, zoned: Refined, misses, first, failure) -> Refined:
    """With the tilt variant, a zone mesh that keeps quads outside the bound (zones stopped:
    the share, the rounds, misses that did not fall) against the band mesh, whose rounds go on
    while they halve the misses: the bands' where they at least halve the zones' misses, as
    each of their rounds must. A word of text at extent / 60 whose zones reach most of it kept
    14 quads out of [45°, 135°] where bands keep one; where the misses are the input's own
    (curves crossing at 8°), bands made 4.4 times the quads for one miss fewer.

    Where the zones keep quads outside the paper variant's bound away from the kept corners,
    which the tilt variant keeps where it cannot keep its own (issue 16 item 6;
    ``zones.strays``), bands are made as far as ``max_elements`` allows, and taken where they
    keep fewer quads outside it (Hispaniola at extent / 80: 22,517 quads in zones with
    slivers of 11.5° and 165.3° on spits thinner than a cell, 1,533,296 by bands within
    29.4°–149.6°); bands with more are never taken (``zones.Misses``)."""
    left = misses(zoned.mesh)
    if left.ok:
        return zoned
    was = misses_of(job, zoned.mesh, left)
    # Bands as far as they are tried for misses alone (a shoreline's bands: 565,754 quads);
    # the strays are some of the severe misses, so they are looked for only among those.
    limit = job.settings.max_elements
    if not (was.severe and strays(job, zoned.mesh)):
        limit = min(limit, tol.MAX_SOFT_QUADS)
    capped = replace(job, settings=replace(job.settings, max_elements=limit))
    try:
        banded = mesh_by_bands(capped, first, failure, misses=misses)
    except QuadMeshError:
        return zoned
    now = misses_of(job, banded.mesh, misses(banded.mesh))
    if now.severe < was.severe:
        return banded
    return banded if now.severe <= was.severe and 2 * now.places <= was.places else zoned


def curve_fit(job: MeshJob, mesh: QuadMesh) -> dict:
    """How closely the mesh carries the curves (docs/design.md section 5c): ``curve_deviation``,
    the farthest any vertex of a curve that bounds or separates regions lies from the mesh's
    edges on the curves (a hanging curve's vertices are not measured), and how many of the
    curves' vertices that turn by more than ``sharp_angle`` are mesh vertices
    (``corners_kept`` of ``corners``): the others are corners finer than the cell, which the
    chords carry."""
    curves = job.curves
    sharp = curves.xy[curves.turn > job.settings.sharp_angle]
    out = {"corners": int(len(sharp)), "corners_kept": 0, "curve_deviation": 0.0}
    if mesh.n_quads == 0:
        return out
    if len(sharp):
        # A kept vertex is placed at the curve's vertex exactly: compare positions on a grid
        # of ON_INPUT_CURVE × the extent (a sort, not a million shapely points).
        step = tol.ON_INPUT_CURVE * job.dom.extent
        origin = np.asarray(job.dom.bounds[:2])

        def on_grid(xy):
            q = np.rint((xy - origin) / step).astype(np.int64)
            return pack(q[:, 0], q[:, 1])

        out["corners_kept"] = int(np.isin(on_grid(sharp), on_grid(mesh.vertices)).sum())
    bounding = (curves.left != curves.right)[curves.vchain]
    edges = border_edges_of(mesh.quads, mesh.regions, mesh.boundary_edges)
    if bounding.any() and len(edges):
        tree = shapely.STRtree(shapely.linestrings(mesh.vertices[edges]))
        _, dist = tree.query_nearest(shapely.points(curves.xy[bounding]), return_distance=True)
        out["curve_deviation"] = float(dist.max())
    return out


def _check_asked(job: MeshJob, asked: np.ndarray) -> None:
    """The sizes given to curves and points within ``min_size``."""
    finest = job.base.size / 2.0 ** int(asked.max())
    if finest < job.settings.min_size * (1.0 - 1e-12):
        raise InvalidOptionError(
            f"a curve or point asks for size {finest:.6g}, below min_size "
            f"{job.settings.min_size:.6g}: lower min_size, or give it a larger size"
        )


def estimate_elements(
    domain: Domain | ValidDomain, size: float | None = None, max_size: float | None = None
) -> float:
    """A generous estimate of the quads ``quad_mesh(domain, size, max_size=...)`` makes,
    before any work."""
    dom = domain if isinstance(domain, ValidDomain) else domain.validated()
    return estimated_quads(dom, dom.extent / 40.0 if size is None else size, max_size=max_size)


def quick_estimate(
    domain: Domain, size: float | None = None, max_size: float | None = None
) -> float:
    """About the quads ``quad_mesh(domain, size, max_size=...)`` makes, without validating the
    domain (for a front end that shows it while the user sets options): the estimate's formula
    on the curves' length and the bounding box's area, so never below the estimate
    ``max_elements`` is checked against, and cheap (no arrangement is built)."""
    x0, y0, x1, y1 = domain.bounds
    extent = max(x1 - x0, y1 - y0)
    size = extent / 40.0 if size is None else size
    length = sum(polyline_length(c.points, c.closed) for c in domain.curves)
    return quads_for(length, length, (x1 - x0) * (y1 - y0), size, max_size)
