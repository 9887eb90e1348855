"""Solve the scenes of tests/test_mpi.py on any number of ranks; rank 0 saves the results.

Usage: [mpirun -n N] python tests/mpi_problem_check.py OUT_DIR [CASE ...]

Cases (all by default): ``mainspring`` (planar cantilever of two patches joined by a strip under an end
moment), ``bend45`` (spatial 45° bend under a tip load), ``case2`` (the reference Case2 straight network,
BIAX to 1 % in 2 steps), ``voronoi`` (meshes/voronoi60_seed1.npz, BIAX to 1 % in 2 steps) and ``restart``
(after ``voronoi``: its run continued by ``run_box_test(restart=True)`` from its checkpoint cut after step 1,
on a fresh model and Problem); the networks
write the run's CSV, JSON and XDMF to OUT_DIR/CASE/CASE.* and an XDMF of fixed data to OUT_DIR/CASE/fixed.xdmf
(:func:`fixed_data_xdmf`).  Each case writes OUT_DIR/CASE.npz with the DOF vector
``u`` of every converged step (n_steps+1, n_dofs) in global order, the internal forces ``f_int`` and the
energies by role and term of the last step, the reactions ``reactions`` (f_int at the constrained DOFs) and
``n_ranks``.
"""
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
CASE2 = HERE.parents[1] / "shared" / "data" / "isofin-networks" / "straight" / "Case2.mat"
VORONOI = HERE.parent / "meshes" / "voronoi60_seed1.npz"


def beam_case(name):
    from isofin_fx import benchmarks
    from isofin_fx.problem import Problem
    from isofin_fx.solvers import solve

    if name == "mainspring":
        scene = benchmarks.mainspring_scene(degree=4, n_elements=6, patches=2, turns=0.1)
    else:
        scene = benchmarks.bend45_scene(degree=4, n_elements=8)
    pb = Problem(scene)
    return pb, solve(pb, n_steps=2)


def network_case(name, out_dir):
    from mpi4py import MPI

    from isofin_fx.boxload import run_box_test
    from isofin_fx.solvers import NewtonOptions
    from isofin_fx.junctions import build_model
    from isofin_fx.network import load, load_mat

    net = load_mat(CASE2) if name == "case2" else load(VORONOI)
    nm = build_model(net, radius=1e-3)
    if name == "restart":  # the voronoi run killed after step 1 (its checkpoint files are written one by one)
        if MPI.COMM_WORLD.rank == 0:
            (out_dir / "voronoi" / "voronoi.checkpoint" / "step_000002.npz").unlink()
        MPI.COMM_WORLD.barrier()
    run = run_box_test(nm, "BIAX", 0.01, 2, options=NewtonOptions.for_networks(),
                       progress=False, out_dir=out_dir / ("voronoi" if name == "restart" else name),
                       name="voronoi" if name == "restart" else name, restart=name == "restart", xdmf=name != "restart")
    if run.error is not None:
        raise RuntimeError(f"{name}: {run.error}")
    if name != "restart":
        fixed_data_xdmf(run.problem, out_dir / name / "fixed.xdmf")
    return run.problem, run.results


def fixed_data_xdmf(problem, path):
    """The model's sampled polyline with the fields of a fixed smooth state U(t) = t·U1 at t = 0.5, 1 (U1 =
    0.01·(sin 3X, cos 2Y, Z², sin(X+Y+Z))): the same data on every rank count, so the files must agree to
    round-off.  A fresh Problem: the run's has its frames rebased on its own converged states."""
    from isofin_fx.boxload import Sampler
    from isofin_fx.io import XDMFSeries
    from isofin_fx.problem import Problem

    problem = Problem(problem.scene, comm=problem.comm)

    sampler = Sampler(problem.scene.model)
    X = problem.scene.model.X
    U1 = 0.01 * np.c_[np.sin(3 * X[:, 0]), np.cos(2 * X[:, 1]), X[:, 2] ** 2, np.sin(X.sum(axis=1))]
    with XDMFSeries(path, sampler.points, sampler.segments) as series:
        for t in (0.5, 1.0):
            ed = sampler.energy_density(problem, t * U1)
            series.write(t, dict(displacement=sampler.displacement(t * U1), twist=sampler.twist(t * U1)),
                         dict(role=sampler.role, fibre=sampler.fibre, energy_bending=ed[:, 1]))


def main(out_dir, cases):
    from mpi4py import MPI

    comm = MPI.COMM_WORLD
    out_dir = Path(out_dir)
    for name in cases:
        pb, res = beam_case(name) if name in ("mainspring", "bend45") else network_case(name, out_dir)
        if comm.rank == 0:
            np.savez(out_dir / f"{name}.npz", u=np.array([pb.dofs(r.U) for r in res]), f_int=res[-1].f_int,
                     energy=res[-1].energy, reactions=res[-1].f_int[pb.fixed], n_ranks=comm.size)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2:] or ["mainspring", "bend45", "case2", "voronoi", "restart"])
