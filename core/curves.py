"""The domain's curves as the stages see them: the arrangement's chains as flat arrays.

Built once per ``quad_mesh`` call from the validated domain (``domain.py``, its arrangement of
noded chains). Every stage reads segments (repelling, cutting), vertices with their turning
angles (which vertices are *kept* exactly as mesh vertices, paper 2.3.1), and the *guides*
through kept vertices and isolated points that keep cell sides clear of them (paper 2.2).

A chain is a piece of curve between junctions, or a whole loop; closed chains wrap.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from . import tolerances as tol
from .domain import ValidDomain
from .geometry import cross2


class Guides(NamedTuple):
    """Axis-aligned segments ``starts → ends`` ``(g, 2)`` that lattice corners keep ``reach
    (g,)`` from (``repel.repel``); a corner exactly on one moves to its right."""

    starts: np.ndarray
    ends: np.ndarray
    reach: np.ndarray

    def plus(self, other: Guides) -> Guides:
        return Guides(*(np.concatenate([a, b]) for a, b in zip(self, other)))


@dataclass(frozen=True)
class Curves:
    """The chains of the arrangement as flat arrays, built once per domain.

    Segments: ``starts``, ``ends (m, 2)``, ``chain (m,)`` in curve order. Vertices: ``xy (V, 2)``,
    ``vchain (V,)``, ``param (V,)`` (segment index of the vertex: chain's first segment + local
    index), ``turn (V,)`` turning angle in degrees (``inf`` at the ends of open chains, which
    are junctions), ``junction (V,)`` an id shared by coincident chain ends (else −1), ``tip
    (V,)`` the chain ends no other chain end meets (the free ends of hanging curves), ``on_point
    (V,)`` the input points that lie on the curve (kept exactly), ``prev``/``next (V, 2)`` the
    neighbouring vertices (an open end uses its only neighbour). Per chain ``(n_chains,)``:
    ``first_segment``, ``segment_count``, ``first_vertex``.
    """

    starts: np.ndarray
    ends: np.ndarray
    chain: np.ndarray
    closed: np.ndarray
    left: np.ndarray
    right: np.ndarray
    xy: np.ndarray
    vchain: np.ndarray
    param: np.ndarray
    turn: np.ndarray
    junction: np.ndarray
    tip: np.ndarray
    on_point: np.ndarray
    prev: np.ndarray
    next: np.ndarray
    first_segment: np.ndarray
    segment_count: np.ndarray
    first_vertex: np.ndarray

    @property
    def length(self) -> float:
        """The total length of the curves."""
        return float(np.linalg.norm(self.ends - self.starts, axis=1).sum())

    @classmethod
    def of(cls, dom: ValidDomain) -> Curves:
        arr = dom.arrangement
        starts, ends, chain = dom.segments()
        first_seg = np.searchsorted(chain, np.arange(len(arr.chains)))
        xy, vchain, param, turn, prev, nxt, is_end = [], [], [], [], [], [], []
        for i, (c, closed) in enumerate(zip(arr.chains, arr.closed)):
            n = len(c)
            p_prev = np.roll(c, 1, axis=0)
            p_next = np.roll(c, -1, axis=0)
            ends_ = np.zeros(n, bool)
            if not closed:
                p_prev[0], p_next[-1] = c[1], c[-2]
                ends_[[0, -1]] = True
            din, dout = c - p_prev, p_next - c
            if not closed:
                din[0], dout[-1] = dout[0], din[-1]
            t = np.degrees(np.abs(np.arctan2(cross2(din, dout), np.einsum("ij,ij->i", din, dout))))
            t[ends_] = np.inf
            xy.append(c)
            vchain.append(np.full(n, i))
            param.append(first_seg[i] + np.arange(n, dtype=np.float64))
            turn.append(t)
            prev.append(p_prev)
            nxt.append(p_next)
            is_end.append(ends_)
        xy = np.concatenate(xy)
        is_end = np.concatenate(is_end)
        junction = np.full(len(xy), -1, np.int64)
        tip = np.zeros(len(xy), bool)
        if is_end.any():
            _, jid, degree = np.unique(xy[is_end], axis=0, return_inverse=True, return_counts=True)
            junction[is_end] = jid.ravel()
            tip[is_end] = degree[jid.ravel()] == 1
        on_point = np.zeros(len(xy), bool)
        if len(dom.kept):
            on_point = np.isin(xy[:, 0] + 1j * xy[:, 1], dom.kept[:, 0] + 1j * dom.kept[:, 1])
        vertex_chain = np.concatenate(vchain)
        return cls(
            starts,
            ends,
            chain,
            arr.closed,
            arr.left,
            arr.right,
            xy,
            vertex_chain,
            np.concatenate(param),
            np.concatenate(turn),
            junction,
            tip,
            on_point,
            np.concatenate(prev),
            np.concatenate(nxt),
            first_seg,
            np.bincount(chain, minlength=len(arr.chains)),
            np.searchsorted(vertex_chain, np.arange(len(arr.chains))),
        )

    def sharp(self, sharp_angle: float) -> np.ndarray:
        """``(V,) bool``: the vertices turning by more than ``sharp_angle`` (chain ends turn by
        infinity: junctions and free ends are among them) and the vertices at input points —
        the candidates ``kept`` thins at a cell size."""
        return (self.turn > sharp_angle) | self.on_point

    @property
    def fixed(self) -> np.ndarray:
        """``(V,) bool``: the vertices kept at every size and never demoted: junctions and
        input points on a curve."""
        return (self.junction >= 0) | self.on_point

    def kept(self, sharp_angle: float, s: float) -> np.ndarray:
        """``(V,) bool``: the vertices kept as mesh vertices at cell size ``s``: the corners of
        the curves at that scale (docs/design.md section 5c).

        Junctions and input points always. Another vertex is a corner at cell size s when it
        turns by more than ``sharp_angle`` both between its own segments and between the
        chords to the curve's points ``KEPT_SCALE`` × s before and after it: a zigzag much
        smaller than a cell (a scanned or hand-digitised shoreline) turns at every vertex but
        not at the cell's scale, and is carried by chords. Of corners closer than
        ``KEPT_MERGE`` × s along their chain only the one turning most at that scale is kept
        (junctions and input points first), so kept vertices are at least that far apart and
        the chords pass the dropped ones within a fraction of the cell.
        """
        fixed = self.fixed
        arc, total = self._arc()
        scale_turn = self._scale_turn(arc, total, tol.KEPT_SCALE * s)
        corner = ((self.turn > sharp_angle) & (scale_turn > sharp_angle)) | fixed
        idx = np.flatnonzero(corner)  # sorted by chain, then along it
        loop = np.where(self.closed, total, np.inf)[self.vchain[idx]]
        picked = _spread_maxima(
            self.vchain[idx], arc[idx], loop, scale_turn[idx], fixed[idx], tol.KEPT_MERGE * s
        )
        keep = np.zeros(len(self.xy), bool)
        keep[idx[picked]] = True
        return keep

    def scale_turns(self, s: float) -> np.ndarray:
        """``(V,)`` degrees: each vertex's turn at cell size ``s`` (between the chords to the
        curve's points ``KEPT_SCALE`` × s before and after it; ``kept``)."""
        arc, total = self._arc()
        return self._scale_turn(arc, total, tol.KEPT_SCALE * s)

    def _arc(self) -> tuple[np.ndarray, np.ndarray]:
        """``(V,)`` each vertex's arc length along its chain, and ``(n_chains,)`` each chain's
        length (closed chains with their closing segment)."""
        step = np.zeros(len(self.xy))
        same = self.vchain[1:] == self.vchain[:-1]
        step[1:] = np.where(same, np.linalg.norm(np.diff(self.xy, axis=0), axis=1), 0.0)
        arc = np.cumsum(step)
        arc -= arc[self.first_vertex[self.vchain]]
        last = np.r_[self.first_vertex[1:], len(self.xy)] - 1
        closing = np.linalg.norm(self.xy[last] - self.xy[self.first_vertex], axis=1)
        return arc, arc[last] + np.where(self.closed, closing, 0.0)

    def _scale_turn(self, arc: np.ndarray, total: np.ndarray, h: float) -> np.ndarray:
        """``(V,)`` degrees: the turn at each vertex between the chords from the curve's point
        ``h`` before it and to the point ``h`` after it (an open chain's points stop at its
        ends)."""
        before = self._at_arc(arc - h, arc, total)
        after = self._at_arc(arc + h, arc, total)
        din, dout = self.xy - before, after - self.xy
        turn = np.arctan2(cross2(din, dout), np.einsum("ij,ij->i", din, dout))
        return np.degrees(np.abs(turn))

    def _at_arc(self, t: np.ndarray, arc: np.ndarray, total: np.ndarray) -> np.ndarray:
        """``(V, 2)``: the point at arc length ``t (V,)`` along each vertex's own chain
        (wrapping on closed chains, clamped to the ends of open ones)."""
        ch = self.vchain
        length = total[ch]
        t = np.where(self.closed[ch], np.mod(t, np.where(length > 0, length, 1.0)), t)
        t = np.clip(t, 0.0, length)
        # One increasing arc over all chains (chain i shifted by i × span), with each closed
        # chain's first vertex repeated at its end.
        span = 2.0 * float(total.max(initial=0.0)) + 1.0
        loops = np.flatnonzero(self.closed)
        key = np.concatenate([arc + ch * span, loops * span + total[loops]])
        xy = np.concatenate([self.xy, self.xy[self.first_vertex[loops]]])
        order = np.argsort(key, kind="stable")
        key, xy = key[order], xy[order]
        q = t + ch * span
        j = np.clip(np.searchsorted(key, q, side="right") - 1, 0, len(key) - 2)
        step = key[j + 1] - key[j]
        w = np.clip((q - key[j]) / np.where(step > 0, step, 1.0), 0.0, 1.0)
        return xy[j] + w[:, None] * (xy[j + 1] - xy[j])

    def guides(self, kept: np.ndarray, s: float, delta: float) -> Guides:
        """Horizontal and vertical segments of half-length s through every kept vertex, and the
        distance corners keep from them: δ, or ``STAR_CLEARANCE`` × s at a free end (``repel``).

        Each is oriented so that its right side points away from the bisector of the vertex's
        left wedge: the side a corner exactly on the guide moves to.
        """
        idx = np.flatnonzero(kept)
        if len(idx) == 0:
            z = np.zeros((0, 2))
            return Guides(z, z, np.zeros(0))
        v = self.xy[idx]
        din = v - self.prev[idx]
        dout = self.next[idx] - v
        din /= np.linalg.norm(din, axis=1, keepdims=True)
        dout /= np.linalg.norm(dout, axis=1, keepdims=True)
        bis = dout - din
        left_turn = cross2(din, dout) > 0
        bis = np.where(left_turn[:, None], bis, -bis)
        # At a hanging curve's free end (prev = next, its only neighbour) the corners on a guide
        # move to the side away from the curve, as the curve's own repelling moves those it
        # spans: the two never push one side's corners apart.
        tip = self.tip[idx]
        bis[tip] = dout[tip]
        ex, ey = np.array([s, 0.0]), np.array([0.0, s])
        # Horizontal guide: going +x its right is -y; vertical: going +y its right is +x.
        hx = np.where((bis[:, 1] >= 0)[:, None], 1.0, -1.0)
        vy = np.where((bis[:, 0] >= 0)[:, None], -1.0, 1.0)
        reach = np.where(tip, tol.STAR_CLEARANCE * s, delta * s)
        return Guides(
            np.concatenate([v - hx * ex, v - vy * ey]),
            np.concatenate([v + hx * ex, v + vy * ey]),
            np.concatenate([reach, reach]),
        )


