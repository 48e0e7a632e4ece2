"""Every floating-point tolerance of the core, in one place, each with its reason.

Lengths relative to the boundary cell size ``s`` are fractions of ``s``; absolute ones are
relative to the domain's extent. Topology never compares floats: it uses integer keys.
"""

from __future__ import annotations

import math

#: Repelling distance as a fraction of the cell size: the paper's experimental choice δ = s/4.
DELTA = 0.25

#: After repelling, a grid corner must be at least this far (× s) from every curve. Grid-aligned
#: repelling guarantees δ·cos(45°) ≈ 0.177 s from a curve of slope ≤ 1; the margin below that
#: absorbs curve vertices near the corner. A closer corner means two curve pieces compete for
#: it (a thin feature) and the cells are refined.
MIN_CORNER_CLEARANCE = 0.12

#: Near a kept vertex (within KEPT_ZONE × s) a corner may keep only this clearance (× s):
#: inside an acute corner of the curve no move of at most δ gets farther from both branches.
MIN_CORNER_CLEARANCE_AT_KEPT = 0.03
KEPT_ZONE = 1.0

#: A chord (the straight replacement of the curve inside a cell) may deviate from the curve by at
#: most this (× s); beyond it the cell is refined there. Detail smaller than a cell is carried
#: by chords whose ends and midpoints lie on the curve (docs/design.md section 5c), so this
#: only refines where the curve leaves its chord by most of a cell: a bulge at the cell's own
#: scale. It must admit a dropped excursion (``MAX_DROPPED_EXCURSION``) and a kink just below
#: the sharp angle. A smooth arc of radius R and chord c deviates by c²/8R, so with chords up to
#: √2·s this admits R ≥ s/3; arcs of R ≥ 2 s, the angle guarantee's precondition, deviate by at
#: most s/8 and never refine for it. The angles themselves are held by the angle check
#: (``zones.angle_misses``), in zones, not by this one. (It was s/4: on a scanned shoreline,
#: cornery at every scale, something deviates by a quarter cell at every size, and whole
#: shorelines refined four to eight halvings below the size asked.)
MAX_CHORD_DEVIATION = 0.75

#: A sharp (kept) curve vertex must be at least this far (× s) from the sides of its cell, or the
#: polygons around it become slivers; closer means refine.
MIN_KEPT_CLEARANCE = 0.1

#: A curve excursion that leaves a cell and comes back through the same side is dropped (the
#: curve is replaced by its chord in the other cell) when it is shallower than this (× s); a
#: deeper excursion is resolved by refinement. Half a cell: a bay or headland that deep across
#: a cell side is detail below the cell, carried by the chord that replaces it (it was 0.05 s,
#: and shorelines refined four times for it). Another curve that enters the excursion's pocket
#: crosses that chord, which the chord check refines (``chords.py``, ``CLOSE_CURVES``).
MAX_DROPPED_EXCURSION = 0.5

#: Input coordinates are rounded to multiples of this (× domain extent): far below any cell
#: size, and it makes a vertex a hair's breadth off another curve (1e-300 away) lie on it, so
#: that no sliver topology reaches the arrangement.
COORDINATE_GRID = 1e-10

#: Duplicate consecutive input points closer than this (× domain extent) are merged.
DUPLICATE_POINT = 1e-9

#: An open curve whose ends are closer than this (× domain extent) is closed, with a warning: at
#: any cell size that can resolve it such a gap is a drawing slip, not a crack.
NEARLY_CLOSED = 1e-4

#: An isolated point closer than this (× domain extent) to a curve lies on it: it is inserted
#: into the curve as a kept vertex instead of being meshed as an isolated point next to it.
POINT_ON_CURVE = 1e-9

#: A loop whose area is below this (× extent²) is degenerate (zero-area).
MIN_LOOP_AREA = 1e-12

#: Coordinates beyond this magnitude are refused: float64 keeps ~16 digits, and the quadtree's
#: integer keys need room for the cell count at the finest level.
MAX_COORDINATE = 1e12

#: The ratio extent / size may not exceed this: the finest-level integer coordinates must fit
#: comfortably in int64 keys, and such a mesh would have ~1e14 elements anyway.
MAX_EXTENT_OVER_SIZE = 2.0**24

#: Convexity check on output quads: a corner's cross product must exceed this (× edge lengths),
#: i.e. every angle is above ~0.06° and below ~179.94°.
MIN_SIN_ANGLE = 1e-3

#: A point of the mesh or of the arrangement closer than this (× domain extent) to an input
#: curve lies on it (a hanging curve's mesh edges, a chain under a size hint): validation moves
#: points by at most its coordinate grid and merge distance (1e-10, 1e-9), noding by float noise.
ON_INPUT_CURVE = 1e-7

