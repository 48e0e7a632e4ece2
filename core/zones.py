"""Local refinement: the rounds that refine zones of finer cells where the curves need them.

A zone (``zonemap.Zones``: the cells each depth meshes, and the three rules that make two
depths' cuts conform at a border, docs/design.md section 6a) starts at the places the unrefined
cut could not resolve; each round refines every place the last one named, at every depth it
names — one halving deeper, or, where a border did not work out, wider — and cuts again the
depths whose part changed (``mesh_by_zones``). Before cutting, the zone grows where the cut is
known to fail at a border (``widened_before_cutting``), with the paper variant also over the
kept vertices a border would demote but whose chords a probe finds do not carry the curve
(``probe.undemotable``). Where zones do not pay (another kind of conflict, a zone over most of
its band, the variant's rounds run out), whole bands refine instead (``bands.py``).
"""

from __future__ import annotations

import logging
import math
from functools import partial
from typing import NamedTuple

import numpy as np
import shapely

from . import tolerances as tol
from .assemble import Refined, finish
from .bands import bands_of
from .conflicts import Attempt, Conflict, Reason
from .curves import Curves
from .cut import straddles_border
from .geometry import corner_angles
from .level import MeshJob
from .mesh import CUT, DEFORMED, TRANSITION
from .options import estimated_quads
from .pieces import cut_zone_depths, piece_name
from .probe import undemotable
from .quadtree import Grid
from .repel import curve_clearance
from .zonemap import ZONE_POLICY, Zones, ZoneScope, demoted_at_borders

log = logging.getLogger(__name__)


#: A zone whose border does not work out somewhere grows this many coarse cells outwards there.
WIDEN_RING = 2

#: Rounds in a row that only widen a border at one depth, for one reason, before whole bands
#: refine instead: a curve that runs along a border line (a fuzzed segment a few millionths
#: off a lattice line) keeps a border corner too close to it however far the border moves,
#: and each widening moved it WIDEN_RING cells along the curve, at 12 s a round with 14
#: depths cut again. The six test maps never reach it (their meshes are the same without it).
WIDENINGS_IN_A_ROW = 6

#: Refining for quads outside the angle bound stops after this many rounds in a row that leave
#: no fewer of them (a halving can add a few misses on the way to removing them: 8 -> 10 -> 0
#: on a hole near its outline with tilt). Bands, whose rounds double a whole band's quads,
#: refine for them only while each round at least halves them (``bands.mesh_by_bands``).
STALE_ROUNDS = 2


def mesh_by_zones(
    job: MeshJob, first: Attempt, failure: Attempt, best: Refined | None = None
) -> Refined | None:
    """Refine zones around the places ``failure`` names until every depth is cut, the
    transitions keep their angles and the cut quads keep the variant's bound
    (``angle_misses``), in either quality variant. None where zones do not pay off (logged):
    another kind of conflict (``ZONE_POLICY``), a zone over ``ZONE_SHARE`` of its band that
    is not estimated to save ``ZONE_SAVING`` against bands, more than the variant's
    ``ZonePolicy.rounds``, a place refining does not change, or
    ``WIDENINGS_IN_A_ROW`` rounds that only widen; whole bands refine instead.

    A mesh that only misses the angle bound somewhere is kept (``best``: the unrefined one to
    start with, whose misses ``failure`` names; the best is the one that misses least,
    ``Misses``): where zones cannot do better, it is the answer, never a refusal. Refining for
    misses goes on until ``STALE_ROUNDS`` rounds in a row leave no fewer of them (a miss that
    halvings do not remove is not the cells' size: two curves meeting at a small angle just
    outside a kept vertex's block, say), or for ``ZonePolicy.miss_rounds`` rounds."""
    policy = ZONE_POLICY[job.settings.quality]
    reasons = policy.reasons
    if not all(c.reason in reasons for c in failure.conflicts):
        return best or _use_bands(f"{failure.reason} (not a place zones refine)")
    misses = misses_of(job, best.mesh, failure) if best is not None else NO_MESH
    zones = Zones()
    cuts = {0: {piece_name(zones, ZoneScope(zones, None), 0): first}}
    levels = [first.value] if first.ok else []
    stale = 0
    widening_run = _Run()
    after_mesh = 0  # rounds since the first mesh: refining for its misses
    for _round in range(policy.rounds):
        after_mesh += best is not None
        if after_mesh > policy.miss_rounds:
            return best
        zones, widening = refined_zones(job, zones, failure)
        if zones is None:
            return best
        if widening_run.then(widening) >= WIDENINGS_IN_A_ROW:
            return best or _use_bands(f"a border at {failure.first_place} only moves along")
        zones = widened_before_cutting(job, zones, levels)
        levels, failure = cut_zone_depths(job, cuts, zones)
        if failure is None:
            result = finish(job, levels, zones)
            if not result.ok:
                failure = result
                continue
            failure = angle_misses(job, result.value)
            left = misses_of(job, result.value, failure)
            if left >= misses:
                stale += 1
                log.info("refining leaves %s quads outside the angle bound, not fewer", left)
                if stale >= STALE_ROUNDS:
                    return best
                continue
            stale = 0
            finest = zones.depths - 1
            best = Refined(
                result.value,
                "zones",
                finest,
                job.base.size / 2.0**finest,
                refined_length(job.base, zones, job.curves),
            )
            misses = left
            if failure.ok:
                return best
    return best or _use_bands(f"not resolved after {policy.rounds} rounds of zones")


