"""Conversion between ROS image messages and numpy arrays (the only place that does it).

Pure module: imports message *types* from sensor_msgs / stereo_msgs / std_msgs, never rclpy.

Reading
-------
:func:`image_to_array` validates the declared geometry of a ``sensor_msgs/Image`` *before*
touching or allocating anything, then returns a zero-copy, read-only view of ``msg.data``
(``np.frombuffer`` + an explicit-stride view that honours ``step`` padding). Multi-byte data
whose ``is_bigendian`` differs from the host is byte-swapped (this is the only case that copies).

Validation rules (all raise :class:`ImageConversionError`):

* ``encoding`` must be one of :data:`ENCODINGS`;
* ``height``, ``width``, ``step`` are non-negative ints; ``height == 0`` or ``width == 0`` is an
  error (zero-size image);
* ``step >= width * bytes_per_pixel``;
* ``len(data) >= step * height``. Bytes beyond ``step * height`` are ignored (only the first
  ``step * height`` bytes are ever read), so a buffer with trailing slack is accepted but an
  absurd declared size (e.g. ``height = width = 10**9`` with 10 bytes of data) is rejected by
  integer arithmetic alone, without allocating.

The colour / depth helpers build on it and always return *owned*, writable, C-contiguous arrays
(``(H, W, 3) uint8`` BGR; ``(H, W) float32`` metres with NaN invalid), so callers may modify
them without corrupting the message.

Writing
-------
:func:`array_to_image` and the typed wrappers build messages with one copy of the array's bytes
(:func:`set_image_data`) and a *copy* of the given header (never restamped).

Compressed transports
---------------------
``sensor_msgs/CompressedImage`` as image_transport_plugins writes it: :func:`compressed_to_bgr`
decodes the ``compressed`` transport (JPEG / PNG colour), :func:`compressed_depth_to_depth_m`
the ``compressedDepth`` transport (12-byte ``ConfigHeader`` + PNG of 16UC1 millimetres, or of
32FC1 metres quantised as inverse depth); :func:`encode_compressed` /
:func:`encode_compressed_depth` write the same layouts. Layouts and checks are documented at
those functions; every malformed payload raises :class:`ImageConversionError`.
"""
from __future__ import annotations

import array
import math
import struct
import sys
from typing import Any

import cv2
import numpy as np
from sensor_msgs.msg import CameraInfo, CompressedImage, Image
from std_msgs.msg import Header

from sdp_ros.algorithms.camera import (
    FLOAT32_MAX_BITS,
    Intrinsics,
    disparity_to_depth,
    float32_bits,
    nan_outside,
)

__all__ = [
    'COLOR_TRANSPORTS',
    'CONFIG_HEADER',
    'DEPTH_TRANSPORTS',
    'ENCODINGS',
    'bgr_to_compressed',
    'compressed_depth_to_depth_m',
    'compressed_to_bgr',
    'depth_to_compressed_depth',
    'encode_compressed',
    'encode_compressed_depth',
    'compressed_to_array',
    'encode_compressed_mono',
    'ImageConversionError',
    'Intrinsics',
    'array_to_image',
    'bgr_to_image',
    'camera_info_to_intrinsics',
    'copy_header',
    'crop_camera_info',
    'disparity_to_depth_m',
    'float32_to_image',
    'image_to_array',
    'image_to_bgr',
    'image_to_depth_m',
    'mono16_to_image',
    'mono8_to_image',
    'set_image_data',
]


class ImageConversionError(ValueError):
    """A message cannot be converted (bad geometry, unknown encoding, bad calibration...)."""


#: Supported encodings: name -> (numpy base dtype, channels).
ENCODINGS: dict[str, tuple[str, int]] = {
    'rgb8': ('u1', 3),
    'bgr8': ('u1', 3),
    'rgba8': ('u1', 4),
    'bgra8': ('u1', 4),
    'mono8': ('u1', 1),
    'mono16': ('u2', 1),
    'bayer_rggb8': ('u1', 1),
    'bayer_bggr8': ('u1', 1),
    'bayer_gbrg8': ('u1', 1),
    'bayer_grbg8': ('u1', 1),
    '8UC1': ('u1', 1),
    '8UC3': ('u1', 3),
    '8UC4': ('u1', 4),
    '16UC1': ('u2', 1),
    '32FC1': ('f4', 1),
}

