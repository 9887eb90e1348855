"""Box boundary conditions on network models: face membership, reactions against analytic values,
equilibrium, energy fractions, bridging fibres, biaxial runs of straight and undulated networks, bad input."""
from __future__ import annotations

import math
from io import StringIO

from dataclasses import replace

import numpy as np
import pytest

from isofin_fx.boxload import (BALANCE_FLAG, FACES, MODES, box_scene, face_forces, face_nodes, run_box_test,
                               transition_strain, unsupported_fibres)
from isofin_fx.io import read_csv
from isofin_fx.junctions import Undulation, build_model
from isofin_fx.network import FibreNetwork, load, load_mat, voronoi_network
from isofin_fx.problem import Problem
from isofin_fx.solvers import NewtonOptions, solve
from reference_data import reference_network

TIGHT = NewtonOptions.for_networks()  # verification settings


def _bars():
    """Three straight fibres between faces: f0 x0→x1 (y = 0.5, z = 0.5), f1 y0→y1 (x = 0.5, z = 0.3) and
    f2 from x0 (0, 0.6, 0.7) to y1 (0.4, 1, 0.7): a direct bridge between two grips."""
    nodes = np.array([[0, 0.5, 0.5], [1, 0.5, 0.5], [0.5, 0, 0.3], [0.5, 1, 0.3], [0, 0.6, 0.7], [0.4, 1, 0.7]])
    return FibreNetwork(nodes, np.array([[0, 1], [2, 3], [4, 5]]))


@pytest.fixture(scope="module")
def small():
    net = voronoi_network(30, 1)
    return net, build_model(net, radius=1e-3)


# ----------------------------------------------------------------------------------------------------------
# analytic reactions
# ----------------------------------------------------------------------------------------------------------

def test_biaxial_bars_analytic_reactions():
    """Three straight pinned bars under BIAX to 4 % in 2 steps stay straight and uniformly stretched, so
    the reactions are analytic: F = EA ε_GL λ along the current chord, ε_GL = (λ² − 1)/2 (isofin's
    membrane energy, formulation §2), λ = current/initial length.  σ_xx/E on x = 1 (A = 1) equals
    F(f0)/E (1e-8 relative); the y reaction is F(f1) + F(f2)·t_y and the x0 reaction −F(f0) − F(f2)·t_x
    (1e-8); all three bars are direct bridges between grips, carrying the whole y reaction (1e-10); the
    faces balance the global force (1e-10 relative); the smallest centreline stretch is 1 + ε, the
    axis-parallel bars' (1 at the start)."""
    nm = build_model(_bars(), radius=1e-3)
    eps = 0.04
    run = run_box_test(nm, "BIAX", eps, 2, progress=False, options=TIGHT)
    EA = nm.material.E * nm.section.A
    E = nm.material.E

    def bar(lam):
        return EA * (lam**2 - 1) / 2 * lam

    row = run.rows[-1]
    assert row["strain"] == pytest.approx(eps, rel=1e-14)
    assert row["sigma_x1_x_over_E"] == pytest.approx(bar(1 + eps) / E, rel=1e-8)
    L2 = math.hypot(0.4, 0.4)
    c2 = np.array([0.4, 0.4 + eps])
    lam2 = np.linalg.norm(c2) / L2
    f2 = bar(lam2) * c2 / np.linalg.norm(c2)
    Fy = bar(1 + eps) + f2[1]
    assert row["F_y1_y"] == pytest.approx(Fy, rel=1e-8)
    assert row["F_x0_x"] == pytest.approx(-bar(1 + eps) - f2[0], rel=1e-8)
    # every bar joins two different grips directly (f0 and f1 opposite faces, f2 adjacent ones)
    assert sorted(b["fibres"][0] for b in run.summary["bridges"]) == [0, 1, 2]
    assert {b["kind"] for b in run.summary["bridges"]} == {"direct"}
    assert row["bridge_share_y1_y"] == pytest.approx(1.0, rel=1e-10)
    assert row["sigma_y1_y_nobridge_over_E"] == pytest.approx(0.0, abs=1e-10 * Fy / E)
    assert all(r["balance_rel"] <= 1e-10 for r in run.rows)
    # pure membrane: fractions (1, 0, 0) to 1e-12
    assert row["frac_membrane"] == pytest.approx(1.0, abs=1e-12)
    # uniformly stretched bars: the smallest centreline stretch is that of the axis-parallel bars, 1 + ε
    # (the diagonal one's λ is 1.051; 1e-12)
    assert lam2 > 1 + eps
    assert row["min_stretch"] == pytest.approx(1 + eps, rel=1e-12) and row["min_stretch_patch"] in (0, 1)
    assert run.rows[0]["min_stretch"] == pytest.approx(1.0, rel=1e-14)


