"""Beam models: sections, materials, patches over a shared table of control points ("nodes").

A :class:`Model` holds the reference control points of every patch in one node table, so that patches
meeting at a joint or junction share the end node.  Each patch has a role (``"beam"``, ``"fibre"``,
``"arc"`` or ``"strip"``), a section, a material and the energy terms it carries.  A node stores one twist
θ about its own direction; a patch touching the node uses ψ = s θ with s = sign(t_patch · d_node)
(sign-aware twist, formulation.md §5.7).

:func:`element_groups` turns the model into the Gauss-point data of the kernels (Bézier extraction per
patch, p + 1 Gauss–Legendre points per non-zero knot span, reference frames of formulation.md §1.3).
"""
from dataclasses import dataclass, field

import numpy as np

from . import nurbs
from .curves import Curve, evaluate

ROLES = ("beam", "fibre", "arc", "strip")


@dataclass(frozen=True)
class Section:
    """Cross-section constants: area A, second moments I2 (about A2), I3 (about A3), torsion constant J."""

    A: float
    I2: float
    I3: float
    J: float

    def __post_init__(self):
        for name in ("A", "I2", "I3", "J"):
            v = getattr(self, name)
            if not np.isfinite(v) or v <= 0:
                raise ValueError(f"section constant {name} must be finite and > 0, got {v}")


def circular_section(radius):
    """Solid circle of radius r: A = π r², I2 = I3 = π r⁴/4, J = Ip = π r⁴/2."""
    if not np.isfinite(radius) or radius <= 0:
        raise ValueError(f"radius must be finite and > 0, got {radius}")
    I = np.pi * radius**4 / 4
    return Section(np.pi * radius**2, I, I, 2 * I)


def rectangular_section(b, h, J=None):
    """Rectangle b × h (b along A2); J defaults to the polar moment I2 + I3 (the isofin convention)."""
    if min(b, h) <= 0 or not np.isfinite(b * h):
        raise ValueError(f"rectangle sides must be finite and > 0, got {b} × {h}")
    I2, I3 = b * h**3 / 12, h * b**3 / 12
    return Section(b * h, I2, I3, I2 + I3 if J is None else J)


@dataclass(frozen=True)
class Material:
    """Linear elastic material: Young's modulus E and Poisson ratio ν; G = E / (2 (1 + ν))."""

    E: float
    nu: float = 0.0

    def __post_init__(self):
        if not np.isfinite(self.E) or self.E <= 0:
            raise ValueError(f"Young's modulus E must be finite and > 0, got {self.E}")
        if not (-1.0 < self.nu < 0.5):
            raise ValueError(f"Poisson ratio nu must lie in (-1, 0.5), got {self.nu}")

    @property
    def G(self):
        return self.E / (2.0 * (1.0 + self.nu))


@dataclass
class Patch:
    """One NURBS patch of the model; ``nodes[i]`` is the model node of control point
    ``curve.node_indices[i]`` (control point i unless the curve has smooth knots)."""

    curve: Curve
    nodes: np.ndarray
    section: Section
    material: Material
    role: str = "beam"
    terms: tuple = (True, True, True)  # membrane, bending, torsion
    factor: float = 1.0  # stiffness multiplier (100 for arcs and strips)
    fibre: int = -1  # id of the network fibre a patch belongs to (-1: none)
    tangents: np.ndarray = None  # (n_nodes, 3) unit tangents at the Greville abscissae (computed if not given)

    def __post_init__(self):
        if self.tangents is None:
            self.tangents = _control_point_tangents(self.curve)


