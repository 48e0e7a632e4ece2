"""The sharp-cornered corpus (``corpus.py``): glyphs of seven fonts, random polygons, stars,
L/T/U shapes, crossing outlines. Each domain is what it claims to be, and meshes at every size
of the corpus in both variants into a mesh that keeps every invariant and every angle within
the paper variant's cut-corner bound [26.57°, 153.43°]; on the generated families the tilt
variant keeps [45°, 135°] too, and on text at extent / 120 (each font's word and a second
one) it keeps [45°, 135°] with local refinement. At the coarser corpus sizes, where strokes are
thinner than a cell, the tilt's bound on glyphs is not claimed: ``tools/corner_report.py``
measures where it stands."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

import core
from core import tolerances as tol
from core.fonts import read_text_curves
from core.geometry import corner_angles
from core.quality import boundary_size

from .corpus import (
    FAMILIES,
    FONT_DIR,
    FONTS,
    MIN_CORNER,
    SIZES,
    cases,
    interior_angles,
    min_corner,
    own_corner_angles,
)
from .invariants import assert_valid_mesh

CASES = [c for family in FAMILIES for c in cases(family, count=4)]

#: The paper variant's cut-corner bound, which both variants keep on this class.
PAPER_BOUND = tol.variant_bound("paper", tol.DELTA)


def assert_within_paper_bound(mesh: core.QuadMesh, where: str) -> None:
    angles = corner_angles(mesh.corners())
    lo, hi = float(angles.min()), float(angles.max())
    assert lo >= PAPER_BOUND - 1e-9 and hi <= 180.0 - PAPER_BOUND + 1e-9, (where, lo, hi)


@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
def test_corpus_domains_mesh_validly_at_every_size(case):
    valid = case.domain.validated(case.fill)
    for frac in SIZES:
        for quality in ("paper", "tilt"):
            mesh = core.quad_mesh(valid, size=frac * valid.extent, quality=quality)
            assert_valid_mesh(mesh, valid)
            assert_within_paper_bound(mesh, f"{case.name} 1/{round(1 / frac)} {quality}")


@settings(max_examples=30, deadline=None, derandomize=True)
@given(
    family=st.sampled_from([f for f in FAMILIES if f != "glyphs"]),
    seed=st.integers(0, 100_000),
    frac=st.sampled_from(SIZES),
    quality=st.sampled_from(["paper", "tilt"]),
)
@example(family="stars", seed=59520, frac=1 / 60, quality="tilt")
def test_sharp_corners_keep_the_variants_bound(family, seed, frac, quality):
    """Polygons, stars, L/T/U shapes and crossings drawn at random (every corner at least
    45° inside the fill): every angle within the variant's bound, [26.57°, 153.43°] for paper
    and [45°, 135°] for tilt, at every corpus size (smoothing moves the free vertices of the
    quads next to the corners, ``core/smoothing.py``). The example is the one draw of 400 that
    missed with tilt (44.91°): smoothing traded a template leaf's 45° corner for the quad beside
    it, which it no longer does."""
    case = next(cases(family, count=1, seed=seed))
    valid = case.domain.validated(case.fill)
    mesh = core.quad_mesh(valid, size=frac * valid.extent, quality=quality)
    assert_within_paper_bound(mesh, case.name)
    if quality == "tilt":
        angles = corner_angles(mesh.corners())
        assert angles.min() >= 45.0 - 1e-9 and angles.max() <= 135.0 + 1e-9, (
            case.name,
            frac,
            float(angles.min()),
            float(angles.max()),
        )


#: Each font of the corpus with its own word and a second one that no other test meshes.
TEXT = [(c.name.split(":")[0], c.name.split(":")[1]) for c in cases("glyphs")] + [
    (font, "Typeface") for font in FONTS
]


@pytest.mark.parametrize("font, word", TEXT, ids=[f"{f}:{w}" for f, w in TEXT])
def test_text_keeps_45_to_135_and_refines_locally(font, word):
    """Issue 15 items 1 and 2 on text at extent / 120, where a cell is finer than the strokes
    but coarser than the serifs, counters and flattening kinks: with the tilt variant every
    angle is within [45°, 135°] (a font's corner below 45° keeping its own), and the cells
    refine in zones, not along whole outlines: half of the boundary length (length-weighted
    median) lies on edges of 0.35–0.65 of the asked size."""
    valid = core.Domain.from_text(word, FONT_DIR / f"{font}.ttf").validated("evenodd")
    s = valid.extent / 120
    mesh = core.quad_mesh(valid, size=s, quality="tilt")
    assert_valid_mesh(mesh, valid)
    own = own_corner_angles(mesh, valid, 45.0 - 1e-9)
    angles = np.where(own, 45.0, corner_angles(mesh.corners()))
    assert angles.min() >= 45.0 - 1e-9 and angles.max() <= 135.0 + 1e-9, (
        float(angles.min()),
        float(angles.max()),
    )
    assert 0.35 <= boundary_size(mesh) / s <= 0.65, boundary_size(mesh) / s


@settings(max_examples=24, deadline=None, derandomize=True)
@given(
    tip=st.floats(12.0, 44.0),
    back=st.floats(0.3, 0.8),
    turn=st.floats(0.0, 2 * np.pi),
    frac=st.sampled_from([1 / 10, 1 / 30]),
    quality=st.sampled_from(["paper", "tilt"]),
)
def test_a_corner_below_45_keeps_its_own_angle(tip, back, turn, frac, quality):
    """Kites whose tip is drawn at 12°–44° (issue 15: "a corner below 45° keeps exactly one
    quad angle equal to it"): each corner below 45° (the tip, and the back of a long narrow
    kite) has exactly one quad angle at it, equal to its own, and, with the paper variant,
    every other angle is within [26.57°, 153.43°]. Not claimed: with tilt, the other angles
    next to tips below about 20° reach 33°; below 12°, 3 of 80 draws leave 25.9°–154.1° next
    to the tip. Before, a tip below 14° on a grid line (the
    kite along an axis) was refused at every size: the corner a cell from it moved out of the
    apex's zone and was then held to the full clearance (``repel.repel``)."""
    valid = _kite(tip, back, turn)
    mesh = core.quad_mesh(valid, size=frac * valid.extent, quality=quality)
    assert_valid_mesh(mesh, valid)
    own = own_corner_angles(mesh, valid, 45.0 - 1e-9)
    acute = int((interior_angles(valid.loops[0]) < 45.0 - 1e-9).sum())  # the tip, maybe the back
    assert own.sum() == acute, (tip, back, int(own.sum()), acute)
    angles = corner_angles(mesh.corners())
    if quality == "paper":
        others = angles[~own]
        assert others.min() >= PAPER_BOUND - 1e-9, (tip, others.min())
        assert others.max() <= 180.0 - PAPER_BOUND + 1e-9, (tip, others.max())


@pytest.mark.parametrize(
    "tip, back, frac", [(10.0, 0.5, 1 / 10), (11.0, 0.5, 1 / 10), (10.5, 0.56, 1 / 30)]
)
def test_a_narrow_tip_along_a_grid_line_meshes(tip, back, frac):
    """A kite along the x axis with a tip below 2·asin(0.12) ≈ 13.8°: the lattice corner one
    cell from the tip, on its axis, moves away from the apex to get clearance and so leaves the
    apex's zone; it keeps the apex's smaller clearance (``repel.repel``) instead of being
    refused after refining at every size. With the third kite the tip falls on a lattice corner
    (7.8e-10 away after rounding): that corner counts as on the curve (``ON_CURVE_OF_EXTENT``)
    and leaves past the apex, where before it had to stay inside a wedge too narrow for any
    move to clear."""
    valid = _kite(tip, back)
    mesh = core.quad_mesh(valid, size=frac * valid.extent)
    assert_valid_mesh(mesh, valid)
    assert own_corner_angles(mesh, valid, 45.0 - 1e-9).sum() >= 1


def _kite(tip: float, back: float, turn: float = 0.0) -> core.ValidDomain:
    """A kite with its tip (``tip`` degrees) at the origin, its widest point 1 along its axis
    and its back ``back`` beyond, turned by ``turn`` radians (0: along the x axis)."""
    h = np.tan(np.radians(tip / 2))
    kite = np.array([[0.0, 0.0], [1.0, -h], [1.0 + back, 0.0], [1.0, h]])
    rot = np.array([[np.cos(turn), -np.sin(turn)], [np.sin(turn), np.cos(turn)]])
    return core.Domain(curves=[kite @ rot.T]).validated()


def test_a_crossing_next_to_a_kept_corner_keeps_the_paper_bound():
    """A 7-gon that random draws found: the cut crosses its edge a sliver from the 140.4°
    corner, and the quad between was 26.35° (paper variant, extent / 30), in the block of cells
    the corner splits; smoothing cannot lift it (the corner is pinned, the crossing slides only
    along its edge). The paper variant's angle misses now look inside the blocks too, and the
    cells there refine."""
    case = next(cases("polygons", count=1, seed=97507))
    valid = case.domain.validated(case.fill)
    mesh = core.quad_mesh(valid, size=valid.extent / 30, quality="paper")
    assert_within_paper_bound(mesh, case.name)


@pytest.mark.parametrize("family", [f for f in FAMILIES if f != "glyphs"])
def test_generated_corners_are_at_least_45_degrees(family):
    """The generated families keep every corner at or above ``MIN_CORNER`` inside the fill."""
    for case in cases(family, count=20):
        valid = case.domain.validated(case.fill)
        if family != "crossings":  # a crossing's angles are in the arrangement, not the loops
            assert min_corner(valid) >= MIN_CORNER - 1e-9, case.name


def test_glyphs_have_their_counters():
    """A glyph's contours in em units: "8" is one outline and two counters, "l" one outline;
    the text is laid out by advance widths, so two letters side by side do not overlap."""
    font = FONT_DIR / "DejaVuSans.ttf"
    assert len(read_text_curves("8", font)) == 3
    assert len(read_text_curves("l", font)) == 1
    d = core.Domain.from_text("ll", font).validated()
    assert len(d.loops) == 2 and len(d.arrangement.regions) == 2
    assert 0.3 < d.extent < 1.5  # em units


def test_bad_font_input_is_a_clear_error(tmp_path):
    font = FONT_DIR / "DejaVuSans.ttf"
    with pytest.raises(core.InvalidDomainError, match="no glyph"):
        core.Domain.from_text("\u4e2d", font)  # DejaVu has no CJK
    bad = tmp_path / "not_a_font.ttf"
    bad.write_bytes(b"definitely not a font")
    with pytest.raises(core.InvalidDomainError, match="not a readable font"):
        core.Domain.from_text("a", bad)
    with pytest.raises(core.InvalidDomainError, match="no outline"):
        core.Domain.from_text(" ", font)
    assert np.isfinite(core.Domain.from_text("a", font).validated().area)