@pytest.mark.parametrize("mode,face,comp", [("UAX", "x1", 0), ("PS", "z1", 2), ("SSX", "x1", 1)])
def test_modes_on_bars(mode, face, comp):
    """UAX, PS (z = 0 fixed, z = 1 moved in z, rollers u_y = θ = 0 on the y faces) and SSX (x = 1 moved in
    y) on a bar along the loaded direction (UAX, PS: analytic EA ε_GL λ, 1e-8) or across it (SSX: the bar
    x0→x1 sheared by γ = 2 %, λ = √(1 + γ²), F_y = EA ε_GL λ · γ/λ, 1e-8); global balance 1e-7 (SSX's
    first step rotates the pinned bar and ends on the energy test, |du·R| ≤ 1e-14 of the first
    iteration's, with ‖R‖ = 2e-8 of the force; 1e-10 for the others).  A second
    bar that the mode does not hold (UAX, SSX: between the free z faces; PS: between the y rollers, free to
    slide in x and z) is found unsupported and dropped."""
    if mode == "PS":
        nodes = np.array([[0.5, 0.5, 0], [0.5, 0.5, 1], [0.2, 0, 0.5], [0.2, 1, 0.5]])
    else:
        nodes = np.array([[0, 0.5, 0.5], [1, 0.5, 0.5], [0.5, 0.5, 0.0], [0.5, 0.2, 1.0]])
    nm = build_model(FibreNetwork(nodes, np.array([[0, 1], [2, 3]])), radius=1e-3)
    g = 0.02
    run = run_box_test(nm, mode, g, 2, progress=False, options=TIGHT)
    assert run.summary["dropped_fibres"] == [1]
    EA, E = nm.material.E * nm.section.A, nm.material.E
    lam = math.sqrt(1 + g * g) if mode == "SSX" else 1 + g
    F = EA * (lam**2 - 1) / 2 * lam
    if mode == "SSX":
        F *= g / lam
    key = f"sigma_{face}_{'xyz'[comp]}_over_E"
    assert run.rows[-1][key] == pytest.approx(F / E, rel=1e-8)
    assert all(r["balance_rel"] <= (1e-7 if mode == "SSX" else 1e-10) for r in run.rows)


def test_reaction_is_the_energy_derivative(small):
    """Work conjugacy at a converged state of a 30-seed network (BIAX, 2 %): the total energy's
    derivative with respect to the strain equals Σ_faces F·dU/dε = F_x(x1) L_x + F_y(y1) L_y, by central
    differences of two re-solved neighbouring states (h = 1e-4 in λ; 1e-5 relative).  One energy functional
    throughout: frames are not rebased (with rebasing after every step the reaction differs by 1.8e-5, the
    path dependence of NewtonOptions.rebase)."""
    net, nm = small
    bl = box_scene(nm, "BIAX", 0.02)
    pb = Problem(bl.scene)
    fixed_frames = replace(TIGHT, rebase=None)
    res = solve(pb, 4, options=fixed_frames)
    U, lam = res[-1].U, res[-1].lam
    h = 1e-4
    E = []
    for l2 in (lam - h, lam + h):
        r = solve(pb, 1, options=fixed_frames, U0=U, lam0=lam, lam_end=l2)[-1]
        E.append(r.energy.sum())
    dE = (E[1] - E[0]) / (2 * h)
    F = face_forces(bl, pb, res[-1].f_int)
    work = 0.02 * (F["x1"][0] + F["y1"][1])
    assert dE == pytest.approx(work, rel=1e-5)


