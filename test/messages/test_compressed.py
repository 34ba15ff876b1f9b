"""The compressed transports against byte layouts built here from the documented formats.

compressed_image_transport: format ``"<raw>; <jpeg|png> compressed <target>"`` + a JPEG/PNG
file. compressed_depth_image_transport: format ``"<raw>; compressedDepth [png]"`` + the 12-byte
ConfigHeader (int32 format = INV_DEPTH 0, float32 A, float32 B; little-endian) + a 16-bit grey
PNG (16UC1 millimetres, or 32FC1 as ``v = A / z + B`` with ``A = q (q + 1)``,
``B = 1 - A / z_max``). The messages are built by hand (struct + cv2.imencode), not with the
module's encoders, so the decoders are checked against the format rather than against
themselves; the encoders are then checked against the same hand-built layouts.
"""
from __future__ import annotations

import struct

import cv2
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
import numpy as np
import pytest
from sensor_msgs.msg import CompressedImage

from sdp_ros.messages import compressed
from sdp_ros.messages.image_io import ImageConversionError

A_DEFAULT = 100.0 * 101.0          # depth_quantization 100
B_DEFAULT = 1.0 - A_DEFAULT / 10.0  # depth_max 10 m


def smooth_bgr(h: int = 48, w: int = 64) -> np.ndarray:
    """A smooth colour image (JPEG is near-lossless on it)."""
    y, x = np.mgrid[0:h, 0:w]
    return np.stack([x * 255 // (w - 1), y * 255 // (h - 1), (x + y) * 255 // (w + h - 2)],
                    axis=2).astype(np.uint8)


def png(arr: np.ndarray) -> bytes:
    ok, buf = cv2.imencode('.png', arr)
    assert ok
    return buf.tobytes()


def jpeg(arr: np.ndarray, quality: int = 95) -> bytes:
    ok, buf = cv2.imencode('.jpg', arr, [cv2.IMWRITE_JPEG_QUALITY, quality])
    assert ok
    return buf.tobytes()


def msg(fmt: str, data: bytes) -> CompressedImage:
    return CompressedImage(format=fmt, data=data)


def config_header(fmt: int = 0, a: float = 0.0, b: float = 0.0) -> bytes:
    """compressed_depth_image_transport's ConfigHeader, written field by field."""
    return struct.pack('<i', fmt) + struct.pack('<f', a) + struct.pack('<f', b)


# ------------------------------------------------------------------ compressed (colour)


def test_png_colour_lossless_for_every_publisher_format() -> None:
    bgr = smooth_bgr()
    rgb = np.ascontiguousarray(bgr[:, :, ::-1])
    cases = {
        'bgr8; png compressed bgr8': png(bgr),
        'rgb8; png compressed bgr8': png(bgr),   # image_transport converts colour to bgr8
        'rgb8; png compressed rgb8': png(rgb),   # pixels stored in RGB order
        'bgra8; png compressed bgr8': png(bgr),
        'png': png(bgr),                         # old publisher: no ';'
        'bgr16; png compressed bgr16': png(bgr.astype(np.uint16) << 8),
        'bgra8; png compressed bgra8': png(np.dstack([bgr, np.full(bgr.shape[:2], 9, np.uint8)])),
    }
    for fmt, data in cases.items():
        out = compressed.compressed_to_bgr(msg(fmt, data))
        assert out.shape == bgr.shape and out.dtype == np.uint8, fmt
        assert out.flags.writeable and out.flags.c_contiguous, fmt
        np.testing.assert_array_equal(out, bgr, err_msg=fmt)


def test_png_grey_and_bayer() -> None:
    grey = smooth_bgr()[:, :, 0]
    out = compressed.compressed_to_bgr(msg('mono8; png compressed ', png(grey)))
    for c in range(3):
        np.testing.assert_array_equal(out[:, :, c], grey)
    out16 = compressed.compressed_to_bgr(msg('mono16; png compressed ',
                                             png(grey.astype(np.uint16) * 257)))
    np.testing.assert_array_equal(out16[:, :, 1], grey)
    # a Bayer topic is compressed as its 1-channel mosaic; the raw encoding says to demosaic
    bgr = smooth_bgr()
    mosaic = np.zeros(bgr.shape[:2], np.uint8)
    mosaic[0::2, 0::2] = bgr[0::2, 0::2, 2]  # R
    mosaic[0::2, 1::2] = bgr[0::2, 1::2, 1]  # G
    mosaic[1::2, 0::2] = bgr[1::2, 0::2, 1]  # G
    mosaic[1::2, 1::2] = bgr[1::2, 1::2, 0]  # B
    out = compressed.compressed_to_bgr(msg('bayer_rggb8; png compressed ', png(mosaic)))
    inner = (slice(2, -2), slice(2, -2))
    assert np.abs(out[inner].astype(int) - bgr[inner]).mean() < 3.0


def test_jpeg_colour_within_codec_loss() -> None:
    bgr = smooth_bgr()
    for fmt in ('bgr8; jpeg compressed bgr8', 'rgb8; jpeg compressed bgr8', 'jpeg'):
        out = compressed.compressed_to_bgr(msg(fmt, jpeg(bgr)))
        assert out.shape == bgr.shape
        assert np.abs(out.astype(int) - bgr).mean() < 2.0, fmt
    # trailing zero padding after the end-of-image marker is tolerated
    out = compressed.compressed_to_bgr(msg('bgr8; jpeg compressed bgr8', jpeg(bgr) + b'\0' * 3))
    assert out.shape == bgr.shape


def test_encode_compressed_matches_the_publisher_layout() -> None:
    bgr = smooth_bgr()
    fmt, data = compressed.encode_compressed(bgr, 'png', source_encoding='rgb8')
    assert fmt == 'rgb8; png compressed bgr8'
    np.testing.assert_array_equal(cv2.imdecode(np.frombuffer(data, np.uint8),
                                               cv2.IMREAD_UNCHANGED), bgr)
    fmt, data = compressed.encode_compressed(bgr, 'jpeg', jpeg_quality=80)
    assert fmt == 'bgr8; jpeg compressed bgr8' and data[:2] == b'\xff\xd8'
    fmt, data = compressed.encode_compressed(bgr, 'jpeg', source_encoding='mono8')
    assert fmt == 'mono8; jpeg compressed '
    assert cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED).ndim == 2
    m = compressed.bgr_to_compressed(bgr, None, 'png')
    np.testing.assert_array_equal(compressed.compressed_to_bgr(m), bgr)
    with pytest.raises(ImageConversionError):
        compressed.encode_compressed(bgr, 'tiff')
    with pytest.raises(ImageConversionError):
        compressed.encode_compressed(bgr[:, :, 0], 'png')


