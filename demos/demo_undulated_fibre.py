"""Undulated fibre: straightening of a wavy fibre pulled along its chord (paper §3.2, Figs. 7–8)
=============================================================================================

Benchmark 4 of ``benchmarks.md``.

Set-up
------
A fibre with end-to-end length L = 1, circular section r = 1e-3, E = 1e6, ν = 0.2 (G = E/2.4): EA = 3.1416,
EI = 7.854e-7, GJ = 6.545e-7.  Its centreline is isofin's undulation: a degree-5 NURBS interpolation
(64 elements) through p + n_el points of C sin(2πnx/L) with amplitude C = 0.1 and the end derivatives
forced along the chord (so the end slopes are 0, not 2πnC).  The paper does not state the period of its
single fibre; this demo uses **n = 1 period** (``--periods``; isofin's networks draw n from
{0.5, 1, 1.5, 2}).  The left end is pinned (twist fixed too), the right end slides on a roller along x;
its x displacement δ is prescribed up to δ = 0.5 L (50 % strain) in equal steps (50 by default), and the
force F is the reaction there.

Three variants of the geometry are run:

* ``planar``: the undulation in x–y only (effect set ``planar``);
* ``in_phase``: "the same undulation in x–z", in phase: y = z = C sin(2πnx/L), a planar curve in the
  diagonal plane with amplitude C√2 (effect set ``spatial``; its torsion energy stays at round-off);
* ``phase_shifted``: the x–z undulation shifted by a quarter period, z = C sin(2πn(x/L + 1/4)), a truly
  non-planar curve in which torsion enters at linear order.  The ends then sit at z = C; the chord stays
  along x for a whole number of periods.  (For other n the two ends are at different heights, the chord is
  tilted against the pulling direction x, and the references below do not apply to this variant.)

Reference values
----------------
* Initial slope d(F/EA)/d(δ/L) [A]: 1/k₀ = ∫ [(e·t)²/EA + (|w|² − T²)/EI + T²/GJ] ds by quadrature of the
  same curve (``benchmarks.undulated_initial_slope``; w the offset from the chord, T = (e × w)·t the torsion
  part of the chord moment; equal to an independent linear Kirchhoff rod solution to 2e-12,
  ``tests/test_undulated_torsion.py``): 4.7746e-5 (planar, n = 1) and 2.2919e-5 (in phase).  The shallow
  limit of the paper's eq. (10), 1/(1 + 2C²/r²) = 4.99975e-5 (planar) and 2.49994e-5 (in phase), ignores
  the arc length.  The phase-shifted fibre's chord-parallel end tangents put a kink into its first and last
  knot span that the twist interpolation cannot follow: its slope lies several per cent above the exact
  one and converges only under knot refinement of the end spans (``test_undulated_torsion.py``).
* Large-stretch asymptote [A]: once straight, F/EA = λ(λ² − 1)/2 with λ = (L + δ)/L_arc (isofin's membrane
  energy ½EA ε_GL²), L_arc the arc length of the curve; the straightening strain (L_arc − L)/L marks the
  stiffening point.

Printed
-------
Per variant: initial slope against the reference, straightening strain, F/EA at the last step against the
asymptote, the energy fractions (membrane, bending, torsion) at the first and the last step, Newton
iterations, DOFs, wall time.

Output (in ``--out``, default ``out/undulated_fibre``)
------------------------------------------------------
Written while the run goes, each step before the next starts (:class:`isofin_fx.report.RunWriter`):
``planar.xdmf``, ``in_phase.xdmf``, ``phase_shifted.xdmf``: deformed fibre per step (t = load factor,
δ/L = 0.5 t); ``planar.csv`` etc.: λ, iterations, energies and F/EA per step; ``planar.checkpoint/`` etc.:
the full state of every step.  After the run: ``response.csv``: F/EA and energy fractions against δ/L; ``force.png``: F/EA against δ/L
(log scale) with the asymptotes; ``energy_fractions.png``: the energy fractions against δ/L (log scale);
``deformed.png``: each variant unloaded and at the last step, side by side (turned 30° about x so that no
curve is seen edge-on), coloured by |displacement|;
``summary.json``: the key numbers.

Run it with ``python demos/demo_undulated_fibre.py --out /tmp/undulated``; ``--restart`` continues an
interrupted run from its checkpoints.
"""
import argparse
import time
from pathlib import Path

