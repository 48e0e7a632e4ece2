"""Angle smoothing: the vertices of quads outside the variant's angle bound move to where
their quads' worst angles are best (not in the paper; docs/design.md section 5d).

The paper bounds the angles of its quads on smooth curves; next to sharp and reflex corners,
where the Fig. 6 split and the cut leave polygons far from square, it gives no bound, and the
quads there reached 8°–170° on text and icons. Their topology is usually fine — what is wrong
is where the centres, spoke ends and interior corners sit. So after assembly every quad outside
the bound has its vertices moved, a few at a time, each to the best of a set of candidate
positions around it. A vertex at a curve's vertex (a kept corner, a junction, a polyline vertex)
or at an isolated point is pinned; one inside a straight piece of a curve slides along that
piece (so it stays on its curve); the others move freely (``Freedom``):

* a move must lower the vertex's quads' total excess (the squared degrees by which their angles
  leave the bound), and may not make their worst angle worse than it was (no quad is traded
  beyond the worst one it helps), nor make a quad's edge ratio fall below
  ``tolerances.CENTRE_MIN_RATIO`` where it was above it, nor take a template leaf out of the
  bound (its 45° corner is the tilt variant's bound itself: trading it for the quad beside it
  left a star's leaf at 44.91°);
* every quad stays strictly convex and counter-clockwise, so the mesh stays a conforming tiling
  of the same domain, with every curve on its edges;
* vertices that share a quad never move in the same step (a Luby-style independent set), so
  every accepted move is measured against its neighbours' positions.

On smooth domains where the variant's bound holds, no quad is outside it and nothing moves.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from . import tolerances as tol

#: Candidate moves per step: this many directions...
DIRECTIONS = 16
#: ...at these fractions of the vertex's shortest incident edge.
STEP_FRACTIONS = (0.4, 0.2, 0.1, 0.05, 0.025)


class Freedom(NamedTuple):
    """How vertices may move: ``pinned (k,) bool`` (on a curve's vertex, a junction, an
    isolated point); the others move freely, unless they lie inside one straight piece of a
    curve, from ``rail_start (k, 2)`` to ``rail_end (k, 2)`` (NaN where free), along which they
    slide."""

    pinned: np.ndarray
    rail_start: np.ndarray
    rail_end: np.ndarray


class Smoothed(NamedTuple):
    """The moved ``vertices (V, 2)`` and how many moves were made."""

    vertices: np.ndarray
    moves: int


def corner_deviation(corners: np.ndarray) -> np.ndarray:
    """``(..., 4)`` degrees by which each corner of quads ``(..., 4, 2)`` departs from 90°;
    ``inf`` at a corner that is not strictly convex and counter-clockwise."""
    return _deviations_and_ratios(corners)[0]


def _deviations_and_ratios(corners: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``corner_deviation(corners)`` and the quads' shortest / longest edge
    (``geometry.edge_ratios``), from one set of edges."""
    e = np.roll(corners, -1, axis=-2) - corners
    length = np.sqrt(e[..., 0] * e[..., 0] + e[..., 1] * e[..., 1])
    back = -np.roll(e, 1, axis=-2)
    cross = e[..., 0] * back[..., 1] - e[..., 1] * back[..., 0]
    dot = e[..., 0] * back[..., 0] + e[..., 1] * back[..., 1]
    scale = length * np.roll(length, 1, axis=-1)  # |e| |back|: back is the edge before
    dev = np.abs(np.degrees(np.arctan2(cross, dot)) - 90.0)
    deviation = np.where(cross > tol.MIN_SIN_ANGLE * scale, dev, np.inf)
    return deviation, length.min(axis=-1) / length.max(axis=-1)


def out_of_bound(vertices: np.ndarray, quads: np.ndarray, bound: float) -> np.ndarray:
    """``(F,) bool``: the convex quads with an angle outside [bound, 180° − bound] (degrees,
    1e-7° of slack), without an arctangent: |cos θ| against cos(bound) on per-coordinate
    arrays (0.1 s for a million quads)."""
    x, y = vertices[:, 0][quads], vertices[:, 1][quads]
    ex, ey = np.roll(x, -1, axis=1) - x, np.roll(y, -1, axis=1) - y
    length2 = ex * ex + ey * ey
    dot = ex * np.roll(ex, 1, axis=1) + ey * np.roll(ey, 1, axis=1)  # −cos θ · |e| |e'|
    c = np.cos(np.radians(bound - 1e-7))
    return (dot * dot > c * c * length2 * np.roll(length2, 1, axis=1)).any(axis=1)


