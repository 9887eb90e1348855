"""Network → beam model: exact junction arcs, strips, counts, trimming, undulation, objectivity, bad input."""
from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from isofin_fx import curves
from isofin_fx.checks import ModelWarning
from isofin_fx.curves import Curve, evaluate
from isofin_fx.junctions import PERIODS, Undulation, build_model, junction_order
from isofin_fx.model import ROLES
from isofin_fx.network import FibreNetwork, load_mat, voronoi_network
from isofin_fx.problem import Problem
from isofin_fx.scene import Scene
from isofin_fx.solvers import NewtonOptions, solve
from reference_data import reference_network

ULP = np.finfo(float).eps  # ulp of coordinates in [1, 2); coordinates here are in [0, 1]


@pytest.fixture(scope="module")
def case2():
    net = load_mat(reference_network("straight", "Case2.mat"))
    return net, build_model(net, radius=1e-3)


@pytest.fixture(scope="module")
def small():
    net = voronoi_network(30, 1)
    return net, build_model(net, radius=1e-3)


def _local(curve, J):
    """The curve with control points relative to J (exact subtraction for points within a factor 2)."""
    return Curve(curve.degree, curve.knots, curve.points - J, curve.weights)


def _arc_errors(nm, n_u=201):
    """Per arc: (corner angle α, max |dist − ρ| over n_u points, ρ = δ tan(α/2), tangent errors at both
    ends against the fibres' own end tangents)."""
    model = nm.model
    out = []
    u = np.linspace(0.0, 1.0, n_u)
    for jn in nm.junctions:
        for pid, (k, m) in zip(jn.arcs, jn.pairs):
            c = _local(model.patches[pid].curve, jn.point)
            dk, dm = jn.directions[k], jn.directions[m]
            alpha = math.acos(np.clip(dk @ dm, -1, 1))
            rho = nm.delta * math.tan(alpha / 2)
            bis = (dk + dm) / np.linalg.norm(dk + dm)
            centre = nm.delta / math.cos(alpha / 2) * bis
            X = evaluate(c, u, nder=1)
            dist_err = np.abs(np.linalg.norm(X[:, 0] - centre, axis=1) - rho).max()
            # the fibres' end tangents (pointing away from J) from their own end legs
            tang = []
            for q in (k, m):
                fp = model.patches[nm.fibre_patch[jn.fibres[q]]]
                a, b = (0, 1) if fp.nodes[0] == jn.end_nodes[q] else (-1, -2)
                leg = fp.curve.points[b] - fp.curve.points[a]
                tang.append(leg / np.linalg.norm(leg))
            t0 = X[0, 1] / np.linalg.norm(X[0, 1])
            t1 = X[-1, 1] / np.linalg.norm(X[-1, 1])
            out.append((alpha, rho, dist_err, np.linalg.norm(t0 + tang[0]), np.linalg.norm(t1 - tang[1])))
    return np.array(out)


# ----------------------------------------------------------------------------------------------------------
# exact arcs
# ----------------------------------------------------------------------------------------------------------

def _star(directions, J=(0.5, 0.5, 0.5), arm=0.3):
    """A network of one junction at J with arms of length ``arm`` along the directions."""
    d = np.asarray(directions, float)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    nodes = np.vstack([J, np.asarray(J) + arm * d])
    fibres = np.array([[0, k + 1] for k in range(len(d))])
    return FibreNetwork(nodes, fibres)


@pytest.mark.parametrize("valence", [2, 3, 4, 5, 6])
def test_star_junction_arcs_are_circular_and_tangent(valence):
    """A single junction (J = (½,½,½), random 3-D arms ≥ 25° apart): every arc is the circle of radius
    δ tan(α/2) about J + δ/cos(α/2) · bisector to 1e-12 relative at 201 points, and tangent to both fibres
    to 1e-12 (arc end tangents vs the fibres' end legs)."""
    rng = np.random.default_rng(valence)
    while True:
        d = rng.standard_normal((valence, 3))
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        c = d @ d.T
        np.fill_diagonal(c, -1)
        if c.max() < math.cos(math.radians(25)):
            break
    nm = build_model(_star(d), radius=1e-3)
    err = _arc_errors(nm)
    assert len(err) == (1 if valence == 2 else valence)
    assert np.all(err[:, 2] <= 1e-12 * err[:, 1])
    assert np.all(err[:, 3:] <= 1e-12)


