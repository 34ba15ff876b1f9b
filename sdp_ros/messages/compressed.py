"""Conversion between image_transport's compressed transports and numpy arrays.

Decoders and encoders of ``sensor_msgs/CompressedImage`` as image_transport_plugins write it:
the ``compressed`` transport (colour JPEG / PNG, and lossless grey PNG for label images) and
the ``compressedDepth`` transport (a 12-byte ``ConfigHeader`` then a 16-bit PNG or RVL stream),
with the transport names the nodes accept (:data:`COLOR_TRANSPORTS`, :data:`DEPTH_TRANSPORTS`).
Every payload is checked structurally before it is decoded, so that a malformed message raises
:class:`~sdp_ros.messages.image_io.ImageConversionError` instead of failing inside OpenCV or
allocating an image of any declared size; the results follow the conventions of
:mod:`sdp_ros.messages.image_io`. Message types only, no rclpy.
"""
from __future__ import annotations

import math
import struct
from typing import Any

import cv2
import numpy as np
from sensor_msgs.msg import CompressedImage
from std_msgs.msg import Header

from sdp_ros.messages.image_io import (
    BAYER_TO_BGR,
    ImageConversionError,
    byte_buffer,
    check_max_depth,
    copy_header,
)

__all__ = [
    'COLOR_TRANSPORTS',
    'CONFIG_HEADER',
    'DEPTH_TRANSPORTS',
    'MAX_COMPRESSED_PIXELS',
    'bgr_to_compressed',
    'compressed_depth_to_depth_m',
    'compressed_to_array',
    'compressed_to_bgr',
    'depth_to_compressed_depth',
    'encode_compressed',
    'encode_compressed_depth',
    'encode_compressed_mono',
]

# sensor_msgs/CompressedImage as image_transport_plugins (ROS 2) writes it. The layouts below are
# written from the plugins' documented formats (compressed_image_transport,
# compressed_depth_image_transport: compression_common.h and codec.cpp).
#
# ``compressed`` (colour):  format = "<raw encoding>; <jpeg|png> compressed <target encoding>",
#   data = a complete JPEG / PNG file. Colour sources are converted to bgr8 (JPEG) / bgr8|bgr16
#   (PNG) before compression, so the target says the channel order of the decoded pixels.
#   Older publishers write no ';' (and e.g. format "jpeg"): decoded 1 channel = mono8,
#   3 = bgr8.
# ``compressedDepth`` (depth): format = "<raw encoding>; compressedDepth [png]" (older
#   publishers: "...; compressedDepth"), data = ConfigHeader (12 bytes, host byte order, i.e.
#   little-endian on every platform ROS 2 ships for) followed by a PNG file:
#       int32   format            compressionFormat: INV_DEPTH = 0 (UNDEFINED = -1 is unused)
#       float32 depthParam[0]     A: quantisation parameter (32FC1 only)
#       float32 depthParam[1]     B: quantisation parameter (32FC1 only)
#   16UC1 / mono16: the PNG is the 16-bit grey image itself (millimetres, 0 invalid);
#   depthParam is not written by the encoder (uninitialised memory) and must be ignored.
#   32FC1: with q = depth_quantization (default 100) and z_max = depth_max (default 10 m),
#   A = q (q + 1), B = 1 - A / z_max; each depth z < z_max is stored as the 16-bit integer
#   v = A / z + B (truncated), every other pixel (NaN, >= z_max) as v = 0; decoding is
#   z = A / (v - B) for v != 0 and NaN for v == 0.
#   Codec "rvl" (format "...; compressedDepth rvl") instead of the PNG: uint32 width, uint32
#   height, then the 16-bit image (row-major) in RVL (Wilson 2017, "Fast Lossless Depth Image
#   Compression"): little-endian 32-bit words, each holding 8 nibbles, most significant first
#   (the last word zero-padded); a value is written in 3-bit groups, least significant first,
#   each nibble = group | 8 if more groups follow; the values are, repeatedly, the number of
#   zero pixels, the number of non-zero pixels, then per non-zero pixel the zigzag code
#   ((d << 1) ^ (d >> 31)) of its difference d to the previous non-zero pixel (start 0).

