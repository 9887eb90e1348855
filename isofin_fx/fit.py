"""Fit of the fibres' Young's modulus E to a measured stress–strain curve (paper §3.3, Fig. 10).

A displacement-controlled network run gives the nominal stress divided by E, s(ε) = σ(ε)/E: every stiffness
of the model (fibres, G = E / (2 (1 + ν)), arcs and strips as multiples of E) scales with E, so the
deformed states do not depend on E and σ = E s(ε) exactly.  The model is therefore linear in E and the
least-squares modulus has a closed form: with y_i the measured stresses at strains ε_i and m_i = s(ε_i)
(linear interpolation of the run's curve),

    E = Σ m_i y_i / Σ m_i²,

which minimises the mean square error Σ (y_i − E m_i)² / n and maximises the goodness of fit

    fit = 1 − NMSE,   NMSE = Σ (y_i − ŷ_i)² / Σ (y_i − ȳ)²,

ŷ_i = E m_i, ȳ the mean measured stress.  This is MATLAB's ``goodnessOfFit(yhat, y, 'NMSE')`` (which
returns 1 − NMSE although the option is called 'NMSE'): 1 is a perfect fit, 0 is no better than the
constant ȳ, and it can be negative.  The paper's "normalised mean square error of 0.998" (E = 351 MPa) is
read as this fit value, 1 − NMSE = 0.998: a normalised *error* of 0.998 would mean the model explains
nothing.

Measured curves are CSV files of two columns, strain (dimensionless, 0.1 = 10 %) and nominal stress [Pa],
with an optional header line (any text that does not parse as numbers, e.g. ``strain,stress_Pa``) and
``#`` comment lines; see :func:`read_curve`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = ["ModulusFit", "read_curve", "goodness_of_fit", "fit_modulus"]


@dataclass(frozen=True)
class ModulusFit:
    """Result of :func:`fit_modulus`.

    E : fitted Young's modulus [Pa]; fit : 1 − NMSE (dimensionless); nmse : NMSE; rmse : root mean square
    error [Pa]; n_points : measured points used (those inside the model's strain range);
    strain_range : (min, max) strain of the points used.
    """

    E: float
    fit: float
    nmse: float
    rmse: float
    n_points: int
    strain_range: tuple


def _curve_arrays(strain, stress, what):
    e = np.asarray(strain, dtype=float)
    s = np.asarray(stress, dtype=float)
    if e.ndim != 1 or s.shape != e.shape:
        raise ValueError(f"{what}: strain and stress must be 1-D arrays of one length, got shapes "
                         f"{e.shape} and {s.shape}")
    if len(e) < 2:
        raise ValueError(f"{what}: need at least 2 points, got {len(e)}")
    if not (np.all(np.isfinite(e)) and np.all(np.isfinite(s))):
        raise ValueError(f"{what}: strain and stress must be finite")
    return e, s


def read_curve(path):
    """Measured curve from a CSV file: returns (strain (n,), stress (n,) [Pa]).

    Format: one point per line, ``strain,stress`` (comma, semicolon, tab or blanks between the two numbers);
    strain dimensionless (0.1 = 10 %), nominal stress in Pa; lines starting with ``#`` and blank lines
    are skipped; the first remaining line may be a header.  Raises FileNotFoundError, or ValueError naming
    the line for a line that is not two numbers, fewer than 2 points, non-finite values or strains that
    do not increase strictly.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"measured curve {str(path)!r} not found")
    rows = []
    first = True
    for k, line in enumerate(path.read_text().splitlines(), start=1):
        text = line.strip()
        if not text or text.startswith("#"):
            continue
        parts = text.replace(",", " ").replace(";", " ").split()
        try:
            values = [float(p) for p in parts]
        except ValueError:
            if first:
                first = False
                continue
            raise ValueError(f"{path}:{k}: expected two numbers 'strain,stress', got {line!r}") from None
        first = False
        if len(values) != 2:
            raise ValueError(f"{path}:{k}: expected two numbers 'strain,stress', got {line!r}")
        rows.append(values)
    data = np.array(rows, dtype=float).reshape(-1, 2)
    e, s = _curve_arrays(data[:, 0], data[:, 1], str(path))
    if np.any(np.diff(e) <= 0):
        raise ValueError(f"{path}: strains must increase strictly")
    return e, s


def goodness_of_fit(measured, model):
    """1 − NMSE = 1 − Σ (y − ŷ)² / Σ (y − ȳ)² of ``model`` ŷ (n,) against ``measured`` y (n,) (MATLAB's
    ``goodnessOfFit(ŷ, y, 'NMSE')``).  ValueError if the measured values are all equal."""
    y, yh = _curve_arrays(measured, model, "goodness_of_fit")
    ss = float(np.sum((y - y.mean()) ** 2))
    if ss == 0.0:
        raise ValueError("goodness_of_fit: the measured values are all equal (NMSE undefined)")
    return 1.0 - float(np.sum((y - yh) ** 2)) / ss


def fit_modulus(model_strain, model_stress_over_E, strain, stress):
    """Least-squares Young's modulus of a model curve against a measured one (module docstring).

    model_strain, model_stress_over_E : (k,) the run's strain (increasing) and σ/E (e.g. the columns
        ``strain`` and ``sigma_z1_z_over_E`` of a pure-shear run's CSV).
    strain, stress : (n,) measured strain and nominal stress [Pa] (e.g. from :func:`read_curve`); points
        outside [model_strain.min(), model_strain.max()] are not used.

    Returns a :class:`ModulusFit`.  Raises ValueError for bad arrays, model strains that do not increase,
    fewer than 2 measured points inside the model's range, or a model curve that is zero there.
    """
    me, ms = _curve_arrays(model_strain, model_stress_over_E, "model curve")
    if np.any(np.diff(me) <= 0):
        raise ValueError("model curve: strains must increase strictly")
    e, y = _curve_arrays(strain, stress, "measured curve")
    inside = (e >= me[0]) & (e <= me[-1])
    if inside.sum() < 2:
        raise ValueError(f"measured curve: {int(inside.sum())} point(s) inside the model's strain range "
                         f"[{me[0]:g}, {me[-1]:g}]; need at least 2")
    e, y = e[inside], y[inside]
    m = np.interp(e, me, ms)
    mm = float(m @ m)
    if mm == 0.0:
        raise ValueError("model curve: σ/E is zero at every measured strain; E cannot be fitted")
    E = float(m @ y) / mm
    fit = goodness_of_fit(y, E * m)
    return ModulusFit(E=E, fit=fit, nmse=1.0 - fit, rmse=math.sqrt(float(np.mean((y - E * m) ** 2))),
                      n_points=int(len(e)), strain_range=(float(e[0]), float(e[-1])))
