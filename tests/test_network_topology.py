"""Network topology: Voronoi generation, clean-up and pruning, .mat import, save/load, bad input."""
from __future__ import annotations

import dataclasses
import math
from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest
import scipy.io
from scipy.spatial import cKDTree

from isofin_fx import network as nw
from isofin_fx.network import (FibreNetwork, load, load_mat, radius_from_volume_fraction, save,
                               voronoi_network)

REPO = Path(__file__).parents[1]
MAT_DIR = REPO.parent / "shared" / "data" / "isofin-networks"
MAT_FILES = sorted(MAT_DIR.glob("*/*.mat"))
SEEDS = (1, 2, 3)


@pytest.fixture(scope="module")
def nets():
    return {s: voronoi_network(60, s) for s in SEEDS}


def neighbour_sets(net):
    """Independent adjacency: node -> set of distinct neighbours, by a plain loop."""
    adj = defaultdict(set)
    for i, j in net.fibres.tolist():
        adj[i].add(j)
        adj[j].add(i)
    return adj


def interior_by_coordinates(net):
    """Interior nodes from the coordinates alone: no coordinate equal to a face value."""
    x = net.nodes
    return ~((x == net.box_lo) | (x == net.box_hi)).any(axis=1)


# --------------------------------------------------------------------------------------------------
# Voronoi generation
# --------------------------------------------------------------------------------------------------

def test_voronoi_skeleton_is_a_voronoi_diagram():
    """Before clipping: each vertex inside the box is equidistant (rel. 1e-9) from its 4 nearest
    seeds and has 4 edges; each edge midpoint is equidistant from exactly 3 nearest seeds."""
    rng = np.random.default_rng(7)
    lo, hi = np.full(3, -0.005), np.full(3, 1.005)
    seeds = rng.uniform(lo, hi, size=(60, 3))
    x, e = nw._voronoi_edges(seeds, lo, hi)
    inside = ((x > 0) & (x < 1)).all(axis=1)
    d, _ = cKDTree(seeds).query(x[inside], k=5)
    assert np.all((d[:, 3] - d[:, 0]) / d[:, 0] < 1e-9)
    assert np.all((d[:, 4] - d[:, 3]) / d[:, 0] > 1e-9)
    assert np.all(np.bincount(e.ravel(), minlength=len(x))[inside] == 4)
    mid = 0.5 * (x[e[:, 0]] + x[e[:, 1]])
    mid = mid[((mid > 0) & (mid < 1)).all(axis=1)]
    d, _ = cKDTree(seeds).query(mid, k=4)
    assert np.all((d[:, 2] - d[:, 0]) / d[:, 0] < 1e-9)
    assert np.all((d[:, 3] - d[:, 2]) / d[:, 0] > 1e-9)


def test_clip_to_box_against_sampling():
    """Clipped length = (fraction of 4001 samples inside the box) x length, to 2/4000 of the length;
    every new end is collinear with its segment and has a coordinate exactly on a face."""
    rng = np.random.default_rng(3)
    x = rng.uniform(-0.6, 1.6, size=(300, 3))
    e = np.arange(300).reshape(-1, 2)
    xc, ec = nw._clip_to_box(x, e, np.zeros(3), np.ones(3))
    s = np.linspace(0.0, 1.0, 4001)[:, None, None]
    samples = x[e[:, 0]] + s * (x[e[:, 1]] - x[e[:, 0]])
    inside = ((samples >= 0) & (samples <= 1)).all(axis=2).mean(axis=0)
    length = np.linalg.norm(x[e[:, 1]] - x[e[:, 0]], axis=1)
    kept = inside > 0
    assert len(ec) == kept.sum()
    clipped = np.linalg.norm(xc[ec[:, 1]] - xc[ec[:, 0]], axis=1)
    assert np.all(np.abs(clipped - inside[kept] * length[kept]) <= 2 / 4000 * length[kept])
    assert 60 <= kept.sum() <= 140 and (inside[kept] < 1).sum() >= 40     # many actually cut
    a, u = x[e[kept, 0]], (x[e[kept, 1]] - x[e[kept, 0]]) / length[kept, None]
    for col in (0, 1):
        p = xc[ec[:, col]]
        assert np.abs(np.cross(p - a, u)).max() < 1e-12
        new = ~(p[:, None, :] == x[None]).all(axis=2).any(axis=1)
        assert ((p[new] == 0) | (p[new] == 1)).any(axis=1).all()


