"""Network topology: random 3-D Voronoi fibre networks, clean-up and pruning, the reference code's .mat
networks, and a versioned save/load format.

A network is a set of nodes (points) and fibres (straight segments between two nodes) inside an
axis-aligned box.  Nodes on a box face ("face nodes") carry the boundary conditions and are never
junctions; every other node is "interior".  The connectivity z of a node is its number of distinct
neighbours; the network connectivity z̄ is the mean of z over the interior nodes (formulation §6.2
item 4).  Because duplicate fibres and self-loops are rejected, z of a node equals its valence.

Lengths (``short_edge``, ``min_length``, ``snap``) are in the units of the box coordinates; the
defaults are those of the reference code for a unit box.
"""
from __future__ import annotations

import json
import math
import numbers
import zipfile
import zlib
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import scipy.io
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import Voronoi, cKDTree

__all__ = [
    "FACE_TOL",
    "FORMAT_VERSION",
    "MAT_MERGE_TOL",
    "FibreNetwork",
    "load",
    "load_mat",
    "radius_from_volume_fraction",
    "save",
    "voronoi_network",
]

FACE_TOL = 1e-9
"""Face membership tolerance, relative to the largest box side: exact membership after snapping."""

MAT_MERGE_TOL = 1e-7
"""Distance (relative to the largest box side) below which two .mat segment ends are one node."""

FORMAT_VERSION = 1
"""Version of the .npz format written by :func:`save` (documented in ``meshes/README.md``)."""

_INSIDE_TOL = 1e-12  # nodes may lie this far (relative) outside the box: rounding only
_UNIT_BOX = ((0.0, 0.0, 0.0), (1.0, 1.0, 1.0))


