"""VOCUS2 internals against their definition: the scale of every pyramid layer.

The impulse response of a layer is a Gaussian whose sigma is the layer's scale, so a single
bright pixel measures each layer directly (slow reference: the second moment of the response):
centre layer (octave o, scale s) ``2**o * 2**(s/n) * center_sigma`` input pixels, its surround
``2**o * 2**(s/n) * surround_sigma`` (the twin pyramid's "adapted" sigma added in quadrature),
centred where the pixel is, in ``o * n + s`` order. Checked on the exact path (``fast=False``;
``test_vocus2.py`` bounds the fast path against it).
"""
from __future__ import annotations

import numpy as np
import pytest

from sdp_ros.algorithms.vocus2 import Vocus2Config, _center_pyramid, _center_surround

SIZE, AT = 512, 256
CFG = Vocus2Config(center_sigma=1.5, surround_sigma=4.0, n_scales=2, stop_layer=3, fast=False)


def impulse() -> np.ndarray:
    bgr = np.zeros((SIZE, SIZE, 3), np.uint8)
    bgr[AT, AT] = 255
    return bgr


def moments(layer: np.ndarray, octave: int) -> tuple[float, float, float, float]:
    """``(centre x, centre y, sigma x, sigma y)`` of the intensity response, input pixels."""
    w = layer[..., 0].astype(np.float64)
    w = w - w.min()
    ys, xs = np.mgrid[0:w.shape[0], 0:w.shape[1]]
    tot = w.sum()
    mx, my = (w * xs).sum() / tot, (w * ys).sum() / tot
    sx = np.sqrt((w * (xs - mx) ** 2).sum() / tot)
    sy = np.sqrt((w * (ys - my) ** 2).sum() / tot)
    f = 2.0 ** octave
    return mx * f, my * f, sx * f, sy * f


def test_centre_pyramid_layers_have_their_scale() -> None:
    pyr = _center_pyramid(impulse().astype(np.float32) / 255.0, CFG)
    assert len(pyr) == CFG.stop_layer + 1
    n = CFG.n_scales
    for o, layer in enumerate(pyr):
        assert len(layer) == n + 1  # + the scale that seeds the next octave
        for s, img in enumerate(layer):
            assert img.shape[:2] == (SIZE >> o, SIZE >> o)
            mx, my, sx, sy = moments(img, o)
            want = 2.0 ** o * 2.0 ** (s / n) * CFG.center_sigma
            assert (mx, my) == (pytest.approx(AT, abs=0.5), pytest.approx(AT, abs=0.5))
            assert sx == pytest.approx(want, rel=0.05), (o, s, sx, want)
            assert sy == pytest.approx(want, rel=0.05), (o, s, sy, want)


def test_surround_layers_have_their_scale_and_order() -> None:
    pairs = _center_surround(impulse(), CFG)
    n = CFG.n_scales
    assert len(pairs) == (CFG.stop_layer + 1) * n
    for k, (c, sur) in enumerate(pairs):
        o, s = divmod(k, n)
        assert c.shape == sur.shape == (SIZE >> o, SIZE >> o, 3)
        for img, sigma in ((c, CFG.center_sigma), (sur, CFG.surround_sigma)):
            mx, my, sx, sy = moments(img, o)
            want = 2.0 ** o * 2.0 ** (s / n) * sigma
            assert (mx, my) == (pytest.approx(AT, abs=0.5), pytest.approx(AT, abs=0.5))
            assert sx == pytest.approx(want, rel=0.06), (o, s, sx, want)
            assert sy == pytest.approx(want, rel=0.06), (o, s, sy, want)


def test_start_layer_skips_octaves() -> None:
    cfg = Vocus2Config(center_sigma=1.5, surround_sigma=4.0, start_layer=1, stop_layer=3,
                       fast=False)
    pairs = _center_surround(impulse(), cfg)
    assert len(pairs) == 3 * cfg.n_scales
    for k, (c, _) in enumerate(pairs):
        assert c.shape[:2] == (SIZE >> (1 + k // cfg.n_scales),) * 2
