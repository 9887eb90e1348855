"""Modulus fit (isofin_fx.fit) and appendix length scales (isofin_fx.lengths): against hand-computed values,
an independent numerical minimisation, and a pure-shear curve of the model with noise added."""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import minimize_scalar

from isofin_fx.boxload import run_box_test
from isofin_fx.fit import fit_modulus, goodness_of_fit, read_curve
from isofin_fx.junctions import Undulation, build_model
from isofin_fx.lengths import bending_length, effective_bending_length, network_length_scales
from isofin_fx.network import radius_from_volume_fraction, voronoi_network
from isofin_fx.solvers import NewtonOptions


def test_goodness_of_fit_hand_computed():
    """y = (1, 2, 3, 4), ŷ = (1.1, 1.9, 3.2, 3.8): Σ(y − ŷ)² = 0.1, Σ(y − ȳ)² = 5, 1 − NMSE = 0.98 (1e-14);
    a perfect model gives 1, the constant ȳ gives 0."""
    y = np.array([1.0, 2.0, 3.0, 4.0])
    assert goodness_of_fit(y, [1.1, 1.9, 3.2, 3.8]) == pytest.approx(0.98, abs=1e-14)
    assert goodness_of_fit(y, y) == 1.0
    assert goodness_of_fit(y, np.full(4, 2.5)) == pytest.approx(0.0, abs=1e-15)


@pytest.fixture(scope="module")
def shear_curve():
    """σ/E of the model: a 12-seed network at φ = 0.75 %, pure shear (PS) to 15 % in 6 steps."""
    net = voronoi_network(12, 1)
    nm = build_model(net, radius=radius_from_volume_fraction(net, 0.0075))
    run = run_box_test(nm, "PS", 0.15, 6, progress=False, options=NewtonOptions.for_networks())
    assert run.error is None
    return run.column("strain"), run.column("sigma_z1_z_over_E")


def test_fit_recovers_modulus_from_noisy_model_curve(shear_curve, tmp_path):
    """A 'measured' curve made by the model with E = 351 MPa at 40 strains in (0.375 %, 15 %], with 2 %
    multiplicative Gaussian noise (seed 0), written to CSV (header, comment) and read back: the fitted E is
    within 1.5 % of 351 MPa (the noise's standard error here is ≈ 0.6 %), equals the minimiser of the mean
    square error found by scipy's bounded scalar search (1e-7 relative), and 1 − NMSE lies within 0.002 of
    1 − Σ(y − E_true m)² / Σ(y − ȳ)², the goodness of the true modulus; without noise E is exact (1e-12)."""
    strain, s = shear_curve
    E_true = 351e6
    e = np.linspace(0.15 / 40, 0.15, 40)
    clean = E_true * np.interp(e, strain, s)
    noisy = clean * (1 + 0.02 * np.random.default_rng(0).standard_normal(len(e)))
    path = tmp_path / "measured.csv"
    path.write_text("# fibrin gel, pure shear\nstrain,stress_Pa\n"
                    + "".join(f"{float(a)!r},{float(b)!r}\n" for a, b in zip(e, noisy)))
    e_read, y = read_curve(path)
    np.testing.assert_array_equal(e_read, e)
    fit = fit_modulus(strain, s, e_read, y)
    assert fit.n_points == 40 and fit.strain_range == (e[0], e[-1])
    assert fit.E == pytest.approx(E_true, rel=0.015)
    m = np.interp(e, strain, s)
    best = minimize_scalar(lambda E: np.mean((y - E * m) ** 2), bounds=(1e8, 1e9), method="bounded",
                           options=dict(xatol=1e-3))
    assert fit.E == pytest.approx(best.x, rel=1e-7)
    assert fit.fit == pytest.approx(1 - np.sum((y - E_true * m) ** 2) / np.sum((y - y.mean()) ** 2), abs=2e-3)
    assert fit.rmse == pytest.approx(math.sqrt(np.mean((y - fit.E * m) ** 2)), rel=1e-12)
    assert fit_modulus(strain, s, e, clean).E == pytest.approx(E_true, rel=1e-12)


