"""Model sanity checks (isofin_fx.checks, run by build_model): each refusal and warning names the quantity, its
value and the limit, and the figure it reports is the analytic one."""
import contextlib
import math
import re
import warnings

import numpy as np
import pytest

from isofin_fx import checks, curves
from isofin_fx.checks import ModelWarning, check_geometry, shear_parameter
from isofin_fx.junctions import Undulation, build_model
from isofin_fx.model import Material, circular_section
from isofin_fx.network import FibreNetwork, voronoi_network


def _star(arm=0.3, directions=((1, 0, 0), (-0.5, 0.8, 0.1), (-0.4, -0.7, -0.2))):
    """One junction at (½, ½, ½) with straight arms of length ``arm``."""
    d = np.asarray(directions, float)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    J = np.full(3, 0.5)
    return FibreNetwork(np.vstack([J, J + arm * d]), np.array([[0, k + 1] for k in range(len(d))]))


def _bars(*ends):
    """Straight fibres between the given (start, end) points."""
    return FibreNetwork(np.array([p for e in ends for p in e], float), np.arange(2 * len(ends)).reshape(-1, 2))


def _figure(pattern, text):
    return float(re.search(pattern, text).group(1))


@contextlib.contextmanager
def no_model_warning():
    """A block in which a ModelWarning is an error."""
    with warnings.catch_warnings():
        warnings.simplefilter("error", ModelWarning)
        yield


# --- slenderness ------------------------------------------------------------------------------------------

def test_shear_parameter_is_timoshenkos():
    """Φ = 12 E I/(κ G A L²) with Cowper's κ = 6(1+ν)/(7+6ν) and the section and G of the model (1e-14); the
    limits it gives at ν = 0.2: refused for L/r ≤ √8.2 = 2.864, reported below L/r = √82 = 9.055."""
    L, r = np.array([0.03, 0.1, 0.4]), 7e-3
    for nu in (0.0, 0.2, 0.45):
        sec, mat = circular_section(r), Material(1e6, nu)
        kappa = 6 * (1 + nu) / (7 + 6 * nu)
        ref = 12 * mat.E * sec.I3 / (kappa * mat.G * sec.A * L**2)
        np.testing.assert_allclose(shear_parameter(L, r, nu), ref, rtol=1e-14)
    assert shear_parameter(math.sqrt(8.2), 1.0, 0.2) == pytest.approx(checks.SHEAR_LIMIT, rel=1e-14)
    assert shear_parameter(math.sqrt(82.0), 1.0, 0.2) == pytest.approx(checks.SHEAR_WARN, rel=1e-14)


def test_thick_fibres_are_refused():
    """The issue's case, r = 0.5 on fibres 0.2 long: L/r = 0.4, Φ = 8.2 × 2.5² = 51.25, refused with the fibre,
    both figures and the limit."""
    with pytest.raises(ValueError, match="too thick for Euler–Bernoulli") as err:
        build_model(_star(arm=0.2), radius=0.5)
    msg = str(err.value)
    assert _figure(r"slenderness L/r = (\S+),", msg) == pytest.approx(0.4, rel=1e-3)
    assert _figure(r"\(r/L\)² = (\S+) >=", msg) == pytest.approx(51.25, rel=1e-3)
    assert "L/r <= 2.86" in msg and "3 of 3 fibres" in msg


@pytest.mark.parametrize("slenderness,outcome", [(2.85, "refused"), (2.88, "warned"), (9.0, "warned"),
                                                 (9.1, "silent")])
def test_slenderness_limits(slenderness, outcome):
    """Arms of L = 0.3 with r = L / (L/r) at both sides of the two limits (Φ = 1 at L/r = 2.864, Φ = 0.1 at
    9.055, ν = 0.2); where built, counts give L/r and Φ = 8.2 / (L/r)² to 1e-12 (h = r · 4: no h warning)."""
    L = 0.3
    r = L / slenderness
    kw = dict(radius=r, h=4 * r)
    if outcome == "refused":
        with pytest.raises(ValueError, match=r"shear parameter \(7 \+ 6ν\)\(r/L\)² = 1.01 >= 1.0"):
            build_model(_star(L), **kw)
        return
    if outcome == "warned":
        with pytest.warns(ModelWarning, match=r"3 of 3 fibres have a shear parameter above 0.1 \(L/r < 9.06\)"):
            nm = build_model(_star(L), **kw)
    else:
        with no_model_warning():
            nm = build_model(_star(L), **kw)
    assert nm.counts["min_slenderness"] == pytest.approx(slenderness, rel=1e-12)
    assert nm.counts["max_shear_parameter"] == pytest.approx(8.2 / slenderness**2, rel=1e-12)


