"""The network study's measurements (``isofin_fx.network_study``): the observed h-order of a network's
stress on a cheap case, the bootstrap standard error against a known-variance sample, and the quantities,
bias and design helpers against hand-computed values.

The cheap case: the 15-seed network of seed 2 (37 fibres, box side 0.63) at the paper's density, BIAX to 1 %
in 2 steps, no snap-through.  Its σ̄/E converges with order 2 under halving h, the same for every p:
measured 2.01 (p = 2, h = 0.05 → 0.0125), 1.98 (p = 3), 2.18 (p = 4); and the differences between two h
fall by 0.49–0.61 from p = 3 to p = 4, close to (3/4)² = 0.56.  An order 2 that does not depend on p,
with a constant ∝ 1/p², is not the fibres' own discretisation error (a force at a grip converges as
h^{2(p−1)}, ``test_convergence_rates.py``) but the junctions': each bending strip's leg is the fibre's
first control-point spacing, h/p at the Greville points (``junctions.py``), so the junction model itself
changes with h, as (h/p)².  The test asserts 2 ± 0.3.
"""
import math

import numpy as np
import pytest

from isofin_fx import network_study as ns


def test_observed_rate_exact():
    """q = q* + c h^r at h, h/2, h/4: the observed order is r (to round-off)."""
    h = np.array([0.1, 0.05, 0.025])
    q = 2.5 + 0.7 * h ** 1.7
    assert ns.observed_rate(*q) == pytest.approx(1.7, abs=1e-10)


def test_network_stress_order_two():
    """σ̄/E at 1 % biaxial strain of the cheap case (module docstring), p = 3 at h = 0.05, 0.025, 0.0125:
    no snap-through in any run (a smooth path), observed order 2 ± 0.3 (measured 1.98)."""
    rows = [ns.run_network(15, 2, 3, h, max_strain=0.01, n_steps=2, at=(0.01,))
            for h in (0.05, 0.025, 0.0125)]
    assert [r["snaps"] for r in rows] == [0, 0, 0]
    assert all(r["reached"] == pytest.approx(0.01, abs=1e-12) for r in rows)
    assert ns.observed_rate(*(r["sigma_1"] for r in rows)) == pytest.approx(2.0, abs=0.3)


def test_bootstrap_sem_known_variance():
    """M = 5000 draws of N(3, 2²): the bootstrap standard error of a mean of N = 1, 4, 16 draws is
    σ/√N = 2, 1, 0.5 within 5 % (the sample's sd has a relative error ~1/√(2M) = 1 %, the bootstrap's
    Monte-Carlo error with 8000 resamples ~0.8 %), and the spread's sem(N) is sd/√N of the same sample to round-off."""
    rng = np.random.default_rng(7)
    x = rng.normal(3.0, 2.0, size=(5000, 1))
    sp = ns.spread(x)
    for N in (1, 4, 16):
        boot = ns.bootstrap_sem(x, N, n_boot=8000, rng=np.random.default_rng(N))[0]
        assert boot == pytest.approx(2.0 / math.sqrt(N), rel=0.05)
        assert sp.sem(N)[0] == pytest.approx(x.std(ddof=1) / math.sqrt(N), rel=1e-12)
    assert sp.rel_sd[0] == pytest.approx(2.0 / 3.0, rel=0.05)


def test_bootstrap_sem_small_sample():
    """Resampling N = M = 3 of the values (1, 2, 6): the bootstrap variance of the mean is the plug-in
    variance Σ(x − x̄)²/M = 14/3 over N, 14/9: standard error √(14/9) = 1.247, within 2 % (40000
    resamples: Monte-Carlo error ~0.4 %)."""
    x = np.array([[1.0], [2.0], [6.0]])
    boot = ns.bootstrap_sem(x, 3, n_boot=40000)[0]
    assert boot == pytest.approx(math.sqrt(14.0 / 9.0), rel=0.02)


