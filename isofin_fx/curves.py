"""NURBS curves in 3-D: the data structure, evaluation, exact refinement and constructors.

A :class:`Curve` is ``x(u) = sum_i R_i(u) P_i`` with the rational basis ``R_i = w_i N_i / sum_j w_j N_j`` of an
open knot vector.  Coordinates are in the caller's length unit; the parameter ``u`` is dimensionless and
spans ``[knots[p], knots[n]]`` (``[0, 1]`` for every constructor here).  Refinement (knot insertion, degree
elevation) works on the homogeneous control points ``(w P, w)`` and never changes the curve or its
parametrisation.  A curve's ``smooth_knots`` (C⁰ knots where the geometry is C¹, e.g. the joints of a circular
arc of 180° or more) make its analysis basis C¹ by extraction: the model's nodes are ``node_points`` and
the basis on them is :func:`node_basis`.
"""

from dataclasses import dataclass
from math import comb
from typing import Optional

import numpy as np
from scipy.linalg import solve_banded

from .nurbs import (_as_points, _check_int, _check_weights, bezier_extraction, bspline_basis, check_knots,
                    elements, find_span, greville, nurbs_basis, reduced_elements, smooth_extraction)

__all__ = [
    "Curve",
    "evaluate",
    "node_basis",
    "insert_knot",
    "insert_knots",
    "refine",
    "elevate_degree",
    "line",
    "circular_arc",
    "junction_arc",
    "interpolate",
    "helix",
]


def _as_coordinates(x, name):
    """Points (k, 2) or (k, 3) (a single point (2,) or (3,) gives k = 1) as a finite float64 array (k, 3)."""
    x = np.array(x, dtype=np.float64)
    single = x.ndim == 1
    x = np.atleast_2d(x)
    if x.ndim != 2 or x.shape[1] not in (2, 3):
        raise ValueError(f"{name} must have shape (k, 3) or (k, 2), got {x.shape}")
    if not np.all(np.isfinite(x)):
        raise ValueError(f"{name} contain NaN/inf")
    if x.shape[1] == 2:
        x = np.hstack([x, np.zeros((x.shape[0], 1))])
    return x[0] if single else x


def _readonly(a):
    a.flags.writeable = False
    return a


