"""Beam structures beyond networks (issue #22): 3-D dead and follower end moments, limit points of arc-length
runs, rigid joints at any angle.  References are closed forms derived in docs/beams.md (helix of a straight
rod under an end moment, von Mises truss, L-frame loaded out of its plane) or published benchmarks (roll-up
of a cantilever under a follower end moment into a circle: Simo & Vu-Quoc 1986, Part II, §7)."""
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from isofin_fx import benchmarks as B
from isofin_fx import curves
from isofin_fx.couples import complex_jacobian, end_frame
from isofin_fx.curves import Curve
from isofin_fx.model import Material, Model, circular_section
from isofin_fx.problem import Problem
from isofin_fx.scene import Scene
from isofin_fx.solvers import arc_length, limit_point_row, limit_points, solve


def _rot(axis, angle):
    return Rotation.from_rotvec(np.asarray(axis, float) * angle).as_matrix()


def helix(m, t0, EI, GJ, s):
    """Closed-form rod under an end moment m (3,) that is constant along it (no force): position (3,) at arc
    length s from the clamp at the origin with tangent t0, and the rotation (3, 3) of the sections there,
    R(m̂, ω s) R(t0, β s), ω = |m|/EI, β = (m·t0)(1/GJ − 1/EI) (docs/beams.md)."""
    om, mh = np.linalg.norm(m) / EI, m / np.linalg.norm(m)
    a = t0 @ mh
    e = t0 - a * mh
    b = np.linalg.norm(e)
    e /= b
    x = a * s * mh + (b / om) * (np.sin(om * s) * e + (1 - np.cos(om * s)) * np.cross(mh, e))
    return x, _rot(mh, om * s) @ _rot(t0, (m @ t0) * (1 / GJ - 1 / EI) * s)


def _cantilever(radius=1e-3, n_elements=16, degree=5, nu=0.3, direction=(1.0, 0, 0)):
    m = Model()
    sec, mat = circular_section(radius), Material(1e6, nu)
    n = m.add_patch(B.straight_patch(1.0, degree, n_elements, direction), sec, mat)
    s = Scene(m)
    s.clamp(0)
    return s, n, mat.E * sec.I2, mat.G * sec.J


@pytest.mark.parametrize("follower", [False, True])
def test_end_moment_rolls_straight_rod_into_helix(follower):
    """Straight cantilever (L = 1, r = 1e-3, ν = 0.3, p = 5 × 16) under an end moment at 60° to its axis,
    |M| L/EI = 1.5π, traced by arc length (ds = 1, landing on λ = 1; the moments are not conservative, so
    solve(), an energy minimiser, refuses them: test_failure_names_its_cause).  Dead: the rod is the helix of the constant internal moment m; follower
    (M turns with the section): the helix of m = R(t0, βL) M.  Centreline at 41 points within 2e-5 L
    (measured 9.5e-6 dead, 4.8e-6 follower) and the end section's triad within 1e-4 (measured 2.9e-5) of the
    closed form; the difference is this model's stretch–curvature coupling, O((r/ρ)²) = 5e-6 (with
    r = 1e-2 both errors are 100× larger: 9.5e-4)."""
    s, n, EI, GJ = _cantilever()
    M = 1.5 * np.pi * EI * np.array([np.cos(np.pi / 3), 0.0, np.sin(np.pi / 3)])
    (s.follower_moment if follower else s.dead_moment)(0, M)
    pb = Problem(s)
    assert pb.effects == "spatial" and not pb.symmetric
    res = arc_length(pb, ds=1.0, n_steps=100, lam_max=1.0)
    assert res[-1].lam == 1.0
    U = res[-1].U
    t0 = np.array([1.0, 0, 0])
    m_spatial = _rot(t0, (M @ t0) * (1 / GJ - 1 / EI)) @ M if follower else M
    x = s.model.X + U[:, :3]
    cv = s.model.patches[0].curve
    u = np.linspace(0, 1, 41)
    xc = curves.evaluate(Curve(cv.degree, cv.knots, x[n], cv.weights), u)
    xc = xc[:, 0] if xc.ndim == 3 else xc
    ref = np.array([helix(m_spatial, t0, EI, GJ, ui)[0] for ui in u])
    assert np.abs(xc - ref).max() <= 2e-5
    c = pb.couples[0]
    triad = c.frame.rotation(x[c.nodes], U[c.nodes, 3])[0]
    D0 = np.stack([s.couples[0].frame.T, s.couples[0].frame.A2, s.couples[0].frame.A3], axis=1)
    assert np.abs(triad - helix(m_spatial, t0, EI, GJ, 1.0)[1] @ D0).max() <= 1e-4


