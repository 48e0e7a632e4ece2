"""Real coastlines and maps at the size asked (issue 16 item 4; docs/design.md sections 5c, 6a).

GSHHG shorelines at their natural resolutions (``tests/data/maps``): an island coastline (Skye,
resolution f) and two countries sharing a border (Hispaniola, h), each at three sizes. Every
vertex of these turns by more than 30° somewhere, so they are cornery at every scale asked:
detail below a cell is carried by chords, and what refines is what the topology forces (pieces
closer than a cell) and what a valid mesh needs (folds, tight bends at the cell's scale).

The tests assert what a user relies on: no refusal, a valid mesh with its regions, and the size
asked — half of the boundary length (length-weighted median) on edges of 0.35–0.65 of it, an
unrefined mesh's edges being about half a cell. The sizes where refinement still covers most of
the shore (the zone rounds run out, each recutting whole depths, and bands refine the rest)
are marked as expected failures, strictly: they are issue 16's open work, and a change that
makes one pass says so.
"""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np
import pytest

import core
from core.quality import boundary_size

from .invariants import assert_valid_mesh

MAPS = Path(__file__).resolve().parent.parent / "data" / "maps"

#: The map sizes (extent / k) whose boundary does not yet reach the asked size, and why
#: (docs/design.md section 6a, session 18).
ROUNDS_RUN_OUT = "issue 16: the zone rounds run out and bands refine the whole shore"
NOT_YET_LOCAL = {
    ("skye_f", 80): ROUNDS_RUN_OUT,
    ("skye_f", 320): (
        "issue 16: meshed in zones with 8 % of the shore refined, but 1,632 kept corners split "
        "the unrefined chords (a quarter of the boundary on edges below 0.2 s): 0.32"
    ),
    ("hispaniola_h", 80): ROUNDS_RUN_OUT,
    ("hispaniola_h", 160): ROUNDS_RUN_OUT,
    ("hispaniola_h", 320): ROUNDS_RUN_OUT,
}

#: The regions each map has: Skye is one island, Hispaniola two countries.
REGIONS = {"skye_f": 1, "hispaniola_h": 2}


@functools.cache
def _mesh(name: str, k: int):
    domain = core.Domain.load(MAPS / f"{name}.json").validated()
    return domain, core.quad_mesh(domain, size=domain.extent / k, quality="paper")


CASES = [(name, k) for name in REGIONS for k in (80, 160, 320)]

#: Both tests of one map run in one worker (``make test-core``: ``--dist loadgroup``), which
#: meshes it once.
pytestmark = pytest.mark.xdist_group("maps")


@pytest.mark.parametrize(("name", "k"), CASES)
def test_a_real_map_meshes_validly_with_its_regions(name, k):
    domain, mesh = _mesh(name, k)
    assert_valid_mesh(mesh, domain)
    assert len(np.unique(mesh.regions)) == REGIONS[name]


@pytest.mark.parametrize(
    ("name", "k"),
    [
        pytest.param(
            name,
            k,
            marks=pytest.mark.xfail(
                (name, k) in NOT_YET_LOCAL, strict=True, reason=NOT_YET_LOCAL.get((name, k), "")
            ),
        )
        for name, k in CASES
    ],
)
def test_a_real_map_keeps_the_size_asked_along_its_shore(name, k):
    domain, mesh = _mesh(name, k)
    assert 0.35 <= boundary_size(mesh) / (domain.extent / k) <= 0.65