@dataclass
class Model:
    """Node table and patches.  Build it with :meth:`add_patch`, :meth:`add_strip` and :meth:`join`."""

    X: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    directions: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    patches: list = field(default_factory=list)
    joints: list = field(default_factory=list)  # rigid joints (couples.RigidJoint), not patches

    @property
    def n_nodes(self):
        return len(self.X)

    def twist_signs(self, index):
        """(n_cp,) ±1 per control point of patch ``index``: the sign of its tangent there against the node's
        direction (the twist θ of a node is about its direction; the patch sees sign · θ)."""
        pt = self.patches[index]
        return np.where(np.einsum("ik,ik->i", pt.tangents, self.directions[pt.nodes]) >= 0.0, 1.0, -1.0)

    def _new_nodes(self, points, dirs):
        start = len(self.X)
        self.X = np.vstack([self.X, points])
        self.directions = np.vstack([self.directions, dirs])
        return np.arange(start, start + len(points))

    def add_patch(self, curve, section, material, role="beam", shared=None, terms=(True, True, True),
                  factor=1.0, fibre=-1, tol=1e-9):
        """Add a patch; control point i reuses node ``shared[i]`` where given, else gets a new node.

        The control points are the curve's nodes (``curve.node_points``: all control points unless the curve
        has smooth knots, whose joint control points are combinations of their neighbours).  Returns the
        patch's node ids (curve.n_nodes,).
        """
        if role not in ROLES:
            raise ValueError(f"unknown patch role {role!r}; expected one of {ROLES}")
        if not isinstance(curve, Curve):
            raise ValueError("curve must be an isofin_fx.curves.Curve")
        shared = dict(shared or {})
        n = curve.n_nodes
        points = curve.node_points
        dirs = _control_point_tangents(curve)
        nodes = np.full(n, -1, dtype=np.int64)
        for i, node in shared.items():
            if not (-n <= i < n):
                raise ValueError(f"shared control point index {i} out of range for {n} control points")
            if not (0 <= node < self.n_nodes):
                raise ValueError(f"shared node {node} does not exist (model has {self.n_nodes} nodes)")
            gap = np.linalg.norm(self.X[node] - points[i])
            scale = max(1.0, np.abs(points).max())
            if gap > tol * scale:
                raise ValueError(f"control point {i} is {gap:.3e} away from shared node {node}")
            nodes[i] = node
        free = np.flatnonzero(nodes < 0)
        nodes[free] = self._new_nodes(points[free], dirs[free])
        self.patches.append(Patch(curve, nodes, section, material, role, tuple(terms), factor, fibre, dirs))
        return nodes

    def add_strip(self, nodes3, section, material, factor=1e4):
        """Bending strip over three existing nodes (C, A, M): one degree-2 element, bending term only.

        ``factor`` multiplies E.  The strip's compliance is an error ∝ 1/factor (a kink M/k_strip): measured
        on the two-patch roll-up, tip error 3.3e-4 L at 100, 3.4e-6 L at 1e4 (below the single patch's
        discretisation error 5.9e-6), same Newton cost, condition number ∝ factor (1.4e11 at 1e4); the
        default 1e4 follows (docs/beams.md).  Network junctions pass their own factor (100, the paper's)."""
        nodes3 = np.asarray(nodes3, dtype=np.int64)
        if nodes3.shape != (3,) or nodes3.min() < 0 or nodes3.max() >= self.n_nodes:
            raise ValueError(f"a strip needs 3 existing node ids, got {nodes3.tolist()}")
        P = self.X[nodes3]
        curve = Curve(2, np.array([0.0, 0, 0, 1, 1, 1]), P, np.ones(3))
        # tangents at the Greville abscissae 0, ½, 1 of a quadratic Bézier: P1 − P0, P2 − P0, P2 − P1
        d = np.array([P[1] - P[0], P[2] - P[0], P[2] - P[1]])
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        self.patches.append(Patch(curve, nodes3, section, material, "strip", (False, True, False), factor,
                                  tangents=d))
        return len(self.patches) - 1

    def join(self, first, second, factor=1e4):
        """Bending strip across the joint of patch ``first`` (its end) and patch ``second`` (its start).

        The patches must share the joint node (pass ``shared={0: end_node}`` when adding ``second``).  The
        strip is a patch (it takes the next patch number).  At a kink in 3-D the shared node's one twist θ
        is a rotation about one member's axis only, so out of the plane of the kink this is not a rigid
        joint (docs/beams.md, measured): use :meth:`rigid_joint` there.
        """
        a, b = self.patches[first], self.patches[second]
        if a.nodes[-1] != b.nodes[0]:
            raise ValueError(f"patches {first} and {second} do not share a joint node (end node {a.nodes[-1]} of "
                             f"patch {first}, start node {b.nodes[0]} of patch {second}); note that strips are "
                             "patches too (each add_strip/join appends one, shifting later patch numbers); "
                             "Model.rigid_joint joins members without adding a patch")
        return self.add_strip([a.nodes[-2], a.nodes[-1], b.nodes[1]], a.section, a.material, factor)


    def rigid_joint(self, first, second, first_end="end", second_end="start", factor=1e4):
        """Rigid joint of the ``first_end`` of patch ``first`` and the ``second_end`` of patch ``second`` at
        any angle in 3-D; returns its index in ``joints``.

        The two ends must have their own nodes at the same point (add the second patch without sharing the
        joint node): a shared node has one twist θ, a rotation about one member's axis only, so at a kink it
        couples the twist of one member to the twist of the other instead of to its bending.  The joint is a
        penalty on the relative rotation of the two end sections and on the gap between the end nodes
        (:class:`~isofin_fx.couples.RigidJoint`): stiffnesses ``factor`` × the stiffer end leg's
        max(EI, GJ)/ℓ and EA/ℓ.  It adds no patch (patch numbers stay those of the members) and stores no
        energy in any rigid motion; the relative rotation it lets through is M/(2 k_rot), a fraction
        ~ ℓ/(2 factor L) of a member's end rotation (docs/beams.md: measured).
        """
        from .couples import rigid_joint

        n = len(self.patches)
        for p, e in ((first, first_end), (second, second_end)):
            if not (isinstance(p, (int, np.integer)) and 0 <= p < n):
                raise ValueError(f"patch {p!r} does not exist (model has {n} patches)")
            if e not in ("start", "end"):
                raise ValueError(f"patch end must be 'start' or 'end', got {e!r}")
        if not (np.isfinite(factor) and factor > 0):
            raise ValueError(f"rigid joint factor must be finite and > 0, got {factor}")
        self.joints.append(rigid_joint(self, (int(first), first_end), (int(second), second_end), float(factor)))
        return len(self.joints) - 1


