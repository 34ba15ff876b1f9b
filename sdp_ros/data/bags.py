"""rosbag2 (MCAP) reading and writing for sdp_ros: the one module that owns bags.

Pure module (no rclpy). Messages are built and (de)serialised with the *rosbags* type store
for ROS 2 Jazzy, so bags can be written and evaluated without a ROS installation.

Bag layout
----------
Every bag is a rosbag2 directory (format version 9, as rosbag2 Jazzy writes it), MCAP storage
with zstd chunk compression (``ros2 bag record --storage mcap --storage-preset-profile
zstd_fast`` equivalent) or sqlite3 storage (``--storage sqlite3``, uncompressed: the image
payloads are compressed by their transport)::

    <bag>/metadata.yaml
    <bag>/<bag>.mcap | <bag>/<bag>.db3
    <bag>/ground_truth.json      # sidecar, ignored by ros2 bag / rosbags readers

Every topic's ``offered_qos_profiles`` holds the profile the camera driver would have offered
(:data:`OFFERED_QOS`: reliable, volatile, keep last 10), so ``ros2 bag play`` offers that QoS;
rosbags leaves the list empty unless told (rosbag2 then falls back to its default offer).

Four sensor styles are written (see :mod:`sdp_ros.data.bag_gen`):

``zed``
    ``/zed/zed_node/rgb/color/rect/image`` (``bgra8``) + ``.../rgb/color/rect/camera_info``,
    ``/zed/zed_node/depth/depth_registered`` (``32FC1`` metres, NaN invalid) +
    ``.../depth/camera_info``; frame ``zed_left_camera_frame_optical``.
``bumblebee``
    ``/camera/left/image_rect_color`` (``rgb8``) + ``/camera/left/camera_info``,
    ``/camera/disparity`` (``stereo_msgs/DisparityImage``, ``32FC1`` pixels, ``f``/``T`` set;
    values ``<= min_disparity`` or non-finite are holes).
``realsense``
    ``/camera/camera/color/image_raw`` (``rgb8``) + ``.../color/camera_info``,
    ``/camera/camera/aligned_depth_to_color/image_raw`` (``16UC1`` mm, 0 invalid) +
    ``.../aligned_depth_to_color/camera_info``; frame ``camera_color_optical_frame``.
``kinect``
    OpenNI2 with depth registration: ``/camera/rgb/image_raw`` (``rgb8``) +
    ``/camera/rgb/camera_info``, ``/camera/depth_registered/image_raw`` (``16UC1`` mm) +
    ``/camera/depth_registered/camera_info``; frame ``camera_rgb_optical_frame``.

Any colour / depth topic may instead be recorded with image_transport's compressed transports:
``<topic>/compressed`` (``sensor_msgs/CompressedImage``, JPEG or PNG) and
``<topic>/compressedDepth`` (12-byte ConfigHeader + PNG); the layouts are in
:mod:`sdp_ros.messages.image_io`. :func:`iter_frames` decodes either.

Ground truth
------------
* ``/ground_truth/instance_mask``: ``sensor_msgs/Image`` ``mono16``, 0 = background,
  k = visible pixels of the object with ``instance_id == k``; same header (stamp, frame_id)
  as the colour frame it annotates.
* ``/ground_truth/salient_mask``: ``sensor_msgs/Image`` ``mono8``, 255 = salient, 0 = not
  (desk bags only), same header as the colour frame.
* ``ground_truth.json`` (UTF-8, sorted keys, written deterministically)::

      {
        "format": "sdp_ros.ground_truth/1",
        "name": "zed_corridor", "style": "zed" | "bumblebee", "source": "...",
        "camera": {"width", "height", "fx", "fy", "cx", "cy", "frame_id", "baseline_m"},
        "topics": {"color", "color_info", "depth", "depth_info"?, "disparity"?,
                   "instance_mask"?, "salient_mask"?},
        "frames": {"<stamp_ns>": {"objects": [SynthObject.to_json(), ...],
                                  "meta": {...}}, ...}
      }

  ``frames`` is keyed by the decimal header stamp in nanoseconds, shared by every message
  of that frame. Read it with :func:`read_ground_truth`; iterate decoded frames with
  :func:`iter_frames`.

Errors
------
Missing, corrupt or truncated bags raise :class:`BagError` with a one-line message; CLIs print
it and exit non-zero without a traceback.
"""
from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
import json
from pathlib import Path
import shutil
import sys
from typing import Any

