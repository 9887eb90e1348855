"""Usage: mpirun -n N python -m mpi4py tests/mpi_sweep_check.py OUT.csv SEED ...: sweep(tiny_network) over
the ranks (tests/test_sweep.py compares the table with in-process runs)."""
import sys

from isofin_fx.sweep import sweep
from sweep_runs import tiny_network

if __name__ == "__main__":
    sweep(tiny_network, [int(s) for s in sys.argv[2:]], path=sys.argv[1])