#: Ends of two pieces of a DXF drawing closer than this (× the drawing's extent) are one point:
#: CAD programs store an arc's end from its centre and angles, a few ulps from the line it meets.
DXF_JOIN = 1e-7

#: A DXF drawing whose z varies by more than this × its extent is not planar.
DXF_PLANAR = 1e-9

#: A grid corner closer than this (× s) to a curve counts as lying on it, and is repelled to the
#: curve's outer side; float noise must not decide which side a corner on a grid-line curve takes.
ON_CURVE = 1e-9

#: ... and a corner closer than this (× domain extent) to a curve started on it whatever the
#: cell size: 100 steps of ``COORDINATE_GRID``, where input vertices lie, so that a lattice corner
#: that coincides with an input vertex up to that rounding (a kite's tip on a lattice corner:
#: 7.8e-10 inside the apex) may leave the curve to its outer side.
ON_CURVE_OF_EXTENT = 1e-8

#: A chord must keep at least this (× s) from the corners of its cell, or the polygons beside it
#: are slivers.
MIN_CORNER_CHORD = 0.05

#: Two chords in one cell that share no node must keep this far apart (× s): a strip of the
#: domain between two curves thinner than that is cut into sliver polygons, whose quads have
#: corners of a few degrees, so the cell is refined instead.
MIN_CHORD_GAP = 0.1

#: ... except for chords within this distance (× s) of a kept vertex or point: two curves
#: leaving a vertex at a small angle are closer than any fraction of the cell near it, at
#: every cell size, so refining could never resolve them (a narrow lobe at a self-crossing);
#: only wedges sharper than about MIN_CHORD_GAP / CHORD_GAP_APEX_ZONE radians (1.4°) still
#: refine beyond the zone.
CHORD_GAP_APEX_ZONE = 4.0

#: At a kept vertex, a polygon corner wider than this (degrees) is split by a diagonal, so that
#: every polygon stays convex and the quads at the vertex stay below ~this angle.
MAX_KEPT_WEDGE = 150.0

#: A wedge at a kept vertex is cut into parts whose mean is at least this much (degrees) below
#: the widest part the variant allows (``spokes.spokes``' ``widest_part``: 135° with tilt).
WEDGE_PART_MARGIN = 5.0

#: Corners closer than this (× s) along their chain are one corner at cell size s: only the one
#: turning most at that scale is kept (``curves.Curves.kept``, docs/design.md section 5c).
KEPT_MERGE = 0.5

#: A vertex is a corner at cell size s when it also turns by more than the sharp angle between
#: the chords to the curve's points this far (× s) before and after it: on an arc of radius R
#: that turn is KEPT_SCALE·s/R radians, so arcs of R ≥ 2 s (the angle guarantee's
#: precondition) stay below 15° and only bends tighter than about a cell turn like a corner.
KEPT_SCALE = 0.5

#: With the tilt variant, a kept vertex whose Fig. 6 block a zone border would cut through is
#: demoted there (carried by chords) when it turns by less than this (degrees) at the cell's
#: scale: a kink of a shoreline rather than a corner of a glyph. Where a chord's midpoint lands
#: on such a kink the boundary bends there by the kink's turn θ, and the interior angle
#: 180° ∓ θ is split by the one edge to the polygon's centre: within [45°, 135°] with an even
#: split up to θ = 90°, and with 15° to spare each way at 60°. (On the glyph corpus 94 % of the
#: kept corners turn by more; on the GSHHG maps half to two thirds turn by less, and without
#: demotion the tilt zones grew over one block after another until bands took over.) Junctions
#: and input points are never demoted; the paper variant demotes at any turn.
DEMOTABLE_TURN = 60.0

#: A chord's midpoint lies on the curve. Where it moved there from the chord's middle by more
#: than this fraction of its distance to the centre of the meshed polygon beside it, that
#: polygon's quads would flatten towards 180° at the vertex average (a thin polygon between a
#: chord and a cell side has its centre close to the chord): its centre is searched instead.
BENT_MIDPOINT = 0.25

#: A chord's midpoint node is the curve's point nearest the chord's middle when that point lies
#: beside the middle half of the chord (its projection within 0.5 ± MIDPOINT_MIDDLE / 2 of the
#: chord's length from its start); otherwise the curve's point on the chord's perpendicular
#: bisector, which is at least half the chord from both nodes (where a piece runs along a cell
#: side, the nearest point can sit next to a node and the edge between them is tiny).
MIDPOINT_MIDDLE = 0.5

