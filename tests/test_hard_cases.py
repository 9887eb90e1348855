"""Hard single-beam cases with default solver settings: large load steps, limit points, very slender beams,
and exact scale invariance.  Each test checks convergence, finiteness and a physical balance."""

import numpy as np
import pytest
from scipy.integrate import quad

from isofin_fx import benchmarks as B
from isofin_fx.model import Material, Model, circular_section
from isofin_fx.problem import Problem
from isofin_fx.scene import Scene
from isofin_fx.solvers import NewtonOptions, solve


def mainspring_energy(turns, L, EI, EA):
    """Exact stored energy of the roll-up, as the work of the end moment along the exact path:
    W = ∫ M dθ = M θ − ∫₀^M θ(M') dM' (θ(M) from benchmarks.mainspring_exact)."""
    M = turns * 2 * np.pi * EI / L
    theta = lambda m: B.mainspring_exact(m / (2 * np.pi * EI / L), L, EI, EA)[1]
    return M * theta(M) - quad(theta, 0.0, M, epsabs=0, epsrel=1e-13, limit=200)[0]


def run_roll_up(turns, radius, n_elements, n_steps, L=1.0, E=1e6, options=None):
    s = B.mainspring_scene(degree=6, n_elements=n_elements, radius=radius, L=L, E=E, turns=turns)
    pb = Problem(s)
    res = solve(pb, n_steps=n_steps, options=options)
    m, sec, mo = s.model, s.model.patches[0].section, s.moments[0]
    ex, th_ex = B.mainspring_exact(turns, L, E * sec.I3, E * sec.A)
    tip = m.X[mo.end, :2] + res[-1].U[mo.end, :2]
    # end rotation: the end chord's angle, unwrapped over the steps (independent of the moment's own angle)
    chord = np.array([(m.X[mo.end] + r.U[mo.end, :3]) - (m.X[mo.prev] + r.U[mo.prev, :3]) for r in res])
    theta = np.unwrap(np.arctan2(chord[:, 1], chord[:, 0]))[-1]
    return dict(res=res, pb=pb, err=np.abs(tip - ex).max() / L, theta=theta, theta_exact=th_ex,
                energy=res[-1].energy.sum(), energy_exact=mainspring_energy(turns, L, E * sec.I3, E * sec.A))


def assert_clean(res):
    for r in res:
        assert np.all(np.isfinite(r.U)) and np.all(np.isfinite(r.f_int)) and np.isfinite(r.energy).all()


def test_roll_up_two_turns_in_ten_steps():
    """M = 4πEI/L (two full turns) in 10 load steps of 72° without a cut-back; r/L = 1e-3, p = 6, 30
    elements.  Tip within 2e-7 L of the exact circle (measured 5.5e-8), end rotation within 5e-6 of the
    exact 4π·(1 + 1.1e-4) (the model's stretch-curvature coupling; measured 1.4e-6) and the stored energy
    equal to the exact work ∫M dθ of the moment within 1e-6 (measured 1.7e-7).  A 72° step takes 28-30
    Newton iterations, at the default limit of 30, hence max_iter=50."""
    r = run_roll_up(2.0, 1e-3, 30, 10, options=NewtonOptions(max_iter=50))
    assert_clean(r["res"])
    assert len(r["res"]) - 1 == 10
    assert r["err"] <= 2e-7
    assert r["theta"] == pytest.approx(r["theta_exact"], abs=5e-6)
    assert r["energy"] == pytest.approx(r["energy_exact"], rel=1e-6)