def _control_point_tangents(curve):
    """Unit tangent of a curve at the Greville abscissa of each node (control point), (n_nodes, 3)."""
    u = nurbs.greville(curve.knots, curve.degree)[curve.node_indices]
    d = evaluate(curve, u, nder=1)[:, 1]
    n = np.linalg.norm(d, axis=1, keepdims=True)
    if np.any(n <= 1e-14 * max(1.0, np.abs(curve.points).max())):
        raise ValueError("degenerate parametrisation: the curve's tangent vanishes at a control point "
                         "(coincident control points?)")
    return d / n


def patch_triad(T0):
    """Patch triad D = (T0, D2, D3) as rows, (..., 3, 3) for unit T0 (..., 3); D2 is seeded with the
    coordinate axis least aligned with T0."""
    T0 = np.asarray(T0, dtype=float)
    seed = np.eye(3)[np.argmin(np.abs(T0), axis=-1)]
    D2 = np.cross(T0, seed)
    D2 /= np.linalg.norm(D2, axis=-1, keepdims=True)
    return np.stack([T0, D2, np.cross(T0, D2)], axis=-2)


def smallest_rotation(u, v):
    """Λ(u, v) = d I + [c]× + c⊗c/(1+d) for unit vectors u, v (..., 3) → (..., 3, 3)."""
    c = np.cross(u, v)
    d = np.einsum("...i,...i->...", u, v)
    if np.any(1.0 + d < 1e-8):
        raise ValueError("patch tangent turns by ~180° from its start tangent; split the patch")
    skew = np.zeros(c.shape[:-1] + (3, 3))
    skew[..., 0, 1], skew[..., 0, 2], skew[..., 1, 2] = -c[..., 2], c[..., 1], -c[..., 0]
    skew -= np.swapaxes(skew, -1, -2)
    return (d[..., None, None] * np.eye(3) + skew
            + np.einsum("...i,...j->...ij", c, c) / (1.0 + d)[..., None, None])


