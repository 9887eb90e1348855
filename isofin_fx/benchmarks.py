"""The single-beam benchmarks of benchmarks.md as functions: scene builders, runs and reference values.

Each ``*_scene`` function builds a :class:`~isofin_fx.scene.Scene`; each ``run_*`` solves it and returns a
dict of the key numbers (with the reference values next to them).  Demos, tests and the work-precision
study all call these, so a set-up is written once.
"""
import time

import numpy as np
from scipy.optimize import brentq

from . import curves, nurbs
from .model import Material, Model, Section, circular_section, rectangular_section
from .problem import Problem
from .scene import Scene
from .solvers import arc_length, solve


def straight_patch(L, degree, n_elements, direction=(1.0, 0.0, 0.0)):
    """Straight patch from the origin, length L, uniform knots, linear parametrisation."""
    d = np.asarray(direction, float)
    return curves.refine(curves.elevate_degree(curves.line([0, 0, 0], L * d / np.linalg.norm(d)), degree - 1),
                         n_elements)


def cantilever_scene(force=(0.0, 0.0, 0.0), torque=0.0, L=1.0, degree=3, n_elements=1, radius=1e-2, E=1e6,
                     nu=0.3, direction=(1.0, 0.0, 0.0), effects=None):
    """Straight cantilever of circular section from the origin along ``direction``, clamped there, with a dead
    tip force (3,) and a twist torque at λ = 1.  Returns (scene, tip node)."""
    m = Model()
    n = m.add_patch(straight_patch(L, degree, n_elements, direction), circular_section(radius), Material(E, nu))
    s = Scene(m, effects=effects)
    s.clamp(0)
    s.load(n[-1], (0, 1, 2, 3), (*force, torque))
    return s, int(n[-1])


def cable_net_scene(rings=4, span=1.0, sag=0.1, radius=1e-2, E=1e6, load=-1.0, effects=None):
    """Hanging net of straight two-node bars (degree 1: no bending, twist decoupled from translations).

    A hexagonal patch of a triangular lattice with ``rings`` rings of spacing span/(2·rings) lifted onto
    z = −sag·(1 − ρ²/ρ_max²); the outer ring is pinned, the inner nodes share a dead load ``load`` along z
    equally.  Returns (scene, apex node)."""
    a = span / (2 * rings)
    qr = [(q, r) for q in range(-rings, rings + 1) for r in range(-rings, rings + 1) if abs(q + r) <= rings]
    index = {v: i for i, v in enumerate(qr)}
    xy = np.array([[a * (q + r / 2), a * r * np.sqrt(3) / 2] for q, r in qr])
    P = np.c_[xy, -sag * (1 - (xy**2).sum(axis=1) / (rings * a) ** 2)]
    sec, mat = circular_section(radius), Material(E, 0.3)
    m = Model()
    node = np.full(len(qr), -1)
    for i, (q, r) in enumerate(qr):
        for dq, dr in ((1, 0), (0, 1), (-1, 1)):
            j = index.get((q + dq, r + dr))
            if j is None:
                continue
            ends = (i, j)
            nodes = m.add_patch(curves.line(P[i], P[j]), sec, mat,
                                shared={k: node[v] for k, v in enumerate(ends) if node[v] >= 0})
            node[list(ends)] = nodes
    s = Scene(m, effects=effects)
    outer = np.array([max(abs(q), abs(r), abs(q + r)) == rings for q, r in qr])
    s.pin(node[outer])
    for k in node[~outer]:
        s.load(k, (2,), load / np.count_nonzero(~outer))
    return s, int(node[index[(0, 0)]])


# ---------------------------------------------------------------------------------------------------------
# mainspring (benchmarks.md §1)
def mainspring_exact(f, L, EI, EA):
    """Exact tip (x, y) and rotation of this model's cantilever under the end moment M = f·2πEI/L.

    Bauer's bending measure couples stretch and curvature (formulation.md §2): with φ = dθ/dS the
    stationarity of ½EA ε² + ½EI λ² φ² − M φ per unit length gives φ = M/(EI λ²) and
    λ² = 1 − 2 (EI/EA) φ², a circle of radius λ/φ.  For EI/EA → 0 this is the inextensible elastica."""
    M = f * 2 * np.pi * EI / L
    if M == 0:
        return np.array([L, 0.0]), 0.0
    lam = brentq(lambda s: s * s - 1 + 2 * EI / EA * (M / (EI * s * s)) ** 2, 0.5, 1.0 + 1e-12)
    phi = M / (EI * lam**2)
    return np.array([lam / phi * np.sin(phi * L), lam / phi * (1 - np.cos(phi * L))]), phi * L


