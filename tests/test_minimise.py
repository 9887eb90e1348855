"""Equilibrium as energy minimisation (solvers.minimise): only stable states are accepted, a structure that
loses stability under displacement control snaps through to the stable branch the energy leads to, and a
state started exactly at an unstable equilibrium is moved off it."""
import numpy as np
import pytest

from isofin_fx import curves
from isofin_fx.model import Material, Model, circular_section
from isofin_fx.problem import Problem
from isofin_fx.scene import Scene
from isofin_fx.solvers import ConvergenceError, NewtonOptions, minimise, solve

H, LS, DROP = 0.1, 1.0, 0.8  # crown height of the truss, spring length, prescribed drop of the spring's top
EA_BAR, EA_SPRING = 1e3, 1.0


def _truss_with_spring():
    """Von Mises truss of two degree-1 bars (∓1, 0)–(0, H) under a vertical bar ("spring", EA_SPRING ≪
    EA_BAR) from the crown down to (0, H − LS), whose end is pulled down by λ·DROP (displacement control);
    feet pinned, crown on a vertical roller (u_x = u_z = 0), cable effects (membrane only)."""
    m = Model()
    mat = Material(1e6, 0.3)
    bar = circular_section(np.sqrt(EA_BAR / (1e6 * np.pi)))
    spring = circular_section(np.sqrt(EA_SPRING / (1e6 * np.pi)))
    left = m.add_patch(curves.line([-1, 0, 0], [0, H, 0], degree=1, n_elements=1), bar, mat)
    crown = left[-1]
    right = m.add_patch(curves.line([0, H, 0], [1, 0, 0], degree=1, n_elements=1), bar, mat, shared={0: crown})
    top = m.add_patch(curves.line([0, H, 0], [0, H - LS, 0], degree=1, n_elements=1), spring, mat,
                      shared={0: crown})[-1]
    s = Scene(m, effects="cable")
    s.fix([left[0], right[-1]], (0, 1, 2))
    s.fix(crown, (0, 2))
    s.fix(top, (0, 1, 2), (0.0, -DROP, 0.0))
    return s, crown, top


def _exact_energy(w, d):
    """Π(w; d) of the truss with spring: crown displacement w (along y), spring end displaced by −d; bars with the
    model's membrane energy ½ EA L₀ ε² of the Green–Lagrange strain ε = (L² − L₀²)/(2L₀²)."""
    def bar(L, L0, EA):
        return 0.5 * EA * L0 * ((L * L - L0 * L0) / (2 * L0 * L0)) ** 2
    L0 = np.hypot(1.0, H)
    return 2 * bar(np.hypot(1.0, H + w), L0, EA_BAR) + bar(LS + d + w, LS, EA_SPRING)


def _exact_path(ds):
    """The quasi-static path w(d) at the drops ``ds``: at each d the local minimum of Π(·; d) reached from the
    previous one by descent (found on a fine grid, refined by Newton on dΠ/dw); where that minimum has gone
    (past the fold), the one the energy falls to.  Independent of the package's solvers."""
    w = np.linspace(-3 * H, H, 40001)
    path, w_prev = [], 0.0
    for d in ds:
        E = _exact_energy(w, d)
        k = int(np.argmin(np.abs(w - w_prev)))
        while True:  # steepest descent on the grid from the previous minimum
            j = k - 1 if (k > 0 and E[k - 1] < E[k]) else (k + 1 if (k + 1 < len(w) and E[k + 1] < E[k]) else k)
            if j == k:
                break
            k = j
        x = w[k]
        for _ in range(50):  # Newton on the exact derivative, by central differences of Π
            h = 1e-6
            g = (_exact_energy(x + h, d) - _exact_energy(x - h, d)) / (2 * h)
            c = (_exact_energy(x + h, d) - 2 * _exact_energy(x, d) + _exact_energy(x - h, d)) / h**2
            x -= g / c
        path.append(x)
        w_prev = x
    return np.array(path)