# OpenCV names Bayer patterns by the 2x2 block starting at the *second* row / column, so the
# ROS pattern (named from the top-left pixel) maps to the "shifted" OpenCV code:
# ROS bayer_rggb8 == OpenCV BayerBG (cv_bridge uses the same table). Verified in
# test/messages/test_image_io.py by mosaicking a known colour image and demosaicking it.
_BAYER_TO_BGR = {
    'bayer_rggb8': cv2.COLOR_BayerBG2BGR,
    'bayer_bggr8': cv2.COLOR_BayerRG2BGR,
    'bayer_gbrg8': cv2.COLOR_BayerGR2BGR,
    'bayer_grbg8': cv2.COLOR_BayerGB2BGR,
}

_HOST_BIG_ENDIAN = sys.byteorder == 'big'


def _as_int(name: str, value: Any, encoding: str) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise ImageConversionError(
            f'{encoding!r} image: {name} must be an integer, got {type(value).__name__}')
    value = int(value)
    if value < 0:
        raise ImageConversionError(f'{encoding!r} image: {name} must be >= 0, got {value}')
    return value


def _byte_buffer(data: Any, encoding: str) -> np.ndarray:
    """``data`` as a flat uint8 array without copying (bytes, array.array, memoryview, ndarray)."""
    if isinstance(data, np.ndarray):
        if data.dtype != np.uint8 or data.ndim != 1:
            raise ImageConversionError(
                f'{encoding!r} image: data array must be 1-D uint8, got {data.dtype} '
                f'{data.shape}')
        return data
    if isinstance(data, (list, tuple)):  # unusual (hand-built messages); small by necessity
        return np.asarray(data, dtype=np.uint8)
    try:
        return np.frombuffer(data, dtype=np.uint8)
    except (TypeError, ValueError) as exc:
        raise ImageConversionError(
            f'{encoding!r} image: data of type {type(data).__name__} is not a byte buffer'
        ) from exc


def image_to_array(msg: Image) -> np.ndarray:
    """Zero-copy, read-only raw view of a ``sensor_msgs/Image``.

    Parameters
    ----------
    msg : sensor_msgs.msg.Image
        Any message with ``height, width, encoding, is_bigendian, step, data``.

    Returns
    -------
    numpy.ndarray
        ``(H, W)`` for one-channel encodings, ``(H, W, C)`` otherwise, native byte order, dtype
        from :data:`ENCODINGS`. A view into ``msg.data`` (rows may be strided by ``step``) unless
        a byte swap was needed. Read-only: copy before modifying.

    Raises
    ------
    ImageConversionError
        Unknown encoding, zero size, ``step`` too small, or data shorter than ``step * height``.
        Checked before any allocation.
    """
    encoding = str(msg.encoding)
    spec = ENCODINGS.get(encoding)
    if spec is None:
        raise ImageConversionError(
            f'unsupported encoding {encoding!r} (supported: {", ".join(ENCODINGS)})')
    base, channels = spec
    height = _as_int('height', msg.height, encoding)
    width = _as_int('width', msg.width, encoding)
    step = _as_int('step', msg.step, encoding)
    if height == 0 or width == 0:
        raise ImageConversionError(f'{encoding!r} image has zero size {width}x{height}')
    dtype = np.dtype(base)
    itemsize = dtype.itemsize
    pixel_bytes = itemsize * channels
    row_bytes = width * pixel_bytes
    if step < row_bytes:
        raise ImageConversionError(
            f'{encoding!r} image {width}x{height}: step {step} < width * {pixel_bytes} bytes '
            f'per pixel = {row_bytes}')
    needed = step * height
    buf = _byte_buffer(msg.data, encoding)
    if buf.size < needed:
        raise ImageConversionError(
            f'{encoding!r} image {width}x{height} step {step}: expected {needed} bytes of data, '
            f'got {buf.size}')
    big = bool(msg.is_bigendian)
    if itemsize > 1:
        dtype = dtype.newbyteorder('>' if big else '<')
    shape: tuple[int, ...]
    strides: tuple[int, ...]
    if channels == 1:
        shape, strides = (height, width), (step, itemsize)
    else:
        shape, strides = (height, width, channels), (step, pixel_bytes, itemsize)
    view = np.ndarray(shape=shape, dtype=dtype, buffer=buf, offset=0, strides=strides)
    if itemsize > 1 and big != _HOST_BIG_ENDIAN:
        view = view.astype(dtype.newbyteorder('='))
    view.flags.writeable = False
    return view