@pytest.mark.parametrize("seed", SEEDS)
def test_generated_network_statistics(nets, seed):
    net = nets[seed]
    adj = neighbour_sets(net)
    interior = interior_by_coordinates(net)
    z = np.mean([len(adj[i]) for i in np.flatnonzero(interior)])
    lengths = np.array([math.dist(net.nodes[i], net.nodes[j]) for i, j in net.fibres.tolist()])
    print(f"seed {seed}: {net.n_fibres} fibres, {net.n_nodes} nodes, z = {z:.4f}, "
          f"mean L = {lengths.mean():.4f}, z_natural = {net.meta['z_natural']:.3f}")
    assert abs(z - 3.4) <= 0.05
    assert net.connectivity() == pytest.approx(z, abs=1e-14)
    assert abs(lengths.mean() - 0.145) <= 0.3 * 0.145        # reference networks: 0.14-0.15
    assert 250 <= net.n_fibres <= 400                         # reference networks: 296-344
    np.testing.assert_allclose(net.fibre_lengths, lengths, rtol=1e-15)
    assert net.total_length == pytest.approx(lengths.sum(), rel=1e-13)


@pytest.mark.parametrize("seed", SEEDS)
def test_generated_network_invariants(nets, seed):
    net = nets[seed]
    x, lo, hi = net.nodes, net.box_lo, net.box_hi
    assert np.all(x >= lo - 1e-12) and np.all(x <= hi + 1e-12)
    assert net.fibre_lengths.min() >= 0.03                                 # min_length
    interior = interior_by_coordinates(net)
    np.testing.assert_array_equal(net.face_mask, ~interior)               # face ends exactly on faces
    dist_to_face = np.minimum(x - lo, hi - x).min(axis=1)
    assert dist_to_face[interior].min() >= 0.01                            # snapped: nothing in (0, snap)
    valence = np.array([len(neighbour_sets(net)[i]) for i in range(net.n_nodes)])
    assert valence[interior].min() >= 3                                    # no dangling / valence-2 ends
    assert not (~interior)[net.fibres].all(axis=1).any()                   # no face-to-face fibre
    shared = int((valence[~interior] >= 2).sum())                          # junctions snapped onto a face
    assert shared == net.meta["n_face_nodes_shared"] and shared <= 6
    assert valence[~interior].min() == 1 and (valence[~interior] == 1).sum() >= 80
    np.testing.assert_array_equal(net.junction_nodes, np.flatnonzero(interior))
    # every connected component reaches a face (nothing floats)
    adj, seen = neighbour_sets(net), set()
    for start in range(net.n_nodes):
        if start in seen:
            continue
        comp, stack = {start}, [start]
        while stack:
            for j in adj[stack.pop()] - comp:
                comp.add(j)
                stack.append(j)
        seen |= comp
        assert (~interior)[list(comp)].any()


@pytest.mark.parametrize("z_target", [3.2, 3.6])
def test_other_targets(z_target):
    for seed in SEEDS:
        net = voronoi_network(60, seed, z_target=z_target)
        assert abs(net.connectivity() - z_target) <= 0.05
        assert net.valence[~net.face_mask].min() >= 3


def test_reproducible_and_seed_dependent(nets):
    again = voronoi_network(60, 1)
    np.testing.assert_array_equal(again.nodes, nets[1].nodes)
    np.testing.assert_array_equal(again.fibres, nets[1].fibres)
    for a, b in ((1, 2), (1, 3), (2, 3)):
        na, nb = nets[a], nets[b]
        same = na.nodes.shape == nb.nodes.shape and np.allclose(na.nodes, nb.nodes)
        assert not same
        assert abs(na.total_length - nb.total_length) > 1e-3


def test_box_scaling():
    """A box of side 2 with all lengths doubled gives the unit-box network scaled by 2 (same seeds in
    box units, same decisions): coordinates to 1e-12, identical topology."""
    unit = voronoi_network(60, 1)
    big = voronoi_network(60, 1, box=((0, 0, 0), (2, 2, 2)), short_edge=0.02, min_length=0.06, snap=0.02)
    np.testing.assert_array_equal(big.fibres, unit.fibres)
    np.testing.assert_allclose(big.nodes, 2 * unit.nodes, atol=1e-12)


