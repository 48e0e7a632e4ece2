"""A depth's zones in pieces: each connected part cut on its own, the cuts joined (paper 2.3
per cell; docs/design.md section 6a, issue 16 item 1).

A finer depth of a map's zones is a handful of separate parts — a channel here, a tight bend
there — and a zone round changes one or two of them. A cell's polygons depend only on its own
corners, the curves in it and the blocks of kept vertices near it, and a part's corners only
on its cells and the pins on its border with the coarser depth (rule 1 of the zones). So each
part of depth d ≥ 1 (its cells of ``refined_at(d − 1)`` within ``PIECE_GAP`` of each other) is
cut as a depth of its own, named by what it depends on (its cells, its finer cells, its border
pins), and a round cuts again only the parts whose name changed; the others keep their cut.
The parts' cuts are joined into the depth's cut (``joined_cuts``): their polygons are disjoint,
so joining renumbers only the half-edges, faces and the per-cut node keys. Depth 0 is one
piece (the whole shoreline).

A depth with failing parts reports every failing part's conflicts in one round, so the next
round refines at all of them.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .conflicts import Attempt
from .cut import Polygons
from .geometry import components
from .keys import NONGRID, cell_keys, cells_around, key_cells
from .level import DepthCuts, LevelCut, cut_level
from .repel import Repelled
from .subdivide import polygon_centres
from .transitions import key_scaler
from .zonemap import Zones, ZoneScope

if TYPE_CHECKING:
    from .level import MeshJob

#: Parts of a depth's region closer than this many coarser cells (Chebyshev) are one piece: two
#: pieces' cells are then at least four of their own cells apart, past a kept vertex's block
#: (two cells around it), so no corner, block or cell is shared.
PIECE_GAP = 2


def cut_zone_depths(job: MeshJob, cuts: dict, zones: Zones) -> DepthCuts:
    """Cut every depth of ``zones``, coarsest first, each depth ≥ 1 in pieces
    (``zone_pieces``), reusing the pieces ``cuts[d]`` holds (``{name: attempt}``) whose name
    is unchanged; ``cuts`` is updated to this round's pieces. Stops at the first depth with a
    failing piece, with every failing piece's conflicts."""
    levels: list[LevelCut] = []
    for d in range(zones.depths):
        coarser = levels[-1] if levels else None
        pieces = zone_pieces(zones, d) if d else [zones]
        held = cuts.get(d, {})
        now = {}
        for piece in pieces:
            scope = ZoneScope(piece, coarser)
            name = piece_name(piece, scope, d)
            now[name] = held[name] if name in held else cut_level(job, d, scope)
        got = _joined_attempt(now, held, zones, d)
        now["joined"] = got
        cuts[d] = now
        if not got.ok:
            return DepthCuts(levels, got)
        levels.append(got.value)
    return DepthCuts(levels, None)


def piece_name(piece: Zones, scope: ZoneScope, d: int) -> tuple:
    """What a piece's cut at depth ``d`` depends on besides the curves and the options: its
    cells and finer cells (``Zones.signature``) and, below depth 0, its border pins."""
    if d == 0:
        return piece.signature(0)
    keys, xy = scope.border_pins(d)
    return (*piece.signature(d), keys.tobytes(), xy.tobytes())


def _joined_attempt(now: dict, held: dict, zones: Zones, d: int) -> Attempt[LevelCut]:
    """The depth's cut from its pieces' attempts ``now`` (``held``: the last round's, whose
    joined cut is reused when no piece changed), or every failing piece's conflicts."""
    attempts = [a for name, a in now.items() if name != "joined"]
    failed = [c for a in attempts if not a.ok for c in a.conflicts]
    if failed:
        return Attempt.failed(*failed, depth=d)
    if len(attempts) == 1:
        return attempts[0]
    last = held.get("joined")
    same = len(held) == len(now) + 1 and all(held.get(n) is a for n, a in now.items())
    if last is not None and last.ok and same:
        return last
    return Attempt.made(joined_cuts([a.value for a in attempts], zones, d))