class _Run:
    """How many rounds in a row have widened the same ``(depth, reason)``."""

    def __init__(self):
        self.last, self.length = (), 0

    def then(self, widening: tuple) -> int:
        """The run's length after a round that widened ``widening`` (``()``: it did not)."""
        self.length = self.length + 1 if widening and widening == self.last else int(bool(widening))
        self.last = widening
        return self.length


def angle_misses(job: MeshJob, mesh) -> Attempt[None]:
    """The quads outside the variant's bound where refining can bring them in: an
    ``ANGLE_BOUND`` conflict at their centres, so that the cells there refine (zones), as
    they would for a conflict.

    - Paper variant: the cut and transition quads outside its cut-corner bound (docs/design.md
      section 0). Such a quad is resolved by the cut but the curve bends too tightly through
      it for the size, or a crossing falls a sliver from a kept corner (a halving moves it to
      another fraction of the cell): the blocks of cells that kept corners split are looked
      at too, although the paper gives them no bound (docs/angle-bound.md).
    - Tilt variant: every quad not from a template outside [45°, 135°] after smoothing,
      the split blocks included (a kept corner's spokes, placed for their quads' angles, and a
      crossing or another corner a fraction of a cell from it).

    In both, a quad's angle that fills an input corner below the bound on its own (both its
    edges on the curves) is that corner's own angle, which no refinement changes: it is left."""
    centre = _outside(job, mesh, job.settings.quality)
    if len(centre) == 0:
        return Attempt.made(None)
    return Attempt.failed(Conflict(Reason.ANGLE_BOUND, centre))


class Misses(NamedTuple):
    """How far a mesh misses the angle bound, worst first (tuples compare so): its quads
    outside the paper variant's bound, which the tilt variant keeps where it cannot keep its
    own (issue 16 item 6; always 0 with the paper variant, whose misses these are), and its
    places outside the variant's own bound (``angle_misses``)."""

    severe: float
    places: float


#: No mesh yet: any mesh misses less.
NO_MESH = Misses(math.inf, math.inf)


def misses_of(job: MeshJob, mesh, failure: Attempt) -> Misses:
    """``Misses`` of ``mesh``, whose ``angle_misses`` are ``failure``."""
    places = 0 if failure.ok else len(failure.places())
    if places == 0 or job.settings.quality == "paper":
        return Misses(0, places)
    return Misses(len(_outside(job, mesh, "paper")), places)