def test_network_arcs_are_circular_and_tangent(case2):
    """Case2 (543 arcs, corner angles 10°–175°): radius error ≤ 1e-12 ρ + 2 ulp(1) (the round-off of the
    unit-box coordinates themselves, which for the narrowest arcs, ρ = 2.6e-5, is 1e-11 ρ) at 201 points
    per arc, and end tangents parallel to the fibres' end legs to 1e-11 (rounding of legs h/5 long)."""
    net, nm = case2
    err = _arc_errors(nm)
    assert len(err) == nm.counts["arcs"] == 543
    assert np.all(err[:, 2] <= 1e-12 * err[:, 1] + 2 * ULP)
    assert np.median(err[:, 2] / err[:, 1]) <= 1e-12
    assert np.all(err[:, 3:] <= 1e-11)


def test_arc_weights_and_interior_points():
    """The arc of §5.7: cps A, (A + wJ)/(1+w), (wJ + B)/(1+w), B with weights 1, (1+w)/2, (1+w)/2, 1 and
    w = sin(α/2) (to 1e-13: w comes from the rounded legs of length δ = 3e-3), for a 60° corner."""
    d = np.array([[1.0, 0, 0], [0.5, math.sqrt(3) / 2, 0]])
    nm = build_model(_star(d), radius=1e-3)
    arc = nm.model.patches[nm.arcs[0]].curve
    J = nm.junctions[0].point
    A, B = arc.points[0], arc.points[-1]
    w = math.sin(math.radians(30))
    assert np.allclose(arc.weights, [1, (1 + w) / 2, (1 + w) / 2, 1], rtol=0, atol=1e-13)
    assert np.allclose(arc.points[1], (A + w * J) / (1 + w), rtol=0, atol=1e-15)
    assert np.allclose(arc.points[2], (w * J + B) / (1 + w), rtol=0, atol=1e-15)
    assert np.allclose(arc.knots, [0, 0, 0, 0.5, 1, 1, 1])


# ----------------------------------------------------------------------------------------------------------
# topology of the model
# ----------------------------------------------------------------------------------------------------------

def _independent_skips(net, min_angle=10.0):
    """Junction pair count and skipped pairs with an independent ordering: PCA plane by SVD, angles by
    atan2 of the projections on two in-plane axes."""
    x, f = net.nodes, net.fibres
    face = net.face_mask
    val = net.valence
    pairs = skipped = 0
    for j in np.flatnonzero(~face & (val >= 2)):
        d = []
        for a, b in f[(f == j).any(axis=1)]:
            o = b if a == j else a
            d.append((x[o] - x[j]) / np.linalg.norm(x[o] - x[j]))
        d = np.array(d)
        n = len(d)
        if n == 2:
            cyc = [(0, 1)]
        else:
            _, _, vt = np.linalg.svd(d)
            e1, e2 = vt[0], vt[1]
            order = np.argsort(np.arctan2(d @ e2, d @ e1))
            cyc = [(order[k], order[(k + 1) % n]) for k in range(n)]
        pairs += len(cyc)
        skipped += sum(d[a] @ d[b] > math.cos(math.radians(min_angle)) for a, b in cyc)
    return pairs, skipped


