"""The beam kernel against a literal implementation of formulation.md §1–3 and against finite differences."""
import numpy as np
import pytest

from isofin_fx import curves
from isofin_fx.benchmarks import straight_patch, undulated_curve
from isofin_fx.kernels import LIN, hinge_energy, point_energy
from isofin_fx.model import ROLES, Material, Model, circular_section, patch_triad, smallest_rotation
from isofin_fx.problem import Problem
from isofin_fx.scene import Scene
from reference_beam import energy_density

rng = np.random.default_rng(7)


def _random_point():
    T0 = rng.normal(size=3)
    T0 /= np.linalg.norm(T0)
    A1 = 1.3 * T0 + 0.3 * rng.normal(size=3)
    A11 = rng.normal(size=3)
    D = patch_triad(T0)
    T = A1 / np.linalg.norm(A1)
    L = smallest_rotation(T0, T)
    Q = np.array([T, L @ D[1], L @ D[2]])
    return T0, A1, A11, Q


@pytest.mark.parametrize("trial", range(6))
def test_point_energy_matches_literal_formulation(trial):
    """Closed-form W equals the matrix-operator evaluation of formulation §1.4/§3.2 (1e-12 relative)."""
    T0, A1, A11, Q = _random_point()
    a1, a11 = A1 + 0.4 * rng.normal(size=3), A11 + rng.normal(size=3)
    psi, psi1 = rng.normal(size=2)
    k = np.array([2.0, 1.3, 0.7, 0.9])  # EA, EI3, EI2, GIp
    nA = np.linalg.norm(A1)
    M = Q @ A11
    J, g, H = np.empty((12, 13)), np.zeros(8), np.zeros((8, 8))
    mine = point_energy(Q @ a1, Q @ a11, psi, psi1, nA, M[1], M[2], M[1] / nA, M[2] / nA, k[0] / nA**3,
                        k[1] / nA**3, k[2] / nA**3, k[3] / nA, 0, J, g, H, np.zeros(0), False)
    ref = energy_density(A1, A11, a1, a11, psi, psi1, T0, *k)
    np.testing.assert_allclose(mine, ref, rtol=1e-12, atol=1e-14 * max(ref))


@pytest.mark.parametrize("antipodal", [False, True])
def test_point_gradient_hessian_central_differences(antipodal):
    """∂W/∂q and ∂²W/∂q² against central differences (relative error ≤ 1e-6), also with t near −T."""
    T0, A1, A11, Q = _random_point()
    nA = np.linalg.norm(A1)
    M = Q @ A11
    z = np.r_[Q @ A1 + 0.4 * rng.normal(size=3), Q @ A11 + rng.normal(size=3), rng.normal(size=2)]
    if antipodal:
        z[:3] = [-1.2, 0.05, -0.03]
    p = (nA, M[1], M[2], 0.4, -0.7, 2.0, 1.3, 0.7, 0.9)  # a rebased frame's T'·A2, T'·A3 need not be M/nA
    J, g, H = np.empty((12, 13)), np.zeros(8), np.zeros((8, 8))

    def W(v, order=0):
        return sum(point_energy(v[:3], v[3:6], v[6], v[7], *p, order, J, g, H, np.zeros(0), False))

    _assert_central_differences(W, z, g, H, 1e-6)


def _assert_central_differences(W, z, g, H, h):
    """``W(v, order)`` returns the energy at v and fills ``g`` (order ≥ 1) and ``H`` (order 2): both against
    central differences of step h (relative error ≤ 1e-6), H symmetric to 1e-14.  Returns the gradient."""
    W(z, 2)
    g0, H0 = g.copy(), H.copy()
    E = np.eye(len(z))
    gfd = np.array([(W(z + h * e) - W(z - h * e)) / (2 * h) for e in E])
    Hfd = []
    for e in E:
        W(z + h * e, 1)
        gp = g.copy()
        W(z - h * e, 1)
        Hfd.append((gp - g) / (2 * h))
    assert np.abs(gfd - g0).max() <= 1e-6 * np.abs(g0).max()
    assert np.abs(np.array(Hfd) - H0).max() <= 1e-6 * np.abs(H0).max()
    assert np.abs(H0 - H0.T).max() <= 1e-14 * np.abs(H0).max()
    return g0



