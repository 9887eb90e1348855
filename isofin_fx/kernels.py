"""Numba kernels of the geometrically exact isogeometric Bernoulli beam (Bauer et al. 2016).

At a Gauss point the energy density depends on the element DOFs only through

    q = (a1 (3), a11 (3), ψ, ψ')        a1 = x', a11 = x'', ψ the twist, ' = d/dξ,

which are linear in the DOFs.  Written in the reference frame (T, A2, A3) of the Gauss point — y = Q a1,
m = Q a11 with Q the 3×3 matrix whose rows are T, A2, A3 — the strain measures of formulation.md §2 reduce
to closed forms (derived from the operators of formulation.md §1.2–1.4; tests check them against a literal
implementation of those operators):

    t = y/|y| = (d, t2, t3),  s = 1/(1 + d)                       (smallest rotation Λ(T, t))
    g2 = −t2 m1 + (1 − s t2²) m2 − s t2 t3 m3                      (b2·a11, b_α = Λ(T,t) A_α)
    g3 = −t3 m1 − s t2 t3 m2 + (1 − s t3²) m3
    ε  = ½(|y|² − |A1|²)                                           membrane
    κ2 = cos ψ g2 + sin ψ g3 − A2·A11,  κ3 = −sin ψ g2 + cos ψ g3 − A3·A11     bending
    τ  = ψ' − s [(t2 M3 − t3 M2)/|A1| + (t2 m3 − t3 m2)/|y|]      torsion (M = Q A11)

    W = ½ EA ε²/|A1|³ + ½ (E I3 κ2² + E I2 κ3²)/|A1|³ + ½ G Ip τ²/|A1|        (per unit ξ)

(κ here is the negative of the code's a1·a_α,1 − A1·A_α,1, which leaves W unchanged.)  With w = 1/|y|,
u = 1/(|y| + y1) (= s/|y|) and v = u w these read

    g_α = m_α − y_α k,  k = m1 w + (y2 m2 + y3 m3) v,    τ = ψ' − u (y2 M3 − y3 M2)/|A1| − v (y2 m3 − y3 m2),

rational in y and linear in m, so the gradient and Hessian of W in q follow exactly from those of the three
scalars w, u, v (hand-derived; near t = −T, |y| + y1 is formed without cancellation).  Element residuals are
exact gradients of the energy and tangents exact Jacobians.

The smallest rotation Λ(T, t) is singular at t = −T (|y| + y1 → 0): a fibre folding back on itself makes
the twist parametrisation degenerate.  :func:`rebase_frames` therefore moves the frames of Gauss points onto
the current directors (T, A2, A3 ← t, a2, a3 of a converged state; Problem.update_frames does it for all
points after each load step); the strain-free quantities (|A1|, A2·A11, A3·A11) stay those of the
reference, and the frame's own data enter through F = (T'·A2, T'·A3, twist offset, torsion offset):

    ψ → ψ − F_ψ,   τ = ψ' + F_τ − u (y2 F3 − y3 F2) − v (y2 m3 − y3 m2),

so that at the rebasing state the directors, the strains and the energy are unchanged.

Element data are grouped: all elements of a group have the same number of nodes ``nen`` and Gauss points
``ng``.  Units are those of the inputs (consistent units are the caller's business).
"""
import math

import numpy as np
import numba

_fast = dict(cache=True, nogil=True, fastmath=False)

# a Gauss point's linearisation for the mixed-integration-point tangent (point_energy's ``lin``): q (8), the
# strains e = (ε, κ2, κ3, τ) (4), the gradients of κ2, κ3, τ in q (3 × 8; ε's is (y, 0)), a validity flag
LIN = 37
NO_LIN = np.zeros((0, 0, LIN))  # element_kernel's ``lin`` when no linearisation is kept


