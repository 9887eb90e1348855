"""Pure shear of a fibrin-like network and the fit of the fibres' Young's modulus (paper §3.3, Fig. 10)
===================================================================================================

A unit cube of a 380-fibre random network (``meshes/voronoi72_seed1.npz``: ``network.voronoi_network(72, 1)``,
z̄ = 3.40) with the volume fraction of the paper's fibrin gels, φ = 0.75 % (fibre radius
r = √(φ / (π ΣL)) = 6.68e-3, ``network.radius_from_volume_fraction``), is loaded in the paper's idealised
pure shear: the z = 0 face fixed, rollers on the y = 0 and y = 1 faces (u_y = 0, no twist), the x faces
free, and the top z = 1 face displaced in z to ``--max-strain`` (15 %) in ``--steps`` increments
(``isofin_fx.boxload`` mode PS).  The fibres are straight isogeometric Euler–Bernoulli beams (p = 5,
h = 0.025) with exact junction arcs and bending strips; the run gives the nominal stress σ_zz/E = F_z/(A E)
on z = 1.

Every stiffness of the model scales with E, so σ = E · (σ/E)(ε) and the modulus fitted to a measured curve
has a closed form (``isofin_fx.fit.fit_modulus``: least squares, which maximises the goodness of fit
1 − NMSE, MATLAB's ``goodnessOfFit(..., 'NMSE')``; the paper reports E = 351 MPa and "a normalised mean
square error of 0.998", read as 1 − NMSE = 0.998).

Measured curve (``--curve``, optional; none ships with the package): a CSV file of two columns, strain
(dimensionless, 0.1 = 10 %) and nominal stress in Pa, one point per line, an optional header line and
``#`` comments (``isofin_fx.fit.read_curve``), e.g.::

    strain,stress_Pa
    0.01,2.1
    0.02,5.3

Written (in ``--out``): ``pure_shear.csv`` (a row per converged step, written as it goes), ``pure_shear.xdmf``,
``pure_shear_summary.json``, ``network.png`` and ``deformed.png`` (the network before and at the last step),
``stress_strain.png`` (σ/E, or with ``--curve`` the fitted model σ = E σ/E beside the measurement, in Pa)
and ``summary.json`` (σ_zz/E at 2, 5, 10 % and at the last step, the fit).

Run it with ``python demos/demo_fibrin_pure_shear.py --out out/pure_shear [--curve measured.csv]``.
"""
import argparse
from pathlib import Path

import numpy as np

from isofin_fx.boxload import run_box_test
from isofin_fx.fit import fit_modulus, read_curve
from isofin_fx.io import Sampler, write_json
from isofin_fx.junctions import build_model
from isofin_fx.network import load, radius_from_volume_fraction
from isofin_fx.plot import plot_curves, render_fibres
from isofin_fx.solvers import NewtonOptions

REPO = Path(__file__).resolve().parents[1]

parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
parser.add_argument("--out", default="out/pure_shear", help="output directory")
parser.add_argument("--network", default=str(REPO / "meshes" / "voronoi72_seed1.npz"), help="network file")
parser.add_argument("--phi", type=float, default=0.0075, help="fibre volume fraction")
parser.add_argument("--max-strain", type=float, default=0.15)
parser.add_argument("--steps", type=int, default=30, help="load increments")
parser.add_argument("--curve", help="measured curve: CSV of strain, stress [Pa] (see the docstring)")
args = parser.parse_args()
try:  # a bad curve file fails before the run
    measured = read_curve(args.curve) if args.curve else None
except (FileNotFoundError, ValueError) as err:
    parser.error(str(err))

out = Path(args.out)
net = load(args.network)
r = radius_from_volume_fraction(net, args.phi)
nm = build_model(net, radius=r)
print(f"{net.n_fibres} fibres, z = {net.connectivity():.3f}, φ = {args.phi}, r = {r:.3e}")
smp = Sampler(nm.model)
render_fibres(smp.points, smp.segments, None, out / "network.png", radius=r, title="pure-shear network")

run = run_box_test(nm, "PS", args.max_strain, args.steps, out, name="pure_shear",
                   options=NewtonOptions.for_networks())
strain, s_over_E = run.column("strain"), run.column("sigma_z1_z_over_E")
disp = smp.displacement(run.results[-1].U)
render_fibres(smp.points + disp, smp.segments, np.linalg.norm(disp, axis=1), out / "deformed.png", radius=r,
              title=f"pure shear, strain {100 * strain[-1]:.1f} %", scalar_label="|u|")

summary = dict(network=args.network, fibres=net.n_fibres, radius=r, phi=args.phi,
               final_strain=run.summary["final_strain"], final_sigma_z_over_E=float(s_over_E[-1]),
               sigma_z_over_E={k: v for k, v in run.summary["sigma_z1_z_over_E"].items() if v is not None},
               wall_time=run.summary["wall_time"], error=run.summary["error"])
if measured is None:
    plot_curves(100 * strain, {"σ_zz/E (z = 1)": s_over_E}, out / "stress_strain.png", "strain [%]", "σ/E",
                title="pure shear")
else:
    fit = fit_modulus(strain, s_over_E, *measured)
    summary["fit"] = dict(E=fit.E, goodness_1_minus_nmse=fit.fit, nmse=fit.nmse, rmse=fit.rmse,
                          n_points=fit.n_points, strain_range=fit.strain_range)
    print(f"fitted E = {fit.E:.4g} Pa, 1 − NMSE = {fit.fit:.4f} ({fit.n_points} measured points)")
    plot_curves(np.zeros(0), {"measured": (100 * measured[0], measured[1]),
                              f"model, E = {fit.E:.3g} Pa": (100 * strain, fit.E * s_over_E)},
                out / "stress_strain.png", "strain [%]", "σ [Pa]", title=f"pure shear: 1 − NMSE = {fit.fit:.3f}")
write_json(out / "summary.json", summary)
print(f"σ_zz/E: {summary['sigma_z_over_E']}, {summary['final_sigma_z_over_E']:.3e} at "
      f"{100 * summary['final_strain']:.1f} %; written to {out}")
