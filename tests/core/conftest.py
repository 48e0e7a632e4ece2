"""Named domains and shared helpers for the core tests (no bpy anywhere here)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import core

SAMPLES = Path(__file__).resolve().parents[2] / "samples"

#: Sample domains that are smooth (no vertex turning by more than the default sharp angle),
#: the ones the paper's section-3 analysis covers.
SMOOTH = ["circle", "annulus", "flower", "face", "cat", "lake"]
#: Samples with sharp corners (the two circles meet at two reflex corners), hanging curves and
#: points, junctions, a pinch and a self-crossing loop.
SHARP = ["square", "lshape", "two_circles", "text", "home_icon"]
SHARP += ["crack", "star", "countries", "pinched", "figure8"]
#: Three sizes per sample, as fractions of its extent. The lake's features are ~0.8 km wide in a
#: 280 km extent, so its sizes are small (and a coarser request refines to about these anyway).
SIZES = {name: (1 / 20, 1 / 50, 1 / 120) for name in SMOOTH + SHARP}
SIZES["lake"] = (1 / 700, 1 / 1000, 1 / 1400)


def sample_path(name: str) -> Path:
    svg = SAMPLES / f"{name}.svg"
    return svg if svg.exists() else SAMPLES / f"{name}.json"


def load(name: str) -> core.ValidDomain:
    return core.Domain.load(sample_path(name)).validated()


@pytest.fixture(scope="session")
def domains() -> dict:
    return {name: load(name) for name in SMOOTH + SHARP}


def square(side: float = 1.0, origin=(0.0, 0.0)) -> np.ndarray:
    x0, y0 = origin
    return np.array([[x0, y0], [x0 + side, y0], [x0 + side, y0 + side], [x0, y0 + side]])
