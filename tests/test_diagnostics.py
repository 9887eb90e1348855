"""Diagnostics of a state: the tangent reversal that makes the beam's frame singular."""
import numpy as np
import pytest

from isofin_fx import benchmarks as B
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