# --------------------------------------------------------------------------------------------------
# the network
# --------------------------------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class FibreNetwork:
    """Nodes joined by straight fibres inside the box [box_lo, box_hi].

    nodes : (n, 3) float64, node coordinates.
    fibres : (m, 2) int64, node indices of the two ends of each fibre.
    box_lo, box_hi : (3,) float64, box corners (default the unit cube).
    radius : fibre radius (box units) or None if not chosen yet.
    meta : JSON-like dict of provenance (generator and parameters, seed, source file, ...).

    Invariants (checked here, ValueError otherwise): at least one fibre; finite coordinates inside
    the box (relative tolerance 1e-12); valid, distinct end indices; no duplicate fibres (either
    orientation); no coincident nodes (relative 1e-12); no zero-length fibres; every node used by a
    fibre; radius positive and finite or None.  The arrays are stored as read-only copies.
    """

    nodes: np.ndarray
    fibres: np.ndarray
    box_lo: np.ndarray = field(default_factory=lambda: np.zeros(3))
    box_hi: np.ndarray = field(default_factory=lambda: np.ones(3))
    radius: float | None = None
    meta: dict = field(default_factory=dict)

    def __post_init__(self):
        lo, hi = _as_box((self.box_lo, self.box_hi))
        nodes = _float_array(self.nodes, "nodes")
        if nodes.ndim != 2 or nodes.shape[1] != 3:
            raise ValueError(f"nodes must have shape (n, 3), got {nodes.shape}")
        try:
            fibres = np.array(self.fibres)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"fibres must be an integer array: {exc}") from None
        if fibres.size == 0:
            raise ValueError("empty network: no fibres")
        if fibres.ndim != 2 or fibres.shape[1] != 2:
            raise ValueError(f"fibres must have shape (m, 2), got {fibres.shape}")
        if not np.issubdtype(fibres.dtype, np.integer):
            raise ValueError(f"fibres must be integer node indices, got dtype {fibres.dtype}")
        fibres = fibres.astype(np.int64)
        n = len(nodes)
        if fibres.min() < 0 or fibres.max() >= n:
            raise ValueError(f"fibre node index out of range [0, {n})")
        if not np.isfinite(nodes).all():
            raise ValueError("nodes contain NaN or inf coordinates")
        scale = float((hi - lo).max())
        tol = _INSIDE_TOL * scale
        if (nodes < lo - tol).any() or (nodes > hi + tol).any():
            raise ValueError("node(s) outside the box")
        if (fibres[:, 0] == fibres[:, 1]).any():
            raise ValueError("zero-length fibre(s): a fibre joins a node to itself")
        pairs = np.sort(fibres, axis=1)
        if len(np.unique(pairs, axis=0)) != len(pairs):
            raise ValueError("duplicate fibres (same two end nodes)")
        if np.bincount(fibres.ravel(), minlength=n).min() == 0:
            raise ValueError("node(s) not used by any fibre")
        if len(cKDTree(nodes).query_pairs(tol)):
            raise ValueError("coincident nodes (zero-length fibre or unmerged fibre ends)")
        if self.radius is not None:
            if not isinstance(self.radius, numbers.Real) or not (0.0 < self.radius < math.inf):
                raise ValueError(f"radius must be a positive finite number or None, got {self.radius!r}")
            object.__setattr__(self, "radius", float(self.radius))
        if not isinstance(self.meta, dict):
            raise ValueError(f"meta must be a dict, got {type(self.meta).__name__}")
        for name, arr in (("nodes", nodes), ("fibres", fibres), ("box_lo", lo), ("box_hi", hi)):
            arr = arr.copy()
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        object.__setattr__(self, "meta", dict(self.meta))

    @property
    def n_nodes(self) -> int:
        return len(self.nodes)

    @property
    def n_fibres(self) -> int:
        return len(self.fibres)

    @property
    def fibre_lengths(self) -> np.ndarray:
        """(m,) float64: straight (node-to-node) length of each fibre."""
        return np.linalg.norm(self.nodes[self.fibres[:, 1]] - self.nodes[self.fibres[:, 0]], axis=1)

    @property
    def total_length(self) -> float:
        """Sum of the straight node-to-node fibre lengths (no trimming, no arcs)."""
        return float(self.fibre_lengths.sum())

    @property
    def valence(self) -> np.ndarray:
        """(n,) int64: number of fibres at each node."""
        return np.bincount(self.fibres.ravel(), minlength=self.n_nodes).astype(np.int64)

    @property
    def face_mask(self) -> np.ndarray:
        """(n,) bool: node lies on a box face (|x_i - lo_i| or |x_i - hi_i| <= FACE_TOL * max side)."""
        return _on_face(self.nodes, self.box_lo, self.box_hi)

    @property
    def junction_nodes(self) -> np.ndarray:
        """(k,) int64: indices of interior nodes with valence >= 2.  Face nodes are never junctions
        (formulation §5.5): they keep their end control point on the face for the BC."""
        return np.flatnonzero(~self.face_mask & (self.valence >= 2)).astype(np.int64)

    def connectivity(self) -> float:
        """Mean number of distinct neighbours z̄ over the interior (non-face) nodes (§6.2 item 4)."""
        interior = ~self.face_mask
        if not interior.any():
            raise ValueError("network has no interior nodes: connectivity undefined")
        return float(self.valence[interior].mean())


# --------------------------------------------------------------------------------------------------
# radius
# --------------------------------------------------------------------------------------------------

def radius_from_volume_fraction(network: FibreNetwork, phi: float) -> float:
    """Radius r with volume fraction phi = π r² ΣL / V_box (formulation §6.4).

    ΣL is ``network.total_length``: the straight node-to-node fibre lengths, before any trimming at
    junctions and without junction arcs (the difference is below 1 %).
    """
    phi = _check_fraction(phi)
    volume = float(np.prod(network.box_hi - network.box_lo))
    return math.sqrt(phi * volume / (math.pi * network.total_length))


# --------------------------------------------------------------------------------------------------
# Voronoi generator
# --------------------------------------------------------------------------------------------------