import numpy as np

from sdp_ros.data.synth_common import SynthCamera, SynthObject
from sdp_ros.messages import compressed, image_io, topics

try:  # pragma: no cover - import guard
    from rosbags.interfaces import (
        Connection,
        Qos,
        QosDurability,
        QosHistory,
        QosLiveliness,
        QosReliability,
        QosTime,
    )
    from rosbags.rosbag2 import Reader, Writer
    from rosbags.rosbag2.enums import CompressionFormat, CompressionMode, StoragePlugin
    from rosbags.typesys import Stores, get_typestore
    if sys.version_info >= (3, 14):  # the zstd module rosbags itself uses
        from compression import zstd as _zstd
    else:
        from backports import zstd as _zstd
except ImportError as exc:  # pragma: no cover
    raise ImportError('sdp_ros.data.bags needs the "rosbags" package '
                      '(pip install rosbags)') from exc

__all__ = [
    'BagError', 'BagWriter', 'BagFrame', 'GroundTruth', 'FrameTruth', 'TYPESTORE',
    'GT_FILENAME', 'GT_FORMAT', 'ZED_TOPICS', 'BUMBLEBEE_TOPICS', 'GT_INSTANCE_TOPIC',
    'GT_SALIENT_TOPIC', 'image_msg', 'camera_info_msg', 'disparity_msg', 'clock_msg',
    'header_msg', 'image_to_array', 'read_ground_truth', 'iter_frames',
    'read_messages', 'bag_info', 'BagInfo', 'check_bag', 'ZED_FRAME_ID', 'BUMBLEBEE_FRAME_ID',
    'stamp_to_ns', 'color_to_bgr', 'deserialize', 'detect_layout', 'REALSENSE_TOPICS',
    'KINECT_TOPICS',
    'REALSENSE_FRAME_ID', 'KINECT_FRAME_ID', 'STYLE_TOPICS', 'OFFERED_QOS', 'COMPRESSED',
    'compressed_image_msg', 'compressed_depth_msg', 'compressed_topics', 'compressed_mono_msg',
    'message_definition',
]

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
# rosbags type store used for every message in sdp_ros bags.

GT_FILENAME = 'ground_truth.json'
GT_FORMAT = 'sdp_ros.ground_truth/1'
GT_INSTANCE_TOPIC = '/ground_truth/instance_mask'
GT_SALIENT_TOPIC = '/ground_truth/salient_mask'

ZED_FRAME_ID = 'zed_left_camera_frame_optical'
ZED_TOPICS: dict[str, str] = {
    'color': '/zed/zed_node/rgb/color/rect/image',
    'color_info': '/zed/zed_node/rgb/color/rect/camera_info',
    'depth': '/zed/zed_node/depth/depth_registered',
    'depth_info': '/zed/zed_node/depth/camera_info',
    'instance_mask': GT_INSTANCE_TOPIC,
}
BUMBLEBEE_FRAME_ID = 'camera_left_optical_frame'
BUMBLEBEE_TOPICS: dict[str, str] = {
    'color': '/camera/left/image_rect_color',
    'color_info': '/camera/left/camera_info',
    'disparity': '/camera/disparity',
    'instance_mask': GT_INSTANCE_TOPIC,
    'salient_mask': GT_SALIENT_TOPIC,
}



def _from_node_names(names: dict[str, str], depth_info: str) -> dict[str, str]:
    """Bag keys of a camera layout from its node-relative remap table (messages.topics)."""
    return {'color': names['color/image'], 'color_info': names['color/camera_info'],
            'depth': names['depth/image'], 'depth_info': depth_info,
            'instance_mask': GT_INSTANCE_TOPIC, 'salient_mask': GT_SALIENT_TOPIC}


REALSENSE_FRAME_ID = 'camera_color_optical_frame'
REALSENSE_TOPICS = _from_node_names(topics.REALSENSE_TOPICS,
                                    '/camera/camera/aligned_depth_to_color/camera_info')
