"""The paper's single-beam benchmarks and standard geometrically exact beam cases (benchmarks.md)."""
import numpy as np
import pytest

from isofin_fx import benchmarks as B


def test_mainspring_single_patch_rolls_into_circle():
    """p = 6, 10 elements, r/L = 1e-3: tip within 1e-5·L and rotation within 1e-5 rad of this model's exact
    solution (mainspring_exact) at all 8 load levels up to a full circle, and within 2e-5·L of the
    inextensible analytic table (the model's stretch–bending coupling accounts for the difference)."""
    r = B.run_mainspring(degree=6, n_elements=10, radius=1e-3, n_steps=8)
    assert len(r["rows"]) == 8
    assert r["max_err"] <= 1e-5 and r["max_rot_err"] <= 1e-5
    table = {0.125: (0.900316, 0.372923), 0.25: (0.636620, 0.636620), 0.5: (0.0, 0.636620),
             0.75: (-0.212207, 0.212207), 1.0: (0.0, 0.0)}
    for row in r["rows"]:
        if round(row["f"], 6) in table:
            assert np.abs(np.array(row["tip"]) - table[round(row["f"], 6)]).max() <= 2e-5


def test_mainspring_two_patches_with_strip():
    """Paper layout: 2 patches × 10 elements, p = 6, strip factor 100.  The joint's kink is the strip's
    compliance: θ_kink = M / k_strip with k_strip = 100 EI / (2ℓ), ℓ = L/(2·p·n_el) the strip's legs
    (formulation.md §4), so the tip rotation error at the full circle is 2π·2ℓ/100 = 1.047e-3 rad; the tip
    is within 1e-3 L; a 10× penalty cuts the error by ≥ 5×."""
    r100 = B.run_mainspring(degree=6, n_elements=10, patches=2, strip_factor=100.0)
    r1000 = B.run_mainspring(degree=6, n_elements=10, patches=2, strip_factor=1000.0)
    ell = 1.0 / (2 * 6 * 10)
    assert r100["max_err"] <= 1e-3
    assert r100["max_rot_err"] == pytest.approx(2 * np.pi * 2 * ell / 100, rel=0.02)
    assert r100["max_err"] >= 5 * r1000["max_err"] and r100["max_rot_err"] >= 5 * r1000["max_rot_err"]


@pytest.mark.parametrize("patches", [1, 2])
def test_bend45_tip_displacement(patches):
    """Bathe–Bolourchi 45° bend, p = 6 × 16 (and two such patches with a strip), J = 1/6: within 1 % per
    component of the continuum Kirchhoff value (−13.604, −23.559, 53.472) and inside the literature ranges."""
    r = B.run_bend45(degree=6, n_elements=16, patches=patches)
    u = np.array(r["tip_displacement"])
    assert np.all(np.abs(u - B.BEND45_CONTINUUM) <= 0.01 * np.abs(B.BEND45_CONTINUUM))
    assert np.all((B.BEND45_LITERATURE[:, 0] <= u) & (u <= B.BEND45_LITERATURE[:, 1]))
    assert r["effects"] == "spatial"


def test_arch_snap_through_past_limit_point():
    """DaDeppo–Schmidt clamped–hinged arch, paper layout (two patches × 16, p = 6, strip at the crown),
    crown displacement control: limit load within 0.5 % of λ_cr = 8.973 and every tabulated path point within
    1 %, including two on the descending branch."""
    r = B.run_arch(n_steps=59)
    assert r["limit_load"] == pytest.approx(B.ARCH_LIMIT, rel=5e-3)
    assert max(r["path_err"]) <= 0.01
    assert r["v"][-1] >= 1.18 - 1e-9 and r["lam"][-1] < r["limit_load"]
    assert r["effects"] == "planar"


def test_arch_arc_length_through_limit_point():
    """Load control of the same arch with Crisfield's arc-length method: through the limit point (λ falls
    after it), limit load within 0.5 % of 8.973, tabulated path points within 1 %."""
    r = B.run_arch_arc_length()
    assert r["limit_load"] == pytest.approx(B.ARCH_LIMIT, rel=5e-3)
    assert max(r["path_err"]) <= 0.01
    assert r["lam"][-1] < 0.95 * max(r["lam"]) and r["v"][-1] > 1.18


@pytest.mark.parametrize("alpha", [20, 45, 60])
def test_elastica_beyond_buckling(alpha):
    """Compressed cantilever (EA L²/EI = 4e6) at the tabulated tip position: P/P_cr within 1e-3 of the
    elliptic-integral value and the tip deflection within 1e-3 L."""
    r = B.run_elastica(alpha_deg=alpha)
    assert r["P_ratio"] == pytest.approx(r["P_ratio_ref"], rel=1e-3)
    assert abs(abs(r["y_tip"]) - r["y_tip_ref"]) <= 1e-3
    assert r["alpha"] == pytest.approx(alpha, abs=0.1)


def test_undulated_fibre_planar():
    """L = 1, r = 1e-3, amplitude 0.1, one period, p = 5, 64 elements: initial slope within 2 % of the exact
    value for the same curve (quadrature of 1/k0 = ∫ w²/EI + cos²ψ/EA ds), and the benchmark's tabulated
    exact-sinusoid value 4.7746e-5 within 2 %; to 50 % strain the fibre goes from bending-dominated
    (> 99 % bending energy) to membrane-dominated (> 99 % membrane energy)."""
    r = B.run_undulated(n_steps=50)
    assert r["effects"] == "planar"
    assert r["initial_slope"] == pytest.approx(r["initial_slope_exact"], rel=0.02)
    assert r["initial_slope"] == pytest.approx(4.7746e-5, rel=0.02)
    fr = np.array(r["fractions"])
    assert fr[1, 1] > 0.99 and fr[-1, 0] > 0.99
    assert np.all(np.diff(r["F_EA"]) > 0)


def test_undulated_fibre_nonplanar():
    """The same undulation added in x–z, in phase (planar in the diagonal plane): spatial kinematics, initial
    slope within 2 % of the tabulated 2.2919e-5, torsion energy ≤ 1e-6 of the total (exactly zero in the
    continuum); with a quarter-period phase shift torsion appears (> 1 % of the energy)."""
    r = B.run_undulated(n_steps=10, max_strain=0.2, curve=B.undulated_curve(plane="xyz", phase_z=0.0))
    assert r["effects"] == "spatial"
    assert r["initial_slope"] == pytest.approx(2.2919e-5, rel=0.02)
    assert np.array(r["fractions"])[1:, 2].max() <= 1e-6
    q = B.run_undulated(n_steps=10, max_strain=0.2, curve=B.undulated_curve(plane="xyz", phase_z=0.25))
    assert np.array(q["fractions"])[1, 2] > 0.01
