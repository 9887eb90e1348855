"""Assembly against an independent scipy.sparse construction; Dirichlet rows; 1 vs 2 MPI ranks."""
import importlib.util
from pathlib import Path

import numpy as np
import pytest
import scipy.sparse as sps
import scipy.sparse.linalg as spla
from mpi4py import MPI
from petsc4py import PETSc

from isofin_fx import assembly as asm
from malloc_in_use import malloc_in_use_mb
from mpi_launch import run_mpi

HERE = Path(__file__).resolve().parent
_spec = importlib.util.spec_from_file_location("mpi_assembly_check", HERE / "mpi_assembly_check.py")
check = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(check)


def element_dofs(cells, bs):
    """(n_el, bs*nen) global DOF indices, node-major."""
    return (cells[:, :, None] * bs + np.arange(bs)).reshape(len(cells), -1)


def scipy_system(n_nodes, bs, groups, Kes, Fes):
    rows, cols, vals, F = [], [], [], np.zeros(n_nodes * bs)
    for g, Ke, Fe in zip(groups, Kes, Fes):
        d = element_dofs(g, bs)
        rows.append(np.repeat(d, d.shape[1], axis=1).ravel())
        cols.append(np.tile(d, (1, d.shape[1])).ravel())
        vals.append(Ke.ravel())
        np.add.at(F, d.ravel(), Fe.ravel())
    K = sps.coo_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                       shape=(n_nodes * bs,) * 2).tocsr()
    return K, F


def to_scipy(A):
    """Serial PETSc matrix as scipy CSR."""
    indptr, indices, data = A.convert("aij").getValuesCSR()
    return sps.csr_matrix((data, indices, indptr), shape=A.getSize())


def assemble(layout, Kes, Fes):
    A, b = asm.create_matrix(layout), asm.create_vector(layout)
    for cells, Ke, Fe in zip(layout.cells, Kes, Fes):
        asm.add_element_matrices(A, cells, Ke)
        asm.add_element_vectors(b, cells, Fe)
    asm.finish_matrix(A)
    asm.finish_vector(b)
    return A, b


def random_problem(seed, bs, spd=False):
    rng = np.random.default_rng(seed)
    n_nodes, groups = check.random_network(rng)
    if spd:
        Kes = [check.random_spd_elements(rng, len(g), bs * g.shape[1]) for g in groups]
    else:
        Kes = [rng.standard_normal((len(g), bs * g.shape[1], bs * g.shape[1])) for g in groups]
    Fes = [rng.standard_normal((len(g), bs * g.shape[1])) for g in groups]
    return rng, n_nodes, groups, Kes, Fes


@pytest.mark.parametrize("bs", [2, 3, 4])
def test_matches_scipy(bs):
    _, n_nodes, groups, Kes, Fes = random_problem(bs, bs)
    layout = asm.create_layout(MPI.COMM_SELF, n_nodes, bs, groups)
    assert layout.n_owned == n_nodes and layout.n_ghosts == 0
    assert np.array_equal(layout.local_to_global, np.arange(n_nodes))
    A, b = assemble(layout, Kes, Fes)
    assert A.getType() == "seqbaij" and A.getBlockSize() == bs
    K, F = scipy_system(n_nodes, bs, groups, Kes, Fes)
    diff = to_scipy(A) - K
    assert sps.linalg.norm(diff) <= 1e-13 * sps.linalg.norm(K)
    assert np.linalg.norm(asm.to_global_array(layout, b) - F) <= 1e-13 * np.linalg.norm(F)


