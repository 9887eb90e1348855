"""h-convergence rates of tip values (mainspring, 45° bend), the clamp's O(h) over-constraint, and the
study helpers.

Expected rate of a tip value.  The unknown is the centre line x(s) in C^{p-1} B-splines of degree p; the
energy (membrane ~ |x'|, bending ~ x'') makes the energy norm an H² norm, whose best-approximation error is
O(h^{p-1}).  A tip displacement or rotation J(u) is a functional at the boundary: with z the solution of
the dual (linearised) problem loaded by J — the response to a tip force or moment, which is smooth — the
Galerkin orthogonality gives J(u) − J(u_h) = a(u − u_h, z − z_h) + O(‖u − u_h‖²), so
|J(u) − J(u_h)| ≤ C ‖u − u_h‖_E ‖z − z_h‖_E = O(h^{2(p-1)}) — at least the L² (Aubin–Nitsche) rate
min(p + 1, 2p − 2) of the field.  Gauss quadrature with p + 1 points per span does not lower it.
Measured pairwise rates: quarter-turn mainspring (r/L = 1e-2, these tests) 4.0, 4.0, 8.0, 10, 12 for
p = 2…6; 45° bend 3–3.6, 5.3–5.8, 6.2–8, 9.3–9.8, 12 (README "Accuracy and cost" for the study's
least-squares rates) — every one ≥ 2(p − 1).  The tests assert the
pairwise rates ≥ 2(p − 1) − 0.3 on meshes whose errors lie between 1e-10 and 1e-2 (asserted too).

The clamps here hold position, direction and twist but not the stretch (``free_stretch=True``): the
reference code's clamp (two fixed control points) also forces zero axial strain at the root, an O(h)
error that floors the convergence (last test).
"""
import numpy as np
import pytest
from malloc_in_use import malloc_in_use_mb

from isofin_fx import benchmarks as B
from isofin_fx import study
from isofin_fx.problem import Problem
from isofin_fx.scene import Scene
from isofin_fx.solvers import NewtonOptions, solve

TIGHT = NewtonOptions(rtol=1e-12)


def _rates(n, err):
    n, err = np.asarray(n, float), np.asarray(err, float)
    return -np.diff(np.log(err)) / np.diff(np.log(n))


def _mainspring_tip_error(p, n, free_stretch=True, radius=1e-2, turns=0.25, n_steps=2):
    """max |x_tip − exact| / L at the last load step (exact: mainspring_exact, L = 1)."""
    r = B.run_mainspring(n_steps=n_steps, options=TIGHT, degree=p, n_elements=n, radius=radius, turns=turns,
                         free_stretch=free_stretch)
    return r["rows"][-1]["err"]


@pytest.mark.parametrize("p,meshes", [(2, (16, 32, 64)), (3, (8, 16, 32)), (4, (4, 8, 12)), (5, (3, 4, 6))])
def test_mainspring_tip_rate(p, meshes):
    """Quarter-turn roll-up (M = π EI / 2L, r/L = 1e-2, 2 steps) against this model's exact circle: the tip
    error falls at least as h^{2(p−1)} (module docstring), minus 0.3."""
    err = [_mainspring_tip_error(p, n) for n in meshes]
    assert all(1e-10 <= e <= 1e-2 for e in err), err
    assert np.all(_rates(meshes, err) >= 2 * (p - 1) - 0.3), (err, _rates(meshes, err))


@pytest.fixture(scope="module")
def bend45_reference():
    """Fine-mesh tip displacement, p = 6 × 48 elements (its error is < 1e-13 relative: p = 6 × 32 and
    × 128 agree to 1e-14), used instead of the 4–5 digit continuum value [C] for the rates."""
    u = np.array(B.run_bend45(options=TIGHT, degree=6, n_elements=48, free_stretch=True)["tip_displacement"])
    # sanity: the fine mesh agrees with the continuum Kirchhoff value to its accuracy (4e-5 relative)
    assert np.linalg.norm(u - B.BEND45_CONTINUUM) <= 1e-4 * np.linalg.norm(B.BEND45_CONTINUUM)
    return u


@pytest.mark.parametrize("p,meshes", [(3, (8, 16, 32)), (4, (4, 8, 16)), (5, (4, 6, 8))])
def test_bend45_tip_rate(p, meshes, bend45_reference):
    """45° bend at P = 600 (6 steps): ‖u_tip − u_fine‖ / ‖u_fine‖ falls at least as h^{2(p−1)} − 0.3."""
    ref = bend45_reference
    err = [np.linalg.norm(np.array(B.run_bend45(options=TIGHT, degree=p, n_elements=n, free_stretch=True)
                                   ["tip_displacement"]) - ref) / np.linalg.norm(ref) for n in meshes]
    assert all(1e-10 <= e <= 1e-2 for e in err), err
    assert np.all(_rates(meshes, err) >= 2 * (p - 1) - 0.3), (err, _rates(meshes, err))


