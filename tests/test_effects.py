"""Scenes simulate only the effects they call for: reduced models agree with the full one where exact."""
import numpy as np
import pytest

from isofin_fx import benchmarks as B
from isofin_fx import curves
from isofin_fx.model import Material, Model, Section, circular_section
from isofin_fx.problem import Problem
from isofin_fx.scene import Scene, infer_effects
from isofin_fx.solvers import NewtonOptions, arc_length, solve

TIGHT = NewtonOptions(rtol=1e-13)  # compare models well below the 1e-9 asked for
NEWTON = NewtonOptions(rtol=1e-13, stable=False)  # planar scenes in spatial kinematics: the planar branch


def test_inference_names_the_reason():
    """Mainspring → planar; 45° bend → spatial (out-of-plane load); straight fibre, in-plane load pulled out
    of plane → torsion-free; applied twist → spatial."""
    assert infer_effects(B.mainspring_scene())[0] == "planar"
    assert infer_effects(B.bend45_scene())[0] == "spatial"
    m = Model()
    n = m.add_patch(B.straight_patch(1.0, 3, 4), circular_section(0.01), Material(1.0))
    s = Scene(m)
    s.load(n[-1], (2,), 1.0)
    name, why = infer_effects(s)
    assert name == "torsion-free" and "straight" in why
    s.load(n[-1], ("twist",), 1.0)
    assert infer_effects(s)[0] == "spatial"


def _tip_path(scene, effects, n_steps):
    pb = Problem(scene, effects=effects)
    res = solve(pb, n_steps=n_steps, options=NEWTON)
    return pb, np.array([r.U[:, :3] for r in res]), np.array([r.energy.sum() for r in res])


def test_mainspring_planar_equals_spatial():
    """Full circle: planar (2 DOFs/node) and spatial (4 DOFs/node) states and energies agree to 1e-9, the
    spatial run on the planar branch by Newton's iteration (``stable=False``): past a quarter turn the planar
    roll-up is unstable out of its plane in the spatial model (the Hessian's lowest eigenvalue is −1e-8 of its
    median diagonal at 0.252 turns), so a minimising run leaves the plane."""
    p2, u2, e2 = _tip_path(B.mainspring_scene(), "planar", 8)
    p4, u4, e4 = _tip_path(B.mainspring_scene(), "spatial", 8)
    assert (p2.n_dofs, p4.n_dofs) == (p2.n_nodes * 2, p4.n_nodes * 4)
    assert np.abs(u2 - u4).max() <= 1e-9 * np.abs(u4).max()
    np.testing.assert_allclose(e2, e4, rtol=1e-9)


def test_arch_planar_equals_spatial():
    """Arch to v/R = 0.5 (curved patches, strip at the crown): planar and spatial displacements agree to 1e-9;
    the crown reactions to 2e-9 of the load (measured 1.06e-9: the residual's round-off floor with EA = 1e8 is
    ~1e-7 absolute against a 554 load).  Both by Newton's iteration (``stable=False``): the spatial arch's
    planar state loses stability out of its plane on the way (a minimising run leaves the plane)."""
    res = {}
    for eff in ("planar", "spatial"):
        s, crown = B.arch_scene(v_max=0.5, effects=eff)
        pb = Problem(s)
        out = solve(pb, n_steps=10, options=NEWTON)
        res[eff] = (np.array([r.U[:, :3] for r in out]), np.array([pb.reactions(r.f_int, [crown]) for r in out]))
    assert np.abs(res["planar"][0] - res["spatial"][0]).max() <= 1e-9 * np.abs(res["spatial"][0]).max()
    assert np.abs(res["planar"][1] - res["spatial"][1]).max() <= 2e-9 * np.abs(res["spatial"][1]).max()


def test_straight_fibre_torsion_free_equals_spatial():
    """Straight isotropic cantilever under tension and a transverse tip load (3-D, no torque): the
    torsion-free model (3 DOFs/node) gives the spatial one's tip and energy to 1e-9."""
    out = {}
    for eff in ("torsion-free", "spatial"):
        m = Model()
        n = m.add_patch(B.straight_patch(1.0, 4, 8, direction=(1, 1, 0)), circular_section(0.01), Material(1e6, 0.3))
        s = Scene(m, effects=eff)
        s.clamp(0)
        s.load(n[-1], (0, 1, 2), (0.5, 0.5, 0.02))
        pb = Problem(s)
        r = solve(pb, n_steps=4, options=TIGHT)[-1]
        out[eff] = (r.U[n[-1], :3], r.energy.sum(), pb.bs)
    assert (out["torsion-free"][2], out["spatial"][2]) == (3, 4)
    assert np.abs(out["torsion-free"][0] - out["spatial"][0]).max() <= 1e-9 * np.abs(out["spatial"][0]).max()
    assert out["torsion-free"][1] == pytest.approx(out["spatial"][1], rel=1e-9)


