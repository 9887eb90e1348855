"""Insertion of 100k element matrices (24x24: degree 5, 4 DOFs per node) into BAIJ and into the numba-filled AIJ
tangent, vector assembly, set-up.

Chain connectivity (consecutive elements share 5 nodes) as in one long degree-5 patch: 100,005 nodes,
400,020 DOFs.  No timed asserts; each benchmark checks its result.
"""
import numpy as np
import pytest
from mpi4py import MPI

from isofin_fx import assembly as asm

N_EL, NEN, BS = 100_000, 6, 4


@pytest.fixture(scope="module")
def chain():
    cells = np.arange(N_EL)[:, None] + np.arange(NEN)[None, :]
    layout = asm.create_layout(MPI.COMM_SELF, N_EL + NEN - 1, BS, [cells])
    rng = np.random.default_rng(0)
    Ke = rng.random((N_EL, BS * NEN, BS * NEN))
    Fe = rng.random((N_EL, BS * NEN))
    return layout, Ke, Fe


def test_bench_layout_and_pattern(benchmark):
    cells = np.arange(N_EL)[:, None] + np.arange(NEN)[None, :]

    def setup():
        layout = asm.create_layout(MPI.COMM_SELF, N_EL + NEN - 1, BS, [cells])
        return asm.create_matrix(layout)

    A = benchmark(setup)
    assert A.getInfo()["nz_allocated"] == BS * BS * ((NEN * 2 - 1) * (N_EL + NEN - 1) - NEN * (NEN - 1))


def test_bench_matrix_insertion(benchmark, chain):
    layout, Ke, _ = chain
    A = asm.create_matrix(layout)

    def insert():
        A.zeroEntries()
        asm.add_element_matrices(A, layout.cells[0], Ke)
        asm.finish_matrix(A)

    benchmark(insert)
    ones, y = A.createVecs()
    ones.set(1.0)
    A.mult(ones, y)
    assert abs(y.sum() - Ke.sum()) <= 1e-12 * Ke.sum()
    assert A.getType() == "seqbaij"


def test_bench_matrix_insertion_csr(benchmark, chain):
    """The same element matrices into the one-process AIJ tangent that numba fills (create_csr_matrix)."""
    layout, Ke, _ = chain
    M = asm.create_csr_matrix(layout)

    def insert():
        M.A.zeroEntries()
        asm.add_element_matrices_csr(M, 0, Ke)
        asm.finish_matrix(M.A)

    benchmark(insert)
    ones, y = M.A.createVecs()
    ones.set(1.0)
    M.A.mult(ones, y)
    assert abs(y.sum() - Ke.sum()) <= 1e-12 * abs(Ke).sum()


def test_bench_vector_assembly(benchmark, chain):
    layout, _, Fe = chain
    b = asm.create_vector(layout)

    def assemble():
        b.zeroEntries()
        asm.add_element_vectors(b, layout.cells[0], Fe)
        asm.finish_vector(b)

    benchmark(assemble)
    assert abs(b.sum() - Fe.sum()) <= 1e-12 * Fe.sum()
    first = Fe[0].reshape(NEN, BS)[0]
    assert np.allclose(b.array[:BS], first)