@pytest.mark.parametrize("bs", [1, 3, 4])
def test_csr_matrix_matches_scipy_and_is_refilled_in_place(bs):
    """The one-process AIJ tangent filled by numba (create_csr_matrix, add_element_matrices_csr) equals an
    independent scipy.sparse assembly (1e-13 relative, Frobenius); refilled after zeroEntries with 2·Ke it
    is 2K, and the factorisation that follows is of the new values (the solve halves), so PETSc sees the
    array written behind its back once the matrix is assembled."""
    _, n_nodes, groups, Kes, _ = random_problem(20 + bs, bs, spd=True)
    layout = asm.create_layout(MPI.COMM_SELF, n_nodes, bs, groups)
    M = asm.create_csr_matrix(layout)
    assert M.A.getType() == "seqaij" and M.A.getBlockSize() == bs
    for k, Ke in enumerate(Kes):
        asm.add_element_matrices_csr(M, k, Ke)
    asm.finish_matrix(M.A)
    K, _ = scipy_system(n_nodes, bs, groups, Kes, [np.zeros((len(g), bs * g.shape[1])) for g in groups])
    assert sps.linalg.norm(to_scipy(M.A) - K) <= 1e-13 * sps.linalg.norm(K)
    ksp = PETSc.KSP().create(PETSc.COMM_SELF)
    ksp.setType("preonly")
    ksp.getPC().setType("cholesky")
    ksp.getPC().setFactorSolverType("petsc")
    ksp.getPC().setFactorOrdering("qmd")
    ksp.setOperators(M.A)
    b, x = M.A.createVecLeft(), M.A.createVecRight()
    b.array[:] = np.arange(b.getSize()) % 7 - 3.0
    ksp.solve(b, x)
    x1 = x.array.copy()
    np.testing.assert_allclose(x1, spla.spsolve(K.tocsc(), b.array), rtol=1e-8, atol=1e-10 * np.abs(x1).max())
    M.A.zeroEntries()
    for k, Ke in enumerate(Kes):
        asm.add_element_matrices_csr(M, k, 2.0 * Ke)
    asm.finish_matrix(M.A)
    assert sps.linalg.norm(to_scipy(M.A) - 2 * K) <= 1e-13 * sps.linalg.norm(K)
    ksp.setOperators(M.A)
    ksp.solve(b, x)
    np.testing.assert_allclose(x.array, x1 / 2, rtol=1e-12, atol=1e-14 * np.abs(x1).max())
    with pytest.raises(ValueError, match="Ke: expected shape"):
        asm.add_element_matrices_csr(M, 0, Kes[0][:, :-1])


@pytest.mark.parametrize("bs", [1, 4])
def test_csr_matrix_threads_and_constraints(bs):
    """The threaded scatter (each thread the rows of its own nodes) gives the one-thread sums bit for bit;
    apply_dirichlet_csr equals scipy's K with the constrained rows and columns zeroed and a unit diagonal
    (1e-13, scipy's summation order; the constrained rows and columns exactly), and the factorisation that
    follows sees the change."""
    import numba
    rng, n_nodes, groups, Kes, _ = random_problem(40 + bs, bs, spd=True)
    layout = asm.create_layout(MPI.COMM_SELF, n_nodes, bs, groups)
    sums = []
    for threads in (1, 2, 3):
        M = asm.create_csr_matrix(layout)
        with_threads = numba.get_num_threads()
        numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
        try:
            for k, Ke in enumerate(Kes):
                asm.add_element_matrices_csr(M, k, Ke)
        finally:
            numba.set_num_threads(with_threads)
        sums.append(M.values.copy())
    assert all(np.array_equal(sums[0], v) for v in sums[1:])
    asm.finish_matrix(M.A)
    ksp = PETSc.KSP().create(PETSc.COMM_SELF)
    ksp.setType("preonly")
    ksp.getPC().setType("cholesky")
    ksp.getPC().setFactorSolverType("petsc")
    ksp.setOperators(M.A)
    b, x = M.A.createVecLeft(), M.A.createVecRight()
    b.array[:] = rng.standard_normal(b.getSize())
    ksp.solve(b, x)  # factorised once before the constraints
    fixed = np.zeros(n_nodes * bs, dtype=bool)
    fixed[rng.choice(n_nodes * bs, 7, replace=False)] = True
    asm.apply_dirichlet_csr(M, fixed)
    K, _ = scipy_system(n_nodes, bs, groups, Kes, [np.zeros((len(g), bs * g.shape[1])) for g in groups])
    keep = sps.diags((~fixed).astype(float))
    ref = (keep @ K @ keep + sps.diags(fixed.astype(float))).tocsr()
    A = to_scipy(M.A)
    assert sps.linalg.norm(A - ref) <= 1e-13 * sps.linalg.norm(K)
    assert (A[fixed] != sps.eye(n_nodes * bs, format="csr")[fixed]).nnz == 0  # constrained rows: exactly I
    assert (A[:, fixed] != sps.eye(n_nodes * bs, format="csr")[:, fixed]).nnz == 0
    b.array[fixed] = 0.0
    ksp.setOperators(M.A)
    ksp.solve(b, x)
    np.testing.assert_allclose(x.array, spla.spsolve(ref.tocsc(), b.array), rtol=1e-8,
                               atol=1e-10 * np.abs(x.array).max())
    # another mask on the same matrix (re-assembled): its own entries, not those found for the first one
    M.values[:] = 0.0
    for k, Ke in enumerate(Kes):
        asm.add_element_matrices_csr(M, k, Ke)
    other = np.roll(fixed, 3)
    asm.apply_dirichlet_csr(M, other)
    keep = sps.diags((~other).astype(float))
    assert sps.linalg.norm(to_scipy(M.A) - (keep @ K @ keep + sps.diags(other.astype(float)))) <= \
        1e-13 * sps.linalg.norm(K)
    with pytest.raises(ValueError, match="one flag per row"):
        asm.apply_dirichlet_csr(M, fixed[:-1])


