"""Pictures: fibre networks as tubes (pyvista, offscreen) and response curves (matplotlib, Agg).

Offscreen rendering: without an X display, VTK is pointed at EGL (mesa's libEGL, Debian ``libegl1``) or,
failing that, OSMesa (``libosmesa6``) through ``VTK_DEFAULT_OPENGL_WINDOW``, unless the variable is set
already.  With a display (or under ``xvfb-run -a``) VTK's default window is used, still offscreen.

VTK's wheels and Debian's dolfinx clash in one process: dolfinx loads its libraries with RTLD_GLOBAL, and
libdolfinx's std::regex instantiations (new C++ string ABI) then replace VTK's (old ABI), which aborts in
the first scalar bar (std::bad_alloc).  So once dolfinx is imported, ``render_fibres`` renders in a fresh
interpreter that runs this file (numpy and pyvista only; about 2 s a picture).
"""
from __future__ import annotations

import ctypes.util
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

_IMAGE_SUFFIXES = {".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff"}


def _configure_offscreen() -> None:
    if os.environ.get("DISPLAY") or "VTK_DEFAULT_OPENGL_WINDOW" in os.environ:
        return
    if ctypes.util.find_library("EGL"):
        os.environ["VTK_DEFAULT_OPENGL_WINDOW"] = "vtkEGLRenderWindow"
    elif ctypes.util.find_library("OSMesa"):
        os.environ["VTK_DEFAULT_OPENGL_WINDOW"] = "vtkOSOpenGLRenderWindow"


def _output_path(filename, suffixes) -> Path:
    path = Path(filename)
    if path.suffix.lower() not in suffixes:
        raise ValueError(f"{str(path)!r}: picture format must be one of {sorted(suffixes)}")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise OSError(f"cannot create output directory {str(path.parent)!r} for {str(path)!r}: {err}") from err
    return path.absolute()  # (the renderer runs in a subprocess with another working directory)


def _render_tubes(points, segments, scalars, filename, radius, title, cmap, window_size, scalar_label):
    """The rendering itself (checked input; needs only numpy and pyvista)."""
    _configure_offscreen()
    import pyvista

    pyvista.OFF_SCREEN = True
    lines = np.column_stack([np.full(len(segments), 2), segments]).astype(np.int64).ravel()
    poly = pyvista.PolyData(points, lines=lines)
    extent = points.max(axis=0) - points.min(axis=0)
    diagonal = float(np.linalg.norm(extent)) or 1.0
    label = scalar_label or "value"
    if scalars is not None:
        poly.point_data[label] = scalars
    tubes = poly.tube(radius=radius if radius is not None else 0.004 * diagonal, n_sides=16)

    plotter = pyvista.Plotter(off_screen=True, window_size=list(window_size))
    try:
        plotter.set_background("white")
        if scalars is not None:
            plotter.add_mesh(tubes, scalars=label, cmap=cmap, smooth_shading=True,
                             scalar_bar_args={"title": label, "color": "black"})
        else:
            plotter.add_mesh(tubes, color="steelblue", smooth_shading=True)
        if title:
            plotter.add_title(title, color="black", font_size=12)
        if extent[2] <= 1e-12 * diagonal:
            plotter.view_xy()
        else:
            plotter.view_isometric()
        plotter.screenshot(str(filename))
    finally:
        plotter.close()


def _render_in_subprocess(points, segments, scalars, options) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        data = Path(tmp) / "fibres.npz"
        arrays = {"points": points, "segments": segments}
        if scalars is not None:
            arrays["scalars"] = scalars
        np.savez(data, **arrays)
        code = "import runpy, sys; sys.argv = sys.argv[1:]; runpy.run_path(sys.argv[0], run_name='__main__')"
        proc = subprocess.run([sys.executable, "-c", code, __file__, str(data), json.dumps(options)], cwd=tmp,
                              capture_output=True, text=True, timeout=300)
    if proc.returncode != 0:
        raise RuntimeError(f"rendering {options['filename']!r} failed:\n{proc.stderr[-3000:]}")