class _Incidence(NamedTuple):
    """The quads at each vertex, as pairs sorted by vertex: ``vertex[i]`` is corner ``slot[i]``
    of quad ``quad[i]``; ``start[v]:start[v + 1]`` are vertex v's pairs."""

    vertex: np.ndarray
    quad: np.ndarray
    slot: np.ndarray
    start: np.ndarray

    @classmethod
    def of(cls, quads: np.ndarray, n_vertices: int) -> _Incidence:
        flat = quads.ravel()
        order = np.argsort(flat, kind="stable")
        start = np.searchsorted(flat[order], np.arange(n_vertices + 1))
        return cls(flat[order], order // 4, order % 4, start)

    def pairs_of(self, vertices: np.ndarray) -> np.ndarray:
        """Indices of the pairs of ``vertices`` (each vertex's pairs together)."""
        lo, hi = self.start[vertices], self.start[vertices + 1]
        count = hi - lo
        first = np.repeat(lo - np.concatenate([[0], np.cumsum(count)[:-1]]), count)
        return first + np.arange(count.sum())


def _independent(candidates: np.ndarray, quads: np.ndarray, inc: _Incidence, rng) -> np.ndarray:
    """A subset of the sorted ``candidates`` no two of which share a quad: those whose random
    priority is the highest of every quad they are on (Luby's rule), looked at on their quads
    alone."""
    local = quads[np.unique(inc.quad[inc.pairs_of(candidates)])]
    at = np.minimum(np.searchsorted(candidates, local), len(candidates) - 1)
    is_candidate = candidates[at] == local
    priority = np.where(is_candidate, rng.random(len(candidates))[at], -1.0)
    loses = is_candidate & (priority < priority.max(axis=1)[:, None])
    return candidates[~np.isin(candidates, local[loses])]


def smoothed(
    vertices: np.ndarray,
    quads: np.ndarray,
    freedom: Callable[[np.ndarray], Freedom],
    bound: float,
    suspects: np.ndarray | None = None,
    max_steps: int = 60,
) -> Smoothed:
    """``vertices`` with the free vertices of quads outside [bound, 180° − bound] moved (module
    docstring); ``freedom(indices (k,))`` says how vertices may move (asked only about the
    vertices of quads out of bound). ``suspects (F,) bool``: the quads that may be out of
    bound to begin with (default all; the template leaves' 45°, 90° and 135° never are); the
    others stay within it."""
    xy = np.array(vertices, dtype=float)
    if len(quads) == 0:
        return Smoothed(xy, 0)
    allowed = 90.0 - bound
    looked = np.arange(len(quads)) if suspects is None else np.flatnonzero(suspects)
    guarded = None if suspects is None else ~np.asarray(suspects, bool)
    outside = looked[out_of_bound(xy, quads[looked], bound)]
    if len(outside) == 0:
        return Smoothed(xy, 0)
    dev = np.zeros(len(quads))  # only its values above ``allowed`` matter
    dev[outside] = corner_deviation(xy[quads[outside]]).max(axis=1)
    inc = _Incidence.of(quads, len(xy))
    angles = 2 * np.pi * np.arange(DIRECTIONS) / DIRECTIONS
    unit = np.column_stack([np.cos(angles), np.sin(angles)])
    offsets = np.concatenate([f * unit for f in STEP_FRACTIONS])  # (K, 2) × shortest edge
    rng = np.random.default_rng(0)
    moves = 0
    stuck = np.zeros(len(xy), bool)
    fixed = np.zeros(len(xy), bool)
    asked = np.zeros(len(xy), bool)
    rails = np.full((len(xy), 2, 2), np.nan)
    for _ in range(max_steps):
        bad = dev > allowed + 1e-9
        candidates = np.unique(quads[bad])
        new = candidates[~asked[candidates]]
        free = freedom(new)
        fixed[new], asked[new] = free.pinned, True
        rails[new, 0], rails[new, 1] = free.rail_start, free.rail_end
        candidates = candidates[~fixed[candidates] & ~stuck[candidates]]
        if len(candidates) == 0:
            break
        chosen = _independent(candidates, quads, inc, rng)
        moved = _step(xy, quads, inc, chosen, offsets, allowed, rails[chosen], guarded)
        stuck[chosen[~moved]] = True
        if moved.any():
            touched = inc.quad[inc.pairs_of(chosen[moved])]
            dev[touched] = corner_deviation(xy[quads[touched]]).max(axis=1)
            stuck[quads[touched].ravel()] = False  # their neighbourhood changed
            moves += int(moved.sum())
    return Smoothed(xy, moves)


def _on_rails(trial: np.ndarray, rails: np.ndarray) -> np.ndarray:
    """``trial (c, K, 2)`` with the positions of vertices on a rail (``rails (c, 2, 2)``, NaN
    where free) projected onto it, kept ``tolerances.RAIL_MARGIN`` from its ends."""
    on = np.isfinite(rails[:, 0, 0])
    if not on.any():
        return trial
    a, b = rails[on, 0][:, None, :], rails[on, 1][:, None, :]
    d = b - a
    t = ((trial[on] - a) * d).sum(axis=2) / (d * d).sum(axis=2)
    t = np.clip(t, tol.RAIL_MARGIN, 1.0 - tol.RAIL_MARGIN)
    out = trial.copy()
    out[on] = a + t[..., None] * d
    return out


def _step(xy, quads, inc: _Incidence, chosen, offsets, allowed, rails, guarded) -> np.ndarray:
    """Move each of ``chosen`` (no two on one quad) to its best candidate, in place; ``(c,)
    bool``: which moved."""
    pairs = inc.pairs_of(chosen)
    count = inc.start[chosen + 1] - inc.start[chosen]  # every vertex is on a quad
    owner = np.repeat(np.arange(len(chosen)), count)
    first = np.concatenate([[0], np.cumsum(count)[:-1]])  # each vertex's first pair
    corners = xy[quads[inc.quad[pairs]]]  # (P, 4, 2)
    edge = np.linalg.norm(np.roll(corners, -1, axis=1) - corners, axis=2)
    at = inc.slot[pairs]
    # the two edges at the vertex: slot -> slot + 1 and slot - 1 -> slot
    shortest = np.minimum(edge[np.arange(len(pairs)), at], edge[np.arange(len(pairs)), at - 1])
    h = np.minimum.reduceat(shortest, first)
    here = xy[chosen]
    trial = _on_rails(here[:, None, :] + h[:, None, None] * offsets[None], rails)  # (c, K, 2)
    trial = np.concatenate([here[:, None, :], trial], axis=1)  # candidate 0: stay
    k = trial.shape[1]
    tried = np.repeat(corners[:, None], k, axis=1)  # (P, K, 4, 2)
    tried[np.arange(len(pairs)), :, at] = trial[owner]
    dev, ratio = _deviations_and_ratios(tried)  # (P, K, 4), (P, K)
    excess = (np.maximum(dev - allowed, 0.0) ** 2).sum(axis=2)
    worst = dev.max(axis=2)
    floor = np.minimum(ratio[:, :1], tol.CENTRE_MIN_RATIO)
    # Per vertex, over its quads (its pairs are consecutive, in order):
    total = np.add.reduceat(excess, first, axis=0)
    top = np.maximum.reduceat(np.maximum(worst, allowed), first, axis=0)
    refused = ratio < floor - 1e-12
    if guarded is not None:  # a quad not suspected (a template leaf) stays in the bound
        g = guarded[inc.quad[pairs]][:, None]
        refused |= g & (worst[:, :1] <= allowed + 1e-9) & (worst > allowed + 1e-9)
    refused = np.logical_or.reduceat(refused, first, axis=0)
    ok = np.isfinite(top) & (top <= top[:, :1] + 1e-9) & ~refused
    ok &= total < total[:, :1] * (1.0 - 1e-9) - 1e-12
    score = np.where(ok, total, np.inf)
    pick = score.argmin(axis=1)
    moved = np.isfinite(score[np.arange(len(chosen)), pick])
    xy[chosen[moved]] = trial[np.arange(len(chosen)), pick][moved]
    return moved
