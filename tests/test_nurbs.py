"""Tests of isofin_fx.nurbs: B-spline/NURBS bases, Bézier extraction, Greville points, quadrature."""

from math import comb

import numpy as np
import pytest

from isofin_fx.nurbs import (bernstein, bezier_extraction, bspline_basis, check_knots, element_basis, elements,
                             find_span, gauss_legendre, greville, nurbs_basis)


def messy_knots(p, rng):
    """Open, non-uniform knot vector on [0, 2] (span ratios up to 3) with interior multiplicities 1, 2, p."""
    gaps = rng.uniform(0.5, 1.5, 6)
    inner = 2.0 * np.cumsum(gaps)[:-1] / gaps.sum()
    mult = [1, min(2, p), 1, p, 1]
    return np.concatenate([np.zeros(p + 1), np.repeat(inner, mult), np.full(p + 1, 2.0)])


def points_off_knots(knots, m, gap, rng):
    """m random parameters at least ``gap`` away from every knot."""
    u = rng.uniform(knots[0], knots[-1], 20 * m)
    keep = np.min(np.abs(u[:, None] - knots[None, :]), axis=1) > gap
    return u[keep][:m]


def dense(knots, p, ders, span):
    """Scatter local basis values (m, k, p + 1) into a dense array (m, k, n)."""
    n = knots.size - p - 1
    out = np.zeros(ders.shape[:2] + (n,))
    idx = span[:, None] - p + np.arange(p + 1)
    np.put_along_axis(out, np.broadcast_to(idx[:, None, :], ders.shape), ders, axis=2)
    return out


@pytest.mark.parametrize("p", range(1, 7))
def test_partition_of_unity(p):
    rng = np.random.default_rng(p)
    knots = messy_knots(p, rng)
    u = np.concatenate([rng.uniform(0, 2, 200), np.unique(knots)])
    _, N = bspline_basis(knots, p, u, nder=2)
    assert np.max(np.abs(N[:, 0].sum(axis=1) - 1.0)) <= 1e-14
    assert np.min(N[:, 0]) >= 0.0
    # derivatives of a partition of unity sum to zero (relative to their own size)
    assert np.max(np.abs(N[:, 1:].sum(axis=2))) <= 1e-12 * np.max(np.abs(N[:, 1:]))

    w = rng.uniform(0.3, 3.0, knots.size - p - 1)
    _, R = nurbs_basis(knots, p, w, u, nder=2)
    assert np.max(np.abs(R[:, 0].sum(axis=1) - 1.0)) <= 1e-14
    assert np.max(np.abs(R[:, 1:].sum(axis=2))) <= 1e-12 * np.max(np.abs(R[:, 1:]))


@pytest.mark.parametrize("p", range(1, 7))
@pytest.mark.parametrize("rational", [False, True])
def test_derivatives_against_central_differences(p, rational):
    rng = np.random.default_rng(10 + p)
    knots = messy_knots(p, rng)
    h = 1e-6
    u = points_off_knots(knots, 50, 3 * h, rng)
    w = rng.uniform(0.3, 3.0, knots.size - p - 1)

    def basis(x):
        span, R = nurbs_basis(knots, p, w, x, nder=3) if rational else bspline_basis(knots, p, x, nder=3)
        return dense(knots, p, R, span)

    exact, plus, minus = basis(u), basis(u + h), basis(u - h)
    for k in range(1, 4):
        fd = (plus[:, k - 1] - minus[:, k - 1]) / (2 * h)
        scale = np.max(np.abs(exact[:, k]))
        if k > p and not rational:
            assert scale == 0.0  # polynomial of degree p: derivative p + 1 vanishes identically
            continue
        assert np.max(np.abs(fd - exact[:, k])) <= 1e-7 * scale


def test_bspline_matches_explicit_quadratic():
    # knots [0,0,0,1,2,2,2] on [0, 1): N0 = (1-u)^2, N1 = 2u - 3u^2/2, N2 = u^2/2
    u = np.linspace(0.0, 0.999, 11)
    span, N = bspline_basis([0, 0, 0, 1, 2, 2, 2], 2, u, nder=1)
    assert np.all(span == 2)
    assert np.max(np.abs(N[:, 0] - np.stack([(1 - u) ** 2, 2 * u - 1.5 * u * u, 0.5 * u * u], axis=1))) <= 1e-15
    assert np.max(np.abs(N[:, 1] - np.stack([-2 * (1 - u), 2 - 3 * u, u], axis=1))) <= 1e-14