# ----------------------------------------------------------------------------------------------------------
# biaxial runs on networks
# ----------------------------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def case2_runs(tmp_path_factory):
    net = load_mat(reference_network("straight", "Case2.mat"))
    out = tmp_path_factory.mktemp("biax")
    runs = {}
    for name, und in (("straight", None), ("undulated", Undulation(0.025, relative=True, seed=1))):
        nm = build_model(net, radius=1e-3, undulation=und)
        runs[name] = run_box_test(nm, "BIAX", 0.02, 4, out_dir=out, name=name, progress=False, options=TIGHT,
                                  xdmf_every=2)
    return runs, out


def test_case2_biaxial_runs(case2_runs):
    """Case2, r = 1e-3, BIAX to 2 % in 4 steps, straight and undulated: both reach 2 %; the reactions of
    all constrained faces balance (≤ 1e-8 relative); fibre energy fractions sum to 1 (1e-12); σ/E grows
    monotonically on x = 1 and y = 1; bending dominates at 0.5 % (> 50 % of the fibre energy), membrane
    at 2 % for the straight network; the undulated network is softer (σ_xx + σ_yy at 2 % lower)."""
    runs, _ = case2_runs
    for name, run in runs.items():
        assert run.error is None and run.rows[-1]["strain"] == pytest.approx(0.02, rel=1e-12)
        steps = run.rows[1:]
        assert max(r["balance_rel"] for r in steps) <= 1e-8
        for r in steps:
            assert r["frac_membrane"] + r["frac_bending"] + r["frac_torsion"] == pytest.approx(1.0, abs=1e-12)
        for key in ("sigma_x1_x_over_E", "sigma_y1_y_over_E"):
            s = run.column(key)
            assert np.all(np.diff(s) > 0), (name, key, s)
        assert steps[0]["frac_bending"] > 0.5
    st, un = runs["straight"], runs["undulated"]
    assert st.rows[-1]["frac_membrane"] > 0.5
    tot = lambda r: r.rows[-1]["sigma_x1_x_over_E"] + r.rows[-1]["sigma_y1_y_over_E"]  # noqa: E731
    assert tot(un) < tot(st)


def test_case2_outputs(case2_runs):
    """The CSV has one row per converged step (strain 0 … 2 %) equal to the run's rows (1e-15), the
    XDMF series exists (mesh file, one HDF5 file per written step: steps 0, 2, 4), the summary names the 6
    unsupported fibres dropped (a part hanging from one x = 1 node) and the bridging paths (Case2: no direct
    bridge; two-fibre paths x0–y1 through junction 185 carry > 90 % of the y reaction)."""
    runs, out = case2_runs
    run = runs["straight"]
    csv = read_csv(out / "straight.csv")
    assert len(csv["step"]) == len(run.rows) >= 5 and csv["strain"][-1] == pytest.approx(0.02, rel=1e-14)
    assert np.allclose(csv["sigma_y1_y_over_E"], run.column("sigma_y1_y_over_E"), rtol=1e-15, atol=0)
    assert (out / "straight.xdmf").is_file() and (out / "straight.h5").is_file()
    assert len(list((out / "straight_steps").glob("straight_*.h5"))) == run.summary["xdmf_steps"] >= 3
    s = run.summary
    assert s["dropped_fibres"] == [69, 71, 72, 73, 137, 181]
    kinds = {b["kind"] for b in s["bridges"]}
    assert kinds == {"two-fibre"}
    pairs = {tuple(sorted(b["fibres"])) for b in s["bridges"]}
    assert pairs == _independent_two_fibre_bridges(run)
    assert s["max_bridge2_share_y1_y"] > 0.9
    assert s["n_dofs"] == 4 * s["n_nodes"]


