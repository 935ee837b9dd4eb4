"""The poured bed's initial packing (no engine): as much grain along the whole box.

The fluid column is horizontally averaged, so a bed thicker over part of the box
exposes its grains to faster fluid there: a thickness step made the flux of a poured
1000 d bed 15% too high for hundreds of sqrt(d/g) (docs/numerics.md, "The bed").
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from sedtrans.bed import initial_packing
from sedtrans.scene import Scene


def _volume_per_window(scene: Scene, windows: int = 10):
    g = initial_packing(scene)
    mobile = g["type"] == 1
    which = np.minimum((g["x"][mobile] / (scene.length / windows)).astype(int), windows - 1)
    return np.bincount(which, weights=g["diameter"][mobile] ** 3, minlength=windows), int(mobile.sum())


def _window_cv(scene: Scene, grains_per_window: float) -> float:
    """Relative sd of the grain volume in a window of k grains with diameters uniform in
    [lo, hi]: sqrt(Var d^3 / k) / E d^3, E d^m = (hi^(m+1) - lo^(m+1)) / ((m+1)(hi - lo))."""
    lo, hi = 1.0 - scene.polydispersity, 1.0 + scene.polydispersity

    def moment(m):
        return (hi ** (m + 1) - lo ** (m + 1)) / ((m + 1) * (hi - lo))

    return math.sqrt((moment(6) - moment(3) ** 2) / grains_per_window) / moment(3)


@pytest.mark.parametrize("kw", [{}, {"length": 200.0}, {"length": 120.0, "geometry": "periodic", "width": 2.5}],
                         ids=["1000d", "200d", "periodic"])
def test_the_initial_packing_holds_as_much_grain_along_the_whole_box(kw):
    """Each tenth of the box holds the same grain volume within the scatter of the random
    diameters (4 sd), and the first 60% of the box no more than the rest.  With the
    partial top layer filled from x = 0 (layout 3), the 1000 d bed had +3.1% over the
    first 60% and -4.6% over the rest: 11 sd of this test's step."""
    scene = Scene(density_ratio=2.0, shields=0.3, seed=3, **kw)
    vol, n = _volume_per_window(scene)
    cv = _window_cv(scene, n / len(vol))
    dev = vol / vol.mean() - 1.0
    assert np.all(np.abs(dev) < 4 * cv), (dev, cv)
    step = dev[:6].mean() - dev[6:].mean()
    assert abs(step) < 4 * cv * math.sqrt(1 / 6 + 1 / 4), (step, cv)


def test_the_partial_top_layer_takes_distinct_sites_above_the_full_ones():
    scene = Scene(density_ratio=2.0, shields=0.3, seed=1)
    g = initial_packing(scene)
    mobile = g["type"] == 1
    x, z = g["x"][mobile], g["z"][mobile]
    top = z == z.max()
    assert 0 < top.sum() < scene.n_grains
    # the top layer's grains are spread over the length: no gap longer than twice their mean spacing
    gaps = np.diff(np.sort(x[top]))
    assert gaps.min() > 1.02 * (1 + scene.polydispersity) - 0.1 - 1e-9
    assert gaps.max() < 2 * scene.length / top.sum()