def test_truss_under_displacement_control_snaps_to_the_stable_far_branch():
    """The spring (stiffness EA_SPRING/LS = 1) is softer than the truss's most negative stiffness
    (−9.85 at w = −H), so pulling the spring's end down past d* ≈ 0.44 (the limit force ≈ 0.385 EA_BAR H³) makes the truss
    snap through to its inverted branch, although the run is displacement-controlled.  In 20 steps to d = 0.8
    every accepted state is the exact quasi-static path's (1e-8 of H; measured 1e-11), every state is stable
    (no negative pivot of the Hessian at the accepted state), exactly one step is marked as a snap-through —
    the one across d* —, it met negative pivots, and the energy it released equals the exact one (the
    trapezoidal work at the spring's end minus the change of the exact stored energy) to 1e-6 relative, while
    every other step releases less than 1e-3 of it."""
    s, crown, top = _truss_with_spring()
    pb = Problem(s)
    res = solve(pb, n_steps=20, lam_end=1.0, options=NewtonOptions())
    lam = np.array([r.lam for r in res])
    w = np.array([r.U[crown, 1] for r in res])
    ref = _exact_path(lam * DROP)
    assert np.abs(w - ref).max() <= 1e-8 * H
    assert ref[-1] < -2 * H  # the far (inverted) branch
    assert all(r.timings["negative_pivots"] == 0 for r in res[1:])
    snaps = [r.step for r in res[1:] if r.timings["snap"]]
    assert len(snaps) == 1
    k = snaps[0]
    assert ref[k - 1] > -H > ref[k] and res[k].timings["negative_pivots_max"] > 0
    d = lam * DROP
    force = [(_exact_energy(ref[i], d[i] + 1e-6) - _exact_energy(ref[i], d[i] - 1e-6)) / 2e-6 for i in (k - 1, k)]
    exact = 0.5 * (force[0] + force[1]) * (d[k] - d[k - 1]) - (_exact_energy(ref[k], d[k])
                                                              - _exact_energy(ref[k - 1], d[k - 1]))
    assert res[k].timings["released"] == pytest.approx(exact, rel=1e-6)
    assert max(abs(r.timings["released"]) for r in res[1:] if r.step != k) <= 1e-3 * exact


def _column(delta):
    """Planar pinned–pinned column (p = 4, 16 elements, r = 1e-2, L = 1) along x, the right end pushed in by
    δ·λ along −x: straight and uniformly compressed is an equilibrium at every λ, unstable beyond Euler's
    shortening δ_E = π² I / (A L) (the straight state's compressive force reaching π²EI/L²)."""
    m = Model()
    sec, mat = circular_section(1e-2), Material(1e6, 0.3)
    nodes = m.add_patch(curves.line([0, 0, 0], [1, 0, 0], degree=4, n_elements=16), sec, mat)
    s = Scene(m)
    s.pin(nodes[0])
    s.fix(nodes[-1], (0, 1, 2), (-delta, 0.0, 0.0))
    return s, sec, nodes


def test_a_start_exactly_at_an_unstable_equilibrium_is_left_for_a_stable_buckled_state():
    """The column shortened by δ = 1.2 δ_E, started exactly at the straight, uniformly compressed state (an
    equilibrium: its residual is at round-off, within 1e-10 of the axial force (measured 7e-12); the Hessian has one negative pivot):
    minimise leaves it along the direction of negative curvature and ends at a stable state (a fresh
    factorisation at it has no negative pivot) of lower energy, buckled with the mid-span deflection of the
    elastica, a ≈ (2/π)√(L(δ − δ_E)) for a shortening just past Euler's, within 5 % (the first-order
    expansion's own error: O((δ − δ_E)/δ_E) = 20 %·… of the correction, measured 2 %)."""
    sec = circular_section(1e-2)
    d_e = np.pi**2 * sec.I3 / sec.A
    delta = 1.2 * d_e
    s, sec, nodes = _column(delta)
    pb = Problem(s)
    X = s.model.X
    U0 = np.zeros((pb.n_nodes, 4))
    U0[:, 0] = -delta * X[:, 0]  # the uniformly compressed straight state
    out = pb.evaluate(U0, 1.0, order=2)
    axial = abs(pb.reactions(out["f_int"], [nodes[-1]])[0])
    assert np.linalg.norm(out["residual"][pb.free]) <= 1e-10 * axial
    assert pb.factorise()[0] == 1
    U, out1, its, hist, tim = minimise(pb, U0, 1.0, NewtonOptions())
    assert tim["negative_pivots"] == 0 and tim["negative_pivots_max"] == 1
    check = Problem(_column(delta)[0])
    o = check.evaluate(U, 1.0, order=2)
    assert check.factorise() == (0, 0)
    assert np.linalg.norm(o["residual"][check.free]) <= 1e-8 * axial
    assert o["energy"].sum() < out["energy"].sum() * (1 - 1e-3)
    mid = np.abs(U[:, 1]).max()
    assert mid == pytest.approx(2 / np.pi * np.sqrt(delta - d_e), rel=0.05)