@pytest.mark.parametrize('fmt, data, words', [
    ('bgr8; jpeg compressed bgr8', b'', 'empty'),
    ('bgr8; jpeg compressed bgr8', b'\x00\x01garbage' * 10, 'neither JPEG nor PNG'),
    ('bgr8; png compressed bgr8', jpeg(smooth_bgr()), 'says png but the data is jpeg'),
    ('bgr8; jpeg compressed bgr8', jpeg(smooth_bgr())[:-200], 'truncated JPEG'),
    ('bgr8; png compressed bgr8', png(smooth_bgr())[:-40], 'truncated PNG'),
    ('bgr8; png compressed bgr8', png(smooth_bgr())[:20], 'truncated PNG'),
    ('16UC1; compressedDepth png', b'\0' * 40, 'compressedDepth'),
])
def test_bad_colour_payloads_raise_the_typed_error(fmt: str, data: bytes, words: str) -> None:
    with pytest.raises(ImageConversionError, match=words):
        compressed.compressed_to_bgr(msg(fmt, data))


def test_corrupt_png_body_and_absurd_size_rejected() -> None:
    data = bytearray(png(smooth_bgr()))
    data[60:120] = b'\x55' * 60  # inside IDAT: zlib / CRC error
    with pytest.raises(ImageConversionError, match='cannot decode'):
        compressed.compressed_to_bgr(msg('bgr8; png compressed bgr8', bytes(data)))
    huge = bytearray(png(smooth_bgr()))
    huge[16:24] = struct.pack('>II', 100_000, 100_000)  # IHDR width, height
    with pytest.raises(ImageConversionError, match='declares 100000x100000'):
        compressed.compressed_to_bgr(msg('bgr8; png compressed bgr8', bytes(huge)))


