"""Circular arcs of any sweep up to a full circle as one patch (issue #22): exact geometry, a C¹ basis by
extraction at the segments' C⁰ knots (curves.circular_arc, Curve.smooth_knots, nurbs.smooth_extraction), and
mechanics against closed forms and against the same arc built of several patches joined by bending strips."""
import numpy as np
import pytest

from isofin_fx import benchmarks as B
from isofin_fx import curves, nurbs
from isofin_fx.curves import Curve, circular_arc, evaluate, node_basis
from isofin_fx.io import Sampler
from isofin_fx.model import Material, Model, circular_section
from isofin_fx.problem import Problem
from isofin_fx.scene import Scene
from isofin_fx.solvers import arc_length, solve

NORMAL = np.array([1.0, 2.0, 2.0]) / 3.0
X_AXIS = np.cross(NORMAL, [0.0, 0.0, 1.0]) / np.linalg.norm(np.cross(NORMAL, [0.0, 0.0, 1.0]))


def _one_sided(c, u, side):
    """Full NURBS basis (3, n_points) (value, first, second derivative) at the knot u from the element on
    the left or right."""
    p = c.degree
    intervals, first = nurbs.elements(c.knots, p)
    e = int(np.flatnonzero(intervals[:, 1] == u)[0]) + (side == "right")
    C = nurbs.bezier_extraction(c.knots, p)[e:e + 1]
    w = c.weights[first[e]:first[e] + p + 1][None]
    R = nurbs.element_basis(C, w, intervals[e:e + 1], [1.0 if side == "left" else 0.0], 2)[0, 0]
    full = np.zeros((3, c.n_points))
    full[:, first[e]:first[e] + p + 1] = R
    return full


@pytest.mark.parametrize("sweep_deg, degree, n_elements, segments",
                         [(190, 2, 2, 2), (270, 3, 6, 3), (360, 4, 8, 4), (360, 6, 3, 3), (-300, 5, 10, 5)])
def test_long_arc_is_one_exact_patch(sweep_deg, degree, n_elements, segments):
    """One patch: every point within 1e-14 relative of the circle (measured 1.1e-15) and in its plane, the
    ends and end tangents exact, the angle monotonic over the whole sweep; n_elements equal spans, the
    fewest segments of <= 120° whose count divides n_elements, their joints the smooth knots."""
    center, r = np.array([1.0, -2.0, 0.5]), 2.5
    start = 0.3
    end = start + np.radians(sweep_deg)
    c = circular_arc(center, r, start, end, degree, n_elements, normal=NORMAL, x_axis=X_AXIS)
    e2 = np.cross(NORMAL, X_AXIS)
    assert c.degree == degree and c.n_elements == n_elements
    assert np.allclose(np.unique(c.knots), np.linspace(0, 1, n_elements + 1), rtol=0, atol=1e-15)
    assert np.array_equal(c.smooth_knots, np.arange(1, segments) / segments)
    assert c.n_nodes == c.n_points - (segments - 1)
    x = evaluate(c, np.linspace(0, 1, 4001), 1)
    rel = x[:, 0] - center
    assert np.abs(np.linalg.norm(rel, axis=1) / r - 1).max() <= 1e-14
    assert np.abs(rel @ NORMAL).max() <= 1e-14 * r
    s = np.sign(sweep_deg)
    for i, a in ((0, start), (-1, end)):
        assert np.abs(x[i, 0] - center - r * (np.cos(a) * X_AXIS + np.sin(a) * e2)).max() <= 1e-14 * r
        t = x[i, 1] / np.linalg.norm(x[i, 1])
        assert np.abs(t - s * (-np.sin(a) * X_AXIS + np.cos(a) * e2)).max() <= 1e-14
    angle = np.unwrap(np.arctan2(rel @ e2, rel @ X_AXIS))
    assert np.all(s * np.diff(angle) > 0)
    assert abs(angle[-1] - angle[0] - (end - start)) <= 1e-13


