"""Messages of sdp_ros bags: the rosbags type store, message builders and decoders, CDR codec.

Bags are written and read without a ROS installation, so every message is built and
(de)serialised with the *rosbags* type store for ROS 2 Jazzy (:data:`TYPESTORE`); this module
builds the messages the generators write (images, compressed transports, camera info,
disparity, clock), decodes images with the one converter of :mod:`sdp_ros.messages.image_io`,
and turns every failure into :class:`BagError`, the one error type of the bag modules, so CLIs
can print one line and exit non-zero. Pure module (no rclpy).
"""
from __future__ import annotations

from collections.abc import Callable, Iterator
from pathlib import Path
import sys
from typing import Any

import numpy as np

from sdp_ros.algorithms.camera import Intrinsics
from sdp_ros.messages import compressed, image_io

try:  # pragma: no cover - import guard
    from rosbags.typesys import Stores, get_typestore
except ImportError as exc:  # pragma: no cover
    raise ImportError('sdp_ros.data.bag_messages needs the "rosbags" package '
                      '(pip install rosbags)') from exc

__all__ = [
    'BagError', 'CAMERA_INFO', 'CLOCK', 'COLOR_DECODERS', 'COMPRESSED', 'DEPTH_DECODERS',
    'DISPARITY', 'IMAGE', 'TYPESTORE',
    'camera_info_msg', 'clock_msg', 'color_to_bgr', 'compressed_depth_msg',
    'compressed_image_msg', 'compressed_mono_msg', 'decode_or_bag_error', 'deserialize',
    'disparity_msg', 'header_msg', 'image_msg', 'image_to_array', 'message_definition',
    'one_line', 'stamp_to_ns',
]

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
# rosbags type store used for every message in sdp_ros bags.

IMAGE = 'sensor_msgs/msg/Image'
COMPRESSED = 'sensor_msgs/msg/CompressedImage'
CAMERA_INFO = 'sensor_msgs/msg/CameraInfo'
DISPARITY = 'stereo_msgs/msg/DisparityImage'
CLOCK = 'rosgraph_msgs/msg/Clock'

_TYPES = TYPESTORE.types
_Header = _TYPES['std_msgs/msg/Header']
_Time = _TYPES['builtin_interfaces/msg/Time']
_Image = _TYPES[IMAGE]
_Compressed = _TYPES[COMPRESSED]
_CameraInfo = _TYPES[CAMERA_INFO]
_Roi = _TYPES['sensor_msgs/msg/RegionOfInterest']
_Disparity = _TYPES[DISPARITY]
_Clock = _TYPES[CLOCK]

# encoding -> (dtype, channels)
_ENCODINGS: dict[str, tuple[str, int]] = {
    'bgra8': ('uint8', 4), 'rgba8': ('uint8', 4), 'bgr8': ('uint8', 3), 'rgb8': ('uint8', 3),
    'mono8': ('uint8', 1), '8UC1': ('uint8', 1), 'mono16': ('uint16', 1), '16UC1': ('uint16', 1),
    '32FC1': ('float32', 1),
}


class BagError(Exception):
    """A bag is missing, corrupt, truncated or lacks what the caller needs."""


def one_line(exc: BaseException) -> str:
    """First line of an exception's message (YAML / MCAP errors span several lines)."""
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__



# --------------------------------------------------------------------------- message building