def image_to_bgr(msg: Image) -> np.ndarray:
    """Colour image message -> ``(H, W, 3) uint8`` BGR (owned, writable, C-contiguous).

    Supports rgb8, bgr8 (and 8UC3, taken as BGR), rgba8, bgra8 (ZED default; 8UC4 taken as
    BGRA), mono8 / 8UC1 (grey replicated), mono16 (scaled ``>> 8``) and the 8-bit Bayer mosaics
    ``bayer_{rggb,bggr,gbrg,grbg}8`` (demosaicked with OpenCV's bilinear ``cvtColor``).

    Raises
    ------
    ImageConversionError
        As :func:`image_to_array`, or for a non-colour encoding (16UC1, 32FC1).
    """
    encoding = str(msg.encoding)
    if encoding in ('16UC1', '32FC1'):
        raise ImageConversionError(f'encoding {encoding!r} is depth, not colour')
    raw = image_to_array(msg)
    if encoding in ('bgr8', '8UC3'):
        return np.array(raw, dtype=np.uint8, order='C')  # owned copy (~0.2 ms at 720p)
    if encoding == 'rgb8':
        return cv2.cvtColor(raw, cv2.COLOR_RGB2BGR)
    if encoding in ('bgra8', '8UC4'):
        return cv2.cvtColor(raw, cv2.COLOR_BGRA2BGR)
    if encoding == 'rgba8':
        return cv2.cvtColor(raw, cv2.COLOR_RGBA2BGR)
    if encoding in ('mono8', '8UC1'):
        return cv2.cvtColor(raw, cv2.COLOR_GRAY2BGR)
    if encoding == 'mono16':
        return cv2.cvtColor((raw >> 8).astype(np.uint8), cv2.COLOR_GRAY2BGR)
    code = _BAYER_TO_BGR.get(encoding)
    if code is not None:
        if msg.height < 2 or msg.width < 2:
            raise ImageConversionError(
                f'{encoding!r} image {msg.width}x{msg.height} is too small to demosaic')
        return cv2.cvtColor(np.ascontiguousarray(raw), code)
    raise ImageConversionError(f'encoding {encoding!r} has no colour conversion')


def _check_max_depth(max_depth_m: float | None) -> None:
    if max_depth_m is not None and not (math.isfinite(max_depth_m) and max_depth_m > 0):
        raise ImageConversionError(f'max_depth_m must be finite and > 0, got {max_depth_m}')


def image_to_depth_m(msg: Image, *, max_depth_m: float | None = None) -> np.ndarray:
    """Depth image message -> ``(H, W) float32`` metres, NaN invalid (REP 118).

    * ``16UC1`` / ``mono16``: millimetres, 0 invalid.
    * ``32FC1``: metres; NaN, +-Inf and values <= 0 invalid.

    Parameters
    ----------
    msg : sensor_msgs.msg.Image
        Depth image.
    max_depth_m : float, optional
        Depths beyond this (metres) become NaN.

    Returns
    -------
    numpy.ndarray
        Owned ``(H, W) float32`` array.
    """
    _check_max_depth(max_depth_m)
    encoding = str(msg.encoding)
    if encoding not in ('16UC1', 'mono16', '32FC1'):
        raise ImageConversionError(
            f'encoding {encoding!r} is not a depth encoding (16UC1, mono16, 32FC1)')
    raw = image_to_array(msg)
    if raw.dtype == np.uint16:
        depth = raw.astype(np.float32)
        depth *= np.float32(0.001)
        with np.errstate(invalid='ignore'):
            np.divide(depth, raw != 0, out=depth)  # 0 / 0 = NaN, x / 1 = x: branch-free
        if max_depth_m is None:
            return depth
    else:
        depth = raw
    cap = FLOAT32_MAX_BITS if max_depth_m is None else float32_bits(max_depth_m)
    return nan_outside(depth, 1, cap)  # NaN, +-Inf, <= 0 and beyond the cap -> NaN


