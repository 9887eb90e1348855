"""Scenes: a model with supports, loads and the effects (kinematics and energy terms) it calls for.

Nodal components are 0, 1, 2 (u_x, u_y, u_z) and 3 (twist θ about the node's direction).  Prescribed
values and loads are given at load factor λ = 1 and scaled by λ during a run.  A component can be
prescribed only once (a second, different value raises ValueError) and cannot also carry a load (the
load would vanish into the reaction: :class:`~isofin_fx.problem.Problem` raises ValueError).

Effect sets (design.md "Effects"):

=================  ============  ===========================  ==========================================
name               DOFs / node   energy terms                 exact when
=================  ============  ===========================  ==========================================
``planar``         2 (u_x, u_y)  membrane + bending           geometry, loads and supports in z = c
``torsion-free``   3             membrane + bending           straight patches, isotropic sections, no
                                                              applied twist (else only when asked for)
``spatial``        4             membrane + bending + torsion always
``cable``          3 (2 planar)  membrane                     only when asked for
``linearised``     4             quadratic part of the above  small displacements; only when asked for
=================  ============  ===========================  ==========================================

``linearised`` is one linear solve about the reference state (:func:`isofin_fx.solvers.linear_solve`) on
the spatial DOFs; ``"<set>+linearised"`` (e.g. ``"planar+linearised"``) linearises a reduced set.
"""
from dataclasses import dataclass, field

import numpy as np

from .couples import EndCouple, end_frame, end_hold
from .curves import node_basis

EFFECTS = {"planar": (0, 1), "torsion-free": (0, 1, 2), "spatial": (0, 1, 2, 3), "cable": (0, 1, 2)}
_COMP = {"x": 0, "y": 1, "z": 2, "twist": 3, "ux": 0, "uy": 1, "uz": 2}


def _values(values, n, what):
    """``values`` as n finite floats (a scalar is repeated); ValueError naming ``what`` otherwise."""
    vals = np.asarray(values, float)
    if vals.ndim > 1 or vals.size not in (1, n):
        raise ValueError(f"{what}: expected a scalar or {n} values (one per component), got shape {vals.shape}")
    vals = np.broadcast_to(vals.ravel(), (n,))
    if not np.all(np.isfinite(vals)):
        raise ValueError(f"{what} must be finite, got {vals.tolist()}")
    return vals


def _components(comps):
    out = []
    for c in comps:
        k = _COMP.get(c, c) if isinstance(c, str) else c
        if k not in (0, 1, 2, 3):
            raise ValueError(f"unknown nodal component {c!r}; use 0-3 or 'x', 'y', 'z', 'twist'")
        out.append(int(k))
    return out


@dataclass
class EndMoment:
    """Moment M about a fixed axis at a patch end, conservative: Π_ext = −λ M θ with θ the rotation about
    ``axis`` of the end chord (node ``prev`` → node ``end``), which is the exact end tangent of an open
    NURBS patch.  Its virtual work equals that of a follower couple scaled by the current arm.

    ``angle`` is the last evaluated θ: the chord angle is unwrapped against it, so it carries the number of
    turns (a history variable: store it with a state to restart from that state)."""

    end: int
    prev: int
    axis: np.ndarray
    M: float
    angle: float = None


