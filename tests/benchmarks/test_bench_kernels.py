"""pytest-benchmark: Gauss-point throughput of the spatial beam kernel and single-beam runs.

`make bench` runs them with timings; the normal test command runs each once as a smoke test.
"""
import numpy as np
import pytest

from isofin_fx import benchmarks as B
from isofin_fx.kernels import NO_LIN, element_kernel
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


@pytest.mark.parametrize("order", [1, 2])
def test_kernel_throughput(benchmark, fibre_group, order):
    """order 1: energy + residual; order 2: + element tangent Bᵀ H B (bs = 4, 24×24)."""
    m, g, U = fibre_group
    n_el, nd = g.cells.shape[0], 4 * g.cells.shape[1]
    Ke, Fe, En = np.zeros((n_el, nd, nd)), np.zeros((n_el, nd)), np.zeros((n_el, 3))
    comps = np.arange(4)

    def run():
        element_kernel(m.X, U, g.cells, g.sign, g.R, g.wq, g.Q, g.nA, g.Mr, g.coef, comps, order, Ke, Fe, En, NO_LIN, False)

    run()
    benchmark(run)
    assert np.all(np.isfinite(Ke if order == 2 else Fe)) and En.sum() > 0
    if benchmark.stats:
        benchmark.extra_info["gauss_points_per_s"] = g.R.shape[0] * g.R.shape[1] / benchmark.stats["mean"]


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