@dataclass(frozen=True, eq=False)
class Curve:
    """A NURBS curve in 3-D.

    Attributes
    ----------
    degree : int
        Polynomial degree ``p >= 1``.
    knots : ndarray (n + p + 1,)
        Open knot vector (dimensionless parameter).
    points : ndarray (n, 3)
        Control points (length unit); ``(n, 2)`` input is padded with ``z = 0``.
    weights : ndarray (n,)
        Control point weights (> 0); ``None`` means all ones (a polynomial B-spline).
    smooth_knots : ndarray (k,)
        Interior knots of multiplicity ``p`` (C⁰ joints of the NURBS) at which the *analysis* basis is made
        C¹ by extraction (:func:`~isofin_fx.nurbs.smooth_extraction`): the control point at each joint is
        then no degree of freedom but the combination of its two neighbours that makes every field C¹
        (``R̃ = R Z``).  The geometry must already be C¹ there (checked, 1e-9 of the neighbours' distance).
        ``None``: none (the basis is the NURBS basis).  :func:`circular_arc` sets them for |sweep| >= π.

    All arrays are stored as read-only float64 copies.  Instances compare by identity.  The model's nodes
    of a curve are its control points ``points[node_indices]`` (all of them without smooth knots).
    """

    degree: int
    knots: np.ndarray
    points: np.ndarray
    weights: Optional[np.ndarray] = None
    smooth_knots: Optional[np.ndarray] = None

    def __post_init__(self):
        points = _as_coordinates(self.points, "control points")
        if points.ndim != 2:
            raise ValueError(f"control points must have shape (n, 3) or (n, 2), got {np.shape(self.points)}")
        n = points.shape[0]
        knots = check_knots(self.knots, self.degree, n)
        weights = np.ones(n) if self.weights is None else np.array(_check_weights(self.weights, (n,)))
        object.__setattr__(self, "degree", int(self.degree))
        object.__setattr__(self, "knots", _readonly(knots))
        object.__setattr__(self, "points", _readonly(points))
        object.__setattr__(self, "weights", _readonly(weights))
        smooth = np.sort(np.array([] if self.smooth_knots is None else self.smooth_knots, dtype=np.float64).ravel())
        kept, Z, local, T = np.arange(n), None, None, None
        if smooth.size:
            kept, Z = smooth_extraction(knots, self.degree, weights, smooth)
            # the geometry must be C1 at the joints: the reduced control points reproduce it
            gap = np.linalg.norm(points - Z @ points[kept], axis=1)
            j = np.setdiff1d(np.arange(n), kept)
            scale = np.linalg.norm(points[j + 1] - points[j - 1], axis=1)
            bad = np.flatnonzero(gap[j] > 1e-9 * scale)
            if bad.size:
                k = bad[0]
                raise ValueError(f"the curve is not C1 at smooth knot {float(smooth[k])!r}: control point {j[k]} "
                                 f"is {gap[j[k]]:.3e} off the C1 combination of its neighbours")
            _, first = elements(knots, self.degree)
            local, T = reduced_elements(first, self.degree, Z)
        object.__setattr__(self, "smooth_knots", _readonly(smooth))
        object.__setattr__(self, "_kept", _readonly(kept))
        object.__setattr__(self, "_Z", Z)
        object.__setattr__(self, "_reduced", (local, T))

    @property
    def n_points(self):
        """Number of control points ``n``."""
        return self.points.shape[0]

    @property
    def n_nodes(self):
        """Number of analysis control points (model nodes): ``n_points`` minus the smooth knots."""
        return self._kept.size

    @property
    def node_indices(self):
        """Indices (n_nodes,) of the control points that are model nodes, increasing."""
        return self._kept

    @property
    def node_points(self):
        """The control points that are model nodes, (n_nodes, 3)."""
        return self.points[self._kept]

    @property
    def node_matrix(self):
        """``Z`` (n_points, n_nodes): full control values from nodal ones (None without smooth knots)."""
        return self._Z

    def with_node_points(self, nodes):
        """The curve with node positions ``nodes`` (n_nodes, 3) (e.g. a deformed state ``X + U`` of a patch's
        nodes): same knots, weights and smooth knots; the joint control points follow (``Z nodes``)."""
        P = _as_coordinates(nodes, "node points")
        if P.shape != (self.n_nodes, 3):
            raise ValueError(f"expected {self.n_nodes} node points, got shape {np.shape(nodes)}")
        return Curve(self.degree, self.knots, P if self._Z is None else self._Z @ P, self.weights, self.smooth_knots)

    def element_nodes(self):
        """Per element (:func:`~isofin_fx.nurbs.elements`): the nodes active on it (n_el, p + 1), indices
        into ``node_points``, and ``T`` (n_el, p + 1, p + 1) with ``R̃_e = R_e T_e`` (None without smooth
        knots: then the nodes are ``first + arange(p + 1)`` and ``T`` the identity)."""
        return self._reduced

    @property
    def n_elements(self):
        """Number of non-empty knot spans."""
        return np.unique(self.knots).size - 1


def _homogeneous(curve):
    """Homogeneous control points ``(w P, w)``, ndarray (n, 4)."""
    return np.hstack([curve.points * curve.weights[:, None], curve.weights[:, None]])


def _from_homogeneous(degree, knots, Pw, smooth_knots=None):
    """Curve from homogeneous control points ``Pw`` (n, 4)."""
    return Curve(degree, knots, Pw[:, :3] / Pw[:, 3:], Pw[:, 3], smooth_knots)


def evaluate(curve, u, nder=0):
    """Position and parameter derivatives of a curve.

    Parameters
    ----------
    curve : Curve
    u : float or array_like (m,)
        Parameter values in the curve's domain.
    nder : int
        Highest derivative order (exact rational derivatives of any order).

    Returns
    -------
    x : ndarray (m, nder + 1, 3)
        ``x[:, k]`` is ``d^k x / du^k`` (length unit).
    """
    p = curve.degree
    span, R = nurbs_basis(curve.knots, p, curve.weights, u, nder)
    local = curve.points[span[:, None] - p + np.arange(p + 1)]
    return np.einsum("mkj,mjd->mkd", R, local)