@pytest.mark.parametrize("which", ["case2", "small"])
def test_counts_match_the_network(which, request):
    """Junctions by valence = interior nodes of valence ≥ 2 (Case2: {2: 28, 3: 114, 4: 37, 5: 3, 6: 2});
    arcs = Σ (valence, 1 for valence 2) − pairs below 10° (recounted independently); strips = 2 × arcs;
    patches = fibres + arcs + strips; nodes = Σ (n_el + p) over fibres − shared face-node duplicates
    + 2 per arc (every arc owns its two interior control points)."""
    net, nm = request.getfixturevalue(which)
    face, val = net.face_mask, net.valence
    expect = {int(v): int(((~face) & (val == v)).sum()) for v in range(2, val.max() + 1)}
    expect = {v: n for v, n in expect.items() if n}
    assert nm.counts["junctions_by_valence"] == expect
    if which == "case2":
        assert expect == {2: 28, 3: 114, 4: 37, 5: 3, 6: 2}
    pairs, skipped = _independent_skips(net)
    assert pairs == sum(n * (1 if v == 2 else v) for v, n in expect.items())
    assert nm.counts["skipped_arcs"] == skipped
    assert nm.counts["arcs"] == len(nm.arcs) == pairs - skipped
    assert nm.counts["strips"] == len(nm.strips) == 2 * len(nm.arcs)
    roles = [p.role for p in nm.model.patches]
    assert roles.count("fibre") == net.n_fibres and roles.count("arc") == len(nm.arcs)
    assert roles.count("strip") == len(nm.strips)
    # node count
    n_cp = sum(nm.model.patches[p].curve.n_points for p in nm.fibre_patch)
    dup = int((val[face] - 1).sum())
    assert nm.model.n_nodes == n_cp - dup + 2 * len(nm.arcs)


def test_arcs_share_only_fibre_ends_and_strips_are_straight(case2):
    """Each arc shares exactly its two end nodes with fibres (the trimmed ends A_k), owns its interior
    nodes (used by no other arc or fibre, only by its own two strips); each strip is [C_k, A_k, P_k] with C_k
    a fibre node next to A_k and collinear to 1e-9 relative (straight reference)."""
    net, nm = case2
    m = nm.model
    fibre_nodes = np.concatenate([m.patches[p].nodes for p in nm.fibre_patch])
    fibre_count = np.bincount(fibre_nodes, minlength=m.n_nodes)
    arc_count = np.bincount(np.concatenate([m.patches[p].nodes for p in nm.arcs]), minlength=m.n_nodes)
    ends = set(nm.fibre_ends.ravel().tolist())
    for p in nm.arcs:
        n = m.patches[p].nodes
        assert n[0] in ends and n[-1] in ends and fibre_count[n[0]] == 1 and fibre_count[n[-1]] == 1
        assert fibre_count[n[1]] == 0 and fibre_count[n[2]] == 0
        assert arc_count[n[1]] == 1 and arc_count[n[2]] == 1
    for s in nm.strips:
        C, A, P = m.patches[s].nodes
        assert fibre_count[C] == 1 and fibre_count[A] == 1 and arc_count[P] == 1
        u, v = m.X[C] - m.X[A], m.X[P] - m.X[A]
        assert np.linalg.norm(np.cross(u, v)) <= 1e-9 * np.linalg.norm(u) * np.linalg.norm(v)
        assert u @ v < 0  # A lies between C and P
    assert all(m.patches[s].terms == (False, True, False) and m.patches[s].factor == 100.0 for s in nm.strips)
    assert all(m.patches[a].factor == 100.0 and m.patches[a].terms == (True, True, True) for a in nm.arcs)