def voronoi_network(n_seeds: int, seed: int, z_target: float = 3.4, box=_UNIT_BOX,
                    short_edge: float = 0.01, min_length: float = 0.03, snap: float = 1e-2,
                    radius: float | None = None, volume_fraction: float | None = None) -> FibreNetwork:
    """Random 3-D Voronoi fibre network pruned to the mean connectivity ``z_target``.

    Construction (formulation §6.1–6.2, with the clean-up iterated so that the result is on target):

    1. ``n_seeds`` seeds uniform in the box enlarged by 0.5 % of its sides on every side (the
       reference code's G = 1.01), drawn from ``numpy.random.default_rng(seed)``; the seeds mirrored
       in the six faces of the enlarged box bound every cell, and leave the cells unchanged inside it.
    2. Fibres = edges of the Voronoi ridge polygons between two seeds, clipped to the box (an edge
       crossing a face is cut there, edges outside are dropped), duplicates removed.
    3. Connected chains of edges shorter than ``short_edge`` collapse into their mean point.
    4. Coordinates within ``snap`` of a face are set onto the face; nodes made coincident merge.
    5. Clean-up, repeated until nothing changes: fibres with both ends on faces are dropped (this
       includes fibres lying in a face and fibres bridging two faces); fibres shorter than
       ``min_length`` are dropped; interior nodes of valence 1 are deleted with their fibre; an
       interior node of valence 2 is replaced by one straight fibre between its neighbours when that
       fibre is new and longer than ``short_edge``, otherwise deleted with its two fibres; stray
       groups (connected components without a face node, which would float) are deleted.
    6. Pruning as in the reference code: fibres whose two ends both have z >= 4 are removed one at a
       time, uniformly at random, while z̄ exceeds ``z_target`` by more than half a removal step;
       then 5 again, and 6–5 repeated until stable.

    Result: every interior node has valence >= 3 (no dangling ends, no valence-2 nodes), no fibre is
    shorter than ``min_length``, no fibre has both ends on faces, fibre ends on faces lie exactly on
    the face, and |z̄ - z_target| <= 0.05 (in practice within 2 / n_interior).  Face nodes normally
    have valence 1; a node snapped onto a face from a junction close to it keeps its fibres (valence
    >= 2, counted in ``meta['n_face_nodes_shared']``) and is still a face node, not a junction.

    The radius is ``radius``, or from ``volume_fraction`` by :func:`radius_from_volume_fraction`
    (ΣL on the straight untrimmed fibres), or None.

    Raises ValueError for bad parameters, and when ``z_target`` cannot be reached: below 3 (every
    interior node keeps z >= 3), above the network's connectivity before pruning (≈ 3.7–4 for a
    Voronoi network; reported in the message), or when pruning runs out of candidates.
    """
    if isinstance(n_seeds, bool) or not isinstance(n_seeds, numbers.Integral) or n_seeds < 2:
        raise ValueError(f"n_seeds must be an integer >= 2, got {n_seeds!r}")
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    lo, hi = _as_box(box)
    for name, value in (("short_edge", short_edge), ("min_length", min_length), ("snap", snap)):
        if not isinstance(value, numbers.Real) or not (0.0 <= value < math.inf):
            raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
    if snap >= 0.5 * float((hi - lo).min()):
        raise ValueError(f"snap={snap} must be below half the smallest box side")
    if not isinstance(z_target, numbers.Real) or not math.isfinite(z_target):
        raise ValueError(f"z_target must be a finite number, got {z_target!r}")
    if z_target < 3.0:
        raise ValueError(f"z_target={z_target} unreachable: below 3 (every interior node keeps z >= 3 "
                         "after clean-up)")
    if radius is not None and volume_fraction is not None:
        raise ValueError("give radius or volume_fraction, not both")
    if volume_fraction is not None:
        _check_fraction(volume_fraction)

    rng = np.random.default_rng(int(seed))
    side = hi - lo
    lo_seed, hi_seed = lo - 0.005 * side, hi + 0.005 * side
    seeds = rng.uniform(lo_seed, hi_seed, size=(int(n_seeds), 3))
    x, e = _voronoi_edges(seeds, lo_seed, hi_seed)
    x, e = _clip_to_box(x, e, lo, hi)
    x, e = _collapse_short_edges(x, e, short_edge)
    x = np.where(x < lo + snap, lo, np.where(x > hi - snap, hi, x))
    x, inverse = _merge_points(x, _INSIDE_TOL * float(side.max()))
    e = _unique_edges(inverse[e])

    clean = dict(lo=lo, hi=hi, short_edge=short_edge, min_length=min_length)
    e = _clean(x, e, **clean)
    face = _on_face(x, lo, hi)
    z_natural = _mean_interior_z(e, face)
    if z_natural < z_target - 0.05:
        raise ValueError(f"z_target={z_target} unreachable: above the connectivity z={z_natural:.3f} of "
                         f"this Voronoi network after clean-up (n_seeds={n_seeds}, seed={seed})")
    n_pruned = 0
    while True:
        e_pruned = _prune(e, face, z_target, rng)
        n_pruned += len(e) - len(e_pruned)
        e = _clean(x, e_pruned, **clean)
        if len(e) == len(e_pruned):  # every clean-up operation removes fibres: equal count = unchanged
            break
    z = _mean_interior_z(e, face)
    if abs(z - z_target) > 0.05:
        raise ValueError(f"z_target={z_target} unreachable: clean-up after pruning ends at z={z:.3f}")

    x, e = _compact(x, e)
    net = FibreNetwork(x, e, lo, hi)
    if volume_fraction is not None:
        radius = radius_from_volume_fraction(net, volume_fraction)
    face = net.face_mask
    meta = {
        "generator": "voronoi_network",
        "n_seeds": int(n_seeds), "seed": int(seed), "z_target": float(z_target),
        "short_edge": float(short_edge), "min_length": float(min_length), "snap": float(snap),
        "volume_fraction": None if volume_fraction is None else float(volume_fraction),
        "z_natural": z_natural, "n_pruned": n_pruned,
        "n_face_nodes_shared": int((net.valence[face] >= 2).sum()),
    }
    return FibreNetwork(net.nodes, net.fibres, lo, hi, radius, meta)


