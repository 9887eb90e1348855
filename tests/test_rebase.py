"""Rebased frames (Problem.update_frames, kernels.rebase_frames): Bauer's frame Λ(T, t) is singular at
t = −T, so Gauss points whose tangent turns far are moved onto the current director triad."""
import numpy as np
import pytest

from scipy.spatial.transform import Rotation

from isofin_fx.junctions import build_model
from isofin_fx.kernels import point_energy, rebase_frames
from isofin_fx.network import voronoi_network
from isofin_fx.problem import Problem
from isofin_fx.scene import Scene
from isofin_fx.solvers import NewtonOptions, solve
from reference_beam import energy_density, energy_density_rebased
from test_kernels import _random_point

rng = np.random.default_rng(11)
K = np.array([2.0, 1.3, 0.7, 0.9])  # EA, EI3, EI2, GIp


def _kernel_energy(Q, F, nA, M, a1, a11, psi, psi1):
    """Kernel energy terms at global a1, a11, ψ, ψ' with frame rows Q and frame data F; reference |A1| = nA
    and strain-free curvatures M = (A2·A11, A3·A11)."""
    J, g, H = np.empty((12, 13)), np.zeros(8), np.zeros((8, 8))
    return np.array(point_energy(Q @ a1, Q @ a11, psi - F[2], psi1 + F[3], nA, M[0], M[1], F[0], F[1],
                                 K[0] / nA**3, K[1] / nA**3, K[2] / nA**3, K[3] / nA, 0, J, g, H,
                                 np.zeros(0), False))


def _rebase(Q, F, a1, a11, psi, psi1, threshold):
    """kernels.rebase_frames on points (Q (n, 3, 3), F (n, 4), a1, a11 (n, 3), ψ, ψ' (n,); in place), each as a
    one-point element of three nodes whose basis picks x' = x_1, x'' = x_2, ψ = θ_0, ψ' = θ_1.  Returns
    the count per point (1 rebased, 0 not, −1 exact reversal)."""
    n = len(Q)
    U = np.zeros((3 * n, 4))
    U[1::3, :3], U[2::3, :3], U[0::3, 3], U[1::3, 3] = a1, a11, psi, psi1
    R = np.zeros((n, 1, 3, 3))
    R[:, 0] = np.eye(3)
    Qe, Fe, count = Q[:, None].copy(), F[:, None].copy(), np.empty(n, dtype=np.int64)
    rebase_frames(np.zeros((3 * n, 3)), U, np.arange(3 * n).reshape(n, 3), np.ones((n, 3)), R,
                  np.zeros(n, dtype=bool), Qe, Fe, threshold, count)
    Q[:], F[:] = Qe[:, 0], Fe[:, 0]
    return count


def _state(A1, A11, spread):
    return A1 + spread * rng.normal(size=3), A11 + rng.normal(size=3), *rng.normal(size=2)


@pytest.mark.parametrize("n_rebases", [1, 2])
@pytest.mark.parametrize("trial", range(4))
def test_rebased_kernel_matches_literal_composed_operators(trial, n_rebases):
    """After rebasing at one or two states, the closed-form kernel equals the literal product of the rotation
    operators of formulation §1.2–1.4 composed stage by stage (1e-11 relative, per energy term)."""
    T0, A1, A11, Q = _random_point()
    nA, M = np.linalg.norm(A1), Q[1:] @ A11
    F = np.array([M[0] / nA, M[1] / nA, 0.0, 0.0])
    Qw, stages = Q.copy(), []
    for _ in range(n_rebases):
        b1, b11, phi, phi1 = _state(A1, A11, 0.8)
        before = _kernel_energy(Qw, F, nA, M, b1, b11, phi, phi1)
        n = _rebase(Qw[None], F[None], b1[None], b11[None], np.array([phi]), np.array([phi1]), 1.0)
        assert n.tolist() == [1]
        after = _kernel_energy(Qw, F, nA, M, b1, b11, phi, phi1)
        np.testing.assert_allclose(after, before, rtol=1e-12, atol=1e-14 * before.max())  # same state, same energy
        np.testing.assert_allclose(Qw @ Qw.T, np.eye(3), atol=1e-14)  # still a triad
        stages.append((b1, b11, phi, phi1))
    a1, a11, psi, psi1 = _state(A1, A11, 0.8)
    mine = _kernel_energy(Qw, F, nA, M, a1, a11, psi, psi1)
    ref = energy_density_rebased(A1, A11, stages, a1, a11, psi, psi1, T0, *K)
    np.testing.assert_allclose(mine, ref, rtol=1e-11, atol=1e-13 * max(ref))
    # the composed frame is a different parametrisation: the energies differ away from the stages
    plain = energy_density(A1, A11, a1, a11, psi, psi1, T0, *K)
    assert abs(plain[1] - ref[1]) > 1e-6 * abs(ref[1])