def test_two_point_clamp_is_first_order():
    """Full-circle roll-up, r/L = 1e-2, p = 6: with the reference code's clamp (both first control points
    fixed) the axial strain at the root is forced to 0 although the exact solution has ε = −EIφ²/EA
    (2e-3) there: the tip error is O(h) whatever p (pairwise rates 1 ± 0.15 from 16 to 64 elements), while
    the free-stretch clamp is below 1e-3 of it at 16 elements."""
    meshes = (16, 32, 64)
    fixed = [_mainspring_tip_error(6, n, free_stretch=False, turns=1.0, n_steps=8) for n in meshes]
    assert np.all(np.abs(_rates(meshes, fixed) - 1.0) <= 0.15), fixed
    free = _mainspring_tip_error(6, 16, free_stretch=True, turns=1.0, n_steps=8)
    assert free <= 1e-3 * fixed[0]


def test_free_stretch_clamp_dofs_and_bad_tangent():
    """free_stretch leaves exactly the neighbour's tangential translation free (x for the mainspring, y
    for the bend with tangent +y); for an end tangent off the coordinate axes the end node is prescribed and
    the direction is held by one penalty term (Scene.holds; its accuracy: test_beam_structures)."""
    s = B.mainspring_scene(degree=3, n_elements=4, free_stretch=True)
    n0, n1 = s.model.patches[0].nodes[:2]
    assert set(s.prescribed) == {(n0, 0), (n0, 1), (n0, 2), (n0, 3), (n1, 1), (n1, 2)}
    b = B.bend45_scene(degree=3, n_elements=4, free_stretch=True)
    m1 = b.model.patches[0].nodes[1]
    assert (m1, 1) not in b.prescribed and (m1, 0) in b.prescribed and (m1, 2) in b.prescribed
    m = B.mainspring_scene(degree=3, n_elements=4).model  # reuse the model: a patch along x
    m.X[:] = m.X @ np.array([[np.cos(0.3), np.sin(0.3), 0], [-np.sin(0.3), np.cos(0.3), 0], [0, 0, 1]])
    sc = Scene(m)
    sc.clamp(0, free_stretch=True)
    assert set(sc.prescribed) == {(n0, c) for c in range(4)} and len(sc.holds) == 1


def test_undulated_linear_slope_matches_reaction_differences():
    """run_undulated_slope (Schur complement of the reference tangent) equals the central difference of
    the end reaction of the nonlinear problem at δ/L = ±1e-4 (the quadratic term cancels; the cubic one is
    ~(1e-4 / 0.09)² ≈ 1e-6 with 0.09 the straightening strain) to 1e-5, on p = 3 × 32 elements."""
    curve = B.undulated_curve(degree=3, n_elements=32)
    k = B.run_undulated_slope(curve)["initial_slope"]
    s, tip = B.undulated_scene(curve)
    sec, mat = s.model.patches[0].section, s.model.patches[0].material
    s.fix(tip, (0,), values=(1e-4,))
    pb = Problem(s)
    F = [pb.reactions(solve(pb, n_steps=1, lam_end=lam, options=TIGHT)[-1].f_int, [tip])[0] for lam in (1, -1)]
    assert k == pytest.approx((F[0] - F[1]) / (2e-4 * mat.E * sec.A), rel=1e-5)


def test_tangent_times_needs_an_unconstrained_tangent_and_shift_a_tangent():
    """tangent_times before any evaluate, or after solve_linear applied the constraints, and shift before any
    evaluate: RuntimeError."""
    pb = Problem(B.mainspring_scene(degree=2, n_elements=2))
    with pytest.raises(RuntimeError, match="tangent_times"):
        pb.tangent_times(np.zeros(pb.n_dofs))
    with pytest.raises(RuntimeError, match="shift needs"):
        pb.shift(1.0)
    out = pb.evaluate(np.zeros((pb.n_nodes, 4)), 1.0, order=2)
    pb.solve_linear(-out["residual"])
    with pytest.raises(RuntimeError, match="tangent_times"):
        pb.tangent_times(np.zeros(pb.n_dofs))
    assert pb.timings["solves"] == 1


