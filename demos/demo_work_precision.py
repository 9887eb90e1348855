"""Work precision: what accuracy costs in time
============================================

The benchmarks with a known answer (``isofin_fx.study``, benchmarks.md) are run over the polynomial degree
p = 2…6 and the number of elements (h-refinement); each run records the relative error of one quantity,
DOFs, Newton iterations and the wall time split into element kernels, assembly and linear solves.

Cases and references
--------------------
* ``mainspring``: cantilever rolled into a full circle (r/L = 1e-3, 8 load steps); tip position against
  this model's exact solution (``benchmarks.mainspring_exact``) [A].
* ``bend45``: 45° bend under a tip load of 600 (6 steps); tip displacement against the continuum Kirchhoff
  value [C] (4–5 digits: this model differs from it by 3.8e-5), and against a fine mesh (p = 6, 64
  elements, error < 1e-13) for the rates and the 1e-6 level (``bend45_fine``).
* ``undulated``: initial slope of the planar undulated fibre (C = 0.1, one period, r = 1e-3), exact
  Schur complement of the tangent, against the quadrature of the same curve [A] (this model's continuum
  limit differs from the formula by 1.9e-5), and against a fine mesh (p = 6, 1024 elements) for the rates
  (``undulated_fine``).
* ``network``: σ_xx/E at 10 % biaxial strain of a 15-seed Voronoi network (49 straight fibres, r = 1e-3),
  p = 3…5, against a fine discretisation (p = 5, h = 1/40); ``n_elements`` is elements per unit fibre
  length.

The clamped beams use ``free_stretch=True`` (``Scene.clamp``): the reference code's clamp (two fixed
control points) also fixes the axial strain at the root, an O(h) error that floors the convergence at
~1e-8 (mainspring) and ~1e-6 (bend45); the ``clamp`` knob shows it.

Then the solver knobs, one at a time at a fixed mesh: Newton rtol (and the reference code's "paper"
criterion), load steps, Gauss points per span, clamp.

Output (in ``--out``, default ``out/study``)
-------------------------------------------
``samples.csv`` (every run), ``knobs.csv``, ``rates.csv`` (least-squares h-rates per case and degree in
the asymptotic window), ``cheapest.csv``/``cheapest.json`` (fastest setting reaching 1e-2, 1e-4, 1e-6; also
printed), ``work_precision.png`` (error against wall time, all cases), ``<case>.png`` (error against DOFs
and against time, fitted rates in the legend), ``summary.json``.

Run it with ``NUMBA_NUM_THREADS=1 python demos/demo_work_precision.py --out out/study`` (``make study``;
about 5 min on one core; ``--quick``: a smaller grid, about 1.5 min).
"""
import argparse
import time
from pathlib import Path

import numpy as np

from isofin_fx import report, study
from isofin_fx.io import write_json

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--out", type=Path, default=Path("out/study"), help="output directory")
parser.add_argument("--quick", action="store_true", help="small grid (smoke run)")
args = parser.parse_args()
t_start = time.perf_counter()

P = [2, 3, 4, 5, 6]
if args.quick:
    GRID = dict(mainspring=({3: [16, 32], 6: [8, 16]}, 1), bend45=({3: [8, 16], 6: [4, 8]}, 1),
                undulated=({3: [32, 64], 5: [32, 64]}, 1), network=({3: [5, 10]}, 1))
    NET_REF, FINE_BEND, FINE_UND = (3, 20), (6, 32), (5, 128)
else:
    GRID = dict(mainspring=({2: [16, 32, 64, 128, 256], 3: [8, 16, 32, 64, 128], 4: [8, 16, 32, 64, 128],
                             5: [4, 8, 16, 32, 64], 6: [4, 8, 16, 32, 64]}, 2),
                bend45=({2: [8, 16, 32, 64, 128], 3: [4, 8, 16, 32, 64], 4: [2, 4, 8, 16, 32],
                         5: [2, 4, 8, 16, 32], 6: [2, 4, 8, 16, 32]}, 2),
                undulated=({p: [16, 32, 64, 128, 256, 512] for p in P}, 2),
                network=({p: [5, 10, 20] for p in (3, 4, 5)}, 1))
    NET_REF, FINE_BEND, FINE_UND = (5, 40), (6, 64), (6, 1024)
