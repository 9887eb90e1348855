"""Every dolfinx call of isofin-fx, in one place.

Runs on dolfinx 0.5.2 (Debian 12), 0.9 (Debian 13) and 0.11 (Debian sid), the releases tested (docs/install.md).
Where the API changed, the branch tests :data:`DOLFINX_VERSION` against the release that changed it and says
so in a comment ("dolfinx 0.9: ...").  Everything here takes and returns numpy arrays, PETSc objects or opaque
dolfinx handles that only this module looks inside.
"""
from __future__ import annotations

import numpy as np

import dolfinx
import dolfinx.cpp
import dolfinx.fem
import dolfinx.io
import dolfinx.la
import dolfinx.log
import dolfinx.mesh
import ufl
from mpi4py import MPI

#: (major, minor) of the dolfinx in use
DOLFINX_VERSION = tuple(int(part) for part in dolfinx.__version__.split(".")[:2])

if DOLFINX_VERSION >= (0, 9):
    import basix.ufl
if DOLFINX_VERSION >= (0, 10):
    import dolfinx.la.petsc

_CONSENSUS_NBX_TAG = 1202   # the tag of dolfinx::MPI::tag::consensus_nbx (dolfinx/common/MPI.h)


# --------------------------------------------------------------------------------------------------------------
# linear algebra
# --------------------------------------------------------------------------------------------------------------
def index_map(comm, n_owned: int, ghosts: np.ndarray, ghost_owners: np.ndarray):
    """IndexMap of ``n_owned`` owned indices and the given ghosts.

    ghosts: (n_ghosts,) int64 global indices of the ghosts, ghost_owners: (n_ghosts,) int32 owning ranks.
    """
    args = (comm, int(n_owned), np.ascontiguousarray(ghosts, dtype=np.int64),
            np.ascontiguousarray(ghost_owners, dtype=np.int32))
    if DOLFINX_VERSION >= (0, 10):
        # dolfinx 0.10: the binding takes the MPI tag of the ghost-owner exchange, without the C++ default
        # (dolfinx::MPI::tag::consensus_nbx = 1202)
        return dolfinx.cpp.common.IndexMap(*args, _CONSENSUS_NBX_TAG)
    return dolfinx.cpp.common.IndexMap(*args)


def sparsity_pattern(comm, imap, bs: int, cell_groups, diagonal_rows: np.ndarray):
    """Assembled blocked sparsity pattern of node-node couplings.

    cell_groups: list of (n_el, nen) int32 arrays of local node indices; each element couples all its nodes.
    diagonal_rows: (k,) int32 local node indices whose diagonal block is inserted as well (owned nodes, so that
    every owned row has its diagonal even if no element touches it).
    """
    sp = dolfinx.cpp.la.SparsityPattern(comm, [imap, imap], [bs, bs])
    for cells in cell_groups:
        for e in cells:  # once per topology; SparsityPattern.insert takes one element at a time
            sp.insert(e, e)
    sp.insert_diagonal(np.ascontiguousarray(diagonal_rows, dtype=np.int32))
    if DOLFINX_VERSION >= (0, 9):  # dolfinx 0.9: assemble() renamed finalize()
        sp.finalize()
    else:
        sp.assemble()
    return sp


def sparsity_rows(sp):
    """The assembled pattern's owned block rows: (first global row, offsets (n_owned + 1,), global block
    column indices), in the IndexMap's (= PETSc's) numbering."""
    g = sp.graph
    if DOLFINX_VERSION >= (0, 8):  # dolfinx 0.8 (nanobind): a pair (edges, offsets)
        cols, offsets = g
    else:
        cols, offsets = g.array, g.offsets
    rmap = sp.index_map(0)
    # dolfinx 0.11: no column_index_map(); index_map(1) is the column map, updated by finalize() (0.5–0.9:
    # index_map(1) is the map before the assembled pattern's extra ghost columns)
    cmap = sp.column_index_map() if hasattr(sp, "column_index_map") else sp.index_map(1)
    n = rmap.size_local
    offsets = np.asarray(offsets, dtype=np.int64)[:n + 1]  # (dolfinx 0.5's graph also has the ghost rows)
    lo = cmap.local_range[0]
    glob = np.concatenate([np.arange(lo, lo + cmap.size_local), np.asarray(cmap.ghosts, dtype=np.int64)])
    return rmap.local_range[0], offsets, glob[np.asarray(cols, dtype=np.int64)[:offsets[-1]]]