#: ``color_transport`` values (image_transport's names) -> topic suffix.
COLOR_TRANSPORTS: dict[str, str] = {'raw': '', 'compressed': '/compressed'}
#: ``depth_transport`` values -> topic suffix.
DEPTH_TRANSPORTS: dict[str, str] = {'raw': '', 'compressedDepth': '/compressedDepth'}

#: compressed_depth_image_transport's ``ConfigHeader``: int32 format, float32 depthParam[2].
CONFIG_HEADER = struct.Struct('<iff')
_INV_DEPTH = 0
_UNDEFINED = -1
_PNG_SIGNATURE = b'\x89PNG\r\n\x1a\n'
# The IEND chunk every complete PNG ends with: length 0, type, CRC.
_PNG_IEND = b'\x00\x00\x00\x00IEND\xaeB`\x82'
_JPEG_SOI = b'\xff\xd8'
_JPEG_EOI = b'\xff\xd9'
#: Largest decoded image accepted from a PNG header (pixels), checked before decoding.
MAX_COMPRESSED_PIXELS = 64_000_000


def _payload(msg: Any, what: str) -> np.ndarray:
    data = byte_buffer(msg.data, what)
    if data.size == 0:
        raise ImageConversionError(f'{what}: empty data')
    return data


def _split_format(fmt: Any) -> tuple[str, str]:
    """``"rgb8; jpeg compressed bgr8"`` -> ``('rgb8', 'jpeg compressed bgr8')``."""
    text = str(fmt).strip()
    raw, sep, rest = text.partition(';')
    if not sep:
        return '', text.lower()
    return raw.strip(), rest.strip().lower()


def _check_png(data: np.ndarray, what: str) -> tuple[int, int, int, int]:
    """Structural PNG check; returns ``(width, height, bit_depth, colour_type)`` from IHDR."""
    head = data[:33].tobytes()
    if head[:8] != _PNG_SIGNATURE:
        raise ImageConversionError(f'{what}: data is not a PNG file (bad signature)')
    if len(head) < 33 or head[12:16] != b'IHDR':
        raise ImageConversionError(f'{what}: truncated PNG (no IHDR chunk)')
    width, height = struct.unpack('>II', head[16:24])
    bit_depth, colour_type = head[24], head[25]
    if width == 0 or height == 0 or width * height > MAX_COMPRESSED_PIXELS:
        raise ImageConversionError(f'{what}: PNG declares {width}x{height} pixels (allowed: '
                                   f'1 .. {MAX_COMPRESSED_PIXELS})')
    if data[-len(_PNG_IEND):].tobytes() != _PNG_IEND:
        raise ImageConversionError(f'{what}: truncated PNG (no IEND chunk at the end)')
    return width, height, bit_depth, colour_type


def _imdecode(data: np.ndarray, what: str) -> np.ndarray:
    try:
        out = cv2.imdecode(data, cv2.IMREAD_UNCHANGED)
    except cv2.error as exc:
        raise ImageConversionError(f'{what}: cannot decode: {str(exc).strip()}') from None
    if out is None or out.size == 0:
        raise ImageConversionError(f'{what}: cannot decode (corrupt data)')
    return out


