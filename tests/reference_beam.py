"""Independent, literal evaluator of the beam energy density of formulation.md §1.2–3.2.

It builds the rotation operators Λ and R, their ξ-derivatives and the directors exactly as written there
(matrix form, product rule), with no simplification, so that tests can compare the package's closed-form
kernel against it.  Slow, pointwise, plain numpy: for tests only.
"""
import numpy as np


def skew(v):
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def lam(u, v):
    c, d = np.cross(u, v), u @ v
    return d * np.eye(3) + skew(c) + np.outer(c, c) / (1.0 + d)


def lam_d1(u, v, u1, v1):
    c, d = np.cross(u, v), u @ v
    d1 = u1 @ v + u @ v1
    c1 = np.cross(u1, v) + np.cross(u, v1)
    return (d1 * np.eye(3) + skew(c1) - d1 / (1 + d) ** 2 * np.outer(c, c)
            + (np.outer(c, c1) + np.outer(c1, c)) / (1 + d))


def rot(v, th):
    return np.cos(th) * np.eye(3) + np.sin(th) * skew(v)


def rot_d1(v, th, v1, th1):
    return th1 * (-np.sin(th) * np.eye(3) + np.cos(th) * skew(v)) + np.sin(th) * skew(v1)


def unit_d1(a1, a11):
    n = np.linalg.norm(a1)
    return a1 / n, a11 / n - (a1 @ a11) * a1 / n**3


def patch_triad(T0):
    """D = (T0, D2, D3) with D2 seeded by the axis least aligned with T0."""
    seed = np.eye(3)[np.argmin(np.abs(T0))]
    D2 = np.cross(T0, seed)
    D2 /= np.linalg.norm(D2)
    return T0, D2, np.cross(T0, D2)


def energy_density(A1, A11, a1, a11, psi, psi1, T0, EA, EI3, EI2, GIp):
    """W per unit ξ (no quadrature weight) of formulation §3.2 with Ψ ≡ 0; returns (membrane, bending, torsion)."""
    return energy_density_rebased(A1, A11, [], a1, a11, psi, psi1, T0, EA, EI3, EI2, GIp)


def energy_density_rebased(A1, A11, stages, a1, a11, psi, psi1, T0, EA, EI3, EI2, GIp):
    """As :func:`energy_density`, with the frame rebased at each state of ``stages`` in turn (a list of
    (b1, b11, φ, φ') tuples): from each stage s on, the directors are R(t, ψ − φ_s) Λ(t_s, t) M_s D with
    M_s the full operator (and its ξ-derivative, by the product rule) of that stage's state, so the
    reference frame of Λ is the last stage's director triad.  Literal operators, no simplification."""
    _, D2, D3 = patch_triad(T0)
    T, T1 = unit_d1(A1, A11)
    Mref = lam(T0, T)
    Mref1 = lam_d1(T0, T, np.zeros(3), T1)
    Ms, Ms1, ts, ts1, ph, ph1 = Mref, Mref1, T, T1, 0.0, 0.0
    for b1, b11, phi, phi1 in list(stages) + [(a1, a11, psi, psi1)]:
        t, t1 = unit_d1(b1, b11)
        L, L1 = lam(ts, t), lam_d1(ts, t, ts1, t1)
        R, R1 = rot(t, phi - ph), rot_d1(t, phi - ph, t1, phi1 - ph1)
        Ms, Ms1 = R @ L @ Ms, R1 @ L @ Ms + R @ L1 @ Ms + R @ L @ Ms1
        ts, ts1, ph, ph1 = t, t1, phi, phi1
    M, M1 = Ms, Ms1
    nA = np.linalg.norm(A1)
    eps = 0.5 * (a1 @ a1 - A1 @ A1)
    k2 = a1 @ (M1 @ D2) - A1 @ (Mref1 @ D2)
    k3 = a1 @ (M1 @ D3) - A1 @ (Mref1 @ D3)
    ta = (M1 @ D3) @ (M @ D2) - (Mref1 @ D3) @ (Mref @ D2)
    tb = (M1 @ D2) @ (M @ D3) - (Mref1 @ D2) @ (Mref @ D3)
    return (EA * eps**2 / (2 * nA**3), (EI3 * k2**2 + EI2 * k3**2) / (2 * nA**3),
            GIp * (ta**2 + tb**2) / (4 * nA))
