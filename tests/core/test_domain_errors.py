"""Bad input: one test per case, each expecting its own error and a message that says where."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import core
from core import Curve, Domain, InvalidDomainError, InvalidOptionError
from core.domain import circle

from .conftest import square


def mesh(curves, **kw):
    return core.quad_mesh(Domain(curves=curves), **kw)


def test_nan_coordinate_names_curve_and_point():
    p = square()
    p[2, 1] = math.nan
    with pytest.raises(InvalidDomainError, match=r"curve 0, point 2 .*finite"):
        mesh([p])


def test_infinite_coordinate():
    p = square()
    p[1, 0] = math.inf
    with pytest.raises(InvalidDomainError, match=r"curve 0, point 1"):
        mesh([p])


def test_fewer_than_three_distinct_points():
    with pytest.raises(InvalidDomainError, match=r"curve 0 has 2 distinct point\(s\)"):
        mesh([np.array([[0, 0], [1, 0], [1, 0], [0, 0.0]])])


def test_zero_length_loop():
    with pytest.raises(InvalidDomainError, match=r"curve 1 has 1 distinct point"):
        mesh([square(), np.array([[5, 5], [5, 5], [5, 5.0]])])
    with pytest.raises(InvalidDomainError, match=r"zero extent"):
        mesh([np.array([[1, 1], [1, 1], [1, 1.0]])])


def test_zero_area_loop():
    with pytest.raises(InvalidDomainError, match=r"curve 0 encloses zero area"):
        mesh([np.array([[0, 0], [1, 0], [2, 0.0]])])


def test_duplicate_consecutive_points_are_merged():
    p = square()
    doubled = np.repeat(p, 2, axis=0)
    closed = np.vstack([p, p[:1]])  # repeats its first point
    for pts in (doubled, closed):
        d = Domain(curves=[pts]).validated()
        assert len(d.loops[0]) == 4
        assert d.area == pytest.approx(1.0)


def test_unknown_fill_rule():
    with pytest.raises(InvalidOptionError, match=r'fill must be "evenodd" or "union"'):
        mesh([square()], fill="nonzero")


def test_only_open_curves_is_refused_with_the_gap():
    with pytest.raises(
        InvalidDomainError, match=r"nothing to mesh: curve 0 is open \(its ends are 1 apart\)"
    ):
        mesh([Curve(np.array([[0, 0], [1, 0], [1, 1], [0, 1.0]]), closed=False)])


def test_open_curve_outside_every_region_is_refused():
    outside = Curve(np.array([[3, 0], [4, 1.0]]), closed=False)
    with pytest.raises(InvalidDomainError, match=r"curve 1 is open .* lies outside every meshed"):
        mesh([square(), outside])


def test_nearly_closed_curve_is_closed_with_a_warning(caplog):
    p = np.array([[0, 0], [1, 0], [1, 1], [0, 1], [0, 1e-6]])
    with caplog.at_level("WARNING"):
        d = Domain(curves=[Curve(p, closed=False)]).validated()
    assert "nearly closed" in caplog.text
    assert d.area == pytest.approx(1.0, abs=1e-5) and not d.open_curves


def test_open_curve_of_one_point():
    with pytest.raises(InvalidDomainError, match=r"curve 1 is open and has 1 distinct point"):
        mesh([square(), Curve(np.array([[0.5, 0.5], [0.5, 0.5]]), closed=False)])


def test_point_outside_the_domain():
    with pytest.raises(InvalidDomainError, match=r"point 1 at \(2, 2\) lies outside"):
        core.quad_mesh(Domain(curves=[square()], points=[[0.5, 0.5], [2, 2]]), size=0.1)


def test_absurd_coordinates():
    with pytest.raises(InvalidDomainError, match=r"magnitude 1e\+15"):
        mesh([square(1.0, (1e15, 0.0))])


def test_absurdly_small_size():
    with pytest.raises(InvalidOptionError, match=r"absurdly small"):
        mesh([square()], size=1e-12)


def test_bad_options():
    for kw, msg in [
        ({"size": -1.0}, "size must be a positive"),
        ({"repel": "x"}, "repel must be"),
        ({"grading": 0}, "grading must be"),
        ({"sharp_angle": 200}, "sharp_angle"),
        ({"delta": 0.9}, "delta must be"),
        ({"quality": "best"}, "quality must be"),
    ]:
        with pytest.raises(InvalidOptionError, match=msg):
            mesh([square()], **kw)


def test_max_elements_refuses_before_work():
    with pytest.raises(
        core.TooManyElementsError, match=r"max_elements=1,000.*size of at least"
    ) as err:
        mesh([circle()], size=0.001, max_elements=1000)
    assert err.value.estimate > 1000 == err.value.limit
    assert f"{err.value.size_needed:.6g}" in str(err.value)


def test_empty_domain():
    with pytest.raises(InvalidDomainError, match="no curves"):
        core.quad_mesh(Domain(curves=[]))


def test_bad_json(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(InvalidDomainError, match="not valid JSON"):
        Domain.from_json(bad)
    nocurves = tmp_path / "nocurves.json"
    nocurves.write_text(json.dumps({"points": []}))
    with pytest.raises(InvalidDomainError, match='"curves" list'):
        Domain.from_json(nocurves)
    shape = tmp_path / "shape.json"
    shape.write_text(json.dumps({"curves": [{"points": [[0, 0, 0], [1, 0, 0]]}]}))
    with pytest.raises(InvalidDomainError, match=r"curve 0: expected a list of \[x, y\] pairs"):
        Domain.from_json(shape)


def test_unknown_format(tmp_path):
    with pytest.raises(InvalidDomainError, match="unknown domain format"):
        Domain.load(tmp_path / "x.step")


def test_errors_are_value_errors():
    assert issubclass(core.QuadMeshError, ValueError)
    for cls in (
        InvalidDomainError,
        InvalidOptionError,
        core.TooManyElementsError,
        core.UnresolvedFeatureError,
    ):
        assert issubclass(cls, core.QuadMeshError)


def test_input_arrays_are_not_modified():
    p = square()
    before = p.copy()
    core.quad_mesh(Domain(curves=[p]), size=0.2)
    assert np.array_equal(p, before)


def test_unresolvable_gap_names_the_place():
    outer = square(2.0)
    hole = square(1.0, (0.5, 1e-5))  # a gap of 1e-5 between the hole and the outline
    with pytest.raises(core.UnresolvedFeatureError, match=r"near \(.*\).*min_size 0\.0125"):
        core.quad_mesh(Domain(curves=[outer, hole]), size=0.1, min_size=0.0125)


def test_zero_width_spike_is_dropped_and_logged(caplog):
    """A loop that retraces part of itself (Blender's font draws "Q" so) keeps its area."""
    spike = np.array([[0, 0], [1, 0], [1, 0.5], [1.8, 0.5], [1, 0.5], [1, 1], [0, 1.0]])
    d = Domain(curves=[spike]).validated()
    assert "zero-width" in caplog.text
    assert d.area == pytest.approx(1.0)
    assert shapely_simple(d.loops[0])


def shapely_simple(p):
    import shapely

    return shapely.LinearRing(p).is_simple


def test_progress_reports_every_stage_and_can_cancel():
    seen = []
    core.quad_mesh(Domain(curves=[circle()]), size=0.2, progress=lambda s, f: seen.append((s, f)))
    stages = [s for s, _ in seen]
    assert stages[:2] == ["repel", "cut"] and stages[-1] == "assemble"
    assert [f for _, f in seen] == sorted(f for _, f in seen)
    with pytest.raises(core.Cancelled, match="cancelled during the cut stage"):
        core.quad_mesh(Domain(curves=[circle()]), size=0.2, progress=lambda s, f: s != "cut")


def test_estimate_is_generous():
    d = Domain(curves=[circle()]).validated()
    for size in (0.2, 0.05):
        assert core.estimate_elements(d, size) >= core.quad_mesh(d, size=size).n_quads


def test_open_curves_error_names_the_open_curves():
    """Nothing closed: the error says which curves are open, by index, for callers that tell
    their users in their own terms (the add-on names splines)."""
    d = Domain(
        curves=[
            core.Curve(np.array([[0, 0], [1, 0], [1, 1.0]]), False),
            core.Curve(np.array([[2, 0], [3, 0.0]]), False),
        ]
    )
    with pytest.raises(core.OpenCurvesError, match="curve 0 is open") as info:
        d.validated()
    assert info.value.curves == (0, 1)
    assert isinstance(info.value, InvalidDomainError)