def compressed_to_bgr(msg: Any) -> np.ndarray:
    """``compressed`` transport message -> ``(H, W, 3) uint8`` BGR (owned, writable).

    Decodes the JPEG / PNG in ``msg.data`` (``cv2.imdecode``, unchanged depth and channels, as
    compressed_image_transport's subscriber does) and converts by the format string: the
    decoded pixels are BGR(A) unless the target encoding says ``rgb`` (then they are swapped);
    one channel is grey, or a Bayer mosaic demosaicked when the raw encoding was
    ``bayer_*8``; 16-bit pixels are scaled ``>> 8``.

    Checks before decoding: the data starts with the JPEG / PNG signature and agrees with the
    codec the format names; a JPEG ends with its end-of-image marker (some OpenCV / libjpeg
    builds decode a truncated JPEG into a grey-filled image instead of failing); a PNG has
    its IHDR chunk with a size of at
    most :data:`MAX_COMPRESSED_PIXELS` and ends with IEND. ``compressedDepth`` messages are
    refused (they need :func:`compressed_depth_to_depth_m`).

    Raises
    ------
    ImageConversionError
        Empty, truncated, corrupt or unsupported (TIFF, ...) data.
    """
    raw_enc, rest = _split_format(msg.format)
    what = f'compressed image {str(msg.format)!r}'
    if 'compresseddepth' in rest:
        raise ImageConversionError(f'{what} is a compressedDepth (depth) message, not colour')
    data = _payload(msg, what)
    head = data[:8].tobytes()
    if head.startswith(_JPEG_SOI):
        codec = 'jpeg'
        tail = data[-64:].tobytes().rstrip(b'\x00')
        if not tail.endswith(_JPEG_EOI):  # checked here: not every OpenCV build fails on it
            raise ImageConversionError(f'{what}: truncated JPEG (no end-of-image marker)')
    elif head == _PNG_SIGNATURE:
        codec = 'png'
        _check_png(data, what)
    else:
        raise ImageConversionError(f'{what}: data is neither JPEG nor PNG')
    named = 'jpeg' if ('jpeg' in rest or 'jpg' in rest) else 'png' if 'png' in rest else None
    if named is not None and named != codec:
        raise ImageConversionError(f'{what}: format says {named} but the data is {codec}')
    img = _imdecode(data, what)
    if img.dtype == np.uint16:
        img = (img >> 8).astype(np.uint8)
    elif img.dtype != np.uint8:
        raise ImageConversionError(f'{what}: unsupported decoded pixel type {img.dtype}')
    swapped = 'compressed rgb' in rest  # decoded channel order is RGB(A), not BGR(A)
    if img.ndim == 2:
        code = BAYER_TO_BGR.get(raw_enc)
        if code is not None:
            if img.shape[0] < 2 or img.shape[1] < 2:
                raise ImageConversionError(f'{what}: image too small to demosaic')
            return cv2.cvtColor(img, code)
        return cv2.cvtColor(img, cv2.COLOR_GRAY2BGR)
    channels = img.shape[2]
    if channels == 3:
        return cv2.cvtColor(img, cv2.COLOR_RGB2BGR) if swapped else np.ascontiguousarray(img)
    if channels == 4:
        return cv2.cvtColor(img, cv2.COLOR_RGBA2BGR if swapped else cv2.COLOR_BGRA2BGR)
    raise ImageConversionError(f'{what}: unsupported channel count {channels}')


