"""Biaxial run of a generated network on any number of ranks: set-up and Newton-iteration timings, memory.

Usage: [mpirun -n N python -m mpi4py] tests/benchmarks/mpi_network_bench.py OUT.json N_FIBRES [N_STEPS] [STRAIN] [restart]

The network is ``voronoi_network`` at the density of meshes/voronoi60_seed1 (60 seeds in the unit box give
~310 fibres) scaled up in volume: n_seeds = 60·N_FIBRES/310 in a cube of side (n_seeds/60)^(1/3), so fibre
lengths, elements per fibre and DOFs per fibre stay those of the paper-sized network (φ = 0.75 %).  Larger
boxes lose fewer fibres at their faces, so the count comes out up to ~1.4× N_FIBRES (the JSON has the actual
count and DOFs): N_FIBRES = 2250 gives 435 seeds, 3 025 fibres and 179 536 DOFs (the 3000-fibre network of
docs/performance.md), 3000 gives 581 seeds, 4 096 fibres and 242 232 DOFs.  BIAX to STRAIN (default 1 %) in
N_STEPS (default 2) with the production Newton settings (NewtonOptions.for_networks).
Rank 0 writes a JSON dict (times in seconds, memory in MB: peak RSS per rank); the step table goes to
OUT/biaxial.csv (OUT = OUT.json without its suffix), the state of every step to OUT/biaxial.checkpoint/, and a
progress line per step to stdout as the run goes; ``restart`` continues the run from that checkpoint (on any
number of ranks; wall_run is then the continued part's, the step times of the earlier part come from the checkpoint).
"""
import sys
import time
from pathlib import Path


def main(out, n_fibres, n_steps=2, strain=0.01, restart=False):
    from mpi4py import MPI

    from isofin_fx.boxload import run_box_test
    from isofin_fx.io import write_json
    from isofin_fx.junctions import build_model
    from isofin_fx.network import voronoi_network

    comm = MPI.COMM_WORLD
    n_seeds = max(4, round(60 * n_fibres / 310))
    side = (n_seeds / 60) ** (1 / 3)
    t0 = time.perf_counter()
    net = voronoi_network(n_seeds, 1, box=((0, 0, 0), (side,) * 3), volume_fraction=0.0075)
    t_net = time.perf_counter() - t0
    t0 = time.perf_counter()
    nm = build_model(net)
    t_model = time.perf_counter() - t0
    run = run_box_test(nm, "BIAX", strain, n_steps, progress=True, xdmf=False,
                       out_dir=Path(out).with_suffix(""), name="biaxial", restart=restart)
    s = run.summary
    rss = comm.gather(s["peak_rss_mb"], root=0)
    if comm.rank == 0:
        n_eval = s["newton_iterations"] + s["n_steps_converged"]
        write_json(out, dict(
            ranks=comm.size, restarted_from_step=s["restarted_from_step"], n_fibres=len(net.fibres), n_seeds=n_seeds, side=side, n_dofs=s["n_dofs"],
            n_nodes=s["n_nodes"], effects=s["effects"], steps=s["n_steps_converged"],
            final_strain=s["final_strain"], newton_iterations=s["newton_iterations"],
            failed_iterations=s["failed_iterations"], t_failed=s["time_failed"],
            t_network=t_net, t_model=t_model, t_problem_setup=s["setup_time"], wall_run=s["wall_time"],
            t_kernel_assembly=s["time_kernel_assembly"], t_solve=s["time_solve"],
            t_per_iteration=(s["time_kernel_assembly"] + s["time_solve"]) / max(s["newton_iterations"], 1),
            t_per_evaluation=s["time_kernel_assembly"] / max(n_eval, 1),
            t_per_solve=s["time_solve"] / max(s["newton_iterations"], 1),
            peak_rss_mb_per_rank=rss, peak_rss_mb_total=sum(rss), error=s["error"]))


if __name__ == "__main__":
    if sys.argv[5:] not in ([], ["restart"]):  # (anything else would start afresh over the checkpoint)
        sys.exit(f"the 5th argument may only be 'restart', got {sys.argv[5:]}")
    main(sys.argv[1], int(sys.argv[2]), *(int(a) for a in sys.argv[3:4]), *(float(a) for a in sys.argv[4:5]),
         restart=sys.argv[5:] == ["restart"])