@pytest.mark.parametrize("sweep_deg, degree, n_elements", [(190, 2, 2), (270, 3, 6), (360, 4, 8), (360, 6, 12)])
def test_reduced_basis_is_c1_partition_of_unity(sweep_deg, degree, n_elements):
    """At every smooth knot the one-sided first derivatives of the reduced basis R Z agree to round-off
    (<= 1e-13 of their size, measured 4e-16) while those of the NURBS basis jump by O(1) (C⁰), and the
    geometry is C¹ (1e-14); the second derivatives still jump (C¹, not C²).  R Z is a partition of unity
    (1e-13; derivatives sum to 0 within 1e-12 of their size) and reproduces the curve and its first two
    derivatives from the node points (1e-13 relative)."""
    c = circular_arc([0.0, 0.0], 1.0, 0.0, np.radians(sweep_deg), degree, n_elements)
    Z = c.node_matrix
    assert np.allclose(Z.sum(axis=1), 1.0, rtol=0, atol=1e-15)
    for u in c.smooth_knots:
        left, right = _one_sided(c, u, "left"), _one_sided(c, u, "right")
        scale = np.abs(left[1]).max()
        assert np.abs(left[1] - right[1]).max() >= 0.5 * scale  # the NURBS basis is C0 here
        red_l, red_r = left @ Z, right @ Z
        assert np.abs(red_l[0] - red_r[0]).max() <= 1e-15
        assert np.abs(red_l[1] - red_r[1]).max() <= 1e-13 * np.abs(red_l[1]).max()
        assert np.abs(red_l[2] - red_r[2]).max() >= 0.1 * np.abs(red_l[2]).max()
        d_l, d_r = left[1] @ c.points, right[1] @ c.points
        assert np.linalg.norm(d_l - d_r) <= 1e-14 * np.linalg.norm(d_l)
    u = np.linspace(0, 1, 3001)
    idx, R = node_basis(c, u, 2)
    assert np.abs(R[:, 0].sum(axis=1) - 1).max() <= 1e-13
    for k in (1, 2):
        assert np.abs(R[:, k].sum(axis=1)).max() <= 1e-12 * np.abs(R[:, k]).max()
    X = np.einsum("mkj,mjd->mkd", R, c.node_points[idx])
    ref = evaluate(c, u, 2)
    for k in range(3):
        assert np.abs(X[:, k] - ref[:, k]).max() <= 1e-13 * np.abs(ref[:, k]).max()


def test_smooth_curves_refine_elevate_and_refuse():
    """refine and elevate_degree keep the smooth knots and the curve (1e-14); a knot cannot be inserted at a
    smooth knot (multiplicity), a smooth knot must be a knot of multiplicity p of a curve that is C¹ there,
    and with_node_points rebuilds the joint control points from the nodes."""
    c = circular_arc([0.0, 0.0], 1.0, 0.0, 1.5 * np.pi, 3, 3)
    u = np.linspace(0, 1, 501)
    for d in (curves.refine(c, 3), curves.elevate_degree(c, 2)):
        assert np.array_equal(d.smooth_knots, c.smooth_knots)
        assert np.abs(evaluate(d, u, 1) - evaluate(c, u, 1)).max() <= 1e-13
        assert d.n_nodes == d.n_points - 2
    with pytest.raises(ValueError, match="multiplicity"):
        curves.insert_knot(c, c.smooth_knots[0])
    with pytest.raises(ValueError, match="multiplicity p = 3"):
        Curve(c.degree, c.knots, c.points, c.weights, [0.5])
    bent = c.points.copy()
    j = np.setdiff1d(np.arange(c.n_points), c.node_indices)[0]
    bent[j] += [0.0, 0.0, 1e-3]
    with pytest.raises(ValueError, match="not C1 at smooth knot"):
        Curve(c.degree, c.knots, bent, c.weights, c.smooth_knots)
    with pytest.raises(ValueError, match="degree >= 2"):
        Curve(1, [0, 0, 0.5, 1, 1], np.eye(3), None, [0.5])
    same = c.with_node_points(c.node_points)
    assert np.abs(same.points - c.points).max() <= 1e-15
    with pytest.raises(ValueError, match="node points"):
        c.with_node_points(c.points)


@pytest.mark.parametrize("args, match", [
    (([0, 0], 1.0, 0.0, 2 * np.pi + 1e-6), r"0 < \|sweep\| <= 2 pi"),
    (([0, 0], 1.0, 0.0, -6.3), r"0 < \|sweep\| <= 2 pi"),
    (([0, 0], 1.0, 2.0, 2.0), r"0 < \|sweep\| <= 2 pi"),
    (([0, 0], np.nan, 0.0, 1.0), "radius must be finite"),
    (([0, 0], -1.0, 0.0, 1.0), "radius must be finite"),
    (([0, 0], 1.0, np.nan, 1.0), "angles must be finite"),
    (([0, 0], 1.0, 0.0, np.inf), "angles must be finite"),
])
def test_long_arc_bad_input(args, match):
    with pytest.raises(ValueError, match=match):
        circular_arc(*args)


def test_long_arc_needs_enough_elements():
    """A full circle is at least 3 segments of <= 120°, one element each."""
    with pytest.raises(ValueError, match="n_elements must be >= 3, got 2"):
        circular_arc([0, 0], 1.0, 0.0, 2 * np.pi, 4, 2)
    assert circular_arc([0, 0], 1.0, 0.0, 2 * np.pi, 4, 3).smooth_knots.size == 2
    assert circular_arc([0, 0], 1.0, 0.0, 2 * np.pi, 4, 7).smooth_knots.size == 6  # 7 is prime


