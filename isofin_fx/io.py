"""Output: sampling of patches (:class:`Sampler`), XDMF time series of sampled curves (dolfinx), CSV step
tables, JSON summaries, checkpoints.

XDMF layout: one linear interval mesh in 3D (the sampled polyline) and one temporal collection whose Grid per
``write`` call holds every field of that step on that mesh: point fields as P1 functions (scalars, or
3-component vectors), cell fields as DG0 functions, all as Attributes of the one Grid (so a viewer shows one
dataset with every array, not a block per field; docs/paraview.md).  dolfinx reorders points and cells; the
fields are mapped through the mesh's input indices, so the values land on the points/segments the caller
gave.  The mesh goes to ``<name>.h5`` once; every step to a file of its own in ``<name>_steps/``, complete
before it is renamed there and never modified after; the ``<name>.xdmf`` file is then replaced (atomically,
by a staged copy) by one that lists that step too.  So a run killed at any moment keeps a valid XDMF file
listing every finished step, and every listed step is readable (:class:`XDMFSeries`).
"""
from __future__ import annotations

import csv
import json
import math
import os
import shutil
import xml.etree.ElementTree as ET
from xml.sax.saxutils import quoteattr
from pathlib import Path

import numpy as np
import scipy.sparse as sp
from mpi4py import MPI

from . import _dolfinx, nurbs
from .curves import node_basis
from .model import ROLES

_XDMF_HEADER = '<?xml version="1.0"?>\n<!DOCTYPE Xdmf SYSTEM "Xdmf.dtd" []>\n'  # as dolfinx writes it


def _ensure_parent(path) -> Path:
    """Create the parent directory of path; OSError naming it if that is impossible or it is not writable."""
    path = Path(path)
    parent = path.parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise OSError(f"cannot create output directory {str(parent)!r} for {str(path)!r}: {err}") from err
    if not os.access(parent, os.W_OK):
        raise OSError(f"output directory {str(parent)!r} is not writable")
    return path


def _check_polyline(points, segments):
    points = np.asarray(points, dtype=np.float64)
    segments = np.asarray(segments)
    if points.ndim != 2 or points.shape[1] != 3:
        raise ValueError(f"points: expected shape (n, 3), got {points.shape}")
    if not np.all(np.isfinite(points)):
        raise ValueError("points: coordinates must be finite")
    if segments.ndim != 2 or segments.shape[1] != 2 or len(segments) == 0:
        raise ValueError(f"segments: expected shape (m, 2) with m >= 1, got {segments.shape}")
    if not np.issubdtype(segments.dtype, np.integer):
        raise ValueError(f"segments: point indices must be integers, got dtype {segments.dtype}")
    if segments.min() < 0 or segments.max() >= len(points):
        raise ValueError(f"segments: point indices must lie in [0, {len(points)})")
    if np.any(segments[:, 0] == segments[:, 1]):
        raise ValueError("segments: a segment joins a point to itself")
    return points, segments.astype(np.int64)


def _on_root(comm, check, *args, share=False):
    """Run check(*args) on rank 0; an error there is raised on every rank.  Returns the result on rank 0 (on
    every rank if share, by broadcast) and None elsewhere."""
    result = None
    if comm.rank == 0:
        try:
            result = ("ok", check(*args))
        except ValueError as err:
            result = ("error", str(err))
    status = comm.bcast(None if result is None or result[0] == "ok" else result[1], root=0)
    if status is not None:
        raise ValueError(status)
    if share:
        return comm.bcast(result[1] if comm.rank == 0 else None, root=0)
    return result[1] if comm.rank == 0 else None