KINECT_FRAME_ID = 'camera_rgb_optical_frame'
KINECT_TOPICS = _from_node_names(topics.KINECT_TOPICS, '/camera/depth_registered/camera_info')
#: Topic layout (bag keys -> topics, raw transports) of each sensor style.
STYLE_TOPICS: dict[str, dict[str, str]] = {
    'zed': ZED_TOPICS, 'bumblebee': BUMBLEBEE_TOPICS, 'realsense': REALSENSE_TOPICS,
    'kinect': KINECT_TOPICS,
}


def compressed_topics(layout: dict[str, str]) -> dict[str, str]:
    """The layout with colour on ``<color>/compressed`` and depth on
    ``<depth>/compressedDepth`` (image_transport's names)."""
    out = dict(layout)
    out['color'] = topics.transport_topic(layout['color'], 'compressed')
    for key in ('instance_mask', 'salient_mask'):  # ground truth: lossless PNG
        if key in layout:
            out[key] = topics.transport_topic(layout[key], 'compressed')
    if 'depth' in layout:
        out['depth'] = topics.transport_topic(layout['depth'], 'compressedDepth')
    return out


OFFERED_QOS = Qos(
    history=QosHistory.KEEP_LAST, depth=10, reliability=QosReliability.RELIABLE,
    durability=QosDurability.VOLATILE, deadline=QosTime(sec=0, nsec=0),
    lifespan=QosTime(sec=0, nsec=0), liveliness=QosLiveliness.AUTOMATIC,
    liveliness_lease_duration=QosTime(sec=0, nsec=0), avoid_ros_namespace_conventions=False,
)
# Offered QoS written for every topic (a reliable driver publisher; durations 0 = default).

IMAGE = 'sensor_msgs/msg/Image'
COMPRESSED = 'sensor_msgs/msg/CompressedImage'
CAMERA_INFO = 'sensor_msgs/msg/CameraInfo'
DISPARITY = 'stereo_msgs/msg/DisparityImage'
CLOCK = 'rosgraph_msgs/msg/Clock'

_T = TYPESTORE.types
_Header = _T['std_msgs/msg/Header']
_Time = _T['builtin_interfaces/msg/Time']
_Image = _T[IMAGE]
_Compressed = _T[COMPRESSED]
_CameraInfo = _T[CAMERA_INFO]
_Roi = _T['sensor_msgs/msg/RegionOfInterest']
_Disparity = _T[DISPARITY]
_Clock = _T[CLOCK]

# encoding -> (dtype, channels)
_ENCODINGS: dict[str, tuple[str, int]] = {
    'bgra8': ('uint8', 4), 'rgba8': ('uint8', 4), 'bgr8': ('uint8', 3), 'rgb8': ('uint8', 3),
    'mono8': ('uint8', 1), '8UC1': ('uint8', 1), 'mono16': ('uint16', 1), '16UC1': ('uint16', 1),
    '32FC1': ('float32', 1),
}


class BagError(Exception):
    """A bag is missing, corrupt, truncated or lacks what the caller needs."""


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


