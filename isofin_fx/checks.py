"""Sanity checks of a fibre-network beam model: is it slender enough for Euler–Bernoulli kinematics, and is
its geometry a set of rods that neither fold onto themselves, leave the box nor pass through each other?

:func:`~isofin_fx.junctions.build_model` runs both checks; a meaningless model raises ValueError, a doubtful
one warns (:class:`ModelWarning`).  Every message names the quantity, its value, the fibre (network id) where
it is worst and the limit.  The figures are returned (and kept in ``NetworkModel.counts``).

**Slenderness** (:func:`check_slenderness`).  A Euler–Bernoulli (EB) beam neglects shear deformation.  For a
fibre held at both ends (junction to junction, the fixed–guided sway mode of a network fibre), the Timoshenko
bending stiffness is ``12 E I / L³ / (1 + Φ)`` with the shear-flexibility parameter

    Φ = 12 E I / (κ G A L²) = (7 + 6ν) (r/L)²

for a solid circular section (I/A = r²/4, G = E/(2(1 + ν)), Cowper's shear coefficient κ = 6(1 + ν)/(7 + 6ν)),
so EB overestimates that stiffness by the factor 1 + Φ; the error is O((r/L)²) and the same order governs the
other modes (a cantilever's is Φ/4).  ν = 0.2: Φ = 8.2 (r/L)².

* Φ ≥ ``SHEAR_LIMIT`` = 1 (L/r ≤ √(7 + 6ν) = 2.86 at ν = 0.2): shear deflection as large as the bending one; a
  fibre this short is a stub, not a beam: ValueError.
* Φ > ``SHEAR_WARN`` = 0.1 (L/r < 9.06 at ν = 0.2): more than 10 % stiffness error on that fibre: warning
  (count, shortest fibre, its L/r and Φ).
* The element length h is the resolution of the bending field along the fibre.  Below the fibre diameter
  (h/r < ``ELEMENT_LIMIT`` = 2) the mesh resolves variations on lengths over which plane sections do not stay
  plane (Saint-Venant: end disturbances decay over about one diameter), so refining further converges to the
  EB answer, not to the rod's: warning.

**Geometry** (:func:`check_geometry`).  The fibre centre lines are sampled at about r/2 (uniform in the
parameter, bounded by the control polygon's length; at most 1000 samples a fibre, at least 8 a knot span),
so the distances below are exact to about the spacing.

* Folding: the tube of radius r around a centre line overlaps itself where the curvature κ reaches 1/r (the
  inner side's strain would be −100 %), or where two points of the same fibre more than π r apart along it
  come closer than 2 r (self-contact, including self-intersection).  Both are ValueError (``κ r`` resp. the
  distance in units of r is reported).
* Leaving the box: a centre line outside [box_lo, box_hi] puts material outside the sample whose face
  areas the box stresses divide by.  Out by more than ``BOX_LIMIT`` = 5 % of the smallest box side: ValueError
  (the sample is no longer the box); by less, but more than 1e-9 of the box: warning (with the excursion in
  units of r: a face fibre's tube overhangs the face by r anyway).  An absolute undulation amplitude a puts a
  face fibre whose chord runs close to the face up to a outside (a = 0.025 on the shipped 60-seed networks:
  0.010–0.019).
* Contact: two fibres whose centre lines come closer than 2 r pass through each other (the model has no
  contact).  Near a shared node J this is unavoidable (two straight fibres at angle α are closer than 2 r
  within r / sin(α/2) of J), so points within 2 r / sin(α/2) of a node both fibres share are not compared
  (beyond it straight fibres are ≥ 4 r apart).  Warning, with the number of fibre pairs, the closest pair and
  its gap.
"""
from __future__ import annotations

import math
import warnings

import numpy as np
from scipy.spatial import cKDTree

from .curves import evaluate
from .nurbs import elements

__all__ = ["ModelWarning", "SHEAR_LIMIT", "SHEAR_WARN", "ELEMENT_LIMIT", "BOX_LIMIT", "shear_parameter",
           "check_slenderness", "check_geometry"]

SHEAR_LIMIT = 1.0
"""Φ at and above which a fibre is refused (shear deflection ≥ bending deflection)."""
SHEAR_WARN = 0.1
"""Φ above which a fibre is reported (EB bending stiffness more than 10 % too high)."""
ELEMENT_LIMIT = 2.0
"""h / r below which the element size is reported (elements shorter than the fibre diameter)."""
BOX_LIMIT = 0.05
"""Centre-line excursion outside the box, relative to the smallest box side, above which a model is refused."""
_MAX_SAMPLES = 1000   # per fibre: bounds the cost of the geometry check for very thin fibres