def render_fibres(points, segments, scalars, filename, radius=None, title=None, cmap="viridis",
                  window_size=(1200, 900), scalar_label=None):
    """Render the polyline (points (n, 3), segments (m, 2) int) as tubes coloured by scalars (n,) or, with
    scalars None, in one colour, to an image file (png, jpg, bmp, tif); returns filename.

    radius: tube radius (default 0.4 % of the bounding-box diagonal); scalar_label: colour bar title (default
    "value").  Planar networks (no z extent) are seen from +z, others in an isometric view; white background.
    """
    points = np.asarray(points, dtype=np.float64)
    segments = np.asarray(segments)
    if points.ndim != 2 or points.shape[1] != 3 or len(points) < 2:
        raise ValueError(f"points: expected shape (n, 3) with n >= 2, got {points.shape}")
    if segments.ndim != 2 or segments.shape[1] != 2 or len(segments) == 0 or \
            not np.issubdtype(segments.dtype, np.integer):
        raise ValueError(f"segments: expected an integer array (m, 2), m >= 1, got {segments.dtype} "
                         f"{segments.shape}")
    if segments.min() < 0 or segments.max() >= len(points):
        raise ValueError(f"segments: point indices must lie in [0, {len(points)})")
    if scalars is not None:
        if np.shape(scalars) != (len(points),):
            raise ValueError(f"scalars: expected shape ({len(points)},), got {np.shape(scalars)}")
        scalars = np.asarray(scalars, dtype=np.float64)
    if len(window_size) != 2 or min(window_size) < 1:
        raise ValueError(f"window_size must be two positive integers, got {window_size!r}")
    path = _output_path(filename, _IMAGE_SUFFIXES)
    options = {"filename": str(path), "radius": None if radius is None else float(radius), "title": title,
               "cmap": cmap, "window_size": [int(w) for w in window_size], "scalar_label": scalar_label}
    if "dolfinx" in sys.modules:
        _render_in_subprocess(points, segments.astype(np.int64), scalars, options)
    else:
        _render_tubes(points, segments.astype(np.int64), scalars, **options)
    return filename


def plot_curves(x, ys, filename, xlabel, ylabel, logy=False, title=None):
    """Line plot of response curves; returns filename.

    x: (k,) abscissae; ys: {label: y (k,)} or {label: (x_j, y_j)} for a curve with its own abscissae.
    """
    if not ys:
        raise ValueError("ys: no curves to plot")
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    path = _output_path(filename, {".png", ".pdf", ".svg"})
    x = np.asarray(x, dtype=np.float64)
    fig = Figure(figsize=(6.4, 4.8), dpi=150)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    for label, y in ys.items():
        xj, yj = (np.asarray(y[0], dtype=np.float64), np.asarray(y[1], dtype=np.float64)) \
            if isinstance(y, tuple) else (x, np.asarray(y, dtype=np.float64))
        if xj.shape != yj.shape or xj.ndim != 1:
            raise ValueError(f"curve {label!r}: x and y must be 1D of equal length, got {xj.shape} and {yj.shape}")
        ax.plot(xj, yj, marker="o" if len(xj) <= 30 else None, markersize=3, label=str(label))
    if logy:
        ax.set_yscale("log")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(str(path))
    return filename


def plot_bands(panels, filename, ncols=2, title=None):
    """Panels of mean curves with shaded ranges (e.g. paper Fig. 9B–C: mean and range over networks).

    panels : list of dicts, one per panel, with ``title``, ``xlabel``, ``ylabel``, optional ``logy`` (bool)
        and ``curves`` = {label: (x (k,), mean (k,), lo (k,), hi (k,))}: the mean is drawn as a line, the
        band lo–hi shaded in its colour.  Returns filename.
    """
    if not panels:
        raise ValueError("panels: nothing to plot")
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    path = _output_path(filename, {".png", ".pdf", ".svg"})
    nrows = -(-len(panels) // ncols)
    fig = Figure(figsize=(5.0 * ncols, 3.8 * nrows), dpi=150)
    FigureCanvasAgg(fig)
    for k, panel in enumerate(panels):
        ax = fig.add_subplot(nrows, ncols, k + 1)
        if not panel.get("curves"):
            raise ValueError(f"panel {k}: no curves")
        for label, curve in panel["curves"].items():
            x, mean, lo, hi = (np.asarray(c, dtype=np.float64) for c in curve)
            if x.ndim != 1 or not (x.shape == mean.shape == lo.shape == hi.shape):
                raise ValueError(f"panel {k}, curve {label!r}: x, mean, lo, hi must be 1D of equal length, got "
                                 f"{x.shape}, {mean.shape}, {lo.shape}, {hi.shape}")
            line, = ax.plot(x, mean, label=str(label))
            ax.fill_between(x, lo, hi, color=line.get_color(), alpha=0.25, linewidth=0)
        if panel.get("logy"):
            ax.set_yscale("log")
        ax.set_xlabel(panel.get("xlabel", ""))
        ax.set_ylabel(panel.get("ylabel", ""))
        ax.set_title(panel.get("title", ""))
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(str(path))
    return filename


if __name__ == "__main__":   # the fresh interpreter of _render_in_subprocess
    _data = np.load(sys.argv[1])
    _render_tubes(_data["points"], _data["segments"], _data["scalars"] if "scalars" in _data else None,
                  **json.loads(sys.argv[2]))
