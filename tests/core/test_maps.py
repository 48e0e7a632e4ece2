"""Real coastlines and maps at the size asked (issue 16 item 4; docs/design.md sections 5c, 6a).

GSHHG shorelines at their natural resolutions (``tests/data/maps``): an island coastline (Skye,
resolution f) and two countries sharing a border (Hispaniola, h), each at three sizes, and a
large lake with many islands (Saimaa, h) at two. Every vertex of these turns by more than 30°
somewhere, so they are cornery at every scale asked:
detail below a cell is carried by chords, and what refines is what the topology forces (pieces
closer than a cell) and what a valid mesh needs (folds, tight bends at the cell's scale).

The tests assert what a user relies on: no refusal, a valid mesh with its regions, refinement
in zones over part of the shore only, and the size asked — half of the boundary length
(length-weighted median) on edges of 0.35–0.65 of it, an unrefined mesh's edges being about
half a cell. The sizes whose boundary is still finer than that (more of the shore refined, or
the kept corners splitting the unrefined chords) are marked as expected failures, strictly:
they are issue 16's open work, and a change that makes one pass says so. With the tilt variant
(Skye at extent / 80) they assert item 6: in zones, and within the paper variant's bound away from
the input's sharp vertices.
"""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np
import pytest
import shapely

import core
from core import tolerances as tol
from core.geometry import corner_angles
from core.quality import boundary_size

from .corpus import interior_angles
from .invariants import assert_valid_mesh

MAPS = Path(__file__).resolve().parent.parent / "data" / "maps"

#: The map sizes (extent / k) whose boundary does not yet reach the asked size, and why
#: (docs/design.md section 6a, session 20): every one meshes in zones, but where 24-43 % of
#: the shore is refined, or where a kept corner every cell or two splits the unrefined chords
#: (85 % of Skye's shore lies within a cell of one at extent / 320), the median boundary edge
#: is 0.25-0.32 of the size.
SPLIT_BY_CORNERS = "issue 16: kept corners split the unrefined chords: the median edge is"
NOT_YET_LOCAL = {
    ("skye_f", 80): f"{SPLIT_BY_CORNERS} 0.25 s, 43 % of the shore refined",
    ("skye_f", 320): f"{SPLIT_BY_CORNERS} 0.32 s, 7 % of the shore refined",
    ("hispaniola_h", 80): f"{SPLIT_BY_CORNERS} 0.27 s, 39 % of the shore refined",
    ("hispaniola_h", 160): f"{SPLIT_BY_CORNERS} 0.28 s, 30 % of the shore refined",
    ("hispaniola_h", 320): f"{SPLIT_BY_CORNERS} 0.31 s, 24 % of the shore refined",
    (
        "saimaa_h",
        160,
    ): "issue 16: the lake's islands and channels: 61 % of the shore refined, 0.24 s",
}

#: The map sizes whose zones still refine half of the shore or more: Saimaa at extent / 160,
#: whose islands lie within a few cells of each other and of the shore (a fifth of its shore
#: within a cell of another piece), meshes in zones over 61 % of it (50,944 quads; 483,529 by
#: bands before session 20).
MOSTLY_REFINED = {
    ("saimaa_h", 160): "issue 16: 61 % of the lake's shore refined in zones",
}

#: The regions each map has: Skye is one island, Hispaniola two countries, lake Saimaa one
#: lake with its islands as holes.
REGIONS = {"skye_f": 1, "hispaniola_h": 2, "saimaa_h": 1}

#: The sizes (extent / k) each map is meshed at. Saimaa at extent / 80 still refines by bands
#: (483,529 quads in 24 s; its zones' estimate is within ZONE_SAVING of the bands' when they
#: pass half of the lake) and stays out of the suite.
SIZES = {"skye_f": (80, 160, 320), "hispaniola_h": (80, 160, 320), "saimaa_h": (160, 320)}


#: The maps and sizes meshed with the tilt variant too (issue 16 item 6): Skye's every vertex
#: turns by more than 30°, two thirds of its kept corners (at / 160) by less than 60° at the
#: cell's scale (kinks its zone borders demote, ``tolerances.DEMOTABLE_TURN``). By bands before
#: session 22: 565,754 quads at extent / 80, boundary 0.008 of the size. One size: each tilt
#: map takes 36-65 s (at / 160: 36,232 quads in zones, 43 % of the shore refined,
#: 29.5°-141.0°).
TILT_SIZES = {"skye_f": (80,)}