@pytest.mark.parametrize("radius", [1e-2, 1e-3, 1e-4, 1e-5])
def test_very_slender_half_circle(radius):
    """Cantilever rolled into a half circle, r/L = 1e-2 … 1e-5 (EA L²/EI = 4e4 … 4e10), p = 6, 20 elements,
    default settings (4 nominal steps; cut-backs allowed: 4, 4, 8, 16 steps are taken).  Error model for the
    tip, the end rotation and the energy: (r/L)²/20 from the clamp, which fixes two control points and so
    holds the stretch at 1 over the first element while the exact circle is uniformly compressed by
    O((r/L)²) (measured 3.2e-6, 2.8e-8 at r/L = 1e-2, 1e-3; they fall with the element size), plus 2e-8 for
    membrane locking at the most slender beam (1.0e-8 at 1e-5; 8e-11 with 30 elements); the energy also
    within 1e-6 of the exact work."""
    r = run_roll_up(0.5, radius, 20, 4)
    assert_clean(r["res"])
    tol = radius**2 / 20 + 2e-8
    assert r["res"][-1].lam == 1.0
    assert r["err"] <= tol
    assert r["theta"] == pytest.approx(r["theta_exact"], abs=tol)
    assert r["energy"] == pytest.approx(r["energy_exact"], rel=max(tol, 1e-6))


def test_bend45_single_load_step():
    """The 45° bend (tip load 600) in one load step: converges, matches the 6-step answer to 1e-9 (a
    conservative load: the same equilibrium), is within 1e-4 of the continuum value per component, and the
    clamp's reaction balances the load: (0, 0, −600) within 1e-9 relative."""
    one, six = B.run_bend45(n_steps=1), B.run_bend45(n_steps=6)
    assert_clean(one["results"])
    assert len(one["results"]) == 2
    u1, u6 = np.array(one["tip_displacement"]), np.array(six["tip_displacement"])
    assert np.abs(u1 - u6).max() <= 1e-9 * np.abs(u6).max()
    assert np.all(np.abs(u1 - B.BEND45_CONTINUUM) <= 1e-4 * np.abs(B.BEND45_CONTINUUM))
    pb, res = one["problem"], one["results"][-1]
    clamp = sorted({n for (n, c) in pb.scene.prescribed})
    R = pb.reactions(res.f_int, clamp)
    assert np.abs(R[:3] - [0.0, 0.0, -600.0]).max() <= 1e-9 * 600.0


def test_arch_descending_branch_equilibrium():
    """Arc length through the arch's limit point: λ rises to the limit 8.973 (0.5 %) and then falls on the
    descending branch; at every step the supports' reactions balance the crown load λ EI/R² (1e-8 relative)
    and the residual on the free DOFs is below 1e-8 of the internal force vector (Newton stops at 1e-10 or
    at the round-off floor 1e3 ε ‖Σ|f_e|‖, up to 2.3e-9 of it here: EA R²/EI = 1e6)."""
    from isofin_fx.solvers import arc_length

    s, crown = B.arch_scene()
    R, EI = 100.0, 1e6
    s.prescribed.pop((crown, 1))
    s.load(crown, (1,), -EI / R**2)
    pb = Problem(s)
    res = arc_length(pb, ds=15.0, n_steps=200, stop=lambda r: -r.U[crown, 1] / R > 1.19)
    assert_clean(res)
    lam = np.array([r.lam for r in res])
    k = int(np.argmax(lam))
    assert lam[k] == pytest.approx(B.ARCH_LIMIT, rel=5e-3)
    assert 0 < k < len(lam) - 3 and np.all(np.diff(lam[k:]) < 0) and lam[-1] < 0.95 * lam[k]
    supports = sorted({n for (n, c) in s.prescribed})
    for r in res[1:]:
        P = r.lam * EI / R**2
        F = pb.reactions(r.f_int, supports)
        assert np.abs(F[:2] - [0.0, P]).max() <= 1e-8 * P
        out = pb.evaluate(r.U, r.lam, order=1)
        assert np.linalg.norm(out["residual"][pb.free]) <= 1e-8 * np.linalg.norm(out["f_int"])


