"""Tests of isofin_fx.curves: the Curve type, evaluation, exact refinement and the constructors."""

import numpy as np
import pytest

from isofin_fx.curves import (Curve, circular_arc, elevate_degree, evaluate, helix, insert_knot, insert_knots,
                              interpolate, junction_arc, line, refine)

U = np.linspace(0.0, 1.0, 1000)


def random_curve(p, rational, seed):
    """Non-uniform 3-D curve of degree p on [0, 1]; for p >= 2 with a double and a p-fold interior knot."""
    rng = np.random.default_rng(seed)
    interior = [0.15, 0.4] + [0.4] * (p >= 2) + [0.7] * p + [0.85]
    knots = np.concatenate([np.zeros(p + 1), interior, np.ones(p + 1)])
    n = knots.size - p - 1
    weights = rng.uniform(0.3, 3.0, n) if rational else None
    return Curve(p, knots, rng.uniform(-1.0, 1.0, (n, 3)), weights)


def max_distance(a, b, nder=0):
    """Max |d^k x/du^k (a) - d^k x/du^k (b)| over U for k = 0..nder."""
    return np.max(np.linalg.norm(evaluate(a, U, nder) - evaluate(b, U, nder), axis=2), axis=0)


def unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


# --- Curve ---------------------------------------------------------------------------------------------

def test_curve_pads_2d_and_is_read_only():
    c = Curve(1, [0, 0, 1, 1], [[0, 0], [1, 2]], [1, 2])
    assert c.points.shape == (2, 3) and c.points.dtype == np.float64
    assert np.array_equal(c.points, [[0, 0, 0], [1, 2, 0]])
    assert c.n_points == 2 and c.n_elements == 1
    for array in (c.points, c.knots, c.weights):
        with pytest.raises(ValueError, match="read-only"):
            array[0] = 5.0
    assert np.array_equal(Curve(1, [0, 0, 1, 1], [[0, 0], [1, 2]]).weights, [1.0, 1.0])


def test_curve_copies_input():
    points = np.zeros((3, 3))
    c = Curve(2, [0, 0, 0, 1, 1, 1], points)
    points[0, 0] = 7.0
    assert c.points[0, 0] == 0.0
    assert random_curve(3, False, 0).n_elements == 5


@pytest.mark.parametrize("kwargs, match", [
    (dict(points=[[0, 0, 0], [1, np.nan, 0], [2, 0, 0]]), "control points contain NaN/inf"),
    (dict(points=[[0, 0, 0], [1, 0, np.inf], [2, 0, 0]]), "control points contain NaN/inf"),
    (dict(points=np.zeros((3, 4))), r"shape \(k, 3\) or \(k, 2\)"),
    (dict(points=np.zeros(3)), r"shape \(n, 3\) or \(n, 2\)"),
    (dict(weights=[1, 0, 1]), "weights must be > 0"),
    (dict(weights=[1, -2, 1]), "weights must be > 0"),
    (dict(weights=[1, np.nan, 1]), "weights contain NaN/inf"),
    (dict(weights=[1, 1]), r"expected weights of shape \(3,\), got \(2,\)"),
    (dict(knots=[0, 0, 0, 0.5, 1, 1, 1]), "expected 6 knots for 3 control points of degree 2, got 7"),
    (dict(knots=[0, 0, 1, 0, 1, 1]), "not non-decreasing at index 3"),
    (dict(knots=[0, 0, 0.5, 1, 1, 1]), "not open"),
    (dict(degree=0), "degree must be an integer >= 1"),
])
def test_curve_rejects(kwargs, match):
    args = dict(degree=2, knots=[0, 0, 0, 1, 1, 1], points=np.eye(3), weights=[1, 1, 1])
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        Curve(**args)


# --- evaluation ----------------------------------------------------------------------------------------

def test_evaluate_quarter_circle_exact():
    # classic rational quadratic quarter circle, weights (1, 1/sqrt 2, 1)
    c = Curve(2, [0, 0, 0, 1, 1, 1], [[1, 0], [1, 1], [0, 1]], [1, np.sqrt(0.5), 1])
    x = evaluate(c, U, 2)
    assert x.shape == (U.size, 3, 3)
    assert np.max(np.abs(np.linalg.norm(x[:, 0], axis=1) - 1.0)) <= 1e-15
    assert np.max(np.abs(np.sum(x[:, 0] * x[:, 1], axis=1))) <= 1e-14  # tangent perpendicular to radius
    # x'(0) = 2 w1 / w0 (P1 - P0) = sqrt(2) (0, 1, 0)
    assert np.max(np.abs(x[0, 1] - [0, np.sqrt(2), 0])) <= 1e-15


