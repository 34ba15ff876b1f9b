"""Tests of sdp_ros.messages.image_io: every encoding, padding, byte order, validation, writing."""
from __future__ import annotations

import math
import sys
import tracemalloc

from builtin_interfaces.msg import Time
import cv2
import numpy as np
import pytest
from rosbags.image import message_to_cvimage
from sensor_msgs.msg import Image
from std_msgs.msg import Header
from stereo_msgs.msg import DisparityImage
from support.encodings import RAW_ENCODINGS

from sdp_ros.algorithms.camera import disparity_to_depth
from sdp_ros.messages import image_io
from sdp_ros.messages.image_io import ENCODINGS, ImageConversionError

RNG_SEED = 1234


def header(frame_id: str = 'cam') -> Header:
    return Header(stamp=Time(sec=12, nanosec=345), frame_id=frame_id)


def make_image(arr: np.ndarray, encoding: str, pad: int = 0, big_endian: bool = False) -> Image:
    """Build an Image from ``arr`` with ``pad`` junk bytes per row and chosen byte order."""
    arr = np.asarray(arr)
    h, w = arr.shape[:2]
    dt = arr.dtype.newbyteorder('>' if big_endian else '<')
    rows = np.ascontiguousarray(arr, dtype=dt).reshape(h, -1).view(np.uint8)
    junk = np.full((h, pad), 0xAB, dtype=np.uint8)
    data = np.hstack([rows, junk]).tobytes()
    return Image(header=header(), height=h, width=w, encoding=encoding,
                 is_bigendian=int(big_endian), step=rows.shape[1] + pad, data=data)


def colour_image(h: int = 6, w: int = 8) -> np.ndarray:
    rng = np.random.default_rng(RNG_SEED)
    return rng.integers(0, 256, size=(h, w, 3), dtype=np.uint8)


# ------------------------------------------------------------------ colour encodings


@pytest.mark.parametrize('pad', [0, 5])
def test_bgr8_rgb8_rgba8_bgra8(pad: int) -> None:
    bgr = colour_image()
    rgb = bgr[:, :, ::-1]
    alpha = np.full(bgr.shape[:2] + (1,), 77, np.uint8)
    cases = {
        'bgr8': bgr,
        'rgb8': rgb,
        'bgra8': np.concatenate([bgr, alpha], axis=2),
        'rgba8': np.concatenate([rgb, alpha], axis=2),
    }
    for enc, arr in cases.items():
        out = image_io.image_to_bgr(make_image(arr, enc, pad=pad))
        assert out.shape == bgr.shape and out.dtype == np.uint8, enc
        np.testing.assert_array_equal(out, bgr, err_msg=enc)
        assert out.flags.c_contiguous and out.flags.writeable, enc


def test_bgr8_result_is_owned_not_a_view_of_the_message() -> None:
    bgr = colour_image()
    msg = make_image(bgr, 'bgr8')
    assert msg.data.typecode == 'B'  # rclpy's writable array.array
    out = image_io.image_to_bgr(msg)
    out[:] = 0
    np.testing.assert_array_equal(image_io.image_to_bgr(msg), bgr)


def test_mono8_replicated_and_mono16_scaled() -> None:
    grey = np.arange(48, dtype=np.uint8).reshape(6, 8) * 5
    out = image_io.image_to_bgr(make_image(grey, 'mono8', pad=3))
    for c in range(3):
        np.testing.assert_array_equal(out[:, :, c], grey)
    g16 = (np.arange(48, dtype=np.uint16).reshape(6, 8) * 1365).astype(np.uint16)
    out16 = image_io.image_to_bgr(make_image(g16, 'mono16', pad=2, big_endian=True))
    np.testing.assert_array_equal(out16[:, :, 1], (g16 >> 8).astype(np.uint8))
    np.testing.assert_array_equal(out16[:, :, 0], out16[:, :, 2])


def _mosaic(bgr: np.ndarray, pattern: str) -> np.ndarray:
    """ROS Bayer mosaic: ``pattern`` names the colours of the 2x2 block at the top-left."""
    index = {'r': 2, 'g': 1, 'b': 0}
    out = np.zeros(bgr.shape[:2], np.uint8)
    for k, ch in enumerate(pattern):
        dy, dx = divmod(k, 2)
        out[dy::2, dx::2] = bgr[dy::2, dx::2, index[ch]]
    return out


@pytest.mark.parametrize('pattern', ['rggb', 'bggr', 'gbrg', 'grbg'])
def test_bayer_round_trip_recovers_colour(pattern: str) -> None:
    # Smooth colour image (distinct R, G, B): bilinear demosaicking must reproduce it in the
    # interior. A wrong OpenCV code swaps R/B or samples G where R/B is, failing by >> 10.
    h, w = 32, 40
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    bgr = np.stack([40 + 2 * xx, 200 - 3 * yy, 90 + xx + yy], axis=2).astype(np.uint8)
    msg = make_image(_mosaic(bgr, pattern), f'bayer_{pattern}8', pad=4)
    out = image_io.image_to_bgr(msg)
    inner = (slice(2, -2), slice(2, -2))
    err = np.abs(out[inner].astype(int) - bgr[inner].astype(int))
    assert err.max() <= 3, (pattern, err.max())
    # And every wrong code is clearly wrong (the test discriminates).
    for other in ['rggb', 'bggr', 'gbrg', 'grbg']:
        if other != pattern:
            wrong = cv2.cvtColor(_mosaic(bgr, pattern), image_io.BAYER_TO_BGR[f'bayer_{other}8'])
            assert np.abs(wrong[inner].astype(int) - bgr[inner].astype(int)).max() > 20