def node_basis(curve, u, nder=0):
    """The analysis basis at parameters ``u`` on the curve's nodes (:attr:`Curve.node_points`).

    Returns ``idx`` (m, p + 1), node indices, and ``R`` (m, nder + 1, p + 1), ``R[:, k, j]`` the k-th
    derivative of the basis function of node ``idx[:, j]``: the NURBS basis (``idx = span - p + j``), or
    with smooth knots the reduced basis ``R Z``.
    """
    p = curve.degree
    span, R = nurbs_basis(curve.knots, p, curve.weights, u, nder)
    idx = span[:, None] - p + np.arange(p + 1)
    local, T = curve.element_nodes()
    if T is None:
        return idx, R
    _, first = elements(curve.knots, p)
    e = np.searchsorted(first, span - p)
    return local[e], np.einsum("mkj,mjl->mkl", R, T[e])


def insert_knot(curve, u, times=1):
    """Insert the knot ``u`` ``times`` times (Boehm's algorithm, Piegl & Tiller A5.1, homogeneous form).

    The curve and its parametrisation are unchanged (and so are its smooth knots).  Raises ValueError if
    ``u`` is outside the open parameter interval or its multiplicity would exceed the degree.
    """
    p, U = curve.degree, curve.knots
    r = _check_int(times, "times", 1)
    if np.ndim(u) != 0:
        raise ValueError("insert_knot takes a single knot value; use insert_knots for several")
    u = float(_as_points(u)[0])
    if not U[p] < u < U[-p - 1]:
        raise ValueError(f"knot {u!r} must lie strictly inside the parameter range ({float(U[p])!r}, {float(U[-p - 1])!r})")
    k = int(find_span(U, p, u)[0])
    s = int(np.count_nonzero(U == u))
    if s + r > p:
        raise ValueError(f"inserting knot {u!r} {r} time(s) would raise its multiplicity to {s + r} "
                         f"> degree {p}")
    Pw = _homogeneous(curve)
    n = Pw.shape[0]
    Q = np.empty((n + r, 4))
    Q[:k - p + 1] = Pw[:k - p + 1]
    Q[k - s + r:] = Pw[k - s:]
    Rw = Pw[k - p:k - s + 1].copy()
    for j in range(1, r + 1):
        L = k - p + j
        i = np.arange(p - j - s + 1)
        alpha = ((u - U[L + i]) / (U[i + k + 1] - U[L + i]))[:, None]
        Rw[:p - j - s + 1] = alpha * Rw[1:p - j - s + 2] + (1.0 - alpha) * Rw[:p - j - s + 1]
        Q[L] = Rw[0]
        Q[k + r - j - s] = Rw[p - j - s]
    L = k - p + r
    Q[L + 1:k - s] = Rw[1:k - s - L]
    return _from_homogeneous(p, np.concatenate([U[:k + 1], np.full(r, u), U[k + 1:]]), Q, curve.smooth_knots)


def insert_knots(curve, new_knots):
    """Insert every value of ``new_knots`` (array_like (k,), repeats allowed) into the knot vector."""
    values, counts = np.unique(_as_points(new_knots, "new knots"), return_counts=True)
    for value, count in zip(values, counts):
        curve = insert_knot(curve, value, count)
    return curve


def refine(curve, n_sub):
    """Split every non-empty knot span into ``n_sub`` equal parameter spans (single new knots)."""
    n_sub = _check_int(n_sub, "n_sub", 1)
    intervals, _ = elements(curve.knots, curve.degree)
    t = np.arange(1, n_sub) / n_sub
    new = (intervals[:, :1] + (intervals[:, 1:] - intervals[:, :1]) * t).ravel()
    return insert_knots(curve, new)


def _bezier_elevation(p, t):
    """Matrix E (p + t + 1, p + 1) mapping degree-p Bézier control points to degree p + t ones."""
    E = np.zeros((p + t + 1, p + 1))
    for i in range(p + t + 1):
        for j in range(max(0, i - t), min(p, i) + 1):
            E[i, j] = comb(p, j) * comb(t, i - j) / comb(p + t, i)
    return E


