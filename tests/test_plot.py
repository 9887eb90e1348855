"""Offscreen pictures are written, have the requested size and are not blank."""
import numpy as np
import pytest

from isofin_fx import plot

pytest.importorskip("pyvista", reason="pyvista missing (install the plot extras)")
pytest.importorskip("matplotlib", reason="matplotlib missing (install the plot extras)")
Image = pytest.importorskip("PIL.Image")


def non_background_fraction(path):
    img = np.asarray(Image.open(path).convert("RGB")).astype(int)
    corner = img[0, 0]
    return img, np.mean(np.any(img != corner, axis=-1))


def helix(n=400):
    t = np.linspace(0.0, 6 * np.pi, n)
    points = np.c_[np.cos(t), np.sin(t), 0.15 * t]
    segments = np.c_[np.arange(n - 1), np.arange(1, n)]
    return points, segments, t


def test_render_fibres_helix(tmp_path):
    points, segments, t = helix()
    out = tmp_path / "pics" / "helix.png"
    assert plot.render_fibres(points, segments, t, out, title="helix", window_size=(640, 480)) == out
    img, frac = non_background_fraction(out)
    assert img.shape == (480, 640, 3)
    assert frac > 0.01
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > 50      # coloured by the field, shaded


def test_render_fibres_planar_single_colour(tmp_path):
    points, segments, _ = helix(100)
    points[:, 2] = 0.0
    out = plot.render_fibres(points, segments, None, tmp_path / "flat.png", radius=0.05, window_size=(300, 200))
    img, frac = non_background_fraction(out)
    assert img.shape == (200, 300, 3) and frac > 0.01


def test_render_fibres_relative_path(tmp_path, monkeypatch):
    """A path relative to the working directory (``make demo``'s ``out/...``) is written there, although the
    renderer runs in a subprocess elsewhere (where dolfinx is loaded, as here); the picture has the requested
    size."""
    pytest.importorskip("dolfinx")
    monkeypatch.chdir(tmp_path)
    points, segments, t = helix(100)
    out = plot.render_fibres(points, segments, t, "out/run/deformed.png", window_size=(320, 240))
    img, frac = non_background_fraction(tmp_path / out)
    assert out == "out/run/deformed.png" and img.shape == (240, 320, 3) and frac > 0.01


def test_render_fibres_bad_input(tmp_path):
    points, segments, t = helix(20)
    with pytest.raises(ValueError, match="scalars"):
        plot.render_fibres(points, segments, t[:-1], tmp_path / "a.png")
    with pytest.raises(ValueError, match="segments"):
        plot.render_fibres(points, segments + 1, t, tmp_path / "a.png")
    with pytest.raises(ValueError, match="format"):
        plot.render_fibres(points, segments, t, tmp_path / "a.txt")


def test_plot_curves(tmp_path):
    x = np.linspace(0.0, 1.0, 50)
    out = tmp_path / "curves.png"
    ys = {"linear": 1 + x, "cubic": 1 + x ** 3, "reference": (x[::10], 1 + x[::10] ** 2)}
    assert plot.plot_curves(x, ys, out, "stretch", "force", logy=True, title="response") == out
    img, frac = non_background_fraction(out)
    assert frac > 0.01
    with pytest.raises(ValueError, match="'bad'"):
        plot.plot_curves(x, {"bad": x[:-1]}, tmp_path / "b.png", "x", "y")