def _time(stamp_ns: int) -> Any:
    stamp_ns = int(stamp_ns)
    if stamp_ns < 0:
        raise ValueError(f'stamp_ns must be >= 0, got {stamp_ns}')
    return _Time(sec=stamp_ns // 1_000_000_000, nanosec=stamp_ns % 1_000_000_000)


def header_msg(stamp_ns: int, frame_id: str) -> Any:
    """``std_msgs/Header`` with ``stamp`` = ``stamp_ns`` (nanoseconds since epoch)."""
    return _Header(stamp=_time(stamp_ns), frame_id=str(frame_id))


def stamp_to_ns(stamp: Any) -> int:
    """``builtin_interfaces/Time`` (any implementation with ``sec``/``nanosec``) -> ns."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def image_msg(array: np.ndarray, encoding: str, stamp_ns: int, frame_id: str) -> Any:
    """Build a rosbags ``sensor_msgs/Image`` from an array already in ``encoding`` order.

    Parameters
    ----------
    array : ndarray, shape (H, W) or (H, W, C)
        Pixel data; dtype and channel count must match ``encoding`` (e.g. ``bgra8`` ->
        ``(H, W, 4) uint8``, ``32FC1`` -> ``(H, W) float32``, ``mono16`` -> ``(H, W) uint16``).
    encoding : str
        ROS image encoding; see ``sensor_msgs/image_encodings.hpp``.
    """
    if encoding not in _ENCODINGS:
        raise ValueError(f'unsupported encoding {encoding!r}')
    dtype, channels = _ENCODINGS[encoding]
    arr = np.ascontiguousarray(array)
    if arr.dtype != np.dtype(dtype):
        raise ValueError(f'{encoding} needs dtype {dtype}, got {arr.dtype}')
    shape_ok = arr.ndim == 2 if channels == 1 else (arr.ndim == 3 and arr.shape[2] == channels)
    if channels == 1 and arr.ndim == 3 and arr.shape[2] == 1:
        arr, shape_ok = arr[:, :, 0], True
    if not shape_ok:
        raise ValueError(f'{encoding} needs {channels} channel(s), got shape {arr.shape}')
    arr = arr.astype(arr.dtype.newbyteorder('<'), copy=False)
    height, width = arr.shape[:2]
    return _Image(
        header=header_msg(stamp_ns, frame_id), height=height, width=width, encoding=encoding,
        is_bigendian=0, step=width * channels * arr.dtype.itemsize,
        data=np.frombuffer(arr.tobytes(), dtype=np.uint8),
    )


def compressed_image_msg(bgr: np.ndarray, stamp_ns: int, frame_id: str, codec: str = 'jpeg',
                         **kwargs: Any) -> Any:
    """rosbags ``sensor_msgs/CompressedImage`` of the ``compressed`` transport (JPEG / PNG).

    ``kwargs`` go to :func:`sdp_ros.messages.compressed.encode_compressed` (``source_encoding``,
    ``jpeg_quality``, ``png_level``).
    """
    fmt, data = compressed.encode_compressed(bgr, codec, **kwargs)
    return _Compressed(header=header_msg(stamp_ns, frame_id), format=fmt,
                       data=np.frombuffer(data, dtype=np.uint8))


def compressed_mono_msg(array: np.ndarray, encoding: str, stamp_ns: int, frame_id: str) -> Any:
    """rosbags ``sensor_msgs/CompressedImage``: lossless PNG of a mono8 / mono16 image."""
    fmt, data = compressed.encode_compressed_mono(array, encoding)
    return _Compressed(header=header_msg(stamp_ns, frame_id), format=fmt,
                       data=np.frombuffer(data, dtype=np.uint8))


def compressed_depth_msg(depth: np.ndarray, encoding: str, stamp_ns: int, frame_id: str,
                         **kwargs: Any) -> Any:
    """rosbags ``sensor_msgs/CompressedImage`` of the ``compressedDepth`` transport.

    ``depth`` is uint16 mm for ``16UC1``, float metres for ``32FC1``; ``kwargs`` go to
    :func:`sdp_ros.messages.compressed.encode_compressed_depth`.
    """
    fmt, data = compressed.encode_compressed_depth(depth, encoding, **kwargs)
    return _Compressed(header=header_msg(stamp_ns, frame_id), format=fmt,
                       data=np.frombuffer(data, dtype=np.uint8))


def camera_info_msg(camera: Intrinsics, stamp_ns: int, frame_id: str | None = None) -> Any:
    """Rectified, distortion-free ``sensor_msgs/CameraInfo`` of ``camera``.

    ``P[3] = -fx * T`` is left at 0 (this is the left / reference camera); the baseline is
    carried by ``DisparityImage.t`` and the ground-truth sidecar.
    """
    fx, fy, cx, cy = float(camera.fx), float(camera.fy), float(camera.cx), float(camera.cy)
    return _CameraInfo(
        header=header_msg(stamp_ns, frame_id or camera.frame_id),
        height=int(camera.height), width=int(camera.width), distortion_model='plumb_bob',
        d=np.zeros(5, dtype=np.float64),
        k=np.array([fx, 0, cx, 0, fy, cy, 0, 0, 1], dtype=np.float64),
        r=np.array([1, 0, 0, 0, 1, 0, 0, 0, 1], dtype=np.float64),
        p=np.array([fx, 0, cx, 0, 0, fy, cy, 0, 0, 0, 1, 0], dtype=np.float64),
        binning_x=0, binning_y=0,
        roi=_Roi(x_offset=0, y_offset=0, height=0, width=0, do_rectify=False),
    )


def disparity_msg(
    disparity_px: np.ndarray, camera: Intrinsics, baseline_m: float, stamp_ns: int, *,
    min_disparity: float = 0.0, max_disparity: float | None = None, delta_d: float = 1.0 / 16,
    valid_window: tuple[int, int, int, int] | None = None, frame_id: str | None = None,
) -> Any:
    """``stereo_msgs/DisparityImage`` (``32FC1`` pixels) with ``f = fx`` and ``T = baseline_m``.

    Holes must be encoded as values ``<= min_disparity`` (0.0 by convention) or non-finite.
    ``valid_window`` is ``(x, y, w, h)``; default the full image.
    """
    disp = np.asarray(disparity_px, dtype=np.float32)
    h, w = disp.shape
    if max_disparity is None:
        finite = disp[np.isfinite(disp)]
        max_disparity = float(np.ceil(finite.max())) if finite.size else 0.0
    vx, vy, vw, vh = valid_window if valid_window is not None else (0, 0, w, h)
    fid = frame_id or camera.frame_id
    return _Disparity(
        header=header_msg(stamp_ns, fid),
        image=image_msg(disp, '32FC1', stamp_ns, fid),
        f=float(camera.fx), t=float(baseline_m),
        valid_window=_Roi(x_offset=int(vx), y_offset=int(vy), height=int(vh), width=int(vw),
                          do_rectify=False),
        min_disparity=float(min_disparity), max_disparity=float(max_disparity),
        delta_d=float(delta_d),
    )


def clock_msg(stamp_ns: int) -> Any:
    """``rosgraph_msgs/Clock``."""
    return _Clock(clock=_time(stamp_ns))


# --------------------------------------------------------------------------- decoding


def image_to_array(msg: Any) -> np.ndarray:
    """Decode a (rosbags or rclpy) ``sensor_msgs/Image`` into an array in its own encoding.

    Returns ``(H, W)`` for one-channel encodings, ``(H, W, C)`` otherwise, native byte order,
    writeable. The decoding is :func:`sdp_ros.messages.image_io.image_to_array` (the one
    converter); its errors become :class:`BagError`.
    """
    try:
        return image_io.image_to_array(msg).copy()
    except image_io.ImageConversionError as exc:
        raise BagError(str(exc)) from None


def decode_or_bag_error(fn: Callable[[Any], np.ndarray], msg: Any) -> np.ndarray:
    """``fn(msg)`` with :class:`image_io.ImageConversionError` raised as :class:`BagError`."""
    try:
        return fn(msg)
    except image_io.ImageConversionError as exc:
        raise BagError(str(exc)) from None


def color_to_bgr(msg: Any) -> np.ndarray:
    """Colour image message -> ``(H, W, 3) uint8`` BGR (via :func:`image_io.image_to_bgr`)."""
    return decode_or_bag_error(image_io.image_to_bgr, msg)


#: Decoders of colour / depth images by message type (raw or compressed transport).
COLOR_DECODERS = {IMAGE: image_io.image_to_bgr, COMPRESSED: compressed.compressed_to_bgr}
DEPTH_DECODERS = {IMAGE: image_io.image_to_depth_m,
                  COMPRESSED: compressed.compressed_depth_to_depth_m}


# --------------------------------------------------------------------------- CDR codec


def deserialize(data: bytes, msgtype: str) -> Any:
    """CDR bytes -> rosbags message (raises :class:`BagError` on garbage)."""
    try:
        return TYPESTORE.deserialize_cdr(data, msgtype)
    except Exception as exc:
        raise BagError(f'cannot decode {msgtype}: {one_line(exc)}') from None


def _share_dirs() -> list[Path]:
    """``share/`` directories holding installed ROS interface files (ament prefixes first)."""
    import os
    dirs = [Path(p) / 'share' for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep)
            if p]
    dirs.append(Path(sys.prefix) / 'share')  # ROS wheels install their .msg files there
    return dirs


def message_definition(msgtype: str) -> str:
    """Full ``ros2msg`` definition of ``msgtype`` (with its dependencies, ``MSG:`` sections).

    The text rosbag2 / MCAP embed as the schema (Foxglove, the mcap ROS 2 decoder and rosbags
    decode from it). Types the rosbags Jazzy store lacks (e.g. ``vision_msgs``) are read from
    the installed ``share/<package>/msg/<Type>.msg`` files, with their dependencies, and added
    to :data:`TYPESTORE`. Raises :class:`BagError` for a type not found.
    """
    _register(msgtype, set())
    text, _ = TYPESTORE.generate_msgdef(msgtype, ros_version=2)
    return str(text)


def _register(msgtype: str, seen: set[str]) -> None:
    from rosbags.typesys import get_types_from_msg
    if msgtype in TYPESTORE.types or msgtype in seen:
        return
    seen.add(msgtype)
    pkg, _, name = msgtype.split('/')
    for share in _share_dirs():
        path = share / pkg / 'msg' / f'{name}.msg'
        if path.is_file():
            types = get_types_from_msg(path.read_text(encoding='utf-8'), msgtype)
            break
    else:
        raise BagError(f'no message definition for {msgtype} (looked in '
                       f'{", ".join(str(d) for d in _share_dirs())})')
    fields = types[msgtype][1]
    for field_def in fields:
        for dep in _field_types(field_def[1]):
            _register(dep, seen)
    TYPESTORE.register(types)


def _field_types(desc: Any) -> Iterator[str]:
    """Message type names a rosbags field description refers to."""
    if isinstance(desc, tuple):
        for part in desc:
            yield from _field_types(part)
    elif isinstance(desc, str) and desc.count('/') == 2:
        yield desc
