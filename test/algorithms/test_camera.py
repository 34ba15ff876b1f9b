"""Tests of sdp_ros.algorithms.camera: the pinhole model, its resize rule, disparity -> depth."""
from __future__ import annotations

import math

import numpy as np
import pytest

from sdp_ros.algorithms.camera import (
    FLOAT32_MAX_BITS,
    Intrinsics,
    disparity_to_depth,
    float32_bits,
    nan_outside,
)

RNG_SEED = 1234
F_PX, T_M = 500.0, 0.12  # f * |T| = 60 px m: d = 3 px is 20 m, d = 6 px is 10 m


# ------------------------------------------------------------------ Intrinsics


def test_intrinsics_boundaries() -> None:
    ok = Intrinsics(1e-9, 1e-9, -5.0, 1e6, 0, 0)
    assert ok.width == 0 and ok.frame_id == ''
    for kw in ({'fx': 0.0}, {'fy': -1e-9}, {'fx': math.inf}, {'fy': math.nan}):
        with pytest.raises(ValueError, match=f'{next(iter(kw))} must be finite and '
                           '> 0'):
            Intrinsics(**{'fx': 1.0, 'fy': 1.0, 'cx': 0.0, 'cy': 0.0, 'width': 1,
                          'height': 1, **kw})
    for kw in ({'cx': math.nan}, {'cy': math.inf}):
        with pytest.raises(ValueError, match=f'{next(iter(kw))} must be finite'):
            Intrinsics(**{'fx': 1.0, 'fy': 1.0, 'cx': 0.0, 'cy': 0.0, 'width': 1,
                          'height': 1, **kw})
    for w, h in ((-1, 0), (0, -1)):
        with pytest.raises(ValueError, match=f'size must be >= 0, got {w}x{h}'):
            Intrinsics(1.0, 1.0, 0.0, 0.0, w, h)
    base = Intrinsics(100.0, 200.0, 50.0, 40.0, 101, 81, 'cam')
    assert base.fxfycxcy == (100.0, 200.0, 50.0, 40.0)
    np.testing.assert_array_equal(base.k_matrix(), [[100.0, 0.0, 50.0], [0.0, 200.0, 40.0],
                                                    [0.0, 0.0, 1.0]])


def test_scaled_maps_pixel_centres_as_cv2_resize() -> None:
    intr = Intrinsics(500.0, 510.0, 320.5, 240.5, 640, 480, 'cam_optical')
    half = intr.scaled(0.5, 0.5)
    assert (half.fx, half.fy, half.cx, half.cy) == (250.0, 255.0, 160.0, 120.0)  # centres
    assert (half.width, half.height) == (320, 240) and half.frame_id == 'cam_optical'
    base = Intrinsics(100.0, 200.0, 50.0, 40.0, 101, 81, 'cam')
    s = base.scaled(2.0, 0.5)
    # cx' = (cx + 0.5) * s - 0.5, not image_proc's cx * s (100.0, 20.0); sizes rounded.
    assert (s.fx, s.fy, s.cx, s.cy, s.width, s.height) == (200.0, 100.0, 100.5, 19.75, 202, 40)
    assert s.frame_id == 'cam'
    assert base.scaled(1.0, 1.0) == base


def test_scaled_there_and_back_returns_the_original_principal_point() -> None:
    intr = Intrinsics(400.0, 410.0, 319.5, 239.5, 640, 480, 'cam')
    for s in (0.5, 0.25, 2.0):
        back = intr.scaled(s, s).scaled(1 / s, 1 / s)
        assert back == intr, s
    # The image centre stays the image centre: ((W - 1) / 2 at every size).
    centre = Intrinsics(1.0, 1.0, (640 - 1) / 2, (480 - 1) / 2, 640, 480).scaled(0.5, 0.25)
    assert (centre.cx, centre.cy) == ((320 - 1) / 2, (120 - 1) / 2)