def disparity_to_depth_m(msg: Any, *, max_depth_m: float | None = None) -> np.ndarray:
    """``stereo_msgs/DisparityImage`` -> ``(H, W) float32`` depth in metres, NaN invalid.

    :func:`sdp_ros.algorithms.camera.disparity_to_depth` of the message's 32FC1 image with its
    ``f``, ``t`` and ``min_disparity`` (``Z = f * |T| / d``; ``d < min_disparity``, ``d <= 0``
    and non-finite ``d`` invalid; stereo_image_proc writes ``min_disparity - 1`` into holes).

    Raises
    ------
    ImageConversionError
        Image not 32FC1 / bad geometry, or ``f <= 0``, ``|T| == 0`` or non-finite ``f``/``T``.
    """
    _check_max_depth(max_depth_m)
    image = msg.image
    if str(image.encoding) != '32FC1':
        raise ImageConversionError(
            f'disparity image encoding must be 32FC1, got {str(image.encoding)!r}')
    try:
        return disparity_to_depth(image_to_array(image), float(msg.f), float(msg.t),
                                  float(msg.min_disparity), max_depth_m=max_depth_m)
    except ImageConversionError:
        raise
    except ValueError as exc:
        raise ImageConversionError(f'disparity image: {exc}') from exc


# --------------------------------------------------------------------------- intrinsics


def camera_info_to_intrinsics(msg: CameraInfo) -> Intrinsics:
    """``sensor_msgs/CameraInfo`` -> :class:`Intrinsics` from ``K`` (row-major 3x3).

    Width / height are copied (0 = unknown, as some drivers send). ROI and binning are not
    applied: the result describes the full-resolution image that ``K`` refers to.

    Raises
    ------
    ImageConversionError
        ``K`` does not have 9 entries, or ``fx`` / ``fy`` not finite and > 0.
    """
    k = [float(v) for v in msg.k]
    if len(k) != 9:
        raise ImageConversionError(f'camera_info: K must have 9 entries, got {len(k)}')
    try:
        return Intrinsics(k[0], k[4], k[2], k[5], int(msg.width), int(msg.height),
                          str(msg.header.frame_id))
    except ValueError as exc:
        raise ImageConversionError(f'camera_info: {exc}') from exc


# --------------------------------------------------------------------------- writing


def copy_header(header: Header | None) -> Header:
    """An independent copy of ``header`` (same stamp and frame_id); empty header if None."""
    if header is None:
        return Header()
    stamp = header.stamp
    return Header(stamp=type(stamp)(sec=int(stamp.sec), nanosec=int(stamp.nanosec)),
                  frame_id=str(header.frame_id))