def test_matches_rosbags_image_for_unpadded_messages() -> None:
    bgr = colour_image(10, 12)
    alpha = np.full((10, 12, 1), 255, np.uint8)
    for enc, arr in {'bgra8': np.concatenate([bgr, alpha], 2), 'rgb8': bgr[:, :, ::-1],
                     'bayer_rggb8': _mosaic(bgr, 'rggb')}.items():
        msg = make_image(arr, enc)
        ref = message_to_cvimage(msg, 'bgr8')
        np.testing.assert_array_equal(image_io.image_to_bgr(msg), ref, err_msg=enc)


def test_image_to_array_is_zero_copy_and_read_only() -> None:
    bgr = colour_image()
    alpha = np.zeros((6, 8, 1), np.uint8)
    msg = make_image(np.concatenate([bgr, alpha], 2), 'bgra8', pad=8)
    buf = msg.data  # rclpy keeps uint8[] as a writable array.array('B')
    view = image_io.image_to_array(msg)
    assert view.shape == (6, 8, 4)
    assert np.shares_memory(view, np.frombuffer(buf, np.uint8))
    assert not view.flags.writeable
    buf[0] = 201  # the view sees the message's bytes
    assert view[0, 0, 0] == 201


# ------------------------------------------------------------------ depth


@pytest.mark.parametrize('enc', ['16UC1', 'mono16'])
@pytest.mark.parametrize('big', [False, True])
def test_depth_millimetres(enc: str, big: bool) -> None:
    mm = np.array([[0, 1000, 1500], [65535, 250, 0]], dtype=np.uint16)
    d = image_io.image_to_depth_m(make_image(mm, enc, pad=2, big_endian=big))
    assert d.dtype == np.float32 and d.shape == (2, 3)
    assert np.isnan(d[0, 0]) and np.isnan(d[1, 2])
    np.testing.assert_allclose(d[0, 1:], [1.0, 1.5], rtol=1e-6)
    np.testing.assert_allclose(d[1, :2], [65.535, 0.25], rtol=1e-6)
    capped = image_io.image_to_depth_m(make_image(mm, enc, big_endian=big), max_depth_m=10.0)
    assert np.isnan(capped[1, 0]) and capped[0, 2] == pytest.approx(1.5)


@pytest.mark.parametrize('big', [False, True])
def test_depth_32fc1_invalid_values(big: bool) -> None:
    m = np.array([[1.25, np.nan, np.inf, -np.inf], [0.0, -2.0, 3.5, 7.0]], dtype=np.float32)
    d = image_io.image_to_depth_m(make_image(m, '32FC1', pad=4, big_endian=big))
    assert d.flags.writeable and d.dtype == np.float32
    np.testing.assert_array_equal(np.isnan(d), [[False, True, True, True],
                                                [True, True, False, False]])
    assert d[0, 0] == np.float32(1.25) and d[1, 3] == np.float32(7.0)
    d2 = image_io.image_to_depth_m(make_image(m, '32FC1', big_endian=big), max_depth_m=5.0)
    assert np.isnan(d2[1, 3]) and d2[1, 2] == np.float32(3.5)


def test_depth_rejects_colour_and_bad_cap() -> None:
    with pytest.raises(ImageConversionError, match='not a depth encoding'):
        image_io.image_to_depth_m(make_image(colour_image(), 'bgr8'))
    mm = np.ones((2, 2), np.uint16)
    with pytest.raises(ImageConversionError, match='max_depth_m'):
        image_io.image_to_depth_m(make_image(mm, '16UC1'), max_depth_m=0.0)
    with pytest.raises(ImageConversionError, match='depth, not colour'):
        image_io.image_to_bgr(make_image(mm, '16UC1'))


def make_disparity(d: np.ndarray, f: float = 500.0, t: float = 0.12,
                   min_d: float = 0.0) -> DisparityImage:
    return DisparityImage(header=header(), image=make_image(d.astype(np.float32), '32FC1', pad=4),
                          f=f, t=t, min_disparity=min_d, max_disparity=128.0, delta_d=1 / 16)