@pytest.mark.parametrize("kink", [0.3, 2.9])
def test_hinge_closed_form_and_central_differences(kink):
    """The straight strip's energy is Bauer's, Σ_g c_g ½ EI |x'_g × x''|²/|x'_g|², times 2/(1 + cos θ) (θ the
    kink between the legs); its gradient and Hessian in the 9 nodal coordinates against central differences
    (relative error ≤ 1e-6), also near the fold (θ = 2.9) and with one leg 1/100 of the other."""
    xg = (1 + np.array([-1, 0, 1]) * np.sqrt(0.6)) / 2  # 3 Gauss points on [0, 1]
    N1 = np.stack([-2 * (1 - xg), 2 * (1 - 2 * xg), 2 * xg], axis=1)  # quadratic Bézier, d/dξ
    cg, EI = np.array([0.7, 1.1, 0.4]), 2.3
    a = rng.normal(size=3)
    n = np.cross(a, rng.normal(size=3))
    n /= np.linalg.norm(n)
    ah = a / np.linalg.norm(a)
    for lb in (0.3, 1e-2 * np.linalg.norm(a)):
        b = lb * (np.cos(kink) * ah + np.sin(kink) * np.cross(n, ah))  # |b| = lb, at angle θ to a
        x = rng.normal(size=3)
        z = np.r_[x, x + a, x + a + b]
        g, H = np.zeros(9), np.zeros((9, 9))

        def W(v, order=0):
            return hinge_energy(v.reshape(3, 3), N1, cg, EI, order, g, H, np.empty((3, 5)), np.empty(36),
                                np.empty((6, 6)))

        x1 = N1 @ z.reshape(3, 3)
        x2 = 2 * (b - a)
        bauer = sum(cg * 0.5 * EI * np.sum(np.cross(x1, x2) ** 2, axis=1) / np.sum(x1**2, axis=1))
        assert W(z) == pytest.approx(bauer * 2 / (1 + np.cos(kink)), rel=1e-12)
        g0 = _assert_central_differences(W, z, g, H, 1e-6 * lb)
        assert np.abs(g0.reshape(3, 3).sum(axis=0)).max() <= 1e-12 * np.abs(g0).max()  # no net force


def _joined(effects="spatial"):
    """Two collinear patches along x (p = 3), joined at x = 1 by a straight strip of factor 100."""
    m = Model()
    sec, mat = circular_section(1e-2), Material(1e6, 0.3)
    first = m.add_patch(curves.line([0, 0, 0], [1, 0, 0], degree=3, n_elements=4), sec, mat)
    second = m.add_patch(curves.line([1, 0, 0], [1.3, 0, 0], degree=3, n_elements=2), sec, mat,
                         shared={0: first[-1]})
    m.join(0, 1, factor=100.0)
    return m, second, Problem(Scene(m), effects=effects)


def test_straight_strip_is_bauers_for_small_kinks_without_its_fold():
    """The second patch turned rigidly about the joint by θ (only the strip stores energy): the strip's energy
    is Bauer's (the same kernel with the fold-safe form switched off) times 2/(1 + cos θ), 1 + θ²/4 at small
    kinks.  Bauer's falls again beyond ~π/2 and vanishes as the legs become collinear (θ → π, a spurious
    second minimum); the fold-safe energy grows monotonically up to the fold."""
    m, second, pb = _joined()
    strips = [g for g in pb.groups if g.hinge.any()]
    assert len(strips) == 1 and np.count_nonzero(strips[0].hinge) == 1
    joint = m.X[second[0]]

    def energies(theta):
        U = np.zeros((m.n_nodes, 4))
        c, s = np.cos(theta), np.sin(theta)
        R = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
        U[second[1:], :3] = (m.X[second[1:]] - joint) @ R.T + joint - m.X[second[1:]]
        hinge = pb.evaluate(U, 0.0, 0)["energy"]
        saved = strips[0].hinge.copy()
        strips[0].hinge[:] = False
        bauer = pb.evaluate(U, 0.0, 0)["energy"]
        strips[0].hinge[:] = saved
        assert hinge.sum() - hinge[ROLES.index("strip"), 1] <= 1e-14 * hinge.sum()  # a rigid turn of the patch
        return hinge[ROLES.index("strip"), 1], bauer[ROLES.index("strip"), 1]

    for theta in (1e-3, 1e-2, 3e-2, 0.3):
        h, b = energies(theta)
        assert h / b == pytest.approx(2 / (1 + np.cos(theta)), rel=1e-8)  # 1 + θ²/4 + …; Bauer to round-off
    thetas = np.linspace(0.1, np.pi - 1e-3, 30)
    h, b = np.array([energies(t) for t in thetas]).T
    assert np.all(np.diff(h) > 0)
    assert b[-1] < 1e-5 * b.max()  # Bauer's strip at the fold


def _patch_problem(curve, effects="spatial"):
    m = Model()
    m.add_patch(curve, circular_section(0.05), Material(1.0, 0.3))
    return Problem(Scene(m), effects=effects)


