"""Mixed-integration-point (MIP) tangent (Magisano, Leonetti & Garcea, CMAME 2017): the geometric stiffness
uses the stresses of the strains linearised at the previous iterate.  Same residual, same solutions; the
tangent tends to the exact one at second order as the iterate approaches the linearisation point."""
import numpy as np
import pytest

from isofin_fx.kernels import LIN, point_energy

rng = np.random.default_rng(7)
P = (1.3, 0.2, -0.1, 0.2 / 1.3, -0.1 / 1.3, 2.0, 1.3, 0.7, 0.9)  # |A1|, A2·A11, A3·A11, T'·A2, T'·A3, EA, EI3, EI2,
# GIp (already scaled)


def _eval(q, lin, mip):
    J, g, H = np.empty((12, 13)), np.zeros(8), np.zeros((8, 8))
    W = point_energy(q[:3], q[3:6], q[6], q[7], *P, 2, J, g, H, lin, mip)
    return np.array(W), g, H


def test_mip_hessian_is_exact_at_the_linearisation_point_and_tends_to_it_at_second_order():
    q1 = np.r_[1.2, 0.3, -0.2, 0.4, -0.6, 0.2, 0.7, -0.3]
    W0, g0, H0 = _eval(q1, np.zeros(LIN), False)
    lin = np.zeros(LIN)
    _, g1, H1 = _eval(q1, lin, True)  # no valid point yet: exact, and q1 is stored
    assert lin[-1] == 1.0 and np.array_equal(H1, H0) and np.array_equal(g1, g0)
    _, _, H2 = _eval(q1, lin.copy(), True)  # at the stored point the mixed stresses are k e(q1)
    np.testing.assert_allclose(H2, H0, rtol=0, atol=1e-14 * np.abs(H0).max())
    dq = rng.normal(size=8)
    diffs = []
    for h in (1e-2, 5e-3):
        W, g, H = _eval(q1 + h * dq, lin.copy(), True)
        We, ge, He = _eval(q1 + h * dq, np.zeros(LIN), False)
        assert np.array_equal(W, We) and np.array_equal(g, ge)  # energy and gradient untouched
        diffs.append(np.abs(H - He).max())
    rate = np.log2(diffs[0] / diffs[1])
    assert rate == pytest.approx(2.0, abs=0.1)  # σ_mip − σ = k (e + ∇e·Δq − e(q + Δq)) = O(Δq²)