def mainspring_scene(degree=6, n_elements=10, patches=1, radius=1e-3, L=1.0, E=1e6, turns=1.0,
                     strip_factor=100.0, effects=None, free_stretch=False):
    """Cantilever on the x axis, clamped at x = 0, end moment M = turns·2πEI/L about z.
    ``free_stretch``: see :meth:`~isofin_fx.scene.Scene.clamp`."""
    sec, mat = circular_section(radius), Material(E, 0.3)
    m = Model()
    pieces = [curves.refine(curves.elevate_degree(curves.line([k * L / patches, 0, 0],
                                                              [(k + 1) * L / patches, 0, 0]), degree - 1),
                            n_elements) for k in range(patches)]
    last = _chain(m, pieces, sec, mat, strip_factor)
    s = Scene(m, effects=effects)
    s.clamp(0, "start", free_stretch=free_stretch)
    s.end_moment(last, turns * 2 * np.pi * E * sec.I3 / L, axis=(0, 0, 1))
    return s


def _chain(model, pieces, section, material, strip_factor):
    """Add curves end to end, sharing the joint nodes and joining each pair by a bending strip; returns the
    patch index of the last curve."""
    prev = None
    for c in pieces:
        model.add_patch(c, section, material, shared=None if prev is None else {0: model.patches[prev].nodes[-1]})
        k = len(model.patches) - 1
        if prev is not None:
            model.join(prev, k, factor=strip_factor)
        prev = k
    return prev


def _solve(pb, n_steps, options=None, writer=None):
    """solve() with an optional :class:`~isofin_fx.report.RunWriter` (step output, restart)."""
    return solve(pb, n_steps=n_steps, options=options, callback=writer,
                 history=writer.start(pb) if writer is not None else None)


def run_mainspring(n_steps=8, options=None, n_gauss=None, writer=None, **kw):
    """Roll-up: tip errors against :func:`mainspring_exact` at every converged step (Newton ``options``,
    ``n_gauss`` Gauss points per span; ``kw`` go to :func:`mainspring_scene`).  ``writer``: a
    :class:`~isofin_fx.report.RunWriter` for the steps (and restart), in this and the other ``run_*``."""
    s = mainspring_scene(**kw)
    t0 = time.perf_counter()
    pb = Problem(s, n_gauss=n_gauss)
    res = _solve(pb, n_steps, options, writer)
    m, sec, E = s.model, s.model.patches[0].section, s.model.patches[0].material.E
    L = np.ptp(m.X[:, 0])
    tip, prev = s.moments[0].end, s.moments[0].prev
    turns = s.moments[0].M / (2 * np.pi * E * sec.I3 / L)
    rows = []
    for r in res[1:]:
        ex, th_ex = mainspring_exact(turns * r.lam, L, E * sec.I3, E * sec.A)
        x = m.X[tip, :2] + r.U[tip, :2]
        d = (m.X[tip] + r.U[tip, :3]) - (m.X[prev] + r.U[prev, :3])
        th = np.arctan2(d[1], d[0])
        rows.append(dict(f=turns * r.lam, tip=x.tolist(), exact=ex.tolist(), err=float(np.abs(x - ex).max() / L),
                         rot_err=float(abs(np.angle(np.exp(1j * (th - th_ex)))))))
    return dict(rows=rows, max_err=max(r["err"] for r in rows), max_rot_err=max(r["rot_err"] for r in rows),
                iterations=[r.iterations for r in res[1:]], dofs=pb.n_dofs, effects=pb.effects,
                seconds=time.perf_counter() - t0, results=res, problem=pb)


