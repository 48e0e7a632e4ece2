"""Conflicts: where, and why, the curves are not resolved at a cell size (paper 2.3, 2.1).

Every stage that can find the cells too coarse for the curves — repelling, cutting, the
transitions between cell sizes, the assembly — reports a :class:`Conflict`: a :class:`Reason`
and the places ``(k, 2)``. Refinement (``zones.py``, ``bands.py``) halves the cell size there
and cuts again. A step returns an :class:`Attempt`: what it made, or its conflicts and the
depth (number of halvings) at which they were found.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum
from typing import Generic, TypeVar

import numpy as np


class Reason(Enum):
    """Why a cut (or what is built on it) is not resolved at a cell size; the value is what
    the user reads."""

    CLOSE_CURVES = "two curve pieces are closer than the cell size"
    TIGHT_BEND = "a curve bends too tightly for the cell size"
    CROWDED_CORNERS = "sharp corners are too close to each other or to other curves"
    LOOP_IN_CELL = "a loop is smaller than a cell"
    EXCURSION = "a curve dips in and out of a cell through one side"
    NUMERIC = "the curve crossings are numerically ambiguous"
    OTHER_BAND = "curves meshed at two cell sizes come too close"
    CHORD_NEAR_CORNER = "a chord across a bend passes too close to a cell corner"
    NOT_CONVEX = "a polygon around a sharp corner came out non-convex"
    GRADED_INTO = "a finer part of the boundary grades into these cells"
    BORDER_CORNER = "a corner where the cell size changes lies too close to a curve"
    CORNER_AT_BORDER = "a sharp corner or point lies where the cell size changes"
    NOT_CONFORMING = "the cells of two sizes do not share their nodes here"
    TRANSITION_ANGLE = "where the cell size changes, a quad's angles are worse than elsewhere"
    ANGLE_BOUND = "a curve bends too tightly here for the angle bound at this cell size"

    def __str__(self) -> str:
        return self.value


@dataclass(frozen=True)
class Conflict:
    """One reason the cells are too coarse, at the places ``where (k, 2)``; ``depth``: the
    depth it was found at where one failure names several (the transitions' angles are
    checked at every border at once), else None (the failure's)."""

    reason: Reason
    where: np.ndarray
    depth: int | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "where", np.asarray(self.where, np.float64).reshape(-1, 2))


T = TypeVar("T")


@dataclass(frozen=True)
class Attempt(Generic[T]):
    """What a step made (``value``), or, when it could not, why: its ``conflicts`` (non-empty)
    and the ``depth`` (halvings of the cell size) at which they were found — None when found
    after the depths were joined, where the places say which depth."""

    value: T | None
    conflicts: tuple[Conflict, ...] = ()
    depth: int | None = None

    @property
    def ok(self) -> bool:
        return not self.conflicts

    @classmethod
    def made(cls, value: T) -> Attempt[T]:
        return cls(value)

    @classmethod
    def failed(cls, *conflicts: Conflict, depth: int | None = None) -> Attempt[T]:
        assert conflicts, "a failed attempt names its conflicts"
        return cls(None, tuple(conflicts), depth)

    def at_depth(self, depth: int) -> Attempt[T]:
        """This attempt, its conflicts found at ``depth`` (unless it says already)."""
        if self.ok or self.depth is not None:
            return self
        return Attempt(None, self.conflicts, depth)

    @property
    def reason(self) -> Reason:
        """The first conflict's reason: the one the user is told."""
        return self.conflicts[0].reason

    @property
    def first_place(self) -> np.ndarray:
        """``(2,)``: the first place of the first conflict."""
        return self.conflicts[0].where[0]

    def by_depth(self) -> list[Attempt[T]]:
        """This failure as one per depth its conflicts were found at (a conflict's own depth,
        else this failure's), in the order they first appear."""
        groups: dict[int | None, list[Conflict]] = {}
        for c in self.conflicts:
            groups.setdefault(self.depth if c.depth is None else c.depth, []).append(c)
        return [Attempt(None, tuple(cs), d) for d, cs in groups.items()]

    def places(self) -> np.ndarray:
        """``(k, 2)``: every place of every conflict."""
        return np.concatenate([c.where for c in self.conflicts])