class ModelWarning(UserWarning):
    """The model builds and runs, but a figure named in the message puts its results in doubt."""


def shear_parameter(length, radius, nu):
    """Timoshenko's shear-flexibility parameter Φ = (7 + 6ν)(r/L)² of solid circular fibres (module docstring).

    length : (m,) fibre lengths; radius : r (same unit); nu : Poisson ratio.  Returns (m,) float64 (no unit).
    """
    return (7.0 + 6.0 * nu) * (radius / np.asarray(length, dtype=float)) ** 2


def check_slenderness(length, radius, nu, h, fibre_ids=None):
    """Refuse fibres with Φ ≥ SHEAR_LIMIT, warn for Φ > SHEAR_WARN and for h/r < ELEMENT_LIMIT.

    length : (m,) straight node-to-node fibre lengths; radius, h : fibre radius and target element size (box
    units); nu : Poisson ratio; fibre_ids : (m,) network ids for the messages (default 0..m-1).
    Returns {"min_slenderness": min L/r, "max_shear_parameter": max Φ, "h_over_r": h/r}.
    """
    L = np.asarray(length, dtype=float)
    ids = np.arange(len(L)) if fibre_ids is None else np.asarray(fibre_ids)
    phi = shear_parameter(L, radius, nu)
    k = int(np.argmax(phi))
    worst = (f"fibre {int(ids[k])} has L = {L[k]:.4g}, r = {radius:.4g}: slenderness L/r = {L[k] / radius:.3g}, "
             f"shear parameter (7 + 6ν)(r/L)² = {phi[k]:.3g}")
    if phi[k] >= SHEAR_LIMIT:
        n_bad = int((phi >= SHEAR_LIMIT).sum())
        raise ValueError(f"fibres too thick for Euler–Bernoulli beams: {worst} >= {SHEAR_LIMIT} (L/r <= "
                         f"{math.sqrt((7 + 6 * nu) / SHEAR_LIMIT):.3g}; {n_bad} of {len(L)} fibres): shear "
                         "deflection would exceed bending deflection; use a smaller radius or exclude them")
    n_warn = int((phi > SHEAR_WARN).sum())
    if n_warn:
        warnings.warn(f"{n_warn} of {len(L)} fibres have a shear parameter above {SHEAR_WARN} (L/r < "
                      f"{math.sqrt((7 + 6 * nu) / SHEAR_WARN):.3g}): their Euler–Bernoulli bending stiffness is "
                      f"too high by the factor 1 + Φ; worst: {worst}", ModelWarning, stacklevel=3)
    if h / radius < ELEMENT_LIMIT:
        warnings.warn(f"element size h = {h:.4g} is below the fibre diameter: h/r = {h / radius:.3g} < "
                      f"{ELEMENT_LIMIT} (the mesh resolves lengths on which Euler–Bernoulli kinematics do not "
                      "hold)", ModelWarning, stacklevel=3)
    return {"min_slenderness": float(L.min() / radius), "max_shear_parameter": float(phi[k]),
            "h_over_r": float(h / radius)}


def _sample(curve, spacing):
    """(k, 3) points, (k,) arc length and (k,) curvature κ of ``curve`` at ≥ 8 points a knot span, spaced
    ≤ ``spacing`` (control-polygon length bound), at most _MAX_SAMPLES."""
    spans, _ = elements(curve.knots, curve.degree)
    poly = float(np.linalg.norm(np.diff(curve.points, axis=0), axis=1).sum())
    n = int(min(max(8 * len(spans), math.ceil(poly / spacing)), _MAX_SAMPLES))
    u = np.linspace(curve.knots[0], curve.knots[-1], n + 1)
    x = evaluate(curve, u, nder=2)
    d1, d2 = x[:, 1], x[:, 2]
    speed = np.linalg.norm(d1, axis=1)
    kappa = np.linalg.norm(np.cross(d1, d2), axis=1) / speed**3
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(x[:, 0], axis=0), axis=1))])
    return x[:, 0], s, kappa