@dataclass
class Scene:
    """Supports, loads and effects for a :class:`~isofin_fx.model.Model`."""

    model: object
    prescribed: dict = field(default_factory=dict)  # (node, comp) -> value at λ = 1
    forces: dict = field(default_factory=dict)  # (node, comp) -> dead load at λ = 1
    moments: list = field(default_factory=list)
    couples: list = field(default_factory=list)  # 3-D dead and follower end moments (couples.EndCouple)
    point_loads: list = field(default_factory=list)  # (nodes (k,), nodal loads (k, 4)) of load_at
    holds: list = field(default_factory=list)  # direction penalties of oblique free-stretch clamps (couples.EndHold)
    effects: str = None  # None: inferred by :func:`infer_effects`

    def _check_node(self, node):
        n = self.model.n_nodes
        if not (0 <= int(node) < n):
            raise ValueError(f"node {node} does not exist (model has {n} nodes)")
        return int(node)

    def fix(self, nodes, comps=(0, 1, 2, 3), values=None):
        """Prescribe components of nodes (0 by default, else ``values`` per component at λ = 1)."""
        comps = _components(comps)
        vals = np.zeros(len(comps)) if values is None else _values(values, len(comps), "prescribed values")
        for node in np.atleast_1d(nodes):
            node = self._check_node(node)
            for c, v in zip(comps, vals):
                old = self.prescribed.get((node, c))
                if old is not None and old != v:
                    raise ValueError(f"contradictory supports: node {node} component {c} "
                                     f"prescribed as {old} and {v}")
                self.prescribed[(node, c)] = float(v)

    def load(self, node, comps, values):
        """Dead nodal load (forces for 0-2, a twist torque for 3) at λ = 1, added to existing loads."""
        node = self._check_node(node)
        comps = _components(comps)
        vals = _values(values, len(comps), "loads")
        for c, v in zip(comps, vals):
            self.forces[(node, c)] = self.forces.get((node, c), 0.0) + float(v)

    def load_at(self, patch, u, force=(0.0, 0.0, 0.0), torque=0.0):
        """Dead point load at parameter ``u`` of ``patch`` (anywhere, not only at a node), added to the loads:
        a force (3,) [force] and a torque [force × length] about the patch's axis there, at λ = 1.

        Its consistent nodal loads are R_j(u) F on the translations and R_j(u) s_j T on the twists of the
        control points j with R_j(u) ≠ 0 (the work of the point load on the interpolated displacement and
        twist).  The load sits inside a span where the exact solution has a kink in its third derivative
        (the shear jump): the spline converges to it at the patch's rate (docs/beams.md: measured), exactly
        only with a knot there of multiplicity p − 1 (curves.insert_knot before building the model)."""
        n = len(self.model.patches)
        if not (isinstance(patch, (int, np.integer)) and 0 <= patch < n):
            raise ValueError(f"patch {patch!r} does not exist (model has {n} patches)")
        pt = self.model.patches[patch]
        c = pt.curve
        lo, hi = c.knots[0], c.knots[-1]
        if not (np.isfinite(u) and lo <= u <= hi):
            raise ValueError(f"load parameter u = {u} lies outside patch {patch}'s parameter range [{lo}, {hi}]")
        F = _values(force, 3, "point force")
        T = _values(torque, 1, "point torque")[0]
        local, R = node_basis(c, np.array([float(u)]))
        idx = local[0]
        sign = self.model.twist_signs(patch)[idx]
        self.point_loads.append((pt.nodes[idx].copy(), np.column_stack([np.outer(R[0, 0], F), R[0, 0] * sign * T])))

    def _patch_nodes(self, patch, end):
        n = len(self.model.patches)
        if not (isinstance(patch, (int, np.integer)) and 0 <= patch < n):
            raise ValueError(f"patch {patch!r} does not exist (model has {n} patches)")
        if end not in ("start", "end"):
            raise ValueError(f"patch end must be 'start' or 'end', got {end!r}")
        return self.model.patches[patch].nodes

    def clamp(self, patch, end="start", free_stretch=False, hold_factor=1e6):
        """Clamp a patch end: translations of the end node and its neighbour, twist of the end node.

        Fixing the neighbour also fixes the end's axial strain to zero (the reference code's clamp): an
        O(h) over-constraint, with an error proportional to the axial strain the exact solution has there
        (docs: README "Accuracy and cost").  ``free_stretch=True`` leaves the neighbour free along the
        end tangent: position, direction and twist are held, the stretch is free.  Along a coordinate axis
        the neighbour's two transverse components are prescribed (exact); for any other tangent the end
        node is prescribed and the direction is held by a penalty (:class:`~isofin_fx.couples.EndHold`,
        k = ``hold_factor`` × max(EI, GJ)/ℓ of the end leg; the tilt it lets through is M/k, a fraction
        ~ ℓ/(hold_factor L) of the end rotations: docs/beams.md, measured).
        """
        nodes = self._patch_nodes(patch, end)
        e, nb = (nodes[0], nodes[1]) if end == "start" else (nodes[-1], nodes[-2])
        self.fix(e, (0, 1, 2, 3))
        comps = [0, 1, 2]
        if free_stretch:
            t = self.model.X[nb] - self.model.X[e]
            axis = int(np.argmax(np.abs(t)))
            if np.abs(np.delete(t, axis)).max() > 1e-12 * np.abs(t).max():
                if not (np.isfinite(hold_factor) and hold_factor > 0):
                    raise ValueError(f"hold_factor must be finite and > 0, got {hold_factor}")
                self.holds.append(end_hold(self.model, patch, end, hold_factor))
                return
            comps.remove(axis)
        self.fix(nb, comps)

    def pin(self, node, twist=True):
        """Pin a node (translations; and its twist unless ``twist=False``)."""
        self.fix(node, (0, 1, 2, 3) if twist else (0, 1, 2))

    def end_moment(self, patch, M, axis=(0, 0, 1), end="end"):
        """Moment M about ``axis`` at a patch end (see :class:`EndMoment`): a planar couple acting on the end
        chord's angle about the axis.  The axis must not be (nearly) along the end tangent — there the chord's
        projection has no angle; a moment with a component about the beam's own axis is a 3-D couple:
        :meth:`dead_moment` or :meth:`follower_moment`."""
        nodes = self._patch_nodes(patch, end)
        axis = np.asarray(axis, float)
        if axis.shape != (3,) or not np.isfinite(M) or np.linalg.norm(axis) == 0:
            raise ValueError("end moment needs a finite M and a non-zero 3-vector axis")
        axis = axis / np.linalg.norm(axis)
        e, prev = (nodes[-1], nodes[-2]) if end == "end" else (nodes[0], nodes[1])
        chord = self.model.X[e] - self.model.X[prev]
        sin = np.linalg.norm(np.cross(axis, chord)) / np.linalg.norm(chord)
        if sin < 1e-6:
            raise ValueError(f"end moment of patch {patch}: its axis {axis.tolist()} is along the end tangent "
                             f"(sin of the angle between them {sin:.1e}), where the chord angle about the axis is "
                             "undefined; a torque about the beam's axis needs a 3-D couple: "
                             "Scene.dead_moment or Scene.follower_moment")
        if end == "start":
            M = -M  # the chord start→next points into the patch: a positive moment turns it the other way
        self.moments.append(EndMoment(int(e), int(prev), axis, float(M)))

    def _couple(self, patch, moment, end, follower):
        self._patch_nodes(patch, end)
        m = np.asarray(moment, float)
        if m.shape != (3,) or not np.all(np.isfinite(m)):
            raise ValueError(f"an end moment needs a finite 3-vector, got {np.asarray(moment).tolist()}")
        fr = end_frame(self.model, patch, end)
        if follower:  # components in the reference end triad
            m = np.array([fr.T @ m, fr.A2 @ m, fr.A3 @ m])
        self.couples.append(EndCouple(fr, m, bool(follower)))
        return self.couples[-1]

    def dead_moment(self, patch, moment, end="end"):
        """Dead end moment: the spatial vector ``moment`` (3,) [force × length] at λ = 1, fixed in space,
        acting on the rotation of the end cross-section (bending and torsional parts; not conservative in
        3-D, see :mod:`isofin_fx.couples`).  Returns the :class:`~isofin_fx.couples.EndCouple`."""
        return self._couple(patch, moment, end, follower=False)

    def follower_moment(self, patch, moment, end="end"):
        """Follower end moment: ``moment`` (3,) is its spatial vector at the reference state (λ = 1); it turns
        with the end cross-section (fixed components in its director triad).  Returns the EndCouple."""
        return self._couple(patch, moment, end, follower=True)