def test_scaled_rejects_bad_scales() -> None:
    base = Intrinsics(100.0, 200.0, 50.0, 40.0, 101, 81, 'cam')
    for sx, sy in ((0.0, 1.0), (1.0, 0.0), (1.0, -1.0), (math.inf, 1.0), (1.0, math.nan)):
        with pytest.raises(ValueError, match='scale must be > 0'):
            base.scaled(sx, sy)


# ------------------------------------------------------------------ float32 masks


def test_float32_bits_and_nan_outside() -> None:
    assert float32_bits(1.0) == 0x3F800000
    assert float32_bits(1e39) == FLOAT32_MAX_BITS  # clamped to the largest finite float32
    v = np.array([[0.5, 1.0, 2.0, 2.5, -1.0, np.inf, np.nan, 0.0]], np.float32)
    out = nan_outside(v, float32_bits(1.0), float32_bits(2.0))
    np.testing.assert_array_equal(np.isnan(out), [[True, False, False, True, True, True, True,
                                                   True]])
    assert out[0, 1] == 1.0 and out[0, 2] == 2.0 and not np.shares_memory(out, v)
    # The test array decides, the values are copied.
    test = np.array([[1.5, 0.1]], np.float32)
    np.testing.assert_array_equal(np.isnan(nan_outside(np.ones((1, 2), np.float32), 1,
                                                       float32_bits(1.0), test=test)),
                                  [[True, False]])
    assert np.isnan(nan_outside(v, float32_bits(2.0), float32_bits(1.0))).all()  # empty range


# ------------------------------------------------------------------ disparity -> depth


def _reference_depth(d: np.ndarray, f: float, t: float, min_d: float,
                     cap: float | None) -> np.ndarray:
    """The DisparityImage rule written the obvious way (masked divide)."""
    with np.errstate(invalid='ignore', divide='ignore', over='ignore'):
        valid = np.isfinite(d) & (d > 0)
        if math.isfinite(min_d):
            valid &= d >= np.float32(min_d)
        ref = np.full(d.shape, np.nan, np.float32)
        np.divide(np.float32(f * abs(t)), d, out=ref, where=valid)
        if cap is not None:
            ref[ref > cap] = np.nan
    return ref


def test_disparity_bit_pattern_conversion_equals_masked_reference() -> None:
    rng = np.random.default_rng(RNG_SEED)
    d = np.concatenate([rng.integers(0, 2**32, 1500, dtype=np.uint64).astype(np.uint32),
                        rng.uniform(-2, 90, 1500).astype(np.float32).view(np.uint32)]
                       ).view(np.float32).reshape(50, 60)
    for min_d in (0.0, -3.0, 2.5, math.nan, math.inf):
        for cap in (None, 10.0):
            z = disparity_to_depth(d, F_PX, -T_M, min_d, max_depth_m=cap)
            np.testing.assert_array_equal(z, _reference_depth(d, F_PX, -T_M, min_d, cap))


def test_disparity_at_min_disparity_is_valid_just_below_is_not() -> None:
    below = np.nextafter(np.float32(3), np.float32(0))
    above = np.nextafter(np.float32(3), np.float32(4))
    d = np.array([[3.0, below, above, 6.0]], np.float32)
    z = disparity_to_depth(d, F_PX, T_M, 3.0)
    np.testing.assert_array_equal(np.isnan(z), [[False, True, False, False]])
    assert z[0, 0] == np.float32(20.0) and z[0, 3] == np.float32(10.0)  # 500 * 0.12 / d
    # A fractional min_disparity (stereo_image_proc writes min_disparity - 1 into holes).
    d = np.array([[2.5, np.nextafter(np.float32(2.5), np.float32(0)), 1.5]], np.float32)
    np.testing.assert_array_equal(np.isnan(disparity_to_depth(d, F_PX, T_M, 2.5)),
                                  [[False, True, True]])