def _straight_column_tangent(times):
    """The column of :func:`_column` shortened by ``times`` × Euler's δ_E, at its straight, uniformly
    compressed state: (Problem with that tangent held, free DOFs, the dense tangent on them)."""
    sec = circular_section(1e-2)
    delta = times * np.pi**2 * sec.I3 / sec.A
    s = _column(delta)[0]
    pb = Problem(s)
    U0 = np.zeros((pb.n_nodes, 4))
    U0[:, 0] = -delta * s.model.X[:, 0]
    pb.evaluate(U0, 1.0, order=2)
    free = np.asarray(pb.free)
    K = np.array([pb.tangent_times(np.eye(pb.n_dofs)[i]) for i in free])[:, free]
    return pb, free, K


def test_negative_curvature_is_found_with_a_shift_far_beyond_the_negative_eigenvalue():
    """The column at 1.2 δ_E, straight (one negative generalised eigenvalue μ₁ of K v = μ S v, S the shift
    scale): with K + δS factorised at δ = 1000 |μ₁| (the inertia correction's shift can exceed |μ₁| by far),
    plain inverse iteration would converge at the rate (μ₁ + δ)/(μ₂ + δ) ≈ 0.998 and find nothing in its
    8 iterations; spectrum slicing first narrows δ to within 25 % of |μ₁|, so the direction found has the
    Rayleigh quotient μ₁ and the direction of the eigenvector, both to 1e-6 (numpy's dense generalised
    eigenproblem, independently), in at most 12 factorisations."""
    from isofin_fx.solvers import _negative_curvature
    pb, free, K = _straight_column_tangent(1.2)
    S = pb.shift_scale()
    Sf = S[free]
    mu, V = np.linalg.eigh(K / np.sqrt(np.outer(Sf, Sf)))
    assert mu[0] < 0 < mu[1]
    v1 = V[:, 0] / np.sqrt(Sf)  # v₁ᵀ S v₁ = 1
    d = 1e3 * -mu[0]
    pb.shift(d)
    assert pb.factorise()[0] == 0
    v, curv, n = _negative_curvature(pb, S, d)
    assert curv == pytest.approx(mu[0], rel=1e-6)
    assert abs(v[free] @ (Sf * v1)) == pytest.approx(1.0, abs=1e-6)
    assert n <= 12


@pytest.mark.parametrize("factor", ["petsc", "mumps"])
@pytest.mark.parametrize("times", [0.5, 1.2, 5.0, 10.0])
def test_inertia_of_the_ldlt_factorisation_counts_the_negative_eigenvalues(times, factor, monkeypatch):
    """The inertia of the LDLᵀ factorisation is Sylvester's, with PETSc's sparse Cholesky (a small problem on
    one process) as with MUMPS (forced by a zero size bound): the straight column shortened by
    δ = (0.5, 1.2, 5, 10) δ_E has 0, 1, 2, 3 negative eigenvalues (the Euler modes n with n² δ_E < δ); the
    count of negative pivots equals numpy's count of negative eigenvalues of the dense tangent on the free
    DOFs, exactly, and no pivot is zero; the solve with the indefinite factorisation matches numpy's dense
    solve to 1e-9 relative."""
    import isofin_fx.problem as problem_module
    if factor == "mumps":
        monkeypatch.setattr(problem_module, "_PETSC_CHOLESKY_MAX", 0)
    pb, free, K = _straight_column_tangent(times)
    assert pb.factor == factor
    n_neg = int((np.linalg.eigvalsh(0.5 * (K + K.T)) < 0).sum())
    assert n_neg == int(np.floor(np.sqrt(times)))
    assert pb.factorise() == (n_neg, 0)
    rhs = np.zeros(pb.n_dofs)
    rhs[free] = np.cos(np.arange(len(free)))
    x = pb.solve_linear(rhs)
    exact = np.linalg.solve(K, rhs[free])
    assert np.abs(x[free] - exact).max() <= 1e-9 * np.abs(exact).max()


class _Pivots:
    """A 'problem' whose factorisation reports the inertia ``inertia0`` (negative, zero pivots) unshifted and
    none once shifted; K = I (+ δ I)."""

    symmetric = True

    def __init__(self, inertia0):
        self.inertia0, self.delta = inertia0, 0.0

    def shift(self, delta):
        self.delta = delta

    def factorise(self, inertia=True):
        return self.inertia0 if self.delta == 0 else (0, 0)

    def solve_linear(self, rhs):
        return rhs / (1.0 + self.delta)


