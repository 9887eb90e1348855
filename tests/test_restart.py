"""Nothing is lost: every converged step is on disk (checkpoint, CSV, XDMF) before the next starts, a killed
run keeps them, a restart from the last one repeats the uninterrupted run, and a failed run reports why."""
import os
import shutil
import signal
import subprocess
import sys
import time
from io import StringIO
from pathlib import Path

import numpy as np
import pytest
from test_io import read_h5, xdmf_datasets, xdmf_mesh

from isofin_fx import benchmarks as B
from isofin_fx import curves, io, report
from isofin_fx.boxload import run_box_test
from isofin_fx.junctions import build_model
from isofin_fx.network import voronoi_network
from isofin_fx.model import Material, Model, circular_section
from isofin_fx.problem import Problem
from isofin_fx.scene import Scene
from isofin_fx.solvers import ConvergenceError, NewtonOptions, solve

ROOT = Path(__file__).parents[1]


def test_checkpoint_round_trip(tmp_path):
    """Every array comes back bit for bit; the last step is the default; a new Checkpoint drops the steps
    after first_step (left from an earlier run) and no temporary file stays behind."""
    rng = np.random.default_rng(1)
    ck = io.Checkpoint(tmp_path / "ck")
    states = [rng.standard_normal((5, 4)) for _ in range(3)]
    for k, U in enumerate(states):
        ck.write(k, 0.1 * k, U, residuals=rng.random(k + 1))
    assert io.checkpoint_steps(tmp_path / "ck") == [0, 1, 2]
    last = io.read_checkpoint(tmp_path / "ck")
    assert last["step"] == 2 and last["lam"] == 0.2 and np.array_equal(last["U"], states[2])
    assert np.array_equal(io.read_checkpoint(tmp_path / "ck", 1)["U"], states[1])
    io.Checkpoint(tmp_path / "ck", first_step=1)
    assert io.checkpoint_steps(tmp_path / "ck") == [0, 1]
    assert sorted(p.name for p in (tmp_path / "ck").iterdir()) == ["step_000000.npz", "step_000001.npz"]
    with pytest.raises(FileNotFoundError, match="no step 7"):
        io.read_checkpoint(tmp_path / "ck", 7)


def _mainspring(turns=1.0, n_elements=6):
    return Problem(B.mainspring_scene(degree=6, n_elements=n_elements, radius=1e-3, turns=turns))


def tip_row(problem, step):
    end = problem.scene.moments[0].end
    x = problem.scene.model.X[end] + step.U[end, :3]
    return dict(tip_x=x[0], tip_y=x[1])


class Killed(Exception):
    pass


@pytest.mark.parametrize("kill_after", [1, 5])
def test_restart_repeats_uninterrupted_run(tmp_path, kill_after):
    """Roll-up to 1.5 turns in 12 steps, cut off after step 1 or 5 (past half a turn, so the end moment's
    turn count must come back from the checkpoint) and restarted in a fresh problem: every later step equals
    the uninterrupted run's to 1e-10 relative (the same increments and secant predictor: in fact bit for bit
    on one rank), including the external potential −λMθ, and the restarted run's CSV and XDMF hold all 13
    steps."""
    full = solve(_mainspring(1.5), n_steps=12)

    pb = _mainspring(1.5)
    writer = report.RunWriter(tmp_path, "ms", row=tip_row)

    def cut_off(result):
        writer(result)
        if result.step == kill_after:
            raise Killed

    with pytest.raises(Killed):
        solve(pb, n_steps=12, callback=cut_off, history=writer.start(pb))

    pb2 = _mainspring(1.5)
    writer2 = report.RunWriter(tmp_path, "ms", row=tip_row, restart=True)
    history = writer2.start(pb2)
    assert len(history) == kill_after + 1
    again = solve(pb2, n_steps=12, callback=writer2, history=history)
    assert [r.step for r in again] == list(range(13))
    for a, b in zip(full, again):
        assert b.lam == pytest.approx(a.lam, rel=1e-14)
        assert np.abs(b.U - a.U).max() <= 1e-10 * np.abs(a.U).max() + 1e-300
        assert b.external == pytest.approx(a.external, rel=1e-10, abs=1e-300)
        assert b.iterations == a.iterations
    rows = io.read_csv(tmp_path / "ms.csv")
    assert list(rows["step"]) == list(range(13))
    assert np.allclose(rows["lam"], [r.lam for r in full], rtol=1e-14, atol=0)
    end = pb2.scene.moments[0].end
    assert np.abs(rows["tip_x"] - [pb2.scene.model.X[end, 0] + r.U[end, 0] for r in full]).max() <= 1e-12
    assert len(xdmf_datasets(tmp_path / "ms.xdmf")["displacement"]) == 13


