"""Box boundary conditions on fibre-network beam models, their post-processing, and a run driver.

Modes (formulation.md §7).  Each face of the box [lo, hi] gets four prescribed values (u_x, u_y, u_z, θ)
or "free"; ``S`` stands for ``max_strain × (box side along the face normal)``, scaled by the load factor:

=====  ===================  ============  ==============  ============  ===================  ============
mode   x1                   x0            y1              y0            z1                   z0
=====  ===================  ============  ==============  ============  ===================  ============
UAX    (S, 0, 0, 0)         (0, 0, 0, 0)  free            free          free                 free
BIAX   (S, 0, 0, 0)         (0, 0, 0, 0)  (0, S, 0, 0)    (0, 0, 0, 0)  free                 free
SSX    (0, S, 0, 0)         (0, 0, 0, 0)  free            free          free                 free
PS     free                 free          (–, 0, –, 0)    (–, 0, –, 0)  (0, 0, S, 0)         (0, 0, 0, 0)
=====  ===================  ============  ==============  ============  ===================  ============

PS is the paper's orientation: z = 0 fixed, rollers on the y faces (u_y = 0, θ = 0), z = 1 displaced in z,
x faces free.  The displaced faces are grips: zero transverse displacement and zero twist.  Only the face
control points are constrained (pinned in bending, twist restrained), as in the reference code.

Face membership is exact: a model node belongs to a face when its reference coordinate lies within
``FACE_TOL`` (1e-9) × the largest box side of the face plane.  A node on an edge or corner belongs to
every face it lies on; where those faces prescribe different values for one component, the face whose
normal is that component wins (so a BIAX corner on x1 ∩ y1 moves by (S, S, 0)); any other conflict raises
ValueError.  Each constrained DOF is *owned* by one face (the winner, else the first in the order x0, x1,
y0, y1, z0, z1), and the reaction of a face is the sum of the internal forces f_int over the DOFs it owns
(``Problem.reactions`` over its nodes when no node is shared).  With no external loads the reactions of
all faces sum to −(residual on the free DOFs): the global balance of :func:`step_row`.

Results of a converged step (:func:`step_row`): the force on every constrained face, the nominal stress
σ/E = F/(A E) of each loaded face (A the face area of the reference box; for SSX the shear stress on x1),
the energies of fibres (role "fibre" only, arcs and strips excluded, §9) by term and their fractions, the
arc and strip energies, Newton iterations and times, ``min_tangent_cos`` (Problem.tangent_reversal
before the step's frames were rebased: the largest turn of a tangent within the step when frames are
rebased every step, the turn from the reference with ``NewtonOptions(rebase=None)``) and
``max_strip_kink`` [rad] (Problem.strip_kink: the largest kink a junction's bending strip lets through) and
``min_stretch`` (Problem.min_stretch: the smallest centreline stretch |x'|/|A1| of a fibre or arc; the
minimiser's iterates keep it ≥ 0.01).

Bridging fibres (§7): fibres whose two ends lie on two different constrained faces ("direct"), and chains
of two fibres through one junction that join two different constrained faces ("two-fibre").  They are
kept in the model (as in the reference code); each step reports the share of every loaded face's
reaction carried by their face ends (``bridge_share_*`` direct, ``bridge2_share_*`` two-fibre), and the
stress with both shares removed (``*_nobridge``: an estimate of what the rest of the network carries at
the grip, not a re-solve without them; ``NetworkModel.rebuild(exclude_fibres=...)`` gives that).
"""
from __future__ import annotations

import hashlib
import json
import math
import numbers
import resource
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import scipy.sparse as sp

from .io import Checkpoint, Sampler, StepTable, XDMFSeries, write_json
from .junctions import NetworkModel
from .model import ROLES
from .network import FACE_TOL
from .problem import Problem
from .report import restart, write_step
from .scene import Scene
from .solvers import ConvergenceError, NewtonOptions, solve

__all__ = ["FACES", "MODES", "GRIPS", "BoxLoad", "BoxRun", "face_nodes", "box_scene", "run_box_test", "unsupported_fibres",
           "bridging_fibres", "transition_strain"]

