"""Regenerate the shipped fibre networks in ``meshes/`` from their recorded seeds
================================================================================

``network.voronoi_network(n_seeds, seed)`` (z̄ = 3.4, unit box, radius from the volume fraction φ = 0.75 %)
for every entry of ``NETWORKS``: the three 60-seed networks of the biaxial experiment (paper Fig. 9, ~300
fibres: 310, 291 and 318) and the 72-seed network of the pure-shear experiment (Fig. 10: 380 fibres).
60 Voronoi seeds give 290–320 fibres at z̄ = 3.4 and 72 give 375–380 (seeds 1 and 2), so these are the
seed counts of the paper's "300-fibre" and "380-fibre" networks.  The files are bit-for-bit reproducible
(``tests/test_network_topology.py`` compares them with a fresh generation).

Run it from the repository root: ``python demos/make_networks.py`` (``--out DIR`` to write elsewhere).
"""
import argparse
from pathlib import Path

from isofin_fx.network import save, voronoi_network

NETWORKS = [(60, 1), (60, 2), (60, 3), (72, 1)]
"""(n_seeds, seed) of the shipped networks, written to ``voronoi{n_seeds}_seed{seed}.npz``."""

parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
parser.add_argument("--out", default=str(Path(__file__).resolve().parents[1] / "meshes"), help="output directory")
args = parser.parse_args()
Path(args.out).mkdir(parents=True, exist_ok=True)
for n_seeds, seed in NETWORKS:
    net = voronoi_network(n_seeds, seed, z_target=3.4, volume_fraction=0.0075)
    path = Path(args.out) / f"voronoi{n_seeds}_seed{seed}.npz"
    save(net, path)
    print(f"{path}: {net.n_fibres} fibres, {net.n_nodes} nodes, z = {net.connectivity():.3f}, "
          f"mean fibre length {net.fibre_lengths.mean():.3f}, r = {net.radius:.3e}")
