"""Bad input fails with a ValueError (FileNotFoundError / OSError for files) whose message names the problem.

Decisions: a DOF prescribed twice with different values, and a load on a prescribed DOF (it would vanish
into the reaction) are contradictory supports (ValueError); prescribing the same value twice is allowed.
"""
from pathlib import Path

import numpy as np
import pytest

from isofin_fx import benchmarks as B
from isofin_fx import boxload, curves, io, network, report
from isofin_fx.assembly import add_element_forces
from isofin_fx.model import Material, Model, Section, circular_section
from isofin_fx.problem import Problem
from isofin_fx.scene import Scene
from isofin_fx.solvers import NewtonOptions, arc_length, solve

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
    "state of the wrong shape": (lambda: Problem(Scene(_beam()[0])).strip_kink(np.zeros((2, 4))),
                                 r"state U must have shape \(n_nodes, 4\)"),
    "stretch of a state of the wrong shape": (lambda: Problem(Scene(_beam()[0])).min_stretch(np.zeros((2, 4))),
                                              r"state U must have shape \(n_nodes, 4\)"),
    "stretch of a NaN state": (lambda: Problem(Scene(_beam()[0])).min_stretch(
        np.full((_beam()[0].n_nodes, 4), np.nan)), "NaN or inf"),
    "tangent turn of a NaN state": (lambda: Problem(Scene(_beam()[0])).tangent_reversal(
        np.full((_beam()[0].n_nodes, 4), np.nan)), "NaN or inf"),
    "frames rebased at an inf state": (lambda: Problem(Scene(_beam()[0], effects="spatial")).update_frames(
        np.full((_beam()[0].n_nodes, 4), np.inf), 1.0), "NaN or inf"),
    "no Newton steps": (lambda: solve(Problem(Scene(_beam()[0])), n_steps=0), "n_steps"),
    "element forces of the wrong shape": (lambda: add_element_forces(np.zeros(8), np.zeros(8), np.array([[0, 1]]),
                                                                     np.zeros((2, 8))), "Fe: expected shape"),
    "element forces on nodes beyond the arrays": (lambda: add_element_forces(
        np.zeros(8), np.zeros(8), np.array([[1, 2]]), np.zeros((1, 8))), r"node indices must lie in \[0, 2\)"),
    "unknown criterion": (lambda: NewtonOptions(criterion="loose"), "criterion"),
    "empty network": (lambda: network.FibreNetwork(np.zeros((0, 3)), np.zeros((0, 2), int)), "fibre|empty"),
    "zero-length fibre": (lambda: network.FibreNetwork(np.array([[0.1, 0.1, 0.1], [0.1, 0.1, 0.1]]),
                                                       np.array([[0, 1]])), "coincident|zero|duplicate"),
    "volume fraction >= 1": (lambda: network.radius_from_volume_fraction(network.load(_mesh()), 1.0), "fraction"),
    "unreachable connectivity": (lambda: network.voronoi_network(30, 1, z_target=5.0), "target|z"),
    "corrupt network file": (lambda: network.load(_corrupt()), "format|corrupt|not|invalid"),
    "bad polyline shape": (lambda: io.XDMFSeries("/tmp/isofin_bad.xdmf", np.zeros((3, 2)), np.array([[0, 1]])),
                           "points|shape"),
    "zero-length line": (lambda: curves.line([0.2, 0, 0], [0.2, 0, 0]), "coincide"),
    "zero-length beam": (lambda: _degenerate_beam(), "degenerate parametrisation"),
    "duplicate network nodes": (lambda: network.FibreNetwork(np.array([[0, 0, 0], [.5, .5, .5], [.5, .5, .5], [1, 1, 1.]]),
                                                             np.array([[0, 1], [2, 3]])), "coincident nodes"),
    "duplicate fibres": (lambda: network.FibreNetwork(np.array([[0, 0, 0], [.5, .5, .5]]), np.array([[0, 1], [1, 0]])),
                         "duplicate fibres"),
    "network nodes shape": (lambda: network.FibreNetwork(np.zeros((2, 2)), np.array([[0, 1]])), r"shape \(n, 3\)"),
    "volume fraction <= 0": (lambda: network.radius_from_volume_fraction(network.load(_mesh()), 0.0), "fraction"),
    "prescribed value count": (lambda: Scene(_beam()[0]).fix(0, (0, 1), values=[1, 2, 3]), "prescribed values.*2 values"),
    "load value count": (lambda: Scene(_beam()[0]).load(0, (0, 1), [1, 2, 3]), "loads.*2 values"),
    "NaN load": (lambda: Scene(_beam()[0]).load(0, (1,), np.nan), "loads must be finite"),
    "load on a prescribed DOF": (lambda: _load_on_support(), "contradictory supports: a load on node 0 component 1"),
    "wrong state shape": (lambda: solve(_clamped(), U0=np.zeros((3, 4))), r"shape \(n_nodes, 4\)"),
    "moment on a missing patch": (lambda: Scene(_beam()[0]).end_moment(5, 1.0), "patch 5 does not exist"),
    "unknown patch end": (lambda: Scene(_beam()[0]).clamp(0, "middle"), "'start' or 'end'"),
    "unknown box face": (lambda: boxload.face_nodes(np.zeros((2, 3)), np.zeros(3), np.ones(3), "x2"), "unknown face 'x2'"),
    "inverted box": (lambda: boxload.face_nodes(np.zeros((2, 3)), np.ones(3), np.zeros(3), "x0"), "box_hi must exceed"),
    "negative face tolerance": (lambda: boxload.face_nodes(np.zeros((2, 3)), np.zeros(3), np.ones(3), "x0", tol=-1.0),
                                "tolerance must be finite and >= 0"),
    "face points of the wrong shape": (lambda: boxload.face_nodes(np.zeros((2, 2)), np.zeros(3), np.ones(3), "x0"),
                                       r"points \(n, 3\)"),
    "box strain inverting the box": (lambda: boxload.box_scene(_network_with_loose_piece(), mode="UAX", max_strain=-1.0),
                                     "inverts the box"),
    "sampler without segments": (lambda: io.Sampler(_network_with_loose_piece().model, per_element=0),
                                 "per_element must be an integer >= 1"),
    "unknown box mode": (lambda: boxload.box_scene(_network_with_loose_piece(), mode="TWIST"),
                         "unknown box boundary-condition mode 'TWIST'"),
    "corrupt .mat file": (lambda: network.load_mat(_garbage(".mat")), "not a readable MATLAB"),
    ".mat without Segment": (lambda: network.load_mat(_savemat({"X": np.zeros(3)})), "no 'Segment'"),
    ".mat Segment shape": (lambda: network.load_mat(_savemat({"Segment": np.zeros((3, 5))})), r"shape \(n, 6\)"),
    "wrong .npz keys": (lambda: network.load(_savez(a=np.zeros(3))), "corrupt network file: keys"),
    "Newton max_iter < 1": (lambda: NewtonOptions(max_iter=0), "max_iter must be an integer >= 1"),
    "Newton growth < 1": (lambda: NewtonOptions(growth=0.5), "growth must be >= 1"),
    "Newton stable not a bool": (lambda: NewtonOptions(stable="yes"), "stable must be True or False"),
    "Newton mixed tangent without the energy criterion": (lambda: NewtonOptions(mixed=True),
                                                          "mixed .* works with the energy criterion only"),
    "arc length ds <= 0": (lambda: arc_length(_clamped(), ds=0.0, n_steps=5), "ds > 0"),
    "checkpoint state shape": (lambda: io.Checkpoint(_tmpdir()).write(0, 0.0, np.zeros((3, 3))), r"\(n_nodes, 4\)"),
}