def test_rebase_selects_by_the_cosine_threshold():
    """Only points whose tangent turned past the threshold are rebased; the others keep their frame exactly."""
    Q = np.tile(np.eye(3), (3, 1, 1))
    F = np.zeros((3, 4))
    a1 = np.array([[1.0, 0.1, 0.0], [-1.0, 0.2, 0.1], [0.2, 1.0, 0.0]])  # cosines 0.995, −0.976, 0.196
    n = _rebase(Q, F, a1, np.zeros((3, 3)), np.zeros(3), np.zeros(3), 0.0)
    assert n.tolist() == [0, 1, 0]
    np.testing.assert_array_equal(Q[[0, 2]], np.tile(np.eye(3), (2, 1, 1)))
    np.testing.assert_allclose(Q[1, 0], a1[1] / np.linalg.norm(a1[1]), rtol=1e-15)
    Q = np.eye(3)[None].copy()
    assert _rebase(Q, np.zeros((1, 4)), np.array([[-2.0, 0.0, 0.0]]), np.zeros((1, 3)), np.zeros(1), np.zeros(1),
                   0.0).tolist() == [-1]  # t = −T exactly: left alone, flagged
    np.testing.assert_array_equal(Q[0], np.eye(3))
    with pytest.raises(ValueError, match="rebase"):
        NewtonOptions(rebase=1.5)


def _rotation_relaxed(model, angle, axis, frames=None, U0=None):
    """Translations prescribed to the rigid rotation by ``angle`` about ``axis`` through the box centre,
    twists relaxed to their energy minimum (Newton, tight), starting from U0 and, if given, from the frames
    of the problem ``frames``.  Returns (problem, converged StepResult)."""
    R = Rotation.from_rotvec(angle * axis).as_matrix()
    c = np.full(3, 0.5)
    D = (model.X - c) @ R.T + c - model.X
    sc = Scene(model, effects="spatial")
    for i in range(model.n_nodes):
        sc.fix(i, (0, 1, 2), D[i])
    pb = Problem(sc)
    if frames is not None:
        for mine, theirs in zip(pb.groups, frames.groups):
            mine.Q[:], mine.F[:] = theirs.Q, theirs.F
    res = solve(pb, n_steps=1, U0=U0, options=NewtonOptions(rtol=1e-12, utol=1e-14, rebase=None, max_iter=60))
    return pb, res[-1]


