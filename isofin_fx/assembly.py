"""Node/DOF layout, PETSc BAIJ matrices (and, on one process, an AIJ matrix filled by numba) and ghosted
vectors, element insertion, Dirichlet rows.

Numbering.  *Global* node indices are the caller's (the model's node table, 0 .. n_nodes_global-1).  *Local*
node indices number this rank's owned nodes first, then its ghosts; the DOFs of local node ``i`` are
``i*bs + c`` for component ``c`` (node-major, matching PETSc's blocked layout).  Element arrays follow the same
order: element DOF ``a*bs + c`` is component ``c`` of the element's node ``a``.

Parallel layout (serial runs are its one-rank case).  Every rank holds the full, global connectivity and
derives the same layout from it without communication:

* the elements of each cell group are split into ``comm.size`` contiguous chunks; rank ``r`` takes chunk ``r``
  of every group;
* a node is owned by the rank of its *anchor* element: the first element (group order, then element order)
  containing it; nodes no element uses belong to rank 0;
* owned nodes are numbered contiguously per rank (rank 0 first, by increasing global index within a rank),
  which is the IndexMap's (and PETSc's) numbering; with one rank it is the identity;
* ghosts are the nodes of a rank's elements that it does not own, sorted by global index.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numba
import numpy as np
from petsc4py import PETSc

from . import _dolfinx


@dataclass
class DofLayout:
    """Nodes and DOFs of one topology on one rank.

    comm: the communicator; bs: DOFs per node; n_nodes_global: number of global nodes;
    imap: dolfinx IndexMap over nodes (owned then ghosts);
    cells: per cell group, (n_el_k_local, nen_k) int32 local node indices of this rank's elements;
    element_ranges: per cell group, (first, stop) of the global element ids this rank holds;
    local_to_global: (n_owned + n_ghosts,) int64 global node index of each local node;
    global_to_local: (n_nodes_global,) int32 local index of each global node, -1 where not on this rank;
    n_owned: number of owned nodes;
    owner: (n_nodes_global,) int32 owning rank of every node;
    petsc_index: (n_nodes_global,) int64 IndexMap (PETSc) index of every node;
    sparsity: the assembled dolfinx SparsityPattern, built by the first ``create_matrix`` and reused.
    """

    comm: object
    bs: int
    n_nodes_global: int
    imap: object
    cells: list
    element_ranges: list
    local_to_global: np.ndarray
    global_to_local: np.ndarray
    n_owned: int
    owner: np.ndarray
    petsc_index: np.ndarray
    sparsity: object = field(default=None, repr=False)

    @property
    def n_local(self) -> int:
        """Owned plus ghost nodes."""
        return len(self.local_to_global)

    @property
    def n_ghosts(self) -> int:
        return self.n_local - self.n_owned


def _check_cells(cells, n_nodes: int, what: str) -> np.ndarray:
    cells = np.asarray(cells)
    if cells.ndim != 2 or cells.shape[1] < 1:
        raise ValueError(f"{what}: expected a 2D array (n_el, nen), got shape {cells.shape}")
    if cells.size and not np.issubdtype(cells.dtype, np.integer):
        raise ValueError(f"{what}: node indices must be integers, got dtype {cells.dtype}")
    if cells.size and (cells.min() < 0 or cells.max() >= n_nodes):
        raise ValueError(f"{what}: node indices must lie in [0, {n_nodes}), got [{cells.min()}, {cells.max()}]")
    return cells.astype(np.int64, copy=False)


def _check_groups(n_nodes_global, cell_groups) -> list:
    if int(n_nodes_global) != n_nodes_global or n_nodes_global < 1:
        raise ValueError(f"n_nodes_global must be a positive integer, got {n_nodes_global!r}")
    if isinstance(cell_groups, np.ndarray) and cell_groups.ndim == 2:
        raise ValueError("cell_groups must be a list of (n_el, nen) arrays, got a single array")
    return [_check_cells(g, int(n_nodes_global), f"cell_groups[{k}]") for k, g in enumerate(cell_groups)]


def node_owners(n_nodes_global: int, cell_groups, size: int):
    """Element chunks and node owners for ``size`` ranks (the rules of the module docstring).

    Returns (bounds, owner): bounds[k] is the (size+1,) array of element offsets of group k (rank r holds
    elements bounds[k][r]:bounds[k][r+1]); owner is the (n_nodes_global,) int32 owning rank of every node.
    """
    return _node_owners(int(n_nodes_global), _check_groups(n_nodes_global, cell_groups), int(size))


def _node_owners(n: int, groups: list, size: int):
    bounds, flat, flat_rank = [], [], []
    for g in groups:
        b = np.arange(size + 1) * len(g) // size
        bounds.append(b)
        flat.append(g.ravel())
        flat_rank.append(np.repeat(np.searchsorted(b, np.arange(len(g)), side="right") - 1, g.shape[1]))
    owner = np.zeros(n, dtype=np.int32)
    if groups:
        flat_rank = np.concatenate(flat_rank)
        used, first = np.unique(np.concatenate(flat), return_index=True)   # first occurrence = anchor element
        owner[used] = flat_rank[first]
    return bounds, owner


def create_layout(comm, n_nodes_global: int, bs: int, cell_groups) -> DofLayout:
    """Layout of ``n_nodes_global`` nodes with ``bs`` DOFs each, coupled by the elements of ``cell_groups``.

    cell_groups: list of (n_el_k, nen_k) integer arrays of GLOBAL node indices, the same on every rank (groups
    may have different nen).  See the module docstring for the ownership rules.
    """
    if int(bs) != bs or bs < 1:
        raise ValueError(f"bs (DOFs per node) must be a positive integer, got {bs!r}")
    groups = _check_groups(n_nodes_global, cell_groups)
    bs, n, size, rank = int(bs), int(n_nodes_global), comm.size, comm.rank
    bounds, owner = _node_owners(n, groups, size)
    ranges = [(int(b[rank]), int(b[rank + 1])) for b in bounds]

    petsc_to_global = np.argsort(owner, kind="stable")
    petsc_index = np.empty(n, dtype=np.int64)
    petsc_index[petsc_to_global] = np.arange(n)
    counts = np.bincount(owner, minlength=size)
    start = int(counts[:rank].sum())
    owned = petsc_to_global[start:start + counts[rank]]

    mine = [g[lo:hi] for g, (lo, hi) in zip(groups, ranges)]
    touched = np.unique(np.concatenate([c.ravel() for c in mine])) if mine else np.zeros(0, np.int64)
    ghosts = touched[owner[touched] != rank]
    local_to_global = np.concatenate([owned, ghosts]).astype(np.int64)
    global_to_local = np.full(n, -1, dtype=np.int32)
    global_to_local[local_to_global] = np.arange(len(local_to_global), dtype=np.int32)

    imap = _dolfinx.index_map(comm, len(owned), petsc_index[ghosts], owner[ghosts])
    cells = [np.ascontiguousarray(global_to_local[c], dtype=np.int32) for c in mine]
    return DofLayout(comm=comm, bs=bs, n_nodes_global=n, imap=imap, cells=cells, element_ranges=ranges,
                     local_to_global=local_to_global, global_to_local=global_to_local, n_owned=len(owned),
                     owner=owner, petsc_index=petsc_index)


def local_dofs(layout: DofLayout, nodes, components=None) -> np.ndarray:
    """Local DOF indices of the given GLOBAL nodes that are on this rank (owned or ghost).

    nodes: (k,) global node indices; components: DOF components (default: all bs).  Returns a sorted int32
    array of ``local_node*bs + component``; nodes not on this rank are skipped.
    """
    nodes = np.asarray(nodes, dtype=np.int64).ravel()
    if nodes.size and (nodes.min() < 0 or nodes.max() >= layout.n_nodes_global):
        raise ValueError(f"nodes must lie in [0, {layout.n_nodes_global})")
    comps = np.arange(layout.bs) if components is None else np.asarray(components, dtype=np.int64).ravel()
    if comps.size and (comps.min() < 0 or comps.max() >= layout.bs):
        raise ValueError(f"components must lie in [0, {layout.bs}), got {comps.tolist()}")
    loc = layout.global_to_local[nodes]
    loc = loc[loc >= 0].astype(np.int64)
    return np.unique(loc[:, None] * layout.bs + comps[None, :]).astype(np.int32)


def create_matrix(layout: DofLayout, symmetric: bool = False) -> PETSc.Mat:
    """BAIJ matrix (block size bs) with the node couplings of all cell groups, zero-filled; ``symmetric``:
    SBAIJ (the upper triangle of blocks only, half the storage; element matrices are added whole and their
    lower triangle is ignored), which MUMPS's LDLᵀ factorisation and its inertia need.

    The dolfinx SparsityPattern is built on the first call and kept in ``layout.sparsity``; further matrices
    of the same topology reuse it (or reuse one matrix with ``A.zeroEntries()``).
    """
    A = _dolfinx.create_matrix(layout.comm, _sparsity(layout), "sbaij" if symmetric else "baij")
    if symmetric:
        # dolfinx's SBAIJ preallocation is not that of the upper triangle: the first assembly then
        # reallocated thousands of times (a 40k-DOF network: 8760 mallocs, 20 s, 45× the memory used); the
        # exact upper-triangle counts per block row, in the diagonal and off-diagonal parts
        A.setPreallocationNNZ(_upper_counts(layout))
        A.setOption(PETSc.Mat.Option.IGNORE_LOWER_TRIANGULAR, True)
    return A


def _sparsity(layout: DofLayout):
    """The layout's assembled dolfinx SparsityPattern, built on the first call and kept in ``layout.sparsity``."""
    if layout.sparsity is None:
        layout.sparsity = _dolfinx.sparsity_pattern(layout.comm, layout.imap, layout.bs, layout.cells,
                                                    np.arange(layout.n_owned, dtype=np.int32))
    return layout.sparsity