#: A polygon whose angles are in bound at its vertex average but whose quads there have an edge
#: ratio (shortest / longest edge) below this is a sliver: its centre is searched for one with
#: at least this ratio, within the variant's angle bound (``subdivide._best_centres``). Once
#: chord midpoints lay on the curve, a midpoint next to its polygon's vertex average gave the
#: lake an edge ratio of 0.0015.
CENTRE_MIN_RATIO = 0.1

#: Fig. 6 spokes (an isolated point's or a hanging curve's free end's cell is split into four):
#: a spoke ends on a cell side at the star's projection, kept at least SPOKE_SIDE_MARGIN (× the
#: side) from the side's ends, and pulled towards the star by SPOKE_BULGE × the side's length,
#: but at most SPOKE_PULL of their distance. The cell across the side then bulges by ~0.2 s: its
#: corner there is ~136° instead of a flat 180°. A fixed bulge (not a fraction of the distance)
#: keeps the spokes to far sides long, and the quads beside them wide.
SPOKE_SIDE_MARGIN = 0.3
SPOKE_BULGE = 0.2
SPOKE_PULL = 0.6

#: A meshed wedge at a star wider than this (degrees) is cut by spokes (``spokes.py``); up to it
#: the wedge's quad is within the paper's bound already.
SPOKE_MAX_WEDGE = 135.0

#: A spoke's end keeps this far (× the side) from another curve's crossing of the same side.
SPOKE_CROSSING_GAP = 0.15

#: Cell sides keep this far (× s) from an isolated point or a hanging curve's free end: the
#: spokes' ends on the near sides then bulge the cells across by the full SPOKE_BULGE and stay
#: ≥ 0.14 s from the star.
STAR_CLEARANCE = 0.35

#: An isolated point moves its nearest lattice corner onto itself when the four cells around
#: that corner keep every angle within [POINT_SNAP_MIN, 180° − POINT_SNAP_MIN]
#: (``level.snapped_points``; a move of (s/4, s/4) gives 53°–127°). Farther points are at least
#: STAR_CLEARANCE from every side of their cell after repelling, and split it (Fig. 6).
POINT_SNAP_MIN = 50.0

# ---- quality="paper": the cut-corner bound of the paper's own analysis ----------------------

#: With corners repelled δ from a straight curve, a crossing meets its side at no less than
#: arctan(2δ/s) (26.57° at δ = s/4; docs/design.md section 0). On a curved input the quads at a
#: crossing have their corner against the edge to the chord's midpoint, which turns from the
#: tangent by up to half the curve's turn in the cell, so it can fall a few degrees below. Before
#: cutting, a crossing below the bound has its side tilted (the moves of quality="tilt", capped
#: at TILT_MAX_MOVE) to PAPER_CUT_MARGIN degrees above it, and the crossings around the moved
#: corners are measured again, at most PAPER_PREVIEW_ROUNDS times (``tilt.paper_bound_preview``).
#: The margin absorbs the chords turning again when their crossings move, so that one round
#: nearly always suffices (docs/design.md section 4b).
PAPER_CUT_MARGIN = 3.0
PAPER_PREVIEW_ROUNDS = 3

# ---- quality="tilt" (docs/design.md sections 0 and 9; docs/angle-bound.md) ---------------

#: A crossing whose quads' corner (side against the curve, or against the edge to the chord's
#: midpoint) is below TILT_TRIGGER degrees has its side's end corners moved until the crossing
#: reaches TILT_TARGET: the half degree above the bound absorbs the chord turning a little
#: when its crossing moves, so that a repeated tilt stops once everything is within 45°.
TILT_TRIGGER = 45.0
TILT_TARGET = 45.5

#: No tilted or deepened corner moves more than this (× s) from its lattice point in either
#: axis: two such corners on one side tilt it by at most 45°.
TILT_MAX_MOVE = 0.5

#: The tilt is re-measured on the new cut and repeated at most this many times (a tilted side
#: moves its crossings, which turns the chords beside them), and stops at the first round that
#: does not beat the best; smooth curves settle in one to three rounds.
TILT_ROUNDS = 6

#: When a tilt round's cut fails somewhere (a moved corner came too close to another curve),
#: the corners near the failure go back and the round is cut again, at most this many times.
TILT_CONFLICT_RETRIES = 2
#: ... reverting the corners within this many cells of each failure: a failure is a corner or
#: chord too close to a curve, and the moves that caused it are those of its cell's neighbours.
TILT_CONFLICT_REACH = 2