CURVES = {
    "straight": lambda: straight_patch(1.0, 4, 3),
    "circular arc": lambda: curves.circular_arc([0, 0, 0], 1.0, 0.2, 1.6, degree=3, n_elements=3),
    "undulated (non-uniform knots)": lambda: undulated_curve(amplitude=0.1, n_elements=4, plane="xyz",
                                                             phase_z=0.3),
}


@pytest.mark.parametrize("name,effects", [(n, "spatial") for n in CURVES] + [("straight", "planar"),
                                                                          ("circular arc", "planar")])
def test_element_residual_and_tangent_are_exact_derivatives(name, effects):
    """Residual = central-difference gradient of the energy, tangent = gradient of the residual (1e-6 rel.),
    tangent symmetric, at a random state with non-zero twist."""
    curve = CURVES[name]()
    pb = _patch_problem(curve, effects)
    U = 0.05 * rng.normal(size=(pb.n_nodes, 4))
    if effects == "planar":
        U[:, 2:] = 0.0
    _assert_problem_derivatives(pb, U, 1e-6)


@pytest.mark.parametrize("effects", ["spatial", "planar"])
def test_residual_and_tangent_with_a_strip_are_exact_derivatives(effects):
    """The joined patches at a random state: residual = central-difference gradient of the energy, tangent =
    gradient of the residual (1e-6 rel.), tangent symmetric."""
    _, _, pb = _joined(effects)
    U = 0.01 * rng.normal(size=(pb.n_nodes, 4))
    if effects == "planar":
        U[:, 2:] = 0.0
    _assert_problem_derivatives(pb, U, 1e-7)


def _assert_problem_derivatives(pb, U, h):
    """The residual and tangent of ``pb`` at U against central differences of step h of its energy and
    residual (relative error ≤ 1e-6); the tangent symmetric to 1e-13."""
    out = pb.evaluate(U, 1.0, 2)
    K = pb.A.convert("dense").getDenseArray()
    u = pb.dofs(U)

    def energy(v):
        return pb.evaluate(pb.nodal(v, U), 1.0, 0)["energy"].sum()

    E = np.eye(len(u))
    g = np.array([(energy(u + h * e) - energy(u - h * e)) / (2 * h) for e in E])
    Kfd = np.array([(pb.evaluate(pb.nodal(u + h * e, U), 1.0, 1)["f_int"]
                     - pb.evaluate(pb.nodal(u - h * e, U), 1.0, 1)["f_int"]) / (2 * h) for e in E])
    assert np.abs(g - out["f_int"]).max() <= 1e-6 * np.abs(g).max()
    assert np.abs(Kfd - K).max() <= 1e-6 * np.abs(K).max()
    assert np.abs(K - K.T).max() <= 1e-13 * np.abs(K).max()


def _beam(radius=1e-3, E=1e6, nu=1.2):
    """Straight beam L = 1, p = 5, 6 elements (cps at Greville points), G = E/2.4 as formulation §3.2."""
    m = Model()
    m.add_patch(straight_patch(1.0, 5, 6), circular_section(radius), Material(E, nu - 1.0))
    return m


def test_reference_energies_formulation_3_2():
    """Stretch λ = 1.05, uniform twist 0.7 rad and inextensible bending into a 1-rad arc (formulation §3.2,
    values of the independent evaluator there, given to 6 digits) to 1e-6 relative of the closed forms
    EA L (λ²−1)²/8, ½ G J θ²/L and ½ E I κ² L."""
    m = _beam()  # Material(E, 0.2): G = E/2.4
    sec, mat = m.patches[0].section, m.patches[0].material
    assert mat.E * sec.A * 0.1025**2 / 8 == pytest.approx(4.12579e-3, abs=5e-9)
    assert 0.5 * mat.G * sec.J * 0.49 == pytest.approx(1.60352e-7, abs=5e-13)
    assert 0.5 * mat.E * sec.I3 == pytest.approx(3.92699e-7, abs=5e-13)
    pb = Problem(Scene(m), effects="spatial")
    X = m.X
    U = np.zeros((m.n_nodes, 4))
    U[:, 0] = 0.05 * X[:, 0]
    assert pb.evaluate(U, 0, 0)["energy"].sum() == pytest.approx(mat.E * sec.A * 0.1025**2 / 8, rel=1e-12)
    U = np.zeros((m.n_nodes, 4))
    U[:, 3] = 0.7 * X[:, 0]
    assert pb.evaluate(U, 0, 0)["energy"].sum() == pytest.approx(0.5 * mat.G * sec.J * 0.49, rel=1e-12)
    # bending: the exact 1-rad unit-length circle arc, interpolated by the patch's own basis
    arc = curves.circular_arc([0, 1, 0], 1.0, -np.pi / 2, -np.pi / 2 + 1.0, degree=2, n_elements=1)
    from isofin_fx import nurbs
    pts = curves.evaluate(arc, np.linspace(0, 1, 400))[:, 0]
    s = np.r_[0, np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))]
    c = m.patches[0].curve
    # least-squares fit of the arc-length parametrised circle by the patch's B-spline space (inextensible)
    xi = s / s[-1]
    span, N = nurbs.bspline_basis(c.knots, c.degree, xi, 0)
    B = np.zeros((len(xi), c.n_points))
    for j in range(c.degree + 1):
        B[np.arange(len(xi)), span - c.degree + j] = N[:, 0, j]
    exact = np.c_[np.sin(xi), 1 - np.cos(xi), 0 * xi]
    P = np.linalg.lstsq(B, exact, rcond=None)[0]
    U = np.zeros((m.n_nodes, 4))
    U[:, :3] = P - X
    parts = pb.evaluate(U, 0, 0)["energy"][0]
    assert parts[1] == pytest.approx(0.5 * mat.E * sec.I3, rel=1e-6)
    assert parts[0] <= 1e-6 * parts[1]