# ---------------------------------------------------------------------------------------------------------
# unrolling a long circular arc (docs/beams.md §7)
def unroll_exact(f, L, sweep, EI, EA):
    """Exact tip (x, y) and tip rotation of this model's arc of length L and sweep ``sweep`` (radians,
    counter-clockwise, clamped at the origin with tangent +x) under the end moment M = −f·EI·sweep/L.

    Pure bending of a curved rod: the force vanishes and the state is uniform.  With the reference
    curvature φ0 = sweep/L, the stretch λ and the turning rate φ (per reference length), this model's
    energy per length is ½EA ((λ² − 1)/2)² + ½EI (λφ − φ0)² − M (φ − φ0) (formulation.md §2: the bending
    measure is λ² times the current curvature minus the reference one), stationary at
    EI λ (λφ − φ0) = M and EA λ² (λ² − 1)/2 + M φ = 0: a circle of radius λ/φ (straight for f = 1)."""
    phi0 = sweep / L
    M = -f * EI * phi0
    if M == 0:
        return np.array([np.sin(sweep), 1 - np.cos(sweep)]) / phi0, 0.0
    g = lambda lam: EA * lam**2 * (lam**2 - 1) / 2 + M * (M / (EI * lam) + phi0) / lam
    lam = brentq(g, 0.5, 1.5)
    phi = (M / (EI * lam) + phi0) / lam
    t = phi * L
    if abs(t) < 1e-8:
        return np.array([lam * L, lam * L * t / 2]), (phi - phi0) * L
    return lam / phi * np.array([np.sin(t), 1 - np.cos(t)]), (phi - phi0) * L


def unroll_scene(sweep=1.5 * np.pi, degree=4, n_elements=8, patches=1, radius=1e-3, L=1.0, E=1e6, turns=1.0,
                 strip_factor=1e4, effects=None):
    """Circular arc of length L and sweep ``sweep`` (counter-clockwise, clamped at the origin with tangent
    +x), end moment M = −turns·EI·sweep/L about z that unrolls it (straight at ``turns`` = 1).

    ``patches = 1``: one patch (``curves.circular_arc``: smooth knots for sweep >= π); ``patches > 1``: that
    many arcs of sweep/patches (< π each, ``n_elements`` each) end to end with bending strips of
    ``strip_factor``."""
    rho = L / abs(sweep)
    sec, mat = circular_section(radius), Material(E, 0.3)
    k = np.sign(sweep)
    a0 = -k * np.pi / 2  # centre (0, k ρ): the arc starts at the origin along +x
    pieces = [curves.circular_arc([0.0, k * rho], rho, a0 + i * sweep / patches, a0 + (i + 1) * sweep / patches,
                                  degree, n_elements) for i in range(patches)]
    m = Model()
    last = _chain(m, pieces, sec, mat, strip_factor)
    s = Scene(m, effects=effects)
    s.clamp(0, "start")
    s.end_moment(last, -turns * E * sec.I3 * sweep / L, axis=(0, 0, 1))
    return s


def run_unroll(n_steps=8, options=None, **kw):
    """Unrolling: tip position and rotation errors against :func:`unroll_exact` at every converged step
    (``kw`` go to :func:`unroll_scene`)."""
    s = unroll_scene(**kw)
    t0 = time.perf_counter()
    pb = Problem(s)
    res = _solve(pb, n_steps, options)
    m, sec, E = s.model, s.model.patches[0].section, s.model.patches[0].material.E
    sweep, L = kw.get("sweep", 1.5 * np.pi), kw.get("L", 1.0)
    tip, prev = s.moments[0].end, s.moments[0].prev
    turns = -s.moments[0].M / (E * sec.I3 * sweep / L)
    rows = []
    for r in res[1:]:
        ex, rot = unroll_exact(turns * r.lam, L, sweep, E * sec.I3, E * sec.A)
        x = m.X[tip, :2] + r.U[tip, :2]
        d = (m.X[tip] + r.U[tip, :3]) - (m.X[prev] + r.U[prev, :3])
        th = np.arctan2(d[1], d[0])
        rows.append(dict(f=turns * r.lam, tip=x.tolist(), exact=ex.tolist(), err=float(np.abs(x - ex).max() / L),
                         rot_err=float(abs(np.angle(np.exp(1j * (th - (sweep + rot))))))))
    return dict(rows=rows, max_err=max(r["err"] for r in rows), max_rot_err=max(r["rot_err"] for r in rows),
                iterations=[r.iterations for r in res[1:]], dofs=pb.n_dofs, effects=pb.effects,
                seconds=time.perf_counter() - t0, results=res, problem=pb)