def test_rebasing_keeps_large_rigid_rotations_nearly_free():
    """Bauer's frame is objective only to first order: a 15-seed network rotated rigidly by 2.8 rad (twists
    relaxed) stores spurious energy in its curved junction arcs, whose twist compensation the degree-2 arcs
    cannot represent.  Rebased after each of n equal stages, the spurious strains of the stages add up:
    E_n = n² E_1 (measured to 1e-6; asserted to 1e-3; 30-seed network, 8 stages: 0.538 vs 64 × 8.41e-3),
    with E_1 ∝ (angle/n)⁶, so that four stages store ≥ 1e3 times less than one rotation (measured 3.0e-4)."""
    nm = build_model(voronoi_network(15, 1), radius=1e-3, degree=3, h=0.05)
    axis = np.array([1.0, 2.0, 3.0]) / np.sqrt(14.0)
    _, whole = _rotation_relaxed(nm.model, 2.8, axis)
    pb, U, energies = None, None, []
    for angle in (0.7, 1.4, 2.1, 2.8):
        pb, r = _rotation_relaxed(nm.model, angle, axis, frames=pb, U0=U)
        U = r.U
        energies.append(r.energy.sum())
        assert pb.update_frames(U, 1.0) == sum(g.wq[~g.hinge].size for g in pb.groups)  # straight strips: no frame
    assert energies[-1] == pytest.approx(16 * energies[0], rel=1e-3)
    assert energies[-1] <= 1e-3 * whole.energy.sum()


def test_linear_forces_refuse_rebased_frames():
    """The linear model is about the reference frames: after a nonlinear run rebased them, Problem.linear_forces
    refuses (RuntimeError naming the rebasing) instead of returning K₀ of another frame field."""
    from isofin_fx import benchmarks as B

    scene, _ = B.cantilever_scene(force=(0.0, 0.0, 1.0), torque=0.1, n_elements=2)
    pb = Problem(scene)
    solve(pb, n_steps=1)
    assert pb.timings["rebased"] >= sum(g.wq.size for g in pb.groups)  # every point, at least once
    with pytest.raises(RuntimeError, match="rebased"):
        pb.linear_forces(np.zeros(pb.n_dofs))
    with pytest.raises(ValueError, match="threshold must be"):
        pb.update_frames(np.zeros((pb.n_nodes, 4)), threshold=1.5)


def test_an_exactly_reversed_tangent_is_named():
    """Two straight beams, the first mirrored through its start (x → −x: every tangent t = −T exactly), the
    second turned by 90° about z: the first cannot be rebased, so Problem.update_frames raises
    FloatingPointError naming its patch, and leaves every frame as it was — also the second beam's, which
    alone could have been rebased."""
    from isofin_fx import curves
    from isofin_fx.model import Material, Model, circular_section

    m = Model()
    sec, mat = circular_section(1e-2), Material(1e6, 0.3)
    first = m.add_patch(curves.line([0, 0, 0], [1, 0, 0], degree=3, n_elements=2), sec, mat)
    second = m.add_patch(curves.line([0, 1, 0], [1, 1, 0], degree=3, n_elements=2), sec, mat)
    s = Scene(m, effects="spatial")
    for nodes in (first, second):
        s.fix(nodes[0], (0, 1, 2, 3))
    pb = Problem(s)
    X = s.model.X
    U = np.zeros((pb.n_nodes, 4))
    U[first, 0] = -2.0 * X[first, 0]
    U[second, :3] = X[second] @ Rotation.from_rotvec([0, 0, np.pi / 2]).as_matrix().T - X[second]
    assert pb.tangent_reversal(U) == (-1.0, 0)
    frames = [(g.Q.copy(), g.F.copy()) for g in pb.groups]
    with pytest.raises(FloatingPointError, match="tangent of patch 0 reversed exactly"):
        pb.update_frames(U, 1.0)
    for g, (Q, F) in zip(pb.groups, frames):  # left as they were
        np.testing.assert_array_equal(g.Q, Q)
        np.testing.assert_array_equal(g.F, F)
    U[first] = 0.0  # without the reversal the second beam's frames turn with it
    assert pb.update_frames(U, 1.0) == sum(g.wq.size for g in pb.groups)
    sel = pb.groups[0].patch == 1
    T = pb.groups[0].Q[sel][:, :, 0]  # (n_el, ng, 3) the tangents of the second beam's frames: +y now
    np.testing.assert_allclose(T, np.broadcast_to([0.0, 1.0, 0.0], T.shape), atol=1e-15)
