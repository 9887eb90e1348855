"""Diagnostics of a state: the tangent reversal that makes the beam's frame singular, the strips' kink."""
import numpy as np
import pytest

from isofin_fx import benchmarks as B
from isofin_fx import curves
from isofin_fx.model import Material, Model, circular_section
from isofin_fx.problem import Problem
from isofin_fx.scene import Scene


def test_tangent_reversal_is_the_cosine_of_the_tangent_turn():
    """A straight fibre along x whose control points are rotated rigidly by φ about z: every Gauss point's
    tangent turns by φ, so min T·t = cos φ (to round-off)."""
    m = Model()
    m.add_patch(B.straight_patch(1.0, 3, 4), circular_section(1e-2), Material(1e6, 0.3))
    s = Scene(m)
    s.clamp(0)
    pb = Problem(s)
    for phi in (0.3, 2.0, 3.0):
        c, sn = np.cos(phi), np.sin(phi)
        X = m.X
        U = np.zeros((m.n_nodes, 4))
        U[:, 0] = c * X[:, 0] - sn * X[:, 1] - X[:, 0]
        U[:, 1] = sn * X[:, 0] + c * X[:, 1] - X[:, 1]
        cos, patch = pb.tangent_reversal(U)
        assert cos == pytest.approx(np.cos(phi), abs=1e-14) and patch == 0


def test_strip_kink_is_the_angle_between_the_legs():
    """Two collinear patches joined by a straight strip, the second turned rigidly about the joint by θ:
    the strip's kink is θ (to round-off), in that strip's patch; a model without strips reports (0, −1)."""
    m = Model()
    sec, mat = circular_section(1e-2), Material(1e6, 0.3)
    first = m.add_patch(B.straight_patch(1.0, 3, 4), sec, mat)
    second = m.add_patch(curves.line([1, 0, 0], [1.5, 0, 0], degree=3, n_elements=2), sec, mat,
                         shared={0: first[-1]})
    strip = m.join(0, 1, factor=100.0)
    s = Scene(m)
    s.clamp(0)
    pb = Problem(s)
    joint = m.X[second[0]]
    for theta in (1e-6, 0.4, 2.5):
        c, sn = np.cos(theta), np.sin(theta)
        R = np.array([[c, -sn, 0], [sn, c, 0], [0, 0, 1]])
        U = np.zeros((m.n_nodes, 4))
        U[second[1:], :3] = (m.X[second[1:]] - joint) @ R.T + joint - m.X[second[1:]]
        kink, patch = pb.strip_kink(U)
        assert kink == pytest.approx(theta, rel=1e-9) and patch == strip
    bare = Model()
    bare.add_patch(B.straight_patch(1.0, 3, 4), sec, mat)
    sb = Scene(bare)
    sb.clamp(0)
    assert Problem(sb).strip_kink(np.zeros((bare.n_nodes, 4))) == (0.0, -1)


@pytest.mark.parametrize("c", [1.7, 0.4, 1e-3])
def test_min_stretch_is_the_factor_of_a_uniform_scaling(c):
    """A straight fibre and a quarter circle (separate patches) whose control points are scaled by c about
    the origin: every Gauss point's |x'|/|A1| is c (to round-off), so min_stretch is c; the degree-2 arc is
    rational, its weights unchanged by the scaling.  A rigid rotation leaves it at 1."""
    m = Model()
    sec, mat = circular_section(1e-2), Material(1e6, 0.3)
    m.add_patch(B.straight_patch(1.0, 3, 4), sec, mat)
    m.add_patch(curves.circular_arc([0, 2, 0], 0.5, 0.0, np.pi / 2, degree=2, n_elements=3), sec, mat)
    s = Scene(m)
    s.clamp(0)
    pb = Problem(s)
    U = np.zeros((m.n_nodes, 4))
    U[:, :3] = (c - 1) * m.X
    stretch, patch = pb.min_stretch(U)
    assert stretch == pytest.approx(c, rel=1e-13) and patch in (0, 1)
    R = np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]])
    U[:, :3] = m.X @ R.T - m.X
    assert pb.min_stretch(U)[0] == pytest.approx(1.0, rel=1e-13)