def elevate_degree(curve, times=1):
    """Exact degree elevation ``p -> p + times`` (homogeneous coordinates).

    Algorithm: decompose into Bézier segments with the extraction operators ``C_e`` (``b_e = C_e^T P_e``),
    elevate each segment by the Bernstein elevation formula, and recover the control points of the
    elevated spline (every distinct knot's multiplicity grows by ``times``, so the continuity at interior
    knots is kept) by inverting the new extraction operators: ``P'_e = C'_e^{-T} b'_e``.  Every element
    gives the same shared control points in exact arithmetic; each control point is taken from the longest
    element in its support, where the inversion is best conditioned (an element much shorter than its
    neighbours amplifies rounding by roughly ``(neighbour / element length)^(p + times)``).  The curve and
    its parametrisation are unchanged; smooth knots stay smooth knots (multiplicity ``p + times``).
    """
    t = _check_int(times, "times", 1)
    p, U = curve.degree, curve.knots
    values, counts = np.unique(U, return_counts=True)
    U_new = np.repeat(values, counts + t)
    q = p + t

    _, first = elements(U, p)
    Pw = _homogeneous(curve)
    bez = np.einsum("eij,eid->ejd", bezier_extraction(U, p), Pw[first[:, None] + np.arange(p + 1)])
    bez = np.einsum("ij,ejd->eid", _bezier_elevation(p, t), bez)

    intervals, first_new = elements(U_new, q)
    local = np.linalg.solve(np.transpose(bezier_extraction(U_new, q), (0, 2, 1)), bez).reshape(-1, 4)
    idx = (first_new[:, None] + np.arange(q + 1)).ravel()
    length = np.repeat(intervals[:, 1] - intervals[:, 0], q + 1)
    order = np.lexsort((-length, idx))  # by control point, longest element first
    _, best = np.unique(idx[order], return_index=True)
    return _from_homogeneous(q, U_new, local[order[best]], curve.smooth_knots)


def line(a, b, degree=1, n_elements=1):
    """Straight segment from ``a`` to ``b`` (points (3,) or (2,)) as a B-spline on ``u in [0, 1]``.

    Uniform knots with ``n_elements`` spans; the control points sit at the Greville abscissae, so
    ``x(u) = a + u (b - a)`` and ``|x'(u)| = |b - a|`` exactly.
    """
    a, b = _as_coordinates(a, "end points"), _as_coordinates(b, "end points")
    if a.ndim != 1 or b.ndim != 1:
        raise ValueError("line end points must be single points of shape (3,) or (2,)")
    if np.array_equal(a, b):
        raise ValueError("line end points coincide")
    p = _check_int(degree, "degree", 1)
    n_el = _check_int(n_elements, "n_elements", 1)
    knots = np.concatenate([np.zeros(p), np.linspace(0.0, 1.0, n_el + 1), np.ones(p)])
    return Curve(p, knots, a + greville(knots, p)[:, None] * (b - a))


def _unit(v, name):
    """``v / |v|`` for a finite non-zero 3-vector."""
    v = np.asarray(v, dtype=np.float64)
    norm = np.linalg.norm(v)
    if v.shape != (3,) or not np.isfinite(norm) or norm == 0.0:
        raise ValueError(f"{name} must be a finite non-zero 3-vector, got {v!r}")
    return v / norm


