"""Tests of the VOCUS2 saliency re-implementation (sdp_ros.algorithms.vocus2)."""
from __future__ import annotations

import numpy as np
import pytest

from sdp_ros.algorithms.vocus2 import (
    Vocus2Config,
    opponent_planes,
    vocus2_saliency,
    vocus2_saliency_reference,
)


def _popout(h: int = 120, w: int = 160, seed: int = 0) -> tuple[np.ndarray, tuple[slice, slice]]:
    rng = np.random.default_rng(seed)
    img = np.clip(rng.normal(128, 6, (h, w, 3)), 0, 255).astype(np.uint8)
    sl = (slice(50, 66), slice(100, 116))
    img[sl] = (40, 40, 220)  # red square (BGR)
    return img, sl


def test_opponent_planes_values() -> None:
    px = np.array([[[0, 0, 255], [255, 0, 0], [255, 255, 255]]], np.uint8)  # red, blue, white
    p = opponent_planes(px)
    assert p.dtype == np.float32 and p.shape == (1, 3, 3)
    np.testing.assert_allclose(p[0, 0], [1 / 3, 1.0, -0.5], atol=1e-6)   # I, RG, BY of red
    np.testing.assert_allclose(p[0, 1], [1 / 3, 0.0, 1.0], atol=1e-6)    # blue
    np.testing.assert_allclose(p[0, 2], [1.0, 0.0, 0.0], atol=1e-6)      # white


def test_colour_popout_is_salient() -> None:
    img, sl = _popout()
    for cfg in (Vocus2Config(), Vocus2Config.cluttered_indoor()):
        sal = vocus2_saliency(img, cfg)
        assert sal.shape == img.shape[:2] and sal.dtype == np.float32
        assert 0.0 <= float(sal.min()) and float(sal.max()) <= 1.0
        assert float(sal.max()) == pytest.approx(1.0, abs=1e-3)
        r, c = np.unravel_index(int(np.argmax(sal)), sal.shape)
        assert 44 <= r <= 72 and 94 <= c <= 122, (r, c)
        inside = float(sal[sl].mean())
        outside_mask = np.ones(sal.shape, bool)
        outside_mask[40:76, 90:126] = False
        assert inside > 4.0 * float(sal[outside_mask].mean())


def test_constant_image_gives_zero_map() -> None:
    img = np.full((64, 64, 3), 77, np.uint8)
    sal = vocus2_saliency(img)
    assert sal.shape == (64, 64)
    assert np.all(sal == 0.0)


def test_fast_matches_exact_and_reference_fusion() -> None:
    img, _ = _popout(seed=3)
    fast = vocus2_saliency(img, Vocus2Config(fast=True))
    exact = vocus2_saliency(img, Vocus2Config(fast=False))
    assert np.corrcoef(fast.ravel(), exact.ravel())[0, 1] > 0.99
    assert float(np.abs(fast - exact).max()) < 0.15
    # the |c - s| shortcut equals the literal on-off / off-on fusion tree
    ref = vocus2_saliency_reference(img, Vocus2Config(fast=False))
    assert float(np.abs(ref - exact).max()) < 0.02


def test_on_off_and_off_on_both_count() -> None:
    # a dark square on a bright background (off-on) is salient too
    img = np.full((96, 96, 3), 200, np.uint8)
    img[40:56, 40:56] = 30
    sal = vocus2_saliency(img, Vocus2Config.cluttered_indoor())
    r, c = np.unravel_index(int(np.argmax(sal)), sal.shape)
    assert 34 <= r <= 62 and 34 <= c <= 62


def test_deterministic() -> None:
    img, _ = _popout(seed=5)
    a = vocus2_saliency(img)
    b = vocus2_saliency(img.copy())
    assert np.array_equal(a, b)


def test_config_validation_and_presets() -> None:
    d = Vocus2Config()
    assert (d.center_sigma, d.surround_sigma, d.n_scales, d.start_layer, d.stop_layer) == (
        3.0, 13.0, 2, 0, 4)
    c = Vocus2Config.cluttered_indoor()
    assert (c.center_sigma, c.surround_sigma) == (2.0, 6.0)
    with pytest.raises(ValueError):
        Vocus2Config(center_sigma=5.0, surround_sigma=4.0)
    with pytest.raises(ValueError):
        Vocus2Config(n_scales=0)
    with pytest.raises(ValueError):
        Vocus2Config(start_layer=3, stop_layer=2)
    with pytest.raises(ValueError):
        opponent_planes(np.zeros((4, 4), np.uint8))