# ---------------------------------------------------------------------------------------------------------
# 45° bend (benchmarks.md §3)
BEND45_CONTINUUM = np.array([-13.6040, -23.5585, 53.4718])  # [C] Kirchhoff, EA = 1e7, J = 1/6
BEND45_LITERATURE = np.array([[-14.05, -13.40], [-24.25, -23.42], [53.30, 54.55]])  # Marino 2017 via the paper


def bend45_scene(degree=6, n_elements=16, patches=1, J=None, strip_factor=100.0, free_stretch=False):
    """R = 100, 45°, clamped at the origin with tangent +y, centre (100, 0, 0), tip load P = 600 along +z;
    1×1 section, E = 1e7, ν = 0, J = 1/6 (= I2 + I3, the isofin convention) unless given.
    ``free_stretch``: see :meth:`~isofin_fx.scene.Scene.clamp`."""
    R = 100.0
    sec, mat = rectangular_section(1.0, 1.0, J), Material(1e7, 0.0)
    m = Model()
    angles = np.linspace(np.pi, 0.75 * np.pi, patches + 1)
    last = _chain(m, [curves.circular_arc([R, 0, 0], R, angles[k], angles[k + 1], degree=degree,
                                          n_elements=n_elements) for k in range(patches)], sec, mat, strip_factor)
    s = Scene(m)
    s.clamp(0, "start", free_stretch=free_stretch)
    s.load(m.patches[last].nodes[-1], (2,), (600.0,))
    return s


def run_bend45(n_steps=6, options=None, n_gauss=None, writer=None, **kw):
    """Tip displacement at P = 600 against the continuum value (``kw`` go to :func:`bend45_scene`)."""
    s = bend45_scene(**kw)
    t0 = time.perf_counter()
    pb = Problem(s, n_gauss=n_gauss)
    res = _solve(pb, n_steps, options, writer)
    tip = next(n for (n, c) in s.forces)
    u = res[-1].U[tip, :3]
    return dict(tip_displacement=u.tolist(), reference=BEND45_CONTINUUM.tolist(),
                rel_err=(np.abs(u - BEND45_CONTINUUM) / np.abs(BEND45_CONTINUUM)).tolist(),
                iterations=[r.iterations for r in res[1:]], dofs=pb.n_dofs, effects=pb.effects,
                seconds=time.perf_counter() - t0, results=res, problem=pb)


# ---------------------------------------------------------------------------------------------------------
# DaDeppo–Schmidt clamped–hinged deep arch (benchmarks.md §2)
ARCH_LIMIT = 8.9730  # [C] λ_cr = P R²/EI for EA R²/EI = 1e6
ARCH_PATH = np.array([[0.11, 2.3869], [0.31, 4.3953], [0.51, 5.5961], [0.71, 6.6584], [0.91, 7.7849],
                      [1.01, 8.3877], [1.11, 8.9180], [1.16, 8.9018], [1.18, 8.5943]])  # [C] (v/R, λ)


def arch_scene(degree=6, n_elements=16, v_max=1.18, effects=None):
    """R = 100, 215°, split at the crown into two patches joined by a strip; left end clamped, right end
    hinged; crown displacement control (downward, v_max·R at λ = 1).  EI = 1e6, EA = 1e8."""
    R = 100.0
    sec, mat = Section(A=100.0, I2=1.0, I3=1.0, J=2.0), Material(1e6, 0.0)
    m = Model()
    c1 = curves.circular_arc([0, 0, 0], R, np.radians(197.5), np.pi / 2, degree=degree, n_elements=n_elements)
    c2 = curves.circular_arc([0, 0, 0], R, np.pi / 2, np.radians(-17.5), degree=degree, n_elements=n_elements)
    n1 = m.add_patch(c1, sec, mat)
    n2 = m.add_patch(c2, sec, mat, shared={0: n1[-1]})
    m.join(0, 1, factor=100.0)  # the paper's strip factor
    s = Scene(m, effects=effects)
    s.clamp(0, "start")
    s.pin(n2[-1], twist=False)
    s.fix(n1[-1], (1,), values=(-v_max * R,))
    return s, int(n1[-1])


