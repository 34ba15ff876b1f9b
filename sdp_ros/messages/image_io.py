"""Conversion between raw ``sensor_msgs/Image`` messages and numpy arrays.

:func:`image_to_array` is the one decoder of an Image's bytes (validated before anything is
read, then a zero-copy view); the colour and depth readers build on it and return owned arrays
in the package's conventions (``(H, W, 3) uint8`` BGR; ``(H, W) float32`` metres with NaN
invalid, also from a ``stereo_msgs/DisparityImage``), and the writers build messages from arrays
with one copy of the bytes and a copy of the header. :class:`ImageConversionError`, raised for
every message that cannot be converted, is defined here and shared by
:mod:`sdp_ros.messages.camera_info` and :mod:`sdp_ros.messages.compressed`. Message types
only, no rclpy, so that the nodes and the bag readers decode through the same code.
"""
from __future__ import annotations

import array
import math
import sys
from typing import Any

import cv2
import numpy as np
from sensor_msgs.msg import Image
from std_msgs.msg import Header

from sdp_ros.algorithms.camera import (
    FLOAT32_MAX_BITS,
    disparity_to_depth,
    float32_bits,
    nan_outside,
)

__all__ = [
    'ENCODINGS',
    'ImageConversionError',
    'array_to_image',
    'bgr_to_image',
    'copy_header',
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
# Shared with the compressed transport (a PNG of a Bayer mosaic).
#: ROS Bayer encoding -> OpenCV demosaicking code to BGR.
BAYER_TO_BGR = {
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


def byte_buffer(data: Any, encoding: str) -> np.ndarray:
    """``data`` as a flat uint8 array without copying (bytes, array.array, memoryview, ndarray).

    ``encoding`` names the message in the error (the compressed transports pass their format).
    """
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

    Notes
    -----
    The declared geometry is validated before anything is read or allocated:

    * ``encoding`` must be one of :data:`ENCODINGS`;
    * ``height``, ``width``, ``step`` are non-negative integers (not bool); ``height == 0`` or
      ``width == 0`` is an error (zero-size image);
    * ``step >= width * bytes_per_pixel``;
    * ``len(data) >= step * height``. Bytes beyond ``step * height`` are ignored (only the first
      ``step * height`` bytes are ever read), so a buffer with trailing slack is accepted, while
      an absurd declared size (e.g. ``height = width = 10**9`` with 10 bytes of data) is
      rejected by integer arithmetic alone, without allocating.

    The view is ``np.frombuffer`` of ``msg.data`` with explicit strides that honour ``step``
    padding. Multi-byte data whose ``is_bigendian`` differs from the host is byte-swapped, the
    only case that copies.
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
    buf = byte_buffer(msg.data, encoding)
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
    code = BAYER_TO_BGR.get(encoding)
    if code is not None:
        if msg.height < 2 or msg.width < 2:
            raise ImageConversionError(
                f'{encoding!r} image {msg.width}x{msg.height} is too small to demosaic')
        return cv2.cvtColor(np.ascontiguousarray(raw), code)
    raise ImageConversionError(f'encoding {encoding!r} has no colour conversion')


def check_max_depth(max_depth_m: float | None) -> None:
    """Raise :class:`ImageConversionError` unless ``max_depth_m`` is None or finite and > 0."""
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
    check_max_depth(max_depth_m)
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
    check_max_depth(max_depth_m)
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

    Notes
    -----
    The array's bytes are copied once (:func:`set_image_data`); the message does not share
    memory with ``arr``.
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

