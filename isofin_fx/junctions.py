"""Fibre network → beam model: trimmed fibre patches, exact junction arcs, bending strips, undulation.

Construction (formulation.md §5.7 "Recommended junction", §6.3, §6.5), done by :func:`build_model`:

1. **Trim.**  One trim length for the whole network, ``delta = trim_factor * L_min`` with ``L_min`` the
   shortest (straight, node-to-node) fibre and ``trim_factor = 0.01`` (the reference code's value; for the
   shipped networks δ ≈ 3.0e-4).  At every junction J (interior node of valence ≥ 2) the end of fibre k
   moves to ``A_k = J + delta d_k`` (d_k the unit chord direction away from J).  Face nodes are never
   trimmed: all fibres ending at a face node share that one control point, which receives the boundary
   condition.  Dangling interior ends (valence 1) are not trimmed and stay free.
2. **Fibres** are created first (so that each end node A_k stores the fibre's tangent as its twist
   direction; every other patch touching A_k then gets the sign s = sign(t_patch · d_k), the sign-aware
   twist of §5.7).  A straight fibre is ``curves.line(A, B, degree=p, n_elements=n_el)`` with
   ``n_el = max(1, ceil(L/h))``, L the *trimmed* chord length, p = 5 and h = 0.025 by default.  Its
   control points sit at the Greville abscissae, so x(u) = A + u (B − A) is exactly linear with
   |X'| = L constant.  This differs from the reference code's placement (§6.3: cp 2 and cp n−1 at
   0.2·min(h, L) from the ends, the rest uniform along the chord), which gives a non-affine
   parametrisation whose speed |X'| varies along the fibre: the strain normalisations (1/|A_1|³) then
   vary from Gauss point to Gauss point and the element stiffnesses with them, and the basis is no longer
   the plain uniform B-spline one.  The Greville net is the standard, best-conditioned choice, and its
   first interior cp still sits h/5 from the end (the reference code's leg), so the strips are the same.
3. **Arcs.**  The directions d_k of a junction are ordered by angle in the junction's own plane (the
   plane normal to the principal axis of smallest second moment Σ d_k d_kᵀ); cyclically adjacent pairs
   (k, k+1) are joined by the exact circular arc ``curves.junction_arc(A_k, J, A_{k+1})`` (radius
   δ tan(α/2), cos α = d_k·d_{k+1}; 2 quadratic elements, knots [0,0,0,½,1,1,1]).  Valence 2 gives
   **one** arc; valence 3 the three pairs; valence ≥ 4 its cyclic ring.  Arcs have role ``"arc"`` and
   factor 100 (E_arc = 100 E, G_arc = 100 G); each arc **owns** its two interior control points and shares
   only A_k and A_{k+1} with the fibres.  Nearly collinear pairs (α → π) give a straight arc, which is
   fine; nearly overlapping pairs (α < ``min_angle``, default 10°) get no arc (counted in
   ``counts['skipped_arcs']``).
4. **Strips.**  Two per arc, one at each end: [C_k, A_k, P_k] with C_k the fibre control point next to
   A_k and P_k the arc's interior control point next to A_k.  C_k, A_k, P_k are collinear (the arc leaves
   along the fibre line), so each strip is straight; bending only, factor 100, with the fold-safe energy
   of straight strips (:func:`~isofin_fx.kernels.hinge_energy`: no spurious minimum at a 180° fold).

**Undulated fibres** (§6.5, :class:`Undulation`): in a per-fibre frame (n1 = chord direction, n2 =
normalise(n1 × random vector), n3 = n1 × n2) the centre line is

    x(s) = A + s (B − A) + a [sin(2π n_y s) n2 + sin(2π n_z s) n3],   s ∈ [0, 1],

with wave numbers n_y, n_z drawn independently and uniformly from the first k of (0.5, 1, 1.5, 2), k = 1
for L < 0.1, 2 for 0.1 ≤ L < 0.2, 3 for 0.2 ≤ L < 0.4, 4 for L ≥ 0.4 (L the straight untrimmed fibre
length).  The amplitude a is ``amplitude * L_trim`` (``relative=True``: the reference code, where it is
scaled by the trimmed chord) or ``amplitude`` itself (``relative=False``).  The paper's "amplitude 0.025"
is implemented by the reference code as the **relative** value (a ≈ 0.0035 for L = 0.14); the paper's
appendix estimate ℓ*/ℓ_b ≈ 40 only holds for an **absolute** a ≈ 0.025 (§10.5).  Both are supported, the
default is relative (the reference code's geometry).  The centre line is the global B-spline interpolation
(curves.interpolate, chord-length parameters in 3-D — the reference code ignores z there) of p + n_el
points at s_i = i/(p + n_el − 1) with both end derivatives along the chord (magnitude: the polyline
length), which gives n_el + 2 elements with non-uniform knots and end tangents along the chord, so the
junction arcs and strips stay straight and tangent.  Random numbers come from
``numpy.random.default_rng(seed)``, drawn fibre by fibre in network order (3 normals for the frame, then
i_y, i_z).
"""
from __future__ import annotations