def test_shifting_again_after_a_solve_equals_a_fresh_tangent_shifted():
    """The inertia correction raising its shift: shift(δ₂) after a solve with shift(δ₁) resets the diagonal from
    the saved unshifted one with the constraints kept, and the next solve refactorises.  The update equals that
    of a freshly evaluated tangent shifted by δ₂ to 1e-14 relative (the same matrix; measured: identical),
    differs from the δ₁ update (by 1e-3 relative at least), and costs one factorisation, not an evaluation.
    The scale S is each free DOF's |diagonal|, floored at 1e-3 × the median |diagonal| of the free translations
    (one number) or of the free twists (another), zero on the constrained DOFs (numpy on the dense tangent,
    independently).  A negative or NaN δ: ValueError."""
    pb = Problem(B.mainspring_scene(degree=3, n_elements=8))
    U = np.random.default_rng(5).normal(0.0, 1e-3, (pb.n_nodes, 4))
    out = pb.evaluate(U, 1.0, order=2)
    diag = np.array([pb.tangent_times(np.eye(pb.n_dofs)[i])[i] for i in range(pb.n_dofs)])
    S = pb.shift(1e-2)
    du1 = pb.solve_linear(-out["residual"])
    pb.shift(1.0)
    du2 = pb.solve_linear(-out["residual"])
    evaluations = pb.timings["evaluations"]
    out = pb.evaluate(U, 1.0, order=2)
    pb.shift(1.0)
    fresh = pb.solve_linear(-out["residual"])
    assert np.linalg.norm(du2 - fresh) <= 1e-14 * np.linalg.norm(fresh)
    assert np.linalg.norm(du2 - du1) >= 1e-3 * np.linalg.norm(du1)
    assert (evaluations, pb.timings["factorisations"]) == (1, 3)
    free = np.zeros(pb.n_dofs, bool)
    free[pb.free] = True
    comp = np.tile(pb.comps, pb.n_nodes)
    for group in (comp < 3, comp == 3):
        sel = group & free
        if sel.any():
            ref = np.maximum(np.abs(diag[sel]), 1e-3 * np.median(np.abs(diag[sel])))
            assert np.all(S[sel] == pytest.approx(ref, rel=1e-14))
    assert np.all(S[~free] == 0.0)
    for bad in (-1.0, np.nan):
        with pytest.raises(ValueError, match="shift delta"):
            pb.shift(bad)
    pb.close()
    with pytest.raises(RuntimeError, match="closed"):
        pb.shift(1.0)


def test_dropped_and_closed_problems_free_their_petsc_memory():
    """A Problem of a 5000-element beam, evaluated and factorised, holds Δ = 25 MB of C heap (tangent,
    vectors, MUMPS factors, buffers; ``malloc_in_use_mb``).  Dropped or closed, each of four such Problems
    leaves less than 1 % of Δ allocated (measured ≤ 0.07 MB; Debian's petsc4py 3.18 frees nothing Python
    drops, so before, each left its PETSc part, 9.7 MB); a closed Problem refuses to evaluate or solve."""
    def factorised(scene):
        pb = Problem(scene)
        pb.solve_linear(-pb.evaluate(np.zeros((pb.n_nodes, 4)), 1.0, order=2)["residual"])
        return pb

    factorised(B.mainspring_scene(degree=3, n_elements=10)).close()  # (numba, MUMPS and PETSc set-up)
    scene = B.mainspring_scene(degree=3, n_elements=5000)
    for k in range(4):
        m0 = malloc_in_use_mb()
        pb = factorised(scene)
        delta = malloc_in_use_mb() - m0
        if k % 2:
            pb.close()
        del pb
        assert delta > 10.0 and malloc_in_use_mb() - m0 < 0.01 * delta, k
    with Problem(scene) as pb:
        pass
    with pytest.raises(RuntimeError, match="closed"):
        pb.evaluate(np.zeros((pb.n_nodes, 4)), 1.0)
    with pytest.raises(RuntimeError, match="closed"):
        pb.solve_linear(np.zeros(pb.n_dofs))


def test_fit_rate_and_cheapest():
    """fit_rate recovers the exponent of e = 3 h^4 exactly, ignoring points outside the window (a
    round-off floor of 1e-14 and a pre-asymptotic 0.5); cheapest picks the fastest sample below each
    tolerance, None when none reaches it."""
    n = np.array([2, 4, 8, 16, 32, 64, 128])
    e = 3.0 / n.astype(float) ** 4
    e[0], e[-1] = 0.5, 1e-14
    r, k = study.fit_rate(n, e, window=(1e-11, 1e-1))
    assert r == pytest.approx(4.0, abs=1e-12) and k == 5
    e[3] *= 10  # a pre-asymptotic bump at 16 elements: only the last 2 points in the window are clean
    r, k = study.fit_rate(n[::-1], e[::-1], window=(1e-11, 1e-1), last=2)  # (order of the points is irrelevant)
    assert r == pytest.approx(4.0, abs=1e-12) and k == 2
    nan = np.array([np.nan])

    def sample(err, t):
        return study.Sample("x", 3, 4, 10, nan, nan, err, 1, 1, t, 0.0, 0.0, 0.0)

    ss = [sample(1e-3, 2.0), sample(1e-3, 1.0), sample(1e-5, 3.0), sample(np.nan, 0.1)]
    best = study.cheapest(ss, (1e-2, 1e-4, 1e-6))
    assert best[1e-2] is ss[1] and best[1e-4] is ss[2] and best[1e-6] is None
