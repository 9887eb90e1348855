"""Planar fibre networks in any plane z = c run on the planar DOFs (u_x, u_y) and give the spatial answer;
a network in a plane not normal to z is spatial, and the reason names that plane."""
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from isofin_fx.boxload import box_scene
from isofin_fx.junctions import build_model
from isofin_fx.network import FibreNetwork
from isofin_fx.problem import Problem
from isofin_fx.scene import Scene, infer_effects
from isofin_fx.solvers import NewtonOptions, solve

TIGHT = NewtonOptions(criterion="energy", etol=1e-14, noise_hits=2)  # verification settings


def planar_lattice(c, seed=4):
    """Perturbed 3 × 3 lattice of valence-4 junctions in the plane z = c of the box [0, 1]² × [c − ½, c + ½]:
    12 fibres between neighbouring junctions, 12 from the border junctions to the x and y faces."""
    rng = np.random.default_rng(seed)
    g = np.array([0.25, 0.5, 0.75])
    J = np.array([[x, y] for y in g for x in g]) + rng.uniform(-0.04, 0.04, (9, 2))
    nodes, fibres = [*J], []
    for i in range(3):
        for j in range(3):
            k = 3 * i + j
            if j < 2:
                fibres.append((k, k + 1))
            if i < 2:
                fibres.append((k, k + 3))
            for on, face in ((j == 0, (0.0, J[k, 1])), (j == 2, (1.0, J[k, 1])),
                             (i == 0, (J[k, 0], 0.0)), (i == 2, (J[k, 0], 1.0))):
                if on:
                    nodes.append(face)
                    fibres.append((k, len(nodes) - 1))
    xyz = np.c_[np.array(nodes), np.full(len(nodes), float(c))]
    return FibreNetwork(xyz, np.array(fibres), (0.0, 0.0, c - 0.5), (1.0, 1.0, c + 0.5), radius=2e-3)


def _biax(c, effects=None):
    nm = build_model(planar_lattice(c), h=0.05)
    bl = box_scene(nm, "BIAX", 0.03, effects=effects)
    pb = Problem(bl.scene)
    res = solve(pb, n_steps=3, options=TIGHT)
    return pb, np.array([r.U for r in res]), np.array([r.energy.sum() for r in res])


@pytest.fixture(scope="module")
def runs():
    return {(c, eff): _biax(c, eff) for c in (0.0, 0.5) for eff in (None, "spatial")}


def test_planar_inferred_in_any_plane_z_const(runs):
    """In z = 0 and z = 0.5 alike: planar inferred (2 DOFs a node), the reason names the plane."""
    for c in (0.0, 0.5):
        pb = runs[c, None][0]
        spatial = runs[c, "spatial"][0]
        assert pb.effects == "planar" and pb.reason == f"geometry, loads and supports lie in the plane z = {c:g}"
        assert (pb.n_dofs, spatial.n_dofs) == (2 * pb.n_nodes, 4 * pb.n_nodes)
        assert pb.n_nodes == spatial.n_nodes == runs[0.0, None][0].n_nodes


def test_planar_run_equals_spatial_run(runs):
    """BIAX to 3 % on the lattice in z = 0.5 (322 nodes: 644 planar DOFs, 1288 spatial): the planar path
    equals the spatial one to 1e-11 of max |u| (measured 5.9e-14; both solved to etol 1e-14), energies to
    1e-12 relative (1.4e-14); the spatial run keeps u_z and θ at 1e-10 of max |u| (2.1e-12); and the
    z = 0.5 planar path equals the z = 0 one (translation) to 1e-12 (measured 0)."""
    _, u2, e2 = runs[0.5, None]
    _, u4, e4 = runs[0.5, "spatial"]
    scale = np.abs(u4[..., :3]).max()
    assert scale > 1e-3   # a real deformation (face displacement 0.03)
    assert np.abs(u2[..., :2] - u4[..., :2]).max() <= 1e-11 * scale
    assert np.abs(u4[..., 2:]).max() <= 1e-10 * scale
    np.testing.assert_allclose(e2[1:], e4[1:], rtol=1e-12)
    _, u0, e0 = runs[0.0, None]
    assert np.abs(u0 - u2).max() <= 1e-12 * scale
    np.testing.assert_allclose(e0[1:], e2[1:], rtol=1e-12)


def test_tilted_plane_is_spatial_and_names_its_normal():
    """The lattice turned by 30° about x lies in the plane with normal (0, −sin 30°, cos 30°): spatial
    (its junction arcs are curved, so not torsion-free), and the reason gives that normal to 1e-6."""
    net = planar_lattice(0.0)
    rot = Rotation.from_euler("x", 30, degrees=True)
    x = rot.apply(net.nodes - 0.5) + 0.5
    tilted = FibreNetwork(x, net.fibres, x.min(axis=0) - 0.1, x.max(axis=0) + 0.1, radius=net.radius)
    name, why = infer_effects(Scene(build_model(tilted, h=0.05).model))
    normal = np.array([0.0, -np.sin(np.pi / 6), np.cos(np.pi / 6)])
    assert name == "spatial" and "curved patches" in why
    assert f"planar with normal {np.round(normal, 6).tolist()}" in why


def test_out_of_plane_load_on_a_planar_network_is_named():
    """The lattice in z = 0.5 with a load along z on one junction: spatial, and the reason says why (the arcs
    are curved, the load is out of plane)."""
    s = box_scene(build_model(planar_lattice(0.5), h=0.05), "BIAX", 0.03).scene
    s.load(0, (2,), 1e-3)
    name, why = infer_effects(s)
    assert name == "spatial"
    assert why == "spatial kinematics needed: curved patches, out-of-plane loads, supports or moments"