def _voronoi_edges(seeds: np.ndarray, lo: np.ndarray, hi: np.ndarray):
    """Voronoi vertices (k, 3) and edges (e, 2) of the cells of ``seeds`` (s, 3) inside [lo, hi].

    The seeds are mirrored in the six faces of [lo, hi]: a mirrored seed is never the nearest seed
    of a point inside the box, so the cells there are those of ``seeds`` alone, and all are bounded.
    Only ridges between two original seeds are used; their polygons are ordered by angle (Qhull's
    order is not relied upon) and their sides are the edges.
    """
    n = len(seeds)
    mirrors = []
    for axis in range(3):
        for plane in (lo[axis], hi[axis]):
            m = seeds.copy()
            m[:, axis] = 2.0 * plane - m[:, axis]
            mirrors.append(m)
    vor = Voronoi(np.vstack([seeds, *mirrors]))
    edges = []
    for (p, q), ridge in zip(vor.ridge_points, vor.ridge_vertices):
        if p >= n or q >= n:
            continue
        ridge = np.asarray(ridge)
        rel = vor.vertices[ridge] - vor.vertices[ridge].mean(axis=0)   # in the ridge plane
        u = rel[0]
        v = np.cross(vor.points[q] - vor.points[p], u)                  # normal × u, in the plane
        ring = ridge[np.argsort(np.arctan2(rel @ v, rel @ u))]
        edges.append(np.column_stack([ring, np.roll(ring, -1)]))
    return vor.vertices, _unique_edges(np.vstack(edges))