@pytest.mark.parametrize("rational", [False, True])
def test_evaluate_derivatives_against_central_differences(rational):
    c = random_curve(4, rational, 1)
    h = 1e-6
    rng = np.random.default_rng(2)
    u = rng.uniform(0.0, 1.0, 400)
    u = u[np.min(np.abs(u[:, None] - c.knots[None, :]), axis=1) > 3 * h][:100]
    x, xp, xm = evaluate(c, u, 3), evaluate(c, u + h, 3), evaluate(c, u - h, 3)
    for k in range(1, 4):
        fd = (xp[:, k - 1] - xm[:, k - 1]) / (2 * h)
        assert np.max(np.abs(fd - x[:, k])) <= 1e-7 * np.max(np.abs(x[:, k]))


# --- refinement ----------------------------------------------------------------------------------------

@pytest.mark.parametrize("rational", [False, True])
@pytest.mark.parametrize("p", [1, 2, 3, 5])
def test_knot_insertion_keeps_curve(p, rational):
    c = random_curve(p, rational, 10 + p)
    # a new knot once and p times, the single knot 0.15 and the double knot 0.4 up to multiplicity p
    cases = [(0.3, 1), (0.3, p)] + [(0.15, p - 1)] * (p > 1) + [(0.4, p - 2)] * (p > 2)
    for u, times in cases:
        d = insert_knot(c, u, times)
        assert d.n_points == c.n_points + times
        assert np.count_nonzero(d.knots == u) == np.count_nonzero(c.knots == u) + times
        assert max_distance(c, d)[0] <= 1e-12
    new = [0.05, 0.6, 0.95] + [0.6] * (p > 1)
    d = insert_knots(c, new)
    assert d.n_points == c.n_points + len(new) and d.n_elements == c.n_elements + 3
    assert max_distance(c, d)[0] <= 1e-12


def test_knot_insertion_rejects():
    c = random_curve(3, True, 0)  # 0.7 already has multiplicity 3
    with pytest.raises(ValueError, match="multiplicity to 4 > degree 3"):
        insert_knot(c, 0.7)
    with pytest.raises(ValueError, match="multiplicity to 4 > degree 3"):
        insert_knot(c, 0.5, 4)
    with pytest.raises(ValueError, match="strictly inside"):
        insert_knot(c, 1.0)
    with pytest.raises(ValueError, match="strictly inside"):
        insert_knot(c, -0.1)
    with pytest.raises(ValueError, match="times must be an integer >= 1"):
        insert_knot(c, 0.5, 0)
    with pytest.raises(ValueError, match="single knot value"):
        insert_knot(c, [0.5, 0.6])


@pytest.mark.parametrize("rational", [False, True])
def test_refine_keeps_curve(rational):
    c = random_curve(3, rational, 3)
    for n_sub in (1, 2, 5):
        d = refine(c, n_sub)
        assert d.n_elements == n_sub * c.n_elements
        assert d.n_points == c.n_points + (n_sub - 1) * c.n_elements
        assert max_distance(c, d)[0] <= 1e-12
    # the new knots split each span equally: [0.4, 0.7] -> 0.5, 0.6
    assert np.allclose(np.unique(refine(c, 3).knots)[6:10], [0.4, 0.5, 0.6, 0.7], rtol=0, atol=1e-15)


@pytest.mark.parametrize("rational", [False, True])
@pytest.mark.parametrize("p, times", [(1, 1), (1, 3), (2, 1), (3, 2), (4, 1), (5, 3)])
def test_degree_elevation_keeps_curve_and_continuity(p, times, rational):
    c = random_curve(p, rational, 20 + p)
    d = elevate_degree(c, times)
    assert d.degree == p + times
    values, counts = np.unique(c.knots, return_counts=True)
    new_values, new_counts = np.unique(d.knots, return_counts=True)
    assert np.array_equal(values, new_values)
    assert np.array_equal(new_counts, counts + times)
    assert d.n_points == c.n_points + times * c.n_elements
    dist = max_distance(c, d, nder=1)
    assert dist[0] <= 1e-12
    # same parametrisation, so the derivative agrees too (relative to its size)
    assert dist[1] <= 1e-11 * np.max(np.abs(evaluate(c, U, 1)[:, 1]))


