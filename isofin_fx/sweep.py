"""Run one study over many seeds — one network per worker process or per MPI rank — and gather a table.

``sweep(run, seeds)`` calls ``run(seed, comm)`` for every seed, with ``comm = MPI.COMM_SELF`` (each run is
serial: the parallelism is over seeds), and collects one table row per seed.  ``run`` returns either

* a dict {column: number or string}: the row (e.g. numbers from ``boxload.run_box_test(...).summary``; pass
  ``comm=comm`` on to it), or
* a :class:`~isofin_fx.scene.Scene`: sweep solves it (``solvers.solve``, ``n_steps`` load steps) and the row
  holds the last step's load factor, Newton iterations and energies by role and term (``E_<role>_<term>``).

Every row starts with ``seed``, ``seconds`` (wall time of the run) and ``error`` (empty, or the message of
the exception that ended this seed's run: one failing seed does not stop the sweep).

Where the runs go:

* ``comm`` of more than one rank (a script under ``mpirun -n N``): rank r runs seeds r, r + N, …; the rows
  are gathered on every rank;
* otherwise ``processes`` worker processes started with multiprocessing's "spawn" method (fresh
  interpreters: forked children would inherit dolfinx's and numba's threads and MPI state); ``run`` must be
  importable by them (a module-level function, not a lambda or a function of ``__main__`` typed into a
  console); ``processes=0`` runs the seeds one after the other in this process.
"""
from __future__ import annotations

import multiprocessing
import numbers
import os
import time

from mpi4py import MPI

from . import io
from .scene import Scene

__all__ = ["sweep"]


def _row(run, seed, n_steps):
    t0 = time.perf_counter()
    row = dict(seed=seed, seconds=0.0, error="")
    try:
        out = run(seed, MPI.COMM_SELF)
        if isinstance(out, Scene):
            out = _solve_scene(out, n_steps)
        if not isinstance(out, dict):
            raise TypeError(f"run({seed}, comm) must return a dict (a table row) or a Scene, "
                            f"got {type(out).__name__}")
        row.update(out)
    except Exception as err:  # noqa: BLE001 (recorded in the table; the other seeds go on)
        row["error"] = f"{type(err).__name__}: {err}"
    row["seconds"] = time.perf_counter() - t0
    return row


def _solve_scene(scene, n_steps):
    from .model import ROLES
    from .problem import Problem
    from .solvers import solve

    res = solve(Problem(scene, comm=MPI.COMM_SELF), n_steps=n_steps)
    row = dict(lam=res[-1].lam, iterations=sum(r.iterations for r in res))
    for i, role in enumerate(ROLES):
        for j, term in enumerate(("membrane", "bending", "torsion")):
            row[f"E_{role}_{term}"] = float(res[-1].energy[i, j])
    return row


def _pool_row(args):
    return _row(*args)


def sweep(run, seeds, processes=None, path=None, n_steps=10, comm=MPI.COMM_WORLD):
    """Rows of ``run(seed, comm)`` for every seed (see the module docstring), in the order of ``seeds``.

    run : callable(seed, comm) -> dict or Scene.
    seeds : sequence of distinct integers.
    processes : worker processes when ``comm`` has one rank (default min(len(seeds), os.cpu_count());
        0: run in this process).
    path : CSV file to write the table to (``io.StepTable``, on rank 0; columns: seed, seconds, error, then
        the others in order of first appearance), or None.
    n_steps : load steps for runs that return a Scene.
    comm : the communicator whose ranks share the seeds.

    Returns the list of row dicts (on every rank).  Raises ValueError for bad seeds or processes,
    TypeError if run is not callable.
    """
    if not callable(run):
        raise TypeError(f"run must be callable as run(seed, comm), got {type(run).__name__}")
    seeds = list(seeds)
    if not seeds or not all(isinstance(s, numbers.Integral) and not isinstance(s, bool) for s in seeds):
        raise ValueError(f"seeds must be a non-empty sequence of integers, got {seeds!r}")
    if len(set(seeds)) != len(seeds):
        raise ValueError("seeds must be distinct (one table row per seed)")
    seeds = [int(s) for s in seeds]
    if processes is not None and (isinstance(processes, bool) or not isinstance(processes, numbers.Integral)
                                  or processes < 0):
        raise ValueError(f"processes must be an integer >= 0, got {processes!r}")
    if comm.size > 1:
        mine = [_row(run, s, n_steps) for s in seeds[comm.rank::comm.size]]
        rows = [None] * len(seeds)
        for r, part in enumerate(comm.allgather(mine)):
            rows[r::comm.size] = part
    else:
        n = min(len(seeds), os.cpu_count() or 1) if processes is None else min(processes, len(seeds))
        if n == 0:
            rows = [_row(run, s, n_steps) for s in seeds]
        else:
            with multiprocessing.get_context("spawn").Pool(n) as pool:
                rows = pool.map(_pool_row, [(run, s, n_steps) for s in seeds], chunksize=1)
    if path is not None and comm.rank == 0:
        columns = list(dict.fromkeys(k for row in rows for k in row))
        table = io.StepTable(path, columns)
        for row in rows:
            table.append(row)
    return rows
