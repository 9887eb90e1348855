"""Deep arch: limit load of a clamped–hinged circular arch under a crown load (DaDeppo & Schmidt 1975)
====================================================================================================

Benchmark 2 of ``benchmarks.md``.  The paper's shallow-arch case (Lo 1992) has no recoverable data, so
this is the documented substitute, in the paper's layout.

Set-up
------
A circular arch of radius R = 100 over 215°, symmetric about the crown (ends at ±107.5° from it), in the
x–y plane.  Left end clamped, right end hinged (in-plane rotation free).  EI = 1e6, EA = 1e8
(EA R²/EI = 1e6), GJ irrelevant (planar).  The arch is split at the crown into two patches, degree p = 6
with 16 elements each, joined by a bending strip; the crown control point (the patch joint) is pushed
down by displacement control, v = λ·1.18 R, in equal steps (59 by default), so the path is followed
through the limit point.  The crown load P is the reaction at the crown; λ = P R²/EI.  The scene is
planar, so the effect set is ``planar``.

Reference values [C] (continuum rod, direct solution; ``benchmarks.md`` §2)
---------------------------------------------------------------------------
* limit load λ_cr = 8.9730 for EA R²/EI = 1e6 (inextensible 8.9731; DaDeppo–Schmidt "exact" 8.97 [S]);
* crown displacement at the limit point: 1.1373 R down, 0.6114 R horizontally towards the hinged end;
* the load–deflection path λ(v/R) at v/R = 0.11 … 1.18 (``ARCH_PATH``, inextensible; the extensibility
  changes λ by about 1e-5 relative).

The computed limit load is given twice: as the vertex of a parabola through the three highest points of
the path (``run_arch``) and as the maximum of a cubic spline through all points; the spline also gives the
path at the reference abscissae and the crown displacement at the limit.  Both depend a little on the step
size near the peak.

Printed
-------
Limit load, crown displacement at the limit point, and λ at the reference path points, each beside its
reference with relative errors; Newton iterations, DOFs, wall time.

Output (in ``--out``, default ``out/arch``)
-------------------------------------------
Written while the run goes, each step before the next starts (:class:`isofin_fx.report.RunWriter`):
``arch.xdmf``: deformed arch per step (t = load factor); ``arch.csv``: λ, iterations, energies and the
crown deflection per step; ``arch.checkpoint/``: the full state of every step.  After the run:
``path.csv`` and ``path.png``: λ against the crown deflection v/R with the reference points;
``deformed.png``: the arch at every 10th step and the last, coloured by |displacement|; ``summary.json``:
the key numbers.

Run it with ``python demos/demo_arch.py --out /tmp/arch``; ``--restart`` continues an interrupted run from
its checkpoint.
"""
import argparse
import time
from pathlib import Path

import numpy as np
from scipy.interpolate import CubicSpline

from isofin_fx import report
from isofin_fx.benchmarks import ARCH_LIMIT, ARCH_PATH, run_arch
from isofin_fx.io import write_json
from isofin_fx.plot import plot_curves

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--out", type=Path, default=Path("out/arch"), help="output directory")
parser.add_argument("--degree", type=int, default=6, help="polynomial degree p of both patches")
parser.add_argument("--elements", type=int, default=16, help="elements per patch")
parser.add_argument("--steps", type=int, default=59, help="displacement steps to v = 1.18 R")
parser.add_argument("--restart", action="store_true", help="continue from the checkpoint in --out")
args = parser.parse_args()

t_start = time.perf_counter()
R = 100.0
V_LIMIT, U_LIMIT = 1.1373, 0.6114  # [C] crown displacement / R at the limit point (down, towards the hinge)


def crown_row(problem, step):
    """CSV columns of a step: the crown displacement / R."""
    crown = next(n for (n, c), v in problem.scene.prescribed.items() if c == 1 and v != 0)
    return dict(v_R=-step.U[crown, 1] / R, u_R=step.U[crown, 0] / R)