def test_unrolling_one_patch_converges_and_matches_strips():
    """A 270° arc (L = 1, r = 1e-3, p = 4) clamped at one end, unrolled to a straight line by the end moment
    M = EI φ0 in 8 steps (planar): tip within the closed form (benchmarks.unroll_exact: pure bending of a
    curved rod, a circle of changed curvature at every step) at the rate ≥ h^5 (measured 7.1e-3, 1.4e-4,
    6.9e-7 at 6, 12, 24 elements: rates 5.6, 7.7); three 90° patches with strips (factor 1e6) on the same
    mesh give the same errors within 10 % (measured 6.4e-3, 1.4e-4)."""
    err, rot = [], []
    for n in (6, 12, 24):
        r = B.run_unroll(sweep=1.5 * np.pi, degree=4, n_elements=n, n_steps=8)
        assert r["effects"] == "planar" and len(r["rows"]) == 8
        err.append(r["max_err"])
        rot.append(r["max_rot_err"])
    assert err[-1] <= 1e-6 and rot[-1] <= 2e-6
    assert np.all(np.log2(np.array(err[:-1]) / err[1:]) >= 5.0)
    for n, e in ((2, err[0]), (4, err[1])):
        strips = B.run_unroll(sweep=1.5 * np.pi, degree=4, n_elements=n, patches=3, strip_factor=1e6, n_steps=8)
        assert strips["max_err"] == pytest.approx(e, rel=0.1)


def test_full_circle_unrolls_to_a_line():
    """A full circle as one patch (p = 4, 32 elements: 4 segments) unrolls to the straight segment [0, L]:
    tip within 1e-6 L of the closed form at all 8 steps (measured 3.8e-7) and rotation within 2e-6
    (measured 1.3e-6); four 90° patches with strips (1e6) on the same mesh: 3.6e-7."""
    r = B.run_unroll(sweep=2 * np.pi, degree=4, n_elements=32, n_steps=8)
    assert r["max_err"] <= 1e-6 and r["max_rot_err"] <= 2e-6
    assert np.abs(np.array(r["rows"][-1]["tip"]) - [1.0, 0.0]).max() <= 1e-6


def _hook(sweep, degree, n_elements, patches=1, load=1e-6):
    """Arc of radius 1 (r = 1e-2, ν = 0.3) in the oblique plane NORMAL, clamped at its start, under a dead
    tip force out of its plane, F = load·EI/R²: (tip deflection along NORMAL, Castigliano's value
    F R³ ∫0^Θ [sin²φ/EI + (1 − cos φ)²/GJ] dφ of the linear Kirchhoff rod)."""
    sec, mat = circular_section(1e-2), Material(1e6, 0.3)
    pieces = [circular_arc([0, 0, 0], 1.0, i * sweep / patches, (i + 1) * sweep / patches, degree, n_elements,
                           normal=NORMAL, x_axis=X_AXIS) for i in range(patches)]
    m = Model()
    last = B._chain(m, pieces, sec, mat, 1e6)
    s = Scene(m)
    s.clamp(0)
    tip = m.patches[last].nodes[-1]
    EI, GJ = mat.E * sec.I2, mat.G * sec.J
    F = load * EI
    s.load(tip, (0, 1, 2), tuple(F * NORMAL))
    pb = Problem(s)
    assert pb.effects == "spatial"
    res = solve(pb, n_steps=1)
    T = sweep
    exact = F * ((T / 2 - np.sin(2 * T) / 4) / EI + (1.5 * T - 2 * np.sin(T) + np.sin(2 * T) / 4) / GJ)
    return res[-1].U[tip, :3] @ NORMAL, exact


def test_hook_out_of_plane_bending_and_torsion():
    """270° and 360° arcs in an oblique plane under an out-of-plane tip force (bending and torsion coupled,
    frames carried past 180° segment by segment): deflection converges to the linear Kirchhoff value at
    ≥ h^5 (270°, p = 4: relative errors 3.6e-5, 8.4e-7, 1.0e-8 at 6, 12, 24 elements), within 1e-7 at the
    finest; three 90° patches with strips (1e6) on the same mesh agree within 1e-7 relative (measured 1.3e-8);
    full circle, p = 5 × 16: 3.6e-8."""
    errs = []
    for n in (6, 12, 24):
        d, ex = _hook(1.5 * np.pi, 4, n)
        errs.append(abs(d / ex - 1))
    assert errs[-1] <= 1e-7
    assert np.all(np.log2(np.array(errs[:-1]) / errs[1:]) >= 5.0)
    one, _ = _hook(1.5 * np.pi, 4, 12)
    three, _ = _hook(1.5 * np.pi, 4, 4, patches=3)
    assert abs(one / three - 1) <= 1e-7
    d, ex = _hook(2 * np.pi, 5, 16)
    assert abs(d / ex - 1) <= 1e-7


