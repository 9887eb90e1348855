"""Generated networks under BIAX on 1 and 2 ranks: set-up, time per Newton iteration, memory.

Each benchmark launches tests/benchmarks/mpi_network_bench.py (serially, or under ``mpirun -n 2``) once
and stores its JSON numbers in ``benchmark.extra_info`` (per-iteration times, set-up times, peak RSS per
rank); pytest-benchmark's own timing is the wall time of the whole launch.  The normal test command runs
only the tiny size (a smoke test of the script on 1 and 2 ranks); the 300/1000/3000-fibre sizes are
``slow`` (``make bench`` or ``pytest -m slow tests/benchmarks/test_bench_mpi.py --benchmark-enable``).
No timed asserts: each run checks that it reached the target strain with a network of about the size asked.
"""
import json
from pathlib import Path

import pytest

from mpi_launch import run_mpi

SCRIPT = Path(__file__).resolve().parent / "mpi_network_bench.py"


def _bench(benchmark, tmp_path, n_fibres, ranks, n_steps=2, strain=0.01):
    out = tmp_path / f"bench_{n_fibres}_{ranks}.json"
    benchmark.pedantic(run_mpi, args=(ranks, SCRIPT, out, n_fibres, n_steps, strain),
                       kwargs=dict(timeout=3600), rounds=1, iterations=1)
    res = json.loads(out.read_text())
    benchmark.extra_info.update(res)
    assert res["error"] is None and res["ranks"] == max(ranks, 1)
    assert res["final_strain"] == pytest.approx(strain, rel=1e-12)
    assert 0.6 * n_fibres <= res["n_fibres"] <= 1.5 * n_fibres   # the seed scaling of the script is rough
    assert res["newton_iterations"] >= res["steps"] >= n_steps
    return res


@pytest.mark.mpi
@pytest.mark.parametrize("ranks", [0, 2])
def test_bench_tiny_network(benchmark, tmp_path, ranks):
    _bench(benchmark, tmp_path, 100, ranks, n_steps=1, strain=0.005)


@pytest.mark.slow
@pytest.mark.mpi
@pytest.mark.parametrize("ranks", [0, 2])
@pytest.mark.parametrize("n_fibres", [300, 1000, 3000])
def test_bench_network_size(benchmark, tmp_path, n_fibres, ranks):
    _bench(benchmark, tmp_path, n_fibres, ranks)