def _fsync(path) -> None:
    """Flush the file ``path`` to the disk (before renaming it into place: durable even if the machine fails)."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _xml_text(elem, level):
    """elem as XML text at nesting depth ``level`` (two spaces a level, as dolfinx writes it), ending in a
    newline."""
    ET.indent(elem, space="  ", level=level)
    elem.tail = "\n"
    return "  " * level + ET.tostring(elem, encoding="unicode")


def _double(elem):
    """Mark the DataItem of a Geometry or Attribute element as 8-byte floats (dolfinx writes doubles but leaves
    the precision out, which XDMF readers take as 4 bytes)."""
    elem.find("DataItem").attrib.update(NumberType="Float", Precision="8")


class XDMFSeries:
    """XDMF time series on a polyline; a killed process leaves every finished step readable.

    XDMFSeries(path, points (n, 3), segments (m, 2) int, comm): points and segments are given on rank 0 (other
    ranks may pass empty arrays).  Points that no segment uses are not in the mesh.  With ``<name>`` the path
    without its ``.xdmf`` suffix, the series is

    * ``<name>.xdmf``, the file to open (ParaView): one temporal collection ``<name>`` with one Grid per step
      (``<name>_KKKKKK``: its Time, the mesh's Topology and Geometry from ``<name>.h5``, and one Attribute per
      field, Center "Node" or "Cell", whose HDF DataItem names its step's file by a path relative to the
      ``.xdmf``; float data are marked 8-byte, so readers get the doubles written).  Before the first write
      it holds the mesh Grid alone;
    * ``<name>.h5``: the mesh (points, segments), written once, at construction;
    * ``<name>_steps/<name>_KKKKKK.h5``: the fields of the k-th write (k = 0, 1, …), one file per step, not
      modified once renamed there.

    Each write goes (collectively, dolfinx) to a new XDMF/HDF5 pair in the staging directory
    ``.<name>.stage/``; rank 0 then flushes the step's ``.h5`` to the disk and renames it into
    ``<name>_steps/``, and replaces ``<name>.xdmf`` by a flushed staged copy that lists the new step too (both
    ``os.replace``, atomic).  So a process killed at any moment leaves a ``.xdmf`` listing exactly the
    finished steps, each with its complete file.  Creating a series deletes the step files of an earlier
    series at the same path.
    """

    def __init__(self, path, points, segments, comm=MPI.COMM_WORLD):
        self.comm = comm
        if Path(path).suffix != ".xdmf":
            raise ValueError(f"XDMFSeries path must end in .xdmf, got {str(path)!r}")
        self.path = _ensure_parent(path)
        checked = _on_root(comm, _check_polyline, points, segments)
        pts, segs = checked if comm.rank == 0 else (np.zeros((0, 3)), np.zeros((0, 2), dtype=np.int64))
        self.n_points, self.n_cells = comm.bcast((len(pts), len(segs)), root=0)
        self._mesh = _dolfinx.polyline_mesh(comm, pts, segs)
        self._spaces = {}      # "scalar" | "vector" | "cell" -> (space, input index of each local dof)
        self._functions = {}   # field name -> (kind, Function)
        self._closed = False
        self._n_steps = 0
        f = _dolfinx.xdmf_open(comm, str(self.path), "w")
        _dolfinx.xdmf_write_mesh(f, self._mesh)
        f.close()
        self._stage = self.path.parent / f".{self.path.stem}.stage"
        self._steps = self.path.parent / f"{self.path.stem}_steps"
        if comm.rank == 0:
            shutil.rmtree(self._stage, ignore_errors=True)
            self._stage.mkdir()
            self._steps.mkdir(exist_ok=True)
            for old in self._steps.glob(f"{self.path.stem}_*.h5"):
                old.unlink()
            root = ET.parse(self.path).getroot()
            mesh = root.find("Domain/Grid")
            self._mesh_xml = [mesh.find("Topology"), mesh.find("Geometry")]   # copied into every step Grid
            _double(self._mesh_xml[1])
            # the text of the step Grids (kept as text: serializing only the new Grid keeps a write's cost
            # independent of the step count)
            self._xml_head = (f'{_XDMF_HEADER}<Xdmf Version="{root.get("Version")}">\n  <Domain>\n'
                              f'    <Grid Name={quoteattr(self.path.stem)} GridType="Collection" '
                              'CollectionType="Temporal">\n')
            self._xml_steps = []
        comm.barrier()

    def _space(self, kind):
        if kind not in self._spaces:
            if kind == "cell":
                V = _dolfinx.cell_space(self._mesh)
                self._spaces[kind] = (V, _dolfinx.cell_dof_inputs(V))
            else:
                V = _dolfinx.point_space(self._mesh, 3 if kind == "vector" else 1)
                self._spaces[kind] = (V, _dolfinx.point_dof_inputs(V))
        return self._spaces[kind]

    def _check_fields(self, point_fields, cell_fields):
        fields = {}
        for name, value in point_fields.items():
            value = np.asarray(value, dtype=np.float64)
            if value.shape == (self.n_points,):
                fields[name] = ("scalar", value)
            elif value.shape == (self.n_points, 3):
                fields[name] = ("vector", value)
            else:
                raise ValueError(f"point field {name!r}: expected shape ({self.n_points},) or "
                                 f"({self.n_points}, 3), got {value.shape}")
        for name, value in cell_fields.items():
            value = np.asarray(value, dtype=np.float64)
            if name in fields:
                raise ValueError(f"field name {name!r} is used for a point field and a cell field")
            if value.shape != (self.n_cells,):
                raise ValueError(f"cell field {name!r}: expected shape ({self.n_cells},), got {value.shape}")
            fields[name] = ("cell", value)
        if not fields:
            raise ValueError("XDMFSeries.write: no point or cell fields given")
        for name, (kind, _) in fields.items():
            if not isinstance(name, str) or not name or "/" in name:
                raise ValueError(f"field name {name!r}: expected a non-empty string without '/'")
            if name in self._functions and self._functions[name][0] != kind:
                raise ValueError(f"field {name!r} was written as a {self._functions[name][0]} field before, "
                                 f"now given as a {kind} field")
        return fields

    def write(self, t: float, point_fields=None, cell_fields=None) -> None:
        """Write one time step: point_fields {name: (n,) or (n, 3)}, cell_fields {name: (m,)} (rank 0's data).
        On return the step is listed in the ``.xdmf`` file."""
        if self._closed:
            raise ValueError(f"XDMFSeries {str(self.path)!r} is closed")
        fields = _on_root(self.comm, self._check_fields, point_fields or {}, cell_fields or {}, share=True)
        functions = []
        for name, (kind, value) in fields.items():
            V, inputs = self._space(kind)
            if name not in self._functions:
                self._functions[name] = (kind, _dolfinx.function(V, name))
            u = self._functions[name][1]
            _dolfinx.function_values(u)[:] = value[inputs].ravel()
            functions.append(u)
        staged = self._stage / f"{self.path.stem}_{self._n_steps:06d}.xdmf"
        _dolfinx.xdmf_write_functions(self.comm, str(staged), functions, t)
        self.comm.barrier()
        if self.comm.rank == 0:
            self._publish(staged)
        self.comm.barrier()
        self._n_steps += 1

    def _publish(self, staged):
        """Rank 0: move the staged step's .h5 into the step directory, then list its Grids in the .xdmf."""
        h5 = staged.with_suffix(".h5")
        final = self._steps / h5.name
        _fsync(h5)
        os.replace(h5, final)
        ref = final.relative_to(self.path.parent).as_posix()
        step = ET.Element("Grid", Name=final.stem, GridType="Uniform")
        for k, field_grid in enumerate(ET.parse(staged).getroot().iterfind("Domain/Grid/Grid")):  # one a field
            if k == 0:
                step.append(field_grid.find("Time"))
                step.extend(self._mesh_xml)
            attribute = field_grid.find("Attribute")
            item = attribute.find("DataItem")   # "<step>.h5:/Function/<name>/<t>"
            item.text = ref + item.text.strip()[len(h5.name):]
            _double(attribute)
            step.append(attribute)
        self._xml_steps.append(_xml_text(step, 3))
        copy = self._stage / self.path.name
        copy.write_text(self._xml_head + "".join(self._xml_steps) + "    </Grid>\n  </Domain>\n</Xdmf>\n")
        _fsync(copy)
        os.replace(copy, self.path)
        staged.unlink()

    def close(self) -> None:
        """Mark the series finished (every step is already on disk)."""
        self._closed = True

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _format(value) -> str:
    if value is None:
        return ""
    if isinstance(value, (float, np.floating)):
        return repr(float(value))
    if isinstance(value, (bool, np.bool_)):
        return str(int(value))
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    return str(value)


class StepTable:
    """CSV table written one row at a time (a killed run keeps every appended row).

    StepTable(path, columns) creates the file (and its directory) and writes the header; call on one rank.
    """

    def __init__(self, path, columns):
        self.path = _ensure_parent(path)
        self.columns = [str(c) for c in columns]
        if not self.columns or len(set(self.columns)) != len(self.columns):
            raise ValueError(f"StepTable {str(self.path)!r}: columns must be non-empty and unique, "
                             f"got {self.columns}")
        self._write("w", self.columns)

    def _write(self, mode, cells):
        try:
            with open(self.path, mode, newline="") as f:
                csv.writer(f).writerow(cells)
        except OSError as err:
            raise OSError(f"cannot write {str(self.path)!r}: {err}") from err

    def append(self, row: dict) -> None:
        """Append one row {column: value}; missing columns are left empty, unknown ones raise ValueError."""
        unknown = set(row) - set(self.columns)
        if unknown:
            raise ValueError(f"StepTable {str(self.path)!r}: unknown columns {sorted(unknown)}")
        self._write("a", [_format(row.get(c)) for c in self.columns])


def _column(values):
    for kind in (int, float):
        try:
            return np.array([kind(v) if v != "" else math.nan for v in values])
        except ValueError:
            continue
    return np.array(values)


def read_csv(path) -> dict:
    """{column: array} of a CSV file with a header: int64 or float64 arrays where the column is numeric
    (empty cells read as NaN), string arrays otherwise."""
    try:
        with open(path, newline="") as f:
            rows = list(csv.reader(f))
    except OSError as err:
        raise OSError(f"cannot read {str(path)!r}: {err}") from err
    if not rows:
        raise ValueError(f"{str(path)!r} is empty (no header)")
    header, body = rows[0], rows[1:]
    return {name: _column([r[k] if k < len(r) else "" for r in body]) for k, name in enumerate(header)}


def _jsonable(obj):
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, Path):
        return str(obj)
    return obj