FACES = ("x0", "x1", "y0", "y1", "z0", "z1")
_FACE_AXIS = {f: (i // 2, i % 2) for i, f in enumerate(FACES)}
_S = "S"
MODES = {
    "UAX": {"x1": (_S, 0.0, 0.0, 0.0), "x0": (0.0, 0.0, 0.0, 0.0)},
    "BIAX": {"x1": (_S, 0.0, 0.0, 0.0), "x0": (0.0, 0.0, 0.0, 0.0),
             "y1": (0.0, _S, 0.0, 0.0), "y0": (0.0, 0.0, 0.0, 0.0)},
    "SSX": {"x1": (0.0, _S, 0.0, 0.0), "x0": (0.0, 0.0, 0.0, 0.0)},
    "PS": {"z1": (0.0, 0.0, _S, 0.0), "z0": (0.0, 0.0, 0.0, 0.0),
           "y1": (None, 0.0, None, 0.0), "y0": (None, 0.0, None, 0.0)},
}
"""Prescribed (u_x, u_y, u_z, θ) per constrained face; None = free, "S" = max_strain × side."""

_LOADED = {"UAX": [("x1", 0)], "BIAX": [("x1", 0), ("y1", 1)], "SSX": [("x1", 1)],
           "PS": [("z1", 2), ("y1", 1)]}
"""(face, component) of the stresses reported per mode: the driven faces, and PS's lateral y stress."""

_COMP = "xyz"


def _check_mode(mode):
    if not isinstance(mode, str) or mode.upper() not in MODES:
        raise ValueError(f"unknown box boundary-condition mode {mode!r}; expected one of {list(MODES)}")
    return mode.upper()


def _check_strain(max_strain):
    if isinstance(max_strain, bool) or not isinstance(max_strain, numbers.Real) or \
            not math.isfinite(max_strain):
        raise ValueError(f"max_strain must be a finite number, got {max_strain!r}")
    if max_strain == 0:
        raise ValueError("max_strain must be non-zero")
    if max_strain <= -1:
        raise ValueError(f"max_strain must be > -1 (a nominal strain of -1 or less inverts the box), got {max_strain}")
    return float(max_strain)


def face_nodes(X, box_lo, box_hi, face, tol=FACE_TOL):
    """Indices of the points X (n, 3) on ``face`` ("x0" … "z1") of the box: |X_a − plane| ≤ tol × the
    largest box side.  ValueError for an unknown face name."""
    if face not in _FACE_AXIS:
        raise ValueError(f"unknown face {face!r}; expected one of {list(FACES)}")
    lo, hi = np.asarray(box_lo, float), np.asarray(box_hi, float)
    X = np.asarray(X, dtype=float)
    if X.ndim != 2 or X.shape[1] != 3 or lo.shape != (3,) or hi.shape != (3,):
        raise ValueError(f"face_nodes needs points (n, 3) and box corners (3,), got {X.shape}, {lo.shape}, {hi.shape}")
    if not np.all(hi > lo):
        raise ValueError(f"box_hi must exceed box_lo in every coordinate, got {lo.tolist()} and {hi.tolist()}")
    if not (math.isfinite(tol) and tol >= 0):
        raise ValueError(f"face tolerance must be finite and >= 0, got {tol}")
    axis, side = _FACE_AXIS[face]
    plane = hi[axis] if side else lo[axis]
    return np.flatnonzero(np.abs(X[:, axis] - plane) <= tol * float((hi - lo).max()))


@dataclass
class BoxLoad:
    """Box boundary conditions of ``mode`` applied to a :class:`~isofin_fx.junctions.NetworkModel`.

    Attributes: mode, max_strain, nm (NetworkModel), box_lo, box_hi, faces {face: node ids on it},
    values {(node, comp): value at λ = 1}, owner {(node, comp): face}, loaded [(face, comp)], areas
    {face: area}, scene (the :class:`~isofin_fx.scene.Scene`), bridges (see :func:`bridging_fibres`),
    dropped (fibres removed as unsupported, see :func:`box_scene`).
    """

    mode: str
    max_strain: float
    nm: NetworkModel
    box_lo: np.ndarray
    box_hi: np.ndarray
    faces: dict
    values: dict
    owner: dict
    loaded: list
    areas: dict
    scene: Scene
    bridges: list = field(default_factory=list)
    dropped: list = field(default_factory=list)
    grip: str = "pin"

    def strain(self, lam):
        """Imposed (engineering or shear) strain at load factor λ."""
        return lam * self.max_strain


GRIPS = ("pin", "clamp")
BALANCE_FLAG = 1e-4  # face balance above which a progress line shows it (the hard-case tests' bound)


def _prescriptions(nm, mode, max_strain, grip="pin"):
    """(faces {face: nodes}, values {(node, comp): value}, owner {(node, comp): face}) of ``mode``;
    ``grip="clamp"`` also gives the fibre control point next to each face node the face node's
    prescribed translations (a clamped end, formulation §7), owned by the same face."""
    model = nm.model
    lo, hi = nm.network.box_lo, nm.network.box_hi
    side = hi - lo
    table = MODES[mode]
    faces = {f: face_nodes(model.X, lo, hi, f) for f in FACES}
    for f in table:
        if _S in table[f] and len(faces[f]) == 0:
            raise ValueError(f"mode {mode}: face {f} has no nodes to constrain")
    prescr = {}
    for f in FACES:
        if f not in table:
            continue
        axis = _FACE_AXIS[f][0]
        for c, v in enumerate(table[f]):
            if v is None:
                continue
            val = max_strain * float(side[axis]) if v == _S else float(v)
            for node in faces[f].tolist():
                prescr.setdefault((node, c), []).append((f, val))
    values, owner = {}, {}
    for (node, c), lst in prescr.items():
        vals = {v for _, v in lst}
        normal = [(f, v) for f, v in lst if _FACE_AXIS[f][0] == c]
        if len(vals) == 1:
            values[(node, c)] = lst[0][1]
            owner[(node, c)] = normal[0][0] if normal else lst[0][0]
            continue
        if len(normal) != 1:
            raise ValueError(f"mode {mode}: node {node} lies on faces {[f for f, _ in lst]} whose prescribed "
                             f"{_COMP[c] if c < 3 else 'twist'} values {sorted(vals)} conflict")
        owner[(node, c)], values[(node, c)] = normal[0]
    if grip == "clamp":
        extra = {}
        for p in nm.fibre_patch:
            if p < 0:
                continue
            nodes = model.patches[p].nodes
            for end, nb in ((nodes[0], nodes[1]), (nodes[-1], nodes[-2])):
                for c in range(3):
                    if (end, c) in values:
                        key = (int(nb), c)
                        v = values[(end, c)]
                        if key in values and values[key] != v or key in extra and extra[key][0] != v:
                            raise ValueError(f"mode {mode}: clamped grips prescribe node {nb} component {c} "
                                             "twice with different values (a fibre with one element "
                                             "between two faces?)")
                        extra[key] = (v, owner[(end, c)])
        for key, (v, f) in extra.items():
            values.setdefault(key, v)
            owner.setdefault(key, f)
    return faces, values, owner


def box_scene(nm, mode="BIAX", max_strain=0.5, effects=None, unsupported="drop", grip="pin"):
    """:class:`BoxLoad` (with its Scene) of ``mode`` on the network model ``nm`` (see the module docstring).

    unsupported : what to do with connected parts of the model whose constrained DOFs leave a rigid-body
        motion free (parts hanging from one face node, parts between two pins free to swing about the line
        through them, parts touching only free faces or only roller faces; :func:`unsupported_fibres`):
        mechanisms that make the tangent singular and carry no load.  "drop" (default): rebuild the model
        without their fibres (``nm.rebuild``; the rest of the model is unchanged) and list them in
        ``BoxLoad.dropped``; "raise": ValueError.

    grip : "pin" (default, the reference code: only the face control points are constrained — pinned in
        bending, twist restrained) or "clamp" (also the translations of the next control point of every
        fibre ending on a constrained face, so that the fibre's end tangent is held: a clamped end).

    Raises ValueError for an unknown mode or grip, a non-finite or zero strain, a driven face without nodes,
    conflicting prescriptions at an edge node, or (with unsupported="raise") an unsupported part.
    """
    if not isinstance(nm, NetworkModel):
        raise ValueError(f"expected a NetworkModel (junctions.build_model), got {type(nm).__name__}")
    mode = _check_mode(mode)
    max_strain = _check_strain(max_strain)
    if unsupported not in ("drop", "raise"):
        raise ValueError(f"unsupported must be 'drop' or 'raise', got {unsupported!r}")
    if grip not in GRIPS:
        raise ValueError(f"unknown grip {grip!r}; expected one of {GRIPS}")
    bad = unsupported_fibres(nm, mode, grip)
    dropped = []
    if bad:
        if unsupported == "raise":
            raise ValueError(f"mode {mode}: {len(bad)} fibres form part(s) of the model with fewer than 2 "
                             f"constrained nodes or a free rigid motion (a mechanism): "
                             f"{bad[:20]}{'…' if len(bad) > 20 else ''}")
        nm = nm.rebuild(bad)
        dropped = bad
        if unsupported_fibres(nm, mode, grip):  # pragma: no cover (removing whole parts cannot create new ones)
            raise ValueError(f"mode {mode}: unsupported parts remain after dropping {bad}")
    faces, values, owner = _prescriptions(nm, mode, max_strain, grip)
    lo, hi = nm.network.box_lo, nm.network.box_hi
    side = hi - lo
    scene = Scene(nm.model, effects=effects)
    by_node = {}
    for (node, c), v in values.items():
        by_node.setdefault(node, []).append((c, v))
    for node, cv in by_node.items():
        scene.fix(node, [c for c, _ in cv], [v for _, v in cv])
    areas = {f: float(np.prod(np.delete(side, _FACE_AXIS[f][0]))) for f in FACES}
    bl = BoxLoad(mode, max_strain, nm, lo.copy(), hi.copy(), faces, values, owner, list(_LOADED[mode]),
                 areas, scene, dropped=list(dropped), grip=grip)
    bl.bridges = bridging_fibres(nm, bl)
    return bl


def _components(model):
    """Connected components of the model's node graph (patches connect their nodes): (n_nodes,) labels."""
    rows, cols = [], []
    for p in model.patches:
        rows.append(p.nodes[:-1])
        cols.append(p.nodes[1:])
    r, c = np.concatenate(rows), np.concatenate(cols)
    g = sp.coo_matrix((np.ones(len(r)), (r, c)), shape=(model.n_nodes,) * 2)
    return sp.csgraph.connected_components(g, directed=False)[1]


def unsupported_fibres(nm, mode, grip="pin"):
    """Fibres (sorted ids) in connected parts of ``nm.model`` that ``mode``'s constraints do not hold:
    the 6 linearised rigid motions of the part (translations; rotations ω × (X − c) about the centre c
    of its constrained nodes, with the nodal twist ω·d) restricted to its constrained DOFs have rank < 6
    (smallest singular value below 1e-8 of the largest)."""
    mode = _check_mode(mode)
    model = nm.model
    _, values, _ = _prescriptions(nm, mode, 1.0, grip)
    label = _components(model)
    by_part = {}
    for (node, c) in values:
        by_part.setdefault(int(label[node]), []).append((node, c))
    bad = set(range(label.max() + 1)) - set(by_part)
    for part, dofs in by_part.items():
        nodes = np.array(sorted({n for n, _ in dofs}))
        ctr = model.X[nodes].mean(axis=0)
        rows = []
        for node, c in dofs:
            r = np.zeros(6)
            if c < 3:
                r[c] = 1.0
                for a in range(3):
                    r[3 + a] = np.cross(np.eye(3)[a], model.X[node] - ctr)[c]
            else:
                r[3:] = model.directions[node]
            rows.append(r)
        sv = np.linalg.svd(np.array(rows), compute_uv=False)
        if len(sv) < 6 or sv[-1] <= 1e-8 * sv[0]:
            bad.add(part)
    return sorted(int(model.patches[p].fibre) for p in nm.fibre_patch if p >= 0
                  and int(label[model.patches[p].nodes[0]]) in bad)


def bridging_fibres(nm, bl):
    """Fibres that join two different constrained faces: a list of dicts with kind ("direct": one fibre
    with both ends on constrained faces; "two-fibre": two fibres through one junction), fibres (ids),
    faces (the two faces), ends [(fibre, model node on the face)], length (sum of straight lengths)."""
    face_of = {}
    for f in MODES[bl.mode]:
        for n in bl.faces[f].tolist():
            face_of.setdefault(n, f)
    ends = nm.fibre_ends
    L = nm.network.fibre_lengths
    out = []
    on = [(face_of.get(int(a)), face_of.get(int(b))) for a, b in ends]
    for i, (fa, fb) in enumerate(on):
        if fa and fb and fa != fb:
            out.append(dict(kind="direct", fibres=[i], faces=[fa, fb],
                            ends=[(i, int(ends[i, 0])), (i, int(ends[i, 1]))], length=float(L[i])))
    for jn in nm.junctions:
        tips = []
        for i in jn.fibres:
            fa, fb = on[i]
            # the face end of a fibre at this junction (its other end)
            if nm.network.fibres[i, 0] == jn.node and fb:
                tips.append((i, fb, int(ends[i, 1])))
            elif nm.network.fibres[i, 1] == jn.node and fa:
                tips.append((i, fa, int(ends[i, 0])))
        for a in range(len(tips)):
            for b in range(a + 1, len(tips)):
                (i, fi, ni), (k, fk, nk) = tips[a], tips[b]
                if fi != fk:
                    out.append(dict(kind="two-fibre", fibres=[i, k], faces=[fi, fk], ends=[(i, ni), (k, nk)],
                                    length=float(L[i] + L[k]), junction=int(jn.node)))
    return out


# ------------------------------------------------------------------------------------------------------------
# step results
# ------------------------------------------------------------------------------------------------------------

def face_forces(bl, problem, f_int):
    """{face: (4,) force} of every constrained face: Σ f_int over the DOFs the face owns (x, y, z, torque)."""
    f = np.zeros((problem.n_nodes, 4))
    f[:, problem.comps] = np.asarray(f_int).reshape(problem.n_nodes, problem.bs)
    out = {face: np.zeros(4) for face in MODES[bl.mode]}
    for (node, c), face in bl.owner.items():
        out[face][c] += f[node, c]
    return out


def step_columns(bl):
    """The CSV columns of a box test on ``bl``: step, λ, strain; the faces' forces and nominal stresses (σ/E,
    also without the bridging fibres); the face balance; the fibres' energies and fractions; per step the
    solver's record: iterations, last residual, seconds (kernels + assembly, solves), the criterion that
    ended it, factorisations, negative pivots (at the accepted state, the most on the way), shifted
    iterations (inertia correction), mixed-tangent evaluations and their re-evaluations with the Hessian,
    snap-through and the energy it released, the failed tries before it; the geometry checks (tangent
    reversal, strip kink, smallest stretch, each with its patch)."""
    cols = ["step", "lam", "strain"]
    for face in MODES[bl.mode]:
        cols += [f"F_{face}_{a}" for a in _COMP]
    for face, c in bl.loaded:
        cols += [f"sigma_{face}_{_COMP[c]}_over_E", f"sigma_{face}_{_COMP[c]}_nobridge_over_E",
                 f"bridge_share_{face}_{_COMP[c]}", f"bridge2_share_{face}_{_COMP[c]}"]
    cols += ["balance_rel", "E_fibre_membrane", "E_fibre_bending", "E_fibre_torsion", "frac_membrane",
             "frac_bending", "frac_torsion", "frac_membrane_nobridge", "frac_bending_nobridge",
             "frac_torsion_nobridge", "E_arc", "E_strip", "iterations", "residual", "seconds",
             "t_kernel_assembly", "t_solve", "converged_by", "factorisations", "negative_pivots",
             "negative_pivots_max", "shifted", "mixed", "mixed_redone", "snap", "released_energy", "failed_tries",
             "failed_iterations", "failed_seconds", "min_tangent_cos", "min_tangent_cos_patch", "max_strip_kink",
             "max_strip_kink_patch", "min_stretch", "min_stretch_patch"]
    return cols


def step_row(bl, problem, res):
    """CSV row (dict) of one converged :class:`~isofin_fx.solvers.StepResult` (see :func:`step_columns`)."""
    E = bl.nm.material.E
    F = face_forces(bl, problem, res.f_int)
    row = dict(step=res.step, lam=res.lam, strain=bl.strain(res.lam))
    for face, v in F.items():
        for a in range(3):
            row[f"F_{face}_{_COMP[a]}"] = v[a]
    total = sum(v[:3] for v in F.values())
    scale = max(max(np.abs(v[:3]).max() for v in F.values()), 1e-300)
    row["balance_rel"] = float(np.abs(total).max() / scale) if res.lam != 0 else 0.0
    shares = _bridge_shares(bl, problem, res, F)
    for face, c in bl.loaded:
        key = f"{face}_{_COMP[c]}"
        sig = F[face][c] / (bl.areas[face] * E)
        row[f"sigma_{key}_over_E"] = sig
        row[f"sigma_{key}_nobridge_over_E"] = sig * (1.0 - shares["direct"][(face, c)]
                                                     - shares["two-fibre"][(face, c)])
        row[f"bridge_share_{key}"] = shares["direct"][(face, c)]
        row[f"bridge2_share_{key}"] = shares["two-fibre"][(face, c)]
    e = np.asarray(res.energy)
    ef = e[ROLES.index("fibre")]
    tot = ef.sum() if res.lam != 0 else 0.0  # the reference state holds round-off energy only
    row.update(E_fibre_membrane=ef[0], E_fibre_bending=ef[1], E_fibre_torsion=ef[2],
               frac_membrane=ef[0] / tot if tot > 0 else math.nan,
               frac_bending=ef[1] / tot if tot > 0 else math.nan,
               frac_torsion=ef[2] / tot if tot > 0 else math.nan,
               E_arc=e[ROLES.index("arc")].sum(), E_strip=e[ROLES.index("strip")].sum(),
               **_fractions_without_bridges(bl, problem, res, ef),
               iterations=res.iterations, residual=res.residuals[-1] if res.residuals else 0.0,
               seconds=res.seconds, t_kernel_assembly=res.timings.get("kernel_assembly", 0.0),
               t_solve=res.timings.get("solve", 0.0), converged_by=res.timings.get("criterion", ""),
               released_energy=res.timings.get("released", 0.0),
               **{k: res.timings.get(k, 0) for k in ("factorisations", "negative_pivots", "negative_pivots_max",
                                                      "shifted", "mixed", "mixed_redone", "snap", "failed_tries",
                                                      "failed_iterations", "failed_seconds")})
    turn = res.timings.get("tangent_reversal")
    row["min_tangent_cos"], row["min_tangent_cos_patch"] = problem.tangent_reversal(res.U) if turn is None else turn
    row["max_strip_kink"], row["max_strip_kink_patch"] = problem.strip_kink(res.U)
    row["min_stretch"], row["min_stretch_patch"] = problem.min_stretch(res.U)
    return row


def _fractions_without_bridges(bl, problem, res, ef):
    """Fibre energy fractions over the fibres that are not part of a bridging path (the fractions of the
    rest of the network; equal to the plain ones when there are no bridges)."""
    keys = ("frac_membrane_nobridge", "frac_bending_nobridge", "frac_torsion_nobridge")
    if res.lam == 0:
        return dict.fromkeys(keys, math.nan)
    e = ef.copy()
    patches = {int(bl.nm.fibre_patch[i]) for b in bl.bridges for i in b["fibres"]}
    if patches:
        for g, En in zip(problem.groups, problem.element_energies(res.U)):
            sel = np.isin(g.patch, list(patches))
            e = e - En[sel].sum(axis=0)
    tot = e.sum()
    return {k: (v / tot if tot > 0 else math.nan) for k, v in zip(keys, e)}


def _bridge_shares(bl, problem, res, F):
    """{kind: {(face, comp): share}}: the part of each loaded face's reaction carried by the face ends of
    the bridging fibres of that kind (their own element forces at their face nodes)."""
    out = {}
    for kind in ("direct", "two-fibre"):
        br = [b for b in bl.bridges if b["kind"] == kind]
        shares = {fc: 0.0 for fc in bl.loaded}
        if br and res.step > 0:
            fibres = {i for b in br for i in b["fibres"]}
            pf = problem.patch_forces(res.U, [bl.nm.fibre_patch[i] for i in fibres])
            pnodes = {int(n) for i in fibres for n in bl.nm.model.patches[bl.nm.fibre_patch[i]].nodes}
            for face, c in bl.loaded:
                nodes = {n for n in pnodes if bl.owner.get((n, c)) == face}
                own = float(sum(pf[n, c] for n in nodes))
                shares[(face, c)] = own / F[face][c] if F[face][c] != 0 else 0.0
        out[kind] = shares
    return out


def transition_strain(strain, frac_membrane, level=0.5):
    """First strain at which the membrane fraction exceeds ``level`` (linear interpolation between steps),
    or None if it never does."""
    s, f = np.asarray(strain, float), np.asarray(frac_membrane, float)
    ok = np.isfinite(f)
    s, f = s[ok], f[ok]
    above = np.flatnonzero(f > level)
    if len(above) == 0:
        return None
    k = int(above[0])
    if k == 0:
        return float(s[0])
    return float(s[k - 1] + (level - f[k - 1]) * (s[k] - s[k - 1]) / (f[k] - f[k - 1]))


# ------------------------------------------------------------------------------------------------------------
# sampled polyline of the model (XDMF, pictures)
# ------------------------------------------------------------------------------------------------------------

# ------------------------------------------------------------------------------------------------------------
# driver
# ------------------------------------------------------------------------------------------------------------

@dataclass
class BoxRun:
    """Outcome of :func:`run_box_test`: rows (list of step dicts), columns, summary (dict), the BoxLoad,
    the Problem, the StepResults, and ``error`` (the ConvergenceError report if the run stopped early)."""

    rows: list
    columns: list
    summary: dict
    load: BoxLoad
    problem: Problem
    results: list
    error: dict = None

    def column(self, name):
        return np.array([r[name] for r in self.rows], dtype=float)


def _last_error(res):
    """': <why the last failed try of the step failed>' (its message up to the first parenthesis), or '' for
    a step read back from a checkpoint, which keeps the counts only."""
    errors = res.timings.get("failed_errors")
    return f": {errors[-1].split(' (')[0]}" if errors else ""


def _peak_rss_mb():
    kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return kb / 1024.0 if sys.platform != "darwin" else kb / 2**20


def _run_identity(bl, problem):
    """What a checkpoint of a box run must match to be continued: the load, the DOF layout and a hash of the
    model's nodes (reference positions and twist directions) and of the node numbers of its patches."""
    model = bl.nm.model
    digest = hashlib.sha256(np.ascontiguousarray(model.X, dtype=float).tobytes())
    digest.update(np.ascontiguousarray(model.directions, dtype=float).tobytes())
    for pt in model.patches:
        digest.update(np.ascontiguousarray(pt.nodes, dtype=np.int64).tobytes())
    return dict(mode=bl.mode, max_strain=float(bl.max_strain), grip=bl.grip, effects=str(problem.effects),
                n_nodes=int(problem.n_nodes), n_dofs=int(problem.n_dofs), model_sha256=digest.hexdigest())


def run_box_test(nm, mode="BIAX", max_strain=0.5, n_steps=100, out_dir=None, name="run", options=None,
                 progress=True, xdmf=True, xdmf_every=1, energy_density=True, effects=None, stream=None,
                 unsupported="drop", grip="pin", comm=None, restart=False):
    """Run a box test on ``nm`` and write its results (on ``comm``, default MPI.COMM_WORLD).

    Load stepping (``n_steps`` nominal increments to ``max_strain``) by ``solvers.solve`` with
    ``options`` (default ``NewtonOptions.for_networks()``).  Each converged step is appended to ``out_dir/name.csv`` (one flushed row per
    step, columns :func:`step_columns`), its state to the checkpoint ``out_dir/name.checkpoint/`` (written
    first: :func:`isofin_fx.report.write_step`, one fsynced file per step, ~16 bytes × n_dofs) and, if ``xdmf``,
    every ``xdmf_every``-th step (and the last) to
    the XDMF series ``out_dir/name.xdmf`` (every patch sampled at 8 segments per element; point fields
    displacement (3) and twist; cell fields role (0 beam, 1 fibre, 2 arc, 3 strip), fibre id, and the
    energy densities per reference length by term if ``energy_density``); a progress line per step goes to
    ``stream`` (stdout) when ``progress`` (the failed tries before a step, if any; the face balance
    ``balance_rel`` where it exceeds ``BALANCE_FLAG``, 1e-4 — the stresses of that step are uncertain at that
    level, as after a step ended by the loose "paper" criterion; the steps a restart
    replays are marked).  With ``out_dir=None`` nothing is written.

    ``restart=True`` continues the run whose checkpoint is in ``out_dir`` (killed, stopped by a failed step, or
    finished) with the same network, load and ``n_steps``, and ``options`` that may differ (e.g. to pass a
    step that stopped it): its steps are read back and written again to the CSV and XDMF, and the run goes on
    from the last (:func:`isofin_fx.solvers.solve` with ``history``); ValueError if the checkpoint belongs to
    another network, load or DOF layout (``out_dir/name.checkpoint/run.json``).

    Returns a :class:`BoxRun`; a step that fails after every cut-back ends the run early (its report is
    in ``BoxRun.error`` and in the summary), every finished step is kept.
    """
    if isinstance(n_steps, bool) or not isinstance(n_steps, numbers.Integral) or n_steps < 1:
        raise ValueError(f"n_steps must be an integer >= 1, got {n_steps!r}")
    if isinstance(xdmf_every, bool) or not isinstance(xdmf_every, numbers.Integral) or xdmf_every < 1:
        raise ValueError(f"xdmf_every must be an integer >= 1, got {xdmf_every!r}")
    stream = stream or sys.stdout
    t_start = time.perf_counter()
    bl = box_scene(nm, mode, max_strain, effects=effects, unsupported=unsupported, grip=grip)
    nm = bl.nm
    t0 = time.perf_counter()
    problem = Problem(bl.scene) if comm is None else Problem(bl.scene, comm=comm)
    t_setup = time.perf_counter() - t0
    root = problem.comm.rank == 0  # under MPI: rank 0 writes the CSV/JSON and prints; XDMF is collective
    progress = progress and root
    cols = step_columns(bl)
    rows = []
    table = series = sampler = checkpoint = None
    history = []
    if restart and out_dir is None:
        raise ValueError("restart=True needs the out_dir of the run to continue")
    if out_dir is not None:
        out_dir = Path(out_dir)
        cpath = out_dir / f"{name}.checkpoint"
        identity = _run_identity(bl, problem)
        if restart:
            history = _restart_box_run(cpath, identity, problem)
            problem.comm.barrier()  # every rank has read the steps before rank 0 drops any later ones
        if root:
            checkpoint = Checkpoint(cpath, first_step=history[-1].step if history else 0)
            write_json(cpath / "run.json", identity)
        table = StepTable(out_dir / f"{name}.csv", cols) if root else None
        if xdmf:
            sampler = Sampler(nm.model)
            series = XDMFSeries(out_dir / f"{name}.xdmf", sampler.points, sampler.segments, comm=problem.comm)
    t_write = [0.0]
    last = [None]

    written = dict(t=None, n=0, failed=None)

    def write_xdmf(res):
        # the XDMF time is the strain: skip steps that advanced it by less than 1e-7 of max_strain (cut-backs
        # at an instability), which a viewer could not tell apart from the step before
        tval = float(bl.strain(res.lam))
        if written["failed"] or (written["t"] is not None and
                                 abs(tval - written["t"]) < 1e-7 * abs(bl.max_strain)):
            return
        t = time.perf_counter()
        cf = dict(role=sampler.role, fibre=sampler.fibre)
        if energy_density:
            ed = sampler.energy_density(problem, res.U)
            cf.update(energy_membrane=ed[:, 0], energy_bending=ed[:, 1], energy_torsion=ed[:, 2])
        try:
            series.write(tval, dict(displacement=sampler.displacement(res.U), twist=sampler.twist(res.U)), cf)
            written.update(t=tval, n=written["n"] + 1)
        except RuntimeError as err:  # keep the run (and the CSV) going; report it
            written["failed"] = f"XDMF output stopped at strain {tval}: {err}"
            print(f"[{name}] {written['failed']}", file=stream, flush=True)
        t_write[0] += time.perf_counter() - t

    kept = []

    def callback(res, replay=False):
        if checkpoint is not None and not replay:  # the state first: CSV and XDMF never hold a step it has not
            t = time.perf_counter()
            write_step(checkpoint, res, problem)
            t_write[0] += time.perf_counter() - t
        row = step_row(bl, problem, res)
        rows.append(row)
        kept.append(res)
        last[0] = res
        if table is not None:
            t = time.perf_counter()
            table.append(row)
            t_write[0] += time.perf_counter() - t
        if series is not None and (res.step % xdmf_every == 0):
            write_xdmf(res)
        if progress:
            sig = "  ".join(f"σ{_COMP[c]}/E={row[f'sigma_{f}_{_COMP[c]}_over_E']:.3e}" for f, c in bl.loaded)
            print(f"[{name}] step {res.step:3d}  strain {100 * row['strain']:6.2f}%  {sig}  "
                  f"mem/ben/tor {row['frac_membrane']:.3f}/{row['frac_bending']:.3f}/{row['frac_torsion']:.3f}"
                  f"  its {res.iterations:2d}  {res.seconds:6.2f}s"
                  + (f"  (failed: {row['failed_tries']} tries, {row['failed_iterations']} its, "
                     f"{row['failed_seconds']:.1f}s{_last_error(res)})" if row["failed_tries"] else "")
                  + (f"  (face balance {row['balance_rel']:.1e})" if row["balance_rel"] > BALANCE_FLAG else "")
                  + ("  (replayed from the checkpoint)" if replay else ""), file=stream, flush=True)

    for res in history:
        callback(res, replay=True)
    error = None
    try:
        solve(problem, n_steps=n_steps, options=options or NewtonOptions.for_networks(), callback=callback,
              history=history)
    except ConvergenceError as err:
        error = dict(err.report)
        if progress:
            print(f"[{name}] stopped: {err}", file=stream, flush=True)
    if series is not None and last[0] is not None and last[0].step % xdmf_every != 0:
        write_xdmf(last[0])
    if series is not None:
        series.close()
    wall = time.perf_counter() - t_start
    summary = summarise(bl, problem, rows, wall, t_setup, t_write[0], error, replayed=len(history))
    summary["xdmf_steps"] = written["n"]
    summary["xdmf_error"] = written["failed"]
    if out_dir is not None and root:
        write_json(Path(out_dir) / f"{name}_summary.json", summary)
    return BoxRun(rows, cols, summary, bl, problem, kept, error)


def _restart_box_run(path, identity, problem):
    """The StepResults of the box run checkpointed in ``path`` (:func:`isofin_fx.report.restart`), after
    checking that it is the run described by ``identity`` (:func:`_run_identity`)."""
    try:
        saved = json.loads((Path(path) / "run.json").read_text())
    except FileNotFoundError:
        raise FileNotFoundError(f"no box-run checkpoint to restart from in {str(path)!r} (no run.json)") from None
    differ = [f"{k} {saved.get(k)!r} (checkpoint) vs {v!r} (this run)" for k, v in identity.items()
              if saved.get(k) != v]
    if differ:
        raise ValueError(f"checkpoint {str(path)!r} belongs to another run: " + "; ".join(differ))
    return restart(path, problem)


def _interp(strain, y, at):
    s, y = np.asarray(strain, float), np.asarray(y, float)
    if len(s) == 0 or at > s.max() * (1 + 1e-12) or at < s.min():
        return None
    return float(np.interp(at, s, y))


def summarise(bl, problem, rows, wall, t_setup=0.0, t_write=0.0, error=None, replayed=0):
    """Summary dict of a run (strains in absolute units, e.g. 0.1 = 10 %); ``replayed``: the number of rows
    read back from a checkpoint (a restart), which the Problem's timers (``split_per_iteration``) did not see."""
    strain = np.array([r["strain"] for r in rows])
    steps = rows[1:]
    its = np.array([r["iterations"] for r in steps], dtype=float)
    tk = sum(r["t_kernel_assembly"] for r in steps)
    ts = sum(r["t_solve"] for r in steps)
    n_it = int(its.sum())
    n_new = int(sum(r["iterations"] for r in rows[max(replayed, 1):]))  # the iterations this Problem timed
    n_eval = n_it + len(steps)  # one more evaluation than solves per step
    out = dict(mode=bl.mode, grip=bl.grip, max_strain=bl.max_strain, n_dofs=int(problem.n_dofs), effects=problem.effects,
               n_nodes=int(problem.n_nodes), counts=bl.nm.counts, radius=bl.nm.radius, E=bl.nm.material.E,
               nu=bl.nm.material.nu, degree=bl.nm.degree, h=bl.nm.h,
               undulation=None if bl.nm.undulation is None else dict(
                   amplitude=bl.nm.undulation.amplitude, relative=bl.nm.undulation.relative,
                   seed=bl.nm.undulation.seed),
               face_nodes={f: int(len(bl.faces[f])) for f in MODES[bl.mode]},
               n_steps_converged=len(steps), final_strain=float(strain[-1]) if len(strain) else 0.0,
               newton_iterations=n_it, iterations_per_step=float(its.mean()) if len(its) else None,
               max_iterations=int(its.max()) if len(its) else None,
               wall_time=wall, setup_time=t_setup, write_time=t_write,
               time_kernel_assembly=tk, time_solve=ts,
               # the Newton tries that failed (in failed attempts and before the converging try of a step)
               failed_iterations=int(sum(r["failed_iterations"] for r in steps)),
               time_failed=float(sum(r["failed_seconds"] for r in steps)),
               time_per_iteration_kernel_assembly=tk / max(n_eval, 1),
               time_per_iteration_solve=ts / max(n_it, 1),
               # the Problem's counters over the whole run (failed attempts, residual-only evaluations and
               # noise probes included) per accepted Newton iteration: kernels, assembly, constraints +
               # factorisation, back substitution
               restarted_from_step=replayed - 1 if replayed else None,
               split_per_iteration={k: v / max(n_new, 1) for k, v in dict(
                   kernel=problem.timings["kernel"], assembly=problem.timings["assembly"],
                   factorisation=problem.timings["factor"],
                   back_substitution=problem.timings["solve"] - problem.timings["factor"]).items()},
               problem_timings=dict(problem.timings),
               peak_rss_mb=_peak_rss_mb(),
               max_balance_rel=float(max((r["balance_rel"] for r in steps), default=0.0)),
               min_tangent_cos=float(min((r["min_tangent_cos"] for r in rows), default=1.0)),
               max_strip_kink=float(max((r["max_strip_kink"] for r in rows), default=0.0)),
               min_stretch=float(min((r["min_stretch"] for r in rows), default=1.0)),
               converged_by={k: sum(1 for r in steps if r.get("converged_by") == k)
                             for k in sorted({r.get("converged_by", "") for r in steps})},
               bridges=[{k: v for k, v in b.items()} for b in bl.bridges],
               dropped_fibres=list(bl.dropped),
               error=error)
    if len(steps):
        fm = [r["frac_membrane"] for r in rows]
        out["transition_strain"] = transition_strain(strain, fm)
        out["transition_strain_nobridge"] = transition_strain(strain, [r["frac_membrane_nobridge"] for r in rows])
        for face, c in bl.loaded:
            key = f"sigma_{face}_{_COMP[c]}_over_E"
            out[key] = {f"{int(round(100 * a))}%": _interp(strain, [r[key] for r in rows], a)
                        for a in (0.02, 0.05, 0.1, 0.2, 0.5)}
            for pre in ("bridge", "bridge2"):
                sh = [abs(r[f"{pre}_share_{face}_{_COMP[c]}"]) for r in steps]
                out[f"max_{pre}_share_{face}_{_COMP[c]}"] = float(max(sh)) if sh else 0.0
        for suffix in ("", "_nobridge"):
            out["fractions_at" + suffix] = {
                f"{100 * a:g}%": {t: _interp(strain, [r[f"frac_{t}{suffix}"] for r in rows], a)
                                  for t in ("membrane", "bending", "torsion")}
                for a in (0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5)}
    return out