def test_cable_two_bar_truss_matches_analytic():
    """Two straight bars from (±1, 0, 0) to the apex (0, 1, 0), membrane only ("cable"), apex pushed down by
    displacement control to h = 0.4: the reaction equals the Green–Lagrange truss solution
    P = 2 EA ε λ sinθ, ε = (λ²−1)/2, λ = L/L0, sinθ = h/L (1e-9 relative)."""
    sec, mat = Section(A=1e-2, I2=1e-6, I3=1e-6, J=2e-6), Material(1e3, 0.0)
    m = Model()
    a = m.add_patch(curves.line([-1, 0, 0], [0, 1, 0]), sec, mat)
    b = m.add_patch(curves.line([1, 0, 0], [0, 1, 0]), sec, mat, shared={1: a[-1]})
    s = Scene(m, effects="cable")
    s.fix([a[0], b[0]], (0, 1, 2))
    s.fix(a[-1], (0, 2))
    s.fix(a[-1], (1,), values=(-0.6,))
    pb = Problem(s)
    r = solve(pb, n_steps=6)[-1]
    h, L0 = 0.4, np.sqrt(2.0)
    L = np.hypot(1.0, h)
    lam = L / L0
    P = 2 * mat.E * sec.A * (lam**2 - 1) / 2 * lam * h / L
    assert pb.bs == 3 and pb.effects == "cable"
    assert pb.reactions(r.f_int, [a[-1]])[1] == pytest.approx(P, rel=1e-9)


def test_cable_net_cable_equals_spatial():
    """Hanging net of 156 straight two-node bars sagging 35 % further under its load: degree-1 bars have no
    curvature and their twist decouples, so cable (3 DOFs/node) and spatial (4) paths agree to 1e-9
    (measured 1e-14)."""
    paths = {}
    for eff in ("cable", "spatial"):
        s, apex = B.cable_net_scene(load=-100.0, effects=eff)
        res = solve(Problem(s), n_steps=10, options=TIGHT)
        paths[eff] = np.array([r.U[:, :3] for r in res])
    assert paths["cable"][-1, apex, 2] < -0.03  # well past the linear range (sag 0.1)
    assert np.abs(paths["cable"] - paths["spatial"]).max() <= 1e-9 * np.abs(paths["spatial"]).max()


# --- linearised: one linear solve about the reference state ----------------------------------------------
E, NU, R, L = 1e6, 0.3, 1e-2, 1.0
I = np.pi * R**4 / 4  # circular section: I2 = I3 = I, J = 2I


def _linear(scene):
    pb = Problem(scene)
    return pb, solve(pb)


def test_linearised_cantilever_tip_load():
    """Tip load P on a clamped cantilever, one cubic element: δ = P L³/(3 E I) (shear-free Bernoulli; the
    cubic is the exact solution, so to round-off: 1e-10 relative), spatial and planar DOFs alike.  The clamp
    reaction is −P, the energy all bending, ½ P δ = −½ (external potential) (Clapeyron), to 1e-10."""
    P = 1e-3
    delta = P * L**3 / (3 * E * I)
    for eff, bs in (("linearised", 4), ("planar+linearised", 2)):
        s, tip = B.cantilever_scene(force=(0, P, 0), effects=eff)
        pb, res = _linear(s)
        assert (pb.effects, pb.reason, pb.linearised, pb.n_dofs) == (eff, "requested", True, 4 * bs)
        assert len(res) == 2 and not res[0].U.any() and res[1].iterations == 1
        assert res[1].residuals[1] <= 1e-12 * res[1].residuals[0]
        assert res[1].U[tip, 1] == pytest.approx(delta, rel=1e-10)
        clamp = s.model.patches[0].nodes[:2]
        np.testing.assert_allclose(pb.reactions(res[1].f_int, clamp)[:3], [0, -P, 0], atol=1e-10 * P)
        e = pb.energy_by_role(res[1].energy)["beam"]
        assert e["bending"] == pytest.approx(0.5 * P * delta, rel=1e-10)
        assert abs(e["membrane"]) + abs(e["torsion"]) <= 1e-12 * e["bending"]
        assert res[1].energy.sum() == pytest.approx(-0.5 * res[1].external, rel=1e-10)


