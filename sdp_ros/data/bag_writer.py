"""Writing sdp_ros bags: rosbag2 (version 9) directories with deterministic content.

The generators and ``sdp-process`` need bags that ``ros2 bag play`` accepts and that come out
bit-identical for the same inputs, so the committed bags can be regenerated and compared.
:class:`BagWriter` writes MCAP storage (zstd chunk compression at a chosen level, like
``ros2 bag record --storage mcap``) or sqlite3 storage, records the QoS a camera driver offers
on every topic (:data:`OFFERED_QOS`, so playback offers it too), and writes the ground-truth
sidecar (:mod:`sdp_ros.data.ground_truth`) on close. Pure module (no rclpy).
"""
from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path
import shutil
import sys
from typing import Any

import numpy as np

from sdp_ros.algorithms.camera import Intrinsics
from sdp_ros.data.bag_messages import (
    TYPESTORE,
    BagError,
    camera_info_msg,
    clock_msg,
    compressed_depth_msg,
    compressed_image_msg,
    compressed_mono_msg,
    disparity_msg,
    image_msg,
)
from sdp_ros.data.ground_truth import frame_record, sidecar_record, write_ground_truth
from sdp_ros.data.synth_common import SynthObject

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
    from rosbags.rosbag2 import Writer
    from rosbags.rosbag2.enums import CompressionFormat, CompressionMode, StoragePlugin
    if sys.version_info >= (3, 14):  # the zstd module rosbags itself uses
        from compression import zstd as _zstd
    else:
        from backports import zstd as _zstd
except ImportError as exc:  # pragma: no cover
    raise ImportError('sdp_ros.data.bag_writer needs the "rosbags" package '
                      '(pip install rosbags)') from exc

__all__ = ['BagWriter', 'OFFERED_QOS']

OFFERED_QOS = Qos(
    history=QosHistory.KEEP_LAST, depth=10, reliability=QosReliability.RELIABLE,
    durability=QosDurability.VOLATILE, deadline=QosTime(sec=0, nsec=0),
    lifespan=QosTime(sec=0, nsec=0), liveliness=QosLiveliness.AUTOMATIC,
    liveliness_lease_duration=QosTime(sec=0, nsec=0), avoid_ros_namespace_conventions=False,
)
# Offered QoS written for every topic (a reliable driver publisher; durations 0 = default).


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
            write_ground_truth(self.path, self._gt, self._gt_frames)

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

    def write_camera_info(self, topic: str, camera: Intrinsics, stamp_ns: int) -> None:
        self.write(topic, stamp_ns, camera_info_msg(camera, stamp_ns))

    def write_disparity(self, topic: str, disparity_px: np.ndarray, camera: Intrinsics,
                        baseline_m: float, stamp_ns: int, **kwargs: Any) -> None:
        self.write(topic, stamp_ns, disparity_msg(disparity_px, camera, baseline_m, stamp_ns,
                                                  **kwargs))

    def write_clock(self, stamp_ns: int, topic: str = '/clock') -> None:
        self.write(topic, stamp_ns, clock_msg(stamp_ns))

    # ground truth sidecar
    def set_ground_truth(self, *, name: str, style: str, camera: Intrinsics, baseline_m: float,
                         topics: dict[str, str], source: str = '') -> None:
        """Enable ``ground_truth.json`` with the bag-level fields
        (:func:`sdp_ros.data.ground_truth.sidecar_record`)."""
        self._gt = sidecar_record(name=name, style=style, camera=camera, baseline_m=baseline_m,
                                  topics=topics, source=source)

    def add_frame_truth(self, stamp_ns: int, objects: Iterable[SynthObject],
                        meta: dict[str, Any] | None = None) -> None:
        if self._gt is None:
            raise BagError('call set_ground_truth() before add_frame_truth()')
        self._gt_frames[int(stamp_ns)] = frame_record(objects, meta)