def _clip_to_box(x: np.ndarray, e: np.ndarray, lo: np.ndarray, hi: np.ndarray):
    """Clip segments x[e] to [lo, hi] (Liang–Barsky); returns new nodes and edges.

    Ends inside the box keep their node; an end outside is replaced by the crossing point with the
    face (a new node, its coordinate normal to that face set exactly to the face value); segments
    outside, or touching the box in a single point, are dropped.
    """
    a, b = x[e[:, 0]], x[e[:, 1]]
    d = b - a
    plane_in = np.where(d > 0, lo, hi)                 # the slab side a segment enters through
    plane_out = np.where(d > 0, hi, lo)
    with np.errstate(divide="ignore", invalid="ignore"):
        t_in = np.where(d != 0, (plane_in - a) / d, -np.inf)
        t_out = np.where(d != 0, (plane_out - a) / d, np.inf)
    parallel_out = ((d == 0) & ((a < lo) | (a > hi))).any(axis=1)
    axis_in, axis_out = t_in.argmax(axis=1), t_out.argmin(axis=1)
    rows = np.arange(len(e))
    t0 = np.maximum(t_in[rows, axis_in], 0.0)
    t1 = np.minimum(t_out[rows, axis_out], 1.0)
    keep = (t0 < t1) & ~parallel_out
    new_ends = []
    for t, axis, plane, inside in ((t0, axis_in, plane_in, 0.0), (t1, axis_out, plane_out, 1.0)):
        cut = keep & (t != inside)
        pts = np.clip(a[cut] + t[cut, None] * d[cut], lo, hi)
        pts[np.arange(len(pts)), axis[cut]] = plane[cut, axis[cut]]
        new_ends.append((cut, pts))
    (cut0, new0), (cut1, new1) = new_ends
    e = e.copy()
    e[cut0, 0] = len(x) + np.arange(len(new0))
    e[cut1, 1] = len(x) + len(new0) + np.arange(len(new1))
    e = e[keep]
    return _compact(np.vstack([x, new0, new1]), e)


def _collapse_short_edges(x: np.ndarray, e: np.ndarray, short_edge: float):
    """Merge every connected chain of edges shorter than ``short_edge`` into its mean point."""
    short = np.linalg.norm(x[e[:, 1]] - x[e[:, 0]], axis=1) < short_edge
    graph = coo_matrix((np.ones(short.sum()), (e[short, 0], e[short, 1])), shape=(len(x), len(x)))
    n_groups, group = connected_components(graph, directed=False)
    counts = np.bincount(group, minlength=n_groups)[:, None]
    means = np.stack([np.bincount(group, weights=x[:, k], minlength=n_groups) for k in range(3)], 1)
    return _compact(means / counts, _unique_edges(group[e]))


def _clean(x, e, lo, hi, short_edge, min_length):
    """Clean-up step 5 of :func:`voronoi_network`, repeated until the edge set is stable."""
    face = _on_face(x, lo, hi)
    while True:
        start = e
        e = e[~face[e].all(axis=1)]
        e = e[np.linalg.norm(x[e[:, 1]] - x[e[:, 0]], axis=1) >= min_length]
        while True:
            val = np.bincount(e.ravel(), minlength=len(x))
            dangling = ~face & (val == 1)
            if not dangling.any():
                break
            e = e[~dangling[e].any(axis=1)]
        e = _merge_valence2(x, e, face, short_edge)
        e = _drop_floating(e, face)
        if len(e) == 0:
            raise ValueError("empty network: clean-up removed every fibre")
        if len(e) == len(start) and (e == start).all():
            return e


def _merge_valence2(x, e, face, short_edge):
    """Replace each interior valence-2 node by a straight fibre between its two neighbours if that
    fibre is new and longer than ``short_edge``; otherwise delete the node's two fibres."""
    val = np.bincount(e.ravel(), minlength=len(x))
    candidates = np.flatnonzero(~face & (val == 2))
    if candidates.size == 0:
        return e
    adj = defaultdict(set)
    for i, j in e.tolist():
        adj[i].add(j)
        adj[j].add(i)
    for v in candidates.tolist():
        if len(adj[v]) != 2:
            continue
        a, b = adj.pop(v)
        adj[a].discard(v)
        adj[b].discard(v)
        if b not in adj[a] and np.linalg.norm(x[a] - x[b]) > short_edge:
            adj[a].add(b)
            adj[b].add(a)
    pairs = [(i, j) for i, nbrs in adj.items() for j in nbrs if i < j]
    return _unique_edges(np.array(pairs, dtype=np.int64).reshape(-1, 2))


