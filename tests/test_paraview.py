"""A box run's XDMF series opened as a user would: VTK's XDMF reader (ParaView's), warped by the displacement and
coloured by the bending energy in one pipeline, and ParaView's pvbatch running demos/pvbatch_network.py; the
values they show are checked against the run's CSV and its checkpointed states."""
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from isofin_fx.boxload import run_box_test
from isofin_fx.io import Sampler, read_checkpoint, read_csv
from isofin_fx.junctions import build_model
from isofin_fx.network import voronoi_network
from vtk_scripts import XDMF_READER

DEMO = Path(__file__).parents[1] / "demos" / "pvbatch_network.py"

# reader → warp by displacement → mapper coloured by the cell field energy_bending, in a fresh interpreter
# (VTK next to dolfinx aborts); per time step what the pipeline holds, saved for the test
VTK_PIPELINE = XDMF_READER + """
from vtkmodules.vtkFiltersGeneral import vtkWarpVector
from vtkmodules.vtkRenderingCore import vtkDataSetMapper
from vtkmodules.vtkCommonCore import vtkLookupTable
warp = vtkWarpVector()
warp.SetInputConnection(reader.GetOutputPort())
warp.SetInputArrayToProcess(0, 0, 0, 0, "displacement")   # point data
warp.SetScaleFactor(1.0)
lut = vtkLookupTable()
lut.SetNumberOfTableValues(256)
lut.Build()
mapper = vtkDataSetMapper()
mapper.SetInputConnection(warp.GetOutputPort())
mapper.SetScalarModeToUseCellFieldData()
mapper.SelectColorArray("energy_bending")
mapper.SetLookupTable(lut)
for k, t in enumerate(times):
    warp.UpdateTimeStep(t)
    src, out = reader.GetOutputDataObject(0), warp.GetOutput()
    energy = vtk_to_numpy(out.GetCellData().GetArray("energy_bending"))
    lut.SetTableRange(energy.min(), energy.max())
    mapper.SetScalarRange(energy.min(), energy.max())
    mapper.Update()
    data[f"{k}/colours"] = vtk_to_numpy(mapper.MapScalars(1.0))
    data[f"{k}/reference"] = vtk_to_numpy(src.GetPoints().GetData())
    data[f"{k}/warped"] = vtk_to_numpy(out.GetPoints().GetData())
    data[f"{k}/cells"] = vtk_to_numpy(out.GetCells().GetConnectivityArray()).reshape(-1, 2)
    for name in ("displacement", "twist"):
        data[f"{k}/{name}"] = vtk_to_numpy(out.GetPointData().GetArray(name))
    for name in ("energy_bending", "energy_membrane", "role", "fibre"):
        data[f"{k}/{name}"] = vtk_to_numpy(out.GetCellData().GetArray(name))
data["lut_ends"] = 255 * np.array([lut.GetTableValue(i) for i in (0, lut.GetNumberOfTableValues() - 1)])
np.savez(sys.argv[2], **data)
"""


@pytest.fixture(scope="module")
def box_run(tmp_path_factory):
    """BIAX to 1 % (2 nominal steps) on a 30-seed Voronoi network, r = 1e-3, written to a directory."""
    out = tmp_path_factory.mktemp("pv")
    nm = build_model(voronoi_network(30, 1), radius=1e-3)
    run = run_box_test(nm, "BIAX", 0.01, 2, out_dir=out, name="net", progress=False)
    assert run.error is None
    return out, run, read_csv(out / "net.csv")


def _known_displacements(out, run, step):
    """{reference point (tuple): displacement (3,)} from the checkpointed state of ``step`` (Sampler)."""
    smp = Sampler(run.load.nm.model)
    u = smp.displacement(read_checkpoint(out / "net.checkpoint", step)["U"])
    return {tuple(p): d for p, d in zip(smp.points, u)}


