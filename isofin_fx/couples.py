"""Terms acting on the rotation of a patch end: dead and follower end moments (couples) and rigid joints.

The cross-section at an end of an open patch has the director triad Λ = (t, a2, a3) (columns) of Bauer's
beam (formulation.md §1.2–1.4, kernels.py):

    t = c/|c|,   a_α = R(ψ − ψ0, t) Λ(T, t) A_α,   Λ(T, t) v = v − (t·v)/(1 + T·t) (T + t)   (v ⊥ T)

with c = x_b − x_a the end chord (the last or first control leg, along the parameter direction: the end
tangent of a clamped knot vector is exactly its direction), ψ = s θ the end node's twist with the patch's
twist sign s, and (T, A2, A3, ψ0) the end frame: the reference triad of the patch at that end (its start
triad carried by the smallest rotation, as the kernel's Gauss-point frames) or the triad it was rebased to
(:meth:`EndFrame.rebase`, with the kernel's frames).  Its variation is the spatial spin δΛ = [ω]× Λ,

    ω = t × δt + (δψ − T·(t × δt)/(1 + T·t)) t,     δt = (I − t⊗t) δc / |c|,

linear in (δc, δψ) with the (3, 4) matrix B of :meth:`EndFrame.rotation`.

* A **dead moment** m (fixed in space) does the virtual work m·ω: generalised forces Bᵀ m.
* A **follower moment** M (fixed in the section: m = Λ M with M's components in the triad) does Λ M·ω.

In 3-D neither is conservative (the one-form m·ω on SO(3) is not closed): they have no potential, the load
stiffness −λ ∂(Bᵀ m)/∂(c, ψ) is unsymmetric (the MUMPS LU of :class:`~isofin_fx.problem.Problem` takes it),
and the ``external`` potential of :meth:`Problem.evaluate` leaves them out (energy safeguards — line search,
damping, the predictor's energy check — then see the other terms only).

* A **rigid joint** between the ends of two patches with their own (coincident) end nodes stores

      W = k_r (3 − tr(R0ᵀ Λ_aᵀ Λ_b)) + ½ k_x |x_a − x_b|²,   R0 = Λ_aᵀ Λ_b at the reference,

  which vanishes exactly for every rigid motion of the joint (it depends on the relative rotation only),
  equals k_r φ² + O(φ⁴) for a relative rotation by φ about any axis, and so holds all three rotation
  components — unlike a shared node, whose single twist θ is a rotation about one member's axis only.
  δW = 2 k_r (ω_b − ω_a)·axial(Λ_b R0ᵀ Λ_aᵀ) + k_x (x_a − x_b)·(δx_a − δx_b).

Tangents are the Jacobians of these generalised forces by the complex step (exact to round-off: every
formula here is analytic in the DOFs).  These are a handful of small terms per scene, evaluated in Python.
"""
from dataclasses import dataclass, field, replace

import numpy as np

from .model import reference_triads, smallest_rotation


def _skew(v):
    z = np.zeros((), dtype=v.dtype)
    return np.array([[z, -v[2], v[1]], [v[2], z, -v[0]], [-v[1], v[0], z]])


def _axial(S):
    """axial(S) = ½ (S32 − S23, S13 − S31, S21 − S12): tr(S [w]×) = −2 w·axial(S)."""
    return 0.5 * np.array([S[2, 1] - S[1, 2], S[0, 2] - S[2, 0], S[1, 0] - S[0, 1]])


@dataclass
class EndFrame:
    """The end of a patch as seen by a rotation term.

    ``nodes`` (2,): the chord's nodes [a, b] (c = x_b − x_a along the parameter direction); ``end`` (0 or 1):
    which of them is the end node (it carries the end twist); ``sign``: the patch's twist sign there;
    ``T``, ``A2``, ``A3`` (3,): the frame triad; ``psi0``: its twist offset [rad]."""

    patch: int
    nodes: np.ndarray
    end: int
    sign: float
    T: np.ndarray
    A2: np.ndarray
    A3: np.ndarray
    psi0: float = 0.0

    def rotation(self, x, theta):
        """Triad Λ (3, 3) (columns t, a2, a3) and spin matrix B (3, 4) (ω = B (δc, δψ)) at the nodes' current
        positions ``x`` (2, 3) and twists ``theta`` (2,); complex-safe (no abs, no conjugation)."""
        c = x[1] - x[0]
        n = np.sqrt(c @ c)
        t = c / n
        d = 1.0 + self.T @ t
        if abs(d.real) < 1e-12:
            raise FloatingPointError(f"the end tangent of patch {self.patch} has turned by 180° from its frame "
                                     "within one step (singular end rotation); use smaller steps")
        Tt = self.T + t
        b2 = self.A2 - (t @ self.A2) / d * Tt
        b3 = self.A3 - (t @ self.A3) / d * Tt
        ph = self.sign * theta[self.end] - self.psi0
        cp, sp = np.cos(ph), np.sin(ph)
        Lam = np.stack([t, cp * b2 + sp * b3, -sp * b2 + cp * b3], axis=1)
        P = (np.eye(3) - np.outer(t, t)) / n
        Bc = _skew(t) @ P - np.outer(t, np.cross(self.T, t) @ P) / d
        return Lam, np.concatenate([Bc, t[:, None]], axis=1)

    def scatter(self, Q, dtype=float):
        """Generalised forces Q (4,) on (c, ψ) → nodal forces (2, 4) on the frame's two nodes."""
        f = np.zeros((2, 4), dtype=dtype)
        f[1, :3], f[0, :3] = Q[:3], -Q[:3]
        f[self.end, 3] = self.sign * Q[3]
        return f

    def rebase(self, x, theta):
        """Take the current triad at positions ``x`` (2, 3) and twists ``theta`` (2,) as the frame (with the
        kernel's frames, :meth:`Problem.update_frames`): the triad is unchanged at this state."""
        Lam = self.rotation(x, theta)[0]
        self.T, self.A2, self.A3 = (np.ascontiguousarray(Lam[:, i]) for i in range(3))
        self.psi0 = float(self.sign * theta[self.end])