def array_to_image(arr: np.ndarray, encoding: str, header: Header | None) -> Image:
    """Array -> ``sensor_msgs/Image`` of ``encoding`` (no conversion, dtype must match).

    Parameters
    ----------
    arr : numpy.ndarray
        ``(H, W)`` for one-channel encodings (``(H, W, 1)`` accepted), ``(H, W, C)`` otherwise,
        dtype exactly as in :data:`ENCODINGS` (any byte order; written in host order).
    encoding : str
        One of :data:`ENCODINGS`.
    header : std_msgs.msg.Header or None
        Copied into the message (not restamped).
    """
    spec = ENCODINGS.get(encoding)
    if spec is None:
        raise ImageConversionError(f'unsupported encoding {encoding!r}')
    base, channels = spec
    arr = np.asarray(arr)
    if channels == 1 and arr.ndim == 3 and arr.shape[2] == 1:
        arr = arr[:, :, 0]
    expected_ndim = 2 if channels == 1 else 3
    if arr.ndim != expected_ndim or (channels > 1 and arr.shape[2] != channels):
        want = '(H, W)' if channels == 1 else f'(H, W, {channels})'
        raise ImageConversionError(
            f'{encoding!r}: expected array of shape {want}, got {arr.shape}')
    if arr.dtype.kind != np.dtype(base).kind or arr.dtype.itemsize != np.dtype(base).itemsize:
        raise ImageConversionError(
            f'{encoding!r}: expected dtype {np.dtype(base)}, got {arr.dtype}')
    height, width = int(arr.shape[0]), int(arr.shape[1])
    if height == 0 or width == 0:
        raise ImageConversionError(f'{encoding!r}: zero-size array {arr.shape}')
    arr = np.ascontiguousarray(arr, dtype=np.dtype(base).newbyteorder('='))
    msg = Image(header=copy_header(header), height=height, width=width, encoding=encoding,
                is_bigendian=int(_HOST_BIG_ENDIAN), step=width * arr.dtype.itemsize * channels)
    set_image_data(msg, arr)
    return msg


def set_image_data(msg: Any, arr: np.ndarray) -> None:
    """Store the bytes of the C-contiguous ``arr`` as ``msg.data`` with a single copy.

    The generated ``data`` setter copies any value into a new ``array.array('B')`` (and
    ``Image(data=arr.tobytes())`` copies three times: ``tobytes``, the constructor's
    ``array.array``, the setter). This builds the ``array.array`` once from ``arr``'s buffer and
    stores it in the field's slot (``_data``, the rosidl-generated storage behind the property
    since ROS 2 Dashing), which is what the setter would have stored. Falls back to the setter
    for message classes without that slot.
    """
    data = array.array('B')
    data.frombytes(np.ascontiguousarray(arr).data.cast('B'))
    if '_data' in getattr(type(msg), '__slots__', ()):
        msg._data = data
    else:
        msg.data = data


_FROM_BGR = {
    'bgr8': None,
    'rgb8': cv2.COLOR_BGR2RGB,
    'bgra8': cv2.COLOR_BGR2BGRA,
    'rgba8': cv2.COLOR_BGR2RGBA,
    'mono8': cv2.COLOR_BGR2GRAY,
}


def bgr_to_image(arr: np.ndarray, header: Header | None, encoding: str = 'bgr8') -> Image:
    """``(H, W, 3) uint8`` BGR -> Image in ``encoding`` (bgr8, rgb8, bgra8, rgba8 or mono8)."""
    if encoding not in _FROM_BGR:
        raise ImageConversionError(
            f'bgr_to_image: unsupported encoding {encoding!r} (use {", ".join(_FROM_BGR)})')
    arr = np.asarray(arr)
    if arr.ndim != 3 or arr.shape[2] != 3 or arr.dtype != np.uint8:
        raise ImageConversionError(
            f'bgr_to_image: expected (H, W, 3) uint8, got {arr.shape} {arr.dtype}')
    code = _FROM_BGR[encoding]
    if code is not None and arr.size:
        arr = cv2.cvtColor(np.ascontiguousarray(arr), code)
    return array_to_image(arr, encoding, header)


def mono8_to_image(arr: np.ndarray, header: Header | None) -> Image:
    """``(H, W) uint8`` -> mono8 Image."""
    return array_to_image(arr, 'mono8', header)


def mono16_to_image(arr: np.ndarray, header: Header | None) -> Image:
    """``(H, W) uint16`` -> mono16 Image."""
    return array_to_image(arr, 'mono16', header)


def float32_to_image(arr: np.ndarray, header: Header | None) -> Image:
    """``(H, W)`` float array (e.g. depth in metres, NaN invalid) -> 32FC1 Image.

    Any floating dtype is cast to float32; other dtypes are rejected.
    """
    arr = np.asarray(arr)
    if arr.dtype.kind != 'f':
        raise ImageConversionError(f'float32_to_image: expected a float array, got {arr.dtype}')
    return array_to_image(arr.astype(np.float32, copy=False), '32FC1', header)