def test_matrix_reuse_keeps_pattern():
    _, n_nodes, groups, Kes, Fes = random_problem(11, 3)
    layout = asm.create_layout(MPI.COMM_SELF, n_nodes, 3, groups)
    A, _ = assemble(layout, Kes, Fes)
    sp = layout.sparsity
    B, _ = assemble(layout, Kes, Fes)
    assert layout.sparsity is sp
    A.zeroEntries()
    for cells, Ke in zip(layout.cells, Kes):
        asm.add_element_matrices(A, cells, 2.0 * Ke)
    asm.finish_matrix(A)
    A.axpy(-2.0, B)
    assert A.norm(PETSc.NormType.FROBENIUS) <= 1e-13 * B.norm(PETSc.NormType.FROBENIUS)


def test_dirichlet_symmetric_and_reduced_solve():
    bs = 3
    rng, n_nodes, groups, Kes, Fes = random_problem(5, bs, spd=True)
    layout = asm.create_layout(MPI.COMM_SELF, n_nodes, bs, groups)
    A, b = assemble(layout, Kes, Fes)
    K, F = scipy_system(n_nodes, bs, groups, Kes, Fes)
    fixed_nodes = rng.choice(n_nodes, 4, replace=False)
    c = asm.local_dofs(layout, fixed_nodes)                    # serial: local DOFs = global DOFs
    c = np.concatenate([c, asm.local_dofs(layout, [int(np.setdiff1d(np.arange(n_nodes), fixed_nodes)[0])], [1])])
    g = rng.standard_normal(len(c))
    asm.apply_dirichlet(A, b, c, values=g)

    Ab = to_scipy(A)
    assert sps.linalg.norm(Ab - Ab.T) == 0.0
    assert np.allclose(Ab.diagonal()[c], 1.0)
    ksp = PETSc.KSP().create(MPI.COMM_SELF)
    ksp.setOperators(A)
    ksp.setType("preonly")
    ksp.getPC().setType("lu")
    ksp.getPC().setFactorSolverType("mumps")
    u = asm.create_vector(layout)
    ksp.solve(b, u)

    free = np.setdiff1d(np.arange(n_nodes * bs), c)
    ref = np.zeros(n_nodes * bs)
    ref[c] = g
    Kff = K[free][:, free]
    ref[free] = spla.spsolve(Kff.tocsc(), F[free] - K[free][:, c] @ g)
    assert np.linalg.norm(u.array - ref) <= 1e-12 * np.linalg.norm(ref)


def test_dirichlet_zero_values_zero_rhs():
    _, n_nodes, groups, Kes, Fes = random_problem(3, 2, spd=True)
    layout = asm.create_layout(MPI.COMM_SELF, n_nodes, 2, groups)
    A, b = assemble(layout, Kes, Fes)
    c = asm.local_dofs(layout, [0, 5], [0])
    before = b.array.copy()
    asm.apply_dirichlet(A, b, c)
    assert np.all(b.array[c] == 0.0)
    keep = np.setdiff1d(np.arange(len(before)), c)
    assert np.array_equal(b.array[keep], before[keep])


def test_node_owners_rules():
    """Chunks per group; a node belongs to the rank of its first element (group order, element order)."""
    groups = [np.array([[0, 1, 2], [2, 3, 4], [4, 5, 6]]), np.array([[6, 0], [1, 5], [7, 3], [8, 3]])]
    bounds, owner = asm.node_owners(10, groups, 3)
    assert [b.tolist() for b in bounds] == [[0, 1, 2, 3], [0, 1, 2, 4]]
    assert owner.tolist() == [0, 0, 0, 1, 1, 2, 2, 2, 2, 0]    # 7, 8 anchored in group 1; 9 unused -> 0
    _, owner1 = asm.node_owners(10, groups, 1)
    assert not owner1.any()