def compressed_depth_to_depth_m(msg: Any, *, max_depth_m: float | None = None) -> np.ndarray:
    """``compressedDepth`` transport message -> ``(H, W) float32`` metres, NaN invalid.

    Layout (module comment above): 12-byte ``ConfigHeader`` then a PNG (or, for the ``rvl``
    codec, width, height and the RVL stream). The raw encoding
    before ``';'`` selects the decoding: ``16UC1`` / ``mono16`` millimetres (0 invalid, the
    header's parameters ignored as the encoder leaves them unset) or ``32FC1`` inverse depth
    ``z = A / (v - B)`` (``v = 0`` invalid). Same result conventions as
    :func:`image_to_depth_m` (REP 118; ``max_depth_m`` caps).

    Raises
    ------
    ImageConversionError
        Unknown raw encoding or codec (``png`` and ``rvl`` are supported), data shorter than
        the header, a header whose format is not INV_DEPTH / UNDEFINED (or, for 32FC1, whose
        parameters are not finite with ``A > 0``), a PNG missing after the header, truncated,
        corrupt or not 16-bit grey, an RVL stream truncated or overflowing its size.
    """
    check_max_depth(max_depth_m)
    raw_enc, rest = _split_format(msg.format)
    what = f'compressedDepth image {str(msg.format)!r}'
    if raw_enc not in ('16UC1', 'mono16', '32FC1'):
        raise ImageConversionError(
            f'{what}: raw encoding {raw_enc!r} is not a depth encoding (16UC1, mono16, 32FC1)')
    if 'compresseddepth' not in rest:
        raise ImageConversionError(f'{what}: not a compressedDepth format string')
    codec = rest.split('compresseddepth', 1)[1].strip()
    if codec not in ('', 'png', 'rvl'):
        raise ImageConversionError(f'{what}: unsupported compressedDepth codec {codec!r} '
                                   '(supported: png, rvl)')
    data = _payload(msg, what)
    if data[:8].tobytes() == _PNG_SIGNATURE:
        raise ImageConversionError(f'{what}: PNG without the {CONFIG_HEADER.size}-byte '
                                   'ConfigHeader in front')
    if data.size <= CONFIG_HEADER.size:
        raise ImageConversionError(f'{what}: {data.size} bytes, shorter than the '
                                   f'{CONFIG_HEADER.size}-byte ConfigHeader + PNG')
    fmt, quant_a, quant_b = CONFIG_HEADER.unpack(data[:CONFIG_HEADER.size].tobytes())
    if fmt not in (_INV_DEPTH, _UNDEFINED):
        raise ImageConversionError(f'{what}: corrupt ConfigHeader (format {fmt}, expected '
                                   f'{_INV_DEPTH} = INV_DEPTH)')
    body = data[CONFIG_HEADER.size:]
    if codec == 'rvl':
        v = _decode_rvl(body, what)
    else:
        _, _, bit_depth, colour_type = _check_png(body, what)
        if bit_depth != 16 or colour_type != 0:
            raise ImageConversionError(f'{what}: PNG is {bit_depth}-bit colour type '
                                       f'{colour_type}, expected 16-bit grey')
        v = _imdecode(body, what)
        if v.dtype != np.uint16 or v.ndim != 2:
            raise ImageConversionError(f'{what}: decoded {v.dtype} {v.shape}, expected 16-bit '
                                       'grey')
    if raw_enc == '32FC1':
        if fmt != _INV_DEPTH or not (math.isfinite(quant_a) and quant_a > 0
                                     and math.isfinite(quant_b)):
            raise ImageConversionError(
                f'{what}: corrupt ConfigHeader for 32FC1 (format {fmt}, A = {quant_a}, '
                f'B = {quant_b}; expected INV_DEPTH with finite A > 0 and B)')
        denom = v.astype(np.float32) - np.float32(quant_b)
        depth = np.full(v.shape, np.nan, dtype=np.float32)
        np.divide(np.float32(quant_a), denom, out=depth, where=(v != 0) & (denom > 0))
    else:
        depth = v.astype(np.float32)
        depth[v == 0] = np.nan
        depth *= np.float32(0.001)
    if max_depth_m is not None:
        with np.errstate(invalid='ignore'):
            depth[depth > max_depth_m] = np.nan
    return depth