def test_element_size_below_the_diameter_is_reported():
    """r = 0.02 (L/r = 15, no shear warning): h = 0.03 gives h/r = 1.5 < 2, reported; h = 0.05 (2.5) is not."""
    with pytest.warns(ModelWarning, match=r"element size h = 0.03 is below the fibre diameter: h/r = 1.5 < 2"):
        nm = build_model(_star(), radius=0.02, h=0.03)
    assert nm.counts["h_over_r"] == pytest.approx(1.5, rel=1e-14)
    with no_model_warning():
        assert build_model(_star(), radius=0.02, h=0.05).counts["h_over_r"] == pytest.approx(2.5, rel=1e-14)


# --- geometry ---------------------------------------------------------------------------------------------

def _wave(amplitude, periods, start=(0.0, 0.5, 0.5), end=(1.0, 0.5, 0.5), seed=0, radius=1e-3):
    """A fibre between two faces with an absolute undulation of the given wave numbers."""
    return build_model(_bars((start, end)), radius=radius, h=0.02,
                       undulation=Undulation(amplitude, relative=False, seed=seed, periods=[periods]))


def _replace_curve(nm, curve):
    """nm with its fibre 0 replaced by ``curve`` shifted to the box centre (the checks read only curves)."""
    nm.model.patches[nm.fibre_patch[0]].curve = curves.Curve(curve.degree, curve.knots, curve.points + 0.5,
                                                             curve.weights)
    return nm


@pytest.mark.parametrize("ratio", [2.0, 0.8])
def test_folding_circular_fibre(ratio):
    """A fibre bent into an exact circular arc of radius R = ratio · r (κ = 1/R): κ r = 1/ratio reported
    (R = 2 r: 0.5) or refused (R = 0.8 r: 1.25) with that figure, to 1e-9."""
    r = 0.01
    nm = build_model(_bars(((0.5, 0.5, 0.2), (0.5, 0.5, 0.8))), radius=r)
    _replace_curve(nm, curves.circular_arc((0, 0, 0), ratio * r, 0.0, 2.0, degree=3, n_elements=4))
    if ratio > 1:
        assert check_geometry(nm)["max_curvature_r"] == pytest.approx(1 / ratio, rel=1e-9)
        return
    with pytest.raises(ValueError, match="fibre 0 folds onto itself") as err:
        check_geometry(nm)
    assert _figure(r"κ r = (\S+) >= 1", str(err.value)) == pytest.approx(1 / ratio, rel=1e-3)


def _dense_curvature(nm):
    """Largest curvature of fibre 0 at 20001 parameters (independent of the check's sampling)."""
    c = nm.model.patches[nm.fibre_patch[0]].curve
    x = curves.evaluate(c, np.linspace(c.knots[0], c.knots[-1], 20001), nder=2)
    return (np.linalg.norm(np.cross(x[:, 1], x[:, 2]), axis=1) / np.linalg.norm(x[:, 1], axis=1) ** 3).max()


def test_folding_undulated_fibre():
    """y = a sin(4π s) on a chord of 1: the end tangents along the chord make the largest curvature the ends'
    turn onto the wave (30 at a = 0.01, against a (4π)² = 1.6 at the crests).  a = 0.01, r = 1e-3: κ r as
    from 20001 points (1e-6); r = 0.01, a = 0.05: κ r = 1.25 ≥ 1, refused with that figure (to its 3 printed
    digits)."""
    nm = _wave(0.01, (2.0, 0.0))
    kappa = _dense_curvature(nm)
    assert kappa > 10 * 0.01 * (4 * np.pi) ** 2
    assert nm.counts["max_curvature_r"] == pytest.approx(kappa * 1e-3, rel=1e-6)
    with pytest.raises(ValueError, match="folds onto itself") as err:
        _wave(0.05, (2.0, 0.0), radius=0.01)
    nm = _wave(0.05, (2.0, 0.0), radius=1e-3)
    assert _figure(r"κ r = (\S+) >= 1", str(err.value)) == pytest.approx(_dense_curvature(nm) * 0.01, rel=5e-3)