def test_disparity_non_positive_and_non_finite_are_invalid() -> None:
    d = np.array([[1e-30, 0.0, -0.0, -1e-30, -5.0, np.nan, np.inf, -np.inf]], np.float32)
    z = disparity_to_depth(d, F_PX, T_M, -1.0)  # min_disparity <= 0: only d > 0 counts
    np.testing.assert_array_equal(np.isnan(z), [[False] + [True] * 7])
    assert z[0, 0] == pytest.approx(6e31, rel=1e-6)  # a tiny positive d is valid: 60 / 1e-30
    # min_disparity not finite: ignored, only d > 0 counts.
    d = np.array([[0.5, 3.0, 60.0]], np.float32)
    for min_d in (math.nan, -math.inf, math.inf):
        assert not np.isnan(disparity_to_depth(d, F_PX, T_M, min_d)).any(), min_d


def test_disparity_negative_baseline_gives_the_same_depth() -> None:
    d = np.array([[60.0, 30.0, 0.0, 4.0]], np.float32)
    z = disparity_to_depth(d, F_PX, T_M, 3.0)
    np.testing.assert_array_equal(disparity_to_depth(d, F_PX, -T_M, 3.0), z)
    np.testing.assert_allclose(z[0, [0, 1, 3]], [1.0, 2.0, 15.0], rtol=1e-6)
    # f and T: tiny positive / negative values are valid.
    z = disparity_to_depth(np.array([[2.0]]), 1e-3, -1e-3)
    assert z[0, 0] == pytest.approx(5e-7)


def test_disparity_max_depth_keeps_exactly_the_cap() -> None:
    d = np.array([[3.0, 6.0, 60.0]], np.float32)  # 20 m, 10 m, 1 m
    z = disparity_to_depth(d, F_PX, T_M, max_depth_m=20.0)
    assert not np.isnan(z).any() and z[0, 0] == np.float32(20.0)
    z = disparity_to_depth(d, F_PX, T_M, max_depth_m=float(np.nextafter(np.float32(20),
                                                                         np.float32(0))))
    np.testing.assert_array_equal(np.isnan(z), [[True, False, False]])
    z = disparity_to_depth(d, F_PX, T_M, max_depth_m=10.0)
    np.testing.assert_array_equal(np.isnan(z), [[True, False, False]])
    assert np.isnan(disparity_to_depth(d, F_PX, T_M, max_depth_m=0.5)).all()
    assert not np.isnan(disparity_to_depth(d, F_PX, T_M, max_depth_m=1e39)).any()


@pytest.mark.parametrize('f, t, match', [
    (0.0, T_M, 'focal length f must be > 0, got 0.0'),
    (-5.0, T_M, 'focal length f must be > 0, got -5.0'),
    (math.nan, T_M, 'focal length f must be > 0, got nan'),
    (math.inf, T_M, 'focal length f must be > 0, got inf'),
    (F_PX, 0.0, 'baseline T must be non-zero, got 0.0'),
    (F_PX, -0.0, 'baseline T must be non-zero, got -0.0'),
    (F_PX, math.inf, 'baseline T must be non-zero, got inf'),
    (F_PX, math.nan, 'baseline T must be non-zero, got nan'),
])
def test_disparity_rejects_bad_f_and_t(f: float, t: float, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        disparity_to_depth(np.ones((2, 2), np.float32), f, t)


def test_disparity_rejects_bad_max_depth() -> None:
    for bad in (0.0, -1.0, math.inf, math.nan):
        with pytest.raises(ValueError, match='max_depth_m must be finite and > 0'):
            disparity_to_depth(np.ones((1, 2), np.float32), F_PX, T_M, max_depth_m=bad)


def test_disparity_result_is_owned_float32() -> None:
    for d in (np.full((3, 4), 6.0, np.float64), np.full((3, 4), 6, np.int32),
              np.full((3, 8), 6.0, np.float32)[:, ::2]):
        z = disparity_to_depth(d, F_PX, T_M)
        assert z.dtype == np.float32 and z.shape == (3, 4) and z.flags.c_contiguous
        assert z.flags.writeable and not np.shares_memory(z, d)
        np.testing.assert_array_equal(z, np.full((3, 4), 10.0, np.float32))