def _independent_two_fibre_bridges(run):
    """Pairs of fibres meeting at an interior node whose other ends lie on two different constrained
    faces of BIAX (x0, x1, y0, y1), by coordinates."""
    net = run.load.nm.network
    x, f = net.nodes, net.fibres
    dropped = set(run.load.dropped)

    def face(p):
        for k in range(2):
            if p[k] == 0.0:
                return f"{'xy'[k]}0"
            if p[k] == 1.0:
                return f"{'xy'[k]}1"
        return None
    out = set()
    for j in net.junction_nodes:
        inc = [i for i in np.flatnonzero((f == j).any(axis=1)) if i not in dropped]
        tips = [(i, face(x[f[i, 1] if f[i, 0] == j else f[i, 0]])) for i in inc]
        tips = [(i, fc) for i, fc in tips if fc]
        for a in range(len(tips)):
            for b in range(a + 1, len(tips)):
                if tips[a][1] != tips[b][1]:
                    out.add(tuple(sorted((int(tips[a][0]), int(tips[b][0])))))
    return out


def test_progress_lines_show_the_face_balance_where_it_exceeds_the_flag(monkeypatch):
    """A 10-seed network (generator seed 3) under BIAX to 10 % in 5 increments with the reference code's loose
    criterion (``criterion="paper"``), whose steps end with face balances that differ from step to step: with
    the flag (``boxload.BALANCE_FLAG``, 1e-4 in production) set between the smallest and the largest of
    them, the progress line of a step shows "(face balance b)" exactly where the row's ``balance_rel`` (from
    the face forces) exceeds the flag, with b that value to the 2 digits printed.  The run is repeated with
    that flag: the same path (same process, same rounding), so the same balances."""
    from isofin_fx import boxload
    assert BALANCE_FLAG == 1e-4
    nm = build_model(voronoi_network(10, 3), radius=1e-3, degree=3, h=0.1)
    first = run_box_test(nm, "BIAX", 0.1, 5, xdmf=False, progress=False, options=NewtonOptions(criterion="paper"))
    balances = [row["balance_rel"] for row in first.rows[1:]]
    assert first.error is None and min(balances) < max(balances)
    flag = (min(balances) * max(balances)) ** 0.5
    monkeypatch.setattr(boxload, "BALANCE_FLAG", flag)
    lines = StringIO()
    run = run_box_test(nm, "BIAX", 0.1, 5, xdmf=False, stream=lines, options=NewtonOptions(criterion="paper"))
    assert [row["balance_rel"] for row in run.rows[1:]] == balances
    steps = [ln for ln in lines.getvalue().splitlines() if " step " in ln]
    assert len(steps) == len(run.rows)
    flagged = 0
    for ln, row in zip(steps, run.rows):
        shown = ln.split("(face balance ")[1].split(")")[0] if "(face balance " in ln else None
        assert (shown is not None) == (row["balance_rel"] > flag), (ln, row["balance_rel"])
        if shown is not None:
            flagged += 1
            assert float(shown) == pytest.approx(row["balance_rel"], rel=0.06)
    assert 1 <= flagged <= len(run.rows) - 1  # both kinds of step occur


def test_transition_strain():
    """Linear interpolation of the first crossing of 0.5 (0.01 + 0.01·(0.5−0.2)/(0.8−0.2) = 0.015)."""
    assert transition_strain([0, 0.01, 0.02, 0.03], [np.nan, 0.2, 0.8, 0.9]) == pytest.approx(0.015, rel=1e-15)
    assert transition_strain([0, 0.01], [np.nan, 0.2]) is None


# ----------------------------------------------------------------------------------------------------------
# face membership, edges, unsupported parts
# ----------------------------------------------------------------------------------------------------------

