"""Mainspring: a straight cantilever rolled up into a full circle by an end moment
================================================================================

Benchmark 1 of ``benchmarks.md`` (paper §3.1, Fig. 4).

Set-up
------
A straight cantilever of length L = 1 along x, clamped at x = 0 (first two control points and the twist
fixed), with a circular section of radius r = 1e-3 and E = 1e6 (EI = 7.854e-7, EA = 3.142).  An end moment
M about z is raised in equal load steps (8 by default) to M = 2πEI/L, which bends the beam into a full
circle.  The moment is conservative, Π_ext = −M θ_tip with θ_tip the angle of the end chord; in the plane
this is the same as the paper's follower couple.  The scene is planar, so the effect set is ``planar``
(2 DOFs per control point).

Two discretisations are run:

* ``single_patch``: one patch, degree p = 6, 10 elements;
* ``two_patches``: the paper's layout, two patches of p = 6 with 10 elements each, sharing the joint
  control point and joined by a bending strip (strip stiffness 100 EI).

Reference [A]
-------------
With only an end couple, N = V = 0 and the curvature is constant, κ = M/EI: the centreline is a circle,
tip x/L = sin θ/θ, y/L = (1 − cos θ)/θ, tip rotation θ = ML/EI = 2πf with f = M/(2πEI/L).  This model's
bending measure couples stretch and curvature (formulation.md §2), which changes the radius by a relative
O(EI/(EA L²)) = 1e-7; :func:`isofin_fx.benchmarks.mainspring_exact` includes that.  At f = 1 the tip is back
at the clamp, so tip errors are given relative to L.

Printed
-------
For each discretisation and each load level: the tip position (x/L, y/L) and rotation beside the exact
values and the errors; then the end state, the largest errors, Newton iterations, DOFs and wall time.

Output (in ``--out``, default ``out/mainspring``)
-------------------------------------------------
Written while the run goes, each step before the next starts (:class:`isofin_fx.report.RunWriter`):
``single_patch.xdmf``, ``two_patches.xdmf``: deformed beam per load step (t = load factor, fields
``displacement``, ``twist``, ``patch``); ``single_patch.csv``, ``two_patches.csv``: step, λ, Newton
iterations, energies and the tip position per step; ``single_patch.checkpoint/``,
``two_patches.checkpoint/``: the full state of every step.  After the run: ``tip.csv`` and ``tip.png``: tip
x/L, y/L against f with the analytic curve; ``deformed.png``: the single patch at every load step, coloured
by |displacement|; ``summary.json``: the key numbers.

Run it with ``python demos/demo_mainspring.py --out /tmp/mainspring``; after an interruption,
``--restart`` continues each variant from its last checkpointed step (with the same load increments).
"""
import argparse
import time
from pathlib import Path

import numpy as np

from isofin_fx import report
from isofin_fx.benchmarks import mainspring_exact, run_mainspring
from isofin_fx.io import write_json
from isofin_fx.plot import plot_curves

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--out", type=Path, default=Path("out/mainspring"), help="output directory")
parser.add_argument("--degree", type=int, default=6, help="polynomial degree p of every patch")
parser.add_argument("--elements", type=int, default=10, help="elements per patch")
parser.add_argument("--steps", type=int, default=8, help="load steps to M = 2 pi EI / L")
parser.add_argument("--strip-factor", type=float, default=100.0, help="bending-strip stiffness factor")
parser.add_argument("--turns", type=float, default=1.0, help="end moment M = turns 2 pi EI / L at f = 1")
parser.add_argument("--restart", action="store_true", help="continue from the checkpoints in --out")
args = parser.parse_args()

t_start = time.perf_counter()
L, E, r = 1.0, 1e6, 1e-3
EI, EA = E * np.pi * r**4 / 4, E * np.pi * r**2
variants = {"single_patch": dict(patches=1), "two_patches": dict(patches=2, strip_factor=args.strip_factor)}



def tip_row(problem, step):
    """CSV columns of a step: the tip position (x, y)."""
    end = problem.scene.moments[0].end
    x = problem.scene.model.X[end] + step.U[end, :3]
    return dict(tip_x=x[0], tip_y=x[1])