def test_quantities_of_a_path():
    """σ̄ = ε² on 31 steps to 30 %: W by the trapezoidal rule is exactly ∫ε² + (b − a) Δ² f''/12 =
    0.009 + 0.3 × 1e-4 / 6; σ̄ at 10/20/30 % is 0.01/0.04/0.09; the membrane fraction f = 2ε reaches 1/2 at
    25 %; the first snap (step 12) at 12 %, W up to it ∫ to 11 % by the same rule."""
    s = np.linspace(0.0, 0.3, 31)
    snap = np.zeros(31)
    snap[[12, 20]] = 1
    f = 2 * s
    f[0] = np.nan
    q = ns.quantities(s, s ** 2, f, snap)
    assert q["work"] == pytest.approx(0.009 + 0.3 * 1e-4 / 6, rel=1e-12)
    assert [q["sigma_10"], q["sigma_20"], q["sigma_30"]] == pytest.approx([0.01, 0.04, 0.09], rel=1e-12)
    assert [q["membrane_10"], q["membrane_30"]] == pytest.approx([0.2, 0.6], rel=1e-12)
    assert q["transition"] == pytest.approx(0.25, rel=1e-12)
    assert q["first_snap"] == pytest.approx(0.12, rel=1e-12)
    assert q["work_to_snap"] == pytest.approx(0.11 ** 3 / 3 + 0.11 * 1e-4 / 6, rel=1e-12)
    assert q["snaps"] == 2


def test_box_bias():
    """Mean 1.1 ± 0.05 against 1.0 ± 0.02: bias 0.1, standard error 1.1 √((0.05/1.1)² + 0.02²) = 0.05385."""
    b, se = ns.box_bias(1.1, 0.05, 1.0, 0.02)
    assert b == pytest.approx(0.1, rel=1e-12)
    assert se == pytest.approx(1.1 * math.sqrt((0.05 / 1.1) ** 2 + 0.02 ** 2), rel=1e-12)


def test_cheapest_design():
    """Two discretisations (1 %, 1 s; 0.1 %, 4 s at 15 seeds) and two sizes (sd 40 %, bias 20 %, 1 s; sd 10 %,
    bias 0, 8 s): 10 % needs the large box (the small one's bias is 20 %) and N with
    √(0.01² + 0.1²/N) ≤ 0.1, i.e. N = 2 (N = 1 gives 10.05 %): 2 × 8 s = 16 s; 5 % needs N = 5 (0.1/√5 =
    4.47 %, total 4.58 %), 40 s; 1 % needs the fine discretisation and 0.1/√N ≤ 0.995 %, N = 102
    (102 × 32 s), and is not reached when at most 100 networks are considered."""
    disc = {(3, 0.05): (0.01, 1.0), (5, 0.025): (0.001, 4.0)}
    size = {15: (0.4, 0.2, 1.0), 60: (0.1, 0.0, 8.0)}
    picks = ns.cheapest(ns.choices(disc, size, 15))
    assert (picks[0.1].degree, picks[0.1].n_seeds, picks[0.1].N, picks[0.1].time) == (3, 60, 2, 16.0)
    assert (picks[0.05].N, picks[0.05].time) == (5, 40.0)
    assert picks[0.05].total == pytest.approx(math.sqrt(0.01 ** 2 + 0.01 / 5), rel=1e-12)
    assert (picks[0.01].degree, picks[0.01].N, picks[0.01].time) == (5, 102, 3264.0)
    assert ns.cheapest(ns.choices(disc, size, 15, Ns=range(1, 101)))[0.01] is None


def test_bootstrap_sem_bad_input():
    """Too few or non-finite samples and a non-integer N are refused with the problem named."""
    import pytest
    with pytest.raises(ValueError, match="at least 2 finite samples"):
        ns.bootstrap_sem([[1.0]], 2)
    with pytest.raises(ValueError, match="NaN or inf"):
        ns.bootstrap_sem([[1.0], [np.nan]], 2)
    with pytest.raises(ValueError, match="N must be an integer"):
        ns.bootstrap_sem([[1.0], [2.0]], 0)