def _upper_counts(layout: DofLayout):
    """(d_nnz, o_nnz): blocks per owned block row of the upper triangle (global column ≥ global row) of the
    sparsity pattern, with the column owned by this rank (d) or by another (o, a higher rank)."""
    first, offsets, cols = _dolfinx.sparsity_rows(layout.sparsity)
    n = len(offsets) - 1
    rows = np.repeat(np.arange(n), np.diff(offsets))
    upper = cols >= first + rows
    owned = cols < first + n
    d = np.bincount(rows[upper & owned], minlength=n).astype(PETSc.IntType)
    o = np.bincount(rows[upper & ~owned], minlength=n).astype(PETSc.IntType)
    return d, o


def create_vector(layout: DofLayout) -> PETSc.Vec:
    """Ghosted vector: ``n_owned*bs`` owned entries, local form of ``n_local*bs`` entries, zero-filled."""
    return _dolfinx.create_vector(layout.imap, layout.bs)


def _check_element_arrays(cells_local, values, bs: int, n_local: int, ndim: int, what: str):
    cells = np.asarray(cells_local)
    if cells.ndim != 2:
        raise ValueError(f"cells_local: expected (n_el, nen), got shape {cells.shape}")
    if cells.size and (cells.min() < 0 or cells.max() >= n_local):
        raise ValueError(f"cells_local: local node indices must lie in [0, {n_local})")
    n_el, nen = cells.shape
    shape = (n_el,) + (bs * nen,) * ndim
    if np.shape(values) != shape:
        raise ValueError(f"{what}: expected shape {shape} for {n_el} elements of {nen} nodes with bs={bs}, "
                         f"got {np.shape(values)}")
    return (np.ascontiguousarray(cells, dtype=PETSc.IntType),
            np.ascontiguousarray(values, dtype=PETSc.ScalarType))


