"""The shipped pure-shear network (demos/make_networks.py) and the band plot of the Fig. 9 demo."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from isofin_fx.network import load, radius_from_volume_fraction, voronoi_network
from isofin_fx.plot import plot_bands

REPO = Path(__file__).resolve().parents[1]


def test_pure_shear_network_matches_generator():
    """meshes/voronoi72_seed1.npz is voronoi_network(72, 1, volume_fraction=0.0075) exactly: 380 fibres (the
    paper's Fig. 10 network size), z̄ within 0.05 of 3.4, r = √(φ/(π ΣL)) = 6.679e-3 (1e-15 relative)."""
    shipped = load(REPO / "meshes" / "voronoi72_seed1.npz")
    fresh = voronoi_network(72, 1, volume_fraction=0.0075)
    np.testing.assert_array_equal(shipped.fibres, fresh.fibres)
    np.testing.assert_array_equal(shipped.nodes, fresh.nodes)
    assert shipped.n_fibres == 380
    assert abs(shipped.connectivity() - 3.4) <= 0.05
    assert shipped.radius == pytest.approx(radius_from_volume_fraction(shipped, 0.0075), rel=1e-15)
    assert shipped.radius == pytest.approx(6.679e-3, abs=5e-7)


def test_plot_bands(tmp_path):
    """Four panels in two columns give a 1500 × 1140 pixel PNG (5 × 3.8 in per panel at 150 dpi); curves of
    unequal length and an empty panel list raise ValueError."""
    import matplotlib.image

    x = np.linspace(0, 50, 11)
    curve = (x, x**2, 0.9 * x**2, 1.1 * x**2)
    panels = [dict(title=f"p{k}", xlabel="strain [%]", ylabel="σ/E", logy=k == 3, curves={"a": curve, "b": curve})
              for k in range(4)]
    out = tmp_path / "bands.png"
    assert plot_bands(panels, out, title="bands") == out
    assert matplotlib.image.imread(out).shape[:2] == (1140, 1500)
    with pytest.raises(ValueError, match="equal length"):
        plot_bands([dict(curves={"a": (x, x[:-1], x, x)})], tmp_path / "bad.png")
    with pytest.raises(ValueError, match="nothing to plot"):
        plot_bands([], tmp_path / "bad.png")