def camera_info_msg(camera: SynthCamera, stamp_ns: int, frame_id: str | None = None) -> Any:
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
    disparity_px: np.ndarray, camera: SynthCamera, stamp_ns: int, *,
    min_disparity: float = 0.0, max_disparity: float | None = None, delta_d: float = 1.0 / 16,
    valid_window: tuple[int, int, int, int] | None = None, frame_id: str | None = None,
) -> Any:
    """``stereo_msgs/DisparityImage`` (``32FC1`` pixels) with ``f = fx`` and ``T = baseline``.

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
        f=float(camera.fx), t=float(camera.baseline_m),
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


def _bag_error(fn: Callable[[Any], np.ndarray], msg: Any) -> np.ndarray:
    """``fn(msg)`` with :class:`image_io.ImageConversionError` raised as :class:`BagError`."""
    try:
        return fn(msg)
    except image_io.ImageConversionError as exc:
        raise BagError(str(exc)) from None


def color_to_bgr(msg: Any) -> np.ndarray:
    """Colour image message -> ``(H, W, 3) uint8`` BGR (via :func:`image_io.image_to_bgr`)."""
    return _bag_error(image_io.image_to_bgr, msg)


#: Decoders of colour / depth / label images by message type (raw or compressed transport).
_COLOR_DECODERS = {IMAGE: image_io.image_to_bgr, COMPRESSED: compressed.compressed_to_bgr}
_DEPTH_DECODERS = {IMAGE: image_io.image_to_depth_m,
                   COMPRESSED: compressed.compressed_depth_to_depth_m}


# --------------------------------------------------------------------------- writer


def _compression_mode(compression: str | None) -> CompressionMode:
    if compression in (None, '', 'none'):
        return CompressionMode.NONE
    if compression == 'zstd':
        return CompressionMode.STORAGE
    raise ValueError(f"compression must be 'zstd' or 'none', got {compression!r}")


class BagWriter:
    """Write an MCAP rosbag2 (version 9) with deterministic content.

    The bag holds no wall-clock time: rosbags writes only message timestamps into the MCAP
    file and ``metadata.yaml``, and ``ground_truth.json`` is dumped with sorted keys, so the
    same inputs give bit-identical files (for a fixed rosbags / zstd version).

    Parameters
    ----------
    path : path-like
        Bag directory to create; must not exist.
    compression : {'zstd', 'none'}
        ``'zstd'``: MCAP chunk compression (``CompressionMode.STORAGE``), readable by
        ``ros2 bag`` and rosbags' Reader.
    level : int
        zstd level (1..22) of the chunk compression; rosbags' default is 3, the committed
        bags use 19 (slower to write, ~20 % smaller, same read speed).
    storage : {'mcap', 'sqlite3'}
        rosbag2 storage plugin; ``'sqlite3'`` (``.db3``) is written uncompressed (rosbag2
        compresses sqlite3 bags per file or message only, with its compression plugin).

    Examples
    --------
    >>> with BagWriter('out/x') as bag:                                 # doctest: +SKIP
    ...     bag.write_image('/img', bgr, 'bgr8', stamp_ns, 'cam')
    """

    def __init__(self, path: str | Path, compression: str | None = 'zstd',
                 level: int = 3, storage: str = 'mcap') -> None:
        self.path = Path(path)
        if storage not in ('mcap', 'sqlite3'):
            raise ValueError(f"storage must be 'mcap' or 'sqlite3', got {storage!r}")
        self._storage = StoragePlugin.MCAP if storage == 'mcap' else StoragePlugin.SQLITE3
        self._mode = _compression_mode(compression)
        if storage == 'sqlite3' and self._mode != CompressionMode.NONE:
            raise ValueError("sqlite3 bags are written with compression='none'")
        if not 1 <= int(level) <= 22:
            raise ValueError(f'zstd level must be in 1..22, got {level}')
        self._level = int(level)
        self._writer: Writer | None = None
        self._connections: dict[str, Connection] = {}
        self._gt: dict[str, Any] | None = None
        self._gt_frames: dict[int, dict[str, Any]] = {}

    # context manager
    def __enter__(self) -> BagWriter:
        self.open()
        return self

    def __exit__(self, exc_type: Any, exc: Any, tb: Any) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()

    def open(self) -> None:
        if self.path.exists():
            raise BagError(f'{self.path} exists already; remove it first')
        writer = Writer(self.path, version=9, storage_plugin=self._storage)
        if self._mode != CompressionMode.NONE:
            writer.set_compression(self._mode, CompressionFormat.ZSTD)
        writer.open()
        storage = writer.storage
        if self._mode == CompressionMode.STORAGE and getattr(storage, 'compression', '') == 'zstd':
            level = self._level
            # rosbags' McapWriter compresses chunks with zstd.compress(x) (level 3); same codec,
            # chosen level (the output stays a standard zstd frame).
            storage.compressor = lambda data: _zstd.compress(data, level=level)  # type: ignore
        self._writer = writer

    def close(self) -> None:
        if self._writer is None:
            return
        self._writer.close()
        self._writer = None
        if self._gt is not None:
            gt = dict(self._gt)
            gt['frames'] = {str(k): v for k, v in sorted(self._gt_frames.items())}
            text = json.dumps(gt, sort_keys=True, indent=1, allow_nan=False)
            (self.path / GT_FILENAME).write_text(text + '\n', encoding='utf-8')

    def abort(self) -> None:
        """Stop writing and delete the partial bag."""
        if self._writer is not None:
            try:
                self._writer.close()
            except Exception:  # noqa: BLE001 - already failing; clean up below
                pass
            self._writer = None
        shutil.rmtree(self.path, ignore_errors=True)

    # low level
    def add_topic(self, topic: str, msgtype: str) -> Connection:
        """Register ``topic`` (idempotent); ``msgtype`` like ``'sensor_msgs/msg/Image'``."""
        if self._writer is None:
            raise BagError('bag is not open')
        conn = self._connections.get(topic)
        if conn is None:
            conn = self._writer.add_connection(topic, msgtype, typestore=TYPESTORE,
                                               offered_qos_profiles=[OFFERED_QOS])
            self._connections[topic] = conn
        elif conn.msgtype != msgtype:
            raise BagError(f'{topic} already registered as {conn.msgtype}, not {msgtype}')
        return conn

    def write(self, topic: str, timestamp_ns: int, msg: Any) -> None:
        """Serialise rosbags message ``msg`` to CDR and write it with log time ``timestamp_ns``."""
        conn = self.add_topic(topic, msg.__msgtype__)
        data = TYPESTORE.serialize_cdr(msg, msg.__msgtype__)
        assert self._writer is not None
        self._writer.write(conn, int(timestamp_ns), data)

    # helpers
    def write_image(self, topic: str, array: np.ndarray, encoding: str, stamp_ns: int,
                    frame_id: str) -> None:
        self.write(topic, stamp_ns, image_msg(array, encoding, stamp_ns, frame_id))

    def write_compressed_image(self, topic: str, bgr: np.ndarray, stamp_ns: int, frame_id: str,
                               codec: str = 'jpeg', **kwargs: Any) -> None:
        """Colour on the ``compressed`` transport (:func:`compressed_image_msg`)."""
        self.write(topic, stamp_ns, compressed_image_msg(bgr, stamp_ns, frame_id, codec,
                                                         **kwargs))

    def write_compressed_depth(self, topic: str, depth: np.ndarray, encoding: str,
                               stamp_ns: int, frame_id: str, **kwargs: Any) -> None:
        """Depth on the ``compressedDepth`` transport (:func:`compressed_depth_msg`)."""
        self.write(topic, stamp_ns, compressed_depth_msg(depth, encoding, stamp_ns, frame_id,
                                                         **kwargs))

    def write_compressed_mono(self, topic: str, array: np.ndarray, encoding: str,
                              stamp_ns: int, frame_id: str) -> None:
        """mono8 / mono16 image as a lossless PNG ``compressed`` message."""
        self.write(topic, stamp_ns, compressed_mono_msg(array, encoding, stamp_ns, frame_id))

    def write_camera_info(self, topic: str, camera: SynthCamera, stamp_ns: int) -> None:
        self.write(topic, stamp_ns, camera_info_msg(camera, stamp_ns))

    def write_disparity(self, topic: str, disparity_px: np.ndarray, camera: SynthCamera,
                        stamp_ns: int, **kwargs: Any) -> None:
        self.write(topic, stamp_ns, disparity_msg(disparity_px, camera, stamp_ns, **kwargs))

    def write_clock(self, stamp_ns: int, topic: str = '/clock') -> None:
        self.write(topic, stamp_ns, clock_msg(stamp_ns))

    # ground truth sidecar
    def set_ground_truth(self, *, name: str, style: str, camera: SynthCamera,
                         topics: dict[str, str], source: str = '') -> None:
        """Enable ``ground_truth.json`` with the bag-level fields (see module docstring)."""
        self._gt = {
            'format': GT_FORMAT, 'name': name, 'style': style, 'source': source,
            'camera': _camera_to_json(camera), 'topics': dict(topics),
        }

    def add_frame_truth(self, stamp_ns: int, objects: Iterable[SynthObject],
                        meta: dict[str, Any] | None = None) -> None:
        if self._gt is None:
            raise BagError('call set_ground_truth() before add_frame_truth()')
        self._gt_frames[int(stamp_ns)] = {
            'objects': [o.to_json() for o in objects],
            'meta': _jsonable(meta or {}),
        }


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    return value


def _camera_to_json(camera: SynthCamera) -> dict[str, Any]:
    return {
        'width': int(camera.width), 'height': int(camera.height), 'fx': float(camera.fx),
        'fy': float(camera.fy), 'cx': float(camera.cx), 'cy': float(camera.cy),
        'frame_id': camera.frame_id, 'baseline_m': float(camera.baseline_m),
    }


def _camera_from_json(d: dict[str, Any]) -> SynthCamera:
    return SynthCamera(
        width=int(d['width']), height=int(d['height']), fx=float(d['fx']), fy=float(d['fy']),
        cx=float(d['cx']), cy=float(d['cy']), frame_id=str(d['frame_id']),
        baseline_m=float(d.get('baseline_m', 0.12)),
    )


def _object_from_json(d: dict[str, Any]) -> SynthObject:
    x, y, w, h = (int(v) for v in d['bbox_xywh'])
    return SynthObject(
        instance_id=int(d['instance_id']), category=str(d['category']), bbox_xywh=(x, y, w, h),
        distance_m=float(d['distance_m']), visible_fraction=float(d['visible_fraction']),
        salient=bool(d.get('salient', False)),
    )


# --------------------------------------------------------------------------- reading


@dataclass
class FrameTruth:
    """Ground truth of one frame from ``ground_truth.json``."""

    stamp_ns: int
    objects: list[SynthObject]
    meta: dict[str, Any]


@dataclass
class GroundTruth:
    """Contents of a bag's ``ground_truth.json`` (see module docstring)."""

    name: str
    style: str
    source: str
    camera: SynthCamera
    topics: dict[str, str]
    frames: dict[int, FrameTruth]

    @property
    def stamps(self) -> list[int]:
        """Frame stamps in ns, ascending."""
        return sorted(self.frames)


