"""Hard network cases (issue "hard cases stay numerically stable"): several generator seeds, straight and
undulated, to 50 % biaxial strain with the network settings; a junction of nearly collinear fibres next to a
fibre just above the generator's short-fibre cut-off.  Each run must reach its final strain at stable
equilibria, and the faces must balance the global force (the physical check)."""
import numpy as np
import pytest

from isofin_fx.boxload import run_box_test
from isofin_fx.junctions import Undulation, build_model
from isofin_fx.network import FibreNetwork, voronoi_network
from isofin_fx.solvers import NewtonOptions

TIGHT = NewtonOptions.for_networks(etol=1e-15, noise_hits=3)  # stricter than the network settings


@pytest.mark.parametrize("undulated", [False, True], ids=["straight", "undulated"])
@pytest.mark.parametrize("seed", [1, 2, 3, 4, 5])
def test_generated_networks_reach_50_percent_at_stable_equilibria(seed, undulated):
    """15-seed Voronoi networks (z = 3.4, below the isostatic point: floppy at zero strain, held by
    bending), p = 3, h = 0.05, biaxial to 50 % in 50 increments with the network settings
    (NewtonOptions.for_networks: energy minimisation with the energy criterion at its verification strictness):
    every run reaches 50 %, every accepted state is a stable equilibrium (no negative pivot of the Hessian's
    LDLᵀ factorisation there), converged by the energy, noise or residual criterion, and the faces balance the
    global force to 1e-7 of the largest face force at every step (measured ≤ 4e-8)."""
    net = voronoi_network(15, seed)
    und = Undulation(0.025, relative=True, seed=seed) if undulated else None
    nm = build_model(net, radius=1e-3, degree=3, h=0.05, undulation=und)
    run = run_box_test(nm, "BIAX", 0.5, 50, progress=False, xdmf=False)
    assert run.error is None
    assert run.rows[-1]["strain"] == pytest.approx(0.5, rel=1e-12)
    assert all(r["negative_pivots"] == 0 for r in run.rows[1:])
    assert {r["converged_by"] for r in run.rows[1:]} <= {"energy", "noise", "residual"}
    assert max(r["balance_rel"] for r in run.rows) <= 1e-7


def _collinear_and_short():
    """Junction J with two fibres 1e-3 rad from collinear (x0–J and J–x1) and a fibre J–K of length
    0.0301, just above the generator's min_length = 0.03; K joins y0 and x0."""
    J, K = [0.5, 0.5, 0.5], [0.5, 0.5 - 0.0301, 0.5]
    nodes = np.array([J, K, [0, 0.5, 0.5], [1, 0.5 + 0.5e-3, 0.5], [0.5, 1, 0.5], [0.45, 0, 0.5],
                      [0, 0.3, 0.6]])
    return FibreNetwork(nodes, np.array([[2, 0], [0, 3], [0, 4], [0, 1], [1, 5], [1, 6]]))


@pytest.mark.parametrize("options", [None, TIGHT], ids=["default", "verification"])
def test_nearly_collinear_junction_and_short_fibre(options):
    """The hand-made network above, biaxial to 5 % in 5 increments: converges with the network settings and
    with stricter ones; the faces balance to 1e-8 relative."""
    nm = build_model(_collinear_and_short(), radius=1e-3, degree=4, h=0.025)
    run = run_box_test(nm, "BIAX", 0.05, 5, progress=False, xdmf=False, options=options)
    assert run.error is None and run.rows[-1]["strain"] == pytest.approx(0.05, rel=1e-12)
    assert max(r["balance_rel"] for r in run.rows) <= 1e-8
