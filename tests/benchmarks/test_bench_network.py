"""pytest-benchmark: the pieces of a Newton iteration on the reference code's Case2 network (straight,
p = 5, h = 0.025, r = 1e-3, BIAX; 18 864 DOFs): kernels + assembly of residual and tangent, constraints +
factorisation + solve, and one whole iteration (issue target: < 0.2 s), each with the factorisation a
problem of this size gets on one process (PETSc's sparse Cholesky on the numba-filled AIJ tangent) and with
MUMPS on the SBAIJ tangent (forced by a zero size bound).  DOFs go into ``extra_info``.
`make bench` runs them with timings; the normal test command runs each once as a smoke test.
"""
import numpy as np
import pytest

import isofin_fx.problem as problem_module
from isofin_fx.boxload import box_scene
from isofin_fx.junctions import build_model
from isofin_fx.network import load_mat
from isofin_fx.problem import Problem
from reference_data import reference_network

LAM = 0.02  # 1 % biaxial strain (max_strain 0.5)


@pytest.fixture(scope="module", params=["petsc", "mumps"])
def case2(request):
    nm = build_model(load_mat(reference_network("straight", "Case2.mat")), radius=1e-3, degree=5, h=0.025)
    with pytest.MonkeyPatch.context() as mp:
        if request.param == "mumps":
            mp.setattr(problem_module, "_PETSC_CHOLESKY_MAX", 0)
        pb = Problem(box_scene(nm, "BIAX", 0.5).scene)
    assert pb.factor == request.param
    return pb, pb.impose(np.zeros((pb.n_nodes, 4)), LAM)


def test_case2_assembly(benchmark, case2):
    """Energies, residual and tangent (order 2): kernels and assembly (AIJ by numba, or SBAIJ)."""
    pb, U = case2
    out = benchmark(pb.evaluate, U, LAM, 2)
    benchmark.extra_info.update(dofs=int(pb.n_dofs))
    # all energy sits in the elements next to the displaced grip nodes: positive and finite
    assert np.isfinite(out["residual"]).all() and out["energy"].sum() > 0


def test_case2_factorisation_and_solve(benchmark, case2):
    """Dirichlet constraints, the LDLᵀ factorisation and the solve, for a freshly assembled tangent each
    round."""
    pb, U = case2
    out = pb.evaluate(U, LAM, 2)

    def setup():
        pb.evaluate(U, LAM, 2)
        return (-out["residual"],), {}

    du = benchmark.pedantic(pb.solve_linear, setup=setup, rounds=3)
    benchmark.extra_info.update(dofs=int(pb.n_dofs))
    assert np.all(du[pb.fixed] == 0.0) and np.isfinite(du).all()


def test_case2_newton_iteration(benchmark, case2):
    """One whole Newton iteration from the grips' jump: the update lowers the total potential energy (the
    tangent is positive definite on the free DOFs at the reference state)."""
    pb, U = case2

    def iteration():
        out = pb.evaluate(U, LAM, 2)
        return out, pb.solve_linear(-out["residual"])

    out, du = benchmark(iteration)
    benchmark.extra_info.update(dofs=int(pb.n_dofs))
    after = pb.evaluate(pb.nodal(pb.dofs(U) + du, U), LAM, 0)
    assert after["energy"].sum() + after["external"] < out["energy"].sum() + out["external"]
