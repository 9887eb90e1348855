"""Output shared by the beam demos: the steps of a run (XDMF, CSV, checkpoint; the checkpoint also for box
runs), a picture of deformed beams, CSV tables and a printed comparison of computed against reference values.

Every function takes plain results (:class:`~isofin_fx.solvers.StepResult` lists, models, numbers), so a
demo reads as: run a benchmark, then hand its results to these writers.  :class:`RunWriter` writes a run
while it goes (the solver's step callback), with a checkpoint to restart it from.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .io import Checkpoint, Sampler, StepTable, XDMFSeries, checkpoint_steps, read_checkpoint
from .plot import render_fibres
from .solvers import StepResult

_CHECKPOINT_FIELDS = ("iterations", "residuals", "energy", "external", "f_int", "seconds")


class RunWriter:
    """Output of a run written step by step: pass it as the ``callback`` of :func:`~isofin_fx.solvers.solve`.

    RunWriter(directory, name, row=None, restart=False); call :meth:`start` with the problem before the
    run.  Each converged step is on disk before the solver goes on, in

    * ``<name>.xdmf`` (+ ``<name>.h5``, the mesh, and ``<name>_steps/``, one HDF5 file per step:
      :class:`~isofin_fx.io.XDMFSeries`): the deformed centreline, one time step per step (t = load factor λ)
      with the point fields ``displacement`` (n, 3) and ``twist`` (n,) and the cell field ``patch``;
    * ``<name>.csv``: step, lam, iterations, residual (last residual norm), energy (internal), external
      (potential of the loads), and the columns of ``row(problem, result)`` (a dict), if given;
    * ``<name>.checkpoint/``: the full state (:class:`~isofin_fx.io.Checkpoint`): U (n_nodes, 4), λ and
      step, the other StepResult fields, the step's solver record (``timings``: criterion, factorisations,
      negative pivots, snap-through and released energy) and the end moments' angles (their turn count).

    With ``restart=True``, :meth:`start` reads the checkpoint of an earlier (killed or finished) run, sets the
    end moments' angles of its last step, rewrites the XDMF and CSV of its steps and returns them as the
    ``history`` to continue (``solve(..., history=writer.start(problem))``).
    """

    def __init__(self, directory, name, row=None, restart=False, n_per_element=8):
        self.directory, self.name, self.row = Path(directory), str(name), row
        self.restart, self.n_per_element = bool(restart), n_per_element
        self.problem = None

    @property
    def checkpoint_path(self):
        return self.directory / f"{self.name}.checkpoint"

    def start(self, problem):
        """Open the output for ``problem``; returns the history to continue (an empty list unless restarting)."""
        self.problem = problem
        history = restart(self.checkpoint_path, problem) if self.restart else []
        self._smp = Sampler(problem.scene.model, self.n_per_element)
        self._xdmf = XDMFSeries(self.directory / f"{self.name}.xdmf", self._smp.points, self._smp.segments)
        self._table = None
        self._checkpoint = Checkpoint(self.checkpoint_path, first_step=history[-1].step if history else 0)
        for r in history:
            self._write(r, checkpoint=False)
        return history

    def __call__(self, result):
        if self.problem is None:
            raise ValueError("RunWriter.start(problem) must be called before the run")
        self._write(result, checkpoint=True)

    def _write(self, r, checkpoint):
        if checkpoint:  # the state first: the CSV and XDMF never hold a step the checkpoint has not
            write_step(self._checkpoint, r, self.problem)
        self._xdmf.write(float(r.lam), point_fields={"displacement": self._smp.displacement(r.U),
                                                     "twist": self._smp.twist(r.U)},
                         cell_fields={"patch": self._smp.patch.astype(float)})
        row = dict(step=r.step, lam=r.lam, iterations=r.iterations, residual=r.residuals[-1] if r.residuals
                   else None, energy=float(np.sum(r.energy)), external=r.external)
        row.update(self.row(self.problem, r) if self.row else {})
        if self._table is None:
            self._table = StepTable(self.directory / f"{self.name}.csv", list(row))
        self._table.append(row)


_TIMING_COUNTS = ("factorisations", "negative_pivots", "negative_pivots_max", "shifted", "mixed", "mixed_redone",
                  "snap", "failed_tries", "failed_iterations")


def write_step(checkpoint, result, problem):
    """Store the converged StepResult ``result`` of a run of ``problem`` in ``checkpoint`` (an
    :class:`~isofin_fx.io.Checkpoint`): U, λ, step, the fields :func:`restart` needs to rebuild it, the
    end moments' angles, and of ``timings`` the test that ended it (``criterion``), the seconds in kernels +
    assembly and in solves, the counts of :data:`_TIMING_COUNTS` (factorisations, negative pivots, shifted
    iterations, mixed-tangent evaluations and their re-evaluations, snap-through, failed attempts before
    it), ``released`` and ``failed_seconds``.  Returns the file's path."""
    tim = result.timings
    return checkpoint.write(
        result.step, result.lam, result.U,
        moment_angles=np.array([np.nan if m.angle is None else m.angle for m in problem.scene.moments]),
        criterion=np.str_(tim.get("criterion", "")),
        t_kernel_assembly=np.float64(tim.get("kernel_assembly", 0.0)), t_solve=np.float64(tim.get("solve", 0.0)),
        released=np.float64(tim.get("released", 0.0)), failed_seconds=np.float64(tim.get("failed_seconds", 0.0)),
        **{k: np.int64(tim.get(k, 0)) for k in _TIMING_COUNTS},
        **{k: np.asarray(getattr(result, k), dtype=float) for k in _CHECKPOINT_FIELDS})


