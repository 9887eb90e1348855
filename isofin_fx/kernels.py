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

(κ here is the negative of the code's a1·a_α,1 − A1·A_α,1, which leaves W unchanged.)  The gradient and
Hessian of W in q are exact (hand-derived, chain rule through 3-variable jets in y), so element residuals
are exact gradients of the energy and tangents exact Jacobians.

Element data are grouped: all elements of a group have the same number of nodes ``nen`` and Gauss points
``ng``.  Units are those of the inputs (consistent units are the caller's business).
"""
import numpy as np
import numba

_fast = dict(cache=True, nogil=True, fastmath=False)

# rows of the jet work array: value, gradient (3), Hessian (3×3 row-major) with respect to y
_T1, _T2, _T3, _S, _ST2, _ST3, _P22, _P33, _P23, _W2, _W3, _IN = range(12)
# layout of a Gauss point's linearisation (mixed-integration-point tangent, see point_energy): q (8),
# strains (4), strain gradients (4 × 8), validity flag
LIN = 45
_LIN_OK = 44
NO_LIN = np.zeros((1, 1, LIN))  # the ``lin`` argument of element_kernel when mip is off


@numba.njit(inline="always", **_fast)
def _jet_mul(J, out, a, b, scale):
    """J[out] = scale * J[a] * J[b] (value, gradient, Hessian)."""
    va, vb = J[a, 0], J[b, 0]
    J[out, 0] = scale * va * vb
    for i in range(3):
        J[out, 1 + i] = scale * (va * J[b, 1 + i] + vb * J[a, 1 + i])
    for i in range(3):
        for k in range(3):
            J[out, 4 + 3 * i + k] = scale * (va * J[b, 4 + 3 * i + k] + vb * J[a, 4 + 3 * i + k]
                                             + J[a, 1 + i] * J[b, 1 + k] + J[b, 1 + i] * J[a, 1 + k])


@numba.njit(**_fast)
def point_energy(y, m, psi, psi1, nA, M2, M3, ka, kb2, kb3, kt, order, J, grad, hess, lin, mip):
    """Energy density of one Gauss point in frame coordinates, with its gradient and Hessian.

    Parameters
    ----------
    y, m : (3,) a1 and a11 in the reference frame (T, A2, A3) of the point.
    psi, psi1 : twist ψ and its ξ-derivative ψ' [rad, rad per unit ξ].
    nA : |A1| of the reference; M2, M3 : A2·A11, A3·A11 of the reference.
    ka, kb2, kb3, kt : EA, E I3, E I2 and G Ip (already multiplied by the term switches; 0 drops a term).
    order : 0 energy only, 1 also ``grad``, 2 also ``hess``.
    J : (12, 13) work array.  grad : (8,) and hess : (8, 8) outputs, derivatives with respect to
        (y1, y2, y3, m1, m2, m3, ψ, ψ').
    lin : (LIN,) linearisation point of the mixed-integration-point tangent, used and updated when
        ``mip`` and order ≥ 1: q = (y, m, ψ, ψ'), the strains e = (ε, κ2, κ3, τ) and their gradients in q,
        and a validity flag.  With a valid point, the Hessian's geometric part uses the stresses
        k_c (e_c + ∇e_c · (q − q_lin)) — the stresses of the strains linearised at the previous iterate
        (Magisano, Leonetti & Garcea, CMAME 2017) — instead of k_c e_c(q): a modified tangent with the
        same residual and the same solutions, which converges in far fewer iterations for slender beams
        (EA/EI ≫ 1).  Then the current q, e, ∇e are stored.  ``mip`` = 0 leaves ``lin`` untouched.

    Returns
    -------
    (W_membrane, W_bending, W_torsion) per unit ξ.
    """
    n2 = y[0] * y[0] + y[1] * y[1] + y[2] * y[2]
    n = np.sqrt(n2)
    inv = 1.0 / n
    t = (y[0] * inv, y[1] * inv, y[2] * inv)
    # t_i and its derivatives: dt_i/dy_j = (δij − t_i t_j)/n, d²t_i = −(δik t_j + δjk t_i + δij t_k − 3 t_i t_j t_k)/n²
    for i in range(3):
        r = _T1 + i
        J[r, 0] = t[i]
        for j in range(3):
            J[r, 1 + j] = ((1.0 if i == j else 0.0) - t[i] * t[j]) * inv
            for k in range(3):
                J[r, 4 + 3 * j + k] = -((t[j] if i == k else 0.0) + (t[i] if j == k else 0.0)
                                        + (t[k] if i == j else 0.0) - 3.0 * t[i] * t[j] * t[k]) * inv * inv
    d = t[0]
    if d >= 0.0:
        s = 1.0 / (1.0 + d)
        J[_S, 0] = s
        for j in range(3):
            J[_S, 1 + j] = -s * s * J[_T1, 1 + j]
            for k in range(3):
                J[_S, 4 + 3 * j + k] = (2.0 * s * s * s * J[_T1, 1 + j] * J[_T1, 1 + k]
                                        - s * s * J[_T1, 4 + 3 * j + k])
    else:
        # close to t = −T, 1 + d and its derivatives cancel catastrophically; use the identity
        # s = (1 − d)/(t2² + t3²), whose factors have accurate derivatives (guard of formulation §1.2)
        r2 = t[1] * t[1] + t[2] * t[2]
        ir = 1.0 / r2
        dr = np.empty(3)
        for j in range(3):
            dr[j] = 2.0 * (t[1] * J[_T2, 1 + j] + t[2] * J[_T3, 1 + j])
        q = 1.0 - d
        J[_S, 0] = q * ir
        for j in range(3):
            J[_S, 1 + j] = -J[_T1, 1 + j] * ir - q * dr[j] * ir * ir
        for j in range(3):
            for k in range(3):
                h = 4 + 3 * j + k
                hr = 2.0 * (J[_T2, 1 + j] * J[_T2, 1 + k] + J[_T3, 1 + j] * J[_T3, 1 + k]
                            + t[1] * J[_T2, h] + t[2] * J[_T3, h])
                J[_S, h] = (-J[_T1, h] * ir + (J[_T1, 1 + j] * dr[k] + J[_T1, 1 + k] * dr[j]) * ir * ir
                            + q * (2.0 * dr[j] * dr[k] * ir * ir * ir - hr * ir * ir))
    J[_IN, 0] = inv
    for j in range(3):
        J[_IN, 1 + j] = -t[j] * inv * inv
        for k in range(3):
            J[_IN, 4 + 3 * j + k] = (3.0 * t[j] * t[k] - (1.0 if j == k else 0.0)) * inv * inv * inv
    _jet_mul(J, _ST2, _S, _T2, 1.0)
    _jet_mul(J, _ST3, _S, _T3, 1.0)
    _jet_mul(J, _P22, _ST2, _T2, -1.0)
    J[_P22, 0] += 1.0
    _jet_mul(J, _P33, _ST3, _T3, -1.0)
    J[_P33, 0] += 1.0
    _jet_mul(J, _P23, _ST2, _T3, -1.0)
    _jet_mul(J, _W2, _ST2, _IN, 1.0)
    _jet_mul(J, _W3, _ST3, _IN, 1.0)

    m1, m2, m3 = m[0], m[1], m[2]
    # g2 = Σ F2j m_j with F2 = (−t2, P22, P23); g3 with F3 = (−t3, P23, P33)
    g2 = -J[_T2, 0] * m1 + J[_P22, 0] * m2 + J[_P23, 0] * m3
    g3 = -J[_T3, 0] * m1 + J[_P23, 0] * m2 + J[_P33, 0] * m3
    cp, sp = np.cos(psi), np.sin(psi)
    eps = 0.5 * (n2 - nA * nA)
    k2 = cp * g2 + sp * g3 - M2
    k3 = -sp * g2 + cp * g3 - M3
    U = (J[_ST2, 0] * M3 - J[_ST3, 0] * M2) / nA
    tau = psi1 - U - J[_W2, 0] * m3 + J[_W3, 0] * m2
    Wm = 0.5 * ka * eps * eps
    Wb = 0.5 * (kb2 * k2 * k2 + kb3 * k3 * k3)
    Wt = 0.5 * kt * tau * tau
    if order == 0:
        return Wm, Wb, Wt

    # gradients of g2, g3, τ (8-vectors; g has no ψ part)
    dg2 = np.zeros(8)
    dg3 = np.zeros(8)
    dtau = np.zeros(8)
    for j in range(3):
        dg2[j] = -J[_T2, 1 + j] * m1 + J[_P22, 1 + j] * m2 + J[_P23, 1 + j] * m3
        dg3[j] = -J[_T3, 1 + j] * m1 + J[_P23, 1 + j] * m2 + J[_P33, 1 + j] * m3
        dtau[j] = (-(J[_ST2, 1 + j] * M3 - J[_ST3, 1 + j] * M2) / nA
                   - J[_W2, 1 + j] * m3 + J[_W3, 1 + j] * m2)
    dg2[3], dg2[4], dg2[5] = -J[_T2, 0], J[_P22, 0], J[_P23, 0]
    dg3[3], dg3[4], dg3[5] = -J[_T3, 0], J[_P23, 0], J[_P33, 0]
    dtau[4], dtau[5], dtau[7] = J[_W3, 0], -J[_W2, 0], 1.0
    dk2 = cp * dg2 + sp * dg3
    dk2[6] = k3 + M3
    dk3 = -sp * dg2 + cp * dg3
    dk3[6] = -(k2 + M2)
    for i in range(8):
        grad[i] = kb2 * k2 * dk2[i] + kb3 * k3 * dk3[i] + kt * tau * dtau[i]
    for i in range(3):
        grad[i] += ka * eps * y[i]
    # stresses of the Hessian's geometric part: k_c e_c, or those of the mixed integration point
    sN, s2, s3, st = ka * eps, kb2 * k2, kb3 * k3, kt * tau
    if mip:
        if order == 2 and lin[_LIN_OK] == 1.0:
            ql = (y[0], y[1], y[2], m1, m2, m3, psi, psi1)
            el = np.zeros(4)
            for c in range(4):
                el[c] = lin[8 + c]
                for i in range(8):
                    el[c] += lin[12 + 8 * c + i] * (ql[i] - lin[i])
            sN, s2, s3, st = ka * el[0], kb2 * el[1], kb3 * el[2], kt * el[3]
        lin[0], lin[1], lin[2], lin[3], lin[4], lin[5], lin[6], lin[7] = y[0], y[1], y[2], m1, m2, m3, psi, psi1
        lin[8], lin[9], lin[10], lin[11] = eps, k2, k3, tau
        for i in range(8):
            lin[12 + i] = y[i] if i < 3 else 0.0
            lin[20 + i] = dk2[i]
            lin[28 + i] = dk3[i]
            lin[36 + i] = dtau[i]
        lin[_LIN_OK] = 1.0
    if order == 1:
        return Wm, Wb, Wt

    # Hessian: Σ k f ∇f ∇fᵀ + σ_f H_f over f = ε, κ2, κ3, τ (σ_f = k f, or the mixed point's stress)
    for i in range(8):
        for j in range(8):
            hess[i, j] = kb2 * dk2[i] * dk2[j] + kb3 * dk3[i] * dk3[j] + kt * dtau[i] * dtau[j]
    for i in range(3):
        for j in range(3):
            hess[i, j] += ka * y[i] * y[j]
        hess[i, i] += sN
    # second derivatives of g2, g3 (yy and ym blocks) weighted by the bending stresses
    a2 = s2 * cp - s3 * sp
    a3 = s2 * sp + s3 * cp
    at = st
    for i in range(3):
        for j in range(3):
            h = 4 + 3 * i + j
            hess[i, j] += (a2 * (-J[_T2, h] * m1 + J[_P22, h] * m2 + J[_P23, h] * m3)
                           + a3 * (-J[_T3, h] * m1 + J[_P23, h] * m2 + J[_P33, h] * m3)
                           + at * (-(J[_ST2, h] * M3 - J[_ST3, h] * M2) / nA
                                   - J[_W2, h] * m3 + J[_W3, h] * m2))
        c1 = a2 * -J[_T2, 1 + i] + a3 * -J[_T3, 1 + i]
        c2 = a2 * J[_P22, 1 + i] + a3 * J[_P23, 1 + i] + at * J[_W3, 1 + i]
        c3 = a2 * J[_P23, 1 + i] + a3 * J[_P33, 1 + i] - at * J[_W2, 1 + i]
        hess[i, 3] += c1
        hess[3, i] += c1
        hess[i, 4] += c2
        hess[4, i] += c2
        hess[i, 5] += c3
        hess[5, i] += c3
    # ψ row: d/dψ of ∇κ2 = −sin ψ ∇g2 + cos ψ ∇g3 (= ∇κ3 without its ψ part), d/dψ ∇κ3 = −∇κ2 (likewise)
    for i in range(6):
        v = s2 * dk3[i] - s3 * dk2[i]
        hess[i, 6] += v
        hess[6, i] += v
    hess[6, 6] += -s2 * (k2 + M2) - s3 * (k3 + M3)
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
    dk = np.empty(4)
    for i in range(4):
        dk[i] = f * dcr[i] + cr * df[i]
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
    Hk = np.zeros((4, 4))
    Hk[0, 3] = Hk[3, 0] = f  # ∂²cr/∂y1∂m2 = 1
    Hk[1, 2] = Hk[2, 1] = -f  # ∂²cr/∂y2∂m1 = −1
    for i in range(4):
        for j in range(4):
            Hk[i, j] += dcr[i] * df[j] + df[i] * dcr[j]
    f5 = f * f * f * f * f
    Hk[0, 0] += cr * (3.0 * y[0] * y[0] * f5 - f * f * f)
    Hk[1, 1] += cr * (3.0 * y[1] * y[1] * f5 - f * f * f)
    Hk[0, 1] += cr * 3.0 * y[0] * y[1] * f5
    Hk[1, 0] += cr * 3.0 * y[0] * y[1] * f5
    for i in range(4):
        for j in range(4):
            hess[idx[i], idx[j]] = kb * (dk[i] * dk[j] + kap * Hk[i, j])
    for i in range(2):
        for j in range(2):
            hess[i, j] += ka * y[i] * y[j]
        hess[i, i] += ka * eps
    return Wm, Wb, 0.0


@numba.njit(parallel=True, **_fast)
def element_kernel(X, U, cells, sign, R, wq, Q, nA, Mr, coef, comps, order, Ke, Fe, En, lin, mip):
    """Residuals, tangents and energies of all elements of one group.

    Parameters
    ----------
    X : (n_nodes, 3) reference control points; U : (n_nodes, 4) nodal (u_x, u_y, u_z, θ).
    cells : (n_el, nen) node indices; sign : (n_el, nen) twist sign of each patch–node incidence (±1).
    R : (n_el, ng, 3, nen) rational basis, 1st and 2nd ξ-derivatives at the Gauss points.
    wq : (n_el, ng) quadrature weight × span length (integration in ξ).
    Q : (n_el, ng, 3, 3) reference frame rows (T, A2, A3); nA : (n_el, ng) |A1|;
    Mr : (n_el, ng, 2) A2·A11 and A3·A11.
    coef : (n_el, 4) EA, E I3, E I2, G Ip per element (0 switches a term off).
    comps : (bs,) active nodal components among 0, 1, 2 (translations) and 3 (twist).
    order : 0 energies, 1 + residual Fe, 2 + tangent Ke.
    Ke : (n_el, bs·nen, bs·nen), Fe : (n_el, bs·nen), En : (n_el, 3) outputs (overwritten), nodal DOF
        ordering (node-major: node j, component c at j·bs + c).
    lin : (n_el, ng, LIN) Gauss-point linearisations, used and updated when ``mip`` is true (spatial
        kernel only; see :func:`point_energy`); any (1, 1, LIN) array when ``mip`` is false.
    """
    n_el, ng, _, nen = R.shape
    bs = comps.shape[0]
    nd = bs * nen
    twist = False
    for c in range(bs):
        if comps[c] == 3:
            twist = True
    planar = bs == 2  # components (u_x, u_y): planar kernel in global coordinates
    mi = 1 if mip else 0  # lin is (1, 1, LIN) without mip
    for e in numba.prange(n_el):
        J = np.empty((12, 13))
        gl = np.zeros(8)
        Hl = np.zeros((8, 8))
        gg = np.zeros(8)
        HG = np.zeros((8, 8))
        HB = np.zeros((8, max(nd, 8)))
        rows = np.empty((nd, 2), dtype=np.int64)
        cf = np.empty((nd, 2))
        xe = np.empty((nen, 3))
        for j in range(nen):
            for k in range(3):
                xe[j, k] = X[cells[e, j], k] + U[cells[e, j], k]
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
        for g in range(ng):
            a1 = np.zeros(3)
            a11 = np.zeros(3)
            psi = 0.0
            psi1 = 0.0
            for j in range(nen):
                for k in range(3):
                    a1[k] += R[e, g, 1, j] * xe[j, k]
                    a11[k] += R[e, g, 2, j] * xe[j, k]
                if twist:
                    th = sign[e, j] * U[cells[e, j], 3]
                    psi += R[e, g, 0, j] * th
                    psi1 += R[e, g, 1, j] * th
            w = wq[e, g]
            inA = 1.0 / nA[e, g]
            inA3 = inA * inA * inA
            if planar:
                # κ0 = (T × A11)·e_z = M2 (A3·e_z) − M3 (A2·e_z); in-plane bending stiffness by the director
                # that lies in the plane
                k0 = Mr[e, g, 0] * Q[e, g, 2, 2] - Mr[e, g, 1] * Q[e, g, 1, 2]
                kb = coef[e, 1] * Q[e, g, 2, 2] ** 2 + coef[e, 2] * Q[e, g, 1, 2] ** 2
                Wm, Wb, Wt = point_energy_planar(a1, a11, nA[e, g], k0, coef[e, 0] * inA3, kb * inA3,
                                                 order, gl, Hl)
            else:
                y = np.zeros(3)
                m = np.zeros(3)
                for i in range(3):
                    for k in range(3):
                        y[i] += Q[e, g, i, k] * a1[k]
                        m[i] += Q[e, g, i, k] * a11[k]
                Wm, Wb, Wt = point_energy(y, m, psi, psi1, nA[e, g], Mr[e, g, 0], Mr[e, g, 1],
                                          coef[e, 0] * inA3, coef[e, 1] * inA3, coef[e, 2] * inA3,
                                          coef[e, 3] * inA, order, J, gl, Hl, lin[e * mi, g * mi],
                                          mip)
            En[e, 0] += w * Wm
            En[e, 1] += w * Wb
            En[e, 2] += w * Wt
            if order == 0:
                continue
            # back to global components: ∂/∂a1 = Qᵀ ∂/∂y, ∂/∂a11 = Qᵀ ∂/∂m (planar: already global)
            for i in range(3):
                s0 = gl[i]
                s1 = gl[3 + i]
                if not planar:
                    s0 = 0.0
                    s1 = 0.0
                    for k in range(3):
                        s0 += Q[e, g, k, i] * gl[k]
                        s1 += Q[e, g, k, i] * gl[3 + k]
                gg[i] = w * s0
                gg[3 + i] = w * s1
            gg[6] = w * gl[6]
            gg[7] = w * gl[7]
            # B columns: (row, coefficient) pairs of each element DOF
            for j in range(nen):
                for c in range(bs):
                    col = j * bs + c
                    k = comps[c]
                    if k < 3:
                        rows[col, 0] = k
                        rows[col, 1] = 3 + k
                        cf[col, 0] = R[e, g, 1, j]
                        cf[col, 1] = R[e, g, 2, j]
                    else:
                        rows[col, 0] = 6
                        rows[col, 1] = 7
                        cf[col, 0] = sign[e, j] * R[e, g, 0, j]
                        cf[col, 1] = sign[e, j] * R[e, g, 1, j]
            for col in range(nd):
                Fe[e, col] += cf[col, 0] * gg[rows[col, 0]] + cf[col, 1] * gg[rows[col, 1]]
            if order < 2:
                continue
            # HG = w Tᵀ Hl T with T = diag(Q, Q, 1, 1) (planar: T = I)
            if planar:
                for i in range(8):
                    for k in range(8):
                        HG[i, k] = w * Hl[i, k]
            else:
                for i in range(8):
                    for k in range(3):
                        s0 = 0.0
                        s1 = 0.0
                        for p in range(3):
                            s0 += Hl[i, p] * Q[e, g, p, k]
                            s1 += Hl[i, 3 + p] * Q[e, g, p, k]
                        HB[i, k] = s0
                        HB[i, 3 + k] = s1
                    HB[i, 6] = Hl[i, 6]
                    HB[i, 7] = Hl[i, 7]
                for k in range(8):
                    for i in range(3):
                        s0 = 0.0
                        s1 = 0.0
                        for p in range(3):
                            s0 += Q[e, g, p, i] * HB[p, k]
                            s1 += Q[e, g, p, i] * HB[3 + p, k]
                        HG[i, k] = w * s0
                        HG[3 + i, k] = w * s1
                    HG[6, k] = w * HB[6, k]
                    HG[7, k] = w * HB[7, k]
            for col in range(nd):
                r0, r1 = rows[col, 0], rows[col, 1]
                c0, c1 = cf[col, 0], cf[col, 1]
                for i in range(8):
                    HB[i, col] = c0 * HG[i, r0] + c1 * HG[i, r1]
            for ri in range(nd):
                r0, r1 = rows[ri, 0], rows[ri, 1]
                c0, c1 = cf[ri, 0], cf[ri, 1]
                for col in range(ri, nd):
                    Ke[e, ri, col] += c0 * HB[r0, col] + c1 * HB[r1, col]
        if order >= 2:
            for ri in range(nd):
                for col in range(ri + 1, nd):
                    Ke[e, col, ri] = Ke[e, ri, col]