def write_json(path, data) -> None:
    """Write data (dicts, lists, numpy arrays and scalars, paths) as indented JSON, creating the directory."""
    path = _ensure_parent(path)
    try:
        text = json.dumps(_jsonable(data), indent=2)
    except TypeError as err:
        raise ValueError(f"cannot write {str(path)!r} as JSON: {err}") from err
    try:
        path.write_text(text + "\n")
    except OSError as err:
        raise OSError(f"cannot write {str(path)!r}: {err}") from err


class Sampler:
    """Every patch of ``roles`` (default all but the strips, which lie on fibre and arc control legs and
    carry no geometry of their own) sampled at ``per_element`` segments per knot span into one polyline.

    points (n, 3) reference positions; segments (m, 2); S (n, n_nodes) sparse: sampled value = S @ nodal
    translation; St: the same with the patch's twist signs (twist ψ = St @ θ); cell data role, fibre, patch,
    element (row of the element in its problem group, for energy densities) per segment.
    """

    def __init__(self, model, per_element=8, roles=("beam", "fibre", "arc")):
        if isinstance(per_element, bool) or not isinstance(per_element, int) or per_element < 1:
            raise ValueError(f"per_element must be an integer >= 1, got {per_element!r}")
        rows, cols, vals, tvals = [], [], [], []
        segs, role, fibre, patch, elem = [], [], [], [], []
        n = 0
        self._elem_keys = []
        for pid, pt in enumerate(model.patches):
            if pt.role not in roles:
                continue
            c = pt.curve
            p = c.degree
            spans, first = nurbs.elements(c.knots, p)
            t = np.linspace(0.0, 1.0, per_element + 1)
            u = (spans[:, :1] + (spans[:, 1:] - spans[:, :1]) * t).ravel()
            u = np.concatenate([u[:1], u.reshape(len(spans), -1)[:, 1:].ravel()])
            local, R = node_basis(c, u, 0)
            sgn = model.twist_signs(pid)
            k = len(u)
            rows.append(np.repeat(np.arange(n, n + k), p + 1))
            cols.append(pt.nodes[local].ravel())
            vals.append(R[:, 0].ravel())
            tvals.append((R[:, 0] * sgn[local]).ravel())
            ne = len(spans)
            s = np.arange(n, n + k - 1)
            segs.append(np.stack([s, s + 1], axis=1))
            role.append(np.full(k - 1, ROLES.index(pt.role)))
            fibre.append(np.full(k - 1, pt.fibre))
            patch.append(np.full(k - 1, pid))
            elem.append(np.repeat(np.arange(ne), per_element))
            n += k
        if n == 0:
            raise ValueError(f"the model has no patches of roles {roles} to sample")
        shape = (n, model.n_nodes)
        r, cidx = np.concatenate(rows), np.concatenate(cols)
        self.S = sp.csr_matrix((np.concatenate(vals), (r, cidx)), shape=shape)
        self.St = sp.csr_matrix((np.concatenate(tvals), (r, cidx)), shape=shape)
        self.points = self.S @ model.X
        self.segments = np.concatenate(segs).astype(np.int64)
        self.role = np.concatenate(role).astype(float)
        self.fibre = np.concatenate(fibre).astype(float)
        self.patch = np.concatenate(patch)
        self.element = np.concatenate(elem)

    def displacement(self, U):
        return self.S @ np.asarray(U)[:, :3]

    def twist(self, U):
        return self.St @ np.asarray(U)[:, 3]

    def energy_density(self, problem, U):
        """(m, 3) energy per reference length (membrane, bending, torsion) of the element of each segment."""
        if getattr(self, "_bound", None) is not problem:
            patch = np.concatenate([g.patch for g in problem.groups])
            order = np.argsort(patch, kind="stable")  # elements of a patch are contiguous, in span order
            local = np.empty(len(patch), dtype=np.int64)
            first = np.searchsorted(patch[order], patch[order])
            local[order] = np.arange(len(patch)) - first
            lookup = {(int(p), int(l)): k for k, (p, l) in enumerate(zip(patch, local))}
            self._seg_elem = np.array([lookup[(int(p), int(e))] for p, e in zip(self.patch, self.element)])
            self._length = np.concatenate([(g.wq * g.nA).sum(axis=1) for g in problem.groups])
            self._bound = problem
        En = np.concatenate(problem.element_energies(U))
        return (En / self._length[:, None])[self._seg_elem]