# ------------------------------------------------------------------ compressedDepth


def depth_mm() -> np.ndarray:
    rng = np.random.default_rng(5)
    mm = rng.integers(300, 9000, size=(30, 40)).astype(np.uint16)
    mm[:3, :3] = 0  # invalid
    return mm


def test_compressed_depth_16uc1_exact() -> None:
    mm = depth_mm()
    # the encoder leaves depthParam uninitialised for 16-bit depth: garbage must be ignored
    data = config_header(0, float('nan'), -3.5e30) + png(mm)
    for fmt in ('16UC1; compressedDepth png', '16UC1; compressedDepth', 'mono16; compressedDepth'):
        z = compressed.compressed_depth_to_depth_m(msg(fmt, data))
        assert z.dtype == np.float32 and z.shape == mm.shape
        assert np.isnan(z[:3, :3]).all()
        np.testing.assert_allclose(z[mm > 0], mm[mm > 0] * np.float32(0.001), rtol=1e-6)
    capped = compressed.compressed_depth_to_depth_m(msg('16UC1; compressedDepth png', data),
                                                    max_depth_m=5.0)
    assert np.isnan(capped[mm > 5000]).all()


def test_compressed_depth_32fc1_inverse_depth() -> None:
    z_true = np.linspace(0.4, 12.0, 30 * 40, dtype=np.float32).reshape(30, 40)
    z_true[0, :5] = np.nan
    # quantise exactly as the documented encoder does: v = A / z + B for z < z_max, else 0
    a, b = np.float32(A_DEFAULT), np.float32(B_DEFAULT)
    with np.errstate(invalid='ignore'):
        valid = z_true < 10.0
    codes = np.zeros(z_true.shape, np.uint16)
    codes[valid] = (a / z_true[valid] + b).astype(np.uint16)
    data = config_header(0, float(a), float(b)) + png(codes)
    z = compressed.compressed_depth_to_depth_m(msg('32FC1; compressedDepth png', data))
    assert np.isnan(z[~valid]).all()
    np.testing.assert_allclose(z[valid], a / (codes[valid].astype(np.float32) - b), rtol=1e-6)
    # quantisation error: one code step is dz = z^2 / A
    err = np.abs(z[valid] - z_true[valid])
    assert (err <= z_true[valid] ** 2 / A_DEFAULT * 1.01 + 1e-6).all()
    # the encoder writes the same bytes
    fmt, enc = compressed.encode_compressed_depth(z_true, '32FC1')
    assert fmt == '32FC1; compressedDepth png'
    assert enc[:12] == config_header(0, float(a), float(b))
    np.testing.assert_array_equal(
        cv2.imdecode(np.frombuffer(enc[12:], np.uint8), cv2.IMREAD_UNCHANGED), codes)


def test_encode_compressed_depth_16uc1_layout() -> None:
    mm = depth_mm()
    fmt, data = compressed.encode_compressed_depth(mm, '16UC1')
    assert fmt == '16UC1; compressedDepth png'
    assert struct.unpack('<i', data[:4]) == (0,)
    np.testing.assert_array_equal(
        cv2.imdecode(np.frombuffer(data[12:], np.uint8), cv2.IMREAD_UNCHANGED), mm)
    m = compressed.depth_to_compressed_depth(mm, None)
    z = compressed.compressed_depth_to_depth_m(m)
    np.testing.assert_allclose(z[mm > 0], mm[mm > 0] * np.float32(0.001), rtol=1e-6)
    with pytest.raises(ImageConversionError):
        compressed.encode_compressed_depth(mm.astype(np.float32), '16UC1')
    with pytest.raises(ImageConversionError):
        compressed.encode_compressed_depth(mm, 'bgr8')