def test_linearised_prescribed_tip_displacement():
    """Tip displaced by δ (displacement control through the Dirichlet lifting): reaction 3 E I δ / L³,
    1e-10 relative (exact for the cubic)."""
    s, tip = B.cantilever_scene(effects="linearised")
    s.fix(tip, (1,), values=(0.05,))
    pb, res = _linear(s)
    assert res[1].U[tip, 1] == 0.05
    assert pb.reactions(res[1].f_int, [tip])[1] == pytest.approx(3 * E * I * 0.05 / L**3, rel=1e-10)


def test_linearised_twist():
    """Tip torque T: θ = T L/(G J), G = E/(2(1+ν)), J = 2I (circular section); ψ is linear, so exact
    (1e-12 relative); all energy is torsion, ½ T θ."""
    T = 1e-3
    s, tip = B.cantilever_scene(torque=T, effects="linearised")
    pb, res = _linear(s)
    theta = T * L / (E / (2 * (1 + NU)) * 2 * I)
    assert res[1].U[tip, 3] == pytest.approx(theta, rel=1e-12)
    assert pb.energy_by_role(res[1].energy)["beam"]["torsion"] == pytest.approx(0.5 * T * theta, rel=1e-12)


def test_linearised_end_moment():
    """Mainspring scene (p = 6 × 10, r/L = 1e-3) linearised: tip deflection M L²/(2 E I) and end slope M L/(E I)
    of the end chord; exact for p ≥ 2, 1e-9 relative (measured 1.2e-11: conditioning EA/EI = 4e6).  The end
    moment's load stiffness is not part of the linear model."""
    s = B.mainspring_scene(effects="linearised")
    pb, res = _linear(s)
    mo, EI = s.moments[0], E * s.model.patches[0].section.I3
    U, X = res[1].U, s.model.X
    assert U[mo.end, 1] == pytest.approx(mo.M * L**2 / (2 * EI), rel=1e-9)
    assert (U[mo.end, 1] - U[mo.prev, 1]) / (X[mo.end, 0] - X[mo.prev, 0]) == pytest.approx(mo.M * L / EI, rel=1e-9)


def test_linear_equals_nonlinear_for_small_loads():
    """Cantilever (p = 3 × 8) with a tip load whose linear deflection is δ = 1e-6 L.  The nonlinear run
    differs by the axial tip shortening −(3/5) δ²/L (∫ ½ v′² dx of the cubic deflection), i.e. O(load)
    relative to the state: states agree to 1e-6 of max |U| (measured 6.0e-7) and that difference is the
    shortening to 1e-4 (measured 1.4e-5); the deflection and the energy differ at O(load²): 1e-10 (measured
    6e-13, 2e-13)."""
    delta = 1e-6 * L
    P = 3 * E * I * delta / L**3
    r = {}
    for eff in ("linearised", "spatial"):
        s, tip = B.cantilever_scene(force=(0, P, 0), n_elements=8, effects=eff)
        r[eff] = solve(Problem(s), n_steps=1, options=TIGHT)[-1]
    lin, nl = r["linearised"], r["spatial"]
    assert np.abs(lin.U - nl.U).max() <= 1e-6 * np.abs(nl.U).max()
    assert nl.U[tip, 0] - lin.U[tip, 0] == pytest.approx(-0.6 * delta**2 / L, rel=1e-4)
    assert lin.U[tip, 1] == pytest.approx(nl.U[tip, 1], rel=1e-10)
    assert lin.energy.sum() == pytest.approx(nl.energy.sum(), rel=1e-10)


def test_inference_never_linearises():
    """Every inferred set is a nonlinear one; linearised sets only by name."""
    scenes = [B.mainspring_scene(), B.bend45_scene(), B.arch_scene()[0], B.cable_net_scene()[0],
              B.cantilever_scene(force=(0, 0, 1.0))[0], B.cantilever_scene(torque=1.0)[0]]
    names = [infer_effects(s)[0] for s in scenes]
    assert names == ["planar", "spatial", "planar", "torsion-free", "torsion-free", "spatial"]
    assert not Problem(scenes[0]).linearised


@pytest.mark.parametrize("name", ["linear", "planar+", "planar+linearized", "linearised+planar", "magic+linearised"])
def test_unknown_effect_names_are_rejected(name):
    with pytest.raises(ValueError, match="unknown effect set"):
        Problem(B.cantilever_scene(effects=name)[0])


def test_linearised_runs_reject_nonlinear_controls():
    """A linearised run starts at the reference state and has no arc-length continuation."""
    s, tip = B.cantilever_scene(force=(0, 1.0, 0), effects="linearised")
    pb = Problem(s)
    with pytest.raises(ValueError, match="reference state"):
        solve(pb, U0=np.ones((pb.n_nodes, 4)))
    with pytest.raises(ValueError, match="nonlinear effect set"):
        arc_length(pb, ds=0.1, n_steps=2)
