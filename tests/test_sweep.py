"""sweep: seeds in spawned worker processes and over MPI ranks give the rows of direct runs; scenes solved
by the sweep against the analytic end-moment energy; failures recorded per seed; bad input."""
from pathlib import Path

import numpy as np
import pytest
from mpi4py import MPI

from isofin_fx.io import read_csv
from isofin_fx.sweep import sweep
from mpi_launch import run_mpi
from sweep_runs import end_moment_beam, failing, tiny_network

SEEDS = [1, 2, 3]
KEYS = ["n_fibres", "n_dofs", "sigma_x", "sigma_y", "frac_membrane"]


@pytest.fixture(scope="module")
def direct():
    """The rows of tiny_network run directly in this process, one seed after the other."""
    return {s: tiny_network(s, MPI.COMM_SELF) for s in SEEDS}


def _check_rows(rows, direct):
    assert [r["seed"] for r in rows] == SEEDS
    for r in rows:
        assert r["error"] == "" and r["seconds"] > 0
        ref = direct[r["seed"]]
        assert ref["n_fibres"] > 10 and abs(ref["sigma_x"]) > 0       # a real network under real load
        for k in KEYS:   # the same computation in another process: equal to round-off (1e-12 relative)
            assert float(r[k]) == pytest.approx(ref[k], rel=1e-12, abs=0), (r["seed"], k)


def test_sweep_in_spawned_workers(direct, tmp_path):
    path = tmp_path / "sweep.csv"
    rows = sweep(tiny_network, SEEDS, processes=2, path=path)
    _check_rows(rows, direct)
    table = read_csv(path)
    assert list(table)[:3] == ["seed", "seconds", "error"] and set(KEYS) <= set(table)
    assert table["seed"].tolist() == SEEDS
    assert np.array_equal(table["sigma_x"], [direct[s]["sigma_x"] for s in SEEDS])  # repr(float) is exact


@pytest.mark.mpi
def test_sweep_one_network_per_rank(direct, tmp_path):
    path = tmp_path / "mpi.csv"
    run_mpi(2, Path(__file__).parent / "mpi_sweep_check.py", path, *SEEDS, timeout=300)
    table = read_csv(path)
    assert np.isnan(table.pop("error")).all()          # all cells empty (read as NaN): no seed failed
    _check_rows([dict({k: table[k][i] for k in table}, error="") for i in range(len(SEEDS))], direct)


def test_sweep_solves_scenes():
    """A Scene per seed, solved by the sweep in this process: the bending energy of the cantilever under
    the end moment M = 2π t EI/L equals M² L / (2 EI) (inextensible circle; the stretch coupling of
    benchmarks.mainspring_exact changes it by O(EI/EA φ²) < 1e-7, the discretisation by less): 1e-6."""
    rows = sweep(end_moment_beam, [1, 2, 3], processes=0, n_steps=2)
    for r in rows:
        assert r["error"] == "" and r["lam"] == 1.0 and r["iterations"] >= 2
        scene = end_moment_beam(r["seed"], None)
        sec, E = scene.model.patches[0].section, scene.model.patches[0].material.E
        M = scene.moments[0].M
        assert r["E_beam_bending"] == pytest.approx(M**2 / (2 * E * sec.I3), rel=1e-6)
        assert r["E_beam_membrane"] < 1e-6 * r["E_beam_bending"]


def test_failing_seed_is_recorded(tmp_path):
    rows = sweep(failing, [1, 2, 4], processes=0, path=tmp_path / "f.csv")
    assert [r["error"] for r in rows] == ["", "ValueError: seed 2 is bad", ""]
    assert [r.get("value") for r in rows] == [1.0, None, 2.0]
    assert read_csv(tmp_path / "f.csv")["value"][[0, 2]].tolist() == [1.0, 2.0]


def test_bad_input():
    with pytest.raises(ValueError, match="seeds"):
        sweep(failing, [])
    with pytest.raises(ValueError, match="seeds"):
        sweep(failing, [1, 1.5])
    with pytest.raises(ValueError, match="distinct"):
        sweep(failing, [1, 1])
    with pytest.raises(ValueError, match="processes"):
        sweep(failing, [1], processes=-1)
    with pytest.raises(TypeError, match="callable"):
        sweep("tiny_network", [1])
    rows = sweep(lambda seed, comm: 3.0, [1], processes=0)
    assert "must return a dict" in rows[0]["error"]