WINDOW = dict(mainspring=(1e-13, 1e-2), bend45=(3e-4, 1), bend45_fine=(1e-13, 1e-2), undulated=(2e-4, 1e-1),
              undulated_fine=(1e-11, 1e-1), network=(1e-8, 1e-1))  # above the round-off / reference floor
LAST = 3  # rates from the 3 finest meshes in the window

# ---------------------------------------------------------------------------------------------------------
# sweeps
samples = {}
for case, (elements, repeats) in GRID.items():
    t0 = time.perf_counter()
    samples[case] = study.sweep(case, sorted(elements), elements, repeats=repeats)
    print(f"{case}: {len(samples[case])} runs, {time.perf_counter() - t0:.1f} s")
fine = study.run_case("bend45", *FINE_BEND)
samples["bend45_fine"] = study.with_reference(samples["bend45"], fine.value)
fine_und = study.run_case("undulated", *FINE_UND)
samples["undulated_fine"] = study.with_reference(samples["undulated"], fine_und.value)
net_ref = study.run_case("network", *NET_REF)
samples["network"] = study.with_reference(samples["network"], net_ref.value)
references = dict(bend45_fine=dict(degree=FINE_BEND[0], n_elements=FINE_BEND[1], value=fine.value),
                  undulated_fine=dict(degree=FINE_UND[0], n_elements=FINE_UND[1], value=fine_und.value,
                                      offset_from_quadrature=fine_und.error),
                  network=dict(degree=NET_REF[0], n_elements=NET_REF[1], value=net_ref.value,
                               seconds=net_ref.t_total))

rows = [dict(s.row(), study=name) for name, ss in samples.items() for s in ss]
report.write_table(args.out / "samples.csv", ["study"] + study.COLUMNS, rows)

# rates
rates = []
for name, ss in samples.items():
    for p, (r, n) in study.fit_rates(ss, WINDOW[name], last=LAST).items():
        rates.append(dict(study=name, degree=p, h_rate=r, points=n, window_lo=WINDOW[name][0],
                          window_hi=WINDOW[name][1]))
report.write_table(args.out / "rates.csv", list(rates[0]), rates)
print(f"\nh-convergence rates (error ~ h^r; least squares over the {LAST} finest meshes in the window)")
for name in samples:
    print(f"  {name:<15}" + "  ".join(f"p={q['degree']}: {q['h_rate']:5.2f} ({q['points']})"
                                      for q in rates if q["study"] == name))

# cheapest settings
cheap = []
for name, ss in samples.items():
    for tol, s in study.cheapest(ss).items():
        cheap.append(dict(study=name, tolerance=tol, degree=s and s.degree, n_elements=s and s.n_elements,
                          dofs=s and s.dofs, error=s and s.error, t_total=s and s.t_total,
                          iterations=s and s.iterations))
report.write_table(args.out / "cheapest.csv", list(cheap[0]), cheap)
write_json(args.out / "cheapest.json", cheap)
print("\ncheapest setting (by wall time) reaching each relative error")
print(f"  {'study':<15}{'tol':>8}{'p':>4}{'n_el':>6}{'DOFs':>7}{'error':>11}{'time [s]':>10}")
for c in cheap:
    if c["degree"] is None:
        print(f"  {c['study']:<15}{c['tolerance']:8.0e}   not reached")
    else:
        print(f"  {c['study']:<15}{c['tolerance']:8.0e}{c['degree']:4d}{c['n_elements']:6d}{c['dofs']:7d}"
              f"{c['error']:11.2e}{c['t_total']:10.3f}")