def test_degree_elevation_with_very_uneven_spans():
    # spans from 1.6e-4 to 0.12: the elevated control points must not pick up amplified rounding
    rng = np.random.default_rng(0)
    knots = np.concatenate([np.zeros(4), np.sort(rng.random(30)), np.ones(4)])
    c = Curve(3, knots, rng.random((34, 3)), rng.uniform(0.2, 5.0, 34))
    assert np.min(np.diff(np.unique(knots))) < 2e-4
    for times in (1, 4):
        assert max_distance(c, elevate_degree(c, times))[0] <= 1e-13


def test_degree_elevation_of_bezier_matches_formula():
    # quadratic -> cubic Bézier: Q1 = (P0 + 2 P1) / 3, Q2 = (2 P1 + P2) / 3
    P = np.array([[0.0, 0, 0], [1, 2, 0], [3, 0, 1]])
    d = elevate_degree(Curve(2, [0, 0, 0, 1, 1, 1], P))
    expected = [P[0], (P[0] + 2 * P[1]) / 3, (2 * P[1] + P[2]) / 3, P[2]]
    assert np.max(np.abs(d.points - expected)) <= 1e-15
    assert np.max(np.abs(d.weights - 1.0)) <= 1e-15


# --- constructors --------------------------------------------------------------------------------------

@pytest.mark.parametrize("degree", [1, 2, 3, 4])
@pytest.mark.parametrize("n_elements", [1, 3])
def test_line(degree, n_elements):
    a, b = np.array([1.0, -2.0, 0.5]), np.array([-3.0, 4.0, 2.0])
    c = line(a, b, degree, n_elements)
    assert c.degree == degree and c.n_elements == n_elements
    x = evaluate(c, U, 2)
    assert np.max(np.abs(x[:, 0] - (a + U[:, None] * (b - a)))) <= 1e-14
    assert np.max(np.abs(np.linalg.norm(x[:, 1], axis=1) - np.linalg.norm(b - a))) <= 1e-13
    assert np.max(np.abs(x[:, 2])) <= 1e-11
    assert np.array_equal(np.unique(c.knots), np.linspace(0, 1, n_elements + 1))
    with pytest.raises(ValueError, match="coincide"):
        line(a, a)
    assert np.array_equal(line([0, 0], [1, 1]).points, [[0, 0, 0], [1, 1, 0]])


@pytest.mark.parametrize("degree", [2, 3, 4, 5, 6])
@pytest.mark.parametrize("n_elements", [1, 2, 7])
def test_circular_arc_exact(degree, n_elements):
    center, r = np.array([1.0, -2.0, 0.5]), 2.5
    normal = np.array([1.0, 2.0, 2.0]) / 3.0
    x_axis = unit(np.cross(normal, [1.0, 0.0, 0.0]))
    e2 = np.cross(normal, x_axis)
    for start, end in [(0.3, 2.9), (1.0, -1.5), (-0.2, 0.1)]:
        c = circular_arc(center, r, start, end, degree, n_elements, normal=normal * 3, x_axis=x_axis)
        assert c.degree == degree and c.n_elements == n_elements
        assert np.allclose(np.unique(c.knots), np.linspace(0, 1, n_elements + 1), rtol=0, atol=1e-15)
        x = evaluate(c, U, 1)
        rel = x[:, 0] - center
        assert np.max(np.abs(np.linalg.norm(rel, axis=1) - r)) <= 1e-13 * r
        assert np.max(np.abs(rel @ normal)) <= 1e-13 * r  # planar
        # end points and end tangents (counter-clockwise about normal for a positive sweep)
        s = np.sign(end - start)
        for u_end, angle in ((0, start), (-1, end)):
            radial = np.cos(angle) * x_axis + np.sin(angle) * e2
            tangent = -np.sin(angle) * x_axis + np.cos(angle) * e2
            assert np.max(np.abs(x[u_end, 0] - (center + r * radial))) <= 1e-13 * r
            assert np.max(np.abs(unit(x[u_end, 1]) - s * tangent)) <= 1e-13
        # the angle advances monotonically from start to end
        angle = np.unwrap(np.arctan2(rel @ e2, rel @ x_axis))
        assert np.all(s * np.diff(angle) > 0)
        assert abs(angle[-1] - angle[0] - (end - start)) <= 1e-13


