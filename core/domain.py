"""Domain: the input curves and points, read and validated (paper section 2, input; 2.3.1).

A domain is a set of curves (polylines, closed or open) and isolated points, in the plane. This
module reads it from the JSON format of ``ARCHITECTURE.md`` section 4 or from an SVG file
(through ``svgelements``), validates it once, and hands the rest of the pipeline the invariant it
relies on:

* every closed curve (*loop*) has at least three distinct points and positive area; loops may
  touch or cross one another and themselves: they are noded into an arrangement of chains and
  faces (:mod:`core.arrangement`), and the fill rule says which faces are meshed, each a region;
* every open curve (a *hanging* curve: a crack, a feature line) has two distinct points or more;
  the parts of it inside the meshed region are carried on mesh edges without splitting a region;
* every isolated point lies inside the meshed region and becomes a mesh vertex; a point on a
  curve becomes a kept vertex of that curve;
* each simple loop is oriented with its even-odd interior on its left.

Coordinates are rounded to multiples of ``COORDINATE_GRID`` × extent. Repairs, each logged: duplicate consecutive points (and a closing point that repeats the first)
are merged; a part of a loop with zero width (a spike that retraces itself, as font outlines
have) is dropped when the loop's area is unchanged; an open curve whose ends are within
``NEARLY_CLOSED`` × extent is closed; coincident isolated points are merged. Everything else
wrong is a :class:`~core.errors.InvalidDomainError` that says what and where — among them a
domain with only open curves, which says how far each curve's ends are apart.
"""

from __future__ import annotations

import json
import logging
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import shapely
from shapely.validation import make_valid

from . import tolerances as tol
from .arrangement import Arrangement
from .arrangement import build as build_arrangement
from .dxf import read_dxf
from .errors import InvalidDomainError, InvalidOptionError, OpenCurvesError
from .fonts import read_text_curves
from .names import region_names
from .points import isolated_and_kept, merged_points, points_on_curves
from .sizing import size_hints
from .svg import read_svg_curves

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Curve:
    """One input curve: ``points`` is ``(n, 2) float64``; closed curves do not repeat point 0.
    ``size``: the boundary size wanted along it (finer than the mesh's ``size``; None: that);
    ``name``: of the region a closed curve bounds (a DXF layer; ``names.py``)."""

    points: np.ndarray
    closed: bool = True
    size: float | None = None
    name: str | None = None


