"""B-spline / NURBS basis functions, Bézier extraction and quadrature on the parent interval.

Conventions
-----------
* ``p`` is the polynomial degree, ``n`` the number of control points (basis functions) and the knot vector
  has ``n + p + 1`` entries; it must be *open* (first and last knot repeated ``p + 1`` times).
* The patch parameter is called ``xi`` (or ``u``); it has the units of the knot vector (dimensionless in
  practice, usually ``[0, 1]``).  Derivatives are taken with respect to it unless stated otherwise.
* The *parent* element is ``xhat in [0, 1]``; element ``e`` with knot interval ``[a, b]`` is mapped by
  ``xi = a + (b - a) * xhat``.
* All functions are vectorised over the evaluation points; loops run only over the degree.
"""

from math import comb

import functools

import numpy as np

__all__ = [
    "check_knots",
    "find_span",
    "bspline_basis",
    "nurbs_basis",
    "bernstein",
    "greville",
    "elements",
    "bezier_extraction",
    "element_basis",
    "smooth_extraction",
    "reduced_elements",
    "gauss_legendre",
]


def _check_int(value, name, minimum):
    """Return ``value`` as a Python int, raising ValueError unless it is an integer >= ``minimum``."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)


def check_knots(knots, degree, n_points=None):
    """Validate an open knot vector and return it as a new float64 array.

    Parameters
    ----------
    knots : array_like (n + p + 1,)
        Knot vector (parameter units).
    degree : int
        Polynomial degree ``p >= 1``.
    n_points : int, optional
        Number of control points ``n``; if given, ``len(knots) == n + p + 1`` is enforced.

    Returns
    -------
    knots : ndarray (n + p + 1,) float64

    Raises
    ------
    ValueError
        If the degree is not an integer >= 1, or the knot vector is not 1-D, contains NaN/inf, has the wrong
        length, is not non-decreasing, is not open (end knots repeated exactly ``p + 1`` times), or has an
        interior knot of multiplicity > ``p``.
    """
    p = _check_int(degree, "degree", 1)
    knots = np.array(knots, dtype=np.float64)
    if knots.ndim != 1:
        raise ValueError(f"knot vector must be 1-D, got shape {knots.shape}")
    bad = np.flatnonzero(~np.isfinite(knots))
    if bad.size:
        raise ValueError(f"knot vector contains NaN/inf at index {bad[0]}")
    if n_points is not None:
        n = _check_int(n_points, "number of control points", 1)
        if n < p + 1:
            raise ValueError(f"degree {p} needs at least {p + 1} control points, got {n}")
        if knots.size != n + p + 1:
            raise ValueError(
                f"expected {n + p + 1} knots for {n} control points of degree {p}, got {knots.size}")
    if knots.size < 2 * (p + 1):
        raise ValueError(f"knot vector too short: degree {p} needs at least {2 * (p + 1)} knots, "
                         f"got {knots.size}")
    bad = np.flatnonzero(np.diff(knots) < 0)
    if bad.size:
        i = bad[0] + 1
        raise ValueError(f"knot vector is not non-decreasing at index {i} ({float(knots[i - 1])!r} > {float(knots[i])!r})")
    values, counts = np.unique(knots, return_counts=True)
    for where, value, count in (("first", values[0], counts[0]), ("last", values[-1], counts[-1])):
        if count != p + 1:
            raise ValueError(f"knot vector is not open: {where} knot {float(value)!r} has multiplicity {count}, "
                             f"expected degree + 1 = {p + 1}")
    bad = np.flatnonzero(counts[1:-1] > p)
    if bad.size:
        raise ValueError(f"interior knot {float(values[bad[0] + 1])!r} has multiplicity {counts[bad[0] + 1]} "
                         f"> degree {p}")
    return knots


def _as_points(u, name="u"):
    """Evaluation points as a finite float64 array (m,) (a scalar gives m = 1)."""
    u = np.asarray(u, dtype=np.float64)
    if u.ndim > 1:
        raise ValueError(f"{name} must be a scalar or a 1-D array, got shape {u.shape}")
    u = np.atleast_1d(u)
    if not np.all(np.isfinite(u)):
        raise ValueError(f"{name} contains NaN/inf")
    return u


def _span(knots, p, u):
    """find_span for validated knots (open, float64) and points u (m,); returns (span, u clamped).

    Points outside the parameter range by no more than rounding (4 ulp of the range) are clamped onto it,
    so that e.g. ``a + (b - a) * 1.0`` on the last element is accepted.
    """
    n = knots.size - p - 1
    lo, hi = knots[p], knots[n]
    tol = 4.0 * np.finfo(np.float64).eps * max(abs(lo), abs(hi), hi - lo)
    outside = np.flatnonzero((u < lo - tol) | (u > hi + tol))
    if outside.size:
        raise ValueError(f"parameter {float(u[outside[0]])!r} outside the knot range [{float(lo)!r}, {float(hi)!r}]")
    u = np.clip(u, lo, hi)
    # the last knot has multiplicity p + 1, so knots[n - 1] < knots[n] and span n - 1 is non-empty
    return np.minimum(np.searchsorted(knots, u, side="right") - 1, n - 1), u


def find_span(knots, degree, u):
    """Knot span index of each parameter value.

    Parameters
    ----------
    knots : array_like (n + p + 1,)
        Open knot vector.
    degree : int
        Degree ``p``.
    u : float or array_like (m,)
        Parameter values in ``[knots[p], knots[n]]`` (values outside by rounding only are clamped onto it;
        others raise ValueError).

    Returns
    -------
    span : ndarray (m,) int
        ``i`` with ``knots[i] <= u < knots[i + 1]``; ``u == knots[n]`` maps to the last non-empty span
        ``n - 1``.  Repeated knots are skipped, so the span is never empty.
    """
    knots = check_knots(knots, degree)
    return _span(knots, degree, _as_points(u))[0]


def _bspline_ders(knots, p, u, nder):
    """Cox–de Boor with derivatives (Piegl & Tiller, The NURBS Book, A2.3) vectorised over u.

    ``knots`` are validated, ``u`` is (m,).  Returns span (m,) and ders (m, nder + 1, p + 1).
    """
    span, u = _span(knots, p, u)
    m = u.size
    left = np.empty((p + 1, m))
    right = np.empty((p + 1, m))
    # upper triangle ndu[r, j] (r <= j): N_{span-j+r, j}(u); lower triangle ndu[j, r] (j > r): knot differences
    ndu = np.empty((p + 1, p + 1, m))
    ndu[0, 0] = 1.0
    for j in range(1, p + 1):
        left[j] = u - knots[span + 1 - j]
        right[j] = knots[span + j] - u
        saved = np.zeros(m)
        for r in range(j):
            ndu[j, r] = right[r + 1] + left[j - r]
            temp = ndu[r, j - 1] / ndu[j, r]
            ndu[r, j] = saved + right[r + 1] * temp
            saved = left[j - r] * temp
        ndu[j, j] = saved

    ders = np.zeros((nder + 1, p + 1, m))
    ders[0] = ndu[:, p]
    a = np.empty((2, p + 1, m))
    for r in range(p + 1):
        s1, s2 = 0, 1
        a[0, 0] = 1.0
        for k in range(1, min(nder, p) + 1):
            d = np.zeros(m)
            rk, pk = r - k, p - k
            if r >= k:
                a[s2, 0] = a[s1, 0] / ndu[pk + 1, rk]
                d += a[s2, 0] * ndu[rk, pk]
            j1 = 1 if rk >= -1 else -rk
            j2 = k - 1 if r - 1 <= pk else p - r
            for j in range(j1, j2 + 1):
                a[s2, j] = (a[s1, j] - a[s1, j - 1]) / ndu[pk + 1, rk + j]
                d += a[s2, j] * ndu[rk + j, pk]
            if r <= pk:
                a[s2, k] = -a[s1, k - 1] / ndu[pk + 1, r]
                d += a[s2, k] * ndu[r, pk]
            ders[k, r] = d
            s1, s2 = s2, s1
    factor = p
    for k in range(1, min(nder, p) + 1):
        ders[k] *= factor
        factor *= p - k
    return span, np.moveaxis(ders, -1, 0)


def bspline_basis(knots, degree, u, nder=0):
    """B-spline basis functions and their derivatives (Cox–de Boor, Piegl & Tiller A2.3).

    Parameters
    ----------
    knots : array_like (n + p + 1,)
        Open knot vector.
    degree : int
        Degree ``p``.
    u : float or array_like (m,)
        Parameter values in ``[knots[p], knots[n]]``.
    nder : int
        Highest derivative order (derivatives above ``p`` are zero).

    Returns
    -------
    span : ndarray (m,) int
        Knot span of each point (see :func:`find_span`).
    ders : ndarray (m, nder + 1, p + 1)
        ``ders[:, k, j]`` is the k-th derivative w.r.t. ``u`` of ``N_{span - p + j}`` (units 1/[u]^k).
    """
    knots = check_knots(knots, degree)
    return _bspline_ders(knots, degree, _as_points(u), _check_int(nder, "nder", 0))


def _rational(N, w):
    """Rational basis from B-spline derivatives by the generalised quotient rule.

    ``N`` is (..., nder + 1, p + 1) (derivative order on axis -2), ``w`` the matching weights broadcastable
    to it.  With ``A = w N`` and ``W = sum_i A_i``: ``R^(k) = (A^(k) - sum_{i=1..k} C(k, i) W^(i) R^(k-i)) / W``.
    """
    A = N * w
    W = A.sum(axis=-1)
    R = np.empty_like(A)
    for k in range(N.shape[-2]):
        v = A[..., k, :].copy()
        for i in range(1, k + 1):
            v -= comb(k, i) * W[..., i, None] * R[..., k - i, :]
        R[..., k, :] = v / W[..., 0, None]
    return R


def _check_weights(weights, shape):
    """Weights as a float64 array of the given shape, finite and > 0."""
    weights = np.asarray(weights, dtype=np.float64)
    if weights.shape != shape:
        raise ValueError(f"expected weights of shape {shape}, got {weights.shape}")
    if not np.all(np.isfinite(weights)):
        raise ValueError("weights contain NaN/inf")
    if np.any(weights <= 0):
        raise ValueError("weights must be > 0")
    return weights


def nurbs_basis(knots, degree, weights, u, nder=0):
    """Rational (NURBS) basis functions ``R_i = w_i N_i / sum_j w_j N_j`` and their derivatives.

    Parameters
    ----------
    knots : array_like (n + p + 1,)
        Open knot vector.
    degree : int
        Degree ``p``.
    weights : array_like (n,)
        Control point weights (> 0).
    u : float or array_like (m,)
        Parameter values in ``[knots[p], knots[n]]``.
    nder : int
        Highest derivative order (any order is supported).

    Returns
    -------
    span : ndarray (m,) int
    R : ndarray (m, nder + 1, p + 1)
        ``R[:, k, j]`` is the k-th derivative w.r.t. ``u`` of ``R_{span - p + j}``.
    """
    knots = check_knots(knots, degree)
    weights = _check_weights(weights, (knots.size - degree - 1,))
    span, N = _bspline_ders(knots, degree, _as_points(u), _check_int(nder, "nder", 0))
    local = weights[span[:, None] - degree + np.arange(degree + 1)]
    return span, _rational(N, local[:, None, :])


def bernstein(degree, x, nder=0):
    """Bernstein polynomials ``B_j(x) = C(p, j) x^j (1 - x)^(p - j)`` on the parent interval ``[0, 1]``.

    Parameters
    ----------
    degree : int
        Degree ``p >= 1``.
    x : float or array_like (m,)
        Points in ``[0, 1]``.
    nder : int
        Highest derivative order.

    Returns
    -------
    B : ndarray (m, nder + 1, p + 1)
        ``B[:, k, j]`` is the k-th derivative w.r.t. ``x`` of ``B_j``.
    """
    # the Bernstein polynomials are the B-splines of the knot vector [0]*(p+1) + [1]*(p+1)
    p = _check_int(degree, "degree", 1)
    knots = np.repeat([0.0, 1.0], p + 1)
    return _bspline_ders(knots, p, _as_points(x, "x"), _check_int(nder, "nder", 0))[1]


def greville(knots, degree):
    """Greville abscissae ``g_i = (knots[i+1] + ... + knots[i+p]) / p``, ndarray (n,) in parameter units.

    They satisfy ``sum_i g_i N_i(u) = u`` (linear precision).
    """
    knots = check_knots(knots, degree)
    return np.lib.stride_tricks.sliding_window_view(knots[1:-1], degree).mean(axis=1)


def elements(knots, degree):
    """Non-empty knot spans of a patch.

    Returns
    -------
    intervals : ndarray (n_el, 2)
        ``[a, b]`` of every element (parameter units), increasing.
    first : ndarray (n_el,) int
        Index of the first of the ``p + 1`` control points active on each element (``span - p``).
    """
    knots = check_knots(knots, degree)
    span = np.flatnonzero(knots[1:] > knots[:-1])
    return np.stack([knots[span], knots[span + 1]], axis=1), span - degree


def bezier_extraction(knots, degree):
    """Element Bézier extraction operators (Borden, Scott, Evans & Hughes 2011, IJNME 87, Algorithm 1).

    Parameters
    ----------
    knots : array_like (n + p + 1,)
        Open knot vector; non-uniform and repeated interior knots are allowed.
    degree : int
        Degree ``p``.

    Returns
    -------
    C : ndarray (n_el, p + 1, p + 1)
        On element ``e`` (see :func:`elements`) with interval ``[a, b]`` and ``xhat = (xi - a) / (b - a)``:
        ``N_{first[e] + i}(xi) = sum_j C[e, i, j] B_j(xhat)`` with ``B_j`` the Bernstein polynomials.
    """
    U = check_knots(knots, degree)
    p = degree
    m = U.size
    ops = []
    C = np.eye(p + 1)
    a, b = p, p + 1
    while b < m - 1:
        C_next = np.eye(p + 1)
        i = b
        while b < m - 1 and U[b + 1] == U[b]:
            b += 1
        mult = b - i + 1
        if mult < p:
            # knot insertion of U[b] until multiplicity p, applied to the columns of C
            numer = U[b] - U[a]
            alphas = numer / (U[a + mult + 1:a + p + 1] - U[a])  # alphas[j - mult - 1], j = mult+1..p
            r = p - mult
            for j in range(1, r + 1):
                save = r - j
                s = mult + j
                for k in range(p, s - 1, -1):
                    alpha = alphas[k - s]
                    C[:, k] = alpha * C[:, k] + (1.0 - alpha) * C[:, k - 1]
                if b < m - 1:
                    C_next[save:save + j + 1, save] = C[p - j:p + 1, p]
        ops.append(C)
        C = C_next
        if b < m - 1:
            a = b
            b += 1
    return np.array(ops)


def element_basis(C, weights, intervals, xhat, nder=2):
    """Rational basis of every element at parent points, from Bézier extraction.

    ``N_e = C_e B(xhat)``, then ``W = sum_i w_i N_i`` and ``R_i = w_i N_i / W`` with derivatives by the
    quotient rule; derivatives are w.r.t. the patch parameter ``xi`` (chain rule with ``1 / (b - a)``).

    Parameters
    ----------
    C : array_like (n_el, p + 1, p + 1)
        Extraction operators (:func:`bezier_extraction`).
    weights : array_like (n_el, p + 1)
        Weights (> 0) of the active control points of each element (``w[first[e] + i]``); ones give the
        B-spline basis.
    intervals : array_like (n_el, 2)
        Element knot intervals ``[a, b]`` with ``b > a`` (:func:`elements`).
    xhat : array_like (n_g,)
        Parent points in ``[0, 1]`` (e.g. :func:`gauss_legendre` points).
    nder : int
        Highest derivative order.

    Returns
    -------
    R : ndarray (n_el, n_g, nder + 1, p + 1)
        ``R[e, g, k, i]`` is the k-th ``xi``-derivative of ``R_{first[e] + i}`` at ``xhat[g]``
        (units 1/[xi]^k).
    """
    C = np.asarray(C, dtype=np.float64)
    if C.ndim != 3 or C.shape[1] != C.shape[2] or C.shape[1] < 2:
        raise ValueError(f"extraction operators must have shape (n_el, p + 1, p + 1), got {C.shape}")
    n_el, p1 = C.shape[:2]
    weights = _check_weights(weights, (n_el, p1))
    intervals = np.asarray(intervals, dtype=np.float64)
    if intervals.shape != (n_el, 2):
        raise ValueError(f"expected intervals of shape {(n_el, 2)}, got {intervals.shape}")
    h = intervals[:, 1] - intervals[:, 0]
    if not np.all(h > 0):
        raise ValueError("element intervals must have b > a")
    nder = _check_int(nder, "nder", 0)
    B = bernstein(p1 - 1, xhat, nder)
    N = np.einsum("eij,gkj->egki", C, B)
    N *= (1.0 / h)[:, None, None, None] ** np.arange(nder + 1)[None, None, :, None]
    return _rational(N, weights[:, None, None, :])


def smooth_extraction(knots, degree, weights, joints):
    """Extraction of the C¹ subspace of a NURBS basis with C⁰ knots.

    At an interior knot ``u*`` of multiplicity ``p`` (a C⁰ joint) one basis function, that of control
    point ``j``, interpolates.  A field ``f = sum_i R_i f_i`` has the one-sided derivatives
    ``p (w_{j-1} / w_j) (f_j - f_{j-1}) / h_L`` and ``p (w_{j+1} / w_j) (f_{j+1} - f_j) / h_R`` there (``h_L``,
    ``h_R`` the adjacent knot spans), so it is C¹ exactly when

        f_j = a f_{j-1} + b f_{j+1},   a = α / (α + β),  b = β / (α + β),  α = w_{j-1} / h_L,  β = w_{j+1} / h_R.

    Eliminating ``f_j`` at every joint leaves the reduced basis ``R̃ = R Z``: C¹ across the joints, as
    smooth as ``R`` elsewhere, a partition of unity (the rows of ``Z`` sum to 1).

    Parameters
    ----------
    knots, degree, weights :
        The NURBS basis (open knot vector, degree ``p >= 2``, weights (n,) > 0).
    joints : array_like (k,)
        Interior knot values, each of multiplicity exactly ``p``.

    Returns
    -------
    kept : ndarray (n - k,) int
        Control points that stay degrees of freedom (all but the joints' ``j``), increasing.
    Z : ndarray (n, n - k)
        ``f_full = Z f_reduced``; row ``kept[r]`` is the unit vector ``r``, row ``j`` holds ``a`` and ``b``.
    """
    U = check_knots(knots, degree)
    p = int(degree)
    n = U.size - p - 1
    w = _check_weights(weights, (n,))
    joints = np.asarray(joints, dtype=np.float64)
    if joints.ndim != 1:
        raise ValueError(f"smooth joints must be a 1-D array of knot values, got shape {joints.shape}")
    if joints.size and p < 2:
        raise ValueError(f"a C1 joint needs degree >= 2, got degree {p}")
    if np.unique(joints).size != joints.size:
        raise ValueError(f"smooth joints repeat a knot value: {joints.tolist()}")
    rows = np.arange(n)
    Z = np.eye(n)
    gone = []
    for u in np.sort(joints):
        if not (np.isfinite(u) and U[p] < u < U[n]):
            raise ValueError(f"smooth joint {float(u)!r} is not an interior knot value")
        at = np.flatnonzero(U == u)
        if at.size != p:
            raise ValueError(f"smooth joint {float(u)!r} must be a knot of multiplicity p = {p}, "
                             f"found multiplicity {at.size}")
        j = int(at[0]) - 1
        alpha = w[j - 1] / (U[at[0]] - U[at[0] - 1])
        beta = w[j + 1] / (U[at[-1] + 1] - U[at[-1]])
        Z[j, j] = 0.0
        Z[j, j - 1], Z[j, j + 1] = alpha / (alpha + beta), beta / (alpha + beta)
        gone.append(j)
    kept = np.setdiff1d(rows, gone)
    return kept, Z[:, kept]


def reduced_elements(first, degree, Z):
    """Element connectivity and local extraction of a reduced basis ``R̃ = R Z`` (:func:`smooth_extraction`).

    Parameters
    ----------
    first : array_like (n_el,) int
        First active control point of every element (:func:`elements`).
    degree : int
    Z : ndarray (n, n_red)

    Returns
    -------
    local : ndarray (n_el, p + 1) int
        The reduced basis functions active on each element (columns of ``Z``), increasing.
    T : ndarray (n_el, p + 1, p + 1)
        ``R̃_e = R_e T_e`` (``R_e`` the element's ``p + 1`` full basis functions); the identity away from joints.

    Raises ValueError if an element would need more than ``p + 1`` reduced functions (joints closer than
    one element apart cannot occur for degree >= 2).
    """
    first = np.asarray(first, dtype=np.int64)
    p1 = int(degree) + 1
    local = np.empty((first.size, p1), dtype=np.int64)
    T = np.empty((first.size, p1, p1))
    for e, f in enumerate(first):
        sub = Z[f:f + p1]
        cols = np.flatnonzero(np.any(sub != 0.0, axis=0))
        if cols.size != p1:
            raise ValueError(f"element {e} touches {cols.size} reduced basis functions, expected {p1}")
        local[e], T[e] = cols, sub[:, cols]
    return local, T


def gauss_legendre(n):
    """Gauss–Legendre rule with ``n`` points on ``[0, 1]``: points (n,), weights (n,) summing to 1
    (read-only arrays, cached per n).

    Exact for polynomials of degree ``<= 2 n - 1``.
    """
    return _gauss_legendre(_check_int(n, "number of Gauss points", 1))


@functools.lru_cache(maxsize=None)
def _gauss_legendre(n):
    x, w = np.polynomial.legendre.leggauss(n)
    x, w = 0.5 * (x + 1.0), 0.5 * w
    x.flags.writeable = False
    w.flags.writeable = False
    return x, w