def test_circular_arc_rejects():
    with pytest.raises(ValueError, match=r"0 < \|sweep\| <= 2 pi"):
        circular_arc([0, 0, 0], 1.0, 0.0, 2 * np.pi + 1e-9)
    with pytest.raises(ValueError, match=r"0 < \|sweep\| <= 2 pi"):
        circular_arc([0, 0, 0], 1.0, 0.0, -7.0)
    with pytest.raises(ValueError, match=r"0 < \|sweep\| <= 2 pi"):
        circular_arc([0, 0, 0], 1.0, 1.0, 1.0)
    with pytest.raises(ValueError, match="n_elements must be >= 2"):  # pi and more: segments of <= 120°
        circular_arc([0, 0, 0], 1.0, 0.0, np.pi)
    with pytest.raises(ValueError, match="radius must be finite and > 0"):
        circular_arc([0, 0, 0], 0.0, 0.0, 1.0)
    with pytest.raises(ValueError, match="perpendicular"):
        circular_arc([0, 0, 0], 1.0, 0.0, 1.0, x_axis=(1, 0, 1))
    with pytest.raises(ValueError, match="degree must be an integer >= 2"):
        circular_arc([0, 0, 0], 1.0, 0.0, 1.0, degree=1)
    with pytest.raises(ValueError, match="center coordinates contain NaN/inf"):
        circular_arc([0, np.nan, 0], 1.0, 0.0, 1.0)


def test_junction_arc_random_3d():
    rng = np.random.default_rng(7)
    for _ in range(20):
        J = rng.uniform(-1, 1, 3)
        dA, dB = unit(rng.normal(size=3)), unit(rng.normal(size=3))
        L = rng.uniform(0.1, 2.0)
        A, B = J + L * dA, J + L * dB
        alpha = np.arccos(np.clip(dA @ dB, -1, 1))
        w = np.sin(alpha / 2)
        c = junction_arc(A, J, B)
        assert np.array_equal(c.knots, [0, 0, 0, 0.5, 1, 1, 1])
        assert np.max(np.abs(c.points - [A, (A + w * J) / (1 + w), (w * J + B) / (1 + w), B])) <= 1e-14
        assert np.max(np.abs(c.weights - [1, (1 + w) / 2, (1 + w) / 2, 1])) <= 1e-14
        radius = L * np.tan(alpha / 2)
        center = J + L / np.cos(alpha / 2) * unit(dA + dB)
        x = evaluate(c, U, 1)
        assert np.max(np.abs(np.linalg.norm(x[:, 0] - center, axis=1) - radius)) <= 1e-12 * max(1, radius)
        assert np.max(np.abs(x[[0, -1], 0] - [A, B])) <= 1e-15
        assert np.max(np.abs(unit(x[0, 1]) - (-dA))) <= 1e-13  # leaves A along A -> J
        assert np.max(np.abs(unit(x[-1, 1]) - dB)) <= 1e-13  # reaches B along J -> B


def test_junction_arc_straight_and_rejects():
    c = junction_arc([0, 0, 0], [1, 0, 0], [2, 0, 0])  # alpha = pi: the straight segment
    x = evaluate(c, U)[:, 0]
    assert np.max(np.abs(x[:, 1:])) == 0.0 and np.all(np.diff(x[:, 0]) > 0)
    with pytest.raises(ValueError, match="equal length"):
        junction_arc([1, 0, 0], [0, 0, 0], [0, 1 + 1e-6, 0])
    with pytest.raises(ValueError, match="coincides with J"):
        junction_arc([0, 0, 0], [0, 0, 0], [0, 0, 0])
    with pytest.raises(ValueError, match="same ray"):
        junction_arc([1, 1, 0], [0, 0, 0], [1, 1, 0])
    with pytest.raises(ValueError, match="junction points contain NaN/inf"):
        junction_arc([1, np.nan, 0], [0, 0, 0], [0, 1, 0])


