"""Initial slope of a non-planar (torsion-carrying) undulated fibre against an independent linear Kirchhoff rod.

The fibre is the phase-shifted double undulation y = C sin 2πx, z = C sin 2π(x + ¼) (C = 0.1, L = 1, r = 1e-3,
E = 1e6, ν = 0.2), pinned at x = 0 with the twist fixed, on a roller at x = L.  Reference: the linear
small-displacement Kirchhoff rod below, which integrates the kinematics θ' = κ, u' = θ × t + ε t along the given
curve (scipy DOP853) with the statically determinate section forces; it shares no code with the finite-element
model or with ``benchmarks.undulated_initial_slope`` (complementary-energy quadrature) beyond the curve itself.

isofin's construction forces the end tangents along the chord, so the curve turns by ~37° within the first
quarter of its first element.  A rigid rotation of that kink needs the twist ψ = θ·T(ξ), a step the element's
twist polynomial cannot follow: the kink element stores parasitic torsion energy ∝ 1/h, and the re-interpolated
fibre stiffens as n_elements grows.  Knot insertion (a fixed geometry) converges; a kink-free curve is converged
at the paper's resolution.
"""
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from isofin_fx import benchmarks as B
from isofin_fx import curves, nurbs
from isofin_fx.model import Material, Model, circular_section
from isofin_fx.problem import Problem
from isofin_fx.scene import Scene

E, NU, RADIUS = 1e6, 0.2, 1e-3
SEC, MAT = circular_section(RADIUS), Material(E, NU)
EA, EI, GJ = E * SEC.A, E * SEC.I3, MAT.G * SEC.J


def rod_initial_slope(curve):
    """d(F/EA)/d(δ/L) of a linear Kirchhoff rod along ``curve`` (pinned ends, chord force), by integrating
    EI θ' = m_b + (EI/GJ) m_t t and EI u' = EI θ × t + (EI/EA)(e·t) t per unit force; the free end rotation
    θ(0) ⊥ e moves the far end only across the chord, so δ = u(L)·e."""
    ends = curves.evaluate(curve, curve.knots[[0, -1]])[:, 0]
    L = np.linalg.norm(ends[1] - ends[0])
    e = (ends[1] - ends[0]) / L

    def rhs(xi, z):
        x, dx = curves.evaluate(curve, np.array([xi]), 1)[0]
        speed = np.linalg.norm(dx)
        t = dx / speed
        m = np.cross(ends[1] - x, e)
        mt = m @ t
        kappa = m + (EI / GJ - 1.0) * mt * t
        return np.r_[kappa, np.cross(z[:3], t) + (EI / EA) * (e @ t) * t] * speed

    z = np.zeros(6)
    for a, b in nurbs.elements(curve.knots, curve.degree)[0]:
        z = solve_ivp(rhs, (a, b), z, method="DOP853", rtol=1e-10, atol=1e-13).y[:, -1]
    return L * EI / (EA * (z[3:] @ e))


def fe_initial_slope(curve):
    """The model's linear initial slope: tangent at the reference state, unit end strain, one linear solve."""
    s, tip = B.undulated_scene(curve, RADIUS, E, NU)
    L = np.linalg.norm(curve.points[-1] - curve.points[0])
    s.fix(tip, (0,), values=(L,))
    pb = Problem(s)
    pb.evaluate(np.zeros((pb.n_nodes, 4)), 1.0, 2)
    K = pb.A.convert("dense").getDenseArray()
    u = pb.dofs(pb.impose(np.zeros((pb.n_nodes, 4)), 1.0))
    f, c = pb.free, pb.fixed
    u[f] = np.linalg.solve(K[np.ix_(f, f)], -K[np.ix_(f, c)] @ u[c])
    return (K @ u)[tip * pb.bs] / EA


def shifted(n_elements, end_tangents="chord"):
    return B.undulated_curve(plane="xyz", phase_z=0.25, n_elements=n_elements, end_tangents=end_tangents)


@pytest.fixture(scope="module")
def reference():
    c = shifted(16)
    return c, rod_initial_slope(c)


def test_slope_formula_with_torsion_matches_rod_solver(reference):
    """Complementary-energy quadrature (with the torsion part of the chord moment) equals the rod solver to 1e-7
    (measured 2e-12); torsion matters: treating the whole moment as bending (GJ → EI) is 4 % stiffer."""
    c, ref = reference
    assert B.undulated_initial_slope(c, EA, EI, GJ) == pytest.approx(ref, rel=1e-7)
    assert B.undulated_initial_slope(c, EA, EI, EI) / ref - 1 > 0.04
    assert ref == pytest.approx(1.01535e-5, rel=1e-5)  # value of both methods, 6 digits


def test_fe_slope_converges_under_knot_refinement(reference):
    """isofin's kinked curve (16 interpolation elements, 18 spans), each span split into 1, 2, 8: the model's
    slope approaches the rod value from above, monotonically, and is within 1e-4 after splitting by 8
    (measured +5.8e-2, +2.9e-3, +5e-6); unrefined it is > 3 % too stiff (the under-resolved end kink)."""
    c, ref = reference
    err = [fe_initial_slope(curves.refine(c, k)) / ref - 1 for k in (1, 2, 8)]
    assert err[0] > 0.03
    assert err[0] > err[1] > err[2] >= -1e-6
    assert err[2] <= 1e-4


@pytest.mark.parametrize("n_elements", [16, 64])
def test_kink_free_fibre_converged_at_paper_resolution(n_elements):
    """With the sinusoid's own end tangents there is no kink: at 16 and 64 elements the model's slope is within
    1e-4 of the rod value of the same curve (measured 6e-6)."""
    c = shifted(n_elements, "natural")
    assert fe_initial_slope(c) == pytest.approx(rod_initial_slope(c), rel=1e-4)


def _rigid_rotation_energy(curve):
    """Energy (per EI·rad²) of a small rigid rotation about e_y, the twist relaxed to its energy minimum."""
    m = Model()
    m.add_patch(curve, SEC, MAT, role="fibre")
    pb = Problem(Scene(m), effects="spatial")
    pb.evaluate(np.zeros((pb.n_nodes, 4)), 0.0, 2)
    K = pb.A.convert("dense").getDenseArray()
    U = np.zeros((pb.n_nodes, 4))
    U[:, :3] = np.cross([0.0, 1.0, 0.0], m.X - m.X[0])
    u = pb.dofs(U)
    tw = np.arange(3, pb.n_dofs, 4)
    tr = np.setdiff1d(np.arange(pb.n_dofs), tw)
    u[tw] = -np.linalg.solve(K[np.ix_(tw, tw)], K[np.ix_(tw, tr)] @ u[tr])
    return 0.5 * u @ K @ u / EI


def test_kinked_curve_cannot_rotate_rigidly():
    """The mechanism: a rigid rotation costs no energy on the kink-free curve (≤ 1e-7 EI per rad², round-off),
    but on isofin's kinked curve 0.2 EI per rad² at 16 elements, growing ∝ n_elements (×1.7 for 16 → 32;
    measured 0.216, 0.368) — the twist ψ = θ·T(ξ) across the kink is not in the twist space."""
    assert abs(_rigid_rotation_energy(shifted(16, "natural"))) <= 1e-7
    e16, e32 = _rigid_rotation_energy(shifted(16)), _rigid_rotation_energy(shifted(32))
    assert e16 > 0.1
    assert 1.5 < e32 / e16 < 2.0