def test_failed_run_reports_and_keeps_its_steps(tmp_path):
    """The arch under a dead crown load beyond its limit load (λ_cr = 8.973) by load control: the step past
    the limit cannot converge after every cut-back.  ConvergenceError reports the last converged step and λ
    (below the limit), the residual history of the failed attempts and a suggestion; every converged step is
    in the checkpoint and the CSV, with the same λ."""
    s, crown = B.arch_scene()
    s.prescribed.pop((crown, 1))
    s.load(crown, (1,), -1e6 / 100.0**2)
    pb = Problem(s)
    writer = report.RunWriter(tmp_path, "arch")
    opts = NewtonOptions(max_cuts=3, max_iter=15)
    with pytest.raises(ConvergenceError, match="failed after 3 cut-backs") as err:
        solve(pb, n_steps=10, lam_end=10.0, options=opts, callback=writer, history=writer.start(pb))
    rep = err.value.report
    assert 8.5 < rep["last_converged_lambda"] < B.ARCH_LIMIT < rep["attempted_lambda"] + 0.01
    assert len(rep["residuals"]) == opts.max_iter + 1 and all(np.isfinite(rep["residuals"]))
    assert len(rep["attempts"]) == opts.max_cuts + 1 and "arc-length" in rep["suggestion"]
    steps = io.checkpoint_steps(tmp_path / "arch.checkpoint")
    assert steps == list(range(rep["last_converged_step"] + 1))
    rows = io.read_csv(tmp_path / "arch.csv")
    assert list(rows["step"]) == steps and rows["lam"][-1] == rep["last_converged_lambda"]
    assert io.read_checkpoint(tmp_path / "arch.checkpoint")["lam"] == rep["last_converged_lambda"]


def _rows_on_disk(path):
    try:
        return path.read_text().count("\n") - 1
    except FileNotFoundError:
        return 0


def _sorted_rows(a):
    return a[np.lexsort(a.T[::-1])]


def test_killed_demo_keeps_every_finished_step(tmp_path):
    """demo_mainspring.py with 400 load steps in a subprocess, SIGKILLed once ≥ 3 steps are in its CSV (and
    a little later, at an arbitrary point of a step).  Every step in the CSV is in the checkpoint and the
    XDMF file (at most one more: the kill fell between writing the state and the CSV row), with the same λ;
    the checkpointed U reproduces the CSV tip position and the displacement field of every step the XDMF file
    lists (each read from its own HDF5 file) to 1e-12."""
    env = dict(os.environ, PYTHONPATH=str(ROOT), NUMBA_NUM_THREADS="1", OMP_NUM_THREADS="1")
    cmd = [sys.executable, str(ROOT / "demos" / "demo_mainspring.py"), "--out", str(tmp_path), "--steps", "400",
           "--elements", "6"]
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    csv = tmp_path / "single_patch.csv"
    try:
        deadline = time.monotonic() + 300
        while _rows_on_disk(csv) < 4:  # steps 0..3
            assert proc.poll() is None, f"demo ended early: {proc.stderr.read()}"
            assert time.monotonic() < deadline, "demo wrote no steps in 300 s"
            time.sleep(0.02)
        time.sleep(np.random.default_rng().uniform(0.0, 0.5))
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.communicate()
    assert proc.returncode == -signal.SIGKILL

    rows = io.read_csv(csv)
    n = len(rows["step"])
    assert n >= 4 and list(rows["step"]) == list(range(n))
    ck = tmp_path / "single_patch.checkpoint"
    steps = io.checkpoint_steps(ck)
    assert steps == list(range(len(steps))) and n <= len(steps) <= n + 1
    xdmf = xdmf_datasets(tmp_path / "single_patch.xdmf")["displacement"]
    assert n <= len(xdmf) <= len(steps)
    fields = read_h5(tmp_path, [(file, item) for _, file, item in xdmf])

    model = B.mainspring_scene(degree=6, n_elements=6, radius=1e-3).model
    smp = io.Sampler(model)
    end = model.patches[0].nodes[-1]
    for k in range(len(xdmf)):
        c = io.read_checkpoint(ck, k)
        assert xdmf[k][0] == pytest.approx(c["lam"], rel=1e-12, abs=1e-300)
        assert np.abs(_sorted_rows(fields[k]) - _sorted_rows(smp.displacement(c["U"]))).max() <= 1e-12
        if k < n:
            tip = model.X[end] + c["U"][end, :3]
            assert c["lam"] == rows["lam"][k]
            assert abs(tip[0] - rows["tip_x"][k]) <= 1e-12 and abs(tip[1] - rows["tip_y"][k]) <= 1e-12