def run_arch(n_steps=59, writer=None, **kw):
    """Load–deflection path; the limit load from a parabola through the three highest points."""
    s, crown = arch_scene(**kw)
    t0 = time.perf_counter()
    pb = Problem(s)
    res = _solve(pb, n_steps, writer=writer)
    R, EI = 100.0, 1e6
    v = np.array([-r.U[crown, 1] / R for r in res])
    lam = np.array([-pb.reactions(r.f_int, [crown])[1] * R**2 / EI for r in res])
    k = int(np.clip(np.argmax(lam), 1, len(lam) - 2))
    a, b, c = np.polyfit(v[k - 1:k + 2], lam[k - 1:k + 2], 2)
    return dict(v=v.tolist(), lam=lam.tolist(), limit_load=float(c - b * b / (4 * a)), v_limit=float(-b / (2 * a)),
                path_err=(np.abs(np.interp(ARCH_PATH[:, 0], v, lam) - ARCH_PATH[:, 1]) / ARCH_PATH[:, 1]).tolist(),
                iterations=[r.iterations for r in res[1:]], dofs=pb.n_dofs, effects=pb.effects,
                seconds=time.perf_counter() - t0, results=res, problem=pb)


def run_arch_arc_length(ds=15.0, v_stop=1.19, max_steps=200):
    """The same arch under a dead crown load (P R²/EI = λ) traced by Crisfield's arc-length method through
    the limit point until the crown has moved ``v_stop``·R."""
    s, crown = arch_scene()
    R, EI = 100.0, 1e6
    s.prescribed.pop((crown, 1))
    s.load(crown, (1,), -EI / R**2)
    t0 = time.perf_counter()
    pb = Problem(s)
    res = arc_length(pb, ds=ds, n_steps=max_steps, stop=lambda r: -r.U[crown, 1] / R > v_stop)
    v = np.array([-r.U[crown, 1] / R for r in res])
    lam = np.array([r.lam for r in res])
    k = int(np.clip(np.argmax(lam), 1, len(lam) - 2))
    a, b, c = np.polyfit(v[k - 1:k + 2], lam[k - 1:k + 2], 2)
    return dict(v=v.tolist(), lam=lam.tolist(), limit_load=float(c - b * b / (4 * a)),
                path_err=(np.abs(np.interp(ARCH_PATH[:, 0], v, lam) - ARCH_PATH[:, 1]) / ARCH_PATH[:, 1]).tolist(),
                iterations=[r.iterations for r in res[1:]], dofs=pb.n_dofs, seconds=time.perf_counter() - t0)


# ---------------------------------------------------------------------------------------------------------
# elastica (benchmarks.md §6)
ELASTICA = {20: (1.015397, 0.969731, 0.219413), 45: (1.081545, 0.850656, 0.468519),
            60: (1.151720, 0.741020, 0.593208)}  # α [deg]: (P/P_cr, x_tip/L, y_tip/L)


def run_elastica(alpha_deg=60, degree=5, n_elements=16, n_steps=40, radius=1e-3):
    """Clamped cantilever compressed by tip-displacement control to the tabulated x_tip/L of angle α; the
    initial guess carries a 5 % lateral buckling-mode imperfection that selects the first branch."""
    L = 1.0
    P_ratio, x_tip, y_tip = ELASTICA[alpha_deg]
    sec, mat = circular_section(radius), Material(1e6, 0.3)
    m = Model()
    n = m.add_patch(straight_patch(L, degree, n_elements), sec, mat)
    s = Scene(m)
    s.clamp(0)
    s.fix(n[-1], (0,), values=(-(1 - x_tip) * L,))
    t0 = time.perf_counter()
    pb = Problem(s)
    U0 = np.zeros((m.n_nodes, 4))
    U0[:, 1] = 0.05 * L * (1 - np.cos(np.pi * m.X[:, 0] / (2 * L)))
    res = solve(pb, n_steps=n_steps, U0=U0)
    r = res[-1]
    Pcr = np.pi**2 * mat.E * sec.I3 / (4 * L**2)
    d = (m.X[n[-1]] + r.U[n[-1], :3]) - (m.X[n[-2]] + r.U[n[-2], :3])
    return dict(P_ratio=float(-pb.reactions(r.f_int, [n[-1]])[0] / Pcr), P_ratio_ref=P_ratio,
                alpha=float(np.degrees(np.arctan2(d[1], d[0]))), y_tip=float(r.U[n[-1], 1] / L), y_tip_ref=y_tip,
                dofs=pb.n_dofs, seconds=time.perf_counter() - t0, iterations=[x.iterations for x in res[1:]])