def test_follower_moment_rolls_cantilever_into_circle():
    """Simo & Vu-Quoc (1986) roll-up, posed in 3-D: a cantilever along (1, 1, 1)/√3 under a follower end
    moment M = 2πEI/L about an axis normal to it rolls into a full circle in its plane (spatial kinematics, arc
    length to λ = 1; p = 6 × 10, r = 1e-2).  Tip within 1e-5 L of this model's exact circle (benchmarks.mainspring_exact,
    measured 3.0e-6) and out of the plane by at most 1e-9 L (measured 1e-16)."""
    d = np.ones(3) / np.sqrt(3)
    axis = np.cross(d, [0.0, 0, 1])
    axis /= np.linalg.norm(axis)
    s, n, EI, GJ = _cantilever(radius=1e-2, degree=6, n_elements=10, direction=d)
    s.follower_moment(0, 2 * np.pi * EI * axis)
    pb = Problem(s)
    res = arc_length(pb, ds=1.0, n_steps=100, lam_max=1.0)
    assert res[-1].lam == 1.0
    sec = s.model.patches[0].section
    ex, _ = B.mainspring_exact(1.0, 1.0, EI, 1e6 * sec.A)
    tip = res[-1].U[n[-1], :3] + s.model.X[n[-1]]
    ref = ex[0] * d + ex[1] * np.cross(axis, d)
    assert np.abs(tip - ref).max() <= 1e-5
    assert abs(tip @ axis) <= 1e-9


def _tangent_check(pb, U, lam, seed=0):
    """max |A v − (R(U + h v) − R(U − h v))/(2h)| / |A v| for a random v on the free DOFs."""
    v = np.random.default_rng(seed).standard_normal(pb.n_dofs)
    v[pb.fixed] = 0.0
    v *= 1e-3 / np.abs(v).max()
    pb.evaluate(U, lam, order=2)
    Av = pb.tangent_times(v)
    h = 1e-4
    fd = (pb.evaluate(pb.nodal(pb.dofs(U) + h * v, U), lam, order=1)["residual"]
          - pb.evaluate(pb.nodal(pb.dofs(U) - h * v, U), lam, order=1)["residual"]) / (2 * h)
    return np.abs(Av - fd)[pb.free].max() / np.abs(Av[pb.free]).max()


def test_moment_and_joint_tangents_are_consistent():
    """At a deformed state of an L-frame with a rigid joint and a dead and a follower end moment, the assembled
    tangent (BAIJ, LU: the moments make it unsymmetric) times v equals the central difference of the residual
    within 1e-6 (relative; the difference's truncation error); the joint has a potential: its Hessian is
    symmetric within 1e-12 of its largest entry; the moments' load stiffness is not: max|A − Aᵀ| exceeds
    0.1 |m|/ℓ (ℓ the end leg; measured 2 |m|/ℓ).  Without the moments the problem is symmetric (SBAIJ)."""
    s, _, EI, _ = _l_frame(radius=1e-2)
    assert Problem(s).symmetric
    U = np.random.default_rng(1).uniform(-0.05, 0.05, (s.model.n_nodes, 4))
    j = s.model.joints[0]
    Hj = complex_jacobian(j.forces, s.model.X[j.nodes] + U[j.nodes, :3], U[j.nodes, 3])
    assert np.abs(Hj - Hj.T).max() <= 1e-12 * np.abs(Hj).max()
    m_dead, m_fol = np.array([0.3, -0.2, 0.5]) * EI, np.array([0.1, 0.4, -0.3]) * EI
    s.dead_moment(1, m_dead)
    s.follower_moment(1, m_fol)
    pb = Problem(s)
    assert not pb.symmetric
    U = pb.impose(U, 1.0)
    assert _tangent_check(pb, U, 1.0) <= 1e-6
    pb.evaluate(U, 1.0, order=2)
    A = pb.A.convert("dense").getDenseArray()
    ell = np.linalg.norm(np.diff(s.model.X[s.model.patches[1].nodes[-2:]], axis=0))
    assert np.abs(A - A.T).max() > 0.1 * np.linalg.norm(m_dead) / ell


# ---------------------------------------------------------------------------------------------------------
# limit points