# writes steps k = 0, 1, … of a series on the points x_i = (i, 0, 0), segments j = (j, j + 1), until killed:
# u = x + k, s = 2x₁ − k (point fields), c = j + k/2 (cell field)
SERIES_SCRIPT = """
import sys
import numpy as np
from mpi4py import MPI
from isofin_fx import io
n = int(sys.argv[2])
x = np.c_[np.arange(n), np.zeros((n, 2))].astype(float)
series = io.XDMFSeries(sys.argv[1], x, np.c_[np.arange(n - 1), np.arange(1, n)], comm=MPI.COMM_SELF)
print("ready", flush=True)
for k in range(10**6):
    series.write(float(k), {"u": x + k, "s": 2.0 * x[:, 0] - k}, {"c": np.arange(n - 1) + 0.5 * k})
"""


def test_series_killed_while_writing_lists_only_complete_steps(tmp_path):
    """8 processes writing a 20 000-point series (0.8 MB a step), SIGKILLed 0.02 … 0.5 s after all have
    started writing, i.e. at arbitrary points of a write (dolfinx's HDF5 output, the renames, the XML).  In
    each, the .xdmf parses and lists the steps 0 … K−1 at the times 0 … K−1, every listed step's file is
    readable and holds the values of its step (to 1e-14 of the largest: dolfinx maps P1 values to the nodes
    with round-off), and the step directory holds K or K + 1 files (the last may be renamed but not yet
    listed).  With the earlier layout (every step appended to one .h5 in place) a kill could leave the
    datasets of earlier steps unreadable."""
    env = dict(os.environ, PYTHONPATH=str(ROOT), NUMBA_NUM_THREADS="1", OMP_NUM_THREADS="1")
    n = 20_000
    paths = [tmp_path / f"run{i}" / "s.xdmf" for i in range(8)]
    procs = [subprocess.Popen([sys.executable, "-c", SERIES_SCRIPT, str(p), str(n)], env=env, text=True,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE) for p in paths]
    try:
        for proc in procs:
            assert proc.stdout.readline() == "ready\n", proc.communicate()[1]
        t0 = time.monotonic()
        for proc, delay in zip(procs, np.linspace(0.02, 0.5, len(procs))):
            time.sleep(max(0.0, t0 + delay - time.monotonic()))
            proc.send_signal(signal.SIGKILL)
    finally:
        for proc in procs:
            proc.kill()
            proc.communicate()
    assert all(proc.returncode == -signal.SIGKILL for proc in procs)   # still writing when killed

    items, listed = [], []
    for path in paths:
        sets = xdmf_datasets(path)
        n_steps = len(sets.get("u", []))
        assert set(sets) == ({"u", "s", "c"} if n_steps else set())
        assert all([t for t, _, _ in sets[name]] == list(range(n_steps)) for name in sets)
        assert n_steps <= len(list((path.parent / "s_steps").glob("*.h5"))) <= n_steps + 1
        listed.append(n_steps)
        items += xdmf_mesh(path) + [(f, d) for name in ("u", "s", "c") for _, f, d in sets.get(name, [])]
    assert sum(listed) > 0
    data = iter(read_h5(tmp_path, items))
    for n_steps in listed:
        geometry, topology = next(data), next(data)
        x = geometry[:, 0]
        j = x[topology].min(axis=1)   # the segment of each cell row
        expected = [geometry + k for k in range(n_steps)] + [2 * x - k for k in range(n_steps)] + \
            [j + 0.5 * k for k in range(n_steps)]
        for ref in expected:
            got = next(data)
            assert np.abs(got.reshape(ref.shape) - ref).max() <= 1e-14 * np.abs(ref).max()


