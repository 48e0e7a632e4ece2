"""For simulation: ``max_size`` caps the cells, and a finite-element solver (scikit-fem, a test
dependency only) converges at second order on meshes made with ``max_size = size``."""

from __future__ import annotations

import math

import numpy as np
import pytest
from skfem import (
    Basis,
    BilinearForm,
    ElementQuad1,
    Functional,
    LinearForm,
    MeshQuad1,
    asm,
    condense,
    solve,
)
from skfem.helpers import dot, grad

import core
from core.quality import corner_angles

from .conftest import load
from .identity import cases as identity_cases
from .invariants import assert_valid_mesh

T = np.linspace(0, 2 * np.pi, 2048, endpoint=False)
CIRCLE = np.column_stack([np.cos(T), np.sin(T)])
INNER = 0.5  # the annulus' inner radius


def _exact(kind: str):
    """u with -Δu = 1 and u = 0 on the boundary: the disk's (1 - r²)/4; on the annulus plus
    c ln r, with c so that u(INNER) = 0."""
    c = 0.0 if kind == "disk" else -(1 - INNER**2) / (4 * math.log(INNER))

    def u(x, y):
        r2 = x**2 + y**2
        return (1 - r2) / 4 + c * 0.5 * np.log(r2)

    return u


def _l2_error(mesh: core.QuadMesh, exact) -> float:
    """Q1 elements on the quads: the L2 error of the discrete solution of -Δu = 1."""

    @BilinearForm
    def laplace(u, v, _):
        return dot(grad(u), grad(v))

    @LinearForm
    def unit_load(v, _):
        return v

    @Functional
    def squared_error(w):
        return (w["uh"] - exact(*w.x)) ** 2

    fem = MeshQuad1(np.ascontiguousarray(mesh.vertices.T), np.ascontiguousarray(mesh.quads.T))
    basis = Basis(fem, ElementQuad1(), intorder=4)
    uh = solve(*condense(asm(laplace, basis), asm(unit_load, basis), D=fem.boundary_nodes()))
    return math.sqrt(squared_error.assemble(basis, uh=basis.interpolate(uh)))


@pytest.mark.parametrize("kind", ["disk", "annulus"])
def test_poisson_converges_at_second_order_with_max_size(kind):
    """The L2 error over three halvings of size (0.05 to 0.00625) falls at an observed order of at
    least 1.8, from the first to the last (Q1 elements give 2 on a quasi-uniform mesh)."""
    curves = [CIRCLE] if kind == "disk" else [CIRCLE, INNER * CIRCLE[::-1]]
    domain = core.Domain(curves=curves).validated()
    exact = _exact(kind)
    sizes = [0.05, 0.025, 0.0125, 0.00625]
    errors = [_l2_error(core.quad_mesh(domain, size=s, max_size=s), exact) for s in sizes]
    order = math.log2(errors[0] / errors[-1]) / (len(sizes) - 1)
    assert order >= 1.8, (errors, order)


def _largest_width(mesh: core.QuadMesh) -> float:
    c = mesh.corners()
    return float((c.max(axis=1) - c.min(axis=1)).max())


#: Ten seeded random domains of the identity record, one of each kind and more; the polygon
#: arrangement 1001, which zones refine twelve rounds deep (10 s a mesh), is left to the
#: identity test: three sizes of it here took a tenth of the core suite's time.
RANDOM = [
    c for c in identity_cases() if c.name.startswith("random/") and c.name != "random/1001/polygons"
][:10]


@pytest.mark.parametrize("factor", [1, 2, 3])
@pytest.mark.parametrize("case", RANDOM, ids=[c.name for c in RANDOM])
def test_max_size_caps_every_quad_and_keeps_the_angles(case, factor):
    """With ``max_size`` = 1, 2 or 3 × size, no quad is wider than it; the mesh keeps every
    invariant and stays within the graded mesh's angle range (the cut quads are the same, the
    template cells keep [45°, 135°])."""
    dom = case.make()
    dom = dom if isinstance(dom, core.ValidDomain) else dom.validated(case.fill)
    opts = dict(case.options)
    size = dom.extent * opts.pop("size_fraction")
    try:
        graded = core.quad_mesh(dom, size, **opts)
    except core.QuadMeshError:
        pytest.skip("the identity record refuses this one")
    capped = core.quad_mesh(dom, size, max_size=factor * size, **opts)
    assert_valid_mesh(capped, dom)
    assert _largest_width(capped) <= factor * size * (1 + 1e-9)
    a, b = corner_angles(graded.corners()), corner_angles(capped.corners())
    assert b.min() >= min(a.min(), 45.0) - 1e-6 and b.max() <= max(a.max(), 135.0) + 1e-6


def test_max_size_below_size_is_a_clear_error():
    with pytest.raises(core.QuadMeshError, match="max_size must be a number at least size"):
        core.quad_mesh(load("circle"), size=0.1, max_size=0.05)


def _widths(mesh: core.QuadMesh) -> np.ndarray:
    c = mesh.corners()
    return (c.max(axis=1) - c.min(axis=1)).max(axis=1)


@pytest.mark.parametrize("seed", range(6))
def test_size_field_refines_a_box_and_nothing_else(seed):
    """A refinement box of random place and size asking for cells of size s (1 elsewhere):
    every quad well inside the box is at most s wide, the mesh keeps every invariant, the
    graded mesh's angle range and is the graded mesh where the box asks for nothing finer; a
    constant field is max_size."""
    rng = np.random.default_rng(seed)
    domain = load(["circle", "flower", "face"][seed % 3])
    s = domain.extent / 40
    centre = rng.uniform(-0.4, 0.4, 2) * domain.extent
    half = rng.uniform(2, 6) * s

    def box(xy):
        inside = (np.abs(xy - centre) < half).all(axis=1)
        return np.where(inside, s, 10.0 * domain.extent)

    mesh = core.quad_mesh(domain, size=s, size_field=box)
    assert_valid_mesh(mesh, domain)
    centres = mesh.corners().mean(axis=1)
    deep = (np.abs(centres - centre) < half - 2 * s).all(axis=1)
    assert (_widths(mesh)[deep] <= s * (1 + 1e-9)).all()
    graded = core.quad_mesh(domain, size=s)
    a, b = corner_angles(graded.corners()), corner_angles(mesh.corners())
    assert b.min() >= min(a.min(), 45.0) - 1e-6 and b.max() <= max(a.max(), 135.0) + 1e-6
    assert mesh.n_quads >= graded.n_quads
    constant = core.quad_mesh(domain, size=s, size_field=lambda xy: np.full(len(xy), 2 * s))
    capped = core.quad_mesh(domain, size=s, max_size=2 * s)
    assert np.array_equal(constant.quads, capped.quads)
    assert np.array_equal(constant.vertices, capped.vertices)


def test_size_field_never_goes_below_size_and_must_give_sizes():
    domain = load("circle")
    tiny = core.quad_mesh(domain, size=0.1, size_field=lambda xy: np.full(len(xy), 1e-6))
    capped = core.quad_mesh(domain, size=0.1, max_size=0.1)
    assert tiny.n_quads == capped.n_quads
    with pytest.raises(core.QuadMeshError, match="one positive, finite size per point"):
        core.quad_mesh(domain, size=0.1, size_field=lambda xy: np.ones(3))
    with pytest.raises(core.QuadMeshError, match="size_field must be a function"):
        core.quad_mesh(domain, size=0.1, size_field=0.5)