def test_trimming_and_fibre_mesh(case2):
    """δ = 0.01 L_min (Case2: L_min = 0.0304368, δ = 3.04368e-4); junction ends move by exactly δ along the
    chord, face nodes and dangling ends do not move; n_el = ceil(L_trim/h) with h = 0.025, p = 5; the
    control points are the Greville points of the trimmed chord (x(u) linear, |X'| = L_trim, 1e-12)."""
    net, nm = case2
    L = net.fibre_lengths
    assert nm.delta == pytest.approx(0.01 * L.min(), rel=1e-15)
    assert nm.delta == pytest.approx(3.04368e-4, rel=1e-5)
    junction = np.zeros(net.n_nodes, bool)
    junction[net.junction_nodes] = True
    for i, (a, b) in enumerate(net.fibres):
        c = nm.model.patches[nm.fibre_patch[i]].curve
        d = (net.nodes[b] - net.nodes[a]) / L[i]
        for end, node, sgn in ((0, a, 1), (-1, b, -1)):
            moved = c.points[end] - net.nodes[node]
            if junction[node]:
                assert np.allclose(moved, sgn * nm.delta * d, rtol=0, atol=1e-15)
            else:
                assert np.all(moved == 0)
        Lt = np.linalg.norm(c.points[-1] - c.points[0])
        assert c.degree == 5 and c.n_elements == max(1, math.ceil(Lt / 0.025 - 1e-12))
        u = np.linspace(0, 1, 7)
        X = evaluate(c, u, nder=1)
        assert np.allclose(X[:, 0], c.points[0] + u[:, None] * (c.points[-1] - c.points[0]), rtol=0, atol=1e-13)
        assert np.allclose(np.linalg.norm(X[:, 1], axis=1), Lt, rtol=1e-12, atol=0)


def test_face_nodes_are_shared_not_trimmed(case2):
    """Case2 has one face node with two fibres (z = 0): both fibres end on the same model node, at the
    network node's position; face nodes are never junctions."""
    net, nm = case2
    face = net.face_mask
    shared = np.flatnonzero(face & (net.valence >= 2))
    assert len(shared) == nm.counts["shared_face_nodes"] == 1
    j = shared[0]
    ends = [nm.fibre_ends[i, list(net.fibres[i]).index(j)] for i in np.flatnonzero((net.fibres == j).any(1))]
    assert len(set(ends)) == 1 and np.all(nm.model.X[ends[0]] == net.nodes[j])
    assert not set(net.junction_nodes.tolist()) & set(np.flatnonzero(face).tolist())