def von_mises_truss(h=0.1, a=1.0, radius=0.05, E=1.0):
    """Two straight bars (p = 2) from (∓a, 0) to the apex (0, h), pinned; unit downward apex load.  Returns
    (scene, apex node, P_lim) with the exact limit load of this model, P_lim = 2 EA h³ / (3√3 L0³)
    (docs/beams.md: Green–Lagrange membrane strain, uniform along each bar)."""
    m = Model()
    sec, mat = circular_section(radius), Material(E)
    top = np.array([0.0, h, 0])
    n1 = m.add_patch(curves.elevate_degree(curves.line([-a, 0, 0], top), 1), sec, mat)
    n2 = m.add_patch(curves.elevate_degree(curves.line(top, [a, 0, 0]), 1), sec, mat, shared={0: n1[-1]})
    s = Scene(m)
    s.fix(n1[0], (0, 1))
    s.fix(n2[-1], (0, 1))
    s.load(n1[-1], (1,), -1.0)
    return s, n1[-1], 2 * E * sec.A * h**3 / (3 * np.sqrt(3) * np.hypot(a, h) ** 3)


def test_arc_length_reports_both_limit_points_of_von_mises_truss(tmp_path):
    """Snap-through of a shallow two-bar truss (h/a = 0.1) by arc length: the maximum and the minimum of λ are
    detected and refined to limit_tol = 1e-8; each equals ±P_lim within 1e-9 (relative; measured 3e-13 and
    2e-11) with the apex at v = h (1 ∓ 1/√3) within 1e-5 h (measured 1.4e-7 h and 2.2e-6 h: v is O(√δλ));
    the reported error estimate is below the tolerance.  The CSV of a RunWriter with row=limit_point_row holds λ_lim in the rows of the
    steps that passed them and NaN elsewhere."""
    from isofin_fx.io import read_csv
    from isofin_fx.report import RunWriter

    h = 0.1
    s, apex, P_lim = von_mises_truss(h=h)
    pb = Problem(s)
    writer = RunWriter(tmp_path, "truss", row=limit_point_row)
    writer.start(pb)
    res = arc_length(pb, ds=0.02, n_steps=40, callback=writer, stop=lambda r: -r.U[apex, 1] > 2 * h)
    lps = limit_points(res)
    assert [lp["kind"] for lp in lps] == ["maximum", "minimum"]
    for lp, sign in zip(lps, (1.0, -1.0)):
        assert lp["converged"] and lp["lam_error"] <= 1e-8 * abs(lp["lam"])
        assert lp["lam"] == pytest.approx(sign * P_lim, rel=1e-9)
        assert -lp["U"][apex, 1] == pytest.approx(h * (1 - sign / np.sqrt(3)), abs=1e-5 * h)
    table = read_csv(tmp_path / "truss.csv")
    rows = np.flatnonzero(np.isfinite(table["limit_lam"]))
    assert len(rows) == 2
    assert table["limit_lam"][rows] == pytest.approx([P_lim, -P_lim], rel=1e-9)


def test_arc_length_limit_point_of_arch():
    """DaDeppo–Schmidt clamped–hinged arch under a crown load (benchmarks.md): the one limit point is found
    and refined to 1e-8; λ_lim within 0.1 % of the published 8.973 (measured 8.9757, +0.03 %; 8.9740 with strip factor 1e4 at the crown) and not below
    the largest λ of the trace's steps."""
    s, crown = B.arch_scene()
    s.prescribed.pop((crown, 1))
    s.load(crown, (1,), -1e6 / 100.0**2)
    pb = Problem(s)
    res = arc_length(pb, ds=15.0, n_steps=200, stop=lambda r: -r.U[crown, 1] / 100.0 > 1.19)
    lps = limit_points(res)
    assert len(lps) == 1 and lps[0]["kind"] == "maximum" and lps[0]["converged"]
    assert lps[0]["lam"] == pytest.approx(B.ARCH_LIMIT, rel=1e-3)
    assert lps[0]["lam"] >= max(r.lam for r in res) - 1e-9 * B.ARCH_LIMIT