@dataclass(frozen=True)
class Domain:
    """Curves and isolated points to be meshed.

    Construct it with :meth:`from_json`, :meth:`from_svg`, :meth:`from_dict` or directly from
    ``Domain(curves=[...])`` where each curve is a :class:`Curve` or an ``(n, 2)`` array-like of
    a closed loop. Validation happens in :meth:`validated`, which the pipeline calls once.
    """

    curves: tuple = ()
    points: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    point_sizes: np.ndarray | None = None  # (p,) the size wanted around each point; NaN: none

    def __post_init__(self) -> None:
        curves = tuple(_as_curve(c) for c in self.curves)
        object.__setattr__(self, "curves", curves)
        pts = np.asarray(self.points, dtype=np.float64).reshape(-1, 2)
        object.__setattr__(self, "points", pts)
        sizes = np.full(len(pts), np.nan) if self.point_sizes is None else self.point_sizes
        object.__setattr__(self, "point_sizes", np.asarray(sizes, np.float64).reshape(-1))

    # -- readers ------------------------------------------------------------------------------
    @classmethod
    def from_dict(cls, data: dict) -> Domain:
        """Build a domain from the JSON object ``{"curves": [...], "points": [...]}``."""
        if not isinstance(data, dict) or "curves" not in data:
            raise InvalidDomainError(
                'a domain is a JSON object with a "curves" list, e.g. '
                '{"curves": [{"points": [[0,0],[1,0],[1,1]], "closed": true}]}'
            )
        curves = []
        for i, c in enumerate(data["curves"]):
            if isinstance(c, dict):
                if "points" not in c:
                    raise InvalidDomainError(f'curve {i} has no "points" list')
                points, closed = _coords(c["points"], f"curve {i}"), bool(c.get("closed", True))
                size, name = _size(c.get("size"), f"curve {i}"), _name(c.get("name"), i)
                curves.append(Curve(points, closed, size, name))
            else:
                curves.append(Curve(_coords(c, f"curve {i}"), True))
        raw = data.get("points", [])
        sizes = [
            _size(p.get("size"), f"point {k}") if isinstance(p, dict) else None
            for k, p in enumerate(raw)
        ]
        xy = [p.get("point") if isinstance(p, dict) else p for p in raw]
        point_sizes = np.array([np.nan if z is None else z for z in sizes], np.float64)
        return cls(curves=tuple(curves), points=_coords(xy, "points"), point_sizes=point_sizes)

    @classmethod
    def from_json(cls, path: str | Path) -> Domain:
        """Read the JSON domain format of ARCHITECTURE.md section 4."""
        try:
            data = json.loads(Path(path).read_text())
        except json.JSONDecodeError as exc:
            raise InvalidDomainError(f"{path}: not valid JSON ({exc})") from exc
        return cls.from_dict(data)

    @classmethod
    def from_svg(cls, path: str | Path, flatness: float = 1e-3) -> Domain:
        """Read the paths and shapes of an SVG file (transforms applied, y pointing up).

        Curved segments are flattened so that no chord deviates from the curve by more than
        ``flatness`` × the drawing's extent.
        """
        pieces = read_svg_curves(path, flatness)
        return cls(curves=tuple(Curve(points, closed) for points, closed in pieces))

    @classmethod
    def from_dxf(cls, path: str | Path, flatness: float = 1e-3) -> Domain:
        """Read a DXF drawing's outlines (``dxf.py``): closed entities and pieces drawn end to
        end bound the domain, open ones are hanging curves, POINTs isolated points; curves
        flattened within ``flatness`` × the drawing's extent."""
        pieces, points = read_dxf(path, flatness)
        curves = tuple(Curve(p, closed, None, layer) for p, closed, layer in pieces)
        return cls(curves=curves, points=points)

    @classmethod
    def from_text(cls, text: str, font: str | Path, segments: int = 8) -> Domain:
        """The glyph outlines of ``text`` in a TrueType/OpenType ``font`` (em units; each
        Bézier flattened into ``segments`` chords, as Blender flattens text by its resolution)."""
        pieces = read_text_curves(text, font, segments)
        if not pieces:
            raise InvalidDomainError(f"{text!r} has no outline in {font}")
        return cls(curves=tuple(Curve(points, closed) for points, closed in pieces))

    @classmethod
    def load(cls, path: str | Path) -> Domain:
        """Read a domain file by its extension: ``.json``, ``.svg`` or ``.dxf``."""
        suffix = Path(path).suffix.lower()
        if suffix == ".json":
            return cls.from_json(path)
        if suffix == ".svg":
            return cls.from_svg(path)
        if suffix == ".dxf":
            return cls.from_dxf(path)
        raise InvalidDomainError(
            f"{path}: unknown domain format {suffix!r}; use .json, .svg or .dxf"
        )

    def to_dict(self) -> dict:
        curves = [{"points": c.points.tolist(), "closed": c.closed} for c in self.curves]
        for out, c in zip(curves, self.curves):
            out.update({k: v for k, v in (("size", c.size), ("name", c.name)) if v is not None})
        points = [
            {"point": p.tolist(), "size": float(h)} if np.isfinite(h) else p.tolist()
            for p, h in zip(self.points, self.point_sizes)
        ]
        return {"curves": curves, "points": points}

    # -- geometry -----------------------------------------------------------------------------
    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """``(xmin, ymin, xmax, ymax)`` of every curve point and isolated point."""
        allp = np.concatenate([c.points for c in self.curves] + [self.points])
        if len(allp) == 0:
            raise InvalidDomainError("the domain is empty: it has no curves and no points")
        return (*allp.min(axis=0), *allp.max(axis=0))

    @property
    def extent(self) -> float:
        x0, y0, x1, y1 = self.bounds
        return float(max(x1 - x0, y1 - y0))

    def validated(self, fill: str = "evenodd") -> ValidDomain:
        """Check every rule of the module docstring; return the domain ready to mesh.

        ``fill`` is ``"evenodd"`` (nesting makes holes, like SVG and Blender's curve fill) or
        ``"union"`` (every bounded face of the curves is meshed, each its own region).
        """
        if fill not in ("evenodd", "union"):
            raise InvalidOptionError(f'fill must be "evenodd" or "union", got {fill!r}')
        return _validate(self, fill)


