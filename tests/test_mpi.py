"""``mpirun -n 2`` gives the serial answer: single beams, the Case2 network, a generated network, XDMF files.

tests/mpi_problem_check.py solves every case once serially (plain python) and once on 2 ranks; the tests
compare the saved DOF vectors (every converged step), reactions (f_int at the constrained DOFs) and
energies, and the HDF5 data of the XDMF files (read in a subprocess: h5py cannot be imported next to dolfinx).

Tolerances.  The beams agree to round-off (observed ≤ 2e-13), checked at 1e-10.  The networks are
ill-conditioned (junction arcs and strips ~1e10 times stiffer than fibre bending, NewtonOptions.for_networks), so
round-off moves the converged state in soft directions: two *serial* runs that differ only in the
factorisation (MUMPS vs PETSc's native LU, ``-isofin_pc_factor_mat_solver_type petsc``) differ by 1.3e-10
(Case2) and 5.5e-9 (voronoi60_seed1) in the DOF vector and 2.4e-11 / 1.9e-9 in the reactions, energies
1.2e-11 / 1.5e-11 (measured 2026-12-13, reference BLAS).  The 2-rank runs differ from the serial ones by as
much (7e-11 / 2e-8, 2.4e-11 / 1.9e-9, 6e-12 / 7e-12).  With OpenBLAS (``make setup``; other rounding in the
factorisation's dense blocks) the voronoi spread is larger: MUMPS vs PETSc LU u 6.6e-8, reactions 2.0e-9,
σ_xx at the first step 1.9e-7 of the largest σ_xx (2.8e-17 of 6.9e-11: the floppy network's small first
reaction); 2 ranks vs serial the same (6.6e-8, 2.2e-9, 1.9e-7; measured 2026-12-14).  So the network
tolerances are this round-off spread with a margin: Case2 u 1e-9, reactions and energies 1e-10; voronoi u
5e-7, reactions 1e-8, energies 1e-10, face stresses 1e-6.
"""
from pathlib import Path

import numpy as np
import pytest

from isofin_fx.io import read_csv
from mpi_launch import run_mpi
from reference_data import reference_network
from test_io import read_h5, xdmf_datasets, xdmf_mesh

HERE = Path(__file__).resolve().parent
SCRIPT = HERE / "mpi_problem_check.py"
TOL = {"mainspring": (1e-10, 1e-10, 1e-10), "bend45": (1e-10, 1e-10, 1e-10),
       "case2": (1e-9, 1e-10, 1e-10), "voronoi": (5e-7, 1e-8, 1e-10),
       "restart": (5e-7, 1e-8, 1e-10)}   # u, reactions, energies

pytestmark = pytest.mark.mpi


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """{n_ranks: output directory} of the serial and the 2-rank run of every case."""
    reference_network("straight", "Case2.mat")  # skips where ../shared is absent
    out = {}
    for n in (0, 2):
        out[n] = tmp_path_factory.mktemp(f"mpi{n}")
        run_mpi(n, SCRIPT, out[n], *TOL, timeout=900)
    return out


def _rel(a, b):
    return np.linalg.norm(a - b) / np.linalg.norm(b)


@pytest.mark.parametrize("case", list(TOL))
def test_two_ranks_match_serial(runs, case):
    one, two = (np.load(runs[n] / f"{case}.npz") for n in (0, 2))
    assert int(one["n_ranks"]) == 1 and int(two["n_ranks"]) == 2
    assert two["u"].shape == one["u"].shape          # the same converged steps (no extra cut-back)
    tol_u, tol_r, tol_e = TOL[case]
    assert _rel(two["u"], one["u"]) <= tol_u
    assert _rel(two["reactions"], one["reactions"]) <= tol_r
    assert _rel(two["energy"], one["energy"]) <= tol_e
    assert np.linalg.norm(one["reactions"]) > 0 and np.abs(one["u"][-1]).max() > 0   # something was loaded