def test_junction_order_is_cyclic_in_the_junction_plane():
    """Six directions in a tilted plane, given shuffled: junction_order returns them by angle (cyclic
    shift of the true order), and the normal is the plane normal (1e-12)."""
    n = np.array([1.0, 2.0, 2.0]) / 3.0
    e1 = np.cross(n, [1.0, 0, 0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n, e1)
    ang = np.radians([10, 70, 130, 200, 250, 320])
    d = np.cos(ang)[:, None] * e1 + np.sin(ang)[:, None] * e2
    perm = np.array([3, 0, 5, 1, 4, 2])
    order, normal = junction_order(d[perm])
    seq = perm[order]
    k = int(np.flatnonzero(seq == 0)[0])
    seq = np.roll(seq, -k)
    assert seq.tolist() in ([0, 1, 2, 3, 4, 5], [0, 5, 4, 3, 2, 1])
    assert min(np.linalg.norm(normal - n), np.linalg.norm(normal + n)) <= 1e-12


def test_nearly_overlapping_pair_gets_no_arc_and_collinear_pair_a_straight_arc():
    """Corner angle 5° < 10°: no arc (skipped_arcs = 1); 180° (valence 2, collinear): one straight arc
    (all control points on the line to 1e-15, straight_arcs = 1)."""
    nm = build_model(_star([[1, 0, 0], [math.cos(0.087), math.sin(0.087), 0], [-1, 0.2, 0.3]]), radius=1e-3)
    assert nm.counts["skipped_arcs"] == 1 and nm.counts["arcs"] == 2
    nm = build_model(_star([[1, 0, 0], [-1, 0, 0]]), radius=1e-3)
    assert nm.counts["arcs"] == 1 and nm.counts["straight_arcs"] == 1
    P = nm.model.patches[nm.arcs[0]].curve.points
    assert np.abs(P[:, 1:] - 0.5).max() <= 1e-15


# ----------------------------------------------------------------------------------------------------------
# undulation
# ----------------------------------------------------------------------------------------------------------

def test_undulated_fibres(case2):
    """Undulated Case2 (relative amplitude 0.025): every fibre interpolates its p + n_el points
    x(s_i) = A + s_i (B − A) + a (sin 2πn_y s_i n2 + sin 2πn_z s_i n3) with a = 0.025 L_trim at their
    chord-length parameters (1e-12 relative to L), has n_el + 2 non-uniform
    knot spans, end tangents along the chord (1e-12), and wave numbers from the first k of
    (0.5, 1, 1.5, 2) with k set by the fibre length (§6.5)."""
    net, _ = case2
    nm = build_model(net, radius=1e-3, undulation=Undulation(0.025, relative=True, seed=3))
    L = net.fibre_lengths
    k = 1 + np.searchsorted([0.1, 0.2, 0.4], L, side="right")
    allowed = np.array(PERIODS)
    assert all(set(w) <= set(allowed[:kk].tolist()) for w, kk in zip(nm.wave_numbers.tolist(), k))
    for kk in range(1, 5):  # every allowed value is drawn in each well-populated length class
        if (k == kk).sum() >= 20:
            assert set(np.unique(nm.wave_numbers[k == kk]).tolist()) == set(allowed[:kk].tolist())
    nonuniform = 0
    for i in range(net.n_fibres):
        c = nm.model.patches[nm.fibre_patch[i]].curve
        A, B = c.points[0], c.points[-1]
        Lt = np.linalg.norm(B - A)
        n1 = (B - A) / Lt
        n_el = max(1, math.ceil(Lt / 0.025 - 1e-12))
        assert c.n_elements == n_el + 2
        spans = np.diff(np.unique(c.knots))
        nonuniform += np.ptp(spans) > 1e-6
        X = evaluate(c, np.array([0.0, 1.0]), nder=1)
        for t in X[:, 1]:
            assert np.linalg.norm(t / np.linalg.norm(t) - n1) <= 1e-12
        # the interpolated points, from the formula with the stored frame; chord-length parameters
        s = np.linspace(0, 1, 5 + n_el)
        ny, nz = nm.wave_numbers[i]
        f1, n2, n3 = nm.frames[i]
        assert np.linalg.norm(f1 - (net.nodes[net.fibres[i, 1]] - net.nodes[net.fibres[i, 0]]) / L[i]) < 1e-15
        Q = (A + s[:, None] * (B - A) + 0.025 * Lt * (np.sin(2 * np.pi * ny * s)[:, None] * n2
                                                       + np.sin(2 * np.pi * nz * s)[:, None] * n3))
        ch = np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(Q, axis=0), axis=1))])
        Xs = evaluate(c, ch / ch[-1])[:, 0]
        assert np.abs(Xs - Q).max() <= 1e-12 * Lt
        assert abs(n2 @ f1) < 1e-14 and abs(np.linalg.norm(n2) - 1) < 1e-14
    assert nonuniform >= 0.9 * net.n_fibres


def test_undulation_absolute_amplitude_and_seed(case2):
    """Absolute amplitude 0.01: the largest distance from the chord over the sample points is
    0.01 √(sin² + sin²) independently of the length; same seed → identical geometry, another seed → other
    wave numbers; zero amplitude gives straight fibres (identical to the straight build)."""
    net, nm0 = case2
    a = build_model(net, radius=1e-3, undulation=Undulation(0.01, relative=False, seed=5))
    b = build_model(net, radius=1e-3, undulation=Undulation(0.01, relative=False, seed=5))
    c = build_model(net, radius=1e-3, undulation=Undulation(0.01, relative=False, seed=6))
    assert np.array_equal(a.model.X, b.model.X)
    assert not np.array_equal(a.wave_numbers, c.wave_numbers)
    i = int(np.argmax(net.fibre_lengths))
    cv = a.model.patches[a.fibre_patch[i]].curve
    u = np.linspace(0, 1, 2001)
    X = evaluate(cv, u)[:, 0]
    A, B = cv.points[0], cv.points[-1]
    n1 = (B - A) / np.linalg.norm(B - A)
    dev = np.linalg.norm((X - A) - np.outer((X - A) @ n1, n1), axis=1)
    assert 0.0099 < dev.max() < 0.0145  # ≤ a √2 plus the interpolant's overshoot
    z = build_model(net, radius=1e-3, undulation=Undulation(0.0, seed=5))
    assert np.array_equal(z.model.X, nm0.model.X)