FILE_CASES = {
    "missing network file": (lambda: network.load("/nonexistent/net.npz"), FileNotFoundError, "no such network file"),
    "missing .mat file": (lambda: network.load_mat("/nonexistent/net.mat"), FileNotFoundError, "no such .mat"),
    "empty checkpoint": (lambda: io.read_checkpoint(_tmpdir()), FileNotFoundError, "holds no steps"),
    "missing checkpoint": (lambda: io.read_checkpoint("/nonexistent/ck"), FileNotFoundError, "no checkpoint directory"),
}


def _degenerate_beam():
    m = Model()
    m.add_patch(curves.Curve(2, K2, np.full((3, 3), 0.3)), circular_section(0.01), Material(1.0))
    return Problem(Scene(m))


def _clamped():
    m, n = _beam()
    s = Scene(m)
    s.clamp(0)
    s.load(n[-1], (1,), 1e-9)
    return Problem(s)


def _load_on_support():
    m, n = _beam()
    s = Scene(m)
    s.clamp(0)
    s.load(n[0], (1,), 1.0)
    return Problem(s)


def _tmpdir():
    import tempfile
    return tempfile.mkdtemp()


def _garbage(suffix):
    path = Path(_tmpdir()) / f"garbage{suffix}"
    path.write_bytes(b"this is not a file of that kind" * 4)
    return path


