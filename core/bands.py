"""Band refinement: whole curves refined where zones do not apply (docs/design.md section 6).

The domain's chains and isolated points are *items*; items closer than ``BAND_GAP`` cells of
their size form a *band*. Where a band's cut is not resolved, every item of the band is cut
one halving finer, the other bands keep their size, and the graded template cells make the
transitions between bands (inside a band the paper's constraint C1 holds: all its subdivided
cells have one size). Bands too close to have two sizes are found by the cut (``OTHER_BAND``)
and by the tree (``GRADED_INTO``), and the coarser one refines too.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
import shapely

from . import tolerances as tol
from .assemble import Refined, finish
from .conflicts import Attempt, Reason
from .domain import ValidDomain
from .errors import TooManyElementsError, UnresolvedFeatureError
from .geometry import components
from .level import LevelPart, MeshJob, cut_depths
from .options import estimated_quads
from .quadtree import Grid

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Bands:
    """The domain's curves as items refined independently: its chains, then its isolated points.

    Items closer than ``BAND_GAP`` cells of their size form one band (``band_of``); a band whose
    cut fails is refined as a whole, the others keep their size (local refinement).
    """

    geoms: np.ndarray  # (n,) shapely geometries
    n_chains: int
    length: np.ndarray  # (n,) curve length of each item (0 for a point)
    tree: shapely.STRtree  # over ``geoms``

    @classmethod
    def of(cls, dom: ValidDomain) -> Bands:
        arr = dom.arrangement
        lines = [
            shapely.linestrings(np.vstack([c, c[:1]]) if closed else c)
            for c, closed in zip(arr.chains, arr.closed)
        ]
        points = list(shapely.points(np.reshape(dom.points, (-1, 2))))
        geoms = np.array(lines + points, dtype=object)
        length = np.asarray(shapely.length(geoms), np.float64)
        return cls(geoms, len(lines), length, shapely.STRtree(geoms))

    @property
    def n(self) -> int:
        return len(self.geoms)

    def nearest(self, at: np.ndarray) -> np.ndarray:
        """``(k,)``: the item nearest to each point of ``at (k, 2)``."""
        pair = self.tree.query_nearest(shapely.points(at), all_matches=False)
        out = np.empty(len(at), np.int64)
        out[pair[0]] = pair[1]
        return out

    def band_of(self, active: np.ndarray, at: np.ndarray, gap: float) -> np.ndarray:
        """``(n,) bool``: the items of the bands (among ``active`` items, grouped at ``gap``)
        that hold the item nearest to each point of ``at (k, 2)``."""
        idx = np.flatnonzero(active)
        sub = self.geoms[idx]
        t = shapely.STRtree(sub)
        a, b = t.query(sub, predicate="dwithin", distance=gap)
        label = components(a.astype(np.int64), b.astype(np.int64), len(idx))
        nearest = t.query_nearest(shapely.points(at))[1]
        out = np.zeros(self.n, bool)
        out[idx[np.isin(label, label[nearest])]] = True
        return out


def bands_of(job: MeshJob) -> Bands:
    """The domain's items grouped for band refinement (built on the first refinement only)."""
    return job.memo.get("bands", lambda: Bands.of(job.dom))


@dataclass(frozen=True)
class BandScope:
    """What one depth cuts with band refinement: the items ``here`` of ``bands``."""

    here: np.ndarray
    bands: Bands

    def part(self, job: MeshJob, grid: Grid, d: int) -> LevelPart:
        """Depth d's curves: the chains and points of its bands, whole; a curve of another
        band in its cells fails the preview as it fails the cut."""
        curves, bands = job.curves, self.bands
        chains = self.here[: bands.n_chains]
        points = np.reshape(job.dom.points, (-1, 2))[self.here[bands.n_chains :]]
        kept = job.kept(grid.size) & chains[curves.vchain]
        tips = curves.xy[curves.tip & chains[curves.vchain]]
        cells = job.near_cells(grid, chains[curves.chain])
        return LevelPart(cells, kept, points, chains, tips, chains, None)

    def border_pins(self, d: int) -> tuple[np.ndarray, np.ndarray]:
        """Bands do not touch: no corner is pinned to another depth's."""
        return np.zeros(0, np.int64), np.zeros((0, 2))