def strays(job: MeshJob, mesh) -> int:
    """The tilt variant's quads outside the paper variant's bound that are not at a sharp
    vertex of the input (turning by more than ``sharp_angle``): outside the cells of the kept
    corners, whose splits the paper gives no bound, where issue 16 item 6 asks for it."""
    return len(_outside(job, mesh, "paper", off_corners=True))


def _outside(job: MeshJob, mesh, quality: str, off_corners: bool = False) -> np.ndarray:
    """``(k, 2)``: the centres of ``mesh``'s quads that ``angle_misses`` looks at outside the
    cut quads' bound of the variant ``quality``, those filling an input corner below it
    left, and, ``off_corners``, those with a vertex at a sharp vertex of the input (turning by
    more than ``sharp_angle``: a kept corner's, whose split the paper gives no bound)."""
    if mesh.origin is None:
        return np.zeros((0, 2))
    lo, hi = tol.transition_bounds(job.settings.delta, quality)[CUT]
    looked = (mesh.origin == CUT) | (mesh.origin == TRANSITION)
    if job.settings.quality == "tilt":
        looked |= mesh.origin == DEFORMED
    corners = mesh.vertices[mesh.quads[looked]]
    ang = corner_angles(corners)
    out = (ang < lo - 1e-9) | (ang > hi + 1e-9)
    out[out] &= ~_fills_an_input_corner(job, corners, out, ang < lo - 1e-9)
    bad = out.any(axis=1)
    if off_corners and bad.any():
        bad[bad] &= ~_at_sharp_vertices(job, corners[bad])
    return corners[bad].mean(axis=1)


def _at_sharp_vertices(job: MeshJob, corners: np.ndarray) -> np.ndarray:
    """``(k,) bool``: the quads ``corners (k, 4, 2)`` with a vertex at a vertex of the input
    curves that turns by more than ``sharp_angle`` (within ``ON_INPUT_CURVE`` of the
    extent)."""
    curves = job.curves

    def sharp_vertices():
        return shapely.STRtree(shapely.points(curves.xy[curves.turn > job.settings.sharp_angle]))

    tree = job.memo.get("sharp vertices", sharp_vertices)
    reach = tol.ON_INPUT_CURVE * job.dom.extent
    near = tree.query(shapely.points(corners.reshape(-1, 2)), "dwithin", distance=reach)[0]
    hit = np.zeros(len(corners) * 4, bool)
    hit[near] = True
    return hit.reshape(-1, 4).any(axis=1)


def _fills_an_input_corner(job: MeshJob, corners, out, acute) -> np.ndarray:
    """For the quad corners ``out (k, 4) bool`` of ``corners (k, 4, 2)``: which are ``acute``
    and have both of their edges on the input curves (within ``ON_INPUT_CURVE`` of the
    extent), in ``out``'s order."""
    quad, at = np.nonzero(out)
    here = corners[quad, at]
    after = corners[quad, (at + 1) % 4]
    before = corners[quad, (at - 1) % 4]
    mids = np.concatenate([(here + after) / 2, (here + before) / 2])
    reach = tol.ON_INPUT_CURVE * job.dom.extent
    hit = np.zeros(len(mids), bool)
    hit[job.tree.query(shapely.points(mids), predicate="dwithin", distance=reach)[0]] = True
    on_curves = hit[: len(quad)] & hit[len(quad) :]
    return acute[quad, at] & on_curves


def _use_bands(why: str) -> None:
    log.info("refining whole bands: %s", why)
    return None


class Refinement(NamedTuple):
    """What one round refines: the ``zones`` (None: whole bands refine instead) and, where
    every place was at a border (the round only widens), ``widening`` = ``(depth, reason)``,
    else ``()``."""

    zones: Zones | None
    widening: tuple


