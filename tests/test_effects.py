"""Scenes simulate only the effects they call for: reduced models agree with the full one where exact."""
import numpy as np
import pytest

from isofin_fx import benchmarks as B
from isofin_fx import curves
from isofin_fx.model import Material, Model, Section, circular_section
from isofin_fx.problem import Problem
from isofin_fx.scene import Scene, infer_effects
from isofin_fx.solvers import NewtonOptions, solve

TIGHT = NewtonOptions(rtol=1e-13)  # compare models well below the 1e-9 asked for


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
    res = solve(pb, n_steps=n_steps, options=TIGHT)
    return pb, np.array([r.U[:, :3] for r in res]), np.array([r.energy.sum() for r in res])


def test_mainspring_planar_equals_spatial():
    """Full circle: planar (2 DOFs/node) and spatial (4 DOFs/node) states and energies agree to 1e-9."""
    p2, u2, e2 = _tip_path(B.mainspring_scene(), "planar", 8)
    p4, u4, e4 = _tip_path(B.mainspring_scene(), "spatial", 8)
    assert (p2.n_dofs, p4.n_dofs) == (p2.n_nodes * 2, p4.n_nodes * 4)
    assert np.abs(u2 - u4).max() <= 1e-9 * np.abs(u4).max()
    np.testing.assert_allclose(e2, e4, rtol=1e-9)


def test_arch_planar_equals_spatial():
    """Arch to v/R = 0.5 (curved patches, strip at the crown): planar and spatial displacements agree to 1e-9;
    the crown reactions to 2e-9 of the load (measured 1.06e-9: the residual's round-off floor with EA = 1e8 is
    ~1e-7 absolute against a 554 load)."""
    res = {}
    for eff in ("planar", "spatial"):
        s, crown = B.arch_scene(v_max=0.5, effects=eff)
        pb = Problem(s)
        out = solve(pb, n_steps=10, options=TIGHT)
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