@numba.njit(**_fast)
def point_energy(y, m, psi, psi1, nA, M2, M3, F2, F3, ka, kb2, kb3, kt, order, J, grad, hess, lin, mixed):
    """Energy density of one Gauss point in frame coordinates, with its gradient and Hessian.

    Parameters
    ----------
    y, m : (3,) a1 and a11 in the frame (T, A2, A3) of the point (the reference frame, or the frame the
        point was rebased to, see :func:`rebase_frames`).
    psi, psi1 : twist ψ relative to that frame and ψ' plus the frame's torsion offset [rad, rad per unit ξ].
    nA : |A1| of the reference; M2, M3 : A2·A11, A3·A11 of the reference (the strain-free curvatures).
    F2, F3 : T'·A2, T'·A3 of the frame (M2/nA, M3/nA for the reference frame).
    ka, kb2, kb3, kt : EA, E I3, E I2 and G Ip (already multiplied by the term switches; 0 drops a term).
    order : 0 energy only, 1 also ``grad``, 2 also ``hess``.
    J : (12, 13) work array.  grad : (8,) and hess : (8, 8) outputs, derivatives with respect to
        (y1, y2, y3, m1, m2, m3, ψ, ψ').
    lin : (LIN,) the point's linearisation, or an empty array (none kept).  At order ≥ 1 the current q,
        strains and strain gradients are stored in it (and marked valid).  ``mixed`` (order 2, with a valid
        ``lin``): the Hessian's geometric part uses the stresses k_c (e_c + ∇e_c · (q − q_lin)) of the
        strains linearised at the stored point — the previous iterate's — instead of k_c e_c(q): the
        mixed-integration-point tangent (Magisano, Leonetti & Garcea, CMAME 313, 2017).  Energy and gradient
        are unchanged; the tangent equals the Hessian up to O(|q − q_lin|²).

    Returns
    -------
    (W_membrane, W_bending, W_torsion) per unit ξ.
    """
    y0, y1, y2 = y[0], y[1], y[2]
    m0, m1, m2 = m[0], m[1], m[2]
    r2 = y1 * y1 + y2 * y2
    n2 = y0 * y0 + r2
    n = np.sqrt(n2)
    w = 1.0 / n
    # D = n + y0 = |y| (1 + d); close to t = −T use D = r2 / (n − y0), free of cancellation (formulation §1.2)
    D = n + y0 if y0 >= 0.0 else r2 / (n - y0)
    u = 1.0 / D
    v = u * w
    rho = y1 * m1 + y2 * m2
    k = m0 * w + rho * v
    gB = m1 - y1 * k
    gC = m2 - y2 * k
    sM = y1 * F3 - y2 * F2
    sm = y1 * m2 - y2 * m1
    tau = psi1 - u * sM - v * sm
    cp, sp = np.cos(psi), np.sin(psi)
    eps = 0.5 * (n2 - nA * nA)
    k2 = cp * gB + sp * gC - M2
    k3 = -sp * gB + cp * gC - M3
    Wm = 0.5 * ka * eps * eps
    Wb = 0.5 * (kb2 * k2 * k2 + kb3 * k3 * k3)
    Wt = 0.5 * kt * tau * tau
    if order == 0:
        return Wm, Wb, Wt

    # y-gradients of the jets w = 1/n, D, u = 1/D, v = u w, k (rows 3–7 of J)
    w3 = w * w * w
    gw, gD, gu, gv, gk = J[3], J[4], J[5], J[6], J[7]
    gD[0], gD[1], gD[2] = D * w, y1 * w, y2 * w
    for i in range(3):
        gw[i] = -y[i] * w3
        gu[i] = -u * u * gD[i]
    gu[0] = -v  # = −u² D w, exact
    for i in range(3):
        gv[i] = u * gw[i] + w * gu[i]
        gk[i] = m0 * gw[i] + rho * gv[i]
    gk[1] += v * m1
    gk[2] += v * m2
    # gradients of κ2, κ3, τ (8-vectors, rows 0–2 of J); g_α = m_α − y_α k
    dk2, dk3, dt = J[0], J[1], J[2]
    for i in range(3):
        gyB = -y1 * gk[i]
        gyC = -y2 * gk[i]
        if i == 1:
            gyB -= k
        elif i == 2:
            gyC -= k
        dk2[i] = cp * gyB + sp * gyC
        dk3[i] = -sp * gyB + cp * gyC
        dt[i] = -sM * gu[i] - sm * gv[i]
    dt[1] -= u * F3 + v * m2
    dt[2] += u * F2 + v * m1
    # m-gradients: ∂g_B/∂m = e_1 − y1 km, ∂g_C/∂m = e_2 − y2 km with km = ∂k/∂m = (w, y1 v, y2 v)
    gmB0, gmB1, gmB2 = -y1 * w, 1.0 - y1 * y1 * v, -y1 * y2 * v
    gmC0, gmC1, gmC2 = -y2 * w, -y1 * y2 * v, 1.0 - y2 * y2 * v
    dk2[3], dk2[4], dk2[5] = cp * gmB0 + sp * gmC0, cp * gmB1 + sp * gmC1, cp * gmB2 + sp * gmC2
    dk3[3], dk3[4], dk3[5] = -sp * gmB0 + cp * gmC0, -sp * gmB1 + cp * gmC1, -sp * gmB2 + cp * gmC2
    dt[3], dt[4], dt[5] = 0.0, y2 * v, -y1 * v
    dk2[6], dk3[6], dt[6] = k3 + M3, -(k2 + M2), 0.0
    dk2[7], dk3[7], dt[7] = 0.0, 0.0, 1.0
    fB, fC, fT = kb2 * k2, kb3 * k3, kt * tau
    for i in range(8):
        grad[i] = fB * dk2[i] + fC * dk3[i] + fT * dt[i]
    fm = ka * eps
    for i in range(3):
        grad[i] += fm * y[i]
    if lin.shape[0] > 0:
        if mixed and order == 2 and lin[36] == 1.0:
            dq = J[11]
            dq[0], dq[1], dq[2], dq[3] = y0 - lin[0], y1 - lin[1], y2 - lin[2], m0 - lin[3]
            dq[4], dq[5], dq[6], dq[7] = m1 - lin[4], m2 - lin[5], psi - lin[6], psi1 - lin[7]
            e_m = lin[8] + lin[0] * dq[0] + lin[1] * dq[1] + lin[2] * dq[2]
            e_b2, e_b3, e_t = lin[9], lin[10], lin[11]
            for i in range(8):
                e_b2 += lin[12 + i] * dq[i]
                e_b3 += lin[20 + i] * dq[i]
                e_t += lin[28 + i] * dq[i]
            fm, fB, fC, fT = ka * e_m, kb2 * e_b2, kb3 * e_b3, kt * e_t
        lin[0], lin[1], lin[2], lin[3], lin[4], lin[5], lin[6], lin[7] = y0, y1, y2, m0, m1, m2, psi, psi1
        lin[8], lin[9], lin[10], lin[11] = eps, k2, k3, tau
        for i in range(8):
            lin[12 + i] = dk2[i]
            lin[20 + i] = dk3[i]
            lin[28 + i] = dt[i]
        lin[36] = 1.0
    if order == 1:
        return Wm, Wb, Wt

    # Hessian: Σ k ∇f ∇fᵀ + σ_f H_f over f = ε, κ2, κ3, τ, σ_f = k f (fm, fB, fC, fT above, or the mixed
    # point's); upper
    # triangle, mirrored at the end
    for i in range(8):
        for j in range(i, 8):
            hess[i, j] = kb2 * dk2[i] * dk2[j] + kb3 * dk3[i] * dk3[j] + kt * dt[i] * dt[j]
    # second derivatives of g_B, g_C, τ weighted by the stresses: a2 H(g_B) + a3 H(g_C) + at H(τ)
    a2 = fB * cp - fC * sp
    a3 = fB * sp + fC * cp
    b = a2 * y1 + a3 * y2
    u2, u3 = u * u, u * u * u
    hdiag = (r2, y0 * y0 + y2 * y2, y0 * y0 + y1 * y1)  # n² − y_i², without cancellation
    ea = (0.0, a2, a3)  # a2 e_1 + a3 e_2
    rp = (0.0, m1, m2)  # ∇ρ
    sMp = (0.0, F3, -F2)  # ∇σ_M
    smp = (0.0, m2, -m1)  # ∇σ_m (y part)
    for i in range(3):
        for j in range(i, 3):
            if i == j:
                hw = (3.0 * y[i] * y[i] * w * w - 1.0) * w3
                hD = hdiag[i] * w3
            else:
                hw = 3.0 * y[i] * y[j] * w * w * w3
                hD = -y[i] * y[j] * w3
            hu = w3 if i + j == 0 else 2.0 * u3 * gD[i] * gD[j] - u2 * hD  # ∂²u/∂y0² = 1/n³ exactly
            hv = u * hw + w * hu + gu[i] * gw[j] + gw[i] * gu[j]
            hk = m0 * hw + rho * hv + gv[i] * rp[j] + rp[i] * gv[j]
            ht = (-sM * hu - (gu[i] * sMp[j] + sMp[i] * gu[j])
                  - sm * hv - (gv[i] * smp[j] + smp[i] * gv[j]))
            hess[i, j] += -b * hk - (gk[i] * ea[j] + ea[i] * gk[j]) + fT * ht + ka * y[i] * y[j]
        hess[i, i] += fm
        # mixed y–m block: ∂_i km = (∂_i w, δ_i1 v + y1 ∂_i v, δ_i2 v + y2 ∂_i v), ∂_i ∂τ/∂m = (0, ·, ·)
        q1 = y1 * gv[i] + (v if i == 1 else 0.0)
        q2 = y2 * gv[i] + (v if i == 2 else 0.0)
        hess[i, 3] += -ea[i] * w - b * gw[i]
        hess[i, 4] += -ea[i] * y1 * v - b * q1 + fT * q2
        hess[i, 5] += -ea[i] * y2 * v - b * q2 - fT * q1
    # ψ column: d/dψ ∇κ2 = ∇κ3 and d/dψ ∇κ3 = −∇κ2 (without their ψ parts)
    for i in range(6):
        hess[i, 6] += fB * dk3[i] - fC * dk2[i]
    hess[6, 6] += -fB * (k2 + M2) - fC * (k3 + M3)
    for i in range(8):
        for j in range(i + 1, 8):
            hess[j, i] = hess[i, j]
    return Wm, Wb, Wt


