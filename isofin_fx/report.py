"""Output shared by the beam demos: XDMF series of a run, a picture of deformed beams, CSV tables and a
printed comparison of computed against reference values.

Every function takes plain results (:class:`~isofin_fx.solvers.StepResult` lists, models, numbers), so a
demo reads as: run a benchmark, then hand its results to these writers.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .io import Sampler, StepTable, XDMFSeries
from .plot import render_fibres


def write_series(path, model, results, n_per_element=8):
    """XDMF time series of the deformed beam: one time step per result (t = load factor λ) with the point
    fields ``displacement`` (n, 3) and ``twist`` (n,) at the sampled centreline and the cell field ``patch``.
    Returns the path."""
    smp = Sampler(model, n_per_element)
    with XDMFSeries(Path(path), smp.points, smp.segments) as xdmf:
        for r in results:
            xdmf.write(float(r.lam), point_fields={"displacement": smp.displacement(r.U), "twist": smp.twist(r.U)},
                       cell_fields={"patch": smp.patch.astype(float)})
    return path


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