@pytest.mark.parametrize("params", ["chord", "uniform"])
@pytest.mark.parametrize("degree", [1, 2, 3, 4, 5])
def test_interpolate_through_points(degree, params):
    rng = np.random.default_rng(degree)
    Q = np.cumsum(rng.uniform(-1, 1, (12, 3)), axis=0)
    c = interpolate(Q, degree, params=params)
    assert c.degree == degree and c.n_points == len(Q)
    d = np.linalg.norm(np.diff(Q, axis=0), axis=1)
    ubar = np.concatenate([[0], np.cumsum(d)]) / d.sum() if params == "chord" else np.linspace(0, 1, len(Q))
    assert np.max(np.abs(evaluate(c, ubar)[:, 0] - Q)) <= 1e-12
    # minimal point count: a single Bézier segment
    c = interpolate(Q[:degree + 1], degree, params=params)
    assert c.n_elements == 1 and np.max(np.abs(evaluate(c, [0, 1])[:, 0] - Q[[0, degree]])) <= 1e-12


@pytest.mark.parametrize("degree", [2, 3, 4, 5])
@pytest.mark.parametrize("extra", [0, 1, 6])
def test_interpolate_end_derivatives(degree, extra):
    n = max(2, degree - 1) + extra  # extra = 0: the fewest points allowed
    rng = np.random.default_rng(10 * degree + n)
    Q = np.cumsum(rng.uniform(-1, 1, (n, 3)), axis=0)
    D = rng.uniform(-2, 2, (2, 3))
    c = interpolate(Q, degree, end_derivatives=D)
    assert c.n_points == n + 2
    d = np.linalg.norm(np.diff(Q, axis=0), axis=1)
    ubar = np.concatenate([[0], np.cumsum(d)]) / d.sum()
    x = evaluate(c, ubar, 1)
    assert np.max(np.abs(x[:, 0] - Q)) <= 1e-12
    assert np.max(np.abs(x[[0, -1], 1] - D)) <= 1e-12 * np.max(np.abs(D))


def test_interpolate_reproduces_polynomial():
    # a cubic sampled at uniform parameters lies in the interpolation space, so it is reproduced exactly
    def cubic(t):
        return np.stack([1 + t - 2 * t ** 3, t ** 2, 3 * t - t ** 3], axis=1)

    t = np.linspace(0, 1, 9)
    c = interpolate(cubic(t), 3, params="uniform")
    assert np.max(np.abs(evaluate(c, U)[:, 0] - cubic(U))) <= 1e-13
    c = interpolate(cubic(t), 3, end_derivatives=[[1, 0, 3], [-5, 2, 0]], params="uniform")
    assert np.max(np.abs(evaluate(c, U)[:, 0] - cubic(U))) <= 1e-13


def test_interpolate_rejects():
    Q = np.arange(12.0).reshape(4, 3)
    with pytest.raises(ValueError, match="at least 5 points"):
        interpolate(Q, 4)
    with pytest.raises(ValueError, match="consecutive points 1 and 2 coincide"):
        interpolate(Q[[0, 1, 1, 2]], 2)
    with pytest.raises(ValueError, match="params must be 'chord' or 'uniform'"):
        interpolate(Q, 2, params="centripetal")
    with pytest.raises(ValueError, match="end derivatives needs degree >= 2"):
        interpolate(Q, 1, end_derivatives=[[1, 0, 0], [1, 0, 0]])
    with pytest.raises(ValueError, match=r"two vectors \(D0, Dn\)"):
        interpolate(Q, 2, end_derivatives=[[1, 0, 0]])
    with pytest.raises(ValueError, match="points contain NaN/inf"):
        interpolate(np.where(Q == 4.0, np.inf, Q), 2)


@pytest.mark.parametrize("turns, n_elements", [(1.0, 16), (2.5, 40)])
def test_helix_is_close(turns, n_elements):
    radius, pitch = 1.5, 0.8
    c = helix(radius, pitch, turns, degree=5, n_elements=n_elements)
    assert c.degree == 5 and c.n_elements == n_elements
    x = evaluate(c, U)[:, 0]
    # independent measure of the geometric error: distance from the cylinder and from the helical surface
    angle = np.unwrap(np.arctan2(x[:, 1], x[:, 0]))
    assert np.max(np.abs(np.hypot(x[:, 0], x[:, 1]) - radius)) <= 1e-5 * radius
    assert np.max(np.abs(x[:, 2] - pitch * angle / (2 * np.pi))) <= 1e-5 * radius
    T = 2 * np.pi * turns
    assert np.max(np.abs(x[[0, -1]] - [[radius, 0, 0], [radius * np.cos(T), radius * np.sin(T), pitch * turns]])) \
        <= 1e-13
    assert abs(angle[-1] - T) <= 1e-12