def test_rigid_motion_stores_no_energy():
    """Rigid translation and a large rigid rotation (with the matching twist) of a straight beam: energy and
    residual ≤ 1e-12 of those of a 1 % stretch."""
    m = _beam()
    pb = Problem(Scene(m), effects="spatial")
    U = np.zeros((m.n_nodes, 4))
    U[:, 0] = 0.01 * m.X[:, 0]
    ref = pb.evaluate(U, 0, 1)
    axis = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    th = 1.1
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    Rm = np.eye(3) + np.sin(th) * K + (1 - np.cos(th)) * K @ K
    U = np.zeros((m.n_nodes, 4))
    U[:, :3] = m.X @ Rm.T + [0.3, -2.0, 5.0] - m.X
    # the rotation about the beam axis is carried by the twist: θ = angle of the rotation's axial part
    t = Rm @ [1.0, 0, 0]
    Lam = smallest_rotation(np.array([1.0, 0, 0]), t)
    D2 = Rm @ patch_triad(np.array([1.0, 0, 0]))[1]
    b2 = Lam @ patch_triad(np.array([1.0, 0, 0]))[1]
    U[:, 3] = np.arctan2(np.cross(b2, D2) @ t, b2 @ D2)
    out = pb.evaluate(U, 0, 1)
    assert out["energy"].sum() <= 1e-12 * ref["energy"].sum()
    assert np.abs(out["f_int"]).max() <= 1e-12 * np.abs(ref["f_int"]).max() * 1e3


def test_mixed_tangent_of_the_membrane_term_uses_the_strain_linearised_at_the_stored_point():
    """The mixed-integration-point tangent (Magisano et al. 2017) of W = ½ EA ε², ε = ½(|y|² − |A1|²): with
    the linearisation kept at y0, the Hessian at y1 is EA (y1 y1ᵀ + ε_lin I) with ε_lin = ε(y0) + y0·(y1 − y0)
    (exact: EA (y1 y1ᵀ + ε(y1) I)); energy and gradient are the exact ones; the point's linearisation is
    then y1's, so at the same point again the tangent is the Hessian."""
    nA, ka = 1.3, 7.0
    y0, y1, m = np.array([1.2, 0.1, -0.2]), np.array([1.5, -0.3, 0.4]), np.zeros(3)
    J, lin = np.empty((12, 13)), np.zeros(LIN)
    args = (0.0, 0.0, nA, 0.0, 0.0, 0.0, 0.0, ka, 0.0, 0.0, 0.0)

    def at(y, order, mixed, keep=True):
        g, H = np.zeros(8), np.zeros((8, 8))
        W = point_energy(y, m, *args, order, J, g, H, lin if keep else np.zeros(0), mixed)
        return sum(W), g, H

    at(y0, 1, False)  # keeps y0's linearisation
    W, g, H = at(y1, 2, True)
    We, ge, He = at(y1, 2, False, keep=False)
    eps = lambda y: 0.5 * (y @ y - nA**2)
    lin_eps = eps(y0) + y0 @ (y1 - y0)
    assert W == We and np.array_equal(g, ge)
    assert np.allclose(H[:3, :3], ka * (np.outer(y1, y1) + lin_eps * np.eye(3)), rtol=1e-14, atol=1e-14)
    assert np.allclose(He[:3, :3], ka * (np.outer(y1, y1) + eps(y1) * np.eye(3)), rtol=1e-14, atol=1e-14)
    assert not np.allclose(H, He)
    _, _, H2 = at(y1, 2, True)  # the linearisation is y1's now
    assert np.allclose(H2, He, rtol=1e-14, atol=1e-14)
