"""Bending length and the "effective" bending length of undulated fibres (paper Appendix, eq. 8–10;
formulation.md §10.5).

For a beam of axial stiffness EA and bending stiffness EI the bending length is ℓ_b = √(EI / EA); for a
circular section of radius r, I/A = r²/4 and ℓ_b = r/2.  A network is bending-dominated at small strain
when the mean fibre length L̄ ≫ ℓ_b (Picu 2011).  An undulation of amplitude C softens the axial response
of an initially curved Euler–Bernoulli beam to

    E_eff = (1/E + C² A / (2 E I))⁻¹,   i.e.   E_eff / E = 1 / (1 + 2 C² / r²),

and the effective bending length is ℓ* = √(EI / (E_eff A)) = ℓ_b √(1 + 2 C² / r²) (C ≪ fibre length).

The paper quotes L̄/ℓ_b ≈ 10³ and ℓ*/ℓ_b ≈ 40 for its biaxial networks.  ℓ*/ℓ_b ≈ 40 needs an
**absolute** amplitude C ≈ 0.028 at r = 1e-3; the reference code's amplitude, 0.025 *relative to the
trimmed chord* (C ≈ 0.0035 for L = 0.14), gives ℓ*/ℓ_b ≈ 5 (``junctions.Undulation(relative=...)``).
"""
from __future__ import annotations

import math
import numbers

import numpy as np

__all__ = ["bending_length", "effective_bending_length", "network_length_scales"]


def _positive(value, name):
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not (0 < value < math.inf):
        raise ValueError(f"{name} must be a positive finite number, got {value!r}")
    return float(value)


def bending_length(radius):
    """ℓ_b = √(I/A) = r/2 of a circular section of radius ``radius`` (same length unit)."""
    return 0.5 * _positive(radius, "radius")


def effective_bending_length(radius, amplitude):
    """ℓ* = ℓ_b √(1 + 2 C²/r²) (eq. 10) for undulation amplitude C = ``amplitude`` (absolute, ≥ 0; scalar
    or array, same unit as ``radius``).  Returns a float or an array of the shape of ``amplitude``."""
    r = _positive(radius, "radius")
    c = np.asarray(amplitude, dtype=float)
    if not np.all(np.isfinite(c)) or np.any(c < 0):
        raise ValueError(f"amplitude must be finite and >= 0, got {amplitude!r}")
    out = 0.5 * r * np.sqrt(1.0 + 2.0 * c**2 / r**2)
    return float(out) if out.ndim == 0 else out


def network_length_scales(nm):
    """Appendix length scales of a :class:`~isofin_fx.junctions.NetworkModel` (box units).

    Returns a dict: ``radius``; ``bending_length`` ℓ_b = r/2; ``mean_fibre_length`` L̄ (straight
    node-to-node network fibres, the appendix's ℓ) and ``mean_over_bending_length`` L̄/ℓ_b; for an
    undulated model also ``amplitude_relative`` (bool), ``mean_amplitude`` C̄ (the absolute amplitude of
    every built fibre: ``amplitude`` × its trimmed chord when relative, as ``build_model`` draws it),
    ``effective_bending_length`` ℓ*(C̄), ``effective_over_bending_length`` ℓ*(C̄)/ℓ_b, its mean over the
    fibres ``mean_effective_over_bending_length`` and E_eff(C̄)/E ``effective_modulus_ratio``.
    """
    r = float(nm.radius)
    lb = bending_length(r)
    built = np.flatnonzero(np.asarray(nm.fibre_patch) >= 0)
    L = nm.network.fibre_lengths[built]
    out = dict(radius=r, bending_length=lb, mean_fibre_length=float(L.mean()),
               mean_over_bending_length=float(L.mean() / lb))
    und = nm.undulation
    if und is not None:
        X = nm.model.X
        ends = np.asarray(nm.fibre_ends)[built]
        chord = np.linalg.norm(X[ends[:, 1]] - X[ends[:, 0]], axis=1)
        C = und.amplitude * chord if und.relative else np.full(len(built), float(und.amplitude))
        ls = effective_bending_length(r, float(C.mean()))
        out.update(amplitude_relative=bool(und.relative), mean_amplitude=float(C.mean()),
                   effective_bending_length=ls, effective_over_bending_length=ls / lb,
                   mean_effective_over_bending_length=float(np.mean(effective_bending_length(r, C)) / lb),
                   effective_modulus_ratio=float(1.0 / (1.0 + 2.0 * C.mean() ** 2 / r**2)))
    return out