def mesh_by_bands(
    job: MeshJob,
    first: Attempt | None,
    failure: Attempt | None,
    asked=None,
    misses=None,
    start: Refined | None = None,
) -> Refined:
    """Refine whole bands (items closer than ``BAND_GAP`` cells) where ``failure`` says, until
    every depth is cut; raises where that passes ``min_size`` or ``max_elements``. ``asked``:
    the halvings each item starts at (the sizes given to curves and points; ``first`` and
    ``failure`` are then None: nothing was cut yet).

    ``misses(mesh) -> Attempt`` (``zones.angle_misses``): the quads of a finished mesh outside
    the variant's bound, which refine their bands too, softly: refining for them goes on
    while each round at least halves them (a halving that does not is not a matter of size:
    an input corner or crossing below the bound, a shoreline kinked at every scale), and
    stops where it would pass ``min_size``, ``max_elements`` or ``MAX_SOFT_QUADS``; the last
    mesh that halved them is the answer, never a refusal. Without ``misses`` the first finished
    mesh is. ``start``: the unrefined mesh when ``failure`` is its misses (it is the answer
    where no round halves them)."""
    bands = bands_of(job)
    # halvings of the cell size, per chain and point
    depth = np.zeros(bands.n, np.int64) if asked is None else np.asarray(asked, np.int64)
    cuts: dict[int, tuple[bytes, Attempt]] = {}
    if first is not None:
        cuts[0] = (np.ones(bands.n, bool).tobytes(), first)
    best, fewest = (None, np.inf) if start is None else (start, len(failure.places()))
    while True:
        if failure is not None:
            soft = best is not None  # refining for misses: a mesh is in hand
            try:
                depth = refined_bands(job, depth, failure, tol.MAX_SOFT_QUADS if soft else None)
            except (TooManyElementsError, UnresolvedFeatureError):
                if best is None:
                    raise
                return best

        def plan(d, _levels, depth=depth):
            here = depth == d
            return here.tobytes(), BandScope(here, bands)

        levels, failure = cut_depths(job, cuts, np.unique(depth).tolist(), plan)
        if failure is not None:
            continue
        result = finish(job, levels)
        if not result.ok:
            failure = result
            continue
        finest = int(depth.max())
        refined = Refined(
            result.value,
            "bands",
            finest,
            job.base.size / 2.0**finest,
            float(bands.length[depth > 0].sum()),
        )
        left = misses(result.value) if misses is not None else Attempt.made(None)
        if left.ok:
            return refined
        count = len(left.places())
        if count > fewest / 2:
            log.info(
                "refining bands leaves %d quads outside the angle bound, kept %d", count, fewest
            )
            return best
        best, fewest, failure = refined, count, left


def refined_bands(
    job: MeshJob, depth: np.ndarray, failure: Attempt, soft_limit: int | None = None
) -> np.ndarray:
    """``depth`` (halvings per item) with the bands that hold the places of ``failure`` one
    halving deeper; raises when that passes ``min_size`` or ``max_elements`` (or, refining
    for misses, ``soft_limit`` quads)."""
    dom, base, bands = job.dom, job.base, bands_of(job)
    min_size, max_elements = job.settings.min_size, job.settings.max_elements
    reason, where = failure.reason, failure.first_place
    at, at_depth = failure.places(), failure.depth
    if reason == Reason.OTHER_BAND:  # a coarser band's curve reaches finer cells: that band refines
        foreign = bands.nearest(at)
        if depth[foreign].min() < at_depth:
            at_depth = int(depth[foreign].min())
            at = at[depth[foreign] == at_depth]
    if at_depth is None:  # found after the depths were joined: the nearest curve's depth
        nearest = bands.nearest(at)
        at_depth = int(depth[nearest[0]])
        at = at[depth[nearest] == at_depth]
    s = base.size / 2.0**at_depth
    band = bands.band_of(depth == at_depth, at, tol.BAND_GAP * s)
    deeper = np.where(band, at_depth + 1, depth)
    finer = estimated_quads(dom, base.size, float((bands.length * 2.0**deeper).sum()))
    if soft_limit is not None and finer > min(soft_limit, max_elements):
        raise TooManyElementsError(
            f"refining the curves near ({where[0]:.6g}, {where[1]:.6g}) for the angle bound "
            f"would give about {finer:,.0f} quads, more than {soft_limit:,}",
            finer,
            soft_limit,
            where=where,
        )
    if finer > max_elements:
        raise TooManyElementsError(
            f"the curves near ({where[0]:.6g}, {where[1]:.6g}) are not resolved at cell size "
            f"{s:.6g} ({reason}); refining further would give about {finer:,.0f} quads, more "
            f"than max_elements={max_elements:,}. Raise max_elements, or simplify the curve "
            "there",
            finer,
            max_elements,
            where=where,
        )
    if s / 2.0 < min_size * (1.0 - 1e-12):
        cap = (
            f"min_size {min_size:.6g}): {reason}. Lower size or min_size, or simplify the curve"
            if job.settings.min_size_given
            else f"the finest the coordinates allow): {reason}; pieces this close may touch. "
            "Join or separate them"
        )
        raise UnresolvedFeatureError(
            f"the curves near ({where[0]:.6g}, {where[1]:.6g}) are not resolved even at cell "
            f"size {s:.6g} ({cap} there",
            where,
        )
    log.info(
        "not resolved at size %.6g near %s (%s); refining %d of %d curves",
        s,
        where,
        reason,
        int(band.sum()),
        bands.n,
    )
    return deeper
