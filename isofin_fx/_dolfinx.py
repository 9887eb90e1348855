"""Every dolfinx call of isofin-fx, in one place.

Written against dolfinx 0.5.2 (Debian 12).  The later spellings are noted next to each call, so that moving to
dolfinx 0.9/0.10 is an edit of this module only.  Everything here takes and returns numpy arrays, PETSc objects
or opaque dolfinx handles that only this module looks inside.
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


# --------------------------------------------------------------------------------------------------------------
# linear algebra
# --------------------------------------------------------------------------------------------------------------
def index_map(comm, n_owned: int, ghosts: np.ndarray, ghost_owners: np.ndarray):
    """IndexMap of ``n_owned`` owned indices and the given ghosts.

    ghosts: (n_ghosts,) int64 global indices of the ghosts, ghost_owners: (n_ghosts,) int32 owning ranks.
    0.9/0.10: ``dolfinx.common.IndexMap(comm, n_owned, ghosts, ghost_owners)``.
    """
    return dolfinx.cpp.common.IndexMap(comm, int(n_owned), np.ascontiguousarray(ghosts, dtype=np.int64),
                                       np.ascontiguousarray(ghost_owners, dtype=np.int32))


def sparsity_pattern(comm, imap, bs: int, cell_groups, diagonal_rows: np.ndarray):
    """Assembled blocked sparsity pattern of node-node couplings.

    cell_groups: list of (n_el, nen) int32 arrays of local node indices; each element couples all its nodes.
    diagonal_rows: (k,) int32 local node indices whose diagonal block is inserted as well (owned nodes, so that
    every owned row has its diagonal even if no element touches it).
    0.9/0.10: ``sp.finalize()`` instead of ``sp.assemble()``.
    """
    sp = dolfinx.cpp.la.SparsityPattern(comm, [imap, imap], [bs, bs])
    for cells in cell_groups:
        for e in cells:  # once per topology; SparsityPattern.insert takes one element at a time
            sp.insert(e, e)
    sp.insert_diagonal(np.ascontiguousarray(diagonal_rows, dtype=np.int32))
    sp.assemble()
    return sp


def create_matrix(comm, sp, kind: str = "baij"):
    """PETSc matrix of type ``kind`` ("baij" or "sbaij") from an assembled sparsity pattern; carries the
    blocked local-to-global map.

    Same spelling on 0.9/0.10 (``dolfinx.cpp.la.petsc.create_matrix``).
    """
    return dolfinx.cpp.la.petsc.create_matrix(comm, sp, kind)


def create_vector(imap, bs: int):
    """Ghosted PETSc vector over the IndexMap with block size bs.

    0.9: same; 0.10: ``dolfinx.la.petsc.create_vector([(imap, bs)])``.
    """
    return dolfinx.la.create_petsc_vector(imap, bs)


# --------------------------------------------------------------------------------------------------------------
# polyline mesh and XDMF output
# --------------------------------------------------------------------------------------------------------------
def polyline_mesh(comm, points: np.ndarray, segments: np.ndarray):
    """Linear interval mesh in 3D; all data on rank 0 (other ranks pass empty arrays).

    points: (n, 3) float64, segments: (m, 2) int64 point indices.  Points that no segment uses are dropped.
    0.9: ``ufl.Mesh(basix.ufl.element("Lagrange", "interval", 1, shape=(3,)))`` and
    ``create_mesh(comm, cells, x, e)``; 0.10: ``create_mesh(comm, cells, e, x)`` (argument order changed).
    """
    cell = ufl.Cell("interval", geometric_dimension=3)  # not ufl.interval: DG spaces need this cell object
    domain = ufl.Mesh(ufl.VectorElement("Lagrange", cell, 1))
    return dolfinx.mesh.create_mesh(comm, np.ascontiguousarray(segments, dtype=np.int64),
                                    np.ascontiguousarray(points, dtype=np.float64), domain,
                                    ghost_mode=dolfinx.mesh.GhostMode.none)


def point_space(msh, n_components: int):
    """P1 space, scalar (n_components = 1) or vector-valued with n_components components.

    0.9/0.10: ``fem.functionspace(msh, ("Lagrange", 1))`` / ``("Lagrange", 1, (n,))``.
    """
    if n_components == 1:
        return dolfinx.fem.FunctionSpace(msh, ("Lagrange", 1))
    return dolfinx.fem.VectorFunctionSpace(msh, ("Lagrange", 1), dim=n_components)


def cell_space(msh):
    """DG0 space (one value per cell).  0.9/0.10: ``fem.functionspace(msh, ("DG", 0))``."""
    return dolfinx.fem.FunctionSpace(msh, ("DG", 0))


def point_dof_inputs(V) -> np.ndarray:
    """(n_local_dofs,) int64: the input point index (as given to polyline_mesh) of each local node of P1 space V.

    0.9/0.10: geometry/space dofmaps are plain (n_cells, 2) arrays (``msh.geometry.dofmap``,
    ``V.dofmap.list``), ``msh.geometry.input_global_indices`` unchanged.
    """
    msh = V.mesh
    geo = msh.geometry.dofmap.array          # geometry node of each cell vertex
    dof = V.dofmap.list.array                # P1 node of each cell vertex (same cell-local vertex order)
    n_dofs = V.dofmap.index_map.size_local + V.dofmap.index_map.num_ghosts
    dof_to_geo = np.empty(n_dofs, dtype=np.int64)
    dof_to_geo[dof] = geo
    return np.asarray(msh.geometry.input_global_indices, dtype=np.int64)[dof_to_geo]


def cell_dof_inputs(W) -> np.ndarray:
    """(n_local_cells,) int64: the input segment index of each local dof of the DG0 space W.

    0.9/0.10: ``msh.topology.original_cell_index`` unchanged; ``W.dofmap.list`` is an (n_cells, 1) array.
    """
    msh = W.mesh
    n_cells = msh.topology.index_map(msh.topology.dim).size_local
    dofs = W.dofmap.list.array[:n_cells]
    out = np.empty(len(dofs), dtype=np.int64)
    out[dofs] = np.asarray(msh.topology.original_cell_index, dtype=np.int64)[:n_cells]
    return out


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
    0.9/0.10: the same calls (the warning is logged by spdlog, at the same level).
    """
    level = dolfinx.log.get_log_level()
    dolfinx.log.set_log_level(dolfinx.log.LogLevel.ERROR)
    try:
        with dolfinx.io.XDMFFile(comm, path, "w") as f:
            for u in functions:
                f.write_function(u, float(t))
    finally:
        dolfinx.log.set_log_level(level)