@numba.njit(**_fast)
def point_energy_planar(y, m, nA, kappa0, ka, kb, order, grad, hess):
    """Planar energy density: y = a1, m = a11 in global x–y components, κ = (a1 × a11)_z/|a1| − κ0.

    Equal to :func:`point_energy` on states in the plane z = 0 (the in-plane director is e_z × t), without
    its singularity at t = −T.  Outputs use the 8-slot layout of :func:`point_energy` (slots 0, 1, 3, 4).
    """
    n2 = y[0] * y[0] + y[1] * y[1]
    n = np.sqrt(n2)
    f = 1.0 / n
    cr = y[0] * m[1] - y[1] * m[0]
    eps = 0.5 * (n2 - nA * nA)
    kap = cr * f - kappa0
    Wm = 0.5 * ka * eps * eps
    Wb = 0.5 * kb * kap * kap
    if order == 0:
        return Wm, Wb, 0.0
    idx = (0, 1, 3, 4)
    dcr = (m[1], -m[0], -y[1], y[0])
    df = (-y[0] * f * f * f, -y[1] * f * f * f, 0.0, 0.0)
    dk = (f * dcr[0] + cr * df[0], f * dcr[1] + cr * df[1], f * dcr[2] + cr * df[2], f * dcr[3] + cr * df[3])
    for i in range(8):
        grad[i] = 0.0
    for i in range(4):
        grad[idx[i]] = kb * kap * dk[i]
    grad[0] += ka * eps * y[0]
    grad[1] += ka * eps * y[1]
    if order == 1:
        return Wm, Wb, 0.0
    for i in range(8):
        for j in range(8):
            hess[i, j] = 0.0
    f3, f5 = f * f * f, f * f * f * f * f
    for i in range(4):
        for j in range(4):
            # ∂²κ/∂q_i∂q_j |y| = ∂²cr/∂q_i∂q_j (±1 at y1–m2, y2–m1) f + the products below + cr ∂²f
            hk = (f if i + j == 3 and i % 3 == 0 else (-f if i + j == 3 else 0.0)) + (dcr[i] * df[j] + df[i] * dcr[j])
            if i < 2 and j < 2:
                hk += cr * (3.0 * y[i] * y[i] * f5 - f3) if i == j else cr * 3.0 * y[0] * y[1] * f5
            hess[idx[i], idx[j]] = kb * (dk[i] * dk[j] + kap * hk)
    for i in range(2):
        for j in range(2):
            hess[i, j] += ka * y[i] * y[j]
        hess[i, i] += ka * eps
    return Wm, Wb, 0.0