def create_matrix(comm, sp, kind: str = "baij"):
    """PETSc matrix of type ``kind`` ("baij" or "sbaij") from an assembled sparsity pattern; carries the
    blocked local-to-global map.

    Same spelling on 0.9/0.10 (``dolfinx.cpp.la.petsc.create_matrix``).
    """
    return dolfinx.cpp.la.petsc.create_matrix(comm, sp, kind)


def create_vector(imap, bs: int):
    """Ghosted PETSc vector over the IndexMap with block size bs."""
    if DOLFINX_VERSION >= (0, 10):  # dolfinx 0.10: moved to dolfinx.la.petsc, takes a list of (map, bs)
        return dolfinx.la.petsc.create_vector([(imap, bs)])
    return dolfinx.la.create_petsc_vector(imap, bs)


# --------------------------------------------------------------------------------------------------------------
# polyline mesh and XDMF output
# --------------------------------------------------------------------------------------------------------------
def polyline_mesh(comm, points: np.ndarray, segments: np.ndarray):
    """Linear interval mesh in 3D; all data on rank 0 (other ranks pass empty arrays).

    points: (n, 3) float64, segments: (m, 2) int64 point indices.  Points that no segment uses are dropped.
    Junction points may be shared by any number of segments.  Cells are not ghosted.
    """
    cells = np.ascontiguousarray(segments, dtype=np.int64)
    x = np.ascontiguousarray(points, dtype=np.float64)
    if DOLFINX_VERSION < (0, 9):
        cell = ufl.Cell("interval", geometric_dimension=3)  # not ufl.interval: DG spaces need this cell object
        domain = ufl.Mesh(ufl.VectorElement("Lagrange", cell, 1))
        return dolfinx.mesh.create_mesh(comm, cells, x, domain, ghost_mode=dolfinx.mesh.GhostMode.none)
    # dolfinx 0.9 (ufl 2024.2): coordinate elements from basix.ufl; no ghost_mode (unghosted by default)
    domain = ufl.Mesh(basix.ufl.element("Lagrange", "interval", 1, shape=(3,)))
    if DOLFINX_VERSION < (0, 10):
        return dolfinx.mesh.create_mesh(comm, cells, x, domain)
    # dolfinx 0.10: create_mesh(comm, cells, e, x) (order changed); a "facet" (vertex) of an interval mesh
    # joins at most max_facet_to_cell_links cells (default 2), so pass the largest junction valence
    valence = int(np.bincount(cells.ravel()).max()) if cells.size else 0
    return dolfinx.mesh.create_mesh(comm, cells, domain, x,
                                    max_facet_to_cell_links=max(2, comm.allreduce(valence, op=MPI.MAX)))


def point_space(msh, n_components: int):
    """P1 space, scalar (n_components = 1) or vector-valued with n_components components."""
    if DOLFINX_VERSION >= (0, 9):  # dolfinx 0.9: FunctionSpace/VectorFunctionSpace replaced by functionspace
        return dolfinx.fem.functionspace(msh, ("Lagrange", 1) if n_components == 1 else
                                         ("Lagrange", 1, (n_components,)))
    if n_components == 1:
        return dolfinx.fem.FunctionSpace(msh, ("Lagrange", 1))
    return dolfinx.fem.VectorFunctionSpace(msh, ("Lagrange", 1), dim=n_components)


