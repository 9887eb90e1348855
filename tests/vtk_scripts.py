"""Python scripts that the tests run in a fresh interpreter (VTK next to dolfinx aborts): the opening shared
by every script that reads an XDMF series with VTK's reader (ParaView's "XDMF Reader").  A script run as
``python -c SCRIPT series.xdmf out.npz`` exits 0 without writing ``out.npz`` where VTK's reader is missing."""

XDMF_READER = """
import sys, numpy as np
try:
    from vtkmodules.vtkIOXdmf2 import vtkXdmfReader
except ImportError:
    sys.exit(0)
from vtkmodules.vtkCommonExecutionModel import vtkStreamingDemandDrivenPipeline
from vtkmodules.util.numpy_support import vtk_to_numpy
reader = vtkXdmfReader()
reader.SetFileName(sys.argv[1])
reader.UpdateInformation()
times = reader.GetOutputInformation(0).Get(vtkStreamingDemandDrivenPipeline.TIME_STEPS())
data = {"times": np.array(times)}
"""