# ---------------------------------------------------------------------------------------------------------
# undulated single fibre (benchmarks.md §4)
def undulated_curve(L=1.0, amplitude=0.1, periods=1.0, degree=5, n_elements=64, plane="xy", phase_z=0.0,
                    end_tangents="chord"):
    """isofin's undulated fibre: interpolation through degree + n_elements points of C sin(2π n x/L) with end
    derivatives along the chord.  ``plane="xyz"`` adds the same undulation in x–z (shifted by ``phase_z``
    periods: 0 keeps the curve planar in the diagonal plane).

    ``end_tangents="chord"`` (isofin, formulation.md §6.5) forces the end tangents along the chord although the
    sinusoid leaves at a slope of 2π n C: the curve turns by up to atan(2π n C) (32° for C = 0.1, n = 1)
    within the first quarter of its first element, a kink that sharpens as ``n_elements`` grows.
    ``end_tangents="natural"`` prescribes the sinusoid's own end tangents (scaled to the chord-length
    parametrisation) instead: no kink."""
    if end_tangents not in ("chord", "natural"):
        raise ValueError(f"end_tangents must be 'chord' or 'natural', got {end_tangents!r}")
    x = np.linspace(0, L, degree + n_elements)
    y = amplitude * np.sin(2 * np.pi * periods * x / L)
    z = amplitude * np.sin(2 * np.pi * periods * (x / L + phase_z)) if plane == "xyz" else 0 * x
    P = np.c_[x, y, z]
    if end_tangents == "chord":
        D = ([1.0, 0, 0], [1.0, 0, 0])
    else:
        k = 2 * np.pi * periods * amplitude / L
        kz = k if plane == "xyz" else 0.0
        D = [np.array([1.0, k * np.cos(2 * np.pi * periods * s), kz * np.cos(2 * np.pi * (periods * s + phase_z))])
             for s in (0.0, 1.0)]
        chord = np.linalg.norm(np.diff(P, axis=0), axis=1).sum()  # |dx/du| of the chord-length parameters
        D = [chord * d / np.linalg.norm(d) for d in D]
    return curves.interpolate(P, degree, end_derivatives=D)


def undulated_initial_slope(curve, EA, EI, GJ, n_gauss=16):
    """Exact small-load slope d(F/EA)/d(δ/L) of a fibre with pinned ends under a chord force F, by quadrature of
    the given curve (independent of the finite-element model; n_gauss points per knot span).

    Statics give the section forces N = F e·t and the moment m = F e × w about the section (e the chord
    direction, w the distance vector from the chord), split into torsion m·t = F T and bending; the
    complementary energy gives (benchmarks.md §4)

        1/k0 = ∫ [ (e·t)²/EA + (|w|² − T²)/EI + T²/GJ ] ds,   T = (e × w)·t,

    which reduces to ∫ w²/EI + cos²ψ/EA ds for a planar curve (T ≡ 0).  Returns L k0 / EA.
    """
    intervals, _ = nurbs.elements(curve.knots, curve.degree)
    xg, wg = nurbs.gauss_legendre(n_gauss)
    h = intervals[:, 1:] - intervals[:, :1]
    u = (intervals[:, :1] + h * xg).ravel()
    wu = (h * wg).ravel()
    d = curves.evaluate(curve, u, 1)
    x, dx = d[:, 0], d[:, 1]
    ds = np.linalg.norm(dx, axis=1)
    t = dx / ds[:, None]
    ends = curves.evaluate(curve, curve.knots[[0, -1]])[:, 0]
    chord = ends[1] - ends[0]
    L = np.linalg.norm(chord)
    e = chord / L
    r = x - ends[0]
    w = r - np.outer(r @ e, e)
    T = np.einsum("ij,ij->i", np.cross(e, w), t)
    f = (t @ e) ** 2 / EA + (np.einsum("ij,ij->i", w, w) - T**2) / EI + T**2 / GJ
    return L / (EA * np.sum(f * ds * wu))