def test_unreachable_targets():
    with pytest.raises(ValueError, match="unreachable: above the connectivity"):
        voronoi_network(60, 1, z_target=4.2)
    with pytest.raises(ValueError, match="unreachable: below 3"):
        voronoi_network(60, 1, z_target=2.9)
    with pytest.raises(ValueError, match="unreachable: pruning stalls"):
        voronoi_network(60, 1, z_target=3.0)


def test_radius_from_volume_fraction(nets):
    net = nets[1]
    r = radius_from_volume_fraction(net, 0.0075)
    assert math.pi * r**2 * net.fibre_lengths.sum() == pytest.approx(0.0075, rel=1e-12)
    big = dataclasses.replace(net, nodes=2 * net.nodes, box_hi=np.full(3, 2.0))   # V = 8, ΣL doubled
    rb = radius_from_volume_fraction(big, 0.0075)
    assert math.pi * rb**2 * big.total_length == pytest.approx(0.0075 * 8, rel=1e-12)
    with_phi = voronoi_network(60, 1, volume_fraction=0.0075)
    assert with_phi.radius == pytest.approx(r, rel=1e-15)
    assert voronoi_network(60, 1, radius=1e-3).radius == 1e-3 and net.radius is None


def test_shipped_networks_match_generator(nets):
    for seed in SEEDS:
        shipped = load(REPO / "meshes" / f"voronoi60_seed{seed}.npz")
        np.testing.assert_array_equal(shipped.fibres, nets[seed].fibres)
        np.testing.assert_array_equal(shipped.nodes, nets[seed].nodes)
        assert shipped.radius == pytest.approx(radius_from_volume_fraction(shipped, 0.0075), rel=1e-15)
        assert shipped.meta["seed"] == seed and shipped.meta["volume_fraction"] == 0.0075


# --------------------------------------------------------------------------------------------------
# reference .mat networks
# --------------------------------------------------------------------------------------------------

needs_mat = pytest.mark.skipif(len(MAT_FILES) != 7, reason=f"reference networks not found in {MAT_DIR}")


@needs_mat
@pytest.mark.parametrize("path", MAT_FILES, ids=[f"{p.parent.name}/{p.name}" for p in MAT_FILES])
def test_load_mat(path):
    data = scipy.io.loadmat(str(path))
    seg, junc = data["Segment"], data["Junction"]
    net = load_mat(path)
    # fibres are the Segment rows, end coordinates exactly
    assert net.n_fibres == len(seg)
    np.testing.assert_array_equal(net.nodes[net.fibres].reshape(-1, 6), seg)
    # nodes = distinct end coordinates; valence by counting ends per coordinate
    ends = [tuple(p) for p in seg.reshape(-1, 3).tolist()]
    count = defaultdict(int)
    for p in ends:
        count[p] += 1
    assert net.n_nodes == len(count)
    matched = sum(count.get(tuple(p), 0) >= 2 for p in junc.tolist())
    assert matched == len(junc) == sum(c >= 2 for c in count.values())
    on_face = sum(any(c in (0.0, 1.0) for c in p) for p in junc.tolist())
    assert net.meta["n_junction_entries"] == len(junc) and net.meta["n_junction_on_face"] == on_face
    assert len(net.junction_nodes) == len(junc) - on_face
    # connectivity over interior nodes (no coordinate 0 or 1), distinct neighbours by a set loop
    adj = neighbour_sets(net)
    interior = interior_by_coordinates(net)
    z = np.mean([len(adj[i]) for i in np.flatnonzero(interior)])
    v = net.valence
    print(f"{path.parent.name}/{path.name}: {net.n_fibres} fibres, {net.n_nodes} nodes, z = {z:.4f}, "
          f"mean L = {net.fibre_lengths.mean():.4f}, interior valence histogram {np.bincount(v[interior])}, "
          f"face {np.bincount(v[~interior])}, Junction {len(junc)} ({on_face} on a face)")
    assert net.connectivity() == pytest.approx(z, abs=1e-14)
    assert 3.10 - 0.02 <= z <= 3.17 + 0.02
    if "Segment_Period" in data:
        np.testing.assert_array_equal(net.meta["segment_period"], data["Segment_Period"])
        np.testing.assert_array_equal(net.meta["period"], data["period"].ravel())
        np.testing.assert_array_equal(net.meta["rotation"][5], data["Rotation"][5, 0])