def test_disparity_to_depth_with_holes() -> None:
    d = np.array([[60.0, 30.0, 0.0, -1.0], [np.nan, np.inf, 4.0, 2.5]], dtype=np.float32)
    z = image_io.disparity_to_depth_m(make_disparity(d, min_d=3.0))
    assert z.dtype == np.float32 and z.shape == d.shape
    np.testing.assert_allclose(z[0, :2], [1.0, 2.0], rtol=1e-6)  # 500 * 0.12 / d
    assert z[1, 2] == pytest.approx(15.0)
    # 0, negative, NaN, Inf and below-min_disparity (2.5 < 3) are holes.
    np.testing.assert_array_equal(np.isnan(z), [[False, False, True, True],
                                                [True, True, False, True]])
    # A negative baseline (right-camera convention) gives the same depth.
    z_neg = image_io.disparity_to_depth_m(make_disparity(d, t=-0.12, min_d=3.0))
    np.testing.assert_array_equal(z_neg, z)
    z_cap = image_io.disparity_to_depth_m(make_disparity(d, min_d=3.0), max_depth_m=10.0)
    assert np.isnan(z_cap[1, 2]) and z_cap[0, 0] == pytest.approx(1.0)


def test_disparity_rejects_bad_geometry() -> None:
    d = np.ones((2, 2), np.float32)
    for f, t in [(0.0, 0.1), (-5.0, 0.1), (500.0, 0.0), (math.nan, 0.1), (500.0, math.inf)]:
        with pytest.raises(ImageConversionError):
            image_io.disparity_to_depth_m(make_disparity(d, f=f, t=t))
    msg = make_disparity(d)
    msg.image = make_image(np.ones((2, 2), np.uint16), '16UC1')
    with pytest.raises(ImageConversionError,
                       match="disparity image encoding must be 32FC1, got '16UC1'"):
        image_io.disparity_to_depth_m(msg)


# ------------------------------------------------------------------ validation


def test_truncated_data_rejected_with_sizes_in_message() -> None:
    msg = make_image(colour_image(), 'bgr8', pad=2)
    msg.data = bytes(msg.data)[:-1]
    with pytest.raises(ImageConversionError, match=r"'bgr8'.*expected 156 bytes.*got 155"):
        image_io.image_to_bgr(msg)


def test_trailing_bytes_beyond_step_times_height_are_ignored() -> None:
    bgr = colour_image()
    msg = make_image(bgr, 'bgr8')
    msg.data = bytes(msg.data) + b'\x00' * 7
    np.testing.assert_array_equal(image_io.image_to_bgr(msg), bgr)


def test_absurd_declared_size_rejected_without_allocating() -> None:
    # The declared size is checked by integer arithmetic before anything is allocated (a
    # property, not a timing: the traced peak stays far below the declared size).
    tracemalloc.start()
    try:
        msg = Image(height=10**9, width=10**9, encoding='bgra8', step=4 * 10**9,
                    data=b'0123456789')
        with pytest.raises(ImageConversionError, match='expected 4000000000000000000 bytes'):
            image_io.image_to_bgr(msg)
        msg = Image(height=2**31, width=2**31, encoding='32FC1', step=2**33, data=bytes(10))
        with pytest.raises(ImageConversionError, match='expected 18446744073709551616 bytes'):
            image_io.image_to_depth_m(msg)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 2**20, peak


def test_step_too_small_zero_size_and_unknown_encoding() -> None:
    msg = make_image(colour_image(), 'bgr8')
    msg.step = 8 * 3 - 1
    with pytest.raises(ImageConversionError, match='step 23 < width'):
        image_io.image_to_bgr(msg)
    empty = Image(height=0, width=8, encoding='bgr8', step=24, data=b'')
    with pytest.raises(ImageConversionError, match='zero size'):
        image_io.image_to_bgr(empty)
    with pytest.raises(ImageConversionError, match='unsupported encoding'):
        image_io.image_to_array(Image(height=1, width=1, encoding='yuv422', step=2, data=b'ab'))
    with pytest.raises(ImageConversionError, match='too small to demosaic'):
        image_io.image_to_bgr(make_image(np.zeros((1, 4), np.uint8), 'bayer_rggb8'))


def test_non_integer_sizes_rejected() -> None:
    class Fake:
        height, width, step, encoding, is_bigendian, data = 2, -1, 6, 'mono8', 0, bytes(12)
    with pytest.raises(ImageConversionError, match='width must be >= 0'):
        image_io.image_to_array(Fake())  # type: ignore[arg-type]
    Fake.width = 2.0  # type: ignore[assignment]
    with pytest.raises(ImageConversionError, match='width must be an integer'):
        image_io.image_to_array(Fake())  # type: ignore[arg-type]


# ------------------------------------------------------------------ writing


@pytest.mark.parametrize('enc', ['bgr8', 'rgb8', 'bgra8', 'rgba8'])
def test_bgr_to_image_round_trip(enc: str) -> None:
    bgr = colour_image()
    h = header()
    msg = image_io.bgr_to_image(bgr, h, encoding=enc)
    assert msg.encoding == enc and isinstance(msg.header, Header)
    assert msg.header == h and msg.header is not h  # copied, not restamped
    assert msg.step == 8 * (4 if enc.endswith('a8') else 3)
    assert len(msg.data) == msg.step * msg.height
    np.testing.assert_array_equal(image_io.image_to_bgr(msg), bgr)


