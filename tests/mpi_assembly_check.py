"""Assemble and solve a random SPD system on any number of ranks; rank 0 saves the results.

Usage: mpirun -n N python tests/mpi_assembly_check.py OUT.npz [SEED] [BS]

Launched by tests/test_assembly.py with 1 and 2 ranks, which compares the files.  Also imported there for
``random_network`` (the connectivity generator both use).
"""
import sys

import numpy as np


def random_network(rng, n_patches=6, nen=6, nen_strip=3, n_strips=5):
    """Random multi-patch connectivity with shared nodes, in a shuffled global numbering.

    Returns (n_nodes, [cells_beam (n1, nen), cells_strip (n2, nen_strip)]).  Each patch is a chain of elements
    (consecutive elements share nen-1 nodes, as in a degree nen-1 B-spline patch); neighbouring patches share
    an end node; strips connect random existing nodes.
    """
    cells, start = [], 0
    for k in range(n_patches):
        n_el = int(rng.integers(2, 6))
        chain = start + np.arange(n_el)[:, None] + np.arange(nen)[None, :]
        if k > 0:
            chain[chain == start] = start - 1          # first node = last node of the previous patch
            chain[chain > start] -= 1
        cells.append(chain)
        start = int(chain.max()) + 1
    beams = np.concatenate(cells)
    n_nodes = int(beams.max()) + 1
    strips = np.array([rng.choice(n_nodes, nen_strip, replace=False) for _ in range(n_strips)])
    perm = rng.permutation(n_nodes)
    return n_nodes, [perm[beams], perm[strips]]


def random_spd_elements(rng, n_el, n):
    """(n_el, n, n) symmetric positive definite element matrices."""
    M = rng.standard_normal((n_el, n, n))
    return np.ascontiguousarray(M @ M.transpose(0, 2, 1) / n + 0.1 * np.eye(n))


def main(out, seed=7, bs=3):
    from mpi4py import MPI
    from petsc4py import PETSc

    from isofin_fx import assembly as asm

    comm = MPI.COMM_WORLD
    rng = np.random.default_rng(seed)
    n_nodes, groups = random_network(rng)
    Kes = [random_spd_elements(rng, len(g), bs * g.shape[1]) for g in groups]
    Fes = [rng.standard_normal((len(g), bs * g.shape[1])) for g in groups]
    fixed = rng.choice(n_nodes, 3, replace=False)
    x_probe = rng.standard_normal(n_nodes * bs)

    layout = asm.create_layout(comm, n_nodes, bs, groups)
    A, b = asm.create_matrix(layout), asm.create_vector(layout)
    for cells, (lo, hi), Ke, Fe in zip(layout.cells, layout.element_ranges, Kes, Fes):
        asm.add_element_matrices(A, cells, Ke[lo:hi])
        asm.add_element_vectors(b, cells, Fe[lo:hi])
    asm.finish_matrix(A)
    asm.finish_vector(b)
    norm_A = A.norm(PETSc.NormType.FROBENIUS)
    rhs = asm.to_global_array(layout, b)

    x, y = asm.create_vector(layout), asm.create_vector(layout)
    asm.from_global_array(layout, x_probe, x)
    A.mult(x, y)
    Ax = asm.to_global_array(layout, y)

    asm.apply_dirichlet(A, b, asm.local_dofs(layout, fixed), values=0.5)
    ksp = PETSc.KSP().create(comm)
    ksp.setOperators(A)
    ksp.setType("preonly")
    ksp.getPC().setType("lu")
    ksp.getPC().setFactorSolverType("mumps")
    u = asm.create_vector(layout)
    ksp.solve(b, u)
    u.ghostUpdate(addv=PETSc.InsertMode.INSERT, mode=PETSc.ScatterMode.FORWARD)
    sol = asm.to_global_array(layout, u)
    norm_A_bc = A.norm(PETSc.NormType.FROBENIUS)
    if comm.rank == 0:
        np.savez(out, norm_A=norm_A, norm_A_bc=norm_A_bc, rhs=rhs, Ax=Ax, sol=sol, n_ranks=comm.size)


if __name__ == "__main__":
    main(sys.argv[1], *(int(a) for a in sys.argv[2:]))
