"""Biaxial stretching of random fibre networks (paper §3.3, Fig. 9): the main job
==============================================================================

A cube of a random fibre network is stretched biaxially to 50 % strain; the networks are modelled as
geometrically exact isogeometric Euler–Bernoulli beams joined by exact circular junction arcs and bending
strips.  The response switches from bending-dominated at small strain to membrane-dominated beyond a few
per cent, and undulated fibres make the network softer.

Networks (``--case``)
---------------------
* ``straight``: the reference code's 60-seed network Case2 (``../shared/data/isofin-networks/straight/
  Case2.mat``, 327 fibres, 184 junctions);
* ``undulated``: the same segments (``undulated/Case2.mat`` holds the same ``Segment`` array; the reference
  file has no period information for Case2), undulated by this package (``junctions.Undulation``): a
  sinusoid in each fibre's random local frame with wave numbers drawn by fibre length from
  (0.5, 1, 1.5, 2) as in ``Case1_1.mat``'s ``Segment_Period``, amplitude 0.025 **relative** to the trimmed
  chord (the reference code's reading of the paper's "amplitude 0.025"; ``--absolute`` for an absolute
  amplitude), seed ``--seed``;
* ``generated``: this package's own Voronoi network ``meshes/voronoi60_seed1.npz`` (310 fibres, z̄ = 3.40);
* ``all`` (default): the three in turn.

Model
-----
E = 1e6, ν = 0.2 (G = E/2.4), circular section of radius r (``--radius``: default **r = 1e-3**, the reference
code's hard-coded value, so that σ/E is comparable with its curves; ``--radius phi`` takes r from the volume
fraction φ = 0.75 % of the paper's pure-shear network, r = √(φ/(π ΣL)) ≈ 7e-3, with ΣL the straight
untrimmed fibre lengths).  Fibres: degree p = 5, element size h = 0.025 (n_el = ceil(L/h)); junction trim
δ = 0.01 L_min; arcs 100 E, 100 G; two bending strips per arc, 100 E (``isofin_fx.junctions``).

Boundary conditions (``isofin_fx.boxload``, mode BIAX)
------------------------------------------------------
The control points on x = 0 and y = 0 are fixed (translations and twist); those on x = 1 move by
(ε, 0, 0) and those on y = 1 by (0, ε, 0) (grips: no transverse motion, no twist); z faces free.  The
strain ε goes to ``--max-strain`` (0.5) in ``--steps`` (100) load increments; each step ends at a stable
equilibrium, the minimum of the total potential energy (``solvers.minimise``: Newton with inertia
correction from the LDLᵀ factorisation, docs/solver.md), with halving cut-backs if a step fails.
``--criterion``: ``energy`` (default, ``NewtonOptions.for_networks()``): |du·R| ≤ 1e-14 of the step's first
update, or the residual at its round-off floor on two iterations (the junction arcs are ~1e10 times stiffer
than the fibres' bending, so the residual cannot fall below ~1e-6 and fixed relative tolerances fail);
``tight``: ``solvers.NewtonOptions`` with rtol = 1e-6, utol = 1e-9; ``paper``: the reference code's loose ratio
tests (for comparison only).  Steps where a part of the network snapped through are marked in the CSV
(``snap``, ``released_energy``, ``negative_pivots_max``).  Parts of the network that
the grips do not hold (e.g. a cluster hanging from one face node: a mechanism that carries no load) are
removed and listed.  Each CSV row also holds ``min_tangent_cos``, the largest turn of a tangent within the
step (the beam's frames are rebased on the converged state after every step, ``NewtonOptions.rebase``: Bauer's
frame is singular where a tangent reverses, as at a fibre folding back at a grip).

Printed and written (in ``--out``/<case>/)
------------------------------------------
``biaxial.csv`` (one row per converged step: face forces, σ/E = F/(A E) on x = 1 and y = 1, the share of
the reactions carried by fibres bridging two gripped faces, fibre energies by term and fractions — also
over the fibres outside bridging paths —, Newton iterations, times), ``biaxial.xdmf`` (deformed centre lines per step, point fields displacement and
twist, cell fields role, fibre and energy densities), ``stress_strain.png`` (σ/E against strain, log
scale), ``energy_fractions.png`` (membrane, bending and torsion fractions of the fibre energy, paper
Fig. 9B–C), ``deformed.png`` (the network at the last step coloured by |u|), ``summary.json``, and
``biaxial.checkpoint/`` (the state of every converged step, written before its CSV row).  In
``--out``: ``summary.json`` of all cases with the softening σ_undulated/σ_straight, and
``stress_strain_all.png``.

Run it with ``python demos/demo_network_biaxial.py --out /tmp/biaxial`` (``--case straight --steps 10
--max-strain 0.05`` for a quick look).  ``--restart`` continues each case from its checkpoint in ``--out``
(an interrupted run, or one stopped by a failed step, with other Newton settings); cases without one start
afresh.
"""
import argparse
import json
import time
from pathlib import Path