@dataclass
class BagFrame:
    """One decoded frame of an sdp_ros bag (for evaluation commands).

    Attributes
    ----------
    stamp_ns : int
        Header stamp shared by the frame's messages.
    color_bgr : ndarray (H, W, 3) uint8
    depth_m : ndarray (H, W) float32, metres, NaN invalid (from depth or ``Z = f T / d``)
    instance_mask : ndarray (H, W) uint16 or None
    salient_mask : ndarray (H, W) bool or None
    objects : list of SynthObject (empty without ground truth)
    intrinsics : SynthCamera
    disparity_px : ndarray (H, W) float32 or None (Bumblebee-style bags)
    meta : dict
    """

    stamp_ns: int
    color_bgr: np.ndarray
    depth_m: np.ndarray | None
    instance_mask: np.ndarray | None
    salient_mask: np.ndarray | None
    objects: list[SynthObject]
    intrinsics: SynthCamera
    disparity_px: np.ndarray | None = None
    meta: dict[str, Any] = field(default_factory=dict)


@dataclass
class BagInfo:
    """Summary of a bag: topic -> msgtype, topic -> count, time range in ns."""

    path: Path
    topics: dict[str, str]
    counts: dict[str, int]
    start_ns: int
    end_ns: int
    message_count: int

    @property
    def duration_s(self) -> float:
        return max(0, self.end_ns - self.start_ns) / 1e9