def cell_space(msh):
    """DG0 space (one value per cell)."""
    if DOLFINX_VERSION >= (0, 9):  # dolfinx 0.9: functionspace
        return dolfinx.fem.functionspace(msh, ("DG", 0))
    return dolfinx.fem.FunctionSpace(msh, ("DG", 0))


def point_dof_inputs(V) -> np.ndarray:
    """(n_local_dofs,) int64: the input point index (as given to polyline_mesh) of each local node of P1 space V."""
    msh = V.mesh
    geo = _flat(msh.geometry.dofmap)         # geometry node of each cell vertex
    dof = _flat(V.dofmap.list)               # P1 node of each cell vertex (same cell-local vertex order)
    n_dofs = V.dofmap.index_map.size_local + V.dofmap.index_map.num_ghosts
    dof_to_geo = np.empty(n_dofs, dtype=np.int64)
    dof_to_geo[dof] = geo
    return np.asarray(msh.geometry.input_global_indices, dtype=np.int64)[dof_to_geo]


def cell_dof_inputs(W) -> np.ndarray:
    """(n_local_cells,) int64: the input segment index of each local dof of the DG0 space W."""
    msh = W.mesh
    n_cells = msh.topology.index_map(msh.topology.dim).size_local
    dofs = _flat(W.dofmap.list)[:n_cells]
    out = np.empty(len(dofs), dtype=np.int64)
    out[dofs] = np.asarray(msh.topology.original_cell_index, dtype=np.int64)[:n_cells]
    return out


def _flat(dofmap) -> np.ndarray:
    """The cell-by-cell entries of a dofmap, flat."""
    if DOLFINX_VERSION >= (0, 9):  # dolfinx 0.9: dofmaps are (n_cells, n) arrays, no longer AdjacencyLists
        return np.asarray(dofmap).ravel()
    return dofmap.array


def function(V, name: str):
    """A named Function on V."""
    return dolfinx.fem.Function(V, name=name)


def function_values(u) -> np.ndarray:
    """The local (owned + ghost) value array of a Function, writable in place; same on 0.9/0.10."""
    return u.x.array


def xdmf_open(comm, path: str, mode: str):
    """Open an XDMF file ("w" new, "a" append); same spelling on 0.9/0.10."""
    return dolfinx.io.XDMFFile(comm, path, mode)


def xdmf_write_mesh(f, msh) -> None:
    f.write_mesh(msh)


def xdmf_write_functions(comm, path: str, functions, t: float) -> None:
    """New XDMF file ``path`` (and its ``.h5`` beside it) holding the Functions at time t, without a mesh;
    collective, closed on return.

    Each Function gets a temporal-collection Grid whose step Grid takes its Topology and Geometry by
    ``xi:include`` from the first Uniform Grid of the Domain: valid once merged into a file whose first Grid is
    the mesh the Functions live on (written by :func:`xdmf_write_mesh`).  dolfinx warns that the file has no
    mesh ("Write mesh before function!"); that warning is muted for the call.
    The XInclude namespace is the W3C's ``http://www.w3.org/2001/XInclude`` on every release.
    """
    level = dolfinx.log.get_log_level()
    dolfinx.log.set_log_level(dolfinx.log.LogLevel.ERROR)
    try:
        with dolfinx.io.XDMFFile(comm, path, "w") as f:
            for u in functions:
                f.write_function(u, float(t))
    finally:
        dolfinx.log.set_log_level(level)
    if DOLFINX_VERSION >= (0, 9):
        # dolfinx 0.9 declares xmlns:xi="https://www.w3.org/2001/XInclude", a namespace that XInclude processors
        # (VTK's and ParaView's XDMF readers) do not know: they then ignore the mesh includes and crash
        if comm.rank == 0:
            with open(path, encoding="utf-8") as f:
                text = f.read()
            with open(path, "w", encoding="utf-8") as f:
                f.write(text.replace('xmlns:xi="https://www.w3.org/2001/XInclude"',
                                     'xmlns:xi="http://www.w3.org/2001/XInclude"', 1))
        comm.barrier()