def crop_camera_info(info_or_intrinsics: CameraInfo | Intrinsics, header: Header | None,
                     x: int, y: int, w: int, h: int, full_width: int,
                     full_height: int) -> CameraInfo:
    """CameraInfo describing a crop, following image_proc's ``crop_decimate`` convention.

    The result is the CameraInfo of the *full* camera (``width = full_width``, ``height =
    full_height``; ``K, D, R, P``, distortion model copied from ``info`` if one is given) whose
    ``roi`` holds the crop: as image_proc does, ``binning = max(binning_in, 1)`` (decimation 1),
    ``roi.x_offset += x * binning_x``, ``roi.y_offset += y * binning_y``,
    ``roi.width = w * binning_x``, ``roi.height = h * binning_y`` and ``roi.do_rectify = True``
    when the crop is smaller than the full image. From :class:`Intrinsics`, ``D`` is five zeros
    (plumb_bob, rectified), ``R`` identity and ``P = [K | 0]``.

    Parameters
    ----------
    info_or_intrinsics : sensor_msgs.msg.CameraInfo or Intrinsics
        Calibration of the full image.
    header : std_msgs.msg.Header or None
        Header of the crop (copied, not restamped).
    x, y, w, h : int
        Crop rectangle, pixels of the full image, x/y of the top-left corner.
    full_width, full_height : int
        Size of the full image.
    """
    vals = [x, y, w, h, full_width, full_height]
    if any(isinstance(v, bool) or not isinstance(v, (int, np.integer)) for v in vals):
        raise ImageConversionError(f'crop_camera_info: integer arguments required, got {vals}')
    x, y, w, h, full_width, full_height = (int(v) for v in vals)
    if full_width <= 0 or full_height <= 0:
        raise ImageConversionError(
            f'crop_camera_info: full size must be > 0, got {full_width}x{full_height}')
    if x < 0 or y < 0 or w <= 0 or h <= 0 or x + w > full_width or y + h > full_height:
        raise ImageConversionError(
            f'crop_camera_info: crop (x={x}, y={y}, w={w}, h={h}) is not inside the '
            f'{full_width}x{full_height} image')
    out = CameraInfo()
    out.header = copy_header(header)
    out.width = full_width
    out.height = full_height
    src = info_or_intrinsics
    if isinstance(src, Intrinsics):
        k = [src.fx, 0.0, src.cx, 0.0, src.fy, src.cy, 0.0, 0.0, 1.0]
        out.k = k
        out.d = [0.0] * 5
        out.distortion_model = 'plumb_bob'
        out.r = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
        out.p = [src.fx, 0.0, src.cx, 0.0, 0.0, src.fy, src.cy, 0.0, 0.0, 0.0, 1.0, 0.0]
        bx = by = 1
        x0 = y0 = 0
        do_rectify = False
    else:
        out.k = [float(v) for v in src.k]
        out.d = [float(v) for v in src.d]
        out.distortion_model = str(src.distortion_model)
        out.r = [float(v) for v in src.r]
        out.p = [float(v) for v in src.p]
        bx = max(int(src.binning_x), 1)
        by = max(int(src.binning_y), 1)
        x0 = int(src.roi.x_offset)
        y0 = int(src.roi.y_offset)
        do_rectify = bool(src.roi.do_rectify)
    out.binning_x = bx
    out.binning_y = by
    out.roi.x_offset = x0 + x * bx
    out.roi.y_offset = y0 + y * by
    out.roi.width = w * bx
    out.roi.height = h * by
    out.roi.do_rectify = do_rectify or (w != full_width or h != full_height)
    return out


# --------------------------------------------------------------------------- compressed transports
#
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
    data = _byte_buffer(msg.data, what)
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
        code = _BAYER_TO_BGR.get(raw_enc)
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
    _check_max_depth(max_depth_m)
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