import numpy as np

from isofin_fx.boxload import run_box_test
from isofin_fx.io import Sampler, write_json
from isofin_fx.junctions import Undulation, build_model
from isofin_fx.network import load, load_mat, radius_from_volume_fraction
from isofin_fx.plot import plot_curves, render_fibres
from isofin_fx.solvers import NewtonOptions

REPO = Path(__file__).resolve().parents[1]
DATA = REPO.parent / "shared" / "data" / "isofin-networks"
NETWORKS = {"straight": DATA / "straight" / "Case2.mat", "undulated": DATA / "undulated" / "Case2.mat",
            "generated": REPO / "meshes" / "voronoi60_seed1.npz"}

parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
parser.add_argument("--out", default="out/network_biaxial", help="output directory")
parser.add_argument("--case", default="all", choices=["straight", "undulated", "generated", "all"])
parser.add_argument("--steps", type=int, default=100, help="load increments")
parser.add_argument("--max-strain", type=float, default=0.5)
parser.add_argument("--radius", default="1e-3", help="fibre radius, or 'phi' (volume fraction --phi)")
parser.add_argument("--phi", type=float, default=0.0075, help="volume fraction for --radius phi")
parser.add_argument("--amplitude", type=float, default=0.025, help="undulation amplitude")
parser.add_argument("--absolute", action="store_true", help="absolute (not chord-relative) amplitude")
parser.add_argument("--seed", type=int, default=1, help="undulation seed")
parser.add_argument("--criterion", default="energy", choices=["energy", "tight", "paper"],
                    help="Newton convergence test (see the docstring)")
parser.add_argument("--degree", type=int, default=5)
parser.add_argument("--h", type=float, default=0.025, help="fibre element size")
parser.add_argument("--xdmf-every", type=int, default=1, help="write every k-th step to XDMF")
parser.add_argument("--restart", action="store_true", help="continue each case from its checkpoint in --out")
args = parser.parse_args()

out = Path(args.out)
cases = ["straight", "undulated", "generated"] if args.case == "all" else [args.case]
options = (NewtonOptions.for_networks() if args.criterion == "energy" else
           NewtonOptions(criterion=args.criterion, rtol=1e-6, utol=1e-9, max_iter=100))