import numpy as np

from isofin_fx import curves, report
from isofin_fx.benchmarks import run_undulated, undulated_curve
from isofin_fx.io import write_json
from isofin_fx.plot import plot_curves

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--out", type=Path, default=Path("out/undulated_fibre"), help="output directory")
parser.add_argument("--periods", type=float, default=1.0, help="number n of undulation periods over L")
parser.add_argument("--amplitude", type=float, default=0.1, help="undulation amplitude C (L = 1)")
parser.add_argument("--elements", type=int, default=64, help="elements of the fibre patch")
parser.add_argument("--steps", type=int, default=50, help="displacement steps to the final strain")
parser.add_argument("--max-strain", type=float, default=0.5, help="final end displacement delta/L")
parser.add_argument("--restart", action="store_true", help="continue from the checkpoints in --out")
args = parser.parse_args()

t_start = time.perf_counter()
L, r = 1.0, 1e-3
SHALLOW = {"planar": 1 / (1 + 2 * args.amplitude**2 / r**2),  # [P] eq. (10), 1/(1 + 2C²/r²)
           "in_phase": 1 / (1 + 4 * args.amplitude**2 / r**2)}  # the same with amplitude C√2
variants = {"planar": dict(plane="xy"), "in_phase": dict(plane="xyz", phase_z=0.0),
            "phase_shifted": dict(plane="xyz", phase_z=0.25)}
TERMS = ("membrane", "bending", "torsion")



def force_row(problem, step):
    """CSV column of a step: the end force F/EA (the reaction at the displaced end)."""
    tip = next(n for (n, c), v in problem.scene.prescribed.items() if c == 0 and v != 0)
    pt = problem.scene.model.patches[0]
    return dict(F_EA=problem.reactions(step.f_int, [tip])[0] / (pt.material.E * pt.section.A))


runs, tables, summary, rows = {}, [], {}, []
for name, kw in variants.items():
    curve = undulated_curve(L=L, amplitude=args.amplitude, periods=args.periods, n_elements=args.elements, **kw)
    writer = report.RunWriter(args.out, name, row=force_row, restart=args.restart)
    run = run_undulated(max_strain=args.max_strain, n_steps=args.steps, curve=curve, radius=r, writer=writer)
    runs[name] = run
    u = np.linspace(curve.knots[0], curve.knots[-1], 20001)
    L_arc = np.trapz(np.linalg.norm(curves.evaluate(curve, u, 1)[:, 1], axis=1), u)
    strain, F, fr = np.array(run["strain"]), np.array(run["F_EA"]), np.array(run["fractions"])
    stretch = (L + strain[-1] * L) / L_arc
    for k, s in enumerate(run["results"]):
        tables.append(dict(variant=name, step=s.step, load_factor=s.lam, strain=strain[k], F_EA=F[k],
                           **{f"{t}_fraction": fr[k, j] for j, t in enumerate(TERMS)}, newton_iterations=s.iterations))
    shallow = SHALLOW.get(name)
    summary[name] = dict(
        curve=kw, periods=args.periods, amplitude=args.amplitude, elements=args.elements,
        initial_slope=run["initial_slope"], initial_slope_exact=run["initial_slope_exact"],
        initial_slope_relative_error=abs(run["initial_slope"] / run["initial_slope_exact"] - 1),
        initial_slope_shallow_eq10=shallow,
        straightening_strain=L_arc / L - 1, final_strain=strain[-1], final_F_EA=F[-1],
        final_F_EA_asymptote=stretch * (stretch**2 - 1) / 2,
        energy_fractions_first_step=dict(zip(TERMS, fr[1])), energy_fractions_last_step=dict(zip(TERMS, fr[-1])),
        newton_iterations=run["iterations"], newton_iterations_total=int(sum(run["iterations"])),
        dofs=run["dofs"], effect_set=run["effects"], wall_time_s=run["seconds"])
    q = summary[name]
    print(f"{name}: effect set {run['effects']!r}, {run['dofs']} DOFs, {len(run['results']) - 1} steps, "
          f"{q['newton_iterations_total']} Newton iterations, {run['seconds']:.1f} s; straightening strain "
          f"{q['straightening_strain']:.5f}")
    print(f"  energy fractions (membrane, bending, torsion) at delta/L = {strain[1]:g}: "
          + ", ".join(f"{v:.4g}" for v in fr[1]) + f";  at {strain[-1]:g}: " + ", ".join(f"{v:.4g}" for v in fr[-1]))
    rows += [(f"{name}: initial slope", q["initial_slope"], q["initial_slope_exact"],
              "[A] exact geometry, with torsion")]
    if shallow is not None:
        rows += [(f"{name}: initial slope vs eq. (10)", q["initial_slope"], shallow, "[P] shallow limit")]
    rows += [(f"{name}: F/EA at delta/L = {strain[-1]:g}", F[-1], q["final_F_EA_asymptote"], "[A] straight asymptote")]
