"""pytest-benchmark: one XDMFSeries.write of a 20 000-point polyline with the fields of a network run
(boxload: displacement (n, 3), twist (n,), five cell fields), and the disk space one step takes.

No timed asserts; the benchmark checks that every timed write is listed in the series and that the step
files hold the written data (their size: 8 bytes per value, plus HDF5 overhead).
"""
import itertools

import numpy as np
from mpi4py import MPI
from test_io import xdmf_datasets

from isofin_fx import io

N_POINTS = 20_000
CELL_FIELDS = ("role", "fibre", "energy_membrane", "energy_bending", "energy_torsion")


def test_bench_xdmf_write(benchmark, tmp_path):
    rng = np.random.default_rng(0)
    points = rng.random((N_POINTS, 3))
    segments = np.c_[np.arange(N_POINTS - 1), np.arange(1, N_POINTS)]
    pf = {"displacement": rng.random((N_POINTS, 3)), "twist": rng.random(N_POINTS)}
    cf = {name: rng.random(N_POINTS - 1) for name in CELL_FIELDS}
    path = tmp_path / "bench.xdmf"
    series = io.XDMFSeries(path, points, segments, comm=MPI.COMM_SELF)
    times = itertools.count()
    benchmark(lambda: series.write(float(next(times)), pf, cf))
    n_writes = next(times)
    sets = xdmf_datasets(path)
    assert set(sets) == {"displacement", "twist", *CELL_FIELDS}
    assert all(len(sets[name]) == n_writes for name in sets)
    n_values = 4 * N_POINTS + len(CELL_FIELDS) * (N_POINTS - 1)
    step_bytes = sum(f.stat().st_size for f in path.parent.rglob("*.h5")) - path.with_suffix(".h5").stat().st_size
    benchmark.extra_info.update(n_writes=n_writes, bytes_per_step=step_bytes / n_writes,
                                bytes_per_value=step_bytes / n_writes / n_values)
    assert 8 * n_values <= step_bytes / n_writes <= 8 * n_values + 65536