def test_bad_input():
    comm = MPI.COMM_SELF
    with pytest.raises(ValueError, match="node indices"):
        asm.create_layout(comm, 4, 2, [np.array([[0, 4]])])
    with pytest.raises(ValueError, match="bs"):
        asm.create_layout(comm, 4, 0, [np.array([[0, 1]])])
    with pytest.raises(ValueError, match="2D"):
        asm.create_layout(comm, 4, 2, [np.array([0, 1])])
    layout = asm.create_layout(comm, 4, 2, [np.array([[0, 1], [1, 2], [2, 3]])])
    A, b = asm.create_matrix(layout), asm.create_vector(layout)
    with pytest.raises(ValueError, match="Ke"):
        asm.add_element_matrices(A, layout.cells[0], np.zeros((3, 3, 3)))
    with pytest.raises(ValueError, match="cells_local"):
        asm.add_element_matrices(A, layout.cells[0] + 2, np.zeros((3, 4, 4)))
    with pytest.raises(ValueError, match="Fe"):
        asm.add_element_vectors(b, layout.cells[0], np.zeros((3, 3)))
    with pytest.raises(ValueError, match="array"):
        asm.from_global_array(layout, np.zeros(7), b)
    with pytest.raises(ValueError, match="components"):
        asm.local_dofs(layout, [0], [2])
    asm.finish_matrix(A)
    with pytest.raises(ValueError, match="values"):
        asm.apply_dirichlet(A, b, [0, 1, 2], values=[1.0, 2.0])


@pytest.mark.mpi
def test_mpi_two_ranks_match_serial(tmp_path):
    results = {}
    for n in (1, 2):
        out = tmp_path / f"n{n}.npz"
        run_mpi(n, HERE / "mpi_assembly_check.py", out, 7, 3, timeout=120)
        results[n] = np.load(out)
    one, two = results[1], results[2]
    assert int(two["n_ranks"]) == 2
    for key in ("norm_A", "norm_A_bc", "rhs", "Ax", "sol"):
        ref = np.linalg.norm(one[key])
        assert np.linalg.norm(two[key] - one[key]) <= 1e-12 * ref, key


def test_diagonal_shift_adds_the_shift_and_keeps_no_memory():
    """A shifted Hessian A + δS on a 200 000 × 200 000 matrix with diagonal entries of both signs: the diagonal
    becomes d + s exactly (numpy, independently), the rows named unit get 1, the off-diagonal entries stay,
    and shifting again from the saved d by another s' gives d + s'; 100 calls leave less than 1.6 MB (one Vec)
    more allocated on the C heap — a temporary Vec per call, which Debian's petsc4py 3.18 never frees, would
    take 100 × 1.6 MB (measured: 0.0 MB with the reused work Vec, 153 MB per 100 calls of
    ``A.getDiagonal()``)."""
    n = 200_000
    rng = np.random.default_rng(3)
    d, shift = rng.uniform(-2, 2, n), rng.uniform(0, 1, n)
    csr = sps.csr_matrix(sps.diags(d) + sps.csr_matrix(([5.0], ([0], [1])), shape=(n, n)))
    A = PETSc.Mat().createAIJ([n, n], csr=(csr.indptr.astype(PETSc.IntType), csr.indices.astype(PETSc.IntType),
                                         csr.data), comm=PETSc.COMM_SELF)
    A.assemble()
    work = A.createVecLeft()
    saved = asm.get_diagonal(A, work)
    assert np.array_equal(saved, d)
    asm.shift_diagonal(A, saved, shift, work)
    assert np.array_equal(A.getDiagonal(work).array, d + shift)
    assert A.getValue(0, 1) == 5.0
    unit = [7, 19]
    asm.shift_diagonal(A, saved, 10 * shift, work, unit)
    expected = d + 10 * shift
    expected[unit] = 1.0
    assert np.array_equal(A.getDiagonal(work).array, expected)
    m0 = malloc_in_use_mb()
    for _ in range(100):
        asm.shift_diagonal(A, asm.get_diagonal(A, work), 1e-12 * shift, work, unit)
    assert malloc_in_use_mb() - m0 < n * 8 / 2 ** 20