@pytest.mark.parametrize("inertia0, delta, neg0", [((0, 0), 0.0, 0), ((0, 1), 1e-4, 1), ((2, 1), 1e-4, 3)])
def test_a_zero_pivot_counts_as_not_positive_definite(inertia0, delta, neg0):
    """The inertia correction shifts K when its factorisation shows a zero pivot (MUMPS's null-pivot
    detection: K singular to round-off, the solve with it meaningless) as when it shows a negative one: the
    first shift δ₀ = 1e-4 (no shift known yet), the pivots counted as non-positive; a positive definite K
    is not shifted (one factorisation)."""
    from isofin_fx.solvers import _corrected_step
    p, d, n0, nf = _corrected_step(_Pivots(inertia0), np.ones(3), 0.0)
    assert d == delta and n0 == neg0 and nf == (1 if delta == 0 else 2)
    assert p == pytest.approx(np.ones(3) / (1 + delta), rel=1e-15)


class _Line:
    """A one-DOF 'problem' for the line search: Π(u) = ½ a u² − b u (minimiser u* = b/a); counts the
    evaluations by order."""

    def __init__(self, a=1.0, b=1.0):
        self.a, self.b, self.orders = a, b, []

    def dofs(self, U):
        return np.asarray(U, dtype=float)

    def nodal(self, u, U):
        return np.asarray(u, dtype=float)

    def evaluate(self, U, order=2):
        self.orders.append(order)
        u = float(U[0])
        return dict(energy=np.array([0.5 * self.a * u * u - self.b * u]), external=0.0)


@pytest.mark.parametrize("length, alphas", [(10.0, [0.1]), (1000.0, [0.1, 0.01, 1e-3])])
def test_line_search_interpolates_the_energy_along_the_step(length, alphas):
    """Backtracking by quadratic interpolation (Nocedal & Wright eq. 3.57) on Π(u) = ½u² − u from u = 0
    along p = L (slope −L; the minimiser on the line is α* = 1/L): a step 10× too long is cut to α* by the
    first interpolation (exactly: Π is quadratic); one 1000× too long is cut by the safeguard α/10 twice
    (the interpolant's minimiser lies below it) and then lands on α* = 1e-3.  The trials after the first are
    evaluated to order 0 only, the state taken again to order 2; E_full (Π at α = 1, known) is not
    evaluated again."""
    from isofin_fx.solvers import _line_search
    for known in (None, 0.5 * length ** 2 - length):
        pb, t = _Line(), dict(line_search=0)
        U, out = _line_search(pb, np.zeros(1), np.array([length]), 0.0, -length, 0.0, t, pb.evaluate, known)
        assert U[0] == pytest.approx(1.0, rel=1e-12) and t["line_search"] == len(alphas)
        assert pb.orders == ([2] if known is None else []) + [0] * len(alphas) + [2]


def test_a_step_that_would_collapse_an_element_is_cut_back_and_the_run_stops_before_it():
    """A bar (degree 1, membrane only) on the x axis, pinned at 0, its end pushed towards it by λ·0.995:
    the only equilibrium has the uniform stretch 1 − 0.995 λ, which the prescription alone sets.  States
    with a stretch below 0.01 (a collapsing element: the Green–Lagrange energy stays finite as the bar is
    squeezed to a point) are outside the admissible set, so the run stops with ConvergenceError naming the
    collapse; every step it converged has the exact stretch 1 − 0.995 λ ≥ 0.01, and those reached after a
    cut-back name the collapse as the reason of the failed try."""
    m = Model()
    end = m.add_patch(curves.line([0, 0, 0], [1, 0, 0], degree=1, n_elements=1), circular_section(1e-2),
                      Material(1e6, 0.3))[-1]
    s = Scene(m, effects="cable")
    s.fix(0, (0, 1, 2))
    s.fix(end, (0, 1, 2), (-0.995, 0.0, 0.0))
    pb = Problem(s)
    steps = []
    with pytest.raises(ConvergenceError, match="collapses an element of patch 0"):
        solve(pb, n_steps=4, options=NewtonOptions.for_networks(max_cuts=4), callback=steps.append)
    assert len(steps) >= 4  # (step 0 and the cut-back steps that converged)
    cut = [r for r in steps[1:] if r.timings["failed_tries"]]  # converged after a cut-back: the reason kept
    assert cut and all("collapses an element of patch 0" in r.timings["failed_errors"][-1] for r in cut)
    for r in steps:
        assert pb.min_stretch(r.U)[0] == pytest.approx(1 - 0.995 * r.lam, rel=1e-12)
        assert pb.min_stretch(r.U)[0] >= 0.01