_STEP_FILE = "step_{:06d}.npz"


class Checkpoint:
    """Converged states of a run in the directory ``path``: one ``step_NNNNNN.npz`` per step.

    ``write(step, lam, U, **arrays)`` stores the step index, the load factor λ, the nodal state U
    (n_nodes, 4) and any further arrays (residual history, energies, ...).  Each file is written to a
    temporary name in the same directory, flushed and fsynced, and then renamed onto its final name
    (``os.replace`` is atomic), so a killed run leaves only complete files, one per finished step.
    Creating a Checkpoint deletes the step files after ``first_step`` (left from an earlier run: a fresh run
    has ``first_step=0``, a run restarted from step k has ``first_step=k``).  Call on one rank.
    """

    def __init__(self, path, first_step=0):
        self.path = Path(path)
        _ensure_parent(self.path / _STEP_FILE.format(0))
        for step in checkpoint_steps(self.path):
            if step > first_step:
                (self.path / _STEP_FILE.format(step)).unlink()

    def write(self, step, lam, U, **arrays) -> Path:
        """Store one converged step (see the class); returns the file's path."""
        U = np.asarray(U, dtype=np.float64)
        if U.ndim != 2 or U.shape[1] != 4 or not np.all(np.isfinite(U)):
            raise ValueError(f"checkpoint state U must be a finite (n_nodes, 4) array, got shape {U.shape}")
        if {"step", "lam", "U"} & set(arrays):
            raise ValueError("checkpoint arrays may not be called 'step', 'lam' or 'U'")
        final = self.path / _STEP_FILE.format(int(step))
        tmp = final.with_name("." + final.name + ".tmp")
        try:
            with open(tmp, "wb") as f:
                np.savez(f, step=np.int64(step), lam=np.float64(lam), U=U, **arrays)
                f.flush()
                os.fsync(f.fileno())
            os.replace(tmp, final)
        except OSError as err:
            raise OSError(f"cannot write checkpoint {str(final)!r}: {err}") from err
        return final


