"""Write the feature samples (issue 3): hanging curves, points, sharp tips, shared borders.

``python samples/make_feature_samples.py`` rewrites ``crack.json``, ``star.json``,
``countries.json``, ``pinched.json`` and ``figure8.json`` here; they need nothing but numpy.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent


def curve(points, closed=True) -> dict:
    return {"points": np.round(np.asarray(points, dtype=float), 9).tolist(), "closed": closed}


def star(n: int = 5, tip_deg: float = 36.0) -> np.ndarray:
    """A regular star whose outer tips have angle ``tip_deg`` (36° is the pentagram's)."""
    lo, hi = 1e-3, 1.0
    for _ in range(80):
        r = 0.5 * (lo + hi)
        a1 = np.array([r * np.sin(np.pi / n), r * np.cos(np.pi / n) - 1.0])
        got = np.degrees(2 * np.arctan2(abs(a1[0]), abs(a1[1])))
        lo, hi = (r, hi) if got < tip_deg else (lo, r)
    ang = np.pi / 2 + np.arange(2 * n) * np.pi / n
    rad = np.where(np.arange(2 * n) % 2 == 0, 1.0, r)
    return np.column_stack([rad * np.cos(ang), rad * np.sin(ang)])


def main() -> None:
    square = [[0, 0], [1, 0], [1, 1], [0, 1]]
    rng = np.random.default_rng(7)
    pts = rng.uniform(0.55, 0.95, (6, 2))
    x = np.linspace(0.1, 0.45, 30)
    samples = {
        # A square with a crack from its side, a free-floating curved crack, and six points.
        "crack": {
            "curves": [
                curve(square),
                curve([[0.0, 0.3], [0.42, 0.38]], closed=False),
                curve(np.column_stack([x, 0.7 + 0.08 * np.sin(9 * x)]), closed=False),
            ],
            "points": np.round(pts, 9).tolist(),
        },
        "star": {"curves": [curve(star())]},
        # Two countries sharing a wavy border (mesh with fill "union": two regions).
        "countries": {
            "curves": [
                curve(np.vstack([[-1, -1], _border(), [-1, 1]])),
                curve(np.vstack([[1, -1], [1, 1], _border()[::-1]])),
            ]
        },
        # Two squares touching at one corner: pinched regions.
        "pinched": {"curves": [curve(square), curve(np.asarray(square) + 1.0)]},
        # A lemniscate: one loop crossing itself, two lobes.
        "figure8": {"curves": [curve(_lemniscate())]},
    }
    for name, data in samples.items():
        (HERE / f"{name}.json").write_text(json.dumps(data) + "\n")
        print(f"wrote samples/{name}.json")


def _border() -> np.ndarray:
    y = np.linspace(-1, 1, 40)
    return np.column_stack([0.15 * np.sin(3 * y), y])


def _lemniscate(n: int = 200) -> np.ndarray:
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    return np.column_stack([np.cos(t), np.sin(t) * np.cos(t)]) / (1 + np.sin(t) ** 2)[:, None]


if __name__ == "__main__":
    main()