def test_the_mixed_tangent_reaches_the_same_stable_states_certified_by_the_hessian():
    """Network steps with the mixed-integration-point tangent (for_networks' default) and with the exact
    Hessian throughout: the same converged states (σ to 1e-7 relative: both meet the energy criterion), the
    mixed tangent used on the way, and every accepted state's own Hessian — evaluated and factorised here
    again — without a negative pivot."""
    from isofin_fx.boxload import run_box_test
    from isofin_fx.junctions import build_model
    from isofin_fx.network import voronoi_network

    nm = build_model(voronoi_network(15, 2), radius=1e-3, degree=3, h=0.05)
    runs = {mixed: run_box_test(nm, "BIAX", 0.06, 6, options=NewtonOptions.for_networks(mixed=mixed),
                                progress=False, xdmf=False) for mixed in (True, False)}
    for name in ("sigma_x1_x_over_E", "sigma_y1_y_over_E"):
        assert np.allclose(runs[True].column(name)[1:], runs[False].column(name)[1:], rtol=1e-7)
    assert sum(r.timings["mixed"] for r in runs[True].results[1:]) > 0
    assert sum(r.timings["mixed"] for r in runs[False].results[1:]) == 0
    P = runs[True].problem
    res = runs[True].results[-1]
    P.evaluate(res.U, res.lam, order=2)
    assert P.factorise() == (0, 0)


def test_mumps_with_its_pivot_threshold_counts_the_negative_pivots_of_a_compressed_network_as_petsc(monkeypatch,
                                                                                                      request):
    """A 15-seed network (p = 3, h = 0.05, 2 148 free DOFs) compressed uniformly by 2 %: its fibres are past
    their Euler loads, so its tangent has negative eigenvalues (647).  MUMPS's LDLᵀ with the production pivot
    threshold (CNTL(1) = 1e-3, Problem's default), MUMPS's with its own threshold (1e-2) and PETSc's sparse
    Cholesky (no pivoting, another ordering: an independent factorisation) count the same negative pivots,
    none zero, and the residual ‖K x − b‖ of MUMPS's solve is within 10× that of PETSc's and of MUMPS's
    with its own threshold (~1e-8 ‖b‖ each: the tangent's stiffness contrast is ~1e10)."""
    from petsc4py import PETSc
    import isofin_fx.problem as problem_module
    from isofin_fx.boxload import box_scene
    from isofin_fx.junctions import build_model
    from isofin_fx.network import voronoi_network

    nm = build_model(voronoi_network(15, 2), radius=1e-3, degree=3, h=0.05)
    counts, residuals = {}, {}
    for factor, threshold in (("petsc", None), ("mumps", None), ("mumps", 1e-2)):
        monkeypatch.setattr(problem_module, "_PETSC_CHOLESKY_MAX", 10**9 if factor == "petsc" else 0)
        prefix = f"threshold_{factor}_{'own' if threshold else 'default'}_"
        if threshold:
            PETSc.Options().setValue(prefix + "mat_mumps_cntl_1", threshold)
            request.addfinalizer(lambda key=prefix + "mat_mumps_cntl_1": PETSc.Options().delValue(key))
        pb = Problem(box_scene(nm, "BIAX", 0.5).scene, prefix=prefix)
        assert pb.factor == factor
        key = (factor, threshold)
        U = np.zeros((pb.n_nodes, 4))
        U[:, :3] = -0.02 * (pb.scene.model.X - pb.scene.model.X.mean(axis=0))
        pb.evaluate(U, 0.0, order=2)
        counts[key] = pb.factorise()
        if factor == "mumps":  # the threshold MUMPS factorised with
            assert pb.ksp.getPC().getFactorMatrix().getMumpsCntl(1) == pytest.approx(threshold or 1e-3)
        b = np.zeros(pb.n_dofs)
        b[pb.free] = np.sin(np.arange(len(pb.free)))
        x = pb.solve_linear(b)  # (zero on the constrained DOFs)
        pb.evaluate(U, 0.0, order=2)  # the tangent again, without the constraints applied
        residuals[key] = np.linalg.norm((pb.tangent_times(x) - b)[pb.free]) / np.linalg.norm(b)
        pb.close()
    neg, zero = counts["petsc", None]
    assert neg > 0 and zero == 0 and len(set(counts.values())) == 1
    assert residuals["mumps", None] < 10 * min(residuals["petsc", None], residuals["mumps", 1e-2])