def refined_zones(job: MeshJob, zones: Zones, failure: Attempt) -> Refinement:
    """``zones`` with the places of ``failure`` refined, at every depth it names
    (``Attempt.by_depth``): the cells around them, and ``ZONE_RING`` more, one halving deeper.

    A conflict within ``ZONE_RING`` cells of a coarser depth is a transition that did not work
    out there: the zone grows outwards instead of going deeper. None (bands instead, which
    report a refusal) where a zone would cover more than ``ZONE_SHARE`` of its band's cells
    without being estimated to save ``ZONE_SAVING`` against bands (``_zones_save``: its
    borders would cost more than it saves), where refining changes nothing, or past
    ``min_size`` or ``max_elements``. With the zones: ``(depth, reason)`` where every place
    was at a border (the round only widens), else ``()``."""
    base, curves = job.base, job.curves
    reason, where = failure.reason, failure.first_place
    deeper, widened = zones, []
    for part in failure.by_depth():
        deeper, fix, at, border = _refined_at(job, zones, deeper, part)
        widened.append(border.all())
        if zone_share(job, deeper, fix, at) > tol.ZONE_SHARE and not _zones_save(job, deeper):
            size = base.halved(fix).size
            return Refinement(
                _use_bands(f"a zone would cover most of its band at size {size:.6g}"), ()
            )
    if deeper.same_as(zones):
        return Refinement(
            _use_bands(f"refining does not change the cells near {where} ({reason})"), ()
        )
    finest = deeper.depths - 1
    finer = _estimate(job, segment_depths(base, deeper, curves))
    settings = job.settings
    if finer > settings.max_elements or base.size / 2.0**finest < settings.min_size * (1.0 - 1e-12):
        return Refinement(_use_bands("past min_size or max_elements"), ())
    log.info(
        "not resolved near %s (%s); %s",
        where,
        reason,
        "widening the finer zone there" if all(widened) else "refining there",
    )
    return Refinement(deeper, (failure.depth, reason) if all(widened) else ())


def _refined_at(job: MeshJob, zones: Zones, deeper: Zones, failure: Attempt):
    """``deeper`` refined at the places of ``failure`` (found at one depth, or after joining:
    then at the deepest depth that meshes one of them), judged on ``zones`` (before this
    round's refinement): ``(zones, the depth fixed, the places, which lie at a border)``."""
    base = job.base
    at, at_depth = failure.places(), failure.depth
    if at_depth is None:
        finest = zones.depths - 1
        depth_of = zones.depth_at(base.halved(finest).cell_of(at), finest)
        at_depth = int(depth_of.max())
        at = at[depth_of == at_depth]
    cells = base.halved(at_depth).cell_of(at)
    border = zones.near_border(at_depth, cells)
    deeper = grown_at(deeper, at_depth, cells, border)
    fix = at_depth - 1 if border.any() else at_depth
    return deeper, fix, at, border


def grown_at(zones: Zones, d: int, cells: np.ndarray, border=None) -> Zones:
    """``zones`` refined at the depth-``d`` ``cells``: one halving deeper there, or, within
    ``ZONE_RING`` of a coarser depth (a border that does not work out; ``border (k,) bool``
    where that was judged on other zones), ``WIDEN_RING`` coarse cells outwards."""
    border = zones.near_border(d, cells) if border is None else border
    grown = zones.refine(d, cells[~border]) if (~border).any() else zones
    if border.any():
        grown = grown.refine(d - 1, cells[border] >> 1, WIDEN_RING)
    return grown