def undulated_scene(curve, radius=1e-3, E=1e6, nu=0.2):
    """Left end pinned (and twist fixed), right end on a roller along x (y, z fixed), load F along x."""
    m = Model()
    n = m.add_patch(curve, circular_section(radius), Material(E, nu), role="fibre")
    s = Scene(m)
    s.pin(n[0])
    s.fix(n[-1], (1, 2))
    return s, int(n[-1])


def run_undulated(max_strain=0.5, n_steps=50, curve=None, radius=1e-3, writer=None):
    """Load–displacement curve F/EA against δ/L to ``max_strain`` (displacement control of the loaded end),
    with the fibre's energy fractions per step, and the initial slope against the exact value."""
    curve = undulated_curve() if curve is None else curve
    s, tip = undulated_scene(curve, radius)
    sec, mat = s.model.patches[0].section, s.model.patches[0].material
    EA, EI, GJ = mat.E * sec.A, mat.E * sec.I3, mat.G * sec.J
    L = float(np.linalg.norm(curve.points[-1] - curve.points[0]))
    t0 = time.perf_counter()
    s.fix(tip, (0,), values=(max_strain * L,))
    pb = Problem(s)
    slope = run_undulated_slope(curve, radius)["initial_slope"]
    res = _solve(pb, n_steps, writer=writer)
    F = np.array([pb.reactions(r.f_int, [tip])[0] / EA for r in res])
    fr = np.array([r.energy[1] / max(r.energy[1].sum(), 1e-300) for r in res])  # role "fibre"
    return dict(strain=[r.lam * max_strain for r in res], F_EA=F.tolist(), fractions=fr.tolist(),
                initial_slope=float(slope), initial_slope_exact=float(undulated_initial_slope(curve, EA, EI, GJ)),
                effects=pb.effects, dofs=pb.n_dofs, iterations=[r.iterations for r in res[1:]],
                seconds=time.perf_counter() - t0, results=res, problem=pb)


def run_undulated_slope(curve=None, radius=1e-3, n_gauss=None):
    """Small-load slope d(F/EA)/d(δ/L) of the finite-element fibre of :func:`undulated_scene`, exactly: the
    Schur complement k = K_tt − K_tf K_ff⁻¹ K_ft of the tangent at the reference state on the loaded
    end's x DOF (no load step, no Newton tolerance), against :func:`undulated_initial_slope` of the same
    curve.  Returns a dict like the other ``run_*``."""
    curve = undulated_curve() if curve is None else curve
    s, tip = undulated_scene(curve, radius)
    sec, mat = s.model.patches[0].section, s.model.patches[0].material
    EA, EI, GJ = mat.E * sec.A, mat.E * sec.I3, mat.G * sec.J
    L = float(np.linalg.norm(curve.points[-1] - curve.points[0]))
    s.fix(tip, (0,))
    t0 = time.perf_counter()
    pb = Problem(s, n_gauss=n_gauss)
    pb.evaluate(np.zeros((pb.n_nodes, 4)), 0.0, order=2)
    e = np.zeros(pb.n_dofs)
    t = tip * pb.bs + list(pb.comps).index(0)
    e[t] = 1.0
    y = pb.tangent_times(e)  # K e_t: column t of the tangent
    du = pb.solve_linear(-y)  # K_ff du_f = −K_ft
    k = y[t] + y @ du  # K_tt + K_tf du_f (K symmetric)
    seconds = time.perf_counter() - t0
    return dict(initial_slope=float(k * L / EA), initial_slope_exact=float(undulated_initial_slope(curve, EA, EI, GJ)),
                effects=pb.effects, dofs=pb.n_dofs, iterations=[], seconds=seconds, results=[], problem=pb)