def _drop_floating(e, face):
    """Drop the connected components of edges ``e`` that contain no face node."""
    n = len(face)
    graph = coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n, n))
    n_comp, comp = connected_components(graph, directed=False)
    anchored = np.zeros(n_comp, dtype=bool)
    anchored[comp[face]] = True
    return e[anchored[comp[e[:, 0]]]]


def _prune(e, face, z_target, rng):
    """Remove random fibres whose two ends both have z >= 4 until z̄ - z_target <= 1 / n_interior."""
    while True:
        val = np.bincount(e.ravel(), minlength=len(face))
        interior = ~face & (val > 0)
        z = val[interior].mean()
        if z - z_target <= 1.0 / interior.sum():
            return e
        candidates = np.flatnonzero((val[e] >= 4).all(axis=1))
        if candidates.size == 0:
            if z - z_target <= 0.05:
                return e
            raise ValueError(f"z_target={z_target} unreachable: pruning stalls at z={z:.3f} (no fibre "
                             "left whose both ends have z >= 4)")
        e = np.delete(e, candidates[rng.integers(candidates.size)], axis=0)


def _mean_interior_z(e, face) -> float:
    val = np.bincount(e.ravel(), minlength=len(face))
    return float(val[~face & (val > 0)].mean())


# --------------------------------------------------------------------------------------------------
# reference .mat networks
# --------------------------------------------------------------------------------------------------

