"""45° bend: a curved cantilever under an out-of-plane tip load (Bathe & Bolourchi 1979)
=====================================================================================

Benchmark 3 of ``benchmarks.md`` (paper §3.1).

Set-up
------
A circular arc of radius R = 100 over 45° (length 25π) in the x–y plane, clamped at the origin with tangent
+y, centre of curvature (100, 0, 0), tip initially at (29.2893, 70.7107, 0).  Square 1×1 section (A = 1,
I2 = I3 = 1/12, J = 1/6 = I2 + I3, the isofin convention), E = 1e7, ν = 0 (G = 5e6): EA = 1e7,
EI = GJ = 8.333e5.  A dead tip force P = 600 along +z is applied in equal load steps (6 by default).  The
arc is an exact rational NURBS circle; the scene needs bending and torsion in 3D, so the effect set is
``spatial`` (4 DOFs per control point).

Two discretisations are run:

* ``single_patch``: one patch, degree p = 6, 16 elements;
* ``two_patches``: the paper's layout, two 22.5° patches of p = 6 with 16 elements each, joined by a
  bending strip (strip stiffness 100 EI).

Reference values (tip displacement at P = 600)
----------------------------------------------
* [C] continuum Kirchhoff rod with EA = 1e7, GJ = EI (direct solution of the rod boundary-value problem):
  (−13.6040, −23.5585, 53.4718); also at P = 300 (−7.0440, −11.9305, 40.1894) and P = 450
  (−10.7806, −18.4707, 48.5001) (positions in ``benchmarks.md`` §3 minus the initial tip).
* [P] the paper (isofin, 2 × 16 elements, p = 6): (−13.74, −23.55, 53.56).
* Literature range quoted by the paper (Marino 2017): x ∈ [−14.05, −13.40], y ∈ [−24.25, −23.42],
  z ∈ [53.30, 54.55].  The spread is partly the choice of J (1/6 or 0.1406) and of shear deformability.

Printed
-------
The tip displacement per load step; at P = 600 the components beside [C] with relative errors, beside
the paper's values, and whether they lie in the literature range; Newton iterations, DOFs, wall time.

Output (in ``--out``, default ``out/bend45``)
---------------------------------------------
Written while the run goes, each step before the next starts (:class:`isofin_fx.report.RunWriter`):
``single_patch.xdmf``, ``two_patches.xdmf``: deformed beam per load step (t = load factor);
``single_patch.csv``, ``two_patches.csv``: λ, iterations, energies, tip displacement per step;
``single_patch.checkpoint/``, ``two_patches.checkpoint/``: the full state of every step.  After the run:
``tip.csv`` and ``tip.png``: tip displacement components against P with the [C] points;
``deformed.png``: the single patch at every load step, coloured by |displacement|;
``summary.json``: the key numbers.

Run it with ``python demos/demo_bend45.py --out /tmp/bend45``; ``--restart`` continues an interrupted
run from its checkpoints.
"""
import argparse
import time
from pathlib import Path

import numpy as np

from isofin_fx import report
from isofin_fx.benchmarks import BEND45_CONTINUUM, BEND45_LITERATURE, run_bend45
from isofin_fx.io import write_json
from isofin_fx.plot import plot_curves

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--out", type=Path, default=Path("out/bend45"), help="output directory")
parser.add_argument("--degree", type=int, default=6, help="polynomial degree p of every patch")
parser.add_argument("--elements", type=int, default=16, help="elements per patch")
parser.add_argument("--steps", type=int, default=6, help="load steps to P = 600")
parser.add_argument("--strip-factor", type=float, default=100.0, help="bending-strip stiffness factor")
parser.add_argument("--restart", action="store_true", help="continue from the checkpoints in --out")
args = parser.parse_args()

t_start = time.perf_counter()
P_END = 600.0
CONTINUUM_PATH = {300.0: [-7.0440, -11.9305, 40.1894], 450.0: [-10.7806, -18.4707, 48.5001],
                  600.0: BEND45_CONTINUUM.tolist()}  # [C] tip displacement at intermediate loads
PAPER = np.array([-13.74, -23.55, 53.56])  # [P]
variants = {"single_patch": dict(patches=1), "two_patches": dict(patches=2, strip_factor=args.strip_factor)}



def tip_row(problem, step):
    """CSV columns of a step: the tip displacement."""
    tip = next(iter(problem.scene.forces))[0]
    return dict(zip(("u_x", "u_y", "u_z"), step.U[tip, :3]))


