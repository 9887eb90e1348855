"""Launch a test script under ``mpirun`` (shared by the MPI tests); skip cleanly where mpirun is unusable."""
import functools
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def _env():
    # one thread per rank: the ranks already share the cores
    return dict(os.environ, PYTHONPATH=str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""),
                NUMBA_NUM_THREADS="1", OMP_NUM_THREADS="1")


def _command(n, argv):
    exe = shutil.which("mpirun") or "/usr/bin/mpirun"
    # as root (CI containers) OpenMPI refuses to start without --allow-run-as-root; --oversubscribe where ranks
    # exceed cores; "-m mpi4py" aborts every rank when one raises (otherwise the others hang in a collective)
    return [exe, "--allow-run-as-root", "--oversubscribe", "-n", str(n), sys.executable, "-m", "mpi4py", *argv]


@functools.lru_cache(maxsize=None)
def _unusable():
    """None if ``mpirun -n 2`` starts Python with mpi4py here, else the reason."""
    if not os.path.exists(_command(1, [])[0]):
        return "mpirun not found"
    try:
        proc = subprocess.run(_command(2, ["-c", "from mpi4py import MPI; assert MPI.COMM_WORLD.size == 2"]),
                              capture_output=True, text=True, timeout=60, env=_env())
    except subprocess.TimeoutExpired:
        return "mpirun -n 2 did not start within 60 s"
    if proc.returncode != 0:
        return f"mpirun is unusable here: {proc.stderr.strip()[-500:]}"
    return None


def run_mpi(n, script, *args, timeout=300):
    """Run ``python -m mpi4py script args`` on n ranks (n = 0: plain serial python, no mpirun).

    Skips the calling test (with the reason) when mpirun cannot start 2 ranks; fails on a timeout or a
    non-zero exit, showing the end of stderr.  Returns the CompletedProcess.
    """
    if n == 0:
        cmd = [sys.executable, str(script), *map(str, args)]
    else:
        reason = _unusable()
        if reason:
            pytest.skip(reason)
        cmd = _command(n, [str(script), *map(str, args)])
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=_env())
    except subprocess.TimeoutExpired:
        pytest.fail(f"{' '.join(cmd[-3:])} on {n} ranks timed out after {timeout} s")
    assert proc.returncode == 0, proc.stderr[-3000:]
    return proc