writer = report.RunWriter(args.out, "arch", row=crown_row, restart=args.restart)
run = run_arch(n_steps=args.steps, degree=args.degree, n_elements=args.elements, writer=writer)
pb, results = run["problem"], run["results"]
crown = next(n for (n, c), v in pb.scene.prescribed.items() if c == 1 and v != 0)  # the driven node
v, lam = np.array(run["v"]), np.array(run["lam"])
u_crown = np.array([s.U[crown, 0] / R for s in results])
# between the steps the path is read off cubic splines (v grows monotonically under displacement control)
lam_of_v, u_of_v = CubicSpline(v, lam), CubicSpline(v, u_crown)
v_fine = np.linspace(v[1], v[-1], 100001)
v_peak = float(v_fine[np.argmax(lam_of_v(v_fine))])
lam_peak, u_peak = float(lam_of_v(v_peak)), float(u_of_v(v_peak))
path_err = np.abs(lam_of_v(ARCH_PATH[:, 0]) - ARCH_PATH[:, 1]) / ARCH_PATH[:, 1]

print(f"arch: {pb.n_nodes} control points, effect set {run['effects']!r}, {run['dofs']} DOFs, "
      f"{len(results) - 1} steps ({sum(run['iterations'])} Newton iterations), {run['seconds']:.1f} s")
comparison = report.compare(
    [("limit load P R^2/EI (parabola, 3 top points)", run["limit_load"], ARCH_LIMIT, "[C]"),
     ("limit load P R^2/EI (spline maximum)", lam_peak, ARCH_LIMIT, "[C]"),
     ("crown deflection v/R at the limit (spline)", v_peak, V_LIMIT, "[C]"),
     ("crown u_x/R at the limit (to the hinge)", u_peak, U_LIMIT, "[C]")]
    + [(f"lambda at v/R = {vr:g}", lam_of_v(vr), lr, "[C] path") for vr, lr in ARCH_PATH],
    title="Limit point and load-deflection path")

# output
out = args.out
report.write_table(out / "path.csv", ["step", "load_factor", "v_R", "u_R", "lambda", "newton_iterations"],
                   [dict(step=s.step, load_factor=s.lam, v_R=v[k], u_R=u_crown[k], **{"lambda": lam[k]},
                         newton_iterations=s.iterations) for k, s in enumerate(results)])
plot_curves(v, {"isofin-fx": lam, "continuum path [C]": (ARCH_PATH[:, 0], ARCH_PATH[:, 1]),
                "limit point [C]": (np.array([V_LIMIT]), np.array([ARCH_LIMIT])),
                "computed limit": (np.array([run["v_limit"]]), np.array([run["limit_load"]]))},
            out / "path.png", xlabel="crown deflection v/R", ylabel="λ = P R²/EI",
            title="Clamped–hinged deep arch (215°)")
shown = sorted(set(range(0, len(results), 10)) | {len(results) - 1})
report.render_deformed(out / "deformed.png", [(pb.scene.model, results[k].U) for k in shown],
                       title="Deep arch: every 10th step and the last")
summary = dict(
    limit_load=run["limit_load"], limit_load_reference=ARCH_LIMIT,
    limit_load_relative_error=abs(run["limit_load"] - ARCH_LIMIT) / ARCH_LIMIT,
    limit_load_method="vertex of the parabola through the three highest points (run_arch)",
    limit_load_spline=lam_peak, limit_load_spline_relative_error=abs(lam_peak - ARCH_LIMIT) / ARCH_LIMIT,
    v_limit=v_peak, v_limit_parabola=run["v_limit"], v_limit_reference=V_LIMIT, u_limit=u_peak,
    u_limit_reference=U_LIMIT, path_reference=ARCH_PATH, path_relative_error=path_err,
    max_path_relative_error=float(path_err.max()),
    path_interpolation="cubic spline of the computed (v/R, lambda) points",
    comparison=comparison, degree=args.degree, elements_per_patch=args.elements, patches=2, steps=len(results) - 1,
    newton_iterations=run["iterations"], newton_iterations_total=int(sum(run["iterations"])), dofs=run["dofs"],
    effect_set=run["effects"], wall_time_s_solve=run["seconds"], wall_time_s=time.perf_counter() - t_start,
    arch=dict(R=R, opening_deg=215.0, EI=1e6, EA=1e8, supports="left clamped, right hinged",
              control="crown displacement, v = 1.18 R at load factor 1"))
write_json(out / "summary.json", summary)
print(f"\nwrote {out}/: arch.xdmf (and .csv, .checkpoint/), path.csv, path.png, deformed.png, summary.json ({summary['wall_time_s']:.1f} s)")