def test_full_circle_unrolls_in_3d_under_a_follower_moment():
    """The full circle in the oblique plane (r = 1e-2, p = 5 × 8), spatial kinematics, follower moment
    about the plane's normal, arc length to λ = 1 (ds = 0.25): straight within 1e-5 L of the closed form
    (measured 3.7e-6; four patches with strips: 3.3e-6) and in the plane within 1e-12.  (With ds = 1 the
    corrector lands on a spurious discrete equilibrium with a compressed, looped element — the stretch–
    bending coupling of the model; a single 170° Bézier patch of 2 elements does the same, so it is not
    the extraction.)"""
    sweep, L = 2 * np.pi, 1.0
    rho = L / sweep
    e2 = np.cross(NORMAL, X_AXIS)
    sec, mat = circular_section(1e-2), Material(1e6, 0.3)
    m = Model()
    nodes = m.add_patch(circular_arc(rho * e2, rho, -np.pi / 2, 1.5 * np.pi, 5, 8, normal=NORMAL, x_axis=X_AXIS),
                        sec, mat)
    s = Scene(m)
    s.clamp(0)
    EI = mat.E * sec.I3
    s.follower_moment(0, -EI * sweep / L * NORMAL)
    pb = Problem(s)
    res = arc_length(pb, ds=0.25, n_steps=200, lam_max=1.0)
    assert res[-1].lam == 1.0
    x = m.X + res[-1].U[:, :3]
    ex, _ = B.unroll_exact(1.0, L, sweep, EI, mat.E * sec.A)
    assert np.abs(x[nodes[-1]] - ex[0] * X_AXIS).max() <= 1e-5
    assert np.abs((x - m.X[0]) @ NORMAL).max() <= 1e-12
    # the deformed patch is the straight segment along X_AXIS everywhere, not just at the tip
    xc = evaluate(m.patches[0].curve.with_node_points(x[nodes]), np.linspace(0, 1, 101))[:, 0]
    assert np.abs(np.cross(xc, X_AXIS)).max() <= 2e-5


def test_ring_sampler_and_point_load():
    """Output and loads see the reduced basis: the Sampler's points of a one-patch ring lie on the circle
    (1e-14) and its rows sum to 1; a point load inside an element next to a smooth knot distributes the
    whole force over the nodes (sum 1e-15) with consistent weights R̃(u)."""
    m = Model()
    c = circular_arc([0, 0, 0], 2.0, 0.0, 2 * np.pi, 4, 8)
    nodes = m.add_patch(c, circular_section(1e-2), Material(1e6))
    assert len(nodes) == c.n_nodes == m.n_nodes
    smp = Sampler(m)
    assert np.abs(np.linalg.norm(smp.points, axis=1) / 2.0 - 1).max() <= 1e-14
    assert np.abs(np.asarray(smp.S.sum(axis=1)).ravel() - 1).max() <= 1e-14
    s = Scene(m)
    u = c.smooth_knots[0] - 0.3 / 8
    s.load_at(0, u, force=(1.0, 2.0, 3.0))
    idx, F = s.point_loads[-1]
    assert np.abs(F[:, :3].sum(axis=0) - [1, 2, 3]).max() <= 1e-14
    local, R = node_basis(c, [u])
    assert np.array_equal(idx, nodes[local[0]])
    assert np.abs(F[:, 0] - R[0, 0]).max() <= 1e-15


def test_ring_run_writes_xdmf(tmp_path):
    """A one-patch ring unrolled with a RunWriter: XDMF/CSV of every step; the sampled deformed points of the
    last step lie on the straight line within 1e-5 L (p = 4, 16 elements in 4 segments: measured 8e-7)."""
    from isofin_fx.report import RunWriter

    s = B.unroll_scene(sweep=2 * np.pi, degree=4, n_elements=16)
    pb = Problem(s)
    writer = RunWriter(tmp_path, "ring")
    res = solve(pb, n_steps=4, callback=writer, history=writer.start(pb))
    assert (tmp_path / "ring.xdmf").is_file() and (tmp_path / "ring.csv").is_file()
    assert len((tmp_path / "ring.csv").read_text().splitlines()) == 1 + len(res)
    x = writer._smp.points + writer._smp.displacement(res[-1].U)
    assert np.abs(x[:, 1]).max() <= 1e-5 and np.abs(x[:, 0].max() - 1.0) <= 1e-5
