"""pytest-benchmark: Gauss-point throughput of the spatial beam kernel and single-beam runs.

`make bench` runs them with timings; the normal test command runs each once as a smoke test.  The kernel
benchmarks run on one numba thread and record Gauss points per second per core in ``extra_info``, from the
fastest wall-clock round and from the process CPU time (``*_cpu``: robust on a machine shared with other jobs).
Targets (issue #6): W with gradient and Hessian ≥ 1e6, the element tangent Bᵀ H B ≥ 3e5 points/s per core.
"""
import time

import numba
import numpy as np
import pytest

from isofin_fx import benchmarks as B
from isofin_fx.kernels import NO_LIN, centreline_extremes, element_kernel, point_energy, rebase_frames
from isofin_fx.problem import Problem


@pytest.fixture(scope="module")
def fibre_group():
    """10 000 elements of p = 5 (60 000 Gauss points) on a curved, twisted state."""
    from isofin_fx import curves
    from isofin_fx.model import Material, Model, circular_section, element_groups
    m = Model()
    m.add_patch(curves.refine(curves.circular_arc([0, 0, 0], 1.0, 0.0, 2.5, degree=5), 10000),
                circular_section(1e-2), Material(1.0, 0.3))
    g = element_groups(m)[0]
    U = 1e-3 * np.random.default_rng(0).normal(size=(m.n_nodes, 4))
    return m, g, U


@numba.njit(cache=True)
def _point_loop(y, m, psi, nA, Mr, wq, coef, out):
    """point_energy with gradient and Hessian at every Gauss point (rows of the inputs); out: Σ wq W and a
    checksum of the Hessians."""
    J = np.empty((12, 13))
    grad = np.zeros(8)
    hess = np.zeros((8, 8))
    out[0] = out[1] = 0.0
    for i in range(y.shape[0]):
        a = 1.0 / nA[i]
        W = point_energy(y[i], m[i], psi[i, 0], psi[i, 1], nA[i], Mr[i, 0], Mr[i, 1], Mr[i, 0] * a, Mr[i, 1] * a,
                         coef[0] * a**3, coef[1] * a**3, coef[2] * a**3, coef[3] * a, 2, J, grad, hess,
                         np.zeros(0), False)
        out[0] += wq[i] * (W[0] + W[1] + W[2])
        out[1] += hess[7, 7]


def _per_core(benchmark, run, n_points, rounds=10):
    """Record Gauss points per second per core (one numba thread) in benchmark.extra_info."""
    if benchmark.disabled:
        return
    cpu = []
    for _ in range(rounds):
        t = time.process_time()
        run()
        cpu.append(time.process_time() - t)
    benchmark.extra_info["gauss_points_per_s_per_core"] = n_points / benchmark.stats["min"]
    benchmark.extra_info["gauss_points_per_s_per_core_cpu"] = n_points / min(cpu)


@pytest.fixture()
def one_thread():
    n = numba.get_num_threads()
    numba.set_num_threads(1)
    yield
    numba.set_num_threads(n)


def test_point_kernel_throughput(benchmark, fibre_group, one_thread):
    """Energy density with gradient and Hessian (8×8) at the 60 000 Gauss points of the fibre group."""
    m, g, U = fibre_group
    xe = (m.X + U[:, :3])[g.cells]
    a1 = np.einsum("egj,ejk->egk", g.R[:, :, 1], xe)
    a11 = np.einsum("egj,ejk->egk", g.R[:, :, 2], xe)
    y = np.einsum("egik,egk->egi", g.Q, a1).reshape(-1, 3)
    mm = np.einsum("egik,egk->egi", g.Q, a11).reshape(-1, 3)
    th = g.sign * U[g.cells, 3]
    psi = np.einsum("egdj,ej->egd", g.R[:, :, :2], th).reshape(-1, 2)
    nA, Mr, wq = g.nA.ravel(), g.Mr.reshape(-1, 2), g.wq.ravel()
    out = np.zeros(2)

    def run():
        _point_loop(y, mm, psi, nA, Mr, wq, g.coef[0], out)

    run()
    benchmark(run)
    # the loop integrates the same energy as the element kernel (1e-12: summation order only)
    En = np.zeros((g.cells.shape[0], 3))
    element_kernel(m.X, U, g.cells, g.sign, g.R, g.wq, g.Q, g.nA, g.Mr, g.F, g.coef, g.hinge, np.arange(4), 0,
                   np.zeros((1, 1, 1)), np.zeros((1, 1)), En, NO_LIN, False)
    assert out[0] == pytest.approx(En.sum(), rel=1e-12)
    # ∂²W/∂ψ'² = G Ip/|A1| at every point
    assert out[1] == pytest.approx(np.sum(g.coef[:, 3:4] / g.nA), rel=1e-12)
    _per_core(benchmark, run, y.shape[0])