def test_fit_bad_input(tmp_path):
    with pytest.raises(FileNotFoundError, match="not found"):
        read_curve(tmp_path / "missing.csv")
    cases = {"strain,stress\n0.1,1\n0.2\n": "expected two numbers", "0.1,1\nx,2\n": "expected two numbers",
             "0.1,1\n": "at least 2 points", "0.2,1\n0.1,2\n": "increase strictly", "0.1,1\n0.2,nan\n": "finite"}
    for k, (text, msg) in enumerate(cases.items()):
        (tmp_path / f"{k}.csv").write_text(text)
        with pytest.raises(ValueError, match=msg):
            read_curve(tmp_path / f"{k}.csv")
    with pytest.raises(ValueError, match="inside the model's strain range"):
        fit_modulus([0, 0.1], [0, 1e-6], [0.2, 0.3], [1.0, 2.0])
    with pytest.raises(ValueError, match="zero at every measured strain"):
        fit_modulus([0, 0.1], [0, 0], [0.05, 0.1], [1.0, 2.0])
    with pytest.raises(ValueError, match="all equal"):
        goodness_of_fit([1.0, 1.0], [1.0, 2.0])


def test_length_scales_analytic():
    """ℓ_b = r/2; ℓ*/ℓ_b = √(1 + 2C²/r²): √1251 = 35.37 for C = 0.025, r = 1e-3 (the appendix's ≈ 40),
    1 for C = 0 (1e-14)."""
    assert bending_length(1e-3) == 5e-4
    assert effective_bending_length(1e-3, 0.025) / 5e-4 == pytest.approx(math.sqrt(1251), rel=1e-14)
    np.testing.assert_allclose(effective_bending_length(2e-3, np.array([0.0, 2e-3])), [1e-3, 1e-3 * math.sqrt(3)],
                               rtol=1e-14)
    with pytest.raises(ValueError, match="radius"):
        bending_length(0.0)
    with pytest.raises(ValueError, match="amplitude"):
        effective_bending_length(1e-3, -1.0)


def test_network_length_scales():
    """On a 12-seed network at r = 1e-3: the mean fibre length is the network's (1e-14) and L̄/ℓ_b its
    ratio to 5e-4; an absolute amplitude 0.025 gives C̄ = 0.025 (1e-14) and ℓ*/ℓ_b = √1251; a relative one gives
    C̄ = 0.025 × the mean trimmed chord, computed independently as L − δ × (number of ends at junctions)
    (1e-12), and E_eff/E = 1/(1 + 2C̄²/r²)."""
    net = voronoi_network(12, 1)
    L = net.fibre_lengths
    straight = network_length_scales(build_model(net, radius=1e-3))
    assert straight["mean_fibre_length"] == pytest.approx(L.mean(), rel=1e-14)
    assert straight["mean_over_bending_length"] == pytest.approx(L.mean() / 5e-4, rel=1e-14)
    assert "mean_amplitude" not in straight
    absolute = network_length_scales(build_model(net, radius=1e-3, undulation=Undulation(0.025, relative=False)))
    assert absolute["mean_amplitude"] == pytest.approx(0.025, rel=1e-14)
    assert absolute["effective_over_bending_length"] == pytest.approx(math.sqrt(1251), rel=1e-12)
    nm = build_model(net, radius=1e-3, undulation=Undulation(0.025, relative=True))
    relative = network_length_scales(nm)
    junction = ~net.face_mask & (net.valence >= 2)
    chord = L - nm.delta * junction[net.fibres].sum(axis=1)
    C = 0.025 * chord.mean()
    assert relative["mean_amplitude"] == pytest.approx(C, rel=1e-12)
    assert relative["effective_modulus_ratio"] == pytest.approx(1 / (1 + 2 * C**2 / 1e-6), rel=1e-12)