def _one_line(exc: BaseException) -> str:
    """First line of an exception's message (YAML / MCAP errors span several lines)."""
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


#: Storage files rosbags reads on their own (no metadata.yaml): e.g. Foxglove or sdp-process
#: MCAP files.
STORAGE_SUFFIXES = ('.mcap', '.db3')


def _open_reader(bag_path: str | Path) -> Reader:
    path = Path(bag_path)
    if not path.exists():
        raise BagError(f'bag not found: {path}')
    if path.is_file() and path.suffix not in STORAGE_SUFFIXES:
        raise BagError(f'{path} is a file; pass the bag directory (containing metadata.yaml) '
                       'or a single .mcap / .db3 file')
    if path.is_dir() and not (path / 'metadata.yaml').is_file():
        files = sorted(f.name for f in path.iterdir() if f.suffix in STORAGE_SUFFIXES)
        hint = f'; to read its storage file alone pass {path / files[0]}' if files else ''
        raise BagError(f'{path} is not a rosbag2 directory (no metadata.yaml){hint}')
    reader = Reader(path)
    try:
        reader.open()
    except Exception as exc:  # rosbags raises ReaderError, struct.error, OSError...
        raise BagError(f'cannot open bag {path}: {_one_line(exc)}') from None
    return reader


def check_bag(bag_path: str | Path) -> None:
    """Raise :class:`BagError` unless the bag opens and its metadata is consistent."""
    reader = _open_reader(bag_path)
    reader.close()