def test_arc_length_under_an_end_moment():
    """Arc length now takes end moments: the planar roll-up (r = 1e-2) traced past λ = 0.5 (half a circle)
    passes no limit point and ends on this model's exact circle within 2e-5 L (measured 6.1e-6)."""
    s = B.mainspring_scene(degree=6, n_elements=10, radius=1e-2)
    pb = Problem(s)
    res = arc_length(pb, ds=0.5, n_steps=100, lam_max=0.5)
    assert not limit_points(res)
    r = res[-1]
    sec = s.model.patches[0].section
    ex, _ = B.mainspring_exact(r.lam, 1.0, 1e6 * sec.I3, 1e6 * sec.A)
    end = s.moments[0].end
    assert np.abs(s.model.X[end, :2] + r.U[end, :2] - ex).max() <= 2e-5


# ---------------------------------------------------------------------------------------------------------
# rigid joints


def _l_frame(radius=1e-2, factor=1e4, nu=0.3):
    """L-frame in the x–y plane: member 0 from the origin along x (clamped there), member 1 from (1, 0, 0)
    along y, rigidly joined (own end nodes); p = 4 × 8 each.  Returns (scene, member-1 nodes, EI, GJ)."""
    m = Model()
    sec, mat = circular_section(radius), Material(1e6, nu)
    m.add_patch(B.straight_patch(1.0, 4, 8), sec, mat)
    c = B.straight_patch(1.0, 4, 8, direction=(0, 1, 0))
    n2 = m.add_patch(Curve(c.degree, c.knots, c.points + [1.0, 0, 0], c.weights), sec, mat)
    m.rigid_joint(0, 1, factor=factor)
    s = Scene(m)
    s.clamp(0)
    return s, n2, mat.E * sec.I2, mat.G * sec.J


def test_rigid_joint_frame_loaded_out_of_plane():
    """L-frame (two members of length L at 90°), tip load P normal to its plane (P L²/EI = 1e-4, one step):
    tip deflection P L³ (2/(3EI) + 1/GJ) — bending of both members plus the torsion of the first by the
    second's moment — within 1e-5 (measured 7.8e-7 at factor 1e4).  The joint carries the bending moment of
    member 1 into torsion of member 0: at its end, the twist PL²/GJ within 1e-5."""
    s, n2, EI, GJ = _l_frame()
    P = 1e-4 * EI
    s.load(n2[-1], (2,), P)
    pb = Problem(s)
    assert pb.effects == "spatial"
    U = solve(pb, n_steps=1)[-1].U
    assert U[n2[-1], 2] == pytest.approx(P * (2 / (3 * EI) + 1 / GJ), rel=1e-5)
    end0 = s.model.patches[0].nodes[-1]
    assert U[end0, 3] == pytest.approx(P / GJ, rel=1e-5)


def test_rigid_joint_frame_linearised():
    """The same L-frame in the linearised effect set (one solve of K₀ u = f): tip deflection
    P L³ (2/(3EI) + 1/GJ) within 1e-5, and the linear model's internal forces K₀ u (which include the joint's
    Hessian) balance the load on the free DOFs within 1e-4 P (the residual after the solve; measured
    5e-7 P, the round-off of the penalty's k u ~ 1e4 P: without the joint in K₀ u it would be ~P)."""
    s, n2, EI, GJ = _l_frame()
    P = 1e-4 * EI
    s.load(n2[-1], (2,), P)
    pb = Problem(s, effects="linearised")
    res = solve(pb)
    assert res[-1].U[n2[-1], 2] == pytest.approx(P * (2 / (3 * EI) + 1 / GJ), rel=1e-5)
    assert res[-1].residuals[1] <= 1e-4 * P


def _rigid_state(pb, Q, patches, pivot):
    """State (n_nodes, 4) moving the nodes of ``patches`` rigidly by the rotation Q about ``pivot`` (3,), with
    the twists that turn their (straight) members' sections by Q too."""
    m = pb.scene.model
    U = np.zeros((pb.n_nodes, 4))
    for k in patches:
        pt = m.patches[k]
        U[pt.nodes, :3] = (m.X[pt.nodes] - pivot) @ Q.T + pivot - m.X[pt.nodes]
        f = end_frame(m, k, "end")
        x = m.X[f.nodes] + U[f.nodes, :3]
        Lam0 = f.rotation(x, np.zeros(2))[0]
        target = Q @ np.stack([f.T, f.A2, f.A3], axis=1)
        U[pt.nodes, 3] = np.arctan2(target[:, 1] @ Lam0[:, 2], target[:, 1] @ Lam0[:, 1]) * f.sign
    return U