@pytest.mark.parametrize("n", [0, 2], ids=["serial", "2 ranks"])
def test_restarted_network_run_repeats_it(runs, n):
    """The voronoi run continued from its checkpoint cut after step 1 (``run_box_test(restart=True)``: every
    rank reads the checkpoint, rank 0 goes on writing it) on a fresh model and Problem: the DOF vectors of all
    steps and the reactions equal those of the uninterrupted run on the same ranks — serially to 1e-10 relative
    (the restart tolerance; measured 0), on 2 ranks to the round-off spread of the case (TOL: the parallel
    reductions and factorisation are not bit-reproducible from run to run; measured 2e-10 in u)."""
    full, again = (np.load(runs[n] / f"{case}.npz") for case in ("voronoi", "restart"))
    tol_u, tol_r, _ = (1e-10, 1e-10, None) if n == 0 else TOL["restart"]
    assert again["u"].shape == full["u"].shape == (3, full["u"].shape[1])
    assert _rel(again["u"], full["u"]) <= tol_u and _rel(again["reactions"], full["reactions"]) <= tol_r


def _h5(tmp_path, xdmf):
    """Point rows (coordinates, then every point field at every time) and cell rows (both end points,
    then every cell field), each sorted lexicographically: the file's content independent of the order in
    which dolfinx stored it (rank-dependent).  Coincident points (patch ends at junctions) sort by value."""
    sets = xdmf_datasets(xdmf)
    names = sorted(sets)
    items = [(f, d) for name in names for _, f, d in sets[name]]
    geometry, topology, *values = read_h5(tmp_path, xdmf_mesh(xdmf) + items)
    n_p, n_c = len(geometry), len(topology)
    pcols, ccols = [geometry], [np.sort(geometry[topology], axis=1).reshape(n_c, -1)]
    for v in values:
        (pcols if v.size % n_p == 0 and v.shape[0] == n_p else ccols).append(v.reshape(v.shape[0], -1))
    pts, cells = np.hstack(pcols), np.hstack(ccols)
    return {name: [t for t, _, _ in sets[name]] for name in names}, \
        pts[np.lexsort(pts.T[::-1])], cells[np.lexsort(cells.T[::-1])]


@pytest.mark.parametrize("case,rel", [("case2/fixed.xdmf", 1e-13), ("voronoi/fixed.xdmf", 1e-13),
                                      ("case2/case2.xdmf", TOL["case2"][0]),
                                      ("voronoi/voronoi.xdmf", TOL["voronoi"][0])])
def test_parallel_xdmf_equals_serial(runs, tmp_path, case, rel):
    """The same fields written collectively on 2 ranks and serially: identical names, times, point and cell
    counts and (sorted) data, to round-off for fixed data (1e-13 of the largest value), and for the network
    runs' output to the DOF-vector tolerance of the case."""
    times1, pts1, cells1 = _h5(tmp_path, runs[0] / case)
    times2, pts2, cells2 = _h5(tmp_path, runs[2] / case)
    assert times2 == times1 and len(times1) >= 2
    assert pts2.shape == pts1.shape and cells2.shape == cells1.shape
    assert np.abs(pts2[:, :3] - pts1[:, :3]).max() == 0.0            # the same sampled points, exactly
    assert np.abs(pts2 - pts1).max() <= rel * np.abs(pts1).max()
    assert np.abs(cells2 - cells1).max() <= rel * np.abs(cells1).max()


@pytest.mark.parametrize("case", ["case2", "voronoi"])
def test_parallel_csv_equals_serial(runs, case):
    """The step table written by rank 0 of the 2-rank run: same columns and steps as the serial one, the
    face stresses (sums of reactions with cancellation) to 1e-8 of the largest for Case2 and 1e-6 for voronoi:
    serial MUMPS vs serial PETSc LU differ by 1.9e-7 / 4.7e-9 (x1 / y1, voronoi, OpenBLAS; 1.3e-9 / 2.2e-9 with
    the reference BLAS), the 2-rank run by 1.9e-7 / 5.0e-9 (see the module docstring)."""
    one, two = (read_csv(runs[n] / case / f"{case}.csv") for n in (0, 2))
    assert list(two) == list(one)
    assert np.array_equal(two["strain"], one["strain"]) and one["strain"][-1] == pytest.approx(0.01, rel=1e-14)
    tol = 1e-6 if case == "voronoi" else 1e-8
    for key in ("sigma_x1_x_over_E", "sigma_y1_y_over_E"):
        assert np.abs(two[key] - one[key]).max() <= tol * np.abs(one[key]).max(), key