def check_geometry(nm):
    """Fold, box and contact checks of the fibre patches of a NetworkModel ``nm`` (module docstring).

    Returns {"max_curvature_r": max κ r, "max_box_excursion": largest distance of a centre line outside the box
    (box units, 0 inside), "min_fibre_gap": smallest centre-line distance between two fibres compared, in units
    of r (inf if none is closer than 2 r), "close_fibre_pairs": number of fibre pairs closer than 2 r}.
    """
    net, r = nm.network, nm.radius
    fibres = np.flatnonzero(nm.fibre_patch >= 0)
    spacing = 0.5 * r
    pts, arc, owner, kr = [], [], [], np.zeros(len(fibres))
    for k, i in enumerate(fibres):
        x, s, kappa = _sample(nm.model.patches[nm.fibre_patch[i]].curve, spacing)
        pts.append(x)
        arc.append(s)
        owner.append(np.full(len(x), i))
        kr[k] = kappa.max() * r
    pts, arc, owner = np.concatenate(pts), np.concatenate(arc), np.concatenate(owner)
    k = int(np.argmax(kr))
    if kr[k] >= 1.0:
        raise ValueError(f"fibre {int(fibres[k])} folds onto itself: curvature × radius κ r = {kr[k]:.3g} >= 1 "
                         f"(radius of curvature {r / kr[k]:.3g} below r = {r:.3g}); reduce the undulation amplitude")

    lo, hi = net.box_lo, net.box_hi
    out = np.maximum(lo - pts, 0.0) + np.maximum(pts - hi, 0.0)
    excursion = np.linalg.norm(out, axis=1)
    j = int(np.argmax(excursion))
    box_msg = (f"fibre {int(owner[j])} leaves the box [{lo.tolist()}, {hi.tolist()}] by {excursion[j]:.3g} "
               f"(= {excursion[j] / r:.3g} r) at {np.round(pts[j], 6).tolist()}")
    limit = BOX_LIMIT * float((hi - lo).min())
    if excursion[j] > limit:
        raise ValueError(f"{box_msg}: more than {BOX_LIMIT:.0%} of the smallest box side ({limit:.3g}); reduce the "
                         "undulation amplitude")
    if excursion[j] > 1e-9 * float((hi - lo).max()):
        warnings.warn(f"{box_msg} (refused above {BOX_LIMIT:.0%} of the smallest box side, {limit:.3g})",
                      ModelWarning, stacklevel=3)

    pairs = cKDTree(pts).query_pairs(2.0 * r, output_type="ndarray")
    a, b = pairs[:, 0], pairs[:, 1]
    gap = np.linalg.norm(pts[a] - pts[b], axis=1)
    same = owner[a] == owner[b]
    folded = same & (np.abs(arc[a] - arc[b]) > math.pi * r)
    if folded.any():
        q = np.flatnonzero(folded)[np.argmin(gap[folded])]
        raise ValueError(f"fibre {int(owner[a[q]])} touches itself: two points {abs(arc[a[q]] - arc[b[q]]):.3g} "
                         f"apart along it are {gap[q]:.3g} (= {gap[q] / r:.3g} r) apart, below the diameter "
                         f"2 r = {2 * r:.3g}; reduce the undulation amplitude")
    other = ~same
    a, b, gap = a[other], b[other], gap[other]
    keep = np.ones(len(a), dtype=bool)
    ends = net.fibres
    fa, fb = owner[a], owner[b]
    for end_a in (0, 1):
        for end_b in (0, 1):
            node = ends[fa, end_a]
            shared = node == ends[fb, end_b]
            if not shared.any():
                continue
            J = net.nodes[node[shared]]
            da = net.nodes[ends[fa[shared], 1 - end_a]] - J
            db = net.nodes[ends[fb[shared], 1 - end_b]] - J
            cos = np.einsum("ij,ij->i", da, db) / np.linalg.norm(da, axis=1) / np.linalg.norm(db, axis=1)
            half = np.sqrt(np.clip(0.5 * (1.0 - cos), 0.0, 1.0))   # sin(α/2)
            near = 2.0 * r / np.maximum(half, 1e-12)
            both = ((np.linalg.norm(pts[a[shared]] - J, axis=1) < near)
                    & (np.linalg.norm(pts[b[shared]] - J, axis=1) < near))
            keep[np.flatnonzero(shared)[both]] = False
    a, b, gap = a[keep], b[keep], gap[keep]
    n_close = len(np.unique(np.sort(np.c_[owner[a], owner[b]], axis=1), axis=0))
    min_gap = math.inf
    if n_close:
        q = int(np.argmin(gap))
        min_gap = float(gap[q] / r)
        warnings.warn(f"{n_close} pairs of fibres come closer than their diameter 2 r = {2 * r:.3g} (they pass "
                      f"through each other: the model has no contact); closest: fibres {int(owner[a[q]])} and "
                      f"{int(owner[b[q]])}, centre lines {gap[q]:.3g} (= {min_gap:.3g} r) apart at "
                      f"{np.round(pts[a[q]], 6).tolist()}", ModelWarning, stacklevel=3)
    return {"max_curvature_r": float(kr[k]), "max_box_excursion": float(excursion[j]),
            "min_fibre_gap": min_gap, "close_fibre_pairs": n_close}