@needs_mat
def test_load_mat_round_trip(tmp_path):
    net = load_mat(MAT_DIR / "undulated" / "Case1_1.mat")
    save(net, tmp_path / "case.npz")
    back = load(tmp_path / "case.npz")
    np.testing.assert_array_equal(back.nodes, net.nodes)
    assert back.meta == net.meta


def _write_mat(tmp_path, **arrays):
    path = tmp_path / "bad.mat"
    scipy.io.savemat(str(path), arrays)
    return path


def test_load_mat_errors(tmp_path):
    good = np.array([[0.1, 0.2, 0.3, 0.4, 0.5, 0.6], [0.4, 0.5, 0.6, 1.0, 0.5, 0.5]])
    net = load_mat(_write_mat(tmp_path, Segment=good, Junction=good[:1, 3:]))
    assert net.n_nodes == 3 and net.meta["n_junction_on_face"] == 0
    with pytest.raises(FileNotFoundError):
        load_mat(tmp_path / "missing.mat")
    text = tmp_path / "text.mat"
    text.write_text("not a mat file at all\n" * 20)
    with pytest.raises(ValueError, match="not a readable MATLAB"):
        load_mat(text)
    cases = [
        (dict(Junction=good[:, :3]), "no 'Segment'"),
        (dict(Segment=good[:, :5]), r"shape \(n, 6\)"),
        (dict(Segment=np.where(good == 0.5, np.nan, good)), "NaN"),
        (dict(Segment=good, Junction=good[:1, :3]), "not nodes of valence >= 2"),
        (dict(Segment=good, Junction=good[:, :2]), r"'Junction' must have shape \(k, 3\)"),
        (dict(Segment=np.vstack([good, good[:1]])), "duplicate fibres"),
        (dict(Segment=np.array([[0.1, 0.2, 0.3, 0.1, 0.2, 0.3]])), "joins a node to itself"),
        (dict(Segment=good, Segment_Period=np.ones((3, 2))), "Segment_Period"),
        (dict(Segment=good + 0.5), "not describe a valid network: node.*outside the box"),
        (dict(Segment=np.array(["abc"])), "'Segment' is not a numeric array"),
    ]
    for arrays, message in cases:
        with pytest.raises(ValueError, match=message):
            load_mat(_write_mat(tmp_path, **arrays))


# --------------------------------------------------------------------------------------------------
# save / load
# --------------------------------------------------------------------------------------------------

def test_save_load_round_trip(tmp_path, nets):
    net = dataclasses.replace(nets[2], radius=6.7e-3)
    path = tmp_path / "net.bin"                       # any name: no '.npz' appended
    save(net, path)
    back = load(path)
    for name in ("nodes", "fibres", "box_lo", "box_hi"):
        a, b = getattr(net, name), getattr(back, name)
        assert a.dtype == b.dtype and np.array_equal(a, b)
    assert back.radius == 6.7e-3 and back.meta == net.meta
    save(nets[3], path)
    assert load(path).radius is None