def test_bgr_to_mono8_and_rejects_wrong_input() -> None:
    bgr = colour_image()
    msg = image_io.bgr_to_image(bgr, header(), encoding='mono8')
    np.testing.assert_array_equal(image_io.image_to_array(msg),
                                  cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY))
    with pytest.raises(ImageConversionError, match='uint8'):
        image_io.bgr_to_image(bgr.astype(np.float32), header())
    with pytest.raises(ImageConversionError, match='unsupported encoding'):
        image_io.bgr_to_image(bgr, header(), encoding='bayer_rggb8')


def test_mono_float_and_generic_writers_round_trip() -> None:
    g8 = np.arange(12, dtype=np.uint8).reshape(3, 4)
    np.testing.assert_array_equal(image_io.image_to_array(image_io.mono8_to_image(g8, None)), g8)
    g16 = (np.arange(12, dtype=np.uint16).reshape(3, 4) * 5000).astype(np.uint16)
    m16 = image_io.mono16_to_image(g16, header())
    assert m16.step == 8
    np.testing.assert_array_equal(image_io.image_to_array(m16), g16)
    depth = np.array([[1.5, np.nan], [0.25, 3.0]], dtype=np.float64)
    mf = image_io.float32_to_image(depth, header())
    assert mf.encoding == '32FC1' and mf.step == 8
    out = image_io.image_to_depth_m(mf)
    np.testing.assert_array_equal(np.isnan(out), np.isnan(depth))
    np.testing.assert_allclose(out[~np.isnan(out)], [1.5, 0.25, 3.0])
    # Big-endian input arrays are written in host order with matching is_bigendian.
    be = g16.astype('>u2')
    np.testing.assert_array_equal(
        image_io.image_to_array(image_io.array_to_image(be, '16UC1', None)), g16)
    with pytest.raises(ImageConversionError, match='expected dtype uint16'):
        image_io.mono16_to_image(g16.astype(np.int32), None)
    with pytest.raises(ImageConversionError, match='shape'):
        image_io.array_to_image(np.zeros((2, 2, 3), np.uint8), 'bgra8', None)
    with pytest.raises(ImageConversionError, match='zero-size'):
        image_io.mono8_to_image(np.zeros((0, 3), np.uint8), None)
    with pytest.raises(ImageConversionError, match='float'):
        image_io.float32_to_image(g16, None)


def test_writer_data_is_bytes_not_array_copy_semantics() -> None:
    g8 = np.arange(6, dtype=np.uint8).reshape(2, 3)
    msg = image_io.mono8_to_image(g8, None)
    g8[:] = 0  # the message does not alias the caller's array
    np.testing.assert_array_equal(image_io.image_to_array(msg).ravel(), np.arange(6))


# ------------------------------------------------------------------ 720p and the fast paths


def test_720p_bgra8_conversion() -> None:
    # ZED's default stream at its usual size (speed is the benchmark's business, not a test's).
    rng = np.random.default_rng(RNG_SEED)
    bgra = rng.integers(0, 256, size=(720, 1280, 4), dtype=np.uint8)
    out = image_io.image_to_bgr(make_image(bgra, 'bgra8'))
    np.testing.assert_array_equal(out, bgra[:, :, :3])
    assert out.flags.c_contiguous and out.flags.writeable


def _reference_depth(raw: np.ndarray, max_depth_m: float | None) -> np.ndarray:
    """The documented depth rules written the obvious way (masked assignment)."""
    if raw.dtype == np.uint16:
        d = raw.astype(np.float32)
        d[raw == 0] = np.nan
        d *= np.float32(0.001)
    else:
        d = np.array(raw, dtype=np.float32)
        with np.errstate(invalid='ignore'):
            d[~(d > 0) | ~np.isfinite(d)] = np.nan
    if max_depth_m is not None:
        with np.errstate(invalid='ignore', over='ignore'):
            d[d > np.float32(min(max_depth_m, np.finfo(np.float32).max))] = np.nan
    return d


@pytest.mark.parametrize('max_depth_m', [None, 5.5, 0.1, 1e-46, 1e39])
@pytest.mark.parametrize('big', [False, True])
def test_depth_bit_pattern_conversion_equals_masked_reference(max_depth_m: float | None,
                                                              big: bool) -> None:
    # Every kind of float32 bit pattern: random ones (NaNs with payloads, subnormals, negative
    # zero...), the special values and ordinary depths, padded rows.
    rng = np.random.default_rng(RNG_SEED)
    special = np.array([0, 0x80000000, 0x7F800000, 0xFF800000, 0x7FC00000, 0xFFC00000, 1,
                        0x7F7FFFFF, 0xFF7FFFFF, 0x3F800000], np.uint32)
    patterns = np.concatenate([rng.integers(0, 2**32, 2000, dtype=np.uint64).astype(np.uint32),
                               special, rng.uniform(-1, 30, 990).astype(np.float32)
                               .view(np.uint32)]).view(np.float32).reshape(60, 50)
    d = image_io.image_to_depth_m(make_image(patterns, '32FC1', pad=4, big_endian=big),
                                  max_depth_m=max_depth_m)
    assert d.flags.c_contiguous and d.flags.writeable and d.dtype == np.float32
    np.testing.assert_array_equal(d, _reference_depth(patterns, max_depth_m))
    mm = rng.integers(0, 65536, (60, 50), dtype=np.uint16)
    mm[rng.random(mm.shape) < 0.2] = 0
    d16 = image_io.image_to_depth_m(make_image(mm, '16UC1', pad=2, big_endian=big),
                                    max_depth_m=max_depth_m)
    np.testing.assert_array_equal(d16, _reference_depth(mm, max_depth_m))