#: A cut polygon too flat for its quads to reach 45° even with the best centre (a straight
#: curve along a cell's diagonal) moves its free corners this far (× s) per round away from
#: its chord (``tilt.deepen_moves``).
DEEPEN_STEP = 0.1

#: Tilt and deepen moves keep every corner of the cells around a moved corner within
#: [TILT_CELL_MIN, 180° − TILT_CELL_MIN] degrees (unless it was outside already): such a corner
#: is a corner of a polygon, and so the angle of the quad there.
TILT_CELL_MIN = 45.0

#: Curves (chains and isolated points) closer than this many cells of their size form one band,
#: refined together (local refinement, docs/design.md section 6). Bands further apart may have
#: different sizes. Closer than the cells of two sizes reach (about 3.5 coarse cells for the
#: coarse band, 2 for the finer one and its graded ring), the two would share cells: the cut
#: reports a curve of another band in its cells and the tree reports a coarse cell that a finer
#: one grades into, and the coarser band is refined too. 4 keeps both reports rare while a
#: larger gap would merge bands that can keep their own sizes (docs/design.md section 6b).
BAND_GAP = 4.0

#: Refining whole bands for the quads outside the angle bound (``bands.mesh_by_bands`` with
#: ``misses``) is soft: it stops before a round whose mesh would pass this many quads. Each such
#: round halves a whole band, doubling its quads, to learn whether the misses halve; on a real
#: shoreline (Skye at extent/80 with tilt: a 565,754-quad band, 63 misses, 59 after the halving)
#: that probe took 70 s for nothing, while the glyph meshes whose misses it removes stay below
#: 70,000 quads. Where the band is larger the misses are left, reported, as issue 16 asks of a
#: kinked shoreline; zones, which refine where the misses are, are not limited by it.
MAX_SOFT_QUADS = 250_000

#: A refinement zone (the cells around an unresolved place, docs/design.md section 6) that
#: would cover more than this share of its band's cells at that size refines the whole band
#: instead: a zone's borders cost subdivided rings and templated quads, which only pay off where
#: the zone is a small part of the curves.
ZONE_SHARE = 0.5

#: ... unless the zones are estimated to make fewer quads than whole bands by this factor
#: (``zones._zones_save``): bands refine every curve they take as deep as its deepest zone,
#: so on a lake whose islands make one band a zone over 60 % of the shore is still the cheap
#: way (Saimaa at extent/160: 50,944 quads in zones, 483,529 by bands; the estimates said
#: 80,133 against 158,580), while where the two estimates are close (a word of text: 3,547
#: against 3,666) zones cost several rounds for the same quads.
ZONE_SAVING = 1.5


def transition_bounds(delta: float, quality: str = "paper") -> dict:
    """The angles (degrees, per quad origin: cut, deformed, template, transition) a quad beside
    a refinement zone's border must keep, else the zone grows (``transitions.py``).

    With ``quality="tilt"`` every kind keeps [45°, 135°], the tilt variant's bound, checked
    after smoothing (which brings the template pieces of a deformed quad from about 40° into
    it). With the paper variant the first three are the bounds the same quads keep away from
    borders: cut quads [arctan(2δ/s), 180° − that] (docs/design.md section 0),
    deformed cells the paper's moved-square bound (section 3.2), template leaves [45°, 135°].
    The template pieces of the coarse quads at a border (``zones.py``, rule 3) keep the cut
    quads' bound, the paper variant's range on smooth curves: a template drawn for a square
    gives 45° on an exact one, and less on the deformed and cut quads it splits here."""
    if quality == "tilt":
        return dict.fromkeys(range(4), (TILT_BOUND, 180.0 - TILT_BOUND))
    cut = variant_bound("paper", delta)
    return {0: (cut, 180.0 - cut), 1: (48.67, 148.8), 2: (45.0, 135.0), 3: (cut, 180.0 - cut)}


#: A boundary vertex that smoothing slides along its straight piece of curve keeps this far
#: (× the piece) from the piece's ends: it stays inside the piece, so the curve vertices at
#: its ends stay where the chords meet them.
RAIL_MARGIN = 0.02

#: The angle bound of each quality variant (degrees; every quad angle within [bound, 180° −
#: bound]): the tilt variant's [45°, 135°], the paper variant's cut-corner bound arctan(2δ/s).
#: Quads outside it have their free vertices smoothed (``smoothing.py``).
TILT_BOUND = 45.0


def variant_bound(quality: str, delta: float) -> float:
    """The smallest angle (degrees) the variant ``quality`` keeps (``TILT_BOUND`` above)."""
    return TILT_BOUND if quality == "tilt" else math.degrees(math.atan(2.0 * delta))