def test_load_rejects_corrupt_and_wrong_version(tmp_path, nets):
    path = tmp_path / "net.npz"
    save(nets[1], path)
    arrays = dict(np.load(path))
    raw = path.read_bytes()

    def write(**changes):
        p = tmp_path / "changed.npz"
        np.savez(p, **{**arrays, **changes})
        return p

    flipped = bytearray(raw)
    flipped[len(raw) // 3] ^= 0xFF
    np.save(tmp_path / "single.npy", arrays["nodes"])
    for name, content in (("trunc.npz", raw[: len(raw) // 2]), ("flipped.npz", bytes(flipped)),
                          ("empty.npz", b""), ("npy.npz", (tmp_path / "single.npy").read_bytes())):
        (tmp_path / name).write_bytes(content)
        with pytest.raises(ValueError, match="not a network .npz file"):
            load(tmp_path / name)
    with pytest.raises(ValueError, match="unsupported format_version 2"):
        load(write(format_version=np.int64(2)))
    with pytest.raises(ValueError, match="keys"):
        load(write(extra=np.zeros(1)))
    with pytest.raises(ValueError, match="'fibres' has dtype float64"):
        load(write(fibres=arrays["fibres"].astype(float)))
    with pytest.raises(ValueError, match="'meta' is not valid JSON"):
        load(write(meta=np.str_("{broken")))
    with pytest.raises(ValueError, match="corrupt network file: node.*outside the box"):
        load(write(nodes=arrays["nodes"] + 0.5))
    with pytest.raises(FileNotFoundError):
        load(tmp_path / "missing.npz")
    with pytest.raises(ValueError, match="not JSON-serialisable"):
        save(dataclasses.replace(nets[1], meta={"a": object()}), tmp_path / "x.npz")


# --------------------------------------------------------------------------------------------------
# bad input
# --------------------------------------------------------------------------------------------------

X3 = np.array([[0.2, 0.2, 0.2], [0.5, 0.5, 0.5], [0.8, 0.2, 0.5]])


@pytest.mark.parametrize("nodes, fibres, kwargs, message", [
    (X3, np.zeros((0, 2), dtype=int), {}, "empty network"),
    (np.where(X3 == 0.8, np.nan, X3), [[0, 1], [1, 2]], {}, "NaN or inf"),
    (np.where(X3 == 0.8, np.inf, X3), [[0, 1], [1, 2]], {}, "NaN or inf"),
    (X3, [[0, 1], [1, 1]], {}, "zero-length"),
    (X3, [[0, 1], [1, 2], [2, 1]], {}, "duplicate fibres"),
    (np.vstack([X3, X3[2]]), [[0, 1], [1, 2], [1, 3]], {}, "coincident nodes"),
    (X3, [[0, 1]], {}, "not used by any fibre"),
    (X3 + 0.3, [[0, 1], [1, 2]], {}, "outside the box"),
    (X3, [[0, 1], [1, 3]], {}, "out of range"),
    (X3, [[0.0, 1.0], [1.0, 2.0]], {}, "integer node indices"),
    (X3[:, :2], [[0, 1], [1, 2]], {}, r"shape \(n, 3\)"),
    (X3, [[0, 1], [1, 2]], {"radius": -1.0}, "radius must be a positive"),
    (X3, [[0, 1], [1, 2]], {"box_lo": np.ones(3)}, "box_lo < box_hi"),
])
def test_fibre_network_rejects(nodes, fibres, kwargs, message):
    with pytest.raises(ValueError, match=message):
        FibreNetwork(nodes, fibres, **kwargs)


def test_fibre_network_properties():
    """A hand-made Y: three face ends joined at one interior node."""
    x = np.array([[0.0, 0.5, 0.5], [0.5, 0.5, 0.5], [1.0, 0.25, 0.5], [0.75, 0.5, 1.0]])
    net = FibreNetwork(x, [[0, 1], [1, 2], [1, 3]], radius=1e-3)
    np.testing.assert_array_equal(net.valence, [1, 3, 1, 1])
    np.testing.assert_array_equal(net.face_mask, [True, False, True, True])
    np.testing.assert_array_equal(net.junction_nodes, [1])
    assert net.connectivity() == 3.0
    np.testing.assert_allclose(net.fibre_lengths, [0.5, math.hypot(0.5, 0.25), math.hypot(0.25, 0.5)],
                               rtol=1e-15)
    assert not net.nodes.flags.writeable
    with pytest.raises(ValueError, match="no interior nodes"):
        FibreNetwork(x[[0, 2]], [[0, 1]]).connectivity()


@pytest.mark.parametrize("kwargs, message", [
    (dict(volume_fraction=0.0), r"volume fraction must be in \(0, 1\)"),
    (dict(volume_fraction=1.5), r"volume fraction must be in \(0, 1\)"),
    (dict(radius=1e-3, volume_fraction=0.01), "not both"),
    (dict(n_seeds=1), "n_seeds must be an integer >= 2"),
    (dict(seed=-1), "seed must be a non-negative integer"),
    (dict(seed=1.5), "seed must be a non-negative integer"),
    (dict(z_target=float("nan")), "z_target must be a finite number"),
    (dict(min_length=-0.1), "min_length must be a finite number >= 0"),
    (dict(snap=0.6), "snap=0.6 must be below half"),
    (dict(box=((0, 0, 0), (1, 1))), r"box corners must have shape \(3,\)"),
])
def test_voronoi_network_rejects(kwargs, message):
    args = {"n_seeds": 60, "seed": 1, **kwargs}
    with pytest.raises(ValueError, match=message):
        voronoi_network(**args)


def test_radius_rejects_bad_fraction(nets):
    for phi in (0.0, 1.0, -0.1, float("nan")):
        with pytest.raises(ValueError, match=r"volume fraction must be in \(0, 1\)"):
            radius_from_volume_fraction(nets[1], phi)