# ---------------------------------------------------------------------------------------------------------
# solver knobs at a fixed mesh
knob_sets = dict(mainspring=(6, 16, None), bend45=(6, 8, fine.value))
if args.quick:
    knob_sets = dict(mainspring=(6, 16, None))
knob_rows = []
print("\nsolver knobs (one at a time; defaults: rtol 1e-10, benchmark's steps, p + 1 Gauss points, free stretch)")
print(f"  {'case':<11}{'knob':<7}{'setting':>10}{'error':>11}{'its':>6}{'solves':>7}{'time [s]':>10}")
knob_samples = {case: study.knobs(case, p, n, reference=ref, repeats=1 if args.quick else 2)
                for case, (p, n, ref) in knob_sets.items()}
if not args.quick:  # the network's load path: 5 steps beside the sweep's 10 (p = 5, h = 1/20)
    knob_samples["network"] = [study.best_of("network", 5, 20, n_steps=5, reference=net_ref.value, knob="steps")]
for case, ss in knob_samples.items():
    for s in ss:
        setting = dict(rtol=s.rtol, paper="paper", steps=s.n_steps, gauss=s.n_gauss,
                       clamp="2 points")[s.knob]
        knob_rows.append(dict(s.row(), setting=str(setting)))
        print(f"  {case:<11}{s.knob:<7}{str(setting):>10}{s.error:11.2e}{s.iterations:6d}{s.solves:7d}"
              f"{s.t_total:10.3f}")
report.write_table(args.out / "knobs.csv", study.COLUMNS + ["setting"], knob_rows)

# ---------------------------------------------------------------------------------------------------------
# pictures
from matplotlib.backends.backend_agg import FigureCanvasAgg  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

LABEL = dict(mainspring="mainspring: tip / L, full circle", bend45="45° bend: tip vs continuum [C]",
             bend45_fine="45° bend: tip vs fine mesh", undulated="undulated fibre: initial slope vs [A]",
             undulated_fine="undulated fibre: initial slope vs fine mesh",
             network="network: σ/E at 10 % biaxial")


def draw(ax, ss, name, x):
    rate = study.fit_rates(ss, WINDOW[name], last=LAST)
    for p in sorted({s.degree for s in ss}):
        q = sorted((s for s in ss if s.degree == p and np.isfinite(s.error)), key=lambda s: s.n_elements)
        r = rate[p][0]
        ax.loglog([getattr(s, x) for s in q], [max(s.error, 1e-16) for s in q], "o-", ms=3,
                  label=f"p={p}" + (f" (h-rate {r:.1f})" if np.isfinite(r) else ""))
    ax.set_title(LABEL[name], fontsize=9)
    ax.set_xlabel("DOFs" if x == "dofs" else "wall time [s]")
    ax.set_ylabel("relative error")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)


for name, ss in samples.items():
    fig = Figure(figsize=(10, 4), dpi=100)
    FigureCanvasAgg(fig)
    for k, x in enumerate(("dofs", "t_total")):
        draw(fig.add_subplot(1, 2, k + 1), ss, name, x)
    fig.tight_layout()
    fig.savefig(str(args.out / f"{name}.png"))
fig = Figure(figsize=(10, 7.5), dpi=80)
FigureCanvasAgg(fig)
for k, name in enumerate(("mainspring", "bend45_fine", "undulated_fine", "network")):
    draw(fig.add_subplot(2, 2, k + 1), samples[name], name, "t_total")
fig.suptitle("isofin-fx: error against wall time (one core), p = 2…6, h-refinement", fontsize=10)
fig.tight_layout()
fig.savefig(str(args.out / "work_precision.png"))

write_json(args.out / "summary.json", dict(rates=rates, cheapest=cheap, references=references,
                                           network=study.NETWORK, windows=WINDOW,
                                           wall_time_s=time.perf_counter() - t_start))
print(f"\nwrote {args.out}/: samples.csv, rates.csv, cheapest.csv, cheapest.json, knobs.csv, work_precision.png, "
      f"<case>.png, summary.json ({time.perf_counter() - t_start:.0f} s)")