def test_exact_face_membership():
    """A point 1e-10 off a face is on it, 1e-8 off is not (tolerance 1e-9 × largest side = 2e-9 for a
    2 × 1 × 1 box); all six faces of a general box."""
    lo, hi = np.array([-1.0, 0.0, 0.0]), np.array([1.0, 1.0, 1.0])
    X = np.array([[-1 + 1e-10, 0.5, 0.5], [-1 + 1e-8, 0.5, 0.5], [0.3, 1 - 1e-9, 0.2], [0.1, 0.2, 0.0]])
    assert face_nodes(X, lo, hi, "x0").tolist() == [0]
    assert face_nodes(X, lo, hi, "y1").tolist() == [2]
    assert face_nodes(X, lo, hi, "z0").tolist() == [3]
    assert all(len(face_nodes(X, lo, hi, f)) == 0 for f in ("x1", "y0", "z1"))


def test_edge_node_gets_the_normal_components():
    """A node on the edge x = 1, y = 1 under BIAX moves by (S, S, 0) with twist 0: each component from the
    face whose normal it is; on x = 0, y = 0 all zero.  Each constrained DOF is owned by one face."""
    nodes = np.array([[1, 1, 0.5], [0.5, 0.5, 0.5], [0, 0, 0.4], [0.6, 0.0, 0.6], [0, 0.7, 0.2]])
    net = FibreNetwork(nodes, np.array([[0, 1], [1, 2], [1, 3], [1, 4]]))
    nm = build_model(net, radius=1e-3)
    bl = box_scene(nm, "BIAX", 0.1)
    corner = nm.node_map[0]
    assert [bl.values[(corner, c)] for c in range(4)] == [0.1, 0.1, 0.0, 0.0]
    assert bl.owner[(corner, 0)] == "x1" and bl.owner[(corner, 1)] == "y1"
    origin = nm.node_map[2]
    assert [bl.values[(origin, c)] for c in range(4)] == [0.0] * 4
    assert len(bl.owner) == len(bl.values) == len(bl.scene.prescribed)


def test_unsupported_parts(small):
    """Case2 under BIAX has one part hanging from a single x = 1 node (fibres 69, 71, 72, 73, 137, 181):
    found, dropped by default, ValueError with unsupported='raise'.  Under UAX (y faces free too) the
    30-seed network loses the parts touching only y and z faces."""
    net = load_mat(reference_network("straight", "Case2.mat"))
    nm = build_model(net, radius=1e-3)
    assert unsupported_fibres(nm, "BIAX") == [69, 71, 72, 73, 137, 181]
    with pytest.raises(ValueError, match="fewer than 2 constrained"):
        box_scene(nm, "BIAX", 0.1, unsupported="raise")
    bl = box_scene(nm, "BIAX", 0.1)
    assert bl.dropped == [69, 71, 72, 73, 137, 181] and unsupported_fibres(bl.nm, "BIAX") == []


# ----------------------------------------------------------------------------------------------------------
# bad input
# ----------------------------------------------------------------------------------------------------------

def test_bad_input():
    nm = build_model(_bars(), radius=1e-3)
    with pytest.raises(ValueError, match="unknown box boundary-condition mode"):
        box_scene(nm, "TRIAX", 0.1)
    with pytest.raises(ValueError, match="unknown face"):
        face_nodes(nm.model.X, np.zeros(3), np.ones(3), "w1")
    for bad in (math.nan, math.inf, "0.1", None):
        with pytest.raises(ValueError, match="max_strain must be a finite number"):
            box_scene(nm, "BIAX", bad)
    with pytest.raises(ValueError, match="non-zero"):
        box_scene(nm, "BIAX", 0.0)
    with pytest.raises(ValueError, match="NetworkModel"):
        box_scene(nm.model, "BIAX", 0.1)
    with pytest.raises(ValueError, match="n_steps"):
        run_box_test(nm, "BIAX", 0.1, 0, progress=False)
    with pytest.raises(ValueError, match="unsupported must be"):
        box_scene(nm, "BIAX", 0.1, unsupported="ignore")
    with pytest.raises(ValueError, match="face z1 has no nodes"):
        box_scene(nm, "PS", 0.1)
    assert set(MODES) == {"UAX", "BIAX", "SSX", "PS"} and len(FACES) == 6