def bag_info(bag_path: str | Path) -> BagInfo:
    """Topics, counts and time range of a bag (raises :class:`BagError`)."""
    reader = _open_reader(bag_path)
    try:
        topics = {c.topic: c.msgtype for c in reader.connections}
        counts: dict[str, int] = {}
        for c in reader.connections:
            counts[c.topic] = counts.get(c.topic, 0) + int(c.msgcount)
        return BagInfo(Path(bag_path), topics, counts, int(reader.start_time),
                       int(reader.end_time), int(reader.message_count))
    finally:
        reader.close()


def read_messages(
    bag_path: str | Path, topics: Iterable[str] | None = None,
) -> Iterator[tuple[str, str, int, bytes]]:
    """Yield ``(topic, msgtype, log_time_ns, cdr_bytes)`` in log-time order.

    Raises :class:`BagError` on unreadable bags or unknown ``topics`` (also mid-iteration if
    the data is truncated or corrupt).
    """
    reader = _open_reader(bag_path)
    try:
        conns = list(reader.connections)
        if topics is not None:
            wanted = set(topics)
            missing = wanted - {c.topic for c in conns}
            if missing:
                raise BagError(f'{bag_path}: no topic(s) {sorted(missing)}; bag has '
                               f'{sorted({c.topic for c in conns})}')
            conns = [c for c in conns if c.topic in wanted]
        try:
            for conn, timestamp, data in reader.messages(connections=conns):
                yield conn.topic, conn.msgtype, int(timestamp), bytes(data)
        except BagError:
            raise
        except Exception as exc:
            raise BagError(f'corrupt or truncated bag {bag_path}: {_one_line(exc)}') from None
    finally:
        reader.close()


def deserialize(data: bytes, msgtype: str) -> Any:
    """CDR bytes -> rosbags message (raises :class:`BagError` on garbage)."""
    try:
        return TYPESTORE.deserialize_cdr(data, msgtype)
    except Exception as exc:
        raise BagError(f'cannot decode {msgtype}: {_one_line(exc)}') from None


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


def read_ground_truth(bag_path: str | Path) -> GroundTruth:
    """Load ``<bag>/ground_truth.json`` (raises :class:`BagError` if missing or malformed)."""
    path = Path(bag_path)
    gt_path = path / GT_FILENAME
    if not gt_path.is_file():
        raise BagError(f'{path} has no {GT_FILENAME}')
    try:
        d = json.loads(gt_path.read_text(encoding='utf-8'))
        if d.get('format') != GT_FORMAT:
            raise BagError(f'{gt_path}: format {d.get("format")!r}, expected {GT_FORMAT!r}')
        frames = {
            int(k): FrameTruth(int(k), [_object_from_json(o) for o in v.get('objects', [])],
                               dict(v.get('meta', {})))
            for k, v in d['frames'].items()
        }
        return GroundTruth(name=str(d.get('name', path.name)), style=str(d['style']),
                           source=str(d.get('source', '')), camera=_camera_from_json(d['camera']),
                           topics=dict(d['topics']), frames=frames)
    except BagError:
        raise
    except (ValueError, KeyError, TypeError) as exc:
        raise BagError(f'malformed {gt_path}: {_one_line(exc)}') from None