def test_self_contact_of_a_coiled_fibre():
    """A helix of radius 3 r and pitch 1.5 r (κ r = 0.33: no fold) touches itself from turn to turn: refused,
    the gap reported between the pitch and the pitch widened by the sample spacing (≤ r/2)."""
    r, R, pitch = 0.01, 0.03, 0.015
    nm = _replace_curve(build_model(_bars(((0.5, 0.5, 0.2), (0.5, 0.5, 0.8))), radius=r),
                        curves.helix(R, pitch, 2.0))
    with pytest.raises(ValueError, match="fibre 0 touches itself") as err:
        check_geometry(nm)
    gap = _figure(r"apart along it are (\S+) \(", str(err.value))
    assert pitch * (1 - 1e-3) <= gap <= math.hypot(pitch, r / 4) * (1 + 1e-3)


def test_fibre_leaving_the_box():
    """Half a sine wave (wave number ½) of amplitude a on a fibre 0.01 from the face y = 0: its centre line
    leaves the box by a·|n2_y| − 0.01 (n2 the fibre's drawn wave axis).  a = 0.03: a warning with that figure
    (to 1e-3); a = 0.2: more than 5 % of the box side out, refused with that figure (3 printed digits)."""
    start, end = (0.0, 0.01, 0.5), (1.0, 0.01, 0.5)
    seed = 0
    with pytest.warns(ModelWarning, match="fibre 0 leaves the box"):
        nm = _wave(0.03, (0.5, 0.0), start, end, seed)
    n2y = nm.frames[0][1][1]
    assert n2y < -0.5   # the seed that sends the wave towards y = 0
    assert nm.counts["max_box_excursion"] == pytest.approx(0.03 * -n2y - 0.01, rel=1e-3)
    with pytest.raises(ValueError, match="fibre 0 leaves the box") as err:
        _wave(0.2, (0.5, 0.0), start, end, seed)
    assert _figure(r"leaves the box .* by (\S+) \(", str(err.value)) == pytest.approx(0.2 * -n2y - 0.01, rel=5e-3)
    assert "more than 5% of the smallest box side (0.05)" in str(err.value)


def test_undulation_of_ten_chords_is_refused():
    """The issue's case: amplitude 10 × the chord on a 30-seed Voronoi network (r = 1e-3) is refused."""
    net = voronoi_network(30, 1)
    with pytest.raises(ValueError, match="folds onto itself|touches itself|leaves the box"):
        build_model(net, radius=1e-3, undulation=Undulation(10.0, seed=1))


def test_fibres_closer_than_their_diameter():
    """Two parallel fibres d apart (r = 0.01): d = 0.015 < 2 r is reported with the gap d/r = 1.5 (1e-9);
    d = 0.025 is not; fibres meeting at a junction at 20° are not compared near it (no warning)."""
    bars = lambda d: _bars(((0, 0.5, 0.5), (1, 0.5, 0.5)), ((0, 0.5 + d, 0.5), (1, 0.5 + d, 0.5)))
    with pytest.warns(ModelWarning, match=r"1 pairs of fibres come closer than their diameter 2 r = 0.02"):
        nm = build_model(bars(0.015), radius=0.01, h=0.05)
    assert nm.counts["close_fibre_pairs"] == 1
    assert nm.counts["min_fibre_gap"] == pytest.approx(1.5, rel=1e-9)
    with no_model_warning():
        nm = build_model(bars(0.025), radius=0.01, h=0.05)
        assert nm.counts["close_fibre_pairs"] == 0 and nm.counts["min_fibre_gap"] == math.inf
        a = np.radians(20)
        nm = build_model(_star(directions=((1, 0, 0), (np.cos(a), np.sin(a), 0), (-1, 0.1, 0))), radius=5e-3)
        assert nm.counts["close_fibre_pairs"] == 0 and nm.counts["max_curvature_r"] <= 1e-12