def test_cut_backs_stop_where_the_increment_no_longer_moves_lambda():
    """A step that cannot converge at any size (one Newton iteration allowed, tight criterion) with an
    unlimited cut-back budget: the run stops once the halved increment would fall below 1e-9 of the nominal
    one, i.e. after k = ⌈log2(1e9)⌉ − 1 = 29 cut-backs (the attempted increment 2^-29 of the nominal),
    instead of creeping on with increments that leave λ unchanged."""
    s, _ = B.cantilever_scene(force=(0.0, 1.0, 0.0), n_elements=4)
    pb = Problem(s)
    with pytest.raises(ConvergenceError, match="failed after 29 cut-backs") as err:
        solve(pb, n_steps=10, options=NewtonOptions(max_iter=1, max_cuts=1000))
    rep = err.value.report
    assert rep["attempted_lambda"] == pytest.approx(0.1 * 2.0**-29, rel=1e-12)
    assert len(rep["attempts"]) == 30 and rep["last_converged_step"] == 0


def test_restart_of_a_spatial_run_replays_the_rebased_frames():
    """45° bend (spatial, frames rebased after every step): continuing from the first two results of a 4-step
    run on a fresh Problem rebases its frames on the history's states in order, so the continued run is the
    uninterrupted one bit for bit (without the replay, i.e. from the reference frames, the final state differs
    by 1.3e-4 of the tip displacement: another discretisation of the remaining steps)."""
    full = solve(Problem(B.bend45_scene(degree=4, n_elements=8)), n_steps=4)
    pb = Problem(B.bend45_scene(degree=4, n_elements=8))
    cont = solve(pb, n_steps=4, history=full[:2])
    assert [r.lam for r in cont] == [r.lam for r in full]
    assert np.array_equal(cont[-1].U, full[-1].U)


def _stopped_box_run(tmp_path, nm, k, **kw):
    """A box run of ``nm`` to 10 % in 8 steps in ``tmp_path/full``, and a copy of its output in
    ``tmp_path/stopped`` whose checkpoint ends at step ``k`` (as if the run had been killed after it: the
    checkpoint is written first and file by file, so a killed run leaves its steps 0..k)."""
    full = run_box_test(nm, "BIAX", 0.1, 8, tmp_path / "full", name="net", progress=False, **kw)
    shutil.copytree(tmp_path / "full", tmp_path / "stopped")
    for f in (tmp_path / "stopped" / "net.checkpoint").glob("step_*.npz"):
        if int(f.stem[5:]) > k:
            f.unlink()
    return full