def load_mat(path) -> FibreNetwork:
    """Network from the reference code's MATLAB file (``Segment``, ``Junction`` arrays) in the unit cube.

    ``Segment`` (n, 6) holds the end coordinates x1 y1 z1 x2 y2 z2 of each fibre; ends closer than
    MAT_MERGE_TOL (1e-7, the files hold full doubles and distinct ends are >= 2.5e-3 apart) become one
    node (with the coordinates of its first occurrence).  Fibre i of the network is Segment row i.
    ``Junction`` (k, 3), if present, must list nodes of valence >= 2; the reference code includes
    face nodes shared by several fibres, which this package does not treat as junctions (§5.5).

    meta: source, n_junction_entries, n_junction_on_face, junction_is_valence2_set (the entries are
    exactly the nodes of valence >= 2), and, if present, segment_period ((n, 2) ints), period
    (list of wave numbers) and rotation ((n, 3, 3) per-fibre undulation frames), as nested lists.

    Raises FileNotFoundError for a missing file, ValueError for anything else wrong with the file.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no such .mat file: {path}")
    try:
        data = scipy.io.loadmat(str(path))
    except Exception as exc:  # scipy raises several unrelated types for unreadable files
        raise ValueError(f"{path}: not a readable MATLAB .mat file ({type(exc).__name__}: {exc})") from None
    if "Segment" not in data:
        raise ValueError(f"{path}: no 'Segment' array")
    seg = _mat_float(data["Segment"], "Segment", path)
    if seg.ndim != 2 or seg.shape[1] != 6 or len(seg) == 0:
        raise ValueError(f"{path}: 'Segment' must have shape (n, 6) with n >= 1, got {seg.shape}")
    if not np.isfinite(seg).all():
        raise ValueError(f"{path}: 'Segment' contains NaN or inf")
    nodes, inverse = _merge_points(seg.reshape(-1, 3), MAT_MERGE_TOL)
    meta = {"source": str(path), "format": "reference .mat (Segment/Junction)"}
    try:
        net = FibreNetwork(nodes, inverse.reshape(-1, 2))
    except ValueError as exc:
        raise ValueError(f"{path}: 'Segment' does not describe a valid network: {exc}") from None

    if "Junction" in data:
        junc = _mat_float(data["Junction"], "Junction", path)
        if junc.size == 0:
            junc = junc.reshape(0, 3)
        if junc.ndim != 2 or junc.shape[1] != 3:
            raise ValueError(f"{path}: 'Junction' must have shape (k, 3), got {junc.shape}")
        if not np.isfinite(junc).all():
            raise ValueError(f"{path}: 'Junction' contains NaN or inf")
        dist, idx = cKDTree(net.nodes).query(junc)
        valence = net.valence
        bad = (dist > MAT_MERGE_TOL) | (valence[idx] < 2)
        if bad.any():
            raise ValueError(f"{path}: {int(bad.sum())} 'Junction' entries are not nodes of valence >= 2")
        if len(np.unique(idx)) != len(idx):
            raise ValueError(f"{path}: duplicate 'Junction' entries")
        meta["n_junction_entries"] = len(idx)
        meta["n_junction_on_face"] = int(net.face_mask[idx].sum())
        meta["junction_is_valence2_set"] = bool(len(idx) == (valence >= 2).sum())
    else:
        meta["n_junction_entries"] = None
    n = len(seg)
    if "Segment_Period" in data:
        per = np.asarray(data["Segment_Period"])
        if per.shape != (n, 2) or not np.issubdtype(per.dtype, np.number):
            raise ValueError(f"{path}: 'Segment_Period' must be numeric of shape ({n}, 2), got {per.shape}")
        meta["segment_period"] = per.astype(np.int64).tolist()
    if "period" in data:
        meta["period"] = _mat_float(data["period"], "period", path).ravel().tolist()
    if "Rotation" in data:
        rot = data["Rotation"]
        try:
            rot = np.stack([np.asarray(r, dtype=np.float64) for r in rot.ravel()])
        except (TypeError, ValueError):
            raise ValueError(f"{path}: 'Rotation' must hold {n} numeric 3x3 matrices") from None
        if rot.shape != (n, 3, 3):
            raise ValueError(f"{path}: 'Rotation' must hold {n} 3x3 matrices, got {rot.shape}")
        meta["rotation"] = rot.tolist()
    return FibreNetwork(net.nodes, net.fibres, meta=meta)


def _mat_float(arr, name, path) -> np.ndarray:
    try:
        return np.asarray(arr, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{path}: '{name}' is not a numeric array") from None


# --------------------------------------------------------------------------------------------------
# save / load
# --------------------------------------------------------------------------------------------------

_NPZ_KEYS = {"format_version", "nodes", "fibres", "box_lo", "box_hi", "radius", "meta"}


def save(network: FibreNetwork, path) -> None:
    """Write ``network`` to ``path`` in the .npz format version FORMAT_VERSION (meshes/README.md).

    The path is used as given (no '.npz' appended).  ``meta`` must be JSON-serialisable (tuples come
    back as lists); otherwise ValueError.
    """
    try:
        meta = json.dumps(network.meta, allow_nan=False, sort_keys=True)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"meta is not JSON-serialisable: {exc}") from None
    with open(path, "wb") as fh:
        np.savez_compressed(
            fh, format_version=np.int64(FORMAT_VERSION), nodes=network.nodes, fibres=network.fibres,
            box_lo=network.box_lo, box_hi=network.box_hi,
            radius=np.float64(np.nan if network.radius is None else network.radius), meta=np.str_(meta))


def load(path) -> FibreNetwork:
    """Read a network written by :func:`save`.  FileNotFoundError if missing; ValueError if the file
    is not such an .npz, has another format_version, or holds missing/ill-shaped/invalid arrays."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no such network file: {path}")
    try:
        archive = np.load(path, allow_pickle=False)
        if not isinstance(archive, np.lib.npyio.NpzFile):
            raise ValueError("a single .npy array, not an .npz archive")
        with archive:
            arrays = {k: archive[k] for k in archive.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, zlib.error) as exc:
        raise ValueError(f"{path}: not a network .npz file ({type(exc).__name__}: {exc})") from None
    if set(arrays) != _NPZ_KEYS:
        raise ValueError(f"{path}: corrupt network file: keys {sorted(arrays)} != {sorted(_NPZ_KEYS)}")
    version = arrays["format_version"]
    if version.shape != () or not np.issubdtype(version.dtype, np.integer):
        raise ValueError(f"{path}: corrupt network file: bad format_version entry")
    if int(version) != FORMAT_VERSION:
        raise ValueError(f"{path}: unsupported format_version {int(version)} "
                         f"(this code reads {FORMAT_VERSION})")
    expect = {"nodes": (np.float64, 2), "fibres": (np.int64, 2), "box_lo": (np.float64, 1),
              "box_hi": (np.float64, 1), "radius": (np.float64, 0)}
    for key, (dtype, ndim) in expect.items():
        if arrays[key].dtype != dtype or arrays[key].ndim != ndim:
            raise ValueError(f"{path}: corrupt network file: '{key}' has dtype {arrays[key].dtype} and "
                             f"{arrays[key].ndim} dimensions, expected {np.dtype(dtype)} and {ndim}")
    meta = arrays["meta"]
    if meta.shape != () or meta.dtype.kind != "U":
        raise ValueError(f"{path}: corrupt network file: 'meta' is not a JSON string")
    try:
        meta = json.loads(str(meta))
    except json.JSONDecodeError as exc:
        raise ValueError(f"{path}: corrupt network file: 'meta' is not valid JSON ({exc})") from None
    radius = float(arrays["radius"])
    try:
        return FibreNetwork(arrays["nodes"], arrays["fibres"], arrays["box_lo"], arrays["box_hi"],
                            None if math.isnan(radius) else radius, meta)
    except ValueError as exc:
        raise ValueError(f"{path}: corrupt network file: {exc}") from None


