"""XDMF series read back from HDF5 and mapped to the input order; CSV/JSON round trips; bad paths."""
import hashlib
import importlib.util
import json
import subprocess
import sys
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from mpi4py import MPI

from isofin_fx import io
from vtk_scripts import XDMF_READER

# h5py's wheel bundles its own HDF5; in a process that has loaded dolfinx (which loads the system HDF5 with
# RTLD_GLOBAL) h5py fails ("Not a datatype").  So the HDF5 files are read in a fresh interpreter.
READER = """
import json, sys, numpy as np, h5py
with open(sys.argv[1]) as f:
    items = json.load(f)
dst = sys.argv[2]
data = {}
for k, (file, name) in enumerate(items):
    with h5py.File(file, "r") as f:
        data[str(k)] = f[name][()]
np.savez(dst, **data)
"""


def read_h5(tmp_path, items):
    """The arrays of the HDF5 datasets items [(file, dataset path), ...], each read from its own file."""
    if importlib.util.find_spec("h5py") is None:   # not importorskip: importing it here is what fails
        pytest.skip("h5py is not installed (pip install h5py, part of the test extras)")
    src, dst = tmp_path / "read.json", tmp_path / "read.npz"
    items = [(str(file), name) for file, name in items]
    src.write_text(json.dumps(items))   # a file, not argv: a series may list thousands of datasets
    proc = subprocess.run([sys.executable, "-c", READER, str(src), str(dst)], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr
    data = np.load(dst)
    return [data[str(k)] for k in range(len(items))]


def _data_item(path, item):
    """(file, dataset path) of an HDF DataItem "file.h5:/path", the file relative to the XDMF file's directory."""
    file, name = item.text.strip().split(":", 1)
    return path.parent / file, name


def xdmf_datasets(path):
    """{field name: [(time, hdf5 file, dataset path), ...]} from the XDMF file."""
    out = {}
    for grid in ET.parse(path).getroot().iter("Grid"):
        time = grid.find("Time")
        for attr in grid.findall("Attribute") if time is not None else []:
            out.setdefault(attr.get("Name"), []).append((float(time.get("Value")),
                                                         *_data_item(path, attr.find("DataItem"))))
    return out


def xdmf_mesh(path):
    """[(file, dataset) of the geometry, (file, dataset) of the topology] of the XDMF file's mesh Grid."""
    grid = next(g for g in ET.parse(path).getroot().iter("Grid") if g.find("Geometry") is not None)
    return [_data_item(path, grid.find(f"{part}/DataItem")) for part in ("Geometry", "Topology")]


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
    step_dir = path.parent / "series_steps"
    assert sorted(p.name for p in step_dir.iterdir()) == ["series_000000.h5", "series_000001.h5"]
    assert list((path.parent / ".series.stage").iterdir()) == []     # nothing left in the staging directory

    sets = xdmf_datasets(path)
    assert set(sets) == {"u", "twist", "energy", "fibre_id"}
    assert all([t for t, _, _ in sets[name]] == [0.0, 0.5] for name in sets)
    assert xdmf_mesh(path) == [(path.with_suffix(".h5"), "/Mesh/mesh/geometry"),
                               (path.with_suffix(".h5"), "/Mesh/mesh/topology")]
    assert all([f for _, f, _ in sets[name]] == [step_dir / "series_000000.h5", step_dir / "series_000001.h5"]
               for name in sets)
    items = xdmf_mesh(path) + [(f, d) for name in sorted(sets) for _, f, d in sets[name]]
    geometry, topology, *values = read_h5(tmp_path, items)

    # map the file's order to the input order through the (exactly stored) coordinates
    where = {tuple(p): k for k, p in enumerate(points)}
    point_of_row = np.array([where[tuple(p)] for p in geometry])
    assert sorted(point_of_row) == list(range(n))
    seg_index = {tuple(sorted(s)): k for k, s in enumerate(segments.tolist())}
    cell_of_row = np.array([seg_index[tuple(sorted(point_of_row[c]))] for c in topology])
    assert sorted(cell_of_row) == list(range(m))

    got = dict(zip([(name, t) for name in sorted(sets) for t, _, _ in sets[name]], values))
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
    (data,) = read_h5(tmp_path, [xdmf_datasets(path)["twist"][0][1:]])
    assert np.allclose(np.sort(data.ravel()), np.arange(len(points)), rtol=0, atol=1e-14)
    series.close()
    with pytest.raises(ValueError, match="closed"):
        series.write(2.0, {"twist": np.zeros(len(points))})


def test_listed_files_are_never_modified(tmp_path, polylines):
    """What makes a kill harmless: once the .xdmf lists a file (the mesh's, a step's), later writes leave its
    bytes unchanged (compared by SHA-256 after 4 more writes); the .xdmf lists no file outside the series."""
    points, segments = polylines
    path = tmp_path / "s.xdmf"
    listed = {}
    with io.XDMFSeries(path, points, segments, comm=MPI.COMM_SELF) as series:
        for k in range(5):
            series.write(float(k), {"u": points * k}, {"e": np.full(len(segments), float(k))})
            sets = xdmf_datasets(path)
            for file, _ in xdmf_mesh(path) + [(f, d) for name in sets for _, f, d in sets[name]]:
                listed.setdefault(file, hashlib.sha256(file.read_bytes()).hexdigest())
    assert sorted(listed) == [path.with_suffix(".h5")] + sorted((tmp_path / "s_steps").iterdir())
    assert len(listed) == 6
    assert all(hashlib.sha256(file.read_bytes()).hexdigest() == digest for file, digest in listed.items())


def test_new_series_drops_the_steps_of_an_earlier_one(tmp_path, polylines):
    """A series created where an earlier one (3 steps) was: its step files are deleted, the new .xdmf lists
    only the new step, which holds the new values."""
    points, segments = polylines
    path = tmp_path / "s.xdmf"
    with io.XDMFSeries(path, points, segments, comm=MPI.COMM_SELF) as series:
        for k in range(3):
            series.write(float(k), {"twist": np.full(len(points), float(k))})
    with io.XDMFSeries(path, points, segments, comm=MPI.COMM_SELF) as series:
        series.write(7.0, {"twist": np.full(len(points), 7.0)})
    assert [p.name for p in (tmp_path / "s_steps").iterdir()] == ["s_000000.h5"]
    sets = xdmf_datasets(path)
    assert [t for t, _, _ in sets["twist"]] == [7.0]
    (data,) = read_h5(tmp_path, [sets["twist"][0][1:]])
    assert np.abs(data.ravel() - 7.0).max() <= 1e-14   # dolfinx maps P1 values to the nodes: round-off


# VTK's XDMF reader (ParaView's "XDMF Reader"), in a fresh interpreter (VTK next to dolfinx aborts): per time
# step the class of the reader's output, its arrays and its points
VTK_READER = XDMF_READER + """
for k, t in enumerate(times):
    reader.UpdateTimeStep(t)
    grid = reader.GetOutputDataObject(0)
    data[f"{k}/class"] = grid.GetClassName()
    for arrays in (grid.GetPointData(), grid.GetCellData()):
        for i in range(arrays.GetNumberOfArrays()):
            data[f"{k}/{arrays.GetArrayName(i)}"] = vtk_to_numpy(arrays.GetArray(i))
    data[f"{k}/points"] = vtk_to_numpy(grid.GetPoints().GetData())
np.savez(sys.argv[2], **data)
"""


def test_xdmf_series_in_vtk_reader(tmp_path, polylines):
    """VTK's XDMF reader (what ParaView uses) follows the step files' relative paths: the three times, and per
    time one unstructured grid (not a block per field) holding the point field u = x + k and the cell field
    e = segment + k, as the doubles written (1e-14: the DataItems are marked 8-byte)."""
    points, segments = polylines
    path = tmp_path / "v.xdmf"
    with io.XDMFSeries(path, points, segments, comm=MPI.COMM_SELF) as series:
        for k in range(3):
            series.write(0.5 * k, {"u": points + k}, {"e": np.arange(len(segments)) + float(k)})
    dst = tmp_path / "vtk.npz"
    proc = subprocess.run([sys.executable, "-c", VTK_READER, str(path), str(dst)], capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    if not dst.exists():
        pytest.skip("VTK's XDMF reader (vtkmodules.vtkIOXdmf2) is not installed")
    data = np.load(dst)
    assert data["times"].tolist() == [0.0, 0.5, 1.0]
    for k in range(3):
        xyz = data[f"{k}/points"]
        assert str(data[f"{k}/class"]) == "vtkUnstructuredGrid"
        assert data[f"{k}/u"].dtype == data[f"{k}/e"].dtype == xyz.dtype == np.float64
        assert np.abs(data[f"{k}/u"] - (xyz + k)).max() <= 1e-14
        assert np.abs(np.sort(data[f"{k}/e"].ravel()) - (np.arange(len(segments)) + k)).max() <= 1e-14
        assert np.abs(np.sort(xyz, axis=0) - np.sort(points, axis=0)).max() == 0.0


def test_xdmf_bad_input(tmp_path, polylines):
    points, segments = polylines
    with pytest.raises(ValueError, match="points"):
        io.XDMFSeries(tmp_path / "a.xdmf", points[:, :2], segments, comm=MPI.COMM_SELF)
    with pytest.raises(ValueError, match="segments"):
        io.XDMFSeries(tmp_path / "a.xdmf", points, segments + 5, comm=MPI.COMM_SELF)
    with pytest.raises(ValueError, match=".xdmf"):
        io.XDMFSeries(tmp_path / "a.h5", points, segments, comm=MPI.COMM_SELF)
    series = io.XDMFSeries(tmp_path / "a.xdmf", points, segments, comm=MPI.COMM_SELF)
    with pytest.raises(ValueError, match="no point or cell fields"):
        series.write(0.0)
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