def test_box_run_restarted_from_its_checkpoint_repeats_the_run(tmp_path):
    """A generated network (10 seeds, generator seed 3) under BIAX to 10 % in 8 steps, with the exact tangent
    (the mixed-point tangent is rebuilt from the last state on a restart, so it agrees only to the Newton
    tolerance): restarted from its checkpoint after step 4 on a fresh model and Problem, the run repeats the
    uninterrupted one — state of the last step to 1e-10 of max|U| (the restart tolerance), the stresses of every
    step to 1e-10 relative — and its CSV and XDMF hold all steps again (the replayed ones equal to the
    original rows to round-off); the progress lines of the replayed steps say so."""
    def model():
        return build_model(voronoi_network(10, 3), radius=1e-3, degree=3, h=0.1)

    opt = NewtonOptions.for_networks(tangent="exact")
    full = _stopped_box_run(tmp_path, model(), 4, options=opt)
    lines = StringIO()
    again = run_box_test(model(), "BIAX", 0.1, 8, tmp_path / "stopped", name="net", options=opt, restart=True,
                         stream=lines)
    assert full.error is None and again.error is None
    assert again.summary["restarted_from_step"] == 4 and full.summary["restarted_from_step"] is None
    n = len(full.rows)  # 9 and the cut-backs
    assert [r["step"] for r in again.rows] == list(range(n)) and n >= 9
    assert np.abs(again.results[-1].U - full.results[-1].U).max() <= 1e-10 * np.abs(full.results[-1].U).max()
    for col in ("sigma_x1_x_over_E", "sigma_y1_y_over_E", "frac_membrane"):
        a, b = again.column(col)[1:], full.column(col)[1:]
        assert np.abs(a - b).max() <= 1e-10 * np.abs(b).max(), col
    # steps 0..4 come from the checkpoint (their recorded wall times and tries), not from solving them again
    assert [r["seconds"] for r in again.rows[:5]] == [r["seconds"] for r in full.rows[:5]]
    assert [r["converged_by"] for r in again.rows] == [r["converged_by"] for r in full.rows]
    steps = [ln for ln in lines.getvalue().splitlines() if " step " in ln]  # progress: replayed ones marked
    assert [ln.endswith("(replayed from the checkpoint)") for ln in steps] == [k < 5 for k in range(n)]
    csv = np.genfromtxt(tmp_path / "stopped" / "net.csv", delimiter=",", names=True)
    assert csv["step"].tolist() == list(range(n))
    assert np.allclose(csv["sigma_x1_x_over_E"], full.column("sigma_x1_x_over_E"), rtol=1e-10, atol=0)
    assert len(xdmf_datasets(tmp_path / "stopped" / "net.xdmf")["displacement"]) == n


def test_box_run_restart_refuses_another_run(tmp_path):
    """A checkpoint continues only the run it was written by: another strain range, another network of the same
    size or another mode is refused with a ValueError naming what differs; no checkpoint is a FileNotFoundError."""
    nm = build_model(voronoi_network(10, 3), radius=1e-3, degree=3, h=0.1)
    _stopped_box_run(tmp_path, nm, 2)
    out = tmp_path / "stopped"
    with pytest.raises(ValueError, match="max_strain 0.1 .checkpoint. vs 0.2"):
        run_box_test(nm, "BIAX", 0.2, 8, out, name="net", progress=False, restart=True)
    with pytest.raises(ValueError, match="mode 'BIAX' .checkpoint. vs 'UAX'"):
        run_box_test(nm, "UAX", 0.1, 8, out, name="net", progress=False, restart=True)
    moved = build_model(voronoi_network(10, 3), radius=1e-3, degree=3, h=0.1)
    moved.model.X[0] += 1e-9
    with pytest.raises(ValueError, match="model_sha256"):
        run_box_test(moved, "BIAX", 0.1, 8, out, name="net", progress=False, restart=True)
    with pytest.raises(FileNotFoundError, match="no run.json"):
        run_box_test(nm, "BIAX", 0.1, 8, tmp_path / "elsewhere", name="net", progress=False, restart=True)
    with pytest.raises(ValueError, match="needs the out_dir"):
        run_box_test(nm, "BIAX", 0.1, 8, None, progress=False, restart=True)


def _shallow_truss(P, h=0.1, r=2e-3):
    """Two straight beams (p = 3, 4 elements each) from (∓1, 0) to the crown (0, h), pinned at the feet,
    joined by a bending strip, crown load −P along y: snaps through to the inverted shape near P = 0.0046."""
    m = Model()
    sec, mat = circular_section(r), Material(1e6, 0.3)
    left = m.add_patch(curves.line([-1, 0, 0], [0, h, 0], degree=3, n_elements=4), sec, mat)
    right = m.add_patch(curves.line([0, h, 0], [1, 0, 0], degree=3, n_elements=4), sec, mat,
                        shared={0: left[-1]})
    m.join(0, 1)
    s = Scene(m)
    s.pin(left[0])
    s.pin(right[-1])
    s.load(left[-1], (1,), -P)
    return s
