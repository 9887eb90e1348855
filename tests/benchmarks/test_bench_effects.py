"""pytest-benchmark: reduced effect sets against the full spatial model on the same scene.

For each scene: DOFs, the time of one Newton iteration (assembly of residual and tangent, factorisation and
solve) and of the whole load-stepped solve, reduced vs spatial; and the linearised cantilever (one linear
solve) against the nonlinear run.  DOFs and Newton iterations go into ``benchmark.extra_info``.
`make bench` runs them with timings; the normal test command runs each once as a smoke test.
"""
import numpy as np
import pytest

from isofin_fx import benchmarks as B
from isofin_fx.problem import Problem
from isofin_fx.solvers import NewtonOptions, solve

NEWTON = NewtonOptions(stable=False)  # the same branch for both sets (the spatial mainspring and arch would
# leave their plane past its out-of-plane instability under the default minimisation: test_effects.py)

# name: (scene builder taking effects, reduced set, load steps)
CASES = {
    "mainspring": (lambda eff: B.mainspring_scene(effects=eff), "planar", 8),
    "arch": (lambda eff: B.arch_scene(v_max=0.5, effects=eff)[0], "planar", 10),
    "fibre": (lambda eff: B.cantilever_scene(force=(0.5, 0.5, 0.02), degree=4, n_elements=128, direction=(1, 1, 0),
                                             effects=eff)[0], "torsion-free", 4),
    "cable-net": (lambda eff: B.cable_net_scene(rings=8, load=-100.0, effects=eff)[0], "cable", 10),
    "cantilever": (lambda eff: B.cantilever_scene(force=(0.0, 5e-3, 0.0), n_elements=16, effects=eff)[0],
                   "linearised", 10),
}
PAIRS = [(name, eff) for name, (_, reduced, _) in CASES.items() for eff in (reduced, "spatial")]


def _record(benchmark, pb, res):
    benchmark.extra_info.update(effects=pb.effects, dofs=int(pb.n_dofs), dofs_per_node=int(pb.bs),
                                newton_iterations=int(sum(r.iterations for r in res[1:])))


@pytest.mark.parametrize("name,effects", [p for p in PAIRS if p[0] != "cantilever"])
def test_newton_iteration(benchmark, name, effects):
    """One Newton iteration at λ = 1 from the reference state."""
    build, _, _ = CASES[name]
    pb = Problem(build(effects))
    U = pb.impose(np.zeros((pb.n_nodes, 4)), 1.0)

    def iteration():
        out = pb.evaluate(U, 1.0, order=2)
        return pb.solve_linear(-out["residual"])

    du = benchmark.pedantic(iteration, rounds=50, warmup_rounds=2)
    benchmark.extra_info.update(effects=pb.effects, dofs=int(pb.n_dofs), dofs_per_node=int(pb.bs))
    assert pb.n_dofs == pb.n_nodes * len(pb.comps) and np.abs(du[pb.free]).max() > 0


@pytest.mark.parametrize("name,effects", PAIRS)
def test_solve(benchmark, name, effects):
    """The whole run to λ = 1 (nonlinear: load-stepped Newton iterations; linearised: one linear solve)."""
    build, _, n_steps = CASES[name]

    def setup():
        return (Problem(build(effects)),), {"n_steps": n_steps}

    holder = {}

    def run(pb, n_steps):
        holder["pb"], holder["res"] = pb, solve(pb, n_steps=n_steps, options=NEWTON)

    benchmark.pedantic(run, setup=setup, rounds=5, warmup_rounds=1)
    pb, res = holder["pb"], holder["res"]
    _record(benchmark, pb, res)
    assert res[-1].lam == 1.0 and pb.effects == effects