def test_rigid_joint_stores_no_energy_in_rigid_rotation_and_holds_every_axis():
    """A rigid rotation of the whole L-frame by 50° about an oblique axis stores at most 1e-12 k_rot (every
    term is objective; measured ~1e-16 k_rot), while turning member 1 alone by 0.1 rad about x, y or z (its
    own axis) stores the joint's 2 k_rot (1 − cos 0.1) within 1e-9 (relative): all three rotation components
    are held, including the one a shared node's twist confuses."""
    s, n2, EI, GJ = _l_frame()
    s.prescribed.clear()
    pb = Problem(s, effects="spatial")
    k = pb.joints[0].k_rot
    Q = _rot(np.array([1.0, 2, 3]) / np.sqrt(14), np.radians(50))
    U = _rigid_state(pb, Q, (0, 1), np.zeros(3))
    assert abs(pb.evaluate(U, 0.0, order=0)["energy"].sum()) <= 1e-12 * k
    for axis in np.eye(3):
        U = _rigid_state(pb, _rot(axis, 0.1), (1,), np.array([1.0, 0, 0]))
        assert pb.evaluate(U, 0.0, order=0)["energy"].sum() == pytest.approx(2 * k * (1 - np.cos(0.1)), rel=1e-9)


# ---------------------------------------------------------------------------------------------------------
# loads anywhere


@pytest.mark.parametrize("knot", [False, True])
def test_point_load_between_nodes(knot):
    """Cantilever (p = 3 × 8, L = 1) with a force P and a torque T at s = a = 0.37, inside a span, by
    Scene.load_at (small loads, linear regime: P L²/EI = 1e-6).  Tip deflection P a²(3L − a)/(6EI) and tip
    twist T a/GJ within 1e-9 (the spline represents the response to a tip load exactly, so by reciprocity
    these are exact: measured 3e-15); the deflection under the load, P a³/(3EI), within 1e-4 (measured
    2.5e-5: the jump of the exact w‴ at a lies inside a span), and within 1e-9 with a knot of multiplicity
    p − 1 at a (curves.insert_knot; measured 1e-14)."""
    a = 0.37
    m = Model()
    sec, mat = circular_section(1e-2), Material(1e6, 0.3)
    c = B.straight_patch(1.0, 3, 8)
    if knot:
        c = curves.insert_knot(c, a, 2)
    n = m.add_patch(c, sec, mat)
    s = Scene(m)
    s.clamp(0)
    EI, GJ = mat.E * sec.I2, mat.G * sec.J
    P, T = 1e-6 * EI, 1e-6 * GJ
    s.load_at(0, a, (0, 0, P), torque=T)
    U = solve(Problem(s), n_steps=1)[-1].U
    assert U[n[-1], 2] == pytest.approx(P * a**2 * (3 - a) / (6 * EI), rel=1e-9)
    assert U[n[-1], 3] == pytest.approx(T * a / GJ, rel=1e-9)
    w_a = curves.evaluate(Curve(c.degree, c.knots, U[n, :3], c.weights), [a])[0, 0, 2]
    assert w_a == pytest.approx(P * a**3 / (3 * EI), rel=1e-9 if knot else 1e-4)


def _free_stretch_cantilever(direction, Q):
    """Cantilever (p = 6 × 10, r = 1e-2) along ``direction`` with a free-stretch clamp, tip force
    Q (0.3e-3 EA, 2 EI, EI) (stretch and bending in two planes), 4 steps: (tip, neighbour) displacements in
    the beam's own axes (Qᵀ u)."""
    m = Model()
    sec, mat = circular_section(1e-2), Material(1e6, 0.3)
    n = m.add_patch(B.straight_patch(1.0, 6, 10, direction), sec, mat)
    s = Scene(m)
    s.clamp(0, free_stretch=True)
    s.load(n[-1], (0, 1, 2), Q @ np.array([0.3e-3 * mat.E * sec.A, 2 * mat.E * sec.I2, mat.E * sec.I2]))
    U = solve(Problem(s), n_steps=4)[-1].U
    return Q.T @ U[n[-1], :3], Q.T @ U[n[1], :3]