def test_find_span():
    knots = [0, 0, 0, 0.25, 0.5, 0.5, 1, 1, 1]
    span = find_span(knots, 2, [0.0, 0.1, 0.25, 0.3, 0.5, 0.7, 1.0])
    assert span.tolist() == [2, 2, 3, 3, 5, 5, 5]
    assert find_span(knots, 2, 0.5).tolist() == [5]
    with pytest.raises(ValueError, match="outside the knot range"):
        find_span(knots, 2, [0.5, 1.0 + 1e-12])
    with pytest.raises(ValueError, match="outside the knot range"):
        find_span(knots, 2, -1e-9)
    # rounding-level excursions (a + (b - a) * 1.0) are clamped onto the range
    assert find_span(knots, 2, [1.0 + 2e-16, -1e-300]).tolist() == [5, 2]
    with pytest.raises(ValueError, match="NaN/inf"):
        find_span(knots, 2, [np.nan])


@pytest.mark.parametrize("p", range(1, 7))
def test_bernstein(p):
    x = np.linspace(0.0, 1.0, 21)
    B = bernstein(p, x, nder=2)
    j = np.arange(p + 1)
    binom = np.array([comb(p, i) for i in j], dtype=float)
    expected = binom * x[:, None] ** j * (1 - x[:, None]) ** (p - j)
    assert np.max(np.abs(B[:, 0] - expected)) <= 1e-15
    # dB_{j,p}/dx = p (B_{j-1,p-1} - B_{j,p-1})
    lower = np.zeros((x.size, p + 2))
    lower[:, 1:-1] = bernstein(p - 1, x)[:, 0] if p > 1 else 1.0
    assert np.max(np.abs(B[:, 1] - p * (lower[:, :-1] - lower[:, 1:]))) <= 1e-13
    assert np.max(np.abs(B[:, 0].sum(axis=1) - 1.0)) <= 1e-15
    if p == 1:
        assert np.all(B[:, 2] == 0.0)


def test_greville_and_linear_precision():
    knots = [0, 0, 0, 1, 2, 3, 3, 3]
    assert np.allclose(greville(knots, 2), [0.0, 0.5, 1.5, 2.5, 3.0], rtol=0, atol=1e-15)
    rng = np.random.default_rng(3)
    for p in range(1, 7):
        knots = messy_knots(p, rng)
        g = greville(knots, p)
        u = rng.uniform(0, 2, 100)
        span, N = bspline_basis(knots, p, u)
        x = np.sum(N[:, 0] * g[span[:, None] - p + np.arange(p + 1)], axis=1)
        assert np.max(np.abs(x - u)) <= 1e-14


def test_elements():
    intervals, first = elements([0, 0, 0, 0.25, 0.5, 0.5, 1, 1, 1], 2)
    assert np.array_equal(intervals, [[0.0, 0.25], [0.25, 0.5], [0.5, 1.0]])
    assert first.tolist() == [0, 1, 3]


def test_bezier_extraction_known_operator():
    # knots [0,0,0,1,2,2,2]: element 1 (u in [0,1]) has N0 = B0, N1 = B1 + B2 / 2, N2 = B2 / 2
    C = bezier_extraction([0, 0, 0, 1, 2, 2, 2], 2)
    assert C.shape == (2, 3, 3)
    assert np.allclose(C[0], [[1, 0, 0], [0, 1, 0.5], [0, 0, 0.5]], rtol=0, atol=1e-15)
    assert np.allclose(C[1], [[0.5, 0, 0], [0.5, 1, 0], [0, 0, 1]], rtol=0, atol=1e-15)


@pytest.mark.parametrize("p", range(1, 7))
@pytest.mark.parametrize("rational", [False, True])
def test_bezier_extraction_reproduces_cox_de_boor(p, rational):
    rng = np.random.default_rng(100 + p)
    knots = messy_knots(p, rng)
    n = knots.size - p - 1
    intervals, first = elements(knots, p)
    C = bezier_extraction(knots, p)
    assert C.shape == (len(first), p + 1, p + 1)
    w = rng.uniform(0.3, 3.0, n) if rational else np.ones(n)
    local = first[:, None] + np.arange(p + 1)

    # interior parent points: values and first/second xi-derivatives
    xhat = rng.uniform(0.01, 0.99, 9)
    R = element_basis(C, w[local], intervals, xhat, nder=2)
    assert R.shape == (len(first), xhat.size, 3, p + 1)
    for e, (a, b) in enumerate(intervals):
        span, ref = nurbs_basis(knots, p, w, a + (b - a) * xhat, nder=2)
        assert np.all(span - p == first[e])
        for k in range(3):
            assert np.max(np.abs(R[e, :, k] - ref[:, k])) <= 1e-13 * max(1.0, np.max(np.abs(ref[:, k])))

    # element end points: values (continuous across knots of multiplicity <= p)
    ends = np.array([0.0, 1.0])
    R = element_basis(C, w[local], intervals, ends, nder=0)
    for e, (a, b) in enumerate(intervals):
        span, ref = nurbs_basis(knots, p, w, [a, b])
        got = np.zeros((2, 1, n))
        got[:, :, first[e]:first[e] + p + 1] = R[e]
        assert np.max(np.abs(got - dense(knots, p, ref, span))) <= 1e-13