@numba.njit(**_fast)
def hinge_energy(xe, N1, c, EI, order, grad, hess, wg, wv, wH):
    """Energy of a straight bending strip [C, A, M] (one quadratic Bézier element) from its legs
    a = x_A − x_C, b = x_M − x_A, fold-safe:

        Π = 16 EI |a|² |b|² (1 − cos θ) Σ_g c_g/|x'_g|² = 16 EI |a × b|²/(1 + cos θ) Σ_g c_g/|x'_g|²,
        c_g = w_g/|A1_g|³   (evaluated in the second form: no cancellation at small kinks),

    which is Bauer's bending energy of the strip, Σ_g w_g ½ EI |x'_g × x''|²/(|x'_g|² |A1_g|³) with
    x' × x'' = 4 a × b, times 2/(1 + cos θ) (θ the kink between the legs): |a × b|² = |a|²|b|² sin²θ is
    replaced by 2 |a|²|b|² (1 − cos θ).  At small kinks (where strips work) it is Bauer's to the factor
    1 + θ²/4, with Bauer's dependence on the legs' stretch.  Bauer's energy falls back to zero as the
    junction folds (θ → π: the legs collinear again, x'' ∥ x'), a spurious second minimum; this one grows
    monotonically with θ (to +∞ where the fold puts x' = 0 on a Gauss point).  Isotropic (I2 = I3) and
    independent of the twist, as Bauer's is for a straight strip of an isotropic section.

    Parameters
    ----------
    xe : (3, 3) current positions of C, A, M; N1 : (ng, 3) first ξ-derivatives of the element's basis at
        the Gauss points (x'_g = N1[g] · xe); c : (ng,) w_g/|A1_g|³; EI : bending stiffness.
    order : 0 energy only, 1 also ``grad``, 2 also ``hess``; grad : (9,), hess : (9, 9) outputs,
        derivatives with respect to (x_C, x_A, x_M).
    wg : (ng, 5), wv : (36,), wH : (6, 6) work arrays (overwritten; the caller's, so that the kernel's loop
        over the strips allocates nothing).
    """
    a = xe[1] - xe[0]
    b = xe[2] - xe[1]
    p = np.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])
    q = np.sqrt(b[0] * b[0] + b[1] * b[1] + b[2] * b[2])
    d = a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
    pq = p * q
    cs = d / pq  # cos θ
    e = 1.0 + cs
    # f = |a|²|b|²(1 − cos θ) = |a × b|²/(1 + cos θ), with |a × b| from the cross product (no cancellation
    # at small kinks, where |a||b| − a·b would lose all digits)
    r0 = a[1] * b[2] - a[2] * b[1]
    r1 = a[2] * b[0] - a[0] * b[2]
    r2 = a[0] * b[1] - a[1] * b[0]
    X = r0 * r0 + r1 * r1 + r2 * r2
    f = X / e
    ng = N1.shape[0]
    x1 = wg  # columns 0–2: x'_g; 3: c_g/|x'_g|⁴ and 4: 1/|x'_g|², for the derivatives of h
    h = 0.0
    for g in range(ng):
        for k in range(3):
            x1[g, k] = N1[g, 0] * xe[0, k] + N1[g, 1] * xe[1, k] + N1[g, 2] * xe[2, k]
        n2 = x1[g, 0] ** 2 + x1[g, 1] ** 2 + x1[g, 2] ** 2
        h += c[g] / n2
        x1[g, 3] = c[g] / (n2 * n2)
        x1[g, 4] = 1.0 / n2
    W = 16.0 * EI * f * h
    if order == 0:
        return W
    # in (a, b): ∇X = 2 (b × r, r × a) (= 2 (|b|² a − d b, |a|² b − d a)); ∇c = (b/pq − c a/p², a/pq − c b/q²)
    gX, gc, gfa, gf, gh = wv[0:6], wv[6:12], wv[12:18], wv[18:27], wv[27:36]
    gX[0] = 2.0 * (b[1] * r2 - b[2] * r1)
    gX[1] = 2.0 * (b[2] * r0 - b[0] * r2)
    gX[2] = 2.0 * (b[0] * r1 - b[1] * r0)
    gX[3] = 2.0 * (r1 * a[2] - r2 * a[1])
    gX[4] = 2.0 * (r2 * a[0] - r0 * a[2])
    gX[5] = 2.0 * (r0 * a[1] - r1 * a[0])
    for i in range(3):
        gc[i] = b[i] / pq - cs * a[i] / (p * p)
        gc[3 + i] = a[i] / pq - cs * b[i] / (q * q)
    for i in range(6):  # ∇f = ∇X/e − X ∇c/e²
        gfa[i] = gX[i] / e - X * gc[i] / (e * e)
    L = ((-1.0, 0.0), (1.0, -1.0), (0.0, 1.0))  # ∂(a, b)/∂(x_C, x_A, x_M), per node
    for j in range(3):
        for i in range(3):
            gf[3 * j + i] = L[j][0] * gfa[i] + L[j][1] * gfa[3 + i]
            gh[3 * j + i] = 0.0
    for g in range(ng):
        for j in range(3):
            for i in range(3):
                gh[3 * j + i] -= 2.0 * x1[g, 3] * N1[g, j] * x1[g, i]
    for i in range(9):
        grad[i] = 16.0 * EI * (h * gf[i] + f * gh[i])
    if order == 1:
        return W
    # ∇²f = ∇²X/e − (∇X ∇cᵀ + ∇c ∇Xᵀ)/e² + X (2 ∇c ∇cᵀ/e³ − ∇²c/e²)
    H = wH
    p2, q2 = p * p, q * q
    for i in range(6):
        for k in range(6):
            H[i, k] = -(gX[i] * gc[k] + gc[i] * gX[k]) / (e * e) + 2.0 * X * gc[i] * gc[k] / (e * e * e)
    for i in range(3):
        for k in range(3):
            dik = 1.0 if i == k else 0.0
            hXaa = 2.0 * (q2 * dik - b[i] * b[k])
            hXbb = 2.0 * (p2 * dik - a[i] * a[k])
            hXab = 2.0 * (2.0 * a[i] * b[k] - b[i] * a[k] - d * dik)
            hcaa = -(b[i] * a[k] + a[i] * b[k]) / (p2 * pq) + 3.0 * cs * a[i] * a[k] / (p2 * p2) - cs * dik / p2
            hcbb = -(a[i] * b[k] + b[i] * a[k]) / (q2 * pq) + 3.0 * cs * b[i] * b[k] / (q2 * q2) - cs * dik / q2
            hcab = dik / pq - b[i] * b[k] / (pq * q2) - a[i] * a[k] / (pq * p2) + cs * a[i] * b[k] / (p2 * q2)
            H[i, k] += hXaa / e - X * hcaa / (e * e)
            H[3 + i, 3 + k] += hXbb / e - X * hcbb / (e * e)
            H[i, 3 + k] += hXab / e - X * hcab / (e * e)
    for i in range(3):
        for k in range(3):
            H[3 + k, i] = H[i, 3 + k]
    for j in range(3):
        for l in range(3):
            for i in range(3):
                for m in range(3):
                    Hf = (L[j][0] * (L[l][0] * H[i, m] + L[l][1] * H[i, 3 + m])
                          + L[j][1] * (L[l][0] * H[3 + i, m] + L[l][1] * H[3 + i, 3 + m]))
                    Hh = 0.0  # ∇²h: Σ_g c_g N1_j N1_l (8 x' x'ᵀ/|x'|⁶ − 2 I/|x'|⁴)
                    for g in range(ng):
                        Hh += x1[g, 3] * N1[g, j] * N1[g, l] * (8.0 * x1[g, i] * x1[g, m] * x1[g, 4]
                                                                - (2.0 if i == m else 0.0))
                    hess[3 * j + i, 3 * l + m] = 16.0 * EI * (h * Hf + gf[3 * j + i] * gh[3 * l + m]
                                                              + gh[3 * j + i] * gf[3 * l + m] + f * Hh)
    return W