def add_element_matrices(A: PETSc.Mat, cells_local, Ke) -> None:
    """Add element matrices into A (ADD_VALUES); call ``finish_matrix(A)`` once after the last group.

    cells_local: (n_el, nen) int32 local node indices; Ke: (n_el, bs*nen, bs*nen) float64, rows and columns
    ordered node-major (element DOF a*bs + c).  Ghost rows are sent to their owners at ``finish_matrix``.
    One petsc4py call (MatSetValuesBlockedLocal per element in Cython); a numba loop calling the same PETSc
    function through ctypes measured the same speed (~0.11 s per 100k elements of 24x24).
    """
    bs = A.getBlockSize()
    n_local = A.getLGMap()[0].getSize() // bs
    cells, Ke = _check_element_arrays(cells_local, Ke, bs, n_local, 2, "Ke")
    if len(cells):
        A.setValuesBlockedLocalRCV(cells, cells, Ke, PETSc.InsertMode.ADD_VALUES)


@dataclass
class CSRMatrix:
    """A serial AIJ matrix whose value array numba fills directly (:func:`add_element_matrices_csr`), for
    PETSc's own sparse Cholesky, which takes AIJ but not block-symmetric SBAIJ.  Inserting element matrices
    through PETSc costs 4× more for AIJ than for SBAIJ (every entry of a 4×4 block by itself, a binary
    search each); here the element matrices are read in order and each row of a node block goes to its
    precomputed place (bs consecutive values).

    A: the matrix (scalar CSR with block size bs, on the array ``values``); values: (nnz,) that array;
    targets: per cell group of the layout, (n_el, bs·nen, nen) int64: the value index of entry
    (row, b·bs) of each element matrix, entries (row, b·bs + c) following it; cells: per cell group, its
    (n_el, nen) node indices (those of the layout); indptr, indices: the scalar CSR structure (row offsets
    (n_rows + 1,), column of each value (nnz,)); ``indptr[::bs]`` is the first value index of each node's
    block row.  constrained: what :func:`apply_dirichlet_csr` found for its last mask (mask, value indices
    of the entries in constrained rows and columns, whether each is a diagonal one), kept for the next call."""

    A: PETSc.Mat
    values: np.ndarray
    targets: list
    cells: list
    indptr: np.ndarray
    indices: np.ndarray
    constrained: tuple = field(default=None, repr=False)