def split_effects(name):
    """(DOF set, linearised) of an effect-set name: a key of ``EFFECTS``, ``"linearised"`` (spatial DOFs) or
    ``"<key>+linearised"``."""
    base, plus, mod = str(name).partition("+")
    if base == "linearised" and not plus:
        return "spatial", True
    if base not in EFFECTS or (plus and mod != "linearised"):
        raise ValueError(f"unknown effect set {name!r}; expected one of {list(EFFECTS) + ['linearised']}, "
                         "optionally as '<set>+linearised'")
    return base, bool(plus)


def infer_effects(scene):
    """The cheapest effect set that is exact for the scene, and the reason, as (name, reason).

    Inference picks a nonlinear set; ``linearised`` sets are used only when requested by name."""
    m = scene.model
    if scene.effects is not None:
        split_effects(scene.effects)
        return scene.effects, "requested"
    scale = max(1.0, np.abs(m.X).max())
    z = m.X[:, 2]
    flat = np.ptp(z) <= 1e-12 * scale
    z_loads = any(c in (2, 3) and v != 0 for (_, c), v in scene.forces.items())
    z_loads = z_loads or any(np.any(v[:, 2:] != 0) for _, v in scene.point_loads)
    z_disp = any(c == 2 and v != 0 for (_, c), v in scene.prescribed.items())
    moments_z = all(abs(abs(mo.axis[2]) - 1) < 1e-14 for mo in scene.moments) and all(
        _along_z(c.reference_moment()) for c in scene.couples)
    if flat and not z_loads and not z_disp and moments_z:
        return "planar", f"geometry, loads and supports lie in the plane z = {np.median(z) + 0.0:.6g}"
    straight = all(_is_straight(p.curve) for p in m.patches if p.role != "strip")
    iso = all(p.section.I2 == p.section.I3 for p in m.patches)
    torques = any(c == 3 and v != 0 for (_, c), v in scene.forces.items()) or \
        any(np.any(v[:, 3] != 0) for _, v in scene.point_loads) or \
        any(c == 3 and v != 0 for (_, c), v in scene.prescribed.items()) or \
        any(abs(abs(mo.axis[2]) - 1) >= 1e-14 for mo in scene.moments)
    joints = bool(m.joints) or bool(scene.couples)  # rotations of the whole section: the twist DOF is needed
    if straight and iso and not torques and not joints:
        return "torsion-free", "straight patches with isotropic sections and no applied twist"
    why = [w for w, c in (("curved patches", not straight), ("anisotropic sections", not iso),
                          ("applied twist or torque", torques),
                          ("rigid joints or 3-D end moments", joints)) if c]
    plane = _plane_normal(m.X, scale)
    if not flat and plane is not None:
        why.append(f"the geometry is planar with normal {np.round(plane, 6).tolist()}, not along z (the planar "
                   "DOFs are u_x, u_y: rotate the model into a plane z = c to use them)")
    elif flat:
        why.append("out-of-plane loads, supports or moments")
    return "spatial", "spatial kinematics needed: " + ", ".join(why or ["out-of-plane geometry"])


def _plane_normal(X, scale):
    """Unit normal (3,) of the plane that holds every point of X (n, 3) to 1e-12 · scale, or None."""
    d = X - X.mean(axis=0)
    _, s, vt = np.linalg.svd(d, full_matrices=False)
    if len(s) < 3 or s[-1] > 1e-12 * scale * np.sqrt(len(X)):
        return None
    n = vt[-1]
    return n * np.sign(n[np.argmax(np.abs(n))])


def _along_z(v):
    n = np.linalg.norm(v)
    return n == 0 or abs(abs(v[2]) - n) <= 1e-14 * n


def _is_straight(curve, tol=1e-10):
    P = curve.points
    d = P[-1] - P[0]
    L = np.linalg.norm(d)
    if L == 0:
        return False
    r = P - P[0]
    off = r - np.outer(r @ d / L**2, d)
    return np.abs(off).max() <= tol * L