summary["comparison"] = report.compare(rows, title="Initial slope d(F/EA)/d(delta/L) and final force")

# output
out = args.out
report.write_table(out / "response.csv", list(tables[0]), tables)
force, fractions = {}, {}
for name, run in runs.items():
    strain, F, fr = np.array(run["strain"]), np.array(run["F_EA"]), np.array(run["fractions"])
    force[name] = (strain[1:], F[1:])
    eps0 = summary[name]["straightening_strain"]
    d = np.linspace(eps0, strain[-1], 100)[1:]
    lam = (L + d * L) / ((1 + eps0) * L)
    force[f"{name} asymptote [A]"] = (d, lam * (lam**2 - 1) / 2)
    for j, t in enumerate(TERMS):
        keep = fr[1:, j] > 1e-12  # leave out the unloaded state and zero (round-off) fractions on the log scale
        if keep.any():
            fractions[f"{name} {t}"] = (strain[1:][keep], fr[1:, j][keep])
plot_curves([0.0], force, out / "force.png", xlabel="δ/L", ylabel="F/(EA)", logy=True,
            title=f"Undulated fibre, C = {args.amplitude:g}, n = {args.periods:g}")
plot_curves([0.0], fractions, out / "energy_fractions.png", xlabel="δ/L", ylabel="fraction of the fibre energy",
            logy=True, title="Energy fractions: membrane, bending, torsion")
shapes = []
for k, (name, run) in enumerate(runs.items()):
    model, res = run["problem"].scene.model, run["results"]
    shapes += [(model, res[0].U, (0.0, -0.8 * k, 0.0)), (model, res[-1].U, (0.0, -0.8 * k - 0.35, 0.0))]
turn = np.radians(-30.0)  # about x, so that the in-phase curve (in the plane of x and (0, 1, 1)) is not seen edge-on
report.render_deformed(out / "deformed.png", shapes, rotation=[[1, 0, 0], [0, np.cos(turn), -np.sin(turn)],
                                                               [0, np.sin(turn), np.cos(turn)]],
                       title="planar, in phase, phase shifted (back to front): unloaded, last step\n"
                             "(picture turned 30° about x)")
summary.update(fibre=dict(L=L, radius=r, E=1e6, nu=0.2, degree=5),
               period_note="the paper does not state the single fibre's period; n = --periods (default 1)",
               wall_time_s=time.perf_counter() - t_start)
write_json(out / "summary.json", summary)
print(f"\nwrote {out}/: planar.xdmf, in_phase.xdmf, phase_shifted.xdmf (and .csv, .checkpoint/), response.csv, "
      f"force.png, energy_fractions.png, deformed.png, summary.json ({summary['wall_time_s']:.1f} s)")