runs, tables, summary = {}, [], {}
for name, kw in variants.items():
    writer = report.RunWriter(args.out, name, row=tip_row, restart=args.restart)
    run = run_mainspring(n_steps=args.steps, degree=args.degree, n_elements=args.elements, radius=r, L=L, E=E,
                         turns=args.turns, writer=writer, **kw)
    runs[name] = run
    model, moment = run["problem"].scene.model, run["problem"].scene.moments[0]
    # tip rotation: angle of the end chord, unwrapped over the load steps (it passes π)
    chord = np.array([(model.X[moment.end] + s.U[moment.end, :3]) - (model.X[moment.prev] + s.U[moment.prev, :3])
                      for s in run["results"]])
    rotation = np.unwrap(np.arctan2(chord[:, 1], chord[:, 0]))
    print(f"\n{name}: {model.n_nodes} control points, effect set {run['effects']!r}, {run['dofs']} DOFs, "
          f"{run['seconds']:.1f} s")
    print(f"  {'f':>6} {'x/L':>10} {'exact':>10} {'y/L':>10} {'exact':>10} {'|err|/L':>9} {'rot':>9} "
          f"{'exact':>9} {'rot err':>9} {'its':>4}")
    rows = []
    for step, row, its in zip(run["results"][1:], run["rows"], run["iterations"]):
        f = row["f"]
        (x, y), (xe, ye) = row["tip"], row["exact"]
        th_exact = mainspring_exact(f, L, EI, EA)[1]
        th = rotation[step.step]
        rows.append(dict(variant=name, f=f, x_L=x / L, y_L=y / L, x_L_exact=xe / L, y_L_exact=ye / L,
                         tip_error_L=row["err"], rotation=th, rotation_exact=th_exact,
                         rotation_error=abs(th - th_exact), newton_iterations=its))
        print(f"  {f:6.3f} {x / L:10.6f} {xe / L:10.6f} {y / L:10.6f} {ye / L:10.6f} {row['err']:9.2e} "
              f"{th:9.5f} {th_exact:9.5f} {abs(th - th_exact):9.2e} {its:4d}")
    tables += rows
    end = rows[-1]
    summary[name] = dict(
        patches=kw["patches"], degree=args.degree, elements_per_patch=args.elements,
        strip_factor=kw.get("strip_factor"), load_factor_M_over_2piEI_L=end["f"],
        tip_position=[end["x_L"] * L, end["y_L"] * L], tip_position_exact=[end["x_L_exact"] * L, end["y_L_exact"] * L],
        tip_rotation=end["rotation"], tip_rotation_exact=end["rotation_exact"],
        max_tip_error_over_L=run["max_err"], max_rotation_error_rad=max(q["rotation_error"] for q in rows),
        newton_iterations=run["iterations"], newton_iterations_total=int(sum(run["iterations"])),
        dofs=run["dofs"], effect_set=run["effects"], wall_time_s=run["seconds"])

f_end = runs["single_patch"]["rows"][-1]["f"]
summary["comparison"] = report.compare(
    [(f"{n}: tip x/L at f = {f_end:g}", summary[n]["tip_position"][0] / L, summary[n]["tip_position_exact"][0] / L,
      "[A]", 1.0) for n in runs]
    + [(f"{n}: tip y/L at f = {f_end:g}", summary[n]["tip_position"][1] / L, summary[n]["tip_position_exact"][1] / L,
        "[A]", 1.0) for n in runs]
    + [(f"{n}: tip rotation [rad]", summary[n]["tip_rotation"], summary[n]["tip_rotation_exact"], "[A]")
       for n in runs]
    + [(f"{n}: max tip error / L (all steps)", summary[n]["max_tip_error_over_L"], None, "") for n in runs],
    title="End state (errors of x/L, y/L are absolute, i.e. relative to L)")

# output
out = args.out
report.write_table(out / "tip.csv", list(tables[0]), tables)
f_exact = np.linspace(0, f_end, 201)
exact = np.array([mainspring_exact(f, L, EI, EA)[0] for f in f_exact]) / L
curves = {"x/L analytic [A]": (f_exact, exact[:, 0]), "y/L analytic [A]": (f_exact, exact[:, 1])}
for name in runs:
    q = [dict(f=0.0, x_L=1.0, y_L=0.0)] + [t for t in tables if t["variant"] == name]  # with the unloaded state
    curves[f"x/L {name}"] = (np.array([t["f"] for t in q]), np.array([t["x_L"] for t in q]))
    curves[f"y/L {name}"] = (np.array([t["f"] for t in q]), np.array([t["y_L"] for t in q]))
plot_curves(f_exact, curves, out / "tip.png", xlabel="M / (2πEI/L)", ylabel="tip position / L",
            title="Mainspring: tip position")
single = runs["single_patch"]
report.render_deformed(out / "deformed.png", [(single["problem"].scene.model, s.U) for s in single["results"]],
                       title="Mainspring roll-up, every load step (single patch)")
summary.update(beam=dict(L=L, E=E, radius=r, EI=EI, EA=EA), reference="[A] circle of radius EI/M "
               "(isofin_fx.benchmarks.mainspring_exact, with the model's stretch-curvature coupling)",
               wall_time_s=time.perf_counter() - t_start)
write_json(out / "summary.json", summary)
print(f"\nwrote {out}/: single_patch.xdmf, two_patches.xdmf (and .csv, .checkpoint/), tip.csv, tip.png, "
      f"deformed.png, summary.json "
      f"({summary['wall_time_s']:.1f} s)")