def test_vtk_pipeline_warps_and_colours_the_series(box_run, tmp_path):
    """One pipeline (XDMF reader → warp by displacement → mapper coloured by energy_bending), per time step:
    the times are the CSV's strains (1e-15); the warped points are the reference points plus the displacement
    of the checkpointed state (1e-15 of the box); Σ energy_bending × reference segment length over the fibre
    segments is the CSV's E_fibre_bending (straight fibres: the sampled polyline is the fibre; 1e-10
    relative); the hottest segment gets the lookup table's top colour and the coldest its bottom colour (RGBA
    bytes to 0.5), and the colours vary (> 10 distinct; measured 36)."""
    out, run, csv = box_run
    dst = tmp_path / "vtk.npz"
    proc = subprocess.run([sys.executable, "-c", VTK_PIPELINE, str(out / "net.xdmf"), str(dst)],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    if not dst.exists():
        pytest.skip("VTK's XDMF reader (vtkmodules.vtkIOXdmf2) is not installed (pip install pyvista)")
    data = np.load(dst)
    np.testing.assert_allclose(data["times"], csv["strain"], rtol=1e-15, atol=0)
    assert len(data["times"]) == len(csv["step"]) >= 3
    top, bottom = data["lut_ends"][1], data["lut_ends"][0]
    for k, step in enumerate(csv["step"]):
        ref, warped = data[f"{k}/reference"], data[f"{k}/warped"]
        known = _known_displacements(out, run, int(step))
        u = np.array([known[tuple(p)] for p in ref])
        assert np.abs(warped - (ref + u)).max() <= 1e-15
        assert np.abs(data[f"{k}/displacement"] - u).max() <= 1e-15
        cells = data[f"{k}/cells"]
        length = np.linalg.norm(ref[cells[:, 1]] - ref[cells[:, 0]], axis=1)
        fibre = data[f"{k}/role"] == 1
        bending = float((data[f"{k}/energy_bending"][fibre] * length[fibre]).sum())
        assert bending == pytest.approx(csv["E_fibre_bending"][k], rel=1e-10,
                                        abs=1e-12 * csv["E_fibre_bending"].max())   # step 0: round-off (1e-61)
        if k:
            e, colours = data[f"{k}/energy_bending"], data[f"{k}/colours"]
            assert len(colours) == len(e) == len(cells)
            assert np.abs(colours[np.argmax(e)] - top).max() <= 0.5    # RGBA bytes of the table's ends
            assert np.abs(colours[np.argmin(e)] - bottom).max() <= 0.5
            assert len(np.unique(colours, axis=0)) > 10
    assert csv["E_fibre_bending"][-1] > 1e-8   # a real bending state (measured 7.6e-7)


def _pvbatch():
    """The pvbatch command (under xvfb-run without a display), or None with the reason."""
    exe = shutil.which("pvbatch")
    if exe is None:
        return None, "ParaView's pvbatch is not installed (apt-get install paraview python3-paraview)"
    if os.environ.get("DISPLAY"):
        return [exe], None
    xvfb = shutil.which("xvfb-run")
    if xvfb is None:
        return None, "pvbatch needs a display: no DISPLAY and no xvfb-run (apt-get install xvfb)"
    return [xvfb, "-a", exe], None


def test_pvbatch_draws_the_standard_picture(box_run, tmp_path):
    """demos/pvbatch_network.py under pvbatch on the series: it draws the last step (the CSV's last strain,
    1e-15), the warped bounds are those of reference + displacement of the last checkpointed state (1e-12),
    the colour range is the range of energy_bending over the cells (its top equals the largest value the
    checkpointed state's energy density gives, 1e-12), and the PNG shows a colour map (> 50 colours)."""
    cmd, reason = _pvbatch()
    if cmd is None:
        pytest.skip(reason)
    out, run, csv = box_run
    png = tmp_path / "net.png"
    # a clean environment: pvbatch links MPI and VTK, and what this process set up for its own (mpi4py's Open
    # MPI singleton, isofin_fx.plot's VTK_DEFAULT_OPENGL_WINDOW for offscreen pyvista) made it abort
    env = {k: os.environ[k] for k in ("PATH", "HOME", "LANG", "DISPLAY", "TMPDIR") if k in os.environ}
    for _ in range(3):  # Debian's pvbatch under xvfb-run aborts (SIGABRT, exit 134) now and then inside
        # pytest (1 in 2–6 runs, never in 11 direct runs; cause not found): a crash of the viewer before it
        # read anything is tried again, a wrong picture or value is not
        proc = subprocess.run(cmd + [str(DEMO), str(out / "net.xdmf"), "--out", str(png), "--size", "640", "480"],
                              capture_output=True, text=True, timeout=600, env=env)
        if proc.returncode == 0 or not (proc.returncode == 134 or "CreateAWindow" in proc.stderr):
            break  # (xvfb-run may exit 1 instead of 134 when it cannot clean up after the abort)
    assert proc.returncode == 0, proc.stderr[-3000:]
    info = json.loads(proc.stdout.strip().splitlines()[-1])
    assert info["time"] == pytest.approx(csv["strain"][-1], rel=1e-15)
    assert info["times"] == len(csv["step"]) and info["association"] == "CELLS"
    known = _known_displacements(out, run, int(csv["step"][-1]))
    x = np.array([np.add(p, u) for p, u in known.items()])
    np.testing.assert_allclose(np.array(info["bounds"]).reshape(3, 2), np.c_[x.min(0), x.max(0)], rtol=0,
                               atol=1e-12)
    density = Sampler(run.load.nm.model).energy_density(run.problem, run.results[-1].U)[:, 1]
    assert info["range"][1] == pytest.approx(density.max(), rel=1e-12)
    assert info["colour_range"] == pytest.approx([max(density.min(), density.max() * 1e-6), density.max()],
                                                 rel=1e-12)
    from PIL import Image
    pixels = np.asarray(Image.open(png).convert("RGB")).reshape(-1, 3)
    assert len(np.unique(pixels, axis=0)) > 50