def test_undulation_periods_override():
    """Explicit wave numbers (n, 2) replace the random draw."""
    net = _star([[1, 0, 0], [0, 1, 0], [0, 0, 1]])
    per = np.array([[0.5, 1.0], [1.5, 2.0], [1.0, 1.0]])
    nm = build_model(net, radius=1e-3, undulation=Undulation(0.02, periods=per))
    assert np.array_equal(nm.wave_numbers, per)
    with pytest.raises(ValueError, match="periods"):
        build_model(net, radius=1e-3, undulation=Undulation(0.02, periods=per[:2]))


# ----------------------------------------------------------------------------------------------------------
# objectivity: rigid rotation with the twists relaxed
# ----------------------------------------------------------------------------------------------------------

def _relaxed(model, U_transl):
    """Twist-only problem: every translation prescribed (U_transl (n, 3)), twists free (no twist needs
    fixing: curved arcs pin the constant twist mode); Newton to its minimum.  Returns the energy array."""
    sc = Scene(model, effects="spatial")
    for i in range(model.n_nodes):
        sc.fix(i, (0, 1, 2), U_transl[i])
    pb = Problem(sc)
    res = solve(pb, n_steps=1, options=NewtonOptions(rtol=1e-12, utol=1e-14))
    return res[-1].energy, res[-1]


def test_rigid_rotation_stores_no_energy(small):
    """30-seed Voronoi network (126 fibres, 59 junctions, 197 arcs), r = 1e-3: a rigid rotation by 0.05 rad
    about (1, 2, 3)/√14 with the twists relaxed stores ≤ 1e-6 of the energy of a 1 % affine uniaxial
    stretch (x) of the same network (measured 7e-8; the reference code's junction stores 1e4–1e5 times a
    fibre's end-bending energy, §5.6).  The stretch energy of the fibres is the analytic
    Σ ½ EA L_trim ε_GL² with ε_GL = (|F d|² − 1)/2 (1e-9), their bending energy is zero, and with ψ = 0 the
    rotated state stores ~1e6 times more (the relaxation matters)."""
    net, nm = small
    m = nm.model
    R = Rotation.from_rotvec(0.05 * np.array([1.0, 2.0, 3.0]) / math.sqrt(14)).as_matrix()
    c = np.full(3, 0.5)
    e_rot, res = _relaxed(m, (m.X - c) @ R.T + c - m.X)
    F = np.diag([1.01, 1.0, 1.0])
    e_st, _ = _relaxed(m, m.X @ F.T - m.X)
    assert e_rot.sum() <= 1e-6 * e_st.sum()
    # analytic membrane energy of the straight fibres under the affine stretch
    EA = nm.material.E * nm.section.A
    expect = 0.0
    for p in nm.fibre_patch:
        cv = m.patches[p].curve
        d = cv.points[-1] - cv.points[0]
        Lt = np.linalg.norm(d)
        eps = (np.linalg.norm(F @ (d / Lt)) ** 2 - 1) / 2
        expect += 0.5 * EA * Lt * eps**2
    fib = ROLES.index("fibre")
    assert e_st[fib, 0] == pytest.approx(expect, rel=1e-9)
    assert e_st[fib, 1] <= 1e-12 * expect
    # unrelaxed twist: the rotated state at ψ = 0 stores far more
    sc = Scene(m, effects="spatial")
    pb = Problem(sc)
    U = np.zeros((m.n_nodes, 4))
    U[:, :3] = (m.X - c) @ R.T + c - m.X
    assert pb.evaluate(U, 1.0, order=0)["energy"].sum() >= 1e5 * e_rot.sum()