@numba.njit(cache=True)
def _expand_blocks(offsets, cols, bs):
    """Scalar CSR (row offsets, columns) of a block pattern with sorted block columns."""
    n = offsets.shape[0] - 1
    ai = np.empty(n * bs + 1, dtype=np.int32)
    aj = np.empty(offsets[n] * bs * bs, dtype=np.int32)
    for i in range(n):
        nb = offsets[i + 1] - offsets[i]
        for c in range(bs):
            start = offsets[i] * bs * bs + c * nb * bs
            ai[i * bs + c] = start
            for k in range(nb):
                for c2 in range(bs):
                    aj[start + k * bs + c2] = cols[offsets[i] + k] * bs + c2
    ai[n * bs] = offsets[n] * bs * bs
    return ai, aj


@numba.njit(cache=True)
def _targets(offsets, cols, cells, bs):
    """:attr:`CSRMatrix.targets` of one cell group."""
    n_el, nen = cells.shape
    out = np.empty((n_el, bs * nen, nen), dtype=np.int64)
    for e in range(n_el):
        for a in range(nen):
            i = cells[e, a]
            row = cols[offsets[i]:offsets[i + 1]]
            for b in range(nen):
                k = np.searchsorted(row, cells[e, b])
                for c in range(bs):
                    out[e, a * bs + c, b] = offsets[i] * bs * bs + c * row.shape[0] * bs + k * bs
    return out


def create_csr_matrix(layout: DofLayout) -> CSRMatrix:
    """Zero-filled :class:`CSRMatrix` with the node couplings of all cell groups of a one-process layout (the
    sparsity pattern of :func:`create_matrix`, expanded to scalar entries; the full matrix, both
    triangles).  Element matrices go in by :func:`add_element_matrices_csr`, other blocks by
    :func:`add_element_matrices` (the matrix carries the blocked local-to-global map)."""
    if layout.comm.size != 1:
        raise ValueError("create_csr_matrix is for one process; use create_matrix in parallel")
    _, offsets, cols = _dolfinx.sparsity_rows(_sparsity(layout))
    offsets = np.asarray(offsets, dtype=np.int64)
    n = len(offsets) - 1
    rows = np.repeat(np.arange(n), np.diff(offsets))
    cols = np.asarray(cols, dtype=np.int64)[np.lexsort((cols, rows))]  # sorted in each row (the targets' search)
    bs = layout.bs
    ai, aj = _expand_blocks(offsets, cols, bs)
    values = np.zeros(len(aj), dtype=PETSc.ScalarType)
    ai, aj = ai.astype(PETSc.IntType), aj.astype(PETSc.IntType)
    A = PETSc.Mat().createAIJWithArrays((n * bs, n * bs), (ai, aj, values), comm=PETSc.COMM_SELF)
    A.setBlockSize(bs)  # (petsc4py 3.18's createAIJWithArrays ignores its bsize)
    lg = PETSc.LGMap().create(layout.petsc_index[layout.local_to_global].astype(PETSc.IntType), bsize=bs,
                              comm=PETSc.COMM_SELF)
    A.setLGMap(lg, lg)
    lg.destroy()
    cells = [np.ascontiguousarray(c, dtype=np.int64) for c in layout.cells]
    return CSRMatrix(A, values, [_targets(offsets, cols, c, bs) for c in cells], cells, ai, aj)


