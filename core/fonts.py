"""Font input: the glyph outlines of a text, through the ``fontTools`` library.

A TrueType or OpenType font draws each glyph as closed contours of lines and Bézier curves
(quadratic in TrueType, cubic in CFF). Each curve is flattened into ``segments`` chords of
equal parameter steps, as Blender flattens a text object's curves by its resolution, so the
outline keeps the kinks a real fill sees (where two flattened curves meet at a smooth joint the
turn is a few degrees; at a corner of the glyph, the corner's own angle). Glyphs are placed by
their advance widths; coordinates are in em units (the font's units per em scaled to 1).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .errors import InvalidDomainError


def read_text_curves(
    text: str, font: str | Path, segments: int = 8
) -> list[tuple[np.ndarray, bool]]:
    """``(points (n, 2), closed)`` of every contour of the glyphs of ``text`` in ``font``."""
    try:
        from fontTools.pens.basePen import BasePen
        from fontTools.ttLib import TTFont, TTLibError
    except ImportError as exc:  # pragma: no cover - fonttools is optional for the core
        raise InvalidDomainError("reading fonts needs the fonttools package") from exc
    try:
        face = TTFont(str(font))
    except (OSError, ValueError, TTLibError) as exc:
        raise InvalidDomainError(f"{font}: not a readable font file ({exc})") from exc
    glyphs = face.getGlyphSet()
    cmap = face.getBestCmap()
    per_em = float(face["head"].unitsPerEm)
    advance = face["hmtx"]
    pen_class = _flattening_pen(BasePen)
    x, curves = 0.0, []
    for ch in text:
        if ord(ch) not in cmap:
            raise InvalidDomainError(f"{font}: the font has no glyph for {ch!r}")
        name = cmap[ord(ch)]
        pen = pen_class(glyphs, segments)
        glyphs[name].draw(pen)
        curves += [((loop + [x, 0.0]) / per_em, True) for loop in pen.loops]
        x += advance[name][0]
    return curves


def _flattening_pen(base):
    """A ``fontTools`` pen that collects each closed contour as a flattened polyline."""

    class FlatteningPen(base):
        def __init__(self, glyphset, segments: int):
            super().__init__(glyphset)
            self.t = np.linspace(0.0, 1.0, segments + 1)[1:, None]
            self.loops: list[np.ndarray] = []
            self.current: list = []

        def _moveTo(self, p):
            self.current = [np.asarray(p, float)]

        def _lineTo(self, p):
            self.current.append(np.asarray(p, float))

        def _curveToOne(self, p1, p2, p3):
            p0, t = self.current[-1], self.t
            b = [np.asarray(p, float) for p in (p1, p2, p3)]
            pts = (
                (1 - t) ** 3 * p0
                + 3 * (1 - t) ** 2 * t * b[0]
                + 3 * (1 - t) * t**2 * b[1]
                + t**3 * b[2]
            )
            self.current.extend(pts)

        def _qCurveToOne(self, p1, p2):
            p0, t = self.current[-1], self.t
            c, e = np.asarray(p1, float), np.asarray(p2, float)
            self.current.extend((1 - t) ** 2 * p0 + 2 * (1 - t) * t * c + t**2 * e)

        def _closePath(self):
            pts = np.asarray(self.current, float).reshape(-1, 2)
            if len(pts) > 1 and np.allclose(pts[0], pts[-1]):
                pts = pts[:-1]
            if len(pts) >= 3:  # fonts carry stray one- and two-point contours
                self.loops.append(pts)
            self.current = []

        _endPath = _closePath

    return FlatteningPen