def test_gauss_legendre():
    for n in range(1, 9):
        x, w = gauss_legendre(n)
        assert x.shape == w.shape == (n,)
        assert np.all((x > 0) & (x < 1))
        assert abs(w.sum() - 1.0) <= 1e-14
        for k in range(2 * n):
            assert abs(w @ x ** k - 1.0 / (k + 1)) <= 1e-14
    with pytest.raises(ValueError, match="number of Gauss points"):
        gauss_legendre(0)


@pytest.mark.parametrize("knots, degree, n_points, match", [
    ([0, 0, 0, 1, 0.5, 1, 1, 1], 2, None, "not non-decreasing at index 4"),
    ([0, 0, 1, 1, 1], 2, None, "too short"),
    ([0, 0, 0.5, 1, 1, 1], 2, None, "not open: first knot"),
    ([0, 0, 0, 0.5, 1, 1], 2, None, "not open: last knot"),
    ([0, 0, 0, 0, 1, 1, 1], 2, None, "not open: first knot 0.0 has multiplicity 4"),
    ([0, 0, 0, 0.5, 0.5, 0.5, 1, 1, 1], 2, None, "interior knot 0.5 has multiplicity 3 > degree 2"),
    ([0, 0, 0, 0.5, 1, 1, 1], 2, 3, "expected 6 knots for 3 control points of degree 2, got 7"),
    ([0, 0, 0, 1, 1, 1], 2, 2, "at least 3 control points"),
    ([0, 0, np.nan, 1, 1], 1, None, "NaN/inf at index 2"),
    ([0, 0, np.inf, 1, 1], 1, None, "NaN/inf"),
    ([[0, 0, 1, 1]], 1, None, "1-D"),
    ([0, 0, 1, 1], 0, None, "degree must be an integer >= 1"),
    ([0, 0, 1, 1], 1.0, None, "degree must be an integer >= 1"),
    ([0, 0, 1, 1], True, None, "degree must be an integer >= 1"),
])
def test_check_knots_rejects(knots, degree, n_points, match):
    with pytest.raises(ValueError, match=match):
        check_knots(knots, degree, n_points)


def test_check_knots_accepts_and_copies():
    raw = np.array([0, 0, 0.3, 1, 1])
    out = check_knots(raw, 1, 3)
    assert out.dtype == np.float64 and np.array_equal(out, raw)
    out[0] = -1.0
    assert raw[0] == 0.0


def test_basis_rejects_bad_weights_and_shapes():
    knots = [0, 0, 0, 0.5, 1, 1, 1]
    with pytest.raises(ValueError, match="weights must be > 0"):
        nurbs_basis(knots, 2, [1, 1, 0, 1], 0.2)
    with pytest.raises(ValueError, match="weights contain NaN/inf"):
        nurbs_basis(knots, 2, [1, 1, np.nan, 1], 0.2)
    with pytest.raises(ValueError, match=r"expected weights of shape \(4,\), got \(3,\)"):
        nurbs_basis(knots, 2, [1, 1, 1], 0.2)
    with pytest.raises(ValueError, match="nder must be an integer >= 0"):
        bspline_basis(knots, 2, 0.2, nder=-1)
    C = bezier_extraction(knots, 2)
    intervals, _ = elements(knots, 2)
    with pytest.raises(ValueError, match=r"expected weights of shape \(2, 3\)"):
        element_basis(C, np.ones((2, 2)), intervals, [0.5])
    with pytest.raises(ValueError, match="b > a"):
        element_basis(C, np.ones((2, 3)), intervals[:, ::-1], [0.5])
    with pytest.raises(ValueError, match="outside the knot range"):
        element_basis(C, np.ones((2, 3)), intervals, [1.5])