@numba.njit(parallel=True, cache=True)
def _scatter_matrices(values, targets, Ke, cells, bounds):
    """values[targets] += Ke, by node ranges [bounds[k], bounds[k + 1]) of rows, one range per thread: each
    thread reads every element but adds only the rows of its own nodes, so no value is written by two
    threads and each one sums its elements in element order (the serial sum, bit for bit)."""
    n_el, nd, nen = targets.shape
    bs = nd // nen
    for part in numba.prange(bounds.shape[0] - 1):
        lo, hi = bounds[part], bounds[part + 1]
        for e in range(n_el):
            for a in range(nen):
                node = cells[e, a]
                if node < lo or node >= hi:
                    continue
                for r in range(a * bs, (a + 1) * bs):
                    for b in range(nen):
                        at = targets[e, r, b]
                        for c in range(bs):
                            values[at + c] += Ke[e, r, b * bs + c]


def add_element_matrices_csr(M: CSRMatrix, group: int, Ke) -> None:
    """Add the element matrices Ke (n_el, bs·nen, bs·nen) of cell group ``group`` of the layout into the
    :class:`CSRMatrix` M (ADD; node-major as in :func:`add_element_matrices`; both triangles are added, so
    Ke must be whole); call ``finish_matrix(M.A)`` after the last group.  In parallel over numba's threads,
    each on the rows of a range of nodes holding an equal share of the values (the same sums as in one
    thread)."""
    t = M.targets[group]
    if np.shape(Ke) != t.shape[:2] + (t.shape[1],):
        raise ValueError(f"Ke: expected shape {t.shape[:2] + (t.shape[1],)} for cell group {group}, got "
                         f"{np.shape(Ke)}")
    starts = M.indptr[::t.shape[1] // t.shape[2]]  # each node's first value index
    parts = numba.get_num_threads()
    bounds = np.searchsorted(starts, np.linspace(0, starts[-1], parts + 1))
    bounds[-1] = len(starts) - 1
    _scatter_matrices(M.values, t, np.ascontiguousarray(Ke, dtype=np.float64), M.cells[group], bounds)


@numba.njit(cache=True)
def _constrained_entries(indptr, indices, fixed):
    """Value indices of the entries in a constrained row or column, and a flag for the diagonal ones."""
    n = 0
    for i in range(indptr.shape[0] - 1):
        for k in range(indptr[i], indptr[i + 1]):
            n += fixed[i] or fixed[indices[k]]
    at = np.empty(n, dtype=np.int64)
    diag = np.empty(n, dtype=np.bool_)
    n = 0
    for i in range(indptr.shape[0] - 1):
        for k in range(indptr[i], indptr[i + 1]):
            if fixed[i] or fixed[indices[k]]:
                at[n], diag[n] = k, indices[k] == i
                n += 1
    return at, diag


def apply_dirichlet_csr(M: CSRMatrix, fixed, diag: float = 1.0) -> None:
    """Constrain the rows and columns of M whose ``fixed`` (n_rows,) bool entry is set, in place, as
    :func:`apply_dirichlet` does without a right-hand side: A_cf = 0, A_fc = 0, A_cc = diag · I (the value
    indices of those entries found once per mask, then one indexed store)."""
    if np.shape(fixed) != (len(M.indptr) - 1,):
        raise ValueError(f"fixed: expected one flag per row ({len(M.indptr) - 1}), got shape {np.shape(fixed)}")
    fixed = np.asarray(fixed, dtype=np.bool_)
    if M.constrained is None or not np.array_equal(M.constrained[0], fixed):
        M.constrained = (fixed.copy(),) + _constrained_entries(M.indptr, M.indices, fixed)
    _, at, on_diag = M.constrained
    M.values[at] = np.where(on_diag, diag, 0.0)
    M.A.stateIncrease()  # the values changed behind PETSc's back: the next factorisation must see it


def finish_matrix(A: PETSc.Mat) -> None:
    """Final assembly of A (communicates off-process rows)."""
    A.assemble()


@numba.njit(cache=True)
def _scatter_add(out, out_abs, cells, Fe, bs):
    """out += Fe and, unless out_abs is empty, out_abs += |Fe| (node-major element vectors), in element order."""
    n_el, nen = cells.shape
    absolute = out_abs.shape[0] > 0
    for e in range(n_el):
        for a in range(nen):
            base = cells[e, a] * bs
            for c in range(bs):
                v = Fe[e, a * bs + c]
                out[base + c] += v
                if absolute:
                    out_abs[base + c] += abs(v)


def add_element_vectors(b: PETSc.Vec, cells_local, Fe) -> None:
    """Add element vectors into the local (owned + ghost) form of b; call ``finish_vector(b)`` afterwards.

    cells_local: (n_el, nen) int32 local node indices; Fe: (n_el, bs*nen) float64, node-major.
    """
    bs = b.getBlockSize()
    with b.localForm() as loc:
        cells, Fe = _check_element_arrays(cells_local, Fe, bs, loc.getSize() // bs, 1, "Fe")
        _scatter_add(loc.array, np.empty(0), cells, Fe, bs)


def add_element_forces(f, f_abs, cells, Fe) -> None:
    """Add element vectors Fe (n_el, bs·nen, node-major) into the arrays f and f_abs (n_nodes·bs,) of the
    nodes ``cells`` (n_el, nen): f += Fe and f_abs += |Fe| (the round-off scale of the sum), summed in
    element order.  ValueError for inconsistent shapes (numba does not check the indices)."""
    cells = np.asarray(cells)
    if cells.ndim != 2 or np.ndim(Fe) != 2 or Fe.shape[0] != cells.shape[0] or Fe.shape[1] % cells.shape[1]:
        raise ValueError(f"Fe: expected shape (n_el, bs·nen) for cells of shape (n_el, nen), got Fe "
                         f"{np.shape(Fe)} and cells {cells.shape}")
    bs = Fe.shape[1] // cells.shape[1]
    if np.shape(f) != np.shape(f_abs) or np.ndim(f) != 1:
        raise ValueError(f"f and f_abs: expected two 1-D arrays of equal length, got shapes {np.shape(f)} and "
                         f"{np.shape(f_abs)}")
    if cells.size and (cells.min() < 0 or (cells.max() + 1) * bs > len(f)):
        raise ValueError(f"cells: node indices must lie in [0, {len(f) // bs}) for arrays of {len(f)} values "
                         f"({bs} per node), got [{cells.min()}, {cells.max()}]")
    _scatter_add(f, f_abs, cells, Fe, bs)


def finish_vector(b: PETSc.Vec) -> None:
    """Sum ghost contributions into their owners, then copy the owners' values back into the ghosts."""
    b.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
    b.ghostUpdate(addv=PETSc.InsertMode.INSERT, mode=PETSc.ScatterMode.FORWARD)


def apply_dirichlet(A: PETSc.Mat, b, dofs_local, values=None, diag: float = 1.0) -> None:
    """Constrain DOFs symmetrically, in place, on an assembled A (and b, if given).

    dofs_local: local DOF indices (``local_node*bs + c``, e.g. from ``local_dofs``); entries of ghost nodes
    are ignored because the owning rank applies them (every rank passes the constrained DOFs it sees).
    values: prescribed values at dofs_local, one per DOF or one for all (default zero, as for Newton
    increments); they enter b only, so they are unused when b is None.

    On an SBAIJ matrix (which PETSc cannot ``MatZeroRowsColumns`` in parallel) the values must be zero, and
    the rows and columns are zeroed by a symmetric diagonal scaling and the diagonal set; so they are on
    any matrix when b is None.
    With c the constrained and f the free DOFs, this does (PETSc ``MatZeroRowsColumns``):
        b_f -= A_fc values,   A_cf = 0, A_fc = 0, A_cc = diag * I,   b_c = diag * values,
    so A stays symmetric and the solution has x_c = values.  The sparsity pattern is kept (zeros stay stored).
    """
    n_rows = A.getLocalSize()[0]
    dofs = np.asarray(dofs_local, dtype=np.int64).ravel()
    if dofs.size and dofs.min() < 0:
        raise ValueError("dofs_local must be non-negative local DOF indices")
    if values is not None:
        values = np.asarray(values, dtype=np.float64).ravel()
        if values.size not in (1, dofs.size):
            raise ValueError(f"values: expected 1 or {dofs.size} values (one per DOF), got {values.size}")
        values = np.broadcast_to(values, dofs.shape)
    keep = dofs < n_rows
    dofs = dofs[keep]
    dofs, idx = np.unique(dofs, return_index=True)
    dofs = dofs.astype(PETSc.IntType)
    x = None
    if b is None or A.getType().endswith("sbaij"):  # A ← M A M + diag (I − M), O(nnz): PETSc has no
        # MatZeroRowsColumns for MPISBAIJ, and on AIJ it took 5× longer (5.4 ms on a 684 320-entry tangent)
        if values is not None and np.any(values) and b is not None:
            raise ValueError("apply_dirichlet on a symmetric-block (SBAIJ) matrix takes zero values only")
        mask = A.createVecLeft()
        mask.set(1.0)
        mask.array[dofs] = 0.0
        A.diagonalScale(mask, mask)
        A.getDiagonal(mask)
        mask.array[dofs] = diag
        A.setDiagonal(mask)
        mask.destroy()
        if b is not None:
            b.array[dofs] = 0.0
            b.ghostUpdate(addv=PETSc.InsertMode.INSERT, mode=PETSc.ScatterMode.FORWARD)
        return
    if values is not None and b is not None:
        x = A.createVecRight()
        x.array[dofs] = values[keep][idx]
    A.zeroRowsColumnsLocal(dofs, diag, x, b)
    if x is not None:
        x.destroy()  # (petsc4py 3.18 does not free a Vec that Python drops: see shift_diagonal)
    if b is not None:
        if x is None:
            b.array[dofs] = 0.0
        b.ghostUpdate(addv=PETSc.InsertMode.INSERT, mode=PETSc.ScatterMode.FORWARD)


def shift_diagonal(A: PETSc.Mat, diagonal: np.ndarray, shift: np.ndarray, work: PETSc.Vec, unit=()) -> None:
    """diag A ← diagonal + shift in place, on an assembled A (a shifted Hessian, A + δ S).

    diagonal: (n_local_rows,) the unshifted diagonal (:func:`get_diagonal`), so that A can be shifted again
    by another amount without being re-assembled; shift: (n_local_rows,) the amount added per row; unit:
    local rows whose diagonal is set to 1 instead (the constrained DOFs after :func:`apply_dirichlet`).
    work: a Vec of A's row layout (``A.createVecLeft()``), reused from call to call: Debian's petsc4py 3.18
    does not free the memory of a Vec that Python drops without ``destroy()`` (a temporary diagonal per
    iteration leaked 16 bytes × n_dofs, 2.9 MB per iteration at 180 000 DOFs)."""
    d = work.array
    np.add(diagonal, shift, out=d)
    d[np.asarray(unit, dtype=np.int64)] = 1.0
    A.setDiagonal(work)


def get_diagonal(A: PETSc.Mat, work: PETSc.Vec) -> np.ndarray:
    """(n_local_rows,) copy of the diagonal of an assembled A, through the reused Vec work (see
    :func:`shift_diagonal`)."""
    A.getDiagonal(work)
    return work.array.copy()


def to_global_array(layout: DofLayout, vec: PETSc.Vec) -> np.ndarray:
    """(n_nodes_global*bs,) float64 copy of vec in GLOBAL node order (node-major), on every rank."""
    bs = layout.bs
    counts = np.bincount(layout.owner, minlength=layout.comm.size) * bs
    gathered = np.empty(layout.n_nodes_global * bs)
    layout.comm.Allgatherv(np.ascontiguousarray(vec.array_r[:layout.n_owned * bs]), [gathered, counts])
    return gathered.reshape(-1, bs)[layout.petsc_index].ravel()


def from_global_array(layout: DofLayout, array, vec: PETSc.Vec) -> None:
    """Set vec (owned and ghost entries) from a GLOBAL-order array of shape (n_nodes_global*bs,) or
    (n_nodes_global, bs) given on every rank; no communication."""
    arr = np.asarray(array, dtype=np.float64)
    if arr.size != layout.n_nodes_global * layout.bs:
        raise ValueError(f"array: expected {layout.n_nodes_global * layout.bs} values "
                         f"({layout.n_nodes_global} nodes x bs={layout.bs}), got shape {arr.shape}")
    with vec.localForm() as loc:
        loc.array[:] = arr.reshape(-1, layout.bs)[layout.local_to_global].ravel()