def zone_pieces(zones: Zones, d: int) -> list[Zones]:
    """``zones`` as one ``Zones`` per piece of depth ``d ≥ 1`` (module docstring): each holds
    the piece's depth-(d − 1) cells of ``refined_at(d − 1)`` and the depth-d cells of
    ``refined_at(d)`` inside them, and nothing coarser (a depth-d cut reads no more)."""
    region = zones.refined_at(d - 1)
    label = _connected(region, PIECE_GAP)
    finer = zones.refined_at(d)
    finer_parent = cell_keys(key_cells(finer) >> 1)
    finer_label = label[np.searchsorted(region, finer_parent)] if len(finer) else finer
    empty = (np.zeros(0, np.int64),) * (d - 1)
    pieces = []
    for lab in np.unique(label):
        mine = finer[finer_label == lab]
        refined = (*empty, region[label == lab]) + ((mine,) if len(mine) else ())
        pieces.append(Zones(refined))
    return pieces


def _connected(keys: np.ndarray, reach: int) -> np.ndarray:
    """``(k,)`` a label per cell of the sorted cell ``keys``: cells within ``reach`` (Chebyshev)
    of each other, directly or through others, share one (the smallest index among them)."""
    n = len(keys)
    cells = key_cells(keys)
    around = cell_keys(cells_around(cells, reach))
    j = np.clip(np.searchsorted(keys, around), 0, max(n - 1, 0))
    hit = keys[j] == around if n else np.zeros(0, bool)
    i = np.repeat(np.arange(n), (2 * reach + 1) ** 2)[hit]
    return components(i, j[hit], n)


def joined_cuts(cuts: list[LevelCut], zones: Zones, d: int) -> LevelCut:
    """The pieces' cuts of depth ``d`` as one (module docstring): the depth's zone is the whole
    ``zones``' (its transition sides, for the borders' templates)."""
    first = cuts[0]
    moved = Repelled(
        keys=np.concatenate([c.moved.keys for c in cuts]),
        xy=np.concatenate([c.moved.xy for c in cuts]),
        conflicts=np.concatenate([c.moved.conflicts for c in cuts]),
    )
    centres = None
    if any(c.centres is not None for c in cuts):  # the tilt's searched centres
        centres = np.concatenate(
            [c.centres if c.centres is not None else polygon_centres(c.polys, True) for c in cuts]
        )
    polys = _joined_polygons([c.polys for c in cuts])
    return LevelCut(d, first.grid, polys, moved, centres, zones.cut_zone(d))


def _joined_polygons(parts: list[Polygons]) -> Polygons:
    """Disjoint pieces' polygons as one ``Polygons``: half-edge and face indices shifted past
    the pieces before, and each piece's per-cut node keys (``NONGRID`` and above) past theirs;
    lattice keys are the depth's own and no two pieces share one."""
    shifted = []
    half_edges = faces = extra = 0
    for p in parts:
        key = key_scaler(0, np.int64(extra))  # lattice keys as they are, the others shifted
        shifted.append(
            {
                "tail": key(p.tail),
                "head": key(p.head),
                "mid": key(p.mid),
                "nxt": p.nxt + half_edges,
                "face": p.face + faces,
                "node_keys": key(p.node_keys),
                "chord_mid_keys": key(p.chord_mid_keys),
            }
        )
        half_edges += len(p.tail)
        faces += p.n_faces
        own = np.concatenate([p.node_keys, p.mid, p.chord_mid_keys])
        own = own[own >= NONGRID]
        extra += int(own.max() - NONGRID) + 1 if len(own) else 0

    def joined(name):
        return np.concatenate([s[name] for s in shifted])

    def stacked(name):
        return np.concatenate([getattr(p, name) for p in parts])

    return Polygons(
        tail=joined("tail"),
        head=joined("head"),
        nxt=joined("nxt"),
        face=joined("face"),
        mid=joined("mid"),
        n_faces=faces,
        face_cut=stacked("face_cut"),
        face_region=stacked("face_region"),
        node_keys=joined("node_keys"),
        node_xy=stacked("node_xy"),
        chord_mid_keys=joined("chord_mid_keys"),
        face_bent=stacked("face_bent"),
        d_cells=stacked("d_cells"),
        conflicts=[],
        retry_segments=stacked("retry_segments"),
    )
