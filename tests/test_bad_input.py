"""Bad input fails with a ValueError (or OSError for files) whose message names the problem."""
import numpy as np
import pytest

from isofin_fx import benchmarks as B
from isofin_fx import curves, io, network
from isofin_fx.model import Material, Model, Section, circular_section
from isofin_fx.problem import Problem
from isofin_fx.scene import Scene
from isofin_fx.solvers import NewtonOptions, solve

P3 = np.array([[0.0, 0, 0], [0.5, 0.1, 0], [1.0, 0, 0]])
K2 = [0, 0, 0, 1, 1, 1]


def _beam():
    m = Model()
    n = m.add_patch(B.straight_patch(1.0, 3, 4), circular_section(0.01), Material(1.0))
    return m, n


CASES = {
    "NaN coordinates": (lambda: curves.Curve(2, K2, np.where(P3 == 0.5, np.nan, P3)), "NaN|finite"),
    "inf coordinates": (lambda: curves.Curve(2, K2, np.where(P3 == 0.5, np.inf, P3)), "NaN|finite|inf"),
    "non-monotone knots": (lambda: curves.Curve(2, [0, 0, 0, 1, 0.5, 1, 1], np.r_[P3, P3[-1:] + 1]), "decreas|monoton"),
    "wrong knot count": (lambda: curves.Curve(2, [0, 0, 0, 1, 1], P3), "knot"),
    "degree < 1": (lambda: curves.Curve(0, [0, 1, 1], P3[:2]), "degree"),
    "weights <= 0": (lambda: curves.Curve(2, K2, P3, [1, -1, 1]), "weight"),
    "mismatched weights": (lambda: curves.Curve(2, K2, P3, [1, 1]), "weight"),
    "wrong point shape": (lambda: curves.Curve(2, K2, np.zeros((3, 4))), "shape|points|coordinates"),
    "radius <= 0": (lambda: circular_section(0.0), "radius"),
    "section constant": (lambda: Section(A=-1, I2=1, I3=1, J=1), "A"),
    "E <= 0": (lambda: Material(-1.0), "Young"),
    "nu >= 0.5": (lambda: Material(1.0, 0.5), "Poisson"),
    "nu <= -1": (lambda: Material(1.0, -1.0), "Poisson"),
    "support on a missing node": (lambda: Scene(_beam()[0]).fix(99, (0,)), "node 99 does not exist"),
    "load on a missing node": (lambda: Scene(_beam()[0]).load(-1, (0,), 1.0), "does not exist"),
    "unknown component": (lambda: Scene(_beam()[0]).fix(0, ("w",)), "component"),
    "unknown effect set": (lambda: Problem(Scene(_beam()[0], effects="magic")), "effect set"),
    "unknown patch role": (lambda: Model().add_patch(curves.line([0, 0, 0], [1, 0, 0]), circular_section(1e-2),
                                                     Material(1.0), role="rope"), "role"),
    "shared node far away": (lambda: _shared_far(), "away from shared node"),
    "strip on missing nodes": (lambda: _beam()[0].add_strip([0, 1, 99], circular_section(1e-2), Material(1.0)), "strip"),
    "empty model": (lambda: Problem(Scene(Model())), "no patches"),
    "no Newton steps": (lambda: solve(Problem(Scene(_beam()[0])), n_steps=0), "n_steps"),
    "unknown criterion": (lambda: NewtonOptions(criterion="loose"), "criterion"),
    "empty network": (lambda: network.FibreNetwork(np.zeros((0, 3)), np.zeros((0, 2), int)), "fibre|empty"),
    "zero-length fibre": (lambda: network.FibreNetwork(np.array([[0.1, 0.1, 0.1], [0.1, 0.1, 0.1]]),
                                                       np.array([[0, 1]])), "coincident|zero|duplicate"),
    "volume fraction >= 1": (lambda: network.radius_from_volume_fraction(network.load(_mesh()), 1.0), "fraction"),
    "unreachable connectivity": (lambda: network.voronoi_network(30, 1, z_target=5.0), "target|z"),
    "corrupt network file": (lambda: network.load(_corrupt()), "format|corrupt|not|invalid"),
    "bad polyline shape": (lambda: io.XDMFSeries("/tmp/isofin_bad.xdmf", np.zeros((3, 2)), np.array([[0, 1]])),
                           "points|shape"),
}


def _shared_far():
    m, n = _beam()
    m.add_patch(curves.line([2, 0, 0], [3, 0, 0]), circular_section(1e-2), Material(1.0), shared={0: n[-1]})


def _mesh():
    from pathlib import Path
    return Path(__file__).parents[1] / "meshes" / "voronoi60_seed1.npz"


def _corrupt(tmp=[]):
    import tempfile
    f = tempfile.NamedTemporaryFile(suffix=".npz", delete=False)
    f.write(b"PK\x03\x04 this is not a network")
    f.close()
    return f.name


@pytest.mark.parametrize("case", list(CASES))
def test_bad_input_raises_named_error(case):
    fn, pattern = CASES[case]
    with pytest.raises(ValueError, match=pattern):
        fn()


def test_contradictory_supports():
    s = Scene(_beam()[0])
    s.fix(0, (0,), values=0.1)
    with pytest.raises(ValueError, match="contradictory supports: node 0 component 0"):
        s.fix(0, (0,), values=0.2)


@pytest.mark.parametrize("supports,free", [((), "translation along x, translation along y, rotation about z"),
                                           (((0, (0, 1)),), "rotation about z")])
def test_unsupported_structure_names_free_mode(supports, free):
    """A planar cantilever without its clamp: solve() refuses and names the free rigid-body modes."""
    s = B.mainspring_scene()
    s.prescribed.clear()
    for node, comps in supports:
        s.fix(node, comps)
    with pytest.raises(ValueError, match=free):
        solve(Problem(s))


def test_unsupported_piece_of_two_is_named():
    """Two separate beams, one clamped: the other piece's six modes are reported."""
    m, n = _beam()
    m.add_patch(curves.line([0, 1, 0], [1, 1, 0.5]), circular_section(0.01), Material(1.0))
    s = Scene(m, effects="spatial")
    s.clamp(0)
    with pytest.raises(ValueError, match="piece 1 .*translation along x.*rotation about z"):
        Problem(s).check_supported()


def test_unwritable_output_directory(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(OSError, match="file"):
        io.StepTable(blocker / "sub" / "steps.csv", ["a"])
