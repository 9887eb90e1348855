"""The standard picture of a box run: the deformed network coloured by its bending energy (ParaView, pvbatch).

    pvbatch demos/pvbatch_network.py out/network_biaxial/straight/biaxial.xdmf [--field energy_bending]
            [--time T] [--scale 1] [--linear] [--decades 6] [--size 1200 900] [--out picture.png]

One pipeline: XDMF Reader (the series' one dataset, every field on it) → Warp By Vector (``displacement``,
times ``--scale``) → coloured by the field ``--field`` (cell or point; default ``energy_bending``, energy per
reference length), at the time ``--time`` (the XDMF time: the imposed strain of a box run; default the last
step).
The colour scale is logarithmic over the top ``--decades`` (6) decades of the field's range (energy
densities span many decades, and a linear scale shows the one hottest fibre only; lower values take the
lowest colour), or linear over the whole range with ``--linear``.  Writes the PNG (default
``<series>_<field>.png`` beside the series) and prints one JSON line with what it drew: time, field, its range
over the cells, the colour range, the warped bounds, point and cell counts.
docs/paraview.md explains the files and the fields.  Needs ParaView's pvbatch (Debian: ``apt-get install
paraview python3-paraview``); without a display run it under ``xvfb-run``.
"""
import argparse
import json
from pathlib import Path

from paraview import simple as pv

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("series", help="the .xdmf file of the series")
parser.add_argument("--field", default="energy_bending", help="cell or point field to colour by")
parser.add_argument("--time", type=float, default=None, help="XDMF time to draw (default: the last)")
parser.add_argument("--scale", type=float, default=1.0, help="displacement scale factor")
parser.add_argument("--linear", action="store_true", help="linear colour scale over the whole range")
parser.add_argument("--decades", type=float, default=6.0, help="decades of the logarithmic colour scale")
parser.add_argument("--size", type=int, nargs=2, default=(1200, 900), help="image width and height (pixels)")
parser.add_argument("--out", default=None, help="PNG file (default <series>_<field>.png)")
args = parser.parse_args()

series = Path(args.series)
if not series.is_file():
    raise SystemExit(f"no such XDMF series: {series}")
reader = pv.XDMFReader(registrationName=series.stem, FileNames=[str(series)])
reader.UpdatePipelineInformation()
times = list(reader.TimestepValues) if reader.TimestepValues else [0.0]
t = times[-1] if args.time is None else args.time
if not min(times) <= t <= max(times):
    raise SystemExit(f"--time {t} outside the series' times [{min(times)}, {max(times)}]")
reader.UpdatePipeline(t)
if args.field in reader.CellData.keys():
    association = "CELLS"
elif args.field in reader.PointData.keys():
    association = "POINTS"
else:
    raise SystemExit(f"no field {args.field!r} in {series}; it has point fields {list(reader.PointData.keys())} "
                     f"and cell fields {list(reader.CellData.keys())}")

warp = pv.WarpByVector(registrationName="deformed", Input=reader)
warp.Vectors = ["POINTS", "displacement"]
warp.ScaleFactor = args.scale
warp.UpdatePipeline(t)
data = warp.CellData if association == "CELLS" else warp.PointData
lo, hi = data[args.field].GetRange()

view = pv.CreateView("RenderView")
view.ViewSize = list(args.size)
view.ViewTime = t
view.OrientationAxesVisibility = 1
view.UseColorPaletteForBackground = 0
view.Background = [1.0, 1.0, 1.0]
display = pv.Show(warp, view)
display.LineWidth = 2.0
pv.ColorBy(display, (association, args.field))
lut = pv.GetColorTransferFunction(args.field)
lut.ApplyPreset("Viridis (matplotlib)", True)
if args.linear or hi <= 0:
    scale_range = [lo, hi if hi > lo else lo + 1.0]
else:
    scale_range = [max(lo, hi * 10 ** -args.decades), hi]
lut.RescaleTransferFunction(*scale_range)
if not args.linear and hi > 0:
    lut.MapControlPointsToLogSpace()   # the preset's colours spread over the decades, not over the top one
    lut.UseLogScale = 1
lut.AutomaticRescaleRangeMode = "Never"
display.SetScalarBarVisibility(view, True)
bar = pv.GetScalarBar(lut, view)
bar.Title = f"{args.field} (t = {t:g})"
bar.TitleColor = bar.LabelColor = [0.0, 0.0, 0.0]
view.CameraPosition = [2.6, -1.8, 2.2]
view.CameraFocalPoint = [0.5, 0.5, 0.5]
view.CameraViewUp = [0.0, 0.0, 1.0]
view.ResetCamera()
out = Path(args.out) if args.out else series.with_name(f"{series.stem}_{args.field}.png")
pv.SaveScreenshot(str(out), view, ImageResolution=list(args.size))
info = warp.GetDataInformation()
print(json.dumps({"series": str(series), "time": t, "times": len(times), "field": args.field,
                  "association": association, "range": [lo, hi], "colour_range": scale_range,
                  "bounds": list(info.GetBounds()),
                  "points": info.GetNumberOfPoints(), "cells": info.GetNumberOfCells(), "png": str(out)}))