def _decode_rvl(body: np.ndarray, what: str) -> np.ndarray:
    """``uint32 width, uint32 height`` + RVL stream (layout above) -> ``(H, W) uint16``.

    Vectorised over nibbles; only the run structure (zero / non-zero run lengths) is walked in
    Python. Raises for a size beyond :data:`MAX_COMPRESSED_PIXELS`, a stream that ends before
    the image is complete or runs that overflow it.
    """
    if body.size < 8:
        raise ImageConversionError(f'{what}: truncated RVL (no width / height)')
    width, height = struct.unpack('<II', body[:8].tobytes())
    n_pixels = width * height
    if width == 0 or height == 0 or n_pixels > MAX_COMPRESSED_PIXELS:
        raise ImageConversionError(f'{what}: RVL declares {width}x{height} pixels (allowed: '
                                   f'1 .. {MAX_COMPRESSED_PIXELS})')
    stream = body[8:]
    n_words = stream.size // 4
    # little-endian words, most significant nibble first: bytes 3, 2, 1, 0 of each word
    octets = stream[:n_words * 4].reshape(n_words, 4)[:, ::-1].ravel()
    nibbles = np.empty(octets.size * 2, dtype=np.uint8)
    nibbles[0::2] = octets >> 4
    nibbles[1::2] = octets & 0xF
    last = nibbles < 8                             # nibble that ends a value
    ends = np.flatnonzero(last)
    if ends.size == 0:
        raise ImageConversionError(f'{what}: truncated RVL (no complete value)')
    nibbles = nibbles[:ends[-1] + 1]
    starts = np.concatenate(([0], ends[:-1] + 1))
    lengths = ends - starts + 1
    if lengths.max() > 11:  # more than 33 bits: not a value this encoder writes
        raise ImageConversionError(f'{what}: corrupt RVL (value longer than 33 bits)')
    pos = np.arange(nibbles.size, dtype=np.int64) - np.repeat(starts, lengths)
    payload = (nibbles & 7).astype(np.int64) << (3 * pos)
    # sum of each value's groups: cumulative sums at the value ends (exact in int64)
    total = np.cumsum(payload)[ends]
    values = np.diff(total, prepend=0)
    counts: list[int] = []  # zero-run, non-zero-run lengths, alternating
    heads: list[int] = []   # index in values of each run's first difference
    vals = values.tolist()  # the walk below touches two values per run
    i, covered, n_values = 0, 0, len(vals)
    while covered < n_pixels:
        if i + 2 > n_values:
            raise ImageConversionError(f'{what}: truncated RVL ({covered} of {n_pixels} '
                                       'pixels)')
        zeros, nonzeros = vals[i], vals[i + 1]
        covered += zeros + nonzeros
        if covered > n_pixels:
            raise ImageConversionError(f'{what}: corrupt RVL (runs overflow the '
                                       f'{width}x{height} image)')
        if i + 2 + nonzeros > n_values:
            raise ImageConversionError(f'{what}: truncated RVL ({n_pixels} pixels declared)')
        counts += [zeros, nonzeros]
        heads.append(i + 2)
        i += 2 + nonzeros
    is_delta = np.zeros(n_values, dtype=bool)
    run_len = np.asarray(counts[1::2], dtype=np.int64)
    starts_d = np.asarray(heads, dtype=np.int64)
    if run_len.sum():
        # mark values[head : head + len] for every run without a Python loop over pixels
        marks = np.zeros(n_values + 1, dtype=np.int64)
        np.add.at(marks, starts_d, 1)
        np.add.at(marks, starts_d + run_len, -1)
        is_delta = np.cumsum(marks[:-1]) > 0
    codes = values[is_delta]
    diffs = (codes >> 1) ^ -(codes & 1)            # zigzag back to signed differences
    out = np.zeros(n_pixels, dtype=np.uint16)
    mask = np.repeat(np.tile([False, True], len(counts) // 2), counts)
    out[mask] = (np.cumsum(diffs) & 0xFFFF).astype(np.uint16)
    return out.reshape(height, width)


_COLOR_SOURCES = ('bgr8', 'rgb8', 'bgra8', 'rgba8', 'mono8')


def encode_compressed(bgr: np.ndarray, codec: str = 'jpeg', *, source_encoding: str = 'bgr8',
                      jpeg_quality: int = 95, png_level: int = 3) -> tuple[str, bytes]:
    """BGR image -> ``(format, data)`` of the ``compressed`` transport.

    What compressed_image_transport's publisher writes for a raw image of ``source_encoding``
    (bgr8, rgb8, bgra8, rgba8: compressed as bgr8; mono8: as grey): format
    ``"<source_encoding>; jpeg compressed bgr8"`` (``"mono8; jpeg compressed "`` for grey).

    Parameters
    ----------
    bgr : ndarray, shape (H, W, 3), uint8
    codec : {'jpeg', 'png'}
    source_encoding : str
        Encoding of the raw topic the publisher compressed (recorded in the format string).
    jpeg_quality : int
        1..100 (image_transport's default: 95).
    png_level : int
        0..9 (image_transport's default: 3).
    """
    arr = np.asarray(bgr)
    if arr.ndim != 3 or arr.shape[2] != 3 or arr.dtype != np.uint8 or arr.size == 0:
        raise ImageConversionError(f'encode_compressed: expected (H, W, 3) uint8, got '
                                   f'{arr.shape} {arr.dtype}')
    if source_encoding not in _COLOR_SOURCES:
        raise ImageConversionError(f'encode_compressed: source_encoding must be one of '
                                   f'{_COLOR_SOURCES}, got {source_encoding!r}')
    if codec == 'jpeg':
        if not 1 <= int(jpeg_quality) <= 100:
            raise ImageConversionError(f'jpeg_quality must be in 1..100, got {jpeg_quality}')
        ext, params = '.jpg', [cv2.IMWRITE_JPEG_QUALITY, int(jpeg_quality)]
    elif codec == 'png':
        if not 0 <= int(png_level) <= 9:
            raise ImageConversionError(f'png_level must be in 0..9, got {png_level}')
        ext, params = '.png', [cv2.IMWRITE_PNG_COMPRESSION, int(png_level)]
    else:
        raise ImageConversionError(f"codec must be 'jpeg' or 'png', got {codec!r}")
    mono = source_encoding == 'mono8'
    pixels = cv2.cvtColor(np.ascontiguousarray(arr), cv2.COLOR_BGR2GRAY) if mono else arr
    ok, buf = cv2.imencode(ext, np.ascontiguousarray(pixels), params)
    if not ok:  # pragma: no cover - OpenCV fails only on invalid input, checked above
        raise ImageConversionError(f'cannot encode {arr.shape} image as {codec}')
    fmt = f'{source_encoding}; {codec} compressed ' + ('' if mono else 'bgr8')
    return fmt, buf.tobytes()


def encode_compressed_depth(depth: np.ndarray, encoding: str = '16UC1', *,
                            depth_max_m: float = 10.0, depth_quantization: float = 100.0,
                            png_level: int = 9) -> tuple[str, bytes]:
    """Depth image -> ``(format, data)`` of the ``compressedDepth`` transport (PNG codec).

    ``encoding='16UC1'``: ``depth`` is ``(H, W) uint16`` millimetres (0 invalid), stored
    losslessly. ``'32FC1'``: ``depth`` is float metres (NaN invalid), quantised as inverse
    depth with ``depth_max_m`` / ``depth_quantization`` (compressed_depth_image_transport's
    ``depth_max`` / ``depth_quantization`` parameters, defaults 10 m / 100); depths
    ``>= depth_max_m``, NaN and ``<= 0`` become invalid, and values whose code exceeds 65535
    (``z < A / (65535 - B)``, about 0.15 m with the defaults) are clipped to 65535. The header
    is ``CONFIG_HEADER.pack(0, A, B)`` (``A = B = 0`` for 16UC1).
    """
    arr = np.asarray(depth)
    if arr.ndim != 2 or arr.size == 0:
        raise ImageConversionError(f'encode_compressed_depth: expected (H, W), got {arr.shape}')
    if not 0 <= int(png_level) <= 9:
        raise ImageConversionError(f'png_level must be in 0..9, got {png_level}')
    quant_a = quant_b = 0.0
    if encoding in ('16UC1', 'mono16'):
        if arr.dtype != np.uint16:
            raise ImageConversionError(f'{encoding}: expected uint16 millimetres, got {arr.dtype}')
        codes = arr
    elif encoding == '32FC1':
        if arr.dtype.kind != 'f':
            raise ImageConversionError(f'32FC1: expected float metres, got {arr.dtype}')
        if not (math.isfinite(depth_max_m) and depth_max_m > 0 and
                math.isfinite(depth_quantization) and depth_quantization > 0):
            raise ImageConversionError('depth_max_m and depth_quantization must be finite, > 0')
        quant_a = float(np.float32(depth_quantization * (depth_quantization + 1.0)))
        quant_b = float(np.float32(1.0 - quant_a / depth_max_m))
        z = arr.astype(np.float32)
        with np.errstate(invalid='ignore', divide='ignore'):
            valid = np.isfinite(z) & (z > 0) & (z < depth_max_m)
            inv = np.zeros(z.shape, dtype=np.float32)
            np.divide(np.float32(quant_a), z, out=inv, where=valid)
            inv[valid] += np.float32(quant_b)
        codes = np.clip(inv, 0, 65535).astype(np.uint16)
    else:
        raise ImageConversionError(
            f'encoding {encoding!r} is not a depth encoding (16UC1, mono16, 32FC1)')
    ok, buf = cv2.imencode('.png', np.ascontiguousarray(codes),
                           [cv2.IMWRITE_PNG_COMPRESSION, int(png_level)])
    if not ok:  # pragma: no cover
        raise ImageConversionError(f'cannot encode {arr.shape} depth as PNG')
    header = CONFIG_HEADER.pack(_INV_DEPTH, quant_a, quant_b)
    return f'{encoding}; compressedDepth png', header + buf.tobytes()


def encode_compressed_mono(arr: np.ndarray, encoding: str) -> tuple[str, bytes]:
    """``mono8`` / ``mono16`` array -> ``(format, data)`` of a lossless PNG ``compressed``
    message (``"<encoding>; png compressed "``, as compressed_image_transport writes grey)."""
    arr = np.asarray(arr)
    want = {'mono8': np.uint8, 'mono16': np.uint16}.get(encoding)
    if want is None or arr.ndim != 2 or arr.dtype != want or arr.size == 0:
        raise ImageConversionError(f'encode_compressed_mono: expected (H, W) mono8 uint8 or '
                                   f'mono16 uint16, got {encoding!r} {arr.shape} {arr.dtype}')
    ok, buf = cv2.imencode('.png', np.ascontiguousarray(arr))
    if not ok:  # pragma: no cover
        raise ImageConversionError(f'cannot encode {arr.shape} {encoding} as PNG')
    return f'{encoding}; png compressed ', buf.tobytes()


def compressed_to_array(msg: Any) -> np.ndarray:
    """PNG ``compressed`` message of a ``mono8`` / ``mono16`` image -> its ``(H, W)`` array.

    Lossless counterpart of :func:`encode_compressed_mono` (e.g. label images); the raw
    encoding before ``';'`` must be mono8 or mono16 and match the PNG's bit depth.
    """
    raw_enc, _ = _split_format(msg.format)
    what = f'compressed image {str(msg.format)!r}'
    want = {'mono8': (8, np.uint8), 'mono16': (16, np.uint16)}.get(raw_enc)
    if want is None:
        raise ImageConversionError(f'{what}: raw encoding must be mono8 or mono16')
    data = _payload(msg, what)
    _, _, bit_depth, colour_type = _check_png(data, what)
    if bit_depth != want[0] or colour_type != 0:
        raise ImageConversionError(f'{what}: PNG is {bit_depth}-bit colour type {colour_type}, '
                                   f'expected {want[0]}-bit grey')
    out = _imdecode(data, what)
    if out.dtype != want[1] or out.ndim != 2:
        raise ImageConversionError(f'{what}: decoded {out.dtype} {out.shape}')
    return out


def bgr_to_compressed(bgr: np.ndarray, header: Header | None, codec: str = 'jpeg',
                      **kwargs: Any) -> CompressedImage:
    """BGR image -> ``sensor_msgs/CompressedImage`` (:func:`encode_compressed`; header copied)."""
    fmt, data = encode_compressed(bgr, codec, **kwargs)
    return CompressedImage(header=copy_header(header), format=fmt, data=data)


def depth_to_compressed_depth(depth: np.ndarray, header: Header | None,
                              encoding: str = '16UC1', **kwargs: Any) -> CompressedImage:
    """Depth image -> ``sensor_msgs/CompressedImage`` (:func:`encode_compressed_depth`)."""
    fmt, data = encode_compressed_depth(depth, encoding, **kwargs)
    return CompressedImage(header=copy_header(header), format=fmt, data=data)