def _tip_force_cantilever(L, radius, E, P_factor, n_steps=4):
    """Straight cantilever (p = 5, 8 elements) with a dead tip load P = P_factor EI/L² across it."""
    m = Model()
    n = m.add_patch(B.straight_patch(L, 5, 8), circular_section(radius), Material(E, 0.3))
    s = Scene(m)
    s.clamp(0)
    EI = E * np.pi * radius**4 / 4
    s.load(n[-1], (1,), P_factor * EI / L**2)
    pb = Problem(s)
    return solve(pb, n_steps=n_steps), pb, int(n[-1])


@pytest.mark.parametrize("factor", [1e-6, 1e6])
def test_scale_invariance_modulus(factor):
    """E → factor·E with loads → factor·loads, for an end moment (roll-up to a circle) and a dead tip load
    (P = 3 EI/L²): the same steps and Newton iterations (±1 at round-off), displacements unchanged and energies scaled by factor to
    1e-10 relative (the equations are homogeneous of degree 1 in E and the loads); the internal forces at one
    state scale by factor to 1e-12.  (Internal forces from each run's own state agree only to ~1e-10: the
    membrane stiffness EA/h amplifies the 1e-15 differences of the states.)"""
    def roll_up(E):
        r = run_roll_up(1.0, 1e-3, 10, 8, E=E)
        return r["res"], r["pb"]
    for build in (roll_up, lambda E: _tip_force_cantilever(1.0, 1e-2, E, 3.0)[:2]):
        (a, pa), (b, pb) = build(1e6), build(1e6 * factor)
        # the same steps; iterations equal up to one where a residual sits at the tolerance (1e±6 is not a
        # power of 2, so the two runs round differently)
        assert len(a) == len(b) and all(abs(ra.iterations - rb.iterations) <= 1 for ra, rb in zip(a, b))
        for ra, rb in zip(a, b):
            assert np.abs(rb.U - ra.U).max() <= 1e-10 * np.abs(ra.U).max() + 1e-300
            assert rb.energy.sum() / factor == pytest.approx(ra.energy.sum(), rel=1e-10, abs=1e-300)
        f_a = pa.evaluate(a[-1].U, a[-1].lam, order=1)["f_int"]
        f_b = pb.evaluate(a[-1].U, a[-1].lam, order=1)["f_int"]
        assert np.abs(f_b / factor - f_a).max() <= 1e-12 * np.abs(f_a).max()


@pytest.mark.parametrize("factor", [1e-6, 1e6])
def test_scale_invariance_length(factor):
    """All lengths → factor·lengths (L, r; moment ∝ EI/L ∝ factor³, force ∝ EI/L² ∝ factor²): displacements
    scale by factor and energies by factor³, to 1e-10 relative, with the same Newton iterations (±1)."""
    a = run_roll_up(1.0, 1e-3, 10, 8)
    b = run_roll_up(1.0, 1e-3 * factor, 10, 8, L=factor)
    assert len(a["res"]) == len(b["res"]) and all(abs(ra.iterations - rb.iterations) <= 1
                                                  for ra, rb in zip(a["res"], b["res"]))  # ±1: see above
    for ra, rb in zip(a["res"], b["res"]):
        assert np.abs(rb.U[:, :3] / factor - ra.U[:, :3]).max() <= 1e-10 * np.abs(ra.U[:, :3]).max() + 1e-300
        assert rb.energy.sum() / factor**3 == pytest.approx(ra.energy.sum(), rel=1e-10, abs=1e-300)
    (ta, pa, na), (tb, pb, nb) = _tip_force_cantilever(1.0, 1e-2, 1e6, 3.0), \
        _tip_force_cantilever(factor, 1e-2 * factor, 1e6, 3.0)
    assert tb[-1].U[nb, :3] / factor == pytest.approx(ta[-1].U[na, :3], rel=1e-10)
    assert tb[-1].energy.sum() / factor**3 == pytest.approx(ta[-1].energy.sum(), rel=1e-10)