def checkpoint_steps(path) -> list:
    """Sorted step indices of the complete step files in the checkpoint directory ``path``."""
    path = Path(path)
    if not path.is_dir():
        raise FileNotFoundError(f"no checkpoint directory {str(path)!r}")
    steps = []
    for f in path.glob("step_*.npz"):
        try:
            steps.append(int(f.stem[5:]))
        except ValueError:
            continue
    return sorted(steps)


def read_checkpoint(path, step=None) -> dict:
    """{"step", "lam", "U" (n_nodes, 4), further arrays} of step ``step`` (default: the last) of a checkpoint
    directory; FileNotFoundError if there is no such step, ValueError if the file is not a checkpoint."""
    steps = checkpoint_steps(path)
    if not steps:
        raise FileNotFoundError(f"checkpoint directory {str(path)!r} holds no steps")
    step = steps[-1] if step is None else int(step)
    if step not in steps:
        raise FileNotFoundError(f"checkpoint {str(path)!r} has no step {step} (steps {steps[0]}..{steps[-1]})")
    file = Path(path) / _STEP_FILE.format(step)
    try:
        with np.load(file, allow_pickle=False) as data:
            out = {k: data[k] for k in data.files}
    except (OSError, ValueError, EOFError) as err:
        raise ValueError(f"{str(file)!r} is not a checkpoint file: {err}") from err
    if not {"step", "lam", "U"} <= set(out):
        raise ValueError(f"{str(file)!r} is not a checkpoint file: no step, lam or U")
    out["step"], out["lam"] = int(out["step"]), float(out["lam"])
    return out