def reference_triads(patch):
    """Triads of a patch's frame segments: the start parameters ``u0`` (k,) and triads ``D`` (k, 3, 3) (rows
    T, D2, D3) of the segments between the curve's smooth knots (one segment without them).

    The first is the patch triad of the start tangent (:func:`patch_triad`); each next one is the previous
    carried to the tangent at the smooth knot by the smallest rotation.  A reference frame is the
    segment's triad carried by the smallest rotation from its start tangent (formulation.md §1.3, per
    segment): continuous across the knots, and defined for a patch that turns by 180° or more as long as
    each segment turns by less (a long circular arc: segments of at most 120°).  For a plane curve it is
    the rotation about the plane's normal by the turning angle."""
    c = patch.curve
    D = patch_triad(patch.tangents[0])
    if c.smooth_knots.size == 0:
        return c.knots[:1].copy(), D[None]
    T = evaluate(c, c.smooth_knots, nder=1)[:, 1]
    T /= np.linalg.norm(T, axis=1, keepdims=True)
    out = [D]
    for t in T:
        L = smallest_rotation(out[-1][0], t)
        out.append(np.stack([t, L @ out[-1][1], L @ out[-1][2]]))
    return np.concatenate([c.knots[:1], c.smooth_knots]), np.array(out)


@dataclass
class ElementGroup:
    """Gauss-point data of all elements with the same node count and Gauss rule (see kernels.element_kernel)."""

    cells: np.ndarray  # (n_el, nen) node ids
    sign: np.ndarray  # (n_el, nen) twist signs
    R: np.ndarray  # (n_el, ng, 3, nen)
    wq: np.ndarray  # (n_el, ng)
    Q: np.ndarray  # (n_el, ng, 3, 3) frame rows (T, A2, A3): the reference frame until rebased
    nA: np.ndarray  # (n_el, ng) |A1|
    Mr: np.ndarray  # (n_el, ng, 2) A2·A11, A3·A11 of the reference
    F: np.ndarray  # (n_el, ng, 4) frame data (kernels.element_kernel, kernels.rebase_frames)
    coef: np.ndarray  # (n_el, 4): EA, E I3, E I2, G J (× factor, × term switches)
    hinge: np.ndarray  # (n_el,) bool: straight bending strips (their energy: kernels.hinge_energy)
    patch: np.ndarray  # (n_el,) patch index
    role: np.ndarray  # (n_el,) role index into ROLES


def _patch_topology(model, index, cache):
    """Per-patch part of the element data: extraction operators, element intervals, active control
    points, and the per-element constants (a dict of arrays with one row per element).  ``cache`` maps
    (degree, knot vector) to its elements and extraction operators (patches of a network share a few)."""
    pt = model.patches[index]
    c = pt.curve
    p = c.degree
    key = (p, c.knots.tobytes())
    if key not in cache:
        cache[key] = nurbs.elements(c.knots, p) + (nurbs.bezier_extraction(c.knots, p),)
    intervals, first, C = cache[key]
    local = first[:, None] + np.arange(p + 1)
    n_el = len(intervals)
    nodes, T = c.element_nodes()  # reduced basis R T on the nodes (smooth knots), else R on first + j
    smooth = np.full(n_el, T is not None)
    if T is None:
        nodes, T = local, np.zeros((0, p + 1, p + 1))  # T: one row per element of smooth
    u0, D = reference_triads(pt)
    segment = np.searchsorted(u0, intervals[:, 0], side="right") - 1
    E, G = pt.material.E * pt.factor, pt.material.G * pt.factor
    s = pt.section
    mem, ben, tor = pt.terms
    coef = np.array([E * s.A * mem, E * s.I3 * ben, E * s.I2 * ben, G * s.J * tor])
    sg = model.twist_signs(index)
    return dict(C=C, intervals=intervals, w=c.weights[local],
                Xe=c.points[local], D=D[segment],  # frame segment's triad (the patch's start triad, Greville 0)
                T=T, smooth=smooth,
                cells=pt.nodes[nodes], sign=sg[nodes], coef=np.tile(coef, (n_el, 1)),
                patch=np.full(n_el, index), role=np.full(n_el, ROLES.index(pt.role)))