@functools.cache
def _mesh(name: str, k: int, quality: str = "paper"):
    domain = core.Domain.load(MAPS / f"{name}.json").validated()
    return domain, core.quad_mesh(domain, size=domain.extent / k, quality=quality)


def _at_sharp_vertices(mesh, domain, sharp: float = 30.0) -> np.ndarray:
    """``(F,) bool``: the quads with a vertex at a vertex of the input that turns by more than
    ``sharp`` degrees (where a kept corner's cells are: the mesh's vertex there is the
    input's own, within 1e-9 of the extent)."""
    at = []
    for face in domain.arrangement.regions:
        for ring in (face.exterior, *face.interiors):
            xy = np.asarray(ring.coords)[:-1]
            turn = np.abs(180.0 - interior_angles(xy))
            at.append(xy[turn > sharp])
    tree = shapely.STRtree(shapely.points(np.concatenate(at)))
    hit = np.zeros(mesh.n_vertices, bool)
    near = tree.query(shapely.points(mesh.vertices), "dwithin", distance=1e-9 * domain.extent)
    hit[near[0]] = True
    return hit[mesh.quads].any(axis=1)


CASES = [(name, k) for name in REGIONS for k in SIZES[name]]


def _marked(expected_failures: dict) -> list:
    """CASES, those in ``expected_failures`` marked as strict expected failures with the
    reason given there: a change that makes one pass says so."""
    return [
        pytest.param(
            name,
            k,
            marks=pytest.mark.xfail(
                (name, k) in expected_failures,
                strict=True,
                reason=expected_failures.get((name, k), ""),
            ),
        )
        for name, k in CASES
    ]


#: Both tests of one map run in one worker (``make test-core``: ``--dist loadgroup``), which
#: meshes it once.
pytestmark = pytest.mark.xdist_group("maps")


@pytest.mark.parametrize(("name", "k"), CASES)
def test_a_real_map_meshes_validly_with_its_regions(name, k):
    domain, mesh = _mesh(name, k)
    assert_valid_mesh(mesh, domain)
    assert len(np.unique(mesh.regions)) == REGIONS[name]


@pytest.mark.parametrize(("name", "k"), _marked(MOSTLY_REFINED))
def test_a_real_map_refines_only_part_of_its_shore(name, k):
    """Zones, not whole shorelines: less than half of the curves' length is meshed finer than
    the size asked, and the quads stay within three times the estimate at that size (by
    bands, before session 19: 6.7 times on Skye at extent / 80, 12.9 on Hispaniola)."""
    domain, mesh = _mesh(name, k)
    assert mesh.stats.get("refinement") in (None, "zones")
    assert mesh.stats["refined_length"] < 0.5 * mesh.stats["curve_length"]
    assert mesh.n_quads < 3.0 * core.estimate_elements(domain, domain.extent / k)


@pytest.mark.parametrize(("name", "k"), _marked(NOT_YET_LOCAL))
def test_a_real_map_keeps_the_size_asked_along_its_shore(name, k):
    domain, mesh = _mesh(name, k)
    assert 0.35 <= boundary_size(mesh) / (domain.extent / k) <= 0.65


@pytest.mark.parametrize(("name", "k"), [(n, k) for n in TILT_SIZES for k in TILT_SIZES[n]])
def test_tilt_keeps_the_paper_bound_on_a_kinked_shore(name, k):
    """Where the tilt variant cannot keep [45°, 135°] on a kinked shoreline it keeps the paper
    variant's [26.57°, 153.43°] outside the kept corners' cells (issue 16 item 6; here, every
    quad not at a sharp vertex of the shore), and refines in zones over part of the shore."""
    domain, mesh = _mesh(name, k, "tilt")
    assert_valid_mesh(mesh, domain)
    assert mesh.stats.get("refinement") == "zones"
    assert mesh.stats["refined_length"] < 0.5 * mesh.stats["curve_length"]
    angles = corner_angles(mesh.corners())[~_at_sharp_vertices(mesh, domain)]
    bound = tol.variant_bound("paper", tol.DELTA)
    assert angles.min() >= bound - 1e-9 and angles.max() <= 180.0 - bound + 1e-9