def detect_layout(bag_topics: dict[str, str]) -> tuple[str, dict[str, str]]:
    """``(style, {key: topic})`` of a bag with one of the known camera layouts.

    ``bag_topics`` is topic -> msgtype (:attr:`BagInfo.topics`). Colour and depth may be on
    their raw topics or on image_transport's ``/compressed`` / ``/compressedDepth`` ones.
    Raises :class:`BagError` when no known colour topic is found.
    """
    for style, layout in STYLE_TOPICS.items():
        for candidate in (layout, compressed_topics(layout)):
            if candidate['color'] in bag_topics:
                found = {k: v for k, v in candidate.items() if v in bag_topics}
                # colour and depth transports are independent: take what the bag has
                for key in ('depth',):
                    if key in layout and key not in found:
                        for t in (layout[key], compressed_topics(layout)[key]):
                            if t in bag_topics:
                                found[key] = t
                return style, found
    raise BagError(f'no known colour topic in bag (topics: {sorted(bag_topics)})')


def _camera_from_info(msg: Any, baseline_m: float) -> SynthCamera:
    k = np.asarray(msg.k, dtype=np.float64)
    return SynthCamera(width=int(msg.width), height=int(msg.height), fx=float(k[0]),
                       fy=float(k[4]), cx=float(k[2]), cy=float(k[5]),
                       frame_id=str(msg.header.frame_id), baseline_m=baseline_m)


def iter_frames(bag_path: str | Path) -> Iterator[BagFrame]:
    """Decode a ZED- or Bumblebee-style sdp_ros bag frame by frame (stamp order).

    Messages are grouped by header stamp; a frame is yielded once its colour image is known
    and the bag moved on to a later stamp (or ended). Depth comes from the depth topic, or
    from ``Z = f * T / d`` of the ``DisparityImage`` (NaN where ``d <= min_disparity``).
    Ground truth objects/meta come from ``ground_truth.json`` when present.
    """
    info = bag_info(bag_path)
    style, layout = detect_layout(info.topics)
    try:
        gt: GroundTruth | None = read_ground_truth(bag_path)
    except BagError:
        if (Path(bag_path) / GT_FILENAME).exists():
            raise
        gt = None
    baseline = gt.camera.baseline_m if gt is not None else 0.12
    by_topic = {v: k for k, v in layout.items()}
    pending: dict[int, dict[str, Any]] = {}
    camera: SynthCamera | None = gt.camera if gt is not None else None

    def build(stamp: int, parts: dict[str, Any]) -> BagFrame | None:
        if 'color' not in parts:
            return None
        cam = camera
        if 'color_info' in parts:
            cam = _camera_from_info(parts['color_info'], baseline)
        if cam is None:
            h, w = parts['color'].shape[:2]
            cam = SynthCamera(w, h, float(w), float(w), w / 2.0, h / 2.0, '', baseline)
        ft = gt.frames.get(stamp) if gt is not None else None
        sal = parts.get('salient_mask')
        return BagFrame(
            stamp_ns=stamp, color_bgr=parts['color'], depth_m=parts.get('depth'),
            instance_mask=parts.get('instance_mask'),
            salient_mask=None if sal is None else sal > 0,
            objects=list(ft.objects) if ft else [], intrinsics=cam,
            disparity_px=parts.get('disparity'), meta=dict(ft.meta) if ft else {},
        )

    for topic, msgtype, _t, data in read_messages(bag_path, topics=list(by_topic)):
        key = by_topic[topic]
        msg = deserialize(data, msgtype)
        stamp = stamp_to_ns(msg.header.stamp)
        parts = pending.setdefault(stamp, {})
        if key == 'color':
            parts['color'] = _bag_error(_COLOR_DECODERS[msgtype], msg)
        elif key in ('color_info', 'depth_info'):
            parts[key] = msg
        elif key == 'depth':
            parts['depth'] = _bag_error(_DEPTH_DECODERS[msgtype], msg)
        elif key == 'disparity':
            disp = image_to_array(msg.image).astype(np.float32)
            parts['disparity'] = disp
            parts['depth'] = _bag_error(image_io.disparity_to_depth_m, msg)
        elif msgtype == COMPRESSED:
            parts[key] = _bag_error(compressed.compressed_to_array, msg)
        else:
            parts[key] = image_to_array(msg)
        # flush frames older than the current stamp (bags are written frame by frame)
        for old in sorted(s for s in pending if s < stamp):
            frame = build(old, pending.pop(old))
            if frame is not None:
                yield frame
    for old in sorted(pending):
        frame = build(old, pending.pop(old))
        if frame is not None:
            yield frame