@numba.njit(parallel=True, **_fast)
def element_kernel(X, U, cells, sign, R, wq, Q, nA, Mr, F, coef, hinge, comps, order, Ke, Fe, En, lin, mixed):
    """Residuals, tangents and energies of all elements of one group.

    Parameters
    ----------
    X : (n_nodes, 3) reference control points; U : (n_nodes, 4) nodal (u_x, u_y, u_z, θ).
    cells : (n_el, nen) node indices; sign : (n_el, nen) twist sign of each patch–node incidence (±1).
    R : (n_el, ng, 3, nen) rational basis, 1st and 2nd ξ-derivatives at the Gauss points.
    wq : (n_el, ng) quadrature weight × span length (integration in ξ).
    Q : (n_el, ng, 3, 3) frame rows (T, A2, A3) (the reference frame unless rebased); nA : (n_el, ng)
        |A1|; Mr : (n_el, ng, 2) A2·A11 and A3·A11 of the reference.
    F : (n_el, ng, 4) frame data: T'·A2, T'·A3 of the frame, its twist offset and torsion offset (ψ enters
        as ψ − F[2], ψ' as ψ' + F[3]); (M2/nA, M3/nA, 0, 0) for the reference frame (see :func:`rebase_frames`).
    coef : (n_el, 4) EA, E I3, E I2, G Ip per element (0 switches a term off).
    hinge : (n_el,) bool, the elements that are straight bending strips, evaluated by :func:`hinge_energy`
        (with EI = ½(E I3 + E I2) from ``coef``).
    comps : (bs,) active nodal components among 0, 1, 2 (translations) and 3 (twist).
    order : 0 energies, 1 + residual Fe, 2 + tangent Ke.
    Ke : (n_el, bs·nen, bs·nen), Fe : (n_el, bs·nen), En : (n_el, 3) outputs (overwritten), nodal DOF
        ordering (node-major: node j, component c at j·bs + c).
    lin : (n_el, ng, LIN) the Gauss points' linearisations, kept at order ≥ 1 and, with ``mixed``, used for
        the mixed-integration-point tangent (spatial kernel only; :func:`point_energy`); :data:`NO_LIN`
        keeps none.

    Notes
    -----
    The DOFs enter q = (a1, a11, ψ, ψ') through one basis function each: column j·bs + c of B = ∂q/∂u has
    two non-zeros, R'_j, R''_j in rows (c, 3 + c) for a translation and ±(R_j, R'_j) in rows (6, 7) for the
    twist, so Bᵀ H B costs two multiply–adds per entry of H B and of Ke (upper triangle, mirrored).
    """
    n_el, ng, _, nen = R.shape
    bs = comps.shape[0]
    nd = bs * nen
    twist = False
    r0 = np.empty(bs, dtype=np.int64)  # rows of q hit by component c (through R' / R and R'' / R')
    r1 = np.empty(bs, dtype=np.int64)
    for c in range(bs):
        if comps[c] == 3:
            twist = True
            r0[c], r1[c] = 6, 7
        else:
            r0[c], r1[c] = comps[c], 3 + comps[c]
    planar = bs == 2  # components (u_x, u_y): planar kernel in global coordinates
    keep = lin.shape[0] > 0
    n_chunks = (n_el + 15) // 16  # chunks of ~16 elements share one set of work arrays
    for ch in numba.prange(n_chunks):
        # work arrays, one set per chunk of elements
        J = np.empty((12, 13))
        y = np.empty(3)
        m = np.empty(3)
        gl = np.zeros(8)
        Hl = np.zeros((8, 8))
        gg = np.empty(8)
        HR = np.empty((8, 8))
        HG = np.empty((8, 8))
        HB = np.empty((8, nd))
        c0 = np.empty(nd)
        c1 = np.empty(nd)
        xe = np.empty((nen, 3))
        th = np.zeros(nen)
        gh = np.empty(9)
        Hh = np.empty((9, 9))
        cg = np.empty(ng)
        wg = np.empty((ng, 5))  # hinge_energy's work arrays
        wv = np.empty(36)
        wH = np.empty((6, 6))
        none = np.empty(0)
        for e in range(ch * n_el // n_chunks, (ch + 1) * n_el // n_chunks):
            for j in range(nen):
                node = cells[e, j]
                for k in range(3):
                    xe[j, k] = X[node, k] + U[node, k]
                if twist:
                    th[j] = sign[e, j] * U[node, 3]
            if order >= 1:
                for i in range(nd):
                    Fe[e, i] = 0.0
            if order >= 2:
                for i in range(nd):
                    for k in range(nd):
                        Ke[e, i, k] = 0.0
            En[e, 0] = 0.0
            En[e, 1] = 0.0
            En[e, 2] = 0.0
            if hinge[e]:  # a straight strip: its fold-safe energy, on the translations only
                for g in range(ng):
                    cg[g] = wq[e, g] / nA[e, g] ** 3
                En[e, 1] = hinge_energy(xe, R[e, :, 1], cg, 0.5 * (coef[e, 1] + coef[e, 2]), order, gh, Hh,
                                         wg, wv, wH)
                for j in range(nen):
                    for c in range(bs):
                        if comps[c] == 3:
                            continue
                        ri = j * bs + c
                        if order >= 1:
                            Fe[e, ri] = gh[3 * j + comps[c]]
                        if order >= 2:
                            for l in range(nen):
                                for d in range(bs):
                                    if comps[d] != 3:
                                        Ke[e, ri, l * bs + d] = Hh[3 * j + comps[c], 3 * l + comps[d]]
                continue
            for g in range(ng):
                N0, N1, N2 = R[e, g, 0], R[e, g, 1], R[e, g, 2]
                a1x = a1y = a1z = 0.0
                a11x = a11y = a11z = 0.0
                psi = 0.0
                psi1 = 0.0
                for j in range(nen):
                    a1x += N1[j] * xe[j, 0]
                    a1y += N1[j] * xe[j, 1]
                    a1z += N1[j] * xe[j, 2]
                    a11x += N2[j] * xe[j, 0]
                    a11y += N2[j] * xe[j, 1]
                    a11z += N2[j] * xe[j, 2]
                    psi += N0[j] * th[j]
                    psi1 += N1[j] * th[j]
                w = wq[e, g]
                inA = 1.0 / nA[e, g]
                inA3 = inA * inA * inA
                Qg = Q[e, g]
                if planar:
                    # κ0 = (T × A11)·e_z = M2 (A3·e_z) − M3 (A2·e_z); in-plane bending stiffness by the director
                    # that lies in the plane
                    k0 = Mr[e, g, 0] * Qg[2, 2] - Mr[e, g, 1] * Qg[1, 2]
                    kb = coef[e, 1] * Qg[2, 2] ** 2 + coef[e, 2] * Qg[1, 2] ** 2
                    y[0], y[1], y[2] = a1x, a1y, a1z
                    m[0], m[1], m[2] = a11x, a11y, a11z
                    Wm, Wb, Wt = point_energy_planar(y, m, nA[e, g], k0, coef[e, 0] * inA3, kb * inA3,
                                                     order, gl, Hl)
                else:
                    for i in range(3):
                        y[i] = Qg[i, 0] * a1x + Qg[i, 1] * a1y + Qg[i, 2] * a1z
                        m[i] = Qg[i, 0] * a11x + Qg[i, 1] * a11y + Qg[i, 2] * a11z
                    Wm, Wb, Wt = point_energy(y, m, psi - F[e, g, 2], psi1 + F[e, g, 3], nA[e, g], Mr[e, g, 0],
                                              Mr[e, g, 1], F[e, g, 0], F[e, g, 1], coef[e, 0] * inA3,
                                              coef[e, 1] * inA3, coef[e, 2] * inA3, coef[e, 3] * inA, order, J,
                                              gl, Hl, lin[e, g] if keep else none, mixed)
                En[e, 0] += w * Wm
                En[e, 1] += w * Wb
                En[e, 2] += w * Wt
                if order == 0:
                    continue
                # back to global components: ∂/∂a1 = Qᵀ ∂/∂y, ∂/∂a11 = Qᵀ ∂/∂m (planar: already global)
                if planar:
                    for i in range(8):
                        gg[i] = w * gl[i]
                else:
                    for i in range(3):
                        gg[i] = w * (Qg[0, i] * gl[0] + Qg[1, i] * gl[1] + Qg[2, i] * gl[2])
                        gg[3 + i] = w * (Qg[0, i] * gl[3] + Qg[1, i] * gl[4] + Qg[2, i] * gl[5])
                    gg[6] = w * gl[6]
                    gg[7] = w * gl[7]
                # B columns: coefficients (c0, c1) on the rows (r0, r1) of each element DOF
                for j in range(nen):
                    for c in range(bs):
                        col = j * bs + c
                        if r0[c] == 6:
                            c0[col] = sign[e, j] * N0[j]
                            c1[col] = sign[e, j] * N1[j]
                        else:
                            c0[col] = N1[j]
                            c1[col] = N2[j]
                        Fe[e, col] += c0[col] * gg[r0[c]] + c1[col] * gg[r1[c]]
                if order < 2:
                    continue
                # HG = w Tᵀ Hl T with T = diag(Q, Q, 1, 1) (planar: T = I); HR = Hl T
                if planar:
                    for i in range(8):
                        for k in range(8):
                            HG[i, k] = w * Hl[i, k]
                else:
                    for i in range(8):
                        for k in range(3):
                            HR[i, k] = Hl[i, 0] * Qg[0, k] + Hl[i, 1] * Qg[1, k] + Hl[i, 2] * Qg[2, k]
                            HR[i, 3 + k] = Hl[i, 3] * Qg[0, k] + Hl[i, 4] * Qg[1, k] + Hl[i, 5] * Qg[2, k]
                        HR[i, 6] = Hl[i, 6]
                        HR[i, 7] = Hl[i, 7]
                    for i in range(3):
                        for k in range(8):
                            HG[i, k] = w * (Qg[0, i] * HR[0, k] + Qg[1, i] * HR[1, k] + Qg[2, i] * HR[2, k])
                            HG[3 + i, k] = w * (Qg[0, i] * HR[3, k] + Qg[1, i] * HR[4, k] + Qg[2, i] * HR[5, k])
                    for k in range(8):
                        HG[6, k] = w * HR[6, k]
                        HG[7, k] = w * HR[7, k]
                # HB = HG B (HG symmetric: rows of HG are its columns), then Ke += Bᵀ HB (upper triangle)
                for j in range(nen):
                    for c in range(bs):
                        col = j * bs + c
                        a, b_ = c0[col], c1[col]
                        ra, rb = r0[c], r1[c]
                        for i in range(8):
                            HB[i, col] = a * HG[ra, i] + b_ * HG[rb, i]
                for ri in range(nd):
                    cc = ri % bs
                    ra, rb = r0[cc], r1[cc]
                    a, b_ = c0[ri], c1[ri]
                    col = ri  # a while loop: numba's nested range loops compile to slower code here
                    while col < nd:
                        Ke[e, ri, col] += a * HB[ra, col] + b_ * HB[rb, col]
                        col += 1
            if order >= 2:
                for ri in range(nd):
                    for col in range(ri + 1, nd):
                        Ke[e, col, ri] = Ke[e, ri, col]


@numba.njit(parallel=True, **_fast)
def centreline_extremes(X, U, cells, R, Q, nA, skip, stretch, cosine):
    """The smallest centreline stretch |x'|/|A1| and the smallest cosine T·t between the frame's tangent T and
    the current tangent t = x'/|x'| over the Gauss points of each element.

    X : (n_nodes, 3) reference control points; U : (n_nodes, 4) nodal state (the translations are used);
    cells : (n_el, nen); R : (n_el, ng, 3, nen) basis and ξ-derivatives; Q : (n_el, ng, 3, 3) frame rows
    (T, A2, A3); nA : (n_el, ng) |A1|; skip : (n_el,) bool, elements left out (their entries are inf).
    stretch, cosine : (n_el,) outputs, filled in place (cosine −1 where x' = 0)."""
    for e in numba.prange(cells.shape[0]):
        lo = np.inf
        co = np.inf
        if not skip[e]:
            for g in range(R.shape[1]):
                a0 = a1 = a2 = 0.0
                for j in range(cells.shape[1]):
                    n, r = cells[e, j], R[e, g, 1, j]
                    a0 += r * (X[n, 0] + U[n, 0])
                    a1 += r * (X[n, 1] + U[n, 1])
                    a2 += r * (X[n, 2] + U[n, 2])
                na = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
                lo = min(lo, na / nA[e, g])
                dot = Q[e, g, 0, 0] * a0 + Q[e, g, 0, 1] * a1 + Q[e, g, 0, 2] * a2
                co = min(co, dot / na if na > 0.0 else -1.0)  # x' = 0: no direction, the worst case
        stretch[e] = lo
        cosine[e] = co


@numba.njit(**_fast)
def _rebase_point(Q, F, a1, a11, psi, psi1, threshold):
    """Rebase the frame (Q (3, 3), F (4,), in place) of one Gauss point at its current x' = a1, x'' = a11,
    ψ, ψ' (interpolated nodal values, before the offsets of F) if its tangent has turned past ``threshold``
    (cosine) from the frame's.  Returns 1 if rebased, 0 if not, −1 if the tangent reversed exactly (t = −T,
    where the frame cannot be rebased)."""
    y0 = Q[0, 0] * a1[0] + Q[0, 1] * a1[1] + Q[0, 2] * a1[2]
    y1 = Q[1, 0] * a1[0] + Q[1, 1] * a1[1] + Q[1, 2] * a1[2]
    y2 = Q[2, 0] * a1[0] + Q[2, 1] * a1[1] + Q[2, 2] * a1[2]
    r2 = y1 * y1 + y2 * y2
    n = math.sqrt(y0 * y0 + r2)
    if not y0 < threshold * n:
        return 0
    D = n + y0 if y0 >= 0.0 else r2 / max(n - y0, 1e-300)  # |y| (1 + T·t), without cancellation
    if D <= 1e-14 * n:
        return -1
    m1 = Q[1, 0] * a11[0] + Q[1, 1] * a11[1] + Q[1, 2] * a11[2]
    m2 = Q[2, 0] * a11[0] + Q[2, 1] * a11[1] + Q[2, 2] * a11[2]
    u, v = 1.0 / D, 1.0 / (D * n)
    t2, t3, s = y1 / n, y2 / n, n / D
    # Λ(T, t) A2 and Λ(T, t) A3 in frame coordinates (columns of Λ(e1, t)), then the twist about t
    dpsi = psi - F[2]
    c, sn = math.cos(dpsi), math.sin(dpsi)
    b2 = (-t2, 1.0 - s * t2 * t2, -s * t2 * t3)
    b3 = (-t3, -s * t2 * t3, 1.0 - s * t3 * t3)
    w2 = (c * b2[0] + sn * b3[0], c * b2[1] + sn * b3[1], c * b2[2] + sn * b3[2])
    w3 = (-sn * b2[0] + c * b3[0], -sn * b2[1] + c * b3[1], -sn * b2[2] + c * b3[2])
    tau = psi1 + F[3] - u * (y1 * F[1] - y2 * F[0]) - v * (y1 * m2 - y2 * m1)
    na1 = math.sqrt(a1[0] * a1[0] + a1[1] * a1[1] + a1[2] * a1[2])
    a2 = (Q[0, 0] * w2[0] + Q[1, 0] * w2[1] + Q[2, 0] * w2[2], Q[0, 1] * w2[0] + Q[1, 1] * w2[1] + Q[2, 1] * w2[2],
          Q[0, 2] * w2[0] + Q[1, 2] * w2[1] + Q[2, 2] * w2[2])
    a3 = (Q[0, 0] * w3[0] + Q[1, 0] * w3[1] + Q[2, 0] * w3[2], Q[0, 1] * w3[0] + Q[1, 1] * w3[1] + Q[2, 1] * w3[2],
          Q[0, 2] * w3[0] + Q[1, 2] * w3[1] + Q[2, 2] * w3[2])
    F[0] = (a11[0] * a2[0] + a11[1] * a2[1] + a11[2] * a2[2]) / na1
    F[1] = (a11[0] * a3[0] + a11[1] * a3[1] + a11[2] * a3[2]) / na1
    F[2] = psi
    F[3] = tau - psi1
    for i in range(3):
        Q[0, i] = a1[i] / na1
        Q[1, i] = a2[i]
        Q[2, i] = a3[i]
    return 1


@numba.njit(parallel=True, **_fast)
def rebase_frames(X, U, cells, sign, R, skip, Q, F, threshold, count):
    """Rebase the frames of the Gauss points whose tangent has turned past ``threshold`` from the frame's.

    Parameters
    ----------
    X, U, cells, sign, R : as in :func:`element_kernel`; skip : (n_el,) bool, elements left alone (straight
        strips have no frame).
    Q : (n_el, ng, 3, 3) frame rows (T, A2, A3) and F : (n_el, ng, 4) frame data of :func:`element_kernel`,
        updated in place at the selected points.
    threshold : rebase where the cosine T·t between the frame's and the current tangent is below it.
    count : (n_el,) int64 output: the number of rebased points of each element, −1 where a tangent reversed
        exactly (t = −T; other points may have been rebased already: :meth:`Problem.update_frames` then puts
        every frame back and raises).

    At a selected point the new frame is the current director triad (t, a2, a3), a_α = R(t, ψ − F_ψ)
    Λ(T, t) A_α; F becomes (t'·a2, t'·a3, ψ, τ − ψ'), with τ the current torsional strain, so that the
    kernel's directors, strains and energy at this state are unchanged (to round-off).
    """
    n_el, ng, _, nen = R.shape
    for e in numba.prange(n_el):
        count[e] = 0
        if skip[e]:
            continue
        a1 = np.empty(3)
        a11 = np.empty(3)
        for g in range(ng):
            a1[:] = 0.0
            a11[:] = 0.0
            psi = psi1 = 0.0
            for j in range(nen):
                node = cells[e, j]
                for k in range(3):
                    x = X[node, k] + U[node, k]
                    a1[k] += R[e, g, 1, j] * x
                    a11[k] += R[e, g, 2, j] * x
                th = sign[e, j] * U[node, 3]
                psi += R[e, g, 0, j] * th
                psi1 += R[e, g, 1, j] * th
            r = _rebase_point(Q[e, g], F[e, g], a1, a11, psi, psi1, threshold)
            if r < 0:
                count[e] = -1
                break
            count[e] += r