import math
import numbers
import warnings
from dataclasses import dataclass, field

import numpy as np

from . import checks, curves
from .curves import Curve
from .model import Material, Model, circular_section
from .network import FibreNetwork

__all__ = ["Undulation", "Junction", "NetworkModel", "build_model", "junction_order", "undulated_fibre",
           "PERIODS", "PERIOD_LENGTHS"]

PERIODS = (0.5, 1.0, 1.5, 2.0)
"""Wave numbers of the reference code's undulation (Case1_1.mat 'period')."""

PERIOD_LENGTHS = (0.1, 0.2, 0.4)
"""Fibre-length thresholds: a fibre of length L may draw the first 1 + #{t <= L} wave numbers."""


@dataclass(frozen=True)
class Undulation:
    """Sinusoidal undulation of the fibres (formulation §6.5), see the module docstring.

    amplitude : a (relative to the trimmed chord if ``relative``, else absolute, box units).
    relative : True (reference code) or False (absolute amplitude).
    seed : seed of ``numpy.random.default_rng`` (frames and wave numbers).
    periods : optional (m, 2) wave numbers (n_y, n_z) per fibre, overriding the random draw (e.g. from a
        reference file's Segment_Period); the frames are still drawn.
    """

    amplitude: float = 0.025
    relative: bool = True
    seed: int = 0
    periods: object = None

    def __post_init__(self):
        a = self.amplitude
        if isinstance(a, bool) or not isinstance(a, numbers.Real) or not (0.0 <= a < math.inf):
            raise ValueError(f"undulation amplitude must be a finite number >= 0, got {a!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, numbers.Integral) or self.seed < 0:
            raise ValueError(f"undulation seed must be a non-negative integer, got {self.seed!r}")


@dataclass
class Junction:
    """One junction of the model.

    node : network node index of J; point : (3,) J; fibres : network fibre ids in arc order;
    directions : (n, 3) d_k in that order; end_nodes : model nodes A_k in that order;
    arcs : patch ids of its arcs; strips : patch ids of its strips; pairs : (k, k+1) index pairs of the
    arcs (into the ordered lists); angles : corner angle α of every cyclic pair (rad); skipped : pairs
    without an arc (α < min_angle).
    """

    node: int
    point: np.ndarray
    fibres: list
    directions: np.ndarray
    end_nodes: list
    arcs: list = field(default_factory=list)
    strips: list = field(default_factory=list)
    pairs: list = field(default_factory=list)
    angles: list = field(default_factory=list)
    skipped: list = field(default_factory=list)

    @property
    def valence(self):
        return len(self.fibres)


@dataclass
class NetworkModel:
    """A beam :class:`~isofin_fx.model.Model` built from a :class:`~isofin_fx.network.FibreNetwork`.

    model : the Model; network : the source network; radius, section, material : fibre properties;
    degree, h : fibre mesh parameters; delta, trim_factor : trim length and its factor;
    fibre_patch : (m,) patch id of each network fibre; fibre_ends : (m, 2) model node of each fibre end
    (network order of the ends); node_map : (n_net,) model node of each untrimmed network node (face nodes,
    dangling ends), −1 at junctions; junctions : list of :class:`Junction`; arcs, strips : patch ids;
    undulation : the Undulation used (or None), ``wave_numbers`` (m, 2) and ``frames`` (m, 3, 3) (rows n1,
    n2, n3 of each fibre's local frame) (undulated only);
    counts : summary numbers (see :func:`build_model`).
    """

    model: Model
    network: FibreNetwork
    radius: float
    section: object
    material: Material
    degree: int
    h: float
    delta: float
    trim_factor: float
    fibre_patch: np.ndarray
    fibre_ends: np.ndarray
    node_map: np.ndarray
    junctions: list
    arcs: list
    strips: list
    undulation: Undulation = None
    wave_numbers: np.ndarray = None
    frames: np.ndarray = None
    counts: dict = field(default_factory=dict)
    params: dict = field(default_factory=dict)
    excluded: tuple = ()

    def rebuild(self, exclude_fibres=()):
        """The same construction (same δ, frames, wave numbers) without the fibres ``exclude_fibres``
        (in addition to those already excluded).  It does not repeat this model's warnings
        (:class:`~isofin_fx.checks.ModelWarning`): the rebuilt model is a part of this one, so whatever it
        could warn about, this model's build already did (its ``counts`` still hold the figures)."""
        ex = tuple(sorted(set(self.excluded) | {int(i) for i in exclude_fibres}))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", checks.ModelWarning)
            return build_model(self.network, exclude_fibres=ex, **self.params)


def junction_order(directions):
    """Cyclic order of unit directions (n, 3) by angle in their own plane: the plane normal to the
    eigenvector of the smallest eigenvalue of Σ d_k d_kᵀ.  Returns (order (n,) int, normal (3,))."""
    d = np.asarray(directions, dtype=float)
    n = len(d)
    w, v = np.linalg.eigh(d.T @ d)
    normal = v[:, 0]
    if n <= 2:
        return np.arange(n), normal
    # in-plane basis from the direction least aligned with the normal
    k0 = int(np.argmin(np.abs(d @ normal)))
    e1 = d[k0] - (d[k0] @ normal) * normal
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(normal, e1)
    ang = np.arctan2(d @ e2, d @ e1)
    return np.argsort(ang, kind="stable"), normal


def _wave_numbers(L, rng):
    k = 1 + int(np.searchsorted(PERIOD_LENGTHS, L, side="right"))
    i = rng.integers(0, k, size=2)
    return PERIODS[i[0]], PERIODS[i[1]]


def undulated_fibre(A, B, degree, n_elements, amplitude, wave_numbers, n2):
    """Undulated fibre from A to B (see the module docstring) with absolute amplitude ``amplitude``,
    wave numbers (n_y, n_z) and in-plane axis n2 (⊥ chord, unit); n3 = n1 × n2.  Returns a Curve with
    ``n_elements + 2`` knot spans (non-uniform) and end tangents along the chord."""
    A, B = np.asarray(A, float), np.asarray(B, float)
    chord = B - A
    L = np.linalg.norm(chord)
    n1 = chord / L
    n3 = np.cross(n1, n2)
    npt = degree + n_elements
    s = np.linspace(0.0, 1.0, npt)
    ny, nz = wave_numbers
    pts = (A + s[:, None] * chord + amplitude * (np.sin(2 * np.pi * ny * s)[:, None] * n2
                                                  + np.sin(2 * np.pi * nz * s)[:, None] * n3))
    pts[0], pts[-1] = A, B  # exact ends (sin(2π n) with half-integer n is only ~1e-16)
    ell = np.linalg.norm(np.diff(pts, axis=0), axis=1).sum()
    return curves.interpolate(pts, degree, end_derivatives=(ell * n1, ell * n1))


def _line(A, B, degree, n_el):
    """curves.line with its end control points set exactly to A and B (line() computes the last one as
    A + 1·(B − A), which can differ from B by an ulp; face nodes must stay exactly on their face)."""
    c = curves.line(A, B, degree=degree, n_elements=n_el)
    P = c.points.copy()
    P[0], P[-1] = A, B
    return Curve(c.degree, c.knots, P, c.weights)


def build_model(network, radius=None, E=1e6, nu=0.2, degree=5, h=0.025, trim_factor=0.01,
                arc_factor=100.0, strip_factor=100.0, min_angle=10.0, undulation=None, delta=None,
                exclude_fibres=()):
    """Beam model of ``network`` with exact junctions (module docstring).

    Parameters
    ----------
    network : FibreNetwork.
    radius : fibre radius (default ``network.radius``; one of them must be set).
    E, nu : Young's modulus and Poisson ratio of the fibres (G = E / (2 (1 + ν))).
    degree, h : fibre degree p (≥ 2) and target element size (n_el = max(1, ceil(L_trim / h))).
    trim_factor : δ = trim_factor · L_min (ignored if ``delta`` is given).
    arc_factor, strip_factor : stiffness factors of arcs (E and G) and strips (E, bending only).
    min_angle : corner angle (degrees) below which a pair gets no arc.
    undulation : :class:`Undulation` or None (straight fibres).
    delta : explicit trim length (box units), overriding trim_factor · L_min.
    exclude_fibres : network fibre ids not to build (with the arcs and strips that touch them); δ, the
        junction ordering and the random undulation draws stay those of the full network, so the rest of
        the model is unchanged (used to drop unsupported parts, see ``boxload.box_scene``).
        ``fibre_patch`` and ``fibre_ends`` are −1 for excluded fibres.

    Returns a :class:`NetworkModel`; ``counts`` holds n_fibres, n_junctions, junctions_by_valence
    {valence: count}, arcs, strips, skipped_arcs, straight_arcs (α within 1e-6 of π), dangling_ends,
    shared_face_nodes, excluded_fibres, delta, L_min, n_nodes, n_patches (junction and arc counts are
    those of the built part), and the figures of the sanity checks (:mod:`isofin_fx.checks`):
    min_slenderness, max_shear_parameter, h_over_r, max_curvature_r, max_box_excursion, min_fibre_gap,
    close_fibre_pairs.

    Raises ValueError for bad parameters, a missing radius, a trim length that does not fit (δ must be
    below half of every fibre with two trimmed ends and below every fibre with one), fibres too thick for
    Euler–Bernoulli beams, and fibres that fold onto themselves or leave the box by more than their radius;
    warns (:class:`~isofin_fx.checks.ModelWarning`) about doubtful slenderness, element size, box excursion
    and fibres closer than their diameter (:mod:`isofin_fx.checks`).
    """
    if not isinstance(network, FibreNetwork):
        raise ValueError(f"network must be a FibreNetwork, got {type(network).__name__}")
    r = network.radius if radius is None else radius
    if r is None:
        raise ValueError("no fibre radius: pass radius= or set network.radius")
    if isinstance(r, bool) or not isinstance(r, numbers.Real) or not (0 < r < math.inf):
        raise ValueError(f"radius must be a positive finite number, got {r!r}")
    if isinstance(degree, bool) or not isinstance(degree, numbers.Integral) or degree < 2:
        raise ValueError(f"fibre degree must be an integer >= 2, got {degree!r}")
    for name, v in (("h", h), ("arc_factor", arc_factor), ("strip_factor", strip_factor)):
        if isinstance(v, bool) or not isinstance(v, numbers.Real) or not (0 < v < math.inf):
            raise ValueError(f"{name} must be a positive finite number, got {v!r}")
    if not isinstance(min_angle, numbers.Real) or not (0 <= min_angle < 180):
        raise ValueError(f"min_angle must be in [0, 180) degrees, got {min_angle!r}")
    if undulation is not None and not isinstance(undulation, Undulation):
        raise ValueError(f"undulation must be an Undulation or None, got {type(undulation).__name__}")
    params = dict(radius=radius, E=E, nu=nu, degree=degree, h=h, trim_factor=trim_factor,
                  arc_factor=arc_factor, strip_factor=strip_factor, min_angle=min_angle,
                  undulation=undulation, delta=delta)
    section = circular_section(float(r))
    material = Material(float(E), float(nu))
    excluded = np.zeros(network.n_fibres, dtype=bool)
    for i in exclude_fibres:
        if isinstance(i, bool) or not isinstance(i, numbers.Integral) or not (0 <= i < network.n_fibres):
            raise ValueError(f"exclude_fibres: {i!r} is not a fibre id in [0, {network.n_fibres})")
        excluded[int(i)] = True
    if excluded.all():
        raise ValueError("exclude_fibres removes every fibre")

    x, fib = network.nodes, network.fibres
    L = network.fibre_lengths
    L_min = float(L.min())
    figures = checks.check_slenderness(L[~excluded], float(r), float(nu), float(h), np.flatnonzero(~excluded))
    if delta is None:
        if isinstance(trim_factor, bool) or not isinstance(trim_factor, numbers.Real) or \
                not (0 < trim_factor < 0.5):
            raise ValueError(f"trim_factor must be in (0, 0.5), got {trim_factor!r}")
        delta = trim_factor * L_min
    elif not isinstance(delta, numbers.Real) or not (0 < delta < math.inf):
        raise ValueError(f"delta must be a positive finite number, got {delta!r}")
    delta = float(delta)
    is_junction = np.zeros(network.n_nodes, dtype=bool)
    is_junction[network.junction_nodes] = True
    n_trim = is_junction[fib].sum(axis=1)
    if np.any(n_trim * delta >= L * (1 - 1e-9)) or np.any(L - n_trim * delta < 1e-6 * L):
        raise ValueError(f"trim length delta={delta:.3e} does not fit the shortest fibres")

    periods = None
    if undulation is not None:
        rng = np.random.default_rng(int(undulation.seed))
        if undulation.periods is not None:
            periods = np.asarray(undulation.periods, dtype=float)
            if periods.shape != (len(fib), 2) or not np.isfinite(periods).all():
                raise ValueError(f"undulation periods must be a finite ({len(fib)}, 2) array, got "
                                 f"shape {periods.shape}")

    model = Model()
    node_map = np.full(network.n_nodes, -1, dtype=np.int64)
    fibre_patch = np.full(len(fib), -1, dtype=np.int64)
    fibre_ends = np.full((len(fib), 2), -1, dtype=np.int64)
    waves = np.zeros((len(fib), 2)) if undulation is not None else None
    frames = np.zeros((len(fib), 3, 3)) if undulation is not None else None
    for i, (a, b) in enumerate(fib.tolist()):
        d = (x[b] - x[a]) / L[i]
        A = x[a] + delta * d if is_junction[a] else x[a].copy()
        B = x[b] - delta * d if is_junction[b] else x[b].copy()
        Lt = float(np.linalg.norm(B - A))
        n_el = max(1, math.ceil(Lt / h - 1e-12))
        if undulation is None:
            if excluded[i]:
                continue
            curve = _line(A, B, int(degree), n_el)
        else:
            g = rng.standard_normal(3)
            n2 = np.cross(d, g)
            n2 /= np.linalg.norm(n2)
            wn = _wave_numbers(L[i], rng)
            if periods is not None:
                wn = tuple(periods[i])
            waves[i] = wn
            frames[i] = d, n2, np.cross(d, n2)
            amp = undulation.amplitude * Lt if undulation.relative else undulation.amplitude
            if excluded[i]:
                continue
            curve = (_line(A, B, int(degree), n_el) if amp == 0 else
                     undulated_fibre(A, B, int(degree), n_el, amp, wn, n2))
        shared = {}
        if node_map[a] >= 0:
            shared[0] = int(node_map[a])
        if node_map[b] >= 0:
            shared[curve.n_nodes - 1] = int(node_map[b])
        nodes = model.add_patch(curve, section, material, role="fibre", shared=shared, fibre=i)
        fibre_patch[i] = len(model.patches) - 1
        fibre_ends[i] = nodes[0], nodes[-1]
        if not is_junction[a]:
            node_map[a] = nodes[0]
        if not is_junction[b]:
            node_map[b] = nodes[-1]

    # incidences of each junction: (fibre, end 0/1)
    incid = {int(j): [] for j in network.junction_nodes}
    for i, (a, b) in enumerate(fib.tolist()):
        if a in incid:
            incid[a].append((i, 0))
        if b in incid:
            incid[b].append((i, 1))

    cos_min = math.cos(math.radians(min_angle))
    junctions, arcs, strips = [], [], []
    skipped = straight = 0
    for j, inc in incid.items():
        J = x[j]
        dirs = np.array([(x[fib[i, 1 - e]] - J) / L[i] for i, e in inc])
        order, _ = junction_order(dirs)
        inc = [inc[k] for k in order]
        dirs = dirs[order]
        if excluded[[i for i, _ in inc]].all():
            continue
        end_nodes = [int(fibre_ends[i, e]) for i, e in inc]
        jn = Junction(j, J.copy(), [i for i, _ in inc], dirs, end_nodes)
        n = len(inc)
        pairs = [(0, 1)] if n == 2 else [(k, (k + 1) % n) for k in range(n)]
        for k, m in pairs:
            c = float(np.clip(dirs[k] @ dirs[m], -1.0, 1.0))
            jn.angles.append(math.acos(c))
            if excluded[inc[k][0]] or excluded[inc[m][0]]:
                continue
            if c > cos_min:
                jn.skipped.append((k, m))
                skipped += 1
                continue
            if c < -1 + 1e-12:  # α within ~1e-6 of π: straight arc
                straight += 1
            Ak, Am = model.X[end_nodes[k]], model.X[end_nodes[m]]
            arc = curves.junction_arc(Ak, J, Am)
            an = model.add_patch(arc, section, material, role="arc", shared={0: end_nodes[k], 3: end_nodes[m]},
                                 factor=float(arc_factor))
            pid = len(model.patches) - 1
            jn.arcs.append(pid)
            jn.pairs.append((k, m))
            arcs.append(pid)
            for q, P in ((k, an[1]), (m, an[2])):
                i, e = inc[q]
                fn = model.patches[fibre_patch[i]].nodes
                C = fn[1] if e == 0 else fn[-2]
                sid = model.add_strip([C, end_nodes[q], P], section, material, factor=float(strip_factor))
                jn.strips.append(sid)
                strips.append(sid)
        junctions.append(jn)

    val = network.valence
    face = network.face_mask
    by_val = {}
    for jn in junctions:
        by_val[jn.valence] = by_val.get(jn.valence, 0) + 1
    counts = dict(n_fibres=int(len(fib)), n_junctions=len(junctions),
                  junctions_by_valence=dict(sorted(by_val.items())), arcs=len(arcs), strips=len(strips),
                  skipped_arcs=int(skipped), straight_arcs=int(straight),
                  dangling_ends=int((~face & (val == 1)).sum()),
                  shared_face_nodes=int((face & (val >= 2)).sum()), excluded_fibres=int(excluded.sum()),
                  delta=delta, L_min=L_min, n_nodes=int(model.n_nodes), n_patches=len(model.patches))
    nm = NetworkModel(model, network, float(r), section, material, int(degree), float(h), delta,
                      float(trim_factor), fibre_patch, fibre_ends, node_map, junctions, arcs, strips,
                      undulation, waves, frames, counts, params, tuple(np.flatnonzero(excluded).tolist()))
    counts.update(figures, **checks.check_geometry(nm))
    return nm