def test_disparity_message_is_converted_by_the_camera_model() -> None:
    # The message's image, f, T and min_disparity go to camera.disparity_to_depth unchanged
    # (its rules: test/algorithms/test_camera.py).
    d = np.array([[60.0, 30.0, 3.0, 2.5, 0.0, -1.0], [np.nan, np.inf, 4.0, 1e-30, 90.0, 6.0]],
                 np.float32)
    for min_d in (0.0, -3.0, 2.5, 3.0, math.nan, math.inf):
        for cap in (None, 10.0):
            z = image_io.disparity_to_depth_m(make_disparity(d, f=400.0, t=-0.12, min_d=min_d),
                                              max_depth_m=cap)
            np.testing.assert_array_equal(
                z, disparity_to_depth(d, 400.0, -0.12, min_d, max_depth_m=cap))


def test_writers_give_the_message_of_the_public_constructor() -> None:
    from rclpy.serialization import deserialize_message, serialize_message
    bgr = colour_image(7, 9)
    depth = np.random.default_rng(RNG_SEED).uniform(0.5, 9.0, (7, 9)).astype(np.float32)
    for msg, arr, enc in [(image_io.bgr_to_image(bgr, header()), bgr, 'bgr8'),
                          (image_io.float32_to_image(depth, header()), depth, '32FC1'),
                          (image_io.bgr_to_image(bgr[1:6, 2:8], header()), bgr[1:6, 2:8],
                           'bgr8')]:
        h, w = arr.shape[:2]
        public = Image(header=header(), height=h, width=w, encoding=enc, is_bigendian=0,
                       step=arr.strides[1] * w, data=np.ascontiguousarray(arr).tobytes())
        assert msg == public and type(msg.data) is type(public.data)
        assert deserialize_message(serialize_message(msg), Image) == public


def test_accepts_rosbags_messages_with_ndarray_data() -> None:
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    RbImage = store.types['sensor_msgs/msg/Image']
    RbHeader = store.types['std_msgs/msg/Header']
    RbTime = store.types['builtin_interfaces/msg/Time']
    bgr = colour_image()
    padded = np.zeros((6, 8 * 3 + 4), np.uint8)
    padded[:, :24] = bgr.reshape(6, 24)
    msg = RbImage(header=RbHeader(stamp=RbTime(sec=1, nanosec=2), frame_id='cam'), height=6,
                  width=8, encoding='bgr8', is_bigendian=0, step=28, data=padded.ravel())
    np.testing.assert_array_equal(image_io.image_to_bgr(msg), bgr)


# ------------------------------------------------------------------ every encoding, value by value
# RAW_ENCODINGS (test/support/encodings.py) is written from sensor_msgs' image_encodings, apart
# from image_io.ENCODINGS, so dropping an encoding from the converter fails here.

H_S, W_S = 3, 5


def sample(encoding: str) -> np.ndarray:
    """Distinct values for every pixel and channel (both bytes of a uint16 vary; a 0 in the
    first pixel for the depth encodings)."""
    base, ch, _ = RAW_ENCODINGS[encoding]
    n = H_S * W_S * ch
    shape = (H_S, W_S) if ch == 1 else (H_S, W_S, ch)
    k = np.arange(n)
    if base == 'u1':
        vals = (k * 37 + 11) % 256
    elif base == 'u2':
        vals = (k * 4099 + 258) % 65536
        vals[0] = 0
    else:
        vals = k * 0.375 + 0.25
        vals[0] = 0.0
    return vals.reshape(shape).astype(np.dtype(base))