@dataclass(frozen=True)
class ValidDomain:
    """The validated domain the pipeline works on.

    ``loops`` are the validated input loops, ``(n_i, 2) float64``, simple ones oriented with the
    even-odd interior on their left; ``open_curves`` the validated hanging curves.
    ``arrangement`` holds the chains and regions the mesh is built on (see
    :mod:`core.arrangement`); ``region`` is the whole meshed area as a shapely geometry.
    ``points (p, 2)`` are the isolated points inside it; ``kept (k, 2)`` the input points that
    lie on a curve, now vertices of it that the mesh keeps exactly.
    """

    loops: tuple
    region: object
    extent: float
    bounds: tuple
    fill: str
    arrangement: Arrangement
    open_curves: tuple = ()
    points: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    kept: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    size_hints: tuple = ()  # (shapely geometry, size) of the curves and points given a size
    region_names: tuple = ()  # per region of the arrangement: its name, or None (names.py)

    @property
    def area(self) -> float:
        return float(self.region.area)

    @property
    def perimeter(self) -> float:
        """Total length of the curves the mesh carries (boundaries and region borders)."""
        a = self.arrangement
        return float(sum(polyline_length(c, closed) for c, closed in zip(a.chains, a.closed)))

    def region_locator(self):
        """``region_of(xy (k, 2)) -> (k,) int``: the region holding each point, −1 if none."""
        regions = np.asarray(self.arrangement.regions, dtype=object)
        for r in regions:
            shapely.prepare(r)
        tree = shapely.STRtree(regions)

        def region_of(xy: np.ndarray) -> np.ndarray:
            out = np.full(len(xy), -1, np.int64)
            if len(xy) == 0:
                return out
            # Bounding boxes first (the tree), then the exact test on each region's prepared
            # polygon: a "within" predicate in the tree query would not use the preparation, and
            # a region with tens of thousands of vertices would be tested unprepared per point.
            pi, ri = tree.query(shapely.points(xy))
            order = np.argsort(ri, kind="stable")
            pi, ri = pi[order], ri[order]
            bounds = np.flatnonzero(np.diff(np.concatenate([[-1], ri, [len(regions)]])))
            for a, b in zip(bounds[:-1], bounds[1:]):
                if a == b:
                    continue
                pts = pi[a:b]
                inside = shapely.contains_xy(regions[ri[a]], xy[pts, 0], xy[pts, 1])
                out[pts[inside]] = ri[a]
            return out

        return region_of

    def segments(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """All chain segments: ``starts (m,2)``, ``ends (m,2)``, ``chain id (m,)``.

        Segment ``k`` of chain ``i`` runs from point ``k`` to point ``k+1`` (wrapping on closed
        chains), so the segments of each chain are contiguous and in curve order.
        """
        a = self.arrangement
        starts = [c if closed else c[:-1] for c, closed in zip(a.chains, a.closed)]
        ends = [
            np.roll(c, -1, axis=0) if closed else c[1:] for c, closed in zip(a.chains, a.closed)
        ]
        ids = [np.full(len(st), i) for i, st in enumerate(starts)]
        return np.concatenate(starts), np.concatenate(ends), np.concatenate(ids)


def _as_curve(c) -> Curve:
    if isinstance(c, Curve):
        points = np.asarray(c.points, dtype=np.float64).reshape(-1, 2)
        return Curve(points, bool(c.closed), _size(c.size, "a curve"), c.name)
    return Curve(_coords(c, "curve"), True)


def _size(size, what: str) -> float | None:
    """A size given for ``what``: None, or a positive finite number."""
    if size is None:
        return None
    if not (isinstance(size, (int, float)) and np.isfinite(size) and size > 0):
        raise InvalidDomainError(f'{what}: "size" must be a positive number, got {size!r}')
    return float(size)


def _name(name, i: int) -> str | None:
    if name is not None and not isinstance(name, str):
        raise InvalidDomainError(f'curve {i}: "name" must be a string, got {name!r}')
    return name


def _coords(pts, what: str) -> np.ndarray:
    try:
        arr = np.asarray(pts, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InvalidDomainError(f"{what}: coordinates must be numbers ({exc})") from exc
    if arr.size == 0:
        return np.zeros((0, 2))
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise InvalidDomainError(
            f"{what}: expected a list of [x, y] pairs, got an array of shape {arr.shape}"
        )
    return arr


def polyline_length(p: np.ndarray, closed: bool = True) -> float:
    """The length of the polyline through ``p (n, 2)``, with its closing segment if closed."""
    steps = np.roll(p, -1, axis=0) - p if closed else np.diff(p, axis=0)
    return float(np.linalg.norm(steps, axis=1).sum())


def _signed_area(p: np.ndarray) -> float:
    x, y = p[:, 0], p[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


def _fmt(xy) -> str:
    return f"({xy[0]:.6g}, {xy[1]:.6g})"


def _validate(domain: Domain, fill: str) -> ValidDomain:
    if not domain.curves:
        raise InvalidDomainError("the domain has no curves: give at least one closed loop")
    _check_coordinates(domain)
    extent = domain.extent
    if not extent > 0:
        raise InvalidDomainError("the domain has zero extent: all its points coincide")
    merge = tol.DUPLICATE_POINT * extent
    grid = tol.COORDINATE_GRID * extent
    loops, opens, open_curve = _valid_curves(domain, merge, grid, extent)
    points = merged_points(_on_grid(domain.points, grid), merge)
    points, kept, loops, opens = points_on_curves(points, loops, opens, extent)
    oriented = _oriented(loops)
    arr = build_arrangement(oriented, opens, fill, extent)
    if not arr.regions:
        raise InvalidDomainError(
            f"nothing to mesh: no face of the curves is inside under fill {fill!r}"
        )
    region = shapely.union_all(np.asarray(arr.regions, dtype=object))
    shapely.prepare(region)
    _check_open_curves_inside(opens, open_curve, region, merge)
    points, kept = isolated_and_kept(points, kept, arr, region)
    return ValidDomain(
        loops=tuple(oriented),
        region=region,
        extent=extent,
        bounds=domain.bounds,
        fill=fill,
        arrangement=arr,
        open_curves=tuple(opens),
        points=points,
        kept=kept,
        size_hints=size_hints(domain.curves, domain.points, domain.point_sizes),
        region_names=region_names(domain.curves, arr.regions),
    )


def _check_coordinates(domain: Domain) -> None:
    """Every coordinate finite and within ``MAX_COORDINATE``."""
    for i, c in enumerate(domain.curves):
        bad = ~np.isfinite(c.points).all(axis=1)
        if bad.any():
            k = int(np.flatnonzero(bad)[0])
            raise InvalidDomainError(
                f"curve {i}, point {k} is {c.points[k].tolist()}: coordinates must be finite "
                "numbers (no NaN or infinity)"
            )
        big = np.abs(c.points).max(initial=0.0)
        if big > tol.MAX_COORDINATE:
            raise InvalidDomainError(
                f"curve {i} has a coordinate of magnitude {big:.3g}, beyond "
                f"{tol.MAX_COORDINATE:.0e}: move or scale the drawing closer to the origin"
            )
    bad = ~np.isfinite(domain.points).all(axis=1)
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        raise InvalidDomainError(f"point {k} is {domain.points[k].tolist()}: not finite")


def _valid_curves(domain: Domain, merge: float, grid: float, extent: float):
    """The loops and the open curves, each validated (a nearly closed curve closed), and
    the input index of each open curve; refuses a domain with no loop."""
    loops, opens, open_curve = [], [], []
    for i, c in enumerate(domain.curves):
        p = _on_grid(c.points, grid)
        if len(p) == 0:
            raise InvalidDomainError(f"curve {i} has no points")
        closed = c.closed
        gap = float(np.linalg.norm(p[-1] - p[0]))
        if not closed and len(p) >= 3 and gap <= tol.NEARLY_CLOSED * extent:
            log.warning("curve %d: closed its ends, %.3g apart (nearly closed)", i, gap)
            closed = True
        if not closed:
            opens.append(_valid_open_curve(p, i, merge))
            open_curve.append(i)
            continue
        loops.append(_valid_loop(p, i, merge, extent))
    if not loops:
        gaps = ", ".join(
            f"curve {i} is open (its ends are "
            f"{np.linalg.norm(domain.curves[i].points[-1] - domain.curves[i].points[0]):.6g} apart)"
            for i in open_curve[:3]
        )
        raise OpenCurvesError(
            f"nothing to mesh: {gaps}; only closed loops bound a domain (open curves are "
            'carried inside one). Close a curve, or mark it "closed": true if its last point '
            "should connect to its first",
            open_curve,
        )
    return loops, opens, open_curve


def _check_open_curves_inside(opens, open_curve, region, merge: float) -> None:
    """Every open curve has a part inside the meshed region (else nothing carries it)."""
    if not opens:
        return
    lines = np.asarray([shapely.LineString(p) for p in opens], dtype=object)
    inside = shapely.length(shapely.intersection(lines, region))
    for k in np.flatnonzero(inside <= merge):
        i = open_curve[k]
        p = opens[k]
        raise InvalidDomainError(
            f"curve {i} is open (its ends are {np.linalg.norm(p[-1] - p[0]):.6g} apart) and "
            "lies outside every meshed region, so there is nothing to carry it on. Close "
            'it (mark it "closed": true) if it should bound a region, or move it inside one'
        )


def _on_grid(p: np.ndarray, grid: float) -> np.ndarray:
    """``p`` rounded to multiples of ``grid``: coordinates that differ by less than that (a
    vertex 1e-300 off a line) are one, so the arrangement never sees a sliver topology."""
    return np.round(p / grid) * grid


def _valid_loop(p: np.ndarray, i: int, merge: float, extent: float) -> np.ndarray:
    """A closed curve with duplicates merged; zero-width spikes dropped (module docstring).

    A loop that crosses or touches itself is kept: the arrangement nodes it like any crossing
    of two loops (a figure-eight becomes two lobes meeting at a junction).
    """
    # Merge duplicate consecutive points, including a closing point equal to the first.
    keep = np.linalg.norm(p - np.roll(p, 1, axis=0), axis=1) > merge
    if len(p) > 1 and not keep.any():
        keep[0] = True
    p = p[keep] if len(p) > 1 else p
    if len(p) < 3:
        raise InvalidDomainError(
            f"curve {i} has {len(p)} distinct point(s); a closed loop needs at least 3"
        )
    if polyline_length(p) <= merge:
        raise InvalidDomainError(f"curve {i} has zero length")
    centred = p - p.mean(axis=0)
    thinness = np.linalg.svd(centred, compute_uv=False)[-1] / np.sqrt(len(p))
    if thinness <= math.sqrt(tol.MIN_LOOP_AREA) * extent:
        raise InvalidDomainError(
            f"curve {i} encloses zero area (its points are collinear), near {_fmt(p[0])}"
        )
    if not shapely.LinearRing(p).is_simple:
        p = _drop_zero_width_parts(p, i, extent)
    return p


def _valid_open_curve(p: np.ndarray, i: int, merge: float) -> np.ndarray:
    """An open (hanging) curve with duplicate consecutive points merged."""
    keep = np.ones(len(p), bool)
    keep[1:] = np.linalg.norm(np.diff(p, axis=0), axis=1) > merge
    p = p[keep]
    if len(p) < 2:
        raise InvalidDomainError(
            f"curve {i} is open and has {len(p)} distinct point(s); an open curve needs at "
            'least 2 (give a single point in "points" instead)'
        )
    return p


def _oriented(loops: list) -> list:
    """Each simple loop oriented with its even-odd interior on its left: a loop inside an odd
    number of other simple loops runs clockwise. Self-crossing loops have no one orientation
    and are returned as they are (the arrangement gives every chain its two sides anyway)."""
    simple = [k for k, p in enumerate(loops) if shapely.LinearRing(p).is_simple]
    depth = np.zeros(len(loops), dtype=int)
    if simple:
        ptree = shapely.STRtree([shapely.Polygon(loops[k]) for k in simple])
        pi, qi = ptree.query(shapely.points([loops[k][0] for k in simple]), predicate="within")
        for a, b in zip(pi.tolist(), qi.tolist()):
            if a != b:
                depth[simple[a]] += 1
    out = list(loops)
    for k in simple:
        if (_signed_area(loops[k]) > 0) != (depth[k] % 2 == 0):
            out[k] = loops[k][::-1].copy()
    return out


def _drop_zero_width_parts(p: np.ndarray, i: int, extent: float) -> np.ndarray:
    """Repair a loop whose only fault is a part of zero width (a spike that retraces itself).

    Font outlines carry these (Blender's built-in font draws the tail of "Q" that way). When the
    valid interpretation of the loop is one polygon without holes and with the loop's own area,
    the loop is replaced by that polygon's outline; otherwise it is returned unchanged and the
    caller reports the self-crossing.
    """
    valid = make_valid(shapely.Polygon(p))
    parts = [g for g in getattr(valid, "geoms", [valid]) if g.area > 0]
    if len(parts) != 1 or parts[0].geom_type != "Polygon" or len(parts[0].interiors):
        return p
    if abs(parts[0].area - abs(_signed_area(p))) > tol.MIN_LOOP_AREA * extent * extent:
        return p
    q = np.asarray(parts[0].exterior.coords)[:-1]
    if (_signed_area(q) > 0) != (_signed_area(p) > 0):
        q = q[::-1].copy()
    log.warning("curve %d: dropped a zero-width part (a spike that retraces itself)", i)
    return q


def circle(radius: float = 1.0, n: int = 128, center=(0.0, 0.0)) -> np.ndarray:
    """``(n, 2)`` points of a counter-clockwise circle."""
    t = np.linspace(0.0, 2.0 * math.pi, n, endpoint=False)
    return np.column_stack([center[0] + radius * np.cos(t), center[1] + radius * np.sin(t)])