@pytest.mark.parametrize('fmt, data, words', [
    ('16UC1; compressedDepth png', config_header(7) + png(depth_mm()), 'corrupt ConfigHeader'),
    ('32FC1; compressedDepth png', config_header(0, float('nan'), 1.0) + png(depth_mm()),
     'corrupt ConfigHeader for 32FC1'),
    ('32FC1; compressedDepth png', config_header(0, -5.0, 1.0) + png(depth_mm()),
     'corrupt ConfigHeader for 32FC1'),
    ('16UC1; compressedDepth png', png(depth_mm()), 'without the 12-byte ConfigHeader'),
    ('16UC1; compressedDepth png', config_header(0)[:9], 'shorter than the 12-byte'),
    ('16UC1; compressedDepth png', config_header(0) + png(depth_mm())[:-30], 'truncated PNG'),
    ('16UC1; compressedDepth png', config_header(0) + png(depth_mm())[:25], 'truncated PNG'),
    ('16UC1; compressedDepth png', config_header(0) + b'\x10' * 64, 'not a PNG'),
    ('16UC1; compressedDepth png', config_header(0) + png(depth_mm().astype(np.uint8)),
     'expected 16-bit grey'),
    ('16UC1; compressedDepth zstd', config_header(0) + b'\0' * 64, "codec 'zstd'"),
    ('bgr8; compressedDepth png', config_header(0) + png(depth_mm()), 'not a depth encoding'),
    ('16UC1; png compressed mono16', config_header(0) + png(depth_mm()),
     'not a compressedDepth format'),
    ('16UC1; compressedDepth png', b'', 'empty'),
])
def test_bad_depth_payloads_raise_the_typed_error(fmt: str, data: bytes, words: str) -> None:
    with pytest.raises(ImageConversionError, match=words):
        compressed.compressed_depth_to_depth_m(msg(fmt, data))


def test_decoders_accept_rosbags_messages() -> None:
    from sdp_ros.data.bag_messages import TYPESTORE
    cls = TYPESTORE.types['sensor_msgs/msg/CompressedImage']
    hdr = TYPESTORE.types['std_msgs/msg/Header'](
        stamp=TYPESTORE.types['builtin_interfaces/msg/Time'](sec=1, nanosec=2), frame_id='c')
    bgr = smooth_bgr()
    m = cls(header=hdr, format='bgr8; png compressed bgr8',
            data=np.frombuffer(png(bgr), np.uint8))
    np.testing.assert_array_equal(compressed.compressed_to_bgr(m), bgr)
    mm = depth_mm()
    d = cls(header=hdr, format='16UC1; compressedDepth png',
            data=np.frombuffer(config_header(0) + png(mm), np.uint8))
    assert np.isnan(compressed.compressed_depth_to_depth_m(d)[0, 0])


# ------------------------------------------------------------------ compressedDepth rvl


def rvl_encode(values: np.ndarray) -> bytes:
    """Reference RVL encoder written from the format (Wilson 2017, as the transport uses it):
    per run, the zero count, the non-zero count and the zigzag deltas of the non-zero values,
    each value in 3-bit groups (least significant first, bit 3 = more follows), 8 nibbles per
    little-endian 32-bit word, most significant nibble first, the last word zero-padded."""
    nibbles: list[int] = []

    def vle(v: int) -> None:
        while True:
            group, v = v & 7, v >> 3
            nibbles.append(group | (8 if v else 0))
            if not v:
                return

    flat = [int(x) for x in values.ravel()]
    i, prev = 0, 0
    while i < len(flat):
        j = i
        while j < len(flat) and flat[j] == 0:
            j += 1
        vle(j - i)
        k = j
        while k < len(flat) and flat[k] != 0:
            k += 1
        vle(k - j)
        for x in flat[j:k]:
            d = x - prev
            vle((d << 1) ^ (d >> 31))  # zigzag (Python shifts are arithmetic)
            prev = x
        i = k
    nibbles += [0] * (-len(nibbles) % 8)
    words = [sum(n << (28 - 4 * b) for b, n in enumerate(nibbles[w:w + 8]))
             for w in range(0, len(nibbles), 8)]
    h, w = values.shape
    return struct.pack('<II', w, h) + struct.pack(f'<{len(words)}I', *words)