@pytest.mark.parametrize("order", [1, 2])
def test_kernel_throughput(benchmark, fibre_group, one_thread, order):
    """order 1: energy + residual; order 2: + element tangent Bᵀ H B (bs = 4, 24×24)."""
    m, g, U = fibre_group
    n_el, nd = g.cells.shape[0], 4 * g.cells.shape[1]
    Ke, Fe, En = np.zeros((n_el, nd, nd)), np.zeros((n_el, nd)), np.zeros((n_el, 3))
    comps = np.arange(4)

    def run():
        element_kernel(m.X, U, g.cells, g.sign, g.R, g.wq, g.Q, g.nA, g.Mr, g.F, g.coef, g.hinge, comps, order, Ke, Fe, En,
                       NO_LIN, False)

    run()
    benchmark(run)
    assert np.all(np.isfinite(Ke if order == 2 else Fe)) and En.sum() > 0
    _per_core(benchmark, run, g.R.shape[0] * g.R.shape[1])


def test_rebase_throughput(benchmark, fibre_group, one_thread):
    """Every frame of the fibre group rebased onto the current directors (kernels.rebase_frames, as after each
    step); the energy at that state is unchanged by it (1e-12 relative: the rebasing's defining property)."""
    m, g, U = fibre_group
    Q0, F0 = g.Q.copy(), g.F.copy()
    count = np.empty(len(g.cells), dtype=np.int64)
    comps, none = np.arange(4), np.zeros(len(g.cells), dtype=bool)
    n_el, nd = g.cells.shape[0], 4 * g.cells.shape[1]
    Fe, En = np.zeros((n_el, nd)), np.zeros((n_el, 3))

    def energy(Q, F):
        element_kernel(m.X, U, g.cells, g.sign, g.R, g.wq, Q, g.nA, g.Mr, F, g.coef, g.hinge, comps, 0,
                       np.zeros((1, 1, 1)), Fe, En, NO_LIN, False)
        return En.sum(axis=0)

    before = energy(Q0, F0)

    def run():
        g.Q[:], g.F[:] = Q0, F0
        rebase_frames(m.X, U, g.cells, g.sign, g.R, none, g.Q, g.F, np.inf, count)

    try:
        benchmark(run)
        assert count.sum() == g.wq.size
        np.testing.assert_allclose(energy(g.Q, g.F), before, rtol=1e-12)
        _per_core(benchmark, run, g.wq.size)
    finally:
        g.Q[:], g.F[:] = Q0, F0


def test_centreline_extremes_throughput(benchmark, fibre_group, one_thread):
    """The smallest stretch and cosine T·t per element (the minimiser's admissibility check at every
    reference state): the stretch equals |R' x|/|A1| computed by numpy (1e-14)."""
    m, g, U = fibre_group
    lo, co = np.empty(len(g.cells)), np.empty(len(g.cells))
    none = np.zeros(len(g.cells), dtype=bool)

    def run():
        centreline_extremes(m.X, U, g.cells, g.R, g.Q, g.nA, none, lo, co)

    benchmark(run)
    a1 = np.einsum("egj,ejk->egk", g.R[:, :, 1], (m.X + U[:, :3])[g.cells])
    np.testing.assert_allclose(lo, (np.linalg.norm(a1, axis=-1) / g.nA).min(axis=1), rtol=1e-14)
    _per_core(benchmark, run, g.wq.size)


def test_newton_iteration_bend45(benchmark):
    """One assembly + factorisation + solve of the 45° bend (p = 6 × 16)."""
    pb = Problem(B.bend45_scene())
    U = np.zeros((pb.n_nodes, 4))

    def it():
        out = pb.evaluate(U, 1.0, 2)
        return pb.solve_linear(-out["residual"])

    du = benchmark(it)
    assert np.abs(du).max() > 0


@pytest.mark.parametrize("name", ["mainspring", "bend45", "arch"])
def test_single_beam_runs(benchmark, name):
    run = {"mainspring": lambda: B.run_mainspring(), "bend45": lambda: B.run_bend45(),
           "arch": lambda: B.run_arch(n_steps=30)}[name]
    r = benchmark.pedantic(run, rounds=1, iterations=1)
    assert r["dofs"] > 0