# ----------------------------------------------------------------------------------------------------------
# bad input
# ----------------------------------------------------------------------------------------------------------

def test_bad_input():
    net = _star([[1, 0, 0], [0, 1, 0], [0, 0, 1]])
    with pytest.raises(ValueError, match="radius"):
        build_model(net)
    with pytest.raises(ValueError, match="radius"):
        build_model(net, radius=-1.0)
    with pytest.raises(ValueError, match="degree"):
        build_model(net, radius=1e-3, degree=1)
    with pytest.raises(ValueError, match="h must"):
        build_model(net, radius=1e-3, h=0.0)
    with pytest.raises(ValueError, match="trim_factor"):
        build_model(net, radius=1e-3, trim_factor=0.7)
    with pytest.raises(ValueError, match="does not fit"):
        build_model(net, radius=1e-3, delta=0.5)
    with pytest.raises(ValueError, match="min_angle"):
        build_model(net, radius=1e-3, min_angle=200)
    with pytest.raises(ValueError, match="FibreNetwork"):
        build_model(np.zeros((3, 3)), radius=1e-3)
    with pytest.raises(ValueError, match="amplitude"):
        Undulation(amplitude=-0.1)
    with pytest.raises(ValueError, match="seed"):
        Undulation(seed=-1)
    with pytest.raises(ValueError, match="undulation"):
        build_model(net, radius=1e-3, undulation=0.025)
    with pytest.raises(ValueError, match="exclude_fibres"):
        build_model(net, radius=1e-3, exclude_fibres=[7])
    with pytest.raises(ValueError, match="every fibre"):
        build_model(net, radius=1e-3, exclude_fibres=[0, 1, 2])


def test_exclude_fibres_keeps_the_rest(case2):
    """Rebuilding without some fibres leaves every other fibre's geometry unchanged (bitwise) and drops
    exactly the arcs touching them."""
    net, nm = case2
    ex = [69, 71, 72, 73, 137, 181]
    nm2 = nm.rebuild(ex)
    keep = [i for i in range(net.n_fibres) if i not in ex]
    for i in keep:
        a = nm.model.patches[nm.fibre_patch[i]].curve.points
        b = nm2.model.patches[nm2.fibre_patch[i]].curve.points
        assert np.array_equal(a, b)
    assert all(nm2.fibre_patch[i] == -1 for i in ex)
    n_touch = sum(len([1 for (k, m) in jn.pairs if jn.fibres[k] in ex or jn.fibres[m] in ex])
                  for jn in nm.junctions)
    assert nm2.counts["arcs"] == nm.counts["arcs"] - n_touch
    assert nm2.counts["excluded_fibres"] == len(ex)


def test_a_rebuild_does_not_repeat_the_model_warnings():
    """A generated 30-seed network with r = 0.01 has thick fibres and fibres closer than their diameter (two
    ModelWarnings at its build); the part of it that box_scene would rebuild without a fibre keeps both (in
    its figures: 9 close pairs, a shear parameter of 0.79) but is not warned about a second time."""
    net = voronoi_network(30, 1)
    with pytest.warns(ModelWarning) as record:
        nm = build_model(net, radius=1e-2)
    messages = " ".join(str(w.message) for w in record)
    assert "shear parameter" in messages and "closer than their diameter" in messages
    with warnings.catch_warnings():
        warnings.simplefilter("error", ModelWarning)
        nm2 = nm.rebuild([0])
    assert nm2.counts["excluded_fibres"] == 1
    assert nm2.counts["close_fibre_pairs"] == nm.counts["close_fibre_pairs"] == 9
    assert nm2.counts["max_shear_parameter"] == pytest.approx(nm.counts["max_shear_parameter"], rel=1e-12)
    assert nm2.counts["max_shear_parameter"] > 0.1
