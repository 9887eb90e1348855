"""XDMF series read back from HDF5 and mapped to the input order; CSV/JSON round trips; bad paths."""
import importlib.util
import json
import subprocess
import sys
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from mpi4py import MPI

from isofin_fx import io

# h5py's wheel bundles its own HDF5; in a process that has loaded dolfinx (which loads the system HDF5 with
# RTLD_GLOBAL) h5py fails ("Not a datatype").  So the HDF5 file is read in a fresh interpreter.
READER = """
import sys, numpy as np, h5py
src, dst, names = sys.argv[1], sys.argv[2], sys.argv[3:]
with h5py.File(src, "r") as f:
    np.savez(dst, **{str(k): f[name][()] for k, name in enumerate(names)})
"""


def read_h5(tmp_path, h5, names):
    if importlib.util.find_spec("h5py") is None:   # not importorskip: importing it here is what fails
        pytest.skip("h5py is not installed (pip install h5py, part of the test extras)")
    dst = tmp_path / "read.npz"
    proc = subprocess.run([sys.executable, "-c", READER, str(h5), str(dst), *names], capture_output=True,
                          text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    data = np.load(dst)
    return [data[str(k)] for k in range(len(names))]


def xdmf_datasets(path):
    """{field name: [(time, hdf5 dataset path), ...]} from the XDMF file."""
    out = {}
    for grid in ET.parse(path).getroot().iter("Grid"):
        time, attr = grid.find("Time"), grid.find("Attribute")
        if time is not None and attr is not None:
            item = attr.find("DataItem").text.strip().split(":", 1)[1]
            out.setdefault(attr.get("Name"), []).append((float(time.get("Value")), item))
    return out


@pytest.fixture
def polylines():
    rng = np.random.default_rng(3)
    points = rng.random((12, 3))
    chain = lambda a, b: np.c_[np.arange(a, b - 1), np.arange(a + 1, b)]
    segments = np.concatenate([chain(0, 5), chain(5, 12), [[2, 8]]])   # 5- and 7-point lines + a link
    return points, segments


def step_fields(rng, n, m):
    return ({"u": rng.standard_normal((n, 3)), "twist": rng.standard_normal(n)},
            {"energy": rng.random(m), "fibre_id": rng.integers(0, 3, m).astype(float)})


def test_xdmf_series_round_trip(tmp_path, polylines):
    points, segments = polylines
    n, m = len(points), len(segments)
    rng = np.random.default_rng(0)
    path = tmp_path / "out" / "series.xdmf"
    steps = [(0.0, *step_fields(rng, n, m)), (0.5, *step_fields(rng, n, m))]
    with io.XDMFSeries(path, points, segments, comm=MPI.COMM_SELF) as series:
        for t, pf, cf in steps:
            series.write(t, pf, cf)
    assert path.exists() and path.with_suffix(".h5").exists()

    sets = xdmf_datasets(path)
    assert set(sets) == {"u", "twist", "energy", "fibre_id"}
    assert all([t for t, _ in sets[name]] == [0.0, 0.5] for name in sets)
    names = ["/Mesh/mesh/geometry", "/Mesh/mesh/topology"] + [d for name in sorted(sets) for _, d in sets[name]]
    geometry, topology, *values = read_h5(tmp_path, path.with_suffix(".h5"), names)

    # map the file's order to the input order through the (exactly stored) coordinates
    where = {tuple(p): k for k, p in enumerate(points)}
    point_of_row = np.array([where[tuple(p)] for p in geometry])
    assert sorted(point_of_row) == list(range(n))
    seg_index = {tuple(sorted(s)): k for k, s in enumerate(segments.tolist())}
    cell_of_row = np.array([seg_index[tuple(sorted(point_of_row[c]))] for c in topology])
    assert sorted(cell_of_row) == list(range(m))

    got = dict(zip([(name, t) for name in sorted(sets) for t, _ in sets[name]], values))
    for t, pf, cf in steps:
        for name, ref in pf.items():
            v = got[name, t].reshape(len(geometry), -1)
            back = np.empty_like(v)
            back[point_of_row] = v
            assert np.max(np.abs(back.reshape(ref.shape) - ref)) <= 1e-14, name
        for name, ref in cf.items():
            v = got[name, t].ravel()
            back = np.empty_like(v)
            back[cell_of_row] = v
            assert np.max(np.abs(back - ref)) <= 1e-14, name


def test_xdmf_step_on_disk_before_close(tmp_path, polylines):
    points, segments = polylines
    path = tmp_path / "s.xdmf"
    series = io.XDMFSeries(path, points, segments, comm=MPI.COMM_SELF)
    series.write(1.0, {"twist": np.arange(len(points), dtype=float)})
    (data,) = read_h5(tmp_path, path.with_suffix(".h5"), [xdmf_datasets(path)["twist"][0][1]])
    assert np.allclose(np.sort(data.ravel()), np.arange(len(points)), rtol=0, atol=1e-14)
    series.close()
    with pytest.raises(ValueError, match="closed"):
        series.write(2.0, {"twist": np.zeros(len(points))})


def test_xdmf_bad_input(tmp_path, polylines):
    points, segments = polylines
    with pytest.raises(ValueError, match="points"):
        io.XDMFSeries(tmp_path / "a.xdmf", points[:, :2], segments, comm=MPI.COMM_SELF)
    with pytest.raises(ValueError, match="segments"):
        io.XDMFSeries(tmp_path / "a.xdmf", points, segments + 5, comm=MPI.COMM_SELF)
    with pytest.raises(ValueError, match=".xdmf"):
        io.XDMFSeries(tmp_path / "a.h5", points, segments, comm=MPI.COMM_SELF)
    series = io.XDMFSeries(tmp_path / "a.xdmf", points, segments, comm=MPI.COMM_SELF)
    with pytest.raises(ValueError, match="field name 'a/b'"):
        series.write(0.0, {"a/b": np.zeros(len(points))})
    with pytest.raises(ValueError, match="point field 'u'"):
        series.write(0.0, {"u": np.zeros((len(points), 2))})
    with pytest.raises(ValueError, match="cell field 'e'"):
        series.write(0.0, cell_fields={"e": np.zeros(len(points))})
    series.write(0.0, {"u": np.zeros(len(points))})
    with pytest.raises(ValueError, match="'u' was written as a scalar"):
        series.write(1.0, {"u": np.zeros((len(points), 3))})


def test_step_table_round_trip(tmp_path):
    path = tmp_path / "deep" / "dir" / "steps.csv"
    table = io.StepTable(path, ["step", "load", "energy", "status"])
    rows = [{"step": 0, "load": 0.1, "energy": 1 / 3, "status": "ok"},
            {"step": 1, "load": np.float64(0.2), "energy": np.float32(2.5), "status": "cut"},
            {"step": 2, "load": 0.3, "status": "ok"}]
    for row in rows:
        table.append(row)
        assert len(path.read_text().splitlines()) == 2 + rows.index(row)   # flushed per row
    data = io.read_csv(path)
    assert data["step"].dtype == np.int64 and data["step"].tolist() == [0, 1, 2]
    assert data["load"].tolist() == [0.1, 0.2, 0.3]
    assert data["energy"][0] == 1 / 3 and data["energy"][1] == 2.5 and np.isnan(data["energy"][2])
    assert data["status"].tolist() == ["ok", "cut", "ok"]
    with pytest.raises(ValueError, match="unknown columns"):
        table.append({"nope": 1})


def test_write_json_numpy_types(tmp_path):
    path = tmp_path / "x" / "summary.json"
    io.write_json(path, {"a": np.arange(3), "b": np.float64(1.5), 3: (np.int32(2), tmp_path),
                         "c": {"d": np.array([[1.0, 2.0]])}, "e": np.bool_(True)})
    back = json.loads(path.read_text())
    assert back == {"a": [0, 1, 2], "b": 1.5, "3": [2, str(tmp_path)], "c": {"d": [[1.0, 2.0]]}, "e": True}
    with pytest.raises(ValueError, match="summary.json"):
        io.write_json(path, {"f": object()})


def test_unwritable_directory_raises(tmp_path, polylines):
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    bad = blocker / "sub"
    with pytest.raises(OSError, match="sub"):
        io.StepTable(bad / "t.csv", ["a"])
    with pytest.raises(OSError, match="sub"):
        io.write_json(bad / "s.json", {})
    with pytest.raises(OSError, match="sub"):
        io.XDMFSeries(bad / "s.xdmf", *polylines, comm=MPI.COMM_SELF)