def expected_bgr(encoding: str, arr: np.ndarray) -> np.ndarray | None:
    """What image_to_bgr must return for ``arr`` (None: refused as depth)."""
    kind = RAW_ENCODINGS[encoding][2]
    if kind == 'bgr':
        return arr
    if kind == 'rgb':
        return arr[:, :, ::-1]
    if kind == 'bgra':
        return arr[:, :, :3]
    if kind == 'rgba':
        return arr[:, :, [2, 1, 0]]
    if kind == 'mono':
        return np.repeat(arr[:, :, None], 3, axis=2)
    if kind == 'mono16':
        return np.repeat((arr // 256).astype(np.uint8)[:, :, None], 3, axis=2)
    return None


def test_converter_table_is_the_reference_table() -> None:
    assert ENCODINGS == {e: (d, c) for e, (d, c, _) in RAW_ENCODINGS.items()}


@pytest.mark.parametrize('big', [False, True])
@pytest.mark.parametrize('encoding', sorted(RAW_ENCODINGS))
def test_every_encoding_decodes_value_by_value(encoding: str, big: bool) -> None:
    base, ch, kind = RAW_ENCODINGS[encoding]
    arr = sample(encoding)
    msg = make_image(arr, encoding, pad=3, big_endian=big)
    raw = image_io.image_to_array(msg)
    assert raw.dtype == np.dtype(base) and raw.dtype.isnative
    np.testing.assert_array_equal(raw, arr)
    if kind.startswith('bayer'):
        return  # demosaicking: test_bayer_constant_colour_is_exact and the round trip
    want = expected_bgr(encoding, arr)
    if want is None:
        with pytest.raises(ImageConversionError, match='is depth, not colour'):
            image_io.image_to_bgr(msg)
    else:
        got = image_io.image_to_bgr(msg)
        assert got.dtype == np.uint8 and got.flags.c_contiguous and got.flags.writeable
        np.testing.assert_array_equal(got, want, err_msg=encoding)
    if kind in ('mono16', 'depth_mm', 'depth_m'):
        depth = image_io.image_to_depth_m(msg)
        scale = 1.0 if kind == 'depth_m' else 0.001
        want_d = np.where(arr > 0, arr.astype(np.float64) * scale, np.nan)
        assert depth.dtype == np.float32
        np.testing.assert_allclose(depth, want_d, rtol=1e-6, equal_nan=True)
        assert np.isnan(depth[0, 0])  # the 0 sample is invalid
    else:
        with pytest.raises(ImageConversionError, match='is not a depth encoding'):
            image_io.image_to_depth_m(msg)


def test_8uc4_colour_is_decoded_as_bgra() -> None:
    # OpenCV-style 4-channel 8-bit images are BGRA (as cv_bridge reads them).
    bgra = np.array([[[10, 20, 30, 255], [40, 50, 60, 0]]], np.uint8)
    out = image_io.image_to_bgr(make_image(bgra, '8UC4', pad=2))
    np.testing.assert_array_equal(out, [[[10, 20, 30], [40, 50, 60]]])
    np.testing.assert_array_equal(image_io.image_to_bgr(make_image(bgra[..., :3], '8UC3')),
                                  [[[10, 20, 30], [40, 50, 60]]])
    np.testing.assert_array_equal(image_io.image_to_bgr(make_image(bgra[..., 0], '8UC1')),
                                  [[[10, 10, 10], [40, 40, 40]]])


@pytest.mark.parametrize('pattern', ['rggb', 'bggr', 'gbrg', 'grbg'])
def test_bayer_constant_colour_is_exact(pattern: str) -> None:
    # Bilinear demosaicking of a constant colour is that colour at every pixel, border
    # included: a wrong pattern swaps or mixes channels.
    bgr = np.empty((6, 8, 3), np.uint8)
    bgr[:] = (20, 140, 230)
    out = image_io.image_to_bgr(make_image(_mosaic(bgr, pattern), f'bayer_{pattern}8', pad=1))
    np.testing.assert_array_equal(out, bgr)
    two = image_io.image_to_bgr(make_image(_mosaic(bgr[:2, :2], pattern), f'bayer_{pattern}8'))
    assert two.shape == (2, 2, 3)  # 2x2 is the smallest mosaic
    for h, w in ((1, 2), (2, 1)):
        with pytest.raises(ImageConversionError, match=f'{w}x{h} is too small to demosaic'):
            image_io.image_to_bgr(make_image(np.zeros((h, w), np.uint8), f'bayer_{pattern}8'))


@pytest.mark.parametrize('encoding', sorted(RAW_ENCODINGS))
def test_every_encoding_encodes_value_by_value(encoding: str) -> None:
    base, ch, _ = RAW_ENCODINGS[encoding]
    arr = sample(encoding)
    h = header()
    msg = image_io.array_to_image(arr, encoding, h)
    itemsize = np.dtype(base).itemsize
    assert (msg.encoding, msg.height, msg.width) == (encoding, H_S, W_S)
    assert msg.step == W_S * itemsize * ch
    assert msg.is_bigendian == int(sys.byteorder == 'big')
    assert msg.header == h and msg.header is not h
    order = '>' if sys.byteorder == 'big' else '<'
    assert bytes(msg.data) == arr.astype(np.dtype(base).newbyteorder(order)).tobytes()
    np.testing.assert_array_equal(image_io.image_to_array(msg), arr)
    # Same values from the other byte order, a (H, W, 1) array for one channel.
    swapped = arr.astype(np.dtype(base).newbyteorder('>' if order == '<' else '<'))
    assert bytes(image_io.array_to_image(swapped, encoding, None).data) == bytes(msg.data)
    if ch == 1:
        assert bytes(image_io.array_to_image(arr[:, :, None], encoding, None).data) == \
            bytes(msg.data)
    # Wrong dtype or channel count is refused, naming what was expected.
    other = np.float32 if base != 'f4' else np.uint8
    with pytest.raises(ImageConversionError, match=f'expected dtype {np.dtype(base)}'):
        image_io.array_to_image(arr.astype(other), encoding, None)
    wrong = np.zeros((H_S, W_S, ch + 1), np.dtype(base))
    want = r'\(H, W\)' if ch == 1 else rf'\(H, W, {ch}\)'
    with pytest.raises(ImageConversionError, match=f'{encoding!r}: expected array of shape '
                       rf'{want}, got \({H_S}, {W_S}, {ch + 1}\)'):
        image_io.array_to_image(wrong, encoding, None)


def test_bgr_to_image_value_by_value() -> None:
    bgr = np.array([[[255, 0, 0], [0, 255, 0], [0, 0, 255], [10, 100, 200]]], np.uint8)
    data = {enc: np.frombuffer(bytes(image_io.bgr_to_image(bgr, None, enc).data), np.uint8)
            for enc in ('bgr8', 'rgb8', 'bgra8', 'rgba8', 'mono8')}
    np.testing.assert_array_equal(data['bgr8'], bgr.ravel())
    np.testing.assert_array_equal(data['rgb8'], bgr[..., ::-1].ravel())
    alpha = np.full((1, 4, 1), 255, np.uint8)
    np.testing.assert_array_equal(data['bgra8'], np.concatenate([bgr, alpha], 2).ravel())
    np.testing.assert_array_equal(data['rgba8'],
                                  np.concatenate([bgr[..., ::-1], alpha], 2).ravel())
    # BT.601 luma Y = 0.299 R + 0.587 G + 0.114 B (OpenCV rounds its fixed point to +-1).
    y = bgr[0] @ np.array([0.114, 0.587, 0.299])
    np.testing.assert_allclose(data['mono8'], y, atol=1)
    assert data['mono8'].tolist()[:3] == [29, 150, 76]
    with pytest.raises(ImageConversionError, match=r'expected \(H, W, 3\) uint8'):
        image_io.bgr_to_image(bgr[..., :2], None)
    with pytest.raises(ImageConversionError, match='zero-size'):
        image_io.bgr_to_image(np.zeros((0, 4, 3), np.uint8), None, 'rgb8')


def test_array_to_image_rejects_unknown_encoding_and_zero_size() -> None:
    with pytest.raises(ImageConversionError, match="unsupported encoding 'yuv422'"):
        image_io.array_to_image(np.zeros((2, 2), np.uint8), 'yuv422', None)
    with pytest.raises(ImageConversionError, match=r"'mono8': zero-size array \(2, 0\)"):
        image_io.array_to_image(np.zeros((2, 0), np.uint8), 'mono8', None)
    with pytest.raises(ImageConversionError, match='expected dtype uint8, got int8'):
        image_io.array_to_image(np.zeros((2, 2), np.int8), 'mono8', None)


# ------------------------------------------------------------------ thresholds


def test_depth_validity_boundaries() -> None:
    tiny = np.float32(1e-30)
    m = np.array([[tiny, 0.0, -0.0, -tiny], [2.0, np.nextafter(np.float32(2), np.float32(3)),
                                            np.float32(3.0), np.float32(1.0)]], np.float32)
    d = image_io.image_to_depth_m(make_image(m, '32FC1'), max_depth_m=2.0)
    np.testing.assert_array_equal(np.isnan(d), [[False, True, True, True],
                                                [False, True, True, False]])
    assert d[0, 0] == tiny and d[1, 0] == 2.0  # exactly max_depth_m is kept
    mm = np.array([[0, 1, 2000, 2001]], np.uint16)
    d16 = image_io.image_to_depth_m(make_image(mm, '16UC1'), max_depth_m=2.0)
    np.testing.assert_array_equal(np.isnan(d16), [[True, False, False, True]])
    assert d16[0, 1] == np.float32(0.001)
    for bad in (0.0, -1.0, math.inf, math.nan):
        with pytest.raises(ImageConversionError, match='max_depth_m must be finite and > 0'):
            image_io.image_to_depth_m(make_image(mm, '16UC1'), max_depth_m=bad)
        with pytest.raises(ImageConversionError, match='max_depth_m must be finite and > 0'):
            image_io.disparity_to_depth_m(make_disparity(np.ones((1, 2))), max_depth_m=bad)
    assert np.isnan(image_io.image_to_depth_m(make_image(mm, '16UC1'), max_depth_m=1e-9)).all()


def test_disparity_errors_are_image_conversion_errors() -> None:
    d = np.ones((1, 2), np.float32)
    with pytest.raises(ImageConversionError, match='focal length f must be > 0, got 0.0'):
        image_io.disparity_to_depth_m(make_disparity(d, f=0.0))
    with pytest.raises(ImageConversionError, match='baseline T must be non-zero, got 0.0'):
        image_io.disparity_to_depth_m(make_disparity(d, t=0.0))

def test_geometry_boundaries() -> None:
    arr = np.arange(12, dtype=np.uint8).reshape(2, 6)
    msg = make_image(arr, 'mono8')
    msg.step = 6  # exactly a row
    np.testing.assert_array_equal(image_io.image_to_array(msg), arr)
    msg.step = 5
    with pytest.raises(ImageConversionError, match=r"'mono8' image 6x2: step 5 < width \* 1 "
                       r'bytes per pixel = 6'):
        image_io.image_to_array(msg)
    msg.step = 6
    msg.data = bytes(arr.tobytes())[:11]
    with pytest.raises(ImageConversionError, match='expected 12 bytes of data, got 11'):
        image_io.image_to_array(msg)
    one = Image(height=1, width=1, encoding='32FC1', step=4, data=np.float32(2.5).tobytes())
    assert image_io.image_to_array(one).tolist() == [[2.5]]
    for h, w in ((0, 1), (1, 0)):
        with pytest.raises(ImageConversionError, match=f'zero size {w}x{h}'):
            image_io.image_to_array(Image(height=h, width=w, encoding='mono8', step=1,
                                          data=b'\0'))
    for name in ('height', 'width', 'step'):
        fields = {'height': 1, 'width': 1, 'step': 1, 'encoding': 'mono8', 'is_bigendian': 0,
                  'data': b'\0'}
        fields[name] = True
        with pytest.raises(ImageConversionError, match=f"'mono8' image: {name} must be an "
                           'integer, got bool'):
            image_io.image_to_array(type('Fake', (), fields)())  # type: ignore[arg-type]
        fields[name] = -1
        with pytest.raises(ImageConversionError, match=f'{name} must be >= 0, got -1'):
            image_io.image_to_array(type('Fake', (), fields)())  # type: ignore[arg-type]
    # numpy integers are integers.
    fake = type('Fake', (), {'height': np.uint32(1), 'width': np.int64(2), 'step': np.uint32(2),
                             'encoding': 'mono8', 'is_bigendian': 0, 'data': b'ab'})()
    assert image_io.image_to_array(fake).tolist() == [[97, 98]]  # type: ignore[arg-type]


def test_data_buffer_kinds() -> None:
    arr = np.arange(6, dtype=np.uint8).reshape(2, 3)
    base = {'height': 2, 'width': 3, 'step': 3, 'encoding': 'mono8', 'is_bigendian': 0}
    for data in (arr.tobytes(), bytearray(arr.tobytes()), memoryview(arr.tobytes()),
                 arr.ravel(), list(range(6)), tuple(range(6))):
        fake = type('Fake', (), {**base, 'data': data})()
        np.testing.assert_array_equal(image_io.image_to_array(fake), arr)  # type: ignore
    for data, msg in ((arr.astype(np.uint16).ravel(), 'data array must be 1-D uint8, got '
                       'uint16'), (arr, r'data array must be 1-D uint8, got uint8 \(2, 3\)'),
                      (12, 'data of type int is not a byte buffer')):
        msg = "'mono8' image: " + msg
        fake = type('Fake', (), {**base, 'data': data})()
        with pytest.raises(ImageConversionError, match=msg):
            image_io.image_to_array(fake)  # type: ignore[arg-type]


def test_copy_header_is_independent() -> None:
    h = header('cam')
    c = image_io.copy_header(h)
    assert c == h and c is not h and c.stamp is not h.stamp
    h.stamp.sec = 99
    h.frame_id = 'other'
    assert (c.stamp.sec, c.stamp.nanosec, c.frame_id) == (12, 345, 'cam')
    assert image_io.copy_header(None) == Header()


def test_float32_to_image_casts_floats_only() -> None:
    for dt in (np.float16, np.float32, np.float64):
        msg = image_io.float32_to_image(np.array([[0.5, np.nan]], dt), None)
        assert msg.encoding == '32FC1'
        out = image_io.image_to_array(msg)
        assert out.dtype == np.float32 and out[0, 0] == 0.5 and np.isnan(out[0, 1])
    with pytest.raises(ImageConversionError, match='float32_to_image: expected a float array, '
                       'got int32'):
        image_io.float32_to_image(np.zeros((1, 1), np.int32), None)


def test_one_byte_encodings_ignore_is_bigendian_and_stay_zero_copy() -> None:
    # Byte order only matters for multi-byte channels: a bgr8 / mono8 message flagged
    # big-endian is the same bytes, still a view of the message (no swap copy).
    bgr = colour_image()
    for arr, enc in ((bgr, 'bgr8'), (bgr[:, :, 0], 'mono8')):
        msg = make_image(arr, enc, big_endian=True)
        view = image_io.image_to_array(msg)
        assert np.shares_memory(view, np.frombuffer(msg.data, np.uint8)), enc
        np.testing.assert_array_equal(view, arr)


def test_error_messages_list_the_supported_encodings() -> None:
    with pytest.raises(ImageConversionError, match=r"unsupported encoding 'nv12' \(supported: "
                       'rgb8, bgr8, rgba8, bgra8, mono8, mono16, bayer_rggb8'):
        image_io.image_to_array(Image(height=1, width=1, encoding='nv12', step=1, data=b'a'))
    with pytest.raises(ImageConversionError, match=r"unsupported encoding 'bayer_rggb8' \(use "
                       r'bgr8, rgb8, bgra8, rgba8, mono8\)'):
        image_io.bgr_to_image(colour_image(), None, 'bayer_rggb8')


def test_typed_writers_copy_the_header() -> None:
    h = header('cam_optical')
    for msg in (image_io.mono8_to_image(np.zeros((2, 2), np.uint8), h),
                image_io.mono16_to_image(np.zeros((2, 2), np.uint16), h),
                image_io.float32_to_image(np.zeros((2, 2), np.float32), h),
                image_io.bgr_to_image(colour_image(), h, 'rgba8')):
        assert msg.header == h and msg.header is not h