def point_guides(points: np.ndarray, s: float) -> Guides:
    """Horizontal and vertical guides of half-length s through isolated points, kept at
    ``STAR_CLEARANCE`` × s (see ``Curves.guides``; a point has no wedge, so which side a
    corner on a guide takes is arbitrary)."""
    ex, ey = np.array([s, 0.0]), np.array([0.0, s])
    return Guides(
        np.concatenate([points - ex, points - ey]),
        np.concatenate([points + ex, points + ey]),
        np.full(2 * len(points), tol.STAR_CLEARANCE * s),
    )


def _spread_maxima(
    chain: np.ndarray,
    arc: np.ndarray,
    length: np.ndarray,
    score: np.ndarray,
    always: np.ndarray,
    gap: float,
) -> np.ndarray:
    """``(k,) bool``: the candidates at ``arc`` along their ``chain`` that are kept: every one
    ``always`` marks, then the others greedily by ``score`` (ties: the earlier one) wherever
    no kept one of their chain is closer than ``gap`` along it (``length (k,)``: the chain's
    length when it is closed, so distances go either way round; inf when open).

    A loop over the candidates (the sharp vertices only, a few thousand on a real coastline:
    greedy picking is sequential), each placed by bisection among its chain's kept ones."""
    picked = always.copy()
    taken: dict[int, list[float]] = {}
    for i in np.flatnonzero(always):
        bisect.insort(taken.setdefault(int(chain[i]), []), float(arc[i]))
    for i in np.lexsort((np.arange(len(chain)), -score)):
        if always[i]:
            continue
        here = taken.setdefault(int(chain[i]), [])
        a, loop = float(arc[i]), float(length[i])
        at = bisect.bisect_left(here, a)
        near = [here[j] for j in (at - 1, at) if 0 <= j < len(here)]
        if here and math.isfinite(loop):
            near += [here[0] + loop, here[-1] - loop]
        if all(abs(a - b) >= gap for b in near):
            bisect.insort(here, a)
            picked[i] = True
    return picked
