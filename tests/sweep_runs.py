"""Seed studies for tests/test_sweep.py, in a module of their own so that spawned workers and the mpirun
script (tests/mpi_sweep_check.py) can import them."""
import numpy as np

from isofin_fx import benchmarks
from isofin_fx.boxload import run_box_test
from isofin_fx.solvers import NewtonOptions
from isofin_fx.junctions import build_model
from isofin_fx.network import voronoi_network


def tiny_network(seed, comm):
    """voronoi_network(15, seed) (r = 5e-3) under BIAX to 0.5 % in one step: a row of its results."""
    net = voronoi_network(15, seed)
    run = run_box_test(build_model(net, radius=5e-3), "BIAX", 0.005, 1, progress=False, comm=comm,
                       options=NewtonOptions.for_networks())
    row = run.rows[-1]
    return dict(n_fibres=len(net.fibres), n_dofs=run.problem.n_dofs, sigma_x=row["sigma_x1_x_over_E"],
                sigma_y=row["sigma_y1_y_over_E"], frac_membrane=row["frac_membrane"])


def end_moment_beam(seed, comm):
    """The mainspring cantilever (L = 1, E = 1e6, r = 1e-3) rolled by seed/100 of a turn: a Scene."""
    return benchmarks.mainspring_scene(degree=5, n_elements=8, turns=seed / 100)


def failing(seed, comm):
    if seed == 2:
        raise ValueError("seed 2 is bad")
    return dict(value=float(np.sqrt(seed)))