def _timings(c):
    """The ``timings`` of a StepResult read back from checkpoint data ``c`` (the keys it holds)."""
    out = {}
    if "criterion" in c:
        out.update(criterion=str(c["criterion"]), kernel_assembly=float(c["t_kernel_assembly"]),
                   solve=float(c["t_solve"]), released=float(c["released"]), failed_seconds=float(c["failed_seconds"]),
                   **{k: int(c[k]) for k in _TIMING_COUNTS if k in c})  # (older checkpoints lack some)
    return out


def restart(path, problem):
    """The converged steps of a checkpoint directory as StepResults (step 0 first), ready for
    ``solve(problem, ..., history=...)``; the end moments of ``problem`` get the angles of the last step.
    ValueError if the steps are not 0, 1, …, k or do not fit the problem."""
    steps = checkpoint_steps(path)
    if steps != list(range(len(steps))) or not steps:
        raise ValueError(f"checkpoint {str(path)!r} must hold the steps 0..k without gaps, has {steps}")
    history = []
    for k in steps:
        c = read_checkpoint(path, k)
        if c["U"].shape != (problem.n_nodes, 4):
            raise ValueError(f"checkpoint {str(path)!r} holds a state of shape {c['U'].shape}, the problem has "
                             f"({problem.n_nodes}, 4)")
        history.append(StepResult(c["step"], c["lam"], c["U"], int(c["iterations"]), c["residuals"].tolist(),
                                  c["energy"], float(c["external"]), c["f_int"], float(c["seconds"]),
                                  _timings(c)))
    angles = c["moment_angles"]
    if len(angles) != len(problem.scene.moments):
        raise ValueError(f"checkpoint {str(path)!r} has {len(angles)} end-moment angles, the problem "
                         f"{len(problem.scene.moments)} end moments")
    for m, a in zip(problem.scene.moments, angles):
        m.angle = None if np.isnan(a) else float(a)
    return history


def render_deformed(filename, shapes, title=None, radius=None, rotation=None):
    """Picture of deformed beams coloured by the displacement magnitude |u|.

    shapes: list of (model, U) or (model, U, offset (3,)): each is drawn at its deformed position
    (reference + displacement + offset), all in one picture (e.g. several load steps, or several variants
    side by side).  rotation: optional (3, 3) matrix applied to every drawn point, to turn the picture
    (render_fibres looks at 3D scenes along (1, 1, 1), edge-on to curves in a plane containing it).
    Returns filename."""
    pts, segs, vals, n0 = [], [], [], 0
    for shape in shapes:
        model, U = shape[0], shape[1]
        offset = np.asarray(shape[2] if len(shape) > 2 else np.zeros(3), dtype=float)
        smp = Sampler(model)
        u = smp.displacement(U)
        pts.append(smp.points + u + offset)
        segs.append(smp.segments + n0)
        vals.append(np.linalg.norm(u, axis=1))
        n0 += len(smp.points)
    pts = np.vstack(pts) if rotation is None else np.vstack(pts) @ np.asarray(rotation, dtype=float).T
    return render_fibres(pts, np.vstack(segs), np.concatenate(vals), str(filename), radius=radius,
                         title=title, scalar_label="displacement magnitude")


def write_table(path, columns, rows):
    """CSV file with a header: rows are dicts {column: value}.  Returns the path."""
    table = StepTable(Path(path), columns)
    for row in rows:
        table.append(row)
    return path


def _fmt(v):
    return f"{v:.6g}" if isinstance(v, (float, int, np.floating, np.integer)) else str(v)


def compare(rows, title=None):
    """Print computed values beside reference values and return them as a list of dicts.

    rows: (quantity, value, reference, source) or (quantity, value, reference, source, scale); the error is
    |value − reference| / scale, with scale = |reference| unless given (give a length when the reference
    is zero).  reference None prints the value alone (e.g. a quantity without a reference)."""
    out = []
    if title:
        print(f"\n{title}")
    print(f"  {'quantity':<44}{'computed':>14}{'reference':>14}{'error':>11}  source")
    for row in rows:
        name, value, ref, source = row[:4]
        value = float(value)
        if ref is None:
            print(f"  {name:<44}{_fmt(value):>14}")
            out.append(dict(quantity=name, value=value))
            continue
        ref = float(ref)
        scale = float(row[4]) if len(row) > 4 else abs(ref)
        err = abs(value - ref) / scale if scale > 0 else abs(value - ref)
        print(f"  {name:<44}{_fmt(value):>14}{_fmt(ref):>14}{err:>11.2e}  {source}")
        out.append(dict(quantity=name, value=value, reference=ref, error=err, error_scale=scale, source=source))
    return out