def test_compressed_depth_rvl_16uc1_and_32fc1() -> None:
    mm = depth_mm()
    mm[10, 5:30] = 0  # a hole run in the middle
    mm[20, 0] = 65535  # a large jump (zigzag of a big difference)
    data = config_header(0) + rvl_encode(mm)
    z = compressed.compressed_depth_to_depth_m(msg('16UC1; compressedDepth rvl', data))
    np.testing.assert_array_equal(np.isnan(z), mm == 0)
    np.testing.assert_allclose(z[mm > 0], mm[mm > 0] * np.float32(0.001), rtol=1e-6)
    codes = np.arange(1, 41, dtype=np.uint16).reshape(5, 8) * 400
    codes[0, 0] = 0
    data = config_header(0, A_DEFAULT, B_DEFAULT) + rvl_encode(codes)
    z = compressed.compressed_depth_to_depth_m(msg('32FC1; compressedDepth rvl', data))
    assert np.isnan(z[0, 0])
    valid = codes > 0
    np.testing.assert_allclose(z[valid], np.float32(A_DEFAULT) / (
        codes[valid].astype(np.float32) - np.float32(B_DEFAULT)), rtol=1e-6)


@pytest.mark.parametrize('damage, words', [
    (lambda d: d[:-8], 'truncated RVL'),
    (lambda d: d[:12 + 6], 'truncated RVL'),
    (lambda d: d[:12] + struct.pack('<II', 2, 2) + d[20:], 'overflow'),
    (lambda d: d[:12] + struct.pack('<II', 100_000, 100_000) + d[20:], 'declares'),
])
def test_bad_rvl_payloads_raise_the_typed_error(damage, words: str) -> None:
    data = damage(config_header(0) + rvl_encode(depth_mm()))
    with pytest.raises(ImageConversionError, match=words):
        compressed.compressed_depth_to_depth_m(msg('16UC1; compressedDepth rvl', data))


# ------------------------------------------------------------------ fuzzing

_FUZZ = settings(deadline=None, derandomize=True, database=None, max_examples=300,
                 suppress_health_check=[HealthCheck.too_slow])
_VALID = {
    'bgr8; png compressed bgr8': png(smooth_bgr(12, 16)),
    'bgr8; jpeg compressed bgr8': jpeg(smooth_bgr(12, 16)),
    '16UC1; compressedDepth png': config_header(0) + png(depth_mm()[:6, :8]),
    '32FC1; compressedDepth png': config_header(0, A_DEFAULT, B_DEFAULT) + png(depth_mm()[:6, :8]),
    '16UC1; compressedDepth rvl': config_header(0) + rvl_encode(depth_mm()[:6, :8]),
}


@_FUZZ
@given(fmt=st.sampled_from(sorted(_VALID) + ['', 'tiff', 'mono16; png compressed ']),
       source=st.sampled_from(sorted(_VALID)), cut=st.integers(0, 400),
       flips=st.lists(st.tuples(st.integers(0, 400), st.integers(0, 255)), max_size=4))
def test_decoders_raise_only_the_typed_error_on_mangled_payloads(fmt, source, cut, flips):
    """Truncated / bit-flipped payloads under any format: a result or ImageConversionError."""
    data = bytearray(_VALID[source][:max(0, len(_VALID[source]) - cut)])
    for pos, value in flips:
        if pos < len(data):
            data[pos] = value
    m = msg(fmt, bytes(data))
    for decode in (compressed.compressed_to_bgr, compressed.compressed_depth_to_depth_m,
                   compressed.compressed_to_array):
        try:
            out = decode(m)
        except ImageConversionError:
            continue
        assert isinstance(out, np.ndarray) and out.size > 0