def circular_arc(center, radius, start_angle, end_angle, degree=2, n_elements=1, normal=(0.0, 0.0, 1.0),
                 x_axis=(1.0, 0.0, 0.0)):
    """Exact circular arc ``x(theta) = center + radius (cos theta e1 + sin theta e2)``, one patch, any sweep
    ``0 < |sweep| <= 2 pi`` (a full circle is an open patch whose ends coincide).

    ``e1 = x_axis / |x_axis|`` and ``e2 = normal x e1`` (``x_axis`` must be perpendicular to ``normal``);
    angles in radians, the arc runs from ``start_angle`` to ``end_angle`` (a negative sweep is clockwise
    about ``normal``).  The parametrisation on ``u in [0, 1]`` is rational, not arc-length.

    * ``|sweep| < pi``: one rational quadratic Bézier segment (middle weight ``cos(sweep / 2)``), elevated to
      ``degree`` and refined into ``n_elements`` equal parameter spans with single knots: the basis is
      ``C^(degree - 1)``.
    * ``|sweep| >= pi``: ``k`` rational quadratic segments of equal angle ``sweep / k <= 120°`` (Piegl &
      Tiller A7.1 with equal knot spans ``1/k``, weights ``(1, cos(sweep / 2k), 1)``), ``k`` the smallest
      divisor of ``n_elements`` with ``k >= |sweep| / 120°``; elevated and refined into ``n_elements / k``
      equal spans per segment.  The segments meet at knots of multiplicity ``degree`` (C⁰ for the NURBS
      basis; a quadratic spline in homogeneous coordinates on the cone ``x² + y² = w²`` that is C¹ at a
      joint is one parabola, so no exact single-knot quadratic circle of more than one segment exists).  The
      geometry is C¹ there (equal spans, symmetric weights), and the joints are the curve's
      ``smooth_knots``: the analysis basis is the C¹ subspace by extraction (``R̃ = R Z``, one control point
      per joint eliminated, :func:`~isofin_fx.nurbs.smooth_extraction`), C^(degree - 1) inside segments.

    Raises ValueError for a non-finite or non-positive radius, non-finite angles, a sweep of 0 or beyond
    2 pi, and ``|sweep| >= pi`` with ``n_elements`` below the number of segments needed.
    """
    center = _as_coordinates(center, "center coordinates")
    if center.ndim != 1:
        raise ValueError("center must be a single point of shape (3,) or (2,)")
    radius = float(radius)
    if not np.isfinite(radius) or radius <= 0:
        raise ValueError(f"radius must be finite and > 0, got {radius!r}")
    start, end = float(start_angle), float(end_angle)
    if not (np.isfinite(start) and np.isfinite(end)):
        raise ValueError(f"arc angles must be finite, got start {start!r} and end {end!r} rad")
    sweep = end - start
    full = 2.0 * np.pi * (1.0 + 4.0 * np.finfo(np.float64).eps)  # 2 pi, and round-off of end - start
    if not 0.0 < abs(sweep) <= full:
        raise ValueError(f"arc sweep {sweep!r} rad must satisfy 0 < |sweep| <= 2 pi (a full circle)")
    p = _check_int(degree, "degree", 2)
    n_el = _check_int(n_elements, "n_elements", 1)
    e3 = _unit(normal, "normal")
    e1 = _unit(x_axis, "x_axis")
    if abs(e1 @ e3) > 1e-9:
        raise ValueError("x_axis must be perpendicular to normal")
    e2 = np.cross(e3, e1)
    if abs(sweep) < np.pi:
        angles = np.array([start, 0.5 * (start + end), end])
        dist = radius * np.array([1.0, 1.0 / np.cos(0.5 * sweep), 1.0])
        points = center + dist[:, None] * (np.cos(angles)[:, None] * e1 + np.sin(angles)[:, None] * e2)
        arc = Curve(2, np.repeat([0.0, 1.0], 3), points, [1.0, np.cos(0.5 * sweep), 1.0])
        if p > 2:
            arc = elevate_degree(arc, p - 2)
        return refine(arc, n_el)
    k_min = int(np.ceil(abs(sweep) / (2.0 * np.pi / 3.0) - 1e-12))
    k = next((d for d in range(k_min, n_el + 1) if n_el % d == 0), None)
    if k is None:
        raise ValueError(f"an arc of sweep {np.degrees(sweep):.6g}° is built of segments of at most 120° with at "
                         f"least one element each: n_elements must be >= {k_min}, got {n_el}")
    half = 0.5 * sweep / k
    angles = start + half * np.arange(2 * k + 1)
    dist = radius * np.where(np.arange(2 * k + 1) % 2 == 1, 1.0 / np.cos(half), 1.0)
    points = center + dist[:, None] * (np.cos(angles)[:, None] * e1 + np.sin(angles)[:, None] * e2)
    weights = np.where(np.arange(2 * k + 1) % 2 == 1, np.cos(half), 1.0)
    joints = np.arange(1, k) / k
    knots = np.concatenate([np.zeros(3), np.repeat(joints, 2), np.ones(3)])
    arc = Curve(2, knots, points, weights, joints)
    if p > 2:
        arc = elevate_degree(arc, p - 2)
    return refine(arc, n_el // k)


def junction_arc(A, J, B):
    """Circular arc from ``A`` to ``B`` tangent to the legs ``J -> A`` and ``J -> B`` (fillet at corner J).

    For equal legs ``L = |A - J| = |B - J|`` and the angle ``alpha`` between ``d_A = (A - J) / L`` and
    ``d_B = (B - J) / L``: the rational quadratic with control points (A, J, B) and weights
    ``(1, sin(alpha / 2), 1)``, split at ``u = 1/2`` (knots ``[0, 0, 0, 1/2, 1, 1, 1]``).  Its radius is
    ``L tan(alpha / 2)`` and its centre ``J + L / cos(alpha / 2) * (d_A + d_B) / |d_A + d_B|``.  For
    ``alpha = pi`` (A, J, B collinear, J between) it is the straight segment A-B.

    Raises ValueError if the legs differ by more than 1e-9 relative, a leg has zero length, or A and B lie
    on the same ray from J (``alpha = 0``).
    """
    A, J, B = (_as_coordinates(x, "junction points") for x in (A, J, B))
    if A.ndim != 1 or J.ndim != 1 or B.ndim != 1:
        raise ValueError("A, J, B must be single points of shape (3,) or (2,)")
    la, lb = np.linalg.norm(A - J), np.linalg.norm(B - J)
    if la == 0.0 or lb == 0.0:
        raise ValueError("degenerate junction: A or B coincides with J")
    if abs(la - lb) > 1e-9 * max(la, lb):
        raise ValueError(f"junction legs must have equal length, got |A-J| = {la!r} and |B-J| = {lb!r}")
    w = 0.5 * np.linalg.norm((A - J) / la - (B - J) / lb)  # sin(alpha / 2)
    if w < 1e-12:
        raise ValueError("degenerate junction: A and B lie on the same ray from J (angle 0)")
    bezier = Curve(2, np.repeat([0.0, 1.0], 3), np.array([A, J, B]), [1.0, w, 1.0])
    return insert_knot(bezier, 0.5)


def _solve_banded(rows, cols, vals, rhs):
    """Solve the square sparse system with entries ``(rows, cols, vals)`` (1-D arrays) by band LU."""
    n = rhs.shape[0]
    lower = int(max(0, np.max(rows - cols)))
    upper = int(max(0, np.max(cols - rows)))
    ab = np.zeros((lower + upper + 1, n))
    ab[upper + rows - cols, cols] = vals
    return solve_banded((lower, upper), ab, rhs)


def _averaged_knots(ubar, p, start, stop):
    """Knots by averaging (Piegl & Tiller eq. 9.8): ``mean(ubar[j:j + p])`` for ``j = start .. stop - 1``."""
    j = np.arange(start, stop)
    return ubar[j[:, None] + np.arange(p)].mean(axis=1)


def interpolate(points, degree, end_derivatives=None, params="chord"):
    """Global B-spline interpolation of points (Piegl & Tiller §9.2.1, with end derivatives §9.2.2).

    Parameters
    ----------
    points : array_like (N, 3) or (N, 2)
        Points ``Q_0 .. Q_{N-1}`` (length unit); consecutive points must differ.
    degree : int
        Degree ``p``; needs ``N >= p + 1`` (without end derivatives) or ``p >= 2`` and ``N >= max(2, p - 1)``
        (with them).
    end_derivatives : (D0, Dn), optional
        Prescribed ``dx/du`` at ``u = 0`` and ``u = 1`` (length unit; ``u`` spans [0, 1]); adds two control
        points.
    params : {"chord", "uniform"}
        Parameters ``u_k``: normalised cumulative chord length, or ``k / (N - 1)``.

    Returns
    -------
    Curve
        Non-rational curve with ``x(u_k) = Q_k``; knots by averaging the parameters.
    """
    Q = _as_coordinates(points, "points")
    if Q.ndim != 2:
        raise ValueError("points must have shape (N, 3) or (N, 2)")
    p = _check_int(degree, "degree", 1)
    N = Q.shape[0]
    if N < 2:
        raise ValueError(f"need at least 2 points, got {N}")
    chords = np.linalg.norm(np.diff(Q, axis=0), axis=1)
    if np.any(chords == 0):
        k = int(np.flatnonzero(chords == 0)[0])
        raise ValueError(f"consecutive points {k} and {k + 1} coincide")
    if params == "chord":
        ubar = np.concatenate([[0.0], np.cumsum(chords)]) / chords.sum()
    elif params == "uniform":
        ubar = np.linspace(0.0, 1.0, N)
    else:
        raise ValueError(f"params must be 'chord' or 'uniform', got {params!r}")
    ubar[-1] = 1.0

    if end_derivatives is None:
        if N < p + 1:
            raise ValueError(f"degree {p} interpolation needs at least {p + 1} points, got {N}")
        interior = _averaged_knots(ubar, p, 1, N - p)
        knots = np.concatenate([np.zeros(p + 1), interior, np.ones(p + 1)])
        u, order, rhs = ubar, np.zeros(N, dtype=int), Q
    else:
        D = _as_coordinates(end_derivatives, "end derivatives")
        if D.shape != (2, 3):
            raise ValueError(f"end_derivatives must be two vectors (D0, Dn), got shape {D.shape}")
        if p < 2:
            raise ValueError("interpolation with end derivatives needs degree >= 2")
        if N < p - 1:
            raise ValueError(f"degree {p} interpolation with end derivatives needs at least {p - 1} points, "
                             f"got {N}")
        interior = _averaged_knots(ubar, p, 0, N - p + 1)
        knots = np.concatenate([np.zeros(p + 1), interior, np.ones(p + 1)])
        # equation order Q_0, D_0, Q_1 .. Q_{N-2}, D_n, Q_{N-1} keeps the matrix banded
        u = np.concatenate([[0.0, 0.0], ubar[1:-1], [1.0, 1.0]])
        order = np.zeros(N + 2, dtype=int)
        order[[1, -2]] = 1
        rhs = np.vstack([Q[:1], D[:1], Q[1:-1], D[1:], Q[-1:]])
    span, ders = bspline_basis(knots, p, u, 1)
    vals = ders[np.arange(u.size), order]
    rows = np.repeat(np.arange(u.size), p + 1)
    cols = (span[:, None] - p + np.arange(p + 1)).ravel()
    return Curve(p, knots, _solve_banded(rows, cols, vals.ravel(), rhs))


def helix(radius, pitch, turns, degree=5, n_elements=16):
    """Approximate B-spline of the helix ``(r cos t, r sin t, pitch t / (2 pi))``, ``t in [0, 2 pi turns]``.

    The helix is not a NURBS curve, so this is an *approximation*: an interpolation (with the exact end
    tangents, :func:`interpolate` with end derivatives) through ``n_elements + degree - 2`` equally spaced
    points, giving ``n_elements`` spans of degree ``degree >= 2``.  It starts at ``(radius, 0, 0)`` and ends
    exactly on the helix; ``u in [0, 1]`` is close to ``t / (2 pi turns)``.  The geometric error decays
    like ``h^(degree + 1)`` with the span length ``h``; check it for your resolution.
    """
    radius, pitch, turns = float(radius), float(pitch), float(turns)
    if not np.isfinite(radius) or radius <= 0:
        raise ValueError(f"radius must be finite and > 0, got {radius!r}")
    if not np.isfinite(pitch):
        raise ValueError(f"pitch must be finite, got {pitch!r}")
    if not np.isfinite(turns) or turns <= 0:
        raise ValueError(f"turns must be finite and > 0, got {turns!r}")
    p = _check_int(degree, "degree", 2)
    n_el = _check_int(n_elements, "n_elements", 1)
    T = 2.0 * np.pi * turns
    t = np.linspace(0.0, T, n_el + p - 2)
    x = np.stack([radius * np.cos(t), radius * np.sin(t), pitch * t / (2.0 * np.pi)], axis=1)
    dxdt = np.array([[0.0, radius, pitch / (2.0 * np.pi)],
                     [-radius * np.sin(T), radius * np.cos(T), pitch / (2.0 * np.pi)]])
    return interpolate(x, p, end_derivatives=dxdt * T, params="uniform")