def _straight_strips(d):
    """(n_el,) bool: the elements that are straight bending strips, whose energy is the fold-safe form
    of :func:`kernels.hinge_energy`.  A strip [C, A, M] is straight when its legs a = A − C and b = M − A
    point the same way (|a × b| ≤ 1e-8 |a| |b|; network strips are straight to ~5e-12).  Kinked strips keep
    Bauer's energy: its director frame carries the orientation of the kink plane."""
    out = np.zeros(len(d["role"]), dtype=bool)
    strip = np.flatnonzero((d["role"] == ROLES.index("strip")) & (d["Xe"].shape[1] == 3))
    if strip.size:
        Xe = d["Xe"][strip]
        a, b = Xe[:, 1] - Xe[:, 0], Xe[:, 2] - Xe[:, 1]
        cross = np.cross(a, b)
        out[strip] = (np.einsum("ij,ij->i", a, b) > 0) & (
            np.einsum("ij,ij->i", cross, cross) <= 1e-16 * np.einsum("ij,ij->i", a, a) * np.einsum("ij,ij->i", b, b))
    return out


def element_groups(model, n_gauss=None):
    """All patches' element data, concatenated into groups of equal (nodes per element, Gauss points).

    The per-patch work is topological (extraction operators, intervals); bases, frames and curvatures are
    computed for a whole group at once.  Frames: the patch triad of the start tangent (:func:`patch_triad`)
    rotated to each Gauss point's tangent by the smallest rotation (per frame segment, :func:`reference_triads`,
    for curves with smooth knots).  The reference geometry (X', X'') comes from the full NURBS basis; the
    basis R of the element's nodes is then reduced (``R T``) on elements at smooth knots."""
    if not model.patches:
        raise ValueError("the model has no patches")
    if n_gauss is not None and int(n_gauss) < 1:
        raise ValueError(f"n_gauss must be >= 1, got {n_gauss}")
    parts, cache = {}, {}
    for i, pt in enumerate(model.patches):
        ng = pt.curve.degree + 1 if n_gauss is None else int(n_gauss)
        parts.setdefault((pt.curve.degree + 1, ng), []).append(_patch_topology(model, i, cache))
    groups = []
    for (p1, ng) in sorted(parts, key=lambda k: (k[0], k[1])):
        d = {k: np.concatenate([t[k] for t in parts[(p1, ng)]]) for k in parts[(p1, ng)][0]}
        xg, wg = nurbs.gauss_legendre(ng)
        R = nurbs.element_basis(d["C"], d["w"], d["intervals"], xg, nder=2)  # (n_el, ng, 3, p+1)
        A1 = np.einsum("egj,ejk->egk", R[:, :, 1], d["Xe"])
        A11 = np.einsum("egj,ejk->egk", R[:, :, 2], d["Xe"])
        sm = np.flatnonzero(d["smooth"])
        if sm.size:
            R[sm] = np.einsum("egkj,ejl->egkl", R[sm], d["T"])
        nA = np.linalg.norm(A1, axis=-1)
        bad = np.flatnonzero((nA <= 1e-14 * np.maximum(1.0, np.abs(d["Xe"]).max(axis=(1, 2)))[:, None]).any(axis=1))
        if bad.size:
            raise ValueError(f"patch {d['patch'][bad[0]]} has a degenerate parametrisation (|X'| = 0 at a "
                             "Gauss point)")
        T = A1 / nA[..., None]
        D = d["D"]  # (n_el, 3, 3)
        L = smallest_rotation(np.broadcast_to(D[:, None, 0], T.shape), T)
        A2 = np.einsum("egij,ej->egi", L, D[:, 1])
        A3 = np.einsum("egij,ej->egi", L, D[:, 2])
        Q = np.stack([T, A2, A3], axis=-2)
        Mr = np.stack([np.einsum("egk,egk->eg", A2, A11), np.einsum("egk,egk->eg", A3, A11)], axis=-1)
        F = np.concatenate([Mr / nA[..., None], np.zeros(nA.shape + (2,))], axis=-1)
        wq = wg[None, :] * (d["intervals"][:, 1] - d["intervals"][:, 0])[:, None]
        groups.append(ElementGroup(**{k: np.ascontiguousarray(v) for k, v in dict(
            cells=d["cells"], sign=d["sign"], R=R, wq=wq, Q=Q, nA=nA, Mr=Mr, F=F, coef=d["coef"],
            hinge=_straight_strips(d), patch=d["patch"], role=d["role"]).items()}))
    return groups