def end_frame(model, patch, end):
    """:class:`EndFrame` of the reference configuration at end ``"start"`` or ``"end"`` of ``patch``."""
    pt = model.patches[patch]
    if pt.role == "strip":
        raise ValueError(f"patch {patch} is a bending strip, not a member: a rotation term needs a beam end")
    i = 0 if end == "start" else -1
    D = reference_triads(pt)[1][i]  # the triad of the end's frame segment (the patch triad at the start)
    L = smallest_rotation(D[0], pt.tangents[i])
    sign = model.twist_signs(patch)[i]
    nodes = pt.nodes[[0, 1]] if end == "start" else pt.nodes[[-2, -1]]
    return EndFrame(patch, np.asarray(nodes, np.int64), 0 if end == "start" else 1, float(sign),
                    pt.tangents[i].copy(), L @ D[1], L @ D[2])


def _copy_frame(fr):
    return replace(fr, T=fr.T.copy(), A2=fr.A2.copy(), A3=fr.A3.copy())


@dataclass
class EndCouple:
    """Dead (``follower=False``: ``moment`` is the spatial vector m at λ = 1) or follower (``moment`` holds
    the components (M1, M2, M3) in the end triad (t, a2, a3)) end moment on ``frame``."""

    frame: EndFrame
    moment: np.ndarray
    follower: bool

    @property
    def nodes(self):
        return self.frame.nodes

    def frames(self):
        return [self.frame]

    def copy(self):
        return replace(self, frame=_copy_frame(self.frame), moment=self.moment.copy())

    def forces(self, x, theta):
        """Nodal generalised forces (2, 4) at λ = 1 (work conjugates of the nodes' (u, θ)); complex-safe."""
        Lam, B = self.frame.rotation(x, theta)
        m = Lam @ self.moment if self.follower else self.moment
        return self.frame.scatter(B.T @ m, dtype=Lam.dtype)

    def reference_moment(self):
        """The spatial moment vector (3,) at the reference state."""
        if not self.follower:
            return self.moment.copy()
        f = self.frame
        return self.moment[0] * f.T + self.moment[1] * f.A2 + self.moment[2] * f.A3


@dataclass
class RigidJoint:
    """Rigid joint between patch ends ``first`` and ``second`` (:class:`EndFrame`, own end nodes at the same
    point): rotation stiffness ``k_rot`` [moment per rad²: W = k_rot φ² for small φ], gap stiffness ``k_gap``
    [force per length]; ``R0`` (3, 3) the reference relative rotation Λ_aᵀ Λ_b."""

    first: EndFrame
    second: EndFrame
    k_rot: float
    k_gap: float
    R0: np.ndarray = field(default=None)

    @property
    def nodes(self):
        return np.concatenate([self.first.nodes, self.second.nodes])

    def frames(self):
        return [self.first, self.second]

    def copy(self):
        return replace(self, first=_copy_frame(self.first), second=_copy_frame(self.second))

    def energy(self, x, theta):
        """W at the joint nodes' positions ``x`` (4, 3) and twists ``theta`` (4,) (order of :attr:`nodes`)."""
        La = self.first.rotation(x[:2], theta[:2])[0]
        Lb = self.second.rotation(x[2:], theta[2:])[0]
        g = x[self.first.end] - x[2 + self.second.end]
        return (self.k_rot * (3.0 - np.trace(self.R0.T @ La.T @ Lb)) + 0.5 * self.k_gap * g @ g).real

    def forces(self, x, theta):
        """Internal forces ∂W/∂(u, θ) (4, 4) of the joint nodes; complex-safe."""
        La, Ba = self.first.rotation(x[:2], theta[:2])
        Lb, Bb = self.second.rotation(x[2:], theta[2:])
        w = 2.0 * self.k_rot * _axial(Lb @ self.R0.T @ La.T)
        g = self.k_gap * (x[self.first.end] - x[2 + self.second.end])
        f = np.concatenate([self.first.scatter(-Ba.T @ w, La.dtype), self.second.scatter(Bb.T @ w, La.dtype)])
        f[self.first.end, :3] += g
        f[2 + self.second.end, :3] -= g
        return f


