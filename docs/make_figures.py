"""Pictures of the README and docs/index.md, from small generated networks (a few minutes on one core).

    .venv/bin/python docs/make_figures.py            # writes docs/network_reference.png, docs/network_deformed.png,
                                                     # docs/stress_strain.png, docs/energy_fractions.png
    .venv/bin/python docs/make_figures.py --out DIR  # somewhere else
    .venv/bin/python docs/make_figures.py --replot   # only redraw the curves from out/figures/summary.json

Set-up: three 15-seed Voronoi networks (``voronoi_network(15, seed)``, seeds 1–3, z̄ = 3.4), straight fibres,
p = 3, h = 0.05, r = 1e-3, E = 1e6, ν = 0.2, exact junction arcs and bending strips, biaxial extension (BIAX) to
``--max-strain`` (30 %) in ``--steps`` (15) increments with the default network settings
(``NewtonOptions.for_networks()``).  These are small networks chosen to be cheap, not the paper's: their
curves show the kind of response (bending-dominated start, membrane-dominated stiffening), not its numbers.
``--summary`` (``out/figures/summary.json``) holds the curves of every run.
"""
import argparse
import json
from pathlib import Path

import numpy as np

from isofin_fx.boxload import run_box_test
from isofin_fx.io import Sampler
from isofin_fx.junctions import build_model
from isofin_fx.network import voronoi_network
from isofin_fx.plot import render_fibres

parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
parser.add_argument("--out", default=str(Path(__file__).resolve().parent), help="output directory")
parser.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3], help="generator seeds")
parser.add_argument("--max-strain", type=float, default=0.3)
parser.add_argument("--steps", type=int, default=15)
parser.add_argument("--summary", default="out/figures/summary.json", help="where the curves are written (JSON)")
parser.add_argument("--replot", action="store_true", help="only redraw the curves from --summary (no runs)")
args = parser.parse_args()
out = Path(args.out)
out.mkdir(parents=True, exist_ok=True)

curves = {}
if args.replot:
    with open(args.summary) as f:
        saved = json.load(f)
    args.seeds, args.max_strain, args.steps = saved["seeds"], saved["max_strain"], saved["steps"]
    curves = {int(s): c for s, c in saved["curves"].items()}
for k, seed in enumerate([] if args.replot else args.seeds):
    nm = build_model(voronoi_network(15, seed), radius=1e-3, E=1e6, nu=0.2, degree=3, h=0.05)
    run = run_box_test(nm, "BIAX", args.max_strain, args.steps, out_dir=None, name=f"seed{seed}")
    assert run.error is None, run.error
    curves[seed] = {c: run.column(c).tolist() for c in
                    ("strain", "sigma_x1_x_over_E", "sigma_y1_y_over_E", "frac_membrane", "frac_bending",
                     "frac_torsion")}
    if k == 0:  # the first network: before and after, coloured by the displacement magnitude
        smp = Sampler(run.load.nm.model)
        disp = smp.displacement(run.results[-1].U)
        render_fibres(smp.points, smp.segments, None, out / "network_reference.png",
                      title=f"voronoi_network(15, {seed}): reference", window_size=(900, 700))
        render_fibres(smp.points + disp, smp.segments, np.linalg.norm(disp, axis=1), out / "network_deformed.png",
                      title=f"biaxial {100 * args.max_strain:.0f} % strain", scalar_label="|u|",
                      window_size=(900, 700))
    run.problem.close()

if not args.replot:
    Path(args.summary).parent.mkdir(parents=True, exist_ok=True)
    with open(args.summary, "w") as f:
        json.dump({"seeds": args.seeds, "max_strain": args.max_strain, "steps": args.steps, "curves": curves}, f)

from matplotlib.backends.backend_agg import FigureCanvasAgg  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

# The runs take different steps (cut-backs), so each curve is interpolated onto the nominal increments
# (stresses in log scale).
strain = np.linspace(0.0, 100 * args.max_strain, args.steps + 1)[1:]


def _band(ax, key, label, log=False):
    ys = []
    for s in args.seeds:
        x = 100 * np.array(curves[s]["strain"][1:])
        y = np.array(curves[s][key][1:])
        if log:  # a face can be pushed (σ < 0) at the first steps, before the network is taut: not drawn
            with np.errstate(invalid="ignore", divide="ignore"):
                ys.append(np.exp(np.interp(strain, x, np.where(y > 0, np.log(np.abs(y)), -np.inf))))
        else:
            ys.append(np.interp(strain, x, y))
    ys = np.array(ys)
    if log:
        ys[~np.isfinite(ys) | (ys <= 0)] = np.nan
    mean = np.exp(np.log(ys).mean(axis=0)) if log else ys.mean(axis=0)
    ax.plot(strain, mean, marker="o", markersize=3, label=f"{label}, {'geometric ' if log else ''}mean")
    ax.fill_between(strain, np.min(ys, axis=0), np.max(ys, axis=0), alpha=0.25, label=f"{label}, range")


fig = Figure(figsize=(6.4, 4.6), dpi=120)
FigureCanvasAgg(fig)
ax = fig.add_subplot()
_band(ax, "sigma_x1_x_over_E", "σ_xx/E", log=True)
_band(ax, "sigma_y1_y_over_E", "σ_yy/E", log=True)
ax.set_yscale("log")
ax.set_xlabel("strain [%]")
ax.set_ylabel("σ/E")
ax.set_title(f"biaxial extension, {len(args.seeds)} networks of 15 seeds")
ax.grid(True, alpha=0.3)
ax.legend()
fig.tight_layout()
fig.savefig(str(out / "stress_strain.png"))

fig = Figure(figsize=(6.4, 4.6), dpi=120)
FigureCanvasAgg(fig)
ax = fig.add_subplot()
for term in ("membrane", "bending", "torsion"):
    _band(ax, f"frac_{term}", term)
ax.set_xlabel("strain [%]")
ax.set_ylabel("fraction of the fibre energy")
ax.set_title("energy fractions (fibres only; arcs and strips excluded)")
ax.set_ylim(0, 1)
ax.grid(True, alpha=0.3)
ax.legend(fontsize=8)
fig.tight_layout()
fig.savefig(str(out / "energy_fractions.png"))

print("wrote", ", ".join(str(out / n) for n in ("network_reference.png", "network_deformed.png",
                                                 "stress_strain.png", "energy_fractions.png")))