# --------------------------------------------------------------------------------------------------
# small helpers
# --------------------------------------------------------------------------------------------------

def _float_array(value, name) -> np.ndarray:
    try:
        return np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a numeric array: {exc}") from None


def _as_box(box):
    """(lo, hi) float64 (3,) arrays from a pair of corners; ValueError unless finite and lo < hi."""
    try:
        lo, hi = box
    except (TypeError, ValueError):
        raise ValueError("box must be a pair of corners (lo, hi)") from None
    lo, hi = _float_array(lo, "box_lo"), _float_array(hi, "box_hi")
    if lo.shape != (3,) or hi.shape != (3,):
        raise ValueError(f"box corners must have shape (3,), got {lo.shape} and {hi.shape}")
    if not (np.isfinite(lo).all() and np.isfinite(hi).all()) or not (lo < hi).all():
        raise ValueError(f"box must be finite with box_lo < box_hi, got {lo} and {hi}")
    return lo, hi


def _check_fraction(phi) -> float:
    if isinstance(phi, bool) or not isinstance(phi, numbers.Real) or not (0.0 < phi < 1.0):
        raise ValueError(f"volume fraction must be in (0, 1), got {phi!r}")
    return float(phi)


def _on_face(x, lo, hi) -> np.ndarray:
    tol = FACE_TOL * float((hi - lo).max())
    return ((np.abs(x - lo) <= tol) | (np.abs(x - hi) <= tol)).any(axis=1)


def _merge_points(points: np.ndarray, tol: float):
    """Group points closer than ``tol`` (transitively); returns the first point of each group (g, 3)
    in order of first occurrence and the (p,) group index of every point."""
    pairs = cKDTree(points).query_pairs(tol, output_type="ndarray")
    n = len(points)
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    _, label = connected_components(graph, directed=False)
    _, first, inverse = np.unique(label, return_index=True, return_inverse=True)
    order = np.argsort(first)
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    return points[first[order]], rank[inverse].astype(np.int64)


def _unique_edges(e: np.ndarray) -> np.ndarray:
    """Edges as sorted (i < j) unique rows, self-loops removed; (k, 2) int64."""
    e = np.sort(np.asarray(e, dtype=np.int64).reshape(-1, 2), axis=1)
    return np.unique(e[e[:, 0] != e[:, 1]], axis=0)


def _compact(x: np.ndarray, e: np.ndarray):
    """Drop nodes not used by any edge and renumber the edges."""
    used = np.zeros(len(x), dtype=bool)
    used[e.ravel()] = True
    new = np.cumsum(used) - 1
    return x[used], new[e].astype(np.int64)