summaries, curves = {}, {}
for case in cases:
    path = NETWORKS[case]
    net = load_mat(path) if path.suffix == ".mat" else load(path)
    r = radius_from_volume_fraction(net, args.phi) if args.radius == "phi" else float(args.radius)
    und = Undulation(args.amplitude, relative=not args.absolute, seed=args.seed) if case == "undulated" else None
    t0 = time.perf_counter()
    nm = build_model(net, radius=r, degree=args.degree, h=args.h, undulation=und)
    t_build = time.perf_counter() - t0
    print(f"\n=== {case}: {path.name}, r = {r:.3e}, {nm.counts['n_fibres']} fibres, junctions "
          f"{nm.counts['junctions_by_valence']}, {nm.counts['arcs']} arcs ({nm.counts['skipped_arcs']} skipped "
          f"below 10°), {nm.counts['strips']} strips, δ = {nm.delta:.3e}, built in {t_build:.1f} s")
    run = run_box_test(nm, "BIAX", args.max_strain, args.steps, out / case, name="biaxial", options=options,
                       xdmf_every=args.xdmf_every,
                       restart=args.restart and (out / case / "biaxial.checkpoint" / "run.json").exists())
    s = dict(run.summary, case=case, network=str(path), build_time=t_build, radius_choice=args.radius,
             radius_from_phi=radius_from_volume_fraction(net, args.phi), criterion=args.criterion)
    strain = run.column("strain")
    sx, sy = run.column("sigma_x1_x_over_E"), run.column("sigma_y1_y_over_E")
    curves[case] = (strain, sx, sy)
    ok = strain > 0
    plot_curves(100 * strain[ok], {"σ_xx/E (x = 1)": sx[ok], "σ_yy/E (y = 1)": sy[ok],
                                   "σ_xx/E minus bridging share": run.column("sigma_x1_x_nobridge_over_E")[ok],
                                   "σ_yy/E minus bridging share": run.column("sigma_y1_y_nobridge_over_E")[ok]},
                out / case / "stress_strain.png", "strain [%]", "σ/E", logy=True, title=f"biaxial, {case}")
    fr = {t: run.column(f"frac_{t}")[ok] for t in ("membrane", "bending", "torsion")}
    if s["bridges"]:
        fr.update({f"{t}, without bridging fibres": run.column(f"frac_{t}_nobridge")[ok]
                   for t in ("membrane", "bending", "torsion")})
    plot_curves(100 * strain[ok], fr,
                out / case / "energy_fractions.png", "strain [%]", "fraction of the fibre energy",
                title=f"energy fractions, {case}")
    last = run.results[-1]
    smp = Sampler(run.load.nm.model)
    disp = smp.displacement(last.U)
    render_fibres(smp.points + disp, smp.segments, np.linalg.norm(disp, axis=1), out / case / "deformed.png",
                  title=f"{case}: biaxial, strain {100 * run.rows[-1]['strain']:.1f} %", scalar_label="|u|")
    write_json(out / case / "summary.json", s)
    summaries[case] = s
    print(f"--- {case}: {s['n_dofs']} DOFs, {s['n_steps_converged']} steps to strain {s['final_strain']:.3f}, "
          f"{s['newton_iterations']} Newton iterations ({s['iterations_per_step']:.1f}/step), wall {s['wall_time']:.1f} s "
          f"(kernel+assembly {s['time_per_iteration_kernel_assembly'] * 1e3:.1f} ms + solve "
          f"{s['time_per_iteration_solve'] * 1e3:.1f} ms per iteration), peak RSS {s['peak_rss_mb']:.0f} MB")
    print("    per Newton iteration (whole run): " + ", ".join(f"{k} {1e3 * v:.1f} ms"
                                                          for k, v in s["split_per_iteration"].items()))
    print(f"    transition strain (membrane > 50 % of the fibre energy): {s.get('transition_strain')}; "
          f"without the bridging fibres: {s.get('transition_strain_nobridge')}")
    print(f"    Newton steps ended by: {s['converged_by']}; stopped: {s['error']}")
    for key in ("sigma_x1_x_over_E", "sigma_y1_y_over_E"):
        print(f"    {key}: " + ", ".join(f"{k}: {v:.3e}" for k, v in s.get(key, {}).items() if v is not None))
    print(f"    fibres dropped as unsupported: {s['dropped_fibres']}")
    print(f"    bridging paths: {[(b['kind'], b['fibres'], b['faces']) for b in s['bridges']]}")
    print("    max share of the reactions carried by bridging fibres (direct / two-fibre): "
          + ", ".join(f"{f}: {s.get(f'max_bridge_share_{f}', 0):.3f} / {s.get(f'max_bridge2_share_{f}', 0):.3f}"
                      for f in ("x1_x", "y1_y")))

total = dict(cases=summaries)
if "straight" in curves and "undulated" in curves:
    soft = {}
    for a in (0.1, 0.2, 0.5):
        st, un = curves["straight"], curves["undulated"]
        if st[0][-1] >= a - 1e-12 and un[0][-1] >= a - 1e-12:
            sx = np.interp(a, un[0], un[1]) / np.interp(a, st[0], st[1])
            sy = np.interp(a, un[0], un[2]) / np.interp(a, st[0], st[2])
            sm = np.interp(a, un[0], un[1] + un[2]) / np.interp(a, st[0], st[1] + st[2])
            soft[f"{int(round(100 * a))}%"] = dict(x=sx, y=sy, mean=sm)
    total["softening_undulated_over_straight"] = soft
    print("\nsoftening σ_undulated/σ_straight:", json.dumps(soft, indent=None))
if curves:
    ys = {}
    for case, (strain, sx, sy) in curves.items():
        ok = strain > 0
        ys[f"{case} σ_xx/E"] = (100 * strain[ok], sx[ok])
        ys[f"{case} σ_yy/E"] = (100 * strain[ok], sy[ok])
    plot_curves(np.zeros(0), ys, out / "stress_strain_all.png", "strain [%]", "σ/E", logy=True, title="biaxial")
write_json(out / "summary.json", total)
print(f"\nwritten to {out}")