runs, tables, summary = {}, [], {}
for name, kw in variants.items():
    writer = report.RunWriter(args.out, name, row=tip_row, restart=args.restart)
    run = run_bend45(n_steps=args.steps, degree=args.degree, n_elements=args.elements, writer=writer, **kw)
    runs[name] = run
    scene = run["problem"].scene
    tip = next(iter(scene.forces))[0]  # the loaded node
    print(f"\n{name}: {scene.model.n_nodes} control points, effect set {run['effects']!r}, {run['dofs']} DOFs, "
          f"{run['seconds']:.1f} s")
    print(f"  {'P':>6} {'u_x':>10} {'u_y':>10} {'u_z':>10} {'its':>4}")
    for s in run["results"]:
        u = s.U[tip, :3]
        tables.append(dict(variant=name, P=P_END * s.lam, u_x=u[0], u_y=u[1], u_z=u[2], newton_iterations=s.iterations))
        print(f"  {P_END * s.lam:6.1f} {u[0]:10.4f} {u[1]:10.4f} {u[2]:10.4f} {s.iterations:4d}")
    u = np.array(run["tip_displacement"])
    inside = [bool(lo <= v <= hi) for v, (lo, hi) in zip(u, BEND45_LITERATURE)]
    summary[name] = dict(
        patches=kw["patches"], degree=args.degree, elements_per_patch=args.elements,
        strip_factor=kw.get("strip_factor"), load=P_END, tip_displacement=u,
        tip_position=scene.model.X[tip] + u, reference_continuum=BEND45_CONTINUUM,
        relative_error_continuum=run["rel_err"], reference_paper=PAPER,
        relative_error_paper=np.abs(u - PAPER) / np.abs(PAPER), literature_range=BEND45_LITERATURE,
        inside_literature_range=inside, newton_iterations=run["iterations"],
        newton_iterations_total=int(sum(run["iterations"])), dofs=run["dofs"], effect_set=run["effects"],
        wall_time_s=run["seconds"])

rows = []
for name in runs:
    for P, ref in CONTINUUM_PATH.items():  # intermediate [C] levels that a load step lands on
        q = [t for t in tables if t["variant"] == name and abs(t["P"] - P) < 1e-9 * P_END and P < P_END]
        rows += [(f"{name}: tip u_{c} at P = {P:g} [C]", q[0][f"u_{c}"], ref[k], "[C] continuum Kirchhoff")
                 for k, c in enumerate("xyz") if q]
    u = summary[name]["tip_displacement"]
    rows += [(f"{name}: tip u_{c} [C]", u[k], BEND45_CONTINUUM[k], "[C] continuum Kirchhoff") for k, c in enumerate("xyz")]
    rows += [(f"{name}: tip u_{c} [P]", u[k], PAPER[k], "[P] paper, isofin 2x16") for k, c in enumerate("xyz")]
summary["comparison"] = report.compare(rows, title=f"Tip displacement (at P = {P_END:g} unless stated)")
print("\nliterature range (Marino 2017, via the paper):")
for k, c in enumerate("xyz"):
    lo, hi = BEND45_LITERATURE[k]
    print(f"  u_{c} in [{lo:g}, {hi:g}]: " + ", ".join(
        f"{name} {'inside' if summary[name]['inside_literature_range'][k] else 'OUTSIDE'}" for name in runs))

# output
out = args.out
report.write_table(out / "tip.csv", list(tables[0]), tables)
P_ref = np.array(list(CONTINUUM_PATH))
u_ref = np.array(list(CONTINUUM_PATH.values()))
curves = {}
for k, c in enumerate("xyz"):
    for name in runs:
        q = [t for t in tables if t["variant"] == name]
        curves[f"u_{c} {name}"] = (np.array([t["P"] for t in q]), np.array([t[f"u_{c}"] for t in q]))
    curves[f"u_{c} continuum [C]"] = (P_ref, u_ref[:, k])
plot_curves(P_ref, curves, out / "tip.png", xlabel="tip load P", ylabel="tip displacement",
            title="45° bend: tip displacement")
single = runs["single_patch"]
report.render_deformed(out / "deformed.png", [(single["problem"].scene.model, s.U) for s in single["results"]],
                       title="45° bend, every load step (single patch)")
summary.update(beam=dict(R=100.0, angle_deg=45.0, section="1x1, J = 1/6", E=1e7, nu=0.0, load="dead, +z"),
               wall_time_s=time.perf_counter() - t_start)
write_json(out / "summary.json", summary)
print(f"\nwrote {out}/: single_patch.xdmf, two_patches.xdmf (and .csv, .checkpoint/), tip.csv, tip.png, deformed.png, summary.json "
      f"({summary['wall_time_s']:.1f} s)")