def widened_before_cutting(job: MeshJob, zones: Zones, levels, rounds: int = 16) -> Zones:
    """``zones`` grown where the next cut would fail at a border for reasons known before
    cutting; each such place would otherwise cost a round that recuts every depth.

    - A border corner stays where the coarser cut put it (rule 1), so a border that a curve
      crosses near a coarse side's middle cannot be cut (``BORDER_CORNER``): predicted from
      the coarser depths' corners as this round cut them.
    - A sharp corner or point splits the block of cells around it (Fig. 6), which must lie at
      one depth (``CORNER_AT_BORDER``): a neck whose ends are sharp corners would otherwise
      take one round per halving. The kept vertices the variant demotes at borders
      (``ZonePolicy.demote_below``: all but junctions and points on a curve with the paper
      variant, kinks with tilt) count only where a probe finds their chords cannot carry the
      curve (``probe.undemotable``); elsewhere they are demoted (``demoted_at_borders``)."""
    base, tree = job.base, job.tree
    points = np.reshape(job.dom.points, (-1, 2))
    policy = ZONE_POLICY[job.settings.quality]
    for _ in range(rounds):
        grown = zones
        for e in range(1, min(zones.depths, len(levels) + 1)):
            _, xy = ZoneScope(grown, levels[e - 1]).border_pins(e)
            if len(xy) == 0:
                continue
            fine = base.halved(e)
            crowded = curve_clearance(tree, xy) < tol.MIN_CORNER_CLEARANCE * fine.size
            if crowded.any():
                grown = grown.refine(e - 1, fine.cell_of(xy[crowded]) >> 1)
        for e in range(grown.depths):
            grid = base.halved(e)
            kept = job.kept(grid.size)
            demotes = policy.demote_below > 0
            if demotes:
                kept = kept & ~job.demotable(grid.size, policy.demote_below)
            at = [job.curves.xy[kept], points]
            if demotes:
                at.append(job.curves.xy[undemotable(job, e, demoted_at_borders(job, grown, e))])
            block = grid.cell_of(np.concatenate(at))
            block = block[grown.active(e, block)]
            split = straddles_border(partial(grown.active, e), block, policy.block_reach)
            if split.any():
                grown = grown_at(grown, e, block[split])
        if grown.same_as(zones):
            break
        zones = grown
    return zones


def zone_share(job: MeshJob, zones: Zones, d: int, at: np.ndarray) -> float:
    """The share of the curve length of the bands (items closer than ``BAND_GAP`` cells at
    depth ``d``) that hold the points ``at`` that ``zones`` mesh deeper than ``d``."""
    bands = bands_of(job)
    gap = tol.BAND_GAP * job.base.halved(d).size
    items = job.memo.get(
        ("band", gap, at.tobytes()), lambda: bands.band_of(np.ones(bands.n, bool), at, gap)
    )
    curves = job.curves
    depth = segment_depths(job.base, zones, curves)
    here = items[: bands.n_chains][curves.chain]
    length = np.linalg.norm(curves.ends - curves.starts, axis=1)
    total = float(length[here].sum())
    return float(length[here & (depth > d)].sum()) / total if total > 0 else 0.0


def _zones_save(job: MeshJob, zones: Zones) -> bool:
    """Whether ``zones`` are estimated (``estimated_quads``) to make fewer than ``1 /
    ZONE_SAVING`` of the quads whole bands would, which refine every curve (chain) at least as
    deep as the deepest of its segments the zones refine: a zone over most of its band still
    pays off where it refines deeper in a few places of long curves."""
    curves = job.curves
    depth = segment_depths(job.base, zones, curves)
    chain_depth = np.zeros(int(curves.chain.max()) + 1, int)
    np.maximum.at(chain_depth, curves.chain, depth)
    in_zones, by_bands = _estimate(job, depth), _estimate(job, chain_depth[curves.chain])
    log.info("zones estimate %.0f quads, bands %.0f", in_zones, by_bands)
    return in_zones * tol.ZONE_SAVING < by_bands


def _estimate(job: MeshJob, depth: np.ndarray) -> float:
    """``estimated_quads`` with each curve segment meshed ``depth (m,)`` halvings finer."""
    curves = job.curves
    length = np.linalg.norm(curves.ends - curves.starts, axis=1)
    return estimated_quads(job.dom, job.base.size, float((length * 2.0**depth).sum()))


def segment_depths(base: Grid, zones: Zones, curves: Curves) -> np.ndarray:
    """``(m,)``: the depth that meshes the middle of each curve segment."""
    finest = zones.depths - 1
    mid = (curves.starts + curves.ends) / 2
    return zones.depth_at(base.halved(finest).cell_of(mid), finest)


def refined_length(base: Grid, zones: Zones, curves: Curves) -> float:
    """Length of the curves meshed finer than the requested size."""
    if zones.depths == 1:
        return 0.0
    length = np.linalg.norm(curves.ends - curves.starts, axis=1)
    return float(length[segment_depths(base, zones, curves) > 0].sum())