def test_free_stretch_clamp_at_any_tangent():
    """The free-stretch clamp of a cantilever along (1, 2, 2)/3 (direction held by a penalty, hold_factor
    1e6) gives the rotated answer of the same cantilever along x (the exact clamp: transverse components of
    the neighbour prescribed) within 2e-8 L (measured 2.7e-9; 2.7e-7 at hold_factor 1e4, ∝ 1/factor); the
    neighbour stretches freely (axial displacement as along x within 1e-9 L) and moves normal to the
    tangent by ≤ 1e-9 L (measured 1.6e-10)."""
    d = np.array([1.0, 2, 2]) / 3
    e2 = np.cross(d, [0, 0, 1.0])
    e2 /= np.linalg.norm(e2)
    Q = np.stack([d, e2, np.cross(d, e2)], axis=1)
    tip_x, nb_x = _free_stretch_cantilever((1.0, 0, 0), np.eye(3))
    tip, nb = _free_stretch_cantilever(d, Q)
    assert np.abs(tip - tip_x).max() <= 2e-8
    assert abs(nb[0] - nb_x[0]) <= 1e-9 and nb_x[0] > 1e-6
    assert np.abs(nb[1:]).max() <= 1e-9


# ---------------------------------------------------------------------------------------------------------
# failure modes name their cause


def _along_axis_moment():
    s, *_ = _cantilever(radius=1e-2, n_elements=2, degree=3)
    s.end_moment(0, 1.0, axis=(1, 0, 0))


def _shared_joint():
    m = Model()
    sec, mat = circular_section(1e-2), Material(1.0)
    n1 = m.add_patch(curves.line([0, 0, 0], [1, 0, 0], degree=2), sec, mat)
    m.add_patch(curves.line([1, 0, 0], [1, 1, 0], degree=2), sec, mat, shared={0: n1[-1]})
    m.rigid_joint(0, 1)


def _solve_couple():
    s, *_ = _cantilever(radius=1e-2, n_elements=2, degree=3)
    s.follower_moment(0, [0.0, 0, 1e-3])
    solve(Problem(s), n_steps=1)


def _torsion_free_couple():
    s, *_ = _cantilever(radius=1e-2, n_elements=2, degree=3)
    s.dead_moment(0, [0.0, 0, 1e-3])
    Problem(s, effects="torsion-free")


CASES = {
    "end moment about the beam's axis": (_along_axis_moment, "along the end tangent.*dead_moment or "
                                                             "Scene.follower_moment"),
    "rigid joint at a shared node": (_shared_joint, "share their joint node 2.*own end node"),
    "3-D moment without the twist DOF": (_torsion_free_couple, "no twist DOF.*'spatial'"),
    "solve() of a non-conservative scene": (_solve_couple, "non-conservative end moments.*arc_length"),
    "moment of the wrong shape": (lambda: _cantilever(n_elements=2, degree=3)[0].dead_moment(0, [1.0, 2]),
                                  "finite 3-vector"),
    "free-stretch hold factor": (lambda: _cantilever(n_elements=2, degree=3, direction=(1.0, 1, 0))[0].clamp(
        0, free_stretch=True, hold_factor=-1.0), "hold_factor must be finite and > 0"),
    "rigid joint on a missing patch": (lambda: Model().rigid_joint(0, 1), "patch 0 does not exist"),
    "point load outside the patch": (lambda: _cantilever(n_elements=2, degree=3)[0].load_at(0, 1.5, (0, 1.0, 0)),
                                     r"u = 1.5 lies outside patch 0's parameter range \[0.0, 1.0\]"),
    "arc-length limit tolerance": (lambda: arc_length(Problem(von_mises_truss()[0]), ds=0.1, n_steps=1,
                                                      limit_tol=0.0), "limit_tol"),
}


@pytest.mark.parametrize("case", CASES)
def test_failure_names_its_cause(case):
    fn, pattern = CASES[case]
    with pytest.raises(ValueError, match=pattern):
        fn()


@pytest.mark.mpi
def test_structures_on_two_ranks_match_serial(tmp_path):
    """A spatial frame with a rigid joint at a kink, a dead and a follower end moment and an oblique
    free-stretch clamp (tests/mpi_structures_check.py, arc length to λ = 1) on 2 ranks: the state equals the
    serial one within 1e-10 of its largest entry (measured 3e-13)."""
    from pathlib import Path

    from mpi_launch import run_mpi

    script = Path(__file__).resolve().parent / "mpi_structures_check.py"
    run_mpi(0, script, tmp_path / "serial.npz")
    run_mpi(2, script, tmp_path / "two.npz")
    a, b = np.load(tmp_path / "serial.npz"), np.load(tmp_path / "two.npz")
    assert int(b["n_ranks"]) == 2
    assert np.abs(a["U"] - b["U"]).max() <= 1e-10 * np.abs(a["U"]).max()