@dataclass
class EndHold:
    """Penalty holding the tangent direction of a patch end, its stretch free (the free-stretch clamp for
    an oblique tangent, Scene.clamp): W = k (1 − t·T0) = k φ²/2 + O(φ⁴) for a tilt φ of the end chord's
    direction t from the reference T0; ``k`` [moment per rad].  The end node's translations and twist are
    prescribed with it, so together they hold the end section's position and rotation."""

    frame: EndFrame
    k: float

    @property
    def nodes(self):
        return self.frame.nodes

    def frames(self):
        return []  # (no twist parametrisation: nothing to rebase)

    def copy(self):
        return replace(self, frame=_copy_frame(self.frame))

    def energy(self, x, theta):
        c = x[1] - x[0]
        return (self.k * (1.0 - self.frame.T @ c / np.sqrt(c @ c))).real

    def forces(self, x, theta):
        """∂W/∂(u, θ) (2, 4) of the chord's nodes; complex-safe."""
        c = x[1] - x[0]
        n = np.sqrt(c @ c)
        t = c / n
        g = -self.k * (self.frame.T - (self.frame.T @ t) * t) / n
        return self.frame.scatter(np.concatenate([g, np.zeros(1, dtype=g.dtype)]), dtype=g.dtype)


def rigid_joint(model, first, second, factor):
    """:class:`RigidJoint` of patch ends ``first`` = (patch, end) and ``second`` (see Model.rigid_joint)."""
    fa, fb = end_frame(model, *first), end_frame(model, *second)
    na, nb = fa.nodes[fa.end], fb.nodes[fb.end]
    if na == nb:
        raise ValueError(f"patches {first[0]} and {second[0]} share their joint node {na}: a shared node has one "
                         "twist θ, a rotation about one member's axis only, which is not a rigid joint at a kink; "
                         "give the second patch its own end node (add it without shared=...) and join them")
    gap = np.linalg.norm(model.X[na] - model.X[nb])
    scale = max(np.abs(model.X).max(), 1.0)
    if gap > 1e-9 * scale:
        raise ValueError(f"rigid joint: the ends of patches {first[0]} (node {na}) and {second[0]} (node {nb}) are "
                         f"{gap:.3e} apart; a joint connects coincident end nodes")
    ka, kb = [_member_stiffness(model, f) for f in (fa, fb)]
    k_rot, k_gap = factor * max(ka[0], kb[0]), factor * max(ka[1], kb[1])
    R0 = np.stack([fa.T, fa.A2, fa.A3]) @ np.stack([fb.T, fb.A2, fb.A3], axis=1)
    return RigidJoint(fa, fb, float(k_rot), float(k_gap), R0)


def end_hold(model, patch, end, factor):
    """:class:`EndHold` at ``end`` of ``patch`` with k = factor × the end leg's bending stiffness
    max(EI, GJ)/ℓ."""
    fr = end_frame(model, patch, end)
    return EndHold(fr, float(factor * _member_stiffness(model, fr)[0]))


def _member_stiffness(model, fr):
    """(bending, axial) stiffness of the end leg of a member: (max(EI2, EI3, GJ)/ℓ, EA/ℓ), ℓ = |chord|."""
    pt = model.patches[fr.patch]
    ell = np.linalg.norm(model.X[fr.nodes[1]] - model.X[fr.nodes[0]])
    s, mat = pt.section, pt.material
    return max(mat.E * s.I2, mat.E * s.I3, mat.G * s.J) / ell, mat.E * s.A / ell


def complex_jacobian(fun, x, theta, h=1e-30):
    """Jacobian (4n, 4n) of nodal forces ``fun(x, theta)`` (n, 4) w.r.t. the nodes' (u, θ) node-major,
    by the complex step (exact to round-off for analytic ``fun``); ``x`` (n, 3), ``theta`` (n,)."""
    n = len(theta)
    J = np.zeros((4 * n, 4 * n))
    for j in range(4 * n):
        xc, tc = x.astype(complex), theta.astype(complex)
        if j % 4 < 3:
            xc[j // 4, j % 4] += 1j * h
        else:
            tc[j // 4] += 1j * h
        J[:, j] = fun(xc, tc).imag.ravel() / h
    return J