def _savemat(arrays):
    import scipy.io
    path = Path(_tmpdir()) / "net.mat"
    scipy.io.savemat(path, arrays)
    return path


def _savez(**arrays):
    path = Path(_tmpdir()) / "net.npz"
    np.savez(path, **arrays)
    return path


def _shared_far():
    m, n = _beam()
    m.add_patch(curves.line([2, 0, 0], [3, 0, 0]), circular_section(1e-2), Material(1.0), shared={0: n[-1]})


def _mesh():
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


@pytest.mark.parametrize("case", list(FILE_CASES))
def test_bad_file_raises_named_error(case):
    fn, exc, pattern = FILE_CASES[case]
    with pytest.raises(exc, match=pattern):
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


@pytest.mark.parametrize("writer", ["StepTable", "XDMFSeries", "write_json", "Checkpoint", "write_table",
                                    "RunWriter"])
def test_unwritable_output_directory(tmp_path, writer):
    """A regular file where the output directory should be: OSError naming the directory."""
    blocker = tmp_path / "file"
    blocker.write_text("x")
    out = blocker / "sub"
    make = {"StepTable": lambda: io.StepTable(out / "steps.csv", ["a"]),
            "XDMFSeries": lambda: io.XDMFSeries(out / "a.xdmf", np.eye(3), np.array([[0, 1]])),
            "write_json": lambda: io.write_json(out / "a.json", {}),
            "Checkpoint": lambda: io.Checkpoint(out / "ck"),
            "write_table": lambda: report.write_table(out / "a.csv", ["a"], []),
            "RunWriter": lambda: report.RunWriter(out, "run").start(_clamped())}
    with pytest.raises(OSError, match="cannot create output directory.*file/sub"):
        make[writer]()


def _network_with_loose_piece():
    """Fibre 0 spans the box from x0 to x1; fibres 1-2 hang from one node on the free face z0."""
    from isofin_fx import junctions

    nodes = np.array([[0.0, 0.5, 0.5], [1.0, 0.5, 0.5], [0.4, 0.2, 0.0], [0.5, 0.3, 0.3], [0.6, 0.4, 0.35]])
    net = network.FibreNetwork(nodes, np.array([[0, 1], [2, 3], [3, 4]]), radius=0.01)
    return junctions.build_model(net, degree=3, h=0.2)


def test_unsupported_network_piece():
    """A network piece that uniaxial box loading (x faces) does not hold: with unsupported="raise",
    box_scene names its fibres instead of letting the tangent go singular."""
    with pytest.raises(ValueError, match=r"UAX: 2 fibres form part.*free rigid motion.*\[1, 2\]"):
        boxload.box_scene(_network_with_loose_piece(), mode="UAX", unsupported="raise")
