"""An L-frame with a rigid joint, a dead and a follower end moment and a free-stretch clamp at an oblique
tangent, solved on any number of ranks; rank 0 saves the state at λ = 1 (arc length: the moments are not conservative).

Usage: [mpirun -n N] python tests/mpi_structures_check.py OUT.npz
"""
import sys

import numpy as np


def main(out):
    from mpi4py import MPI

    from isofin_fx import benchmarks as B
    from isofin_fx.curves import Curve
    from isofin_fx.model import Material, Model, circular_section
    from isofin_fx.problem import Problem
    from isofin_fx.scene import Scene
    from isofin_fx.solvers import arc_length

    m = Model()
    sec, mat = circular_section(1e-2), Material(1e6, 0.3)
    EI = mat.E * sec.I2
    m.add_patch(B.straight_patch(1.0, 4, 6, direction=(1.0, 1, 0)), sec, mat)
    c = B.straight_patch(1.0, 4, 6, direction=(0, 0, 1.0))
    m.add_patch(Curve(c.degree, c.knots, c.points + m.X[m.patches[0].nodes[-1]], c.weights), sec, mat)
    m.rigid_joint(0, 1)
    s = Scene(m)
    s.clamp(0, free_stretch=True)
    s.dead_moment(1, [0.5 * EI, 0.0, 0.2 * EI])
    s.follower_moment(1, [0.0, 0.4 * EI, 0.1 * EI])
    pb = Problem(s, comm=MPI.COMM_WORLD)
    res = arc_length(pb, ds=0.5, n_steps=50, lam_max=1.0)
    if MPI.COMM_WORLD.rank == 0:
        np.savez(out, U=res[-1].U, n_ranks=MPI.COMM_WORLD.size)


if __name__ == "__main__":
    main(sys.argv[1])
