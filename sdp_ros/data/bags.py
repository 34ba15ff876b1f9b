"""Reading sdp_ros bags: open, summarise, iterate messages and decode whole RGB-D frames.

The evaluation commands, ``sdp-replay``, ``sdp-process`` and the tests read bags without a ROS
installation (rosbags). A bag is a rosbag2 directory (``metadata.yaml`` plus MCAP or sqlite3
storage) or a lone ``.mcap`` / ``.db3`` file. :func:`read_messages` yields CDR messages in
log-time order; :func:`iter_frames` groups a camera layout's messages by header stamp and
decodes each frame (raw or compressed transports; depth from the depth image or from the
disparity with the live nodes' rule) together with its ground truth. Missing, corrupt or
truncated bags raise :class:`~sdp_ros.data.bag_messages.BagError` with a one-line message.
Pure module (no rclpy).
"""
from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from sdp_ros.algorithms.camera import Intrinsics
from sdp_ros.data.bag_layouts import detect_layout
from sdp_ros.data.bag_messages import (
    COLOR_DECODERS,
    COMPRESSED,
    DEPTH_DECODERS,
    BagError,
    decode_or_bag_error,
    deserialize,
    image_to_array,
    one_line,
    stamp_to_ns,
)
from sdp_ros.data.ground_truth import (
    DEFAULT_BASELINE_M,
    GT_FILENAME,
    GroundTruth,
    read_ground_truth,
)
from sdp_ros.data.synth_common import SynthObject
from sdp_ros.messages import compressed, image_io

try:  # pragma: no cover - import guard
    from rosbags.rosbag2 import Reader
except ImportError as exc:  # pragma: no cover
    raise ImportError('sdp_ros.data.bags needs the "rosbags" package '
                      '(pip install rosbags)') from exc

__all__ = ['BagFrame', 'BagInfo', 'STORAGE_SUFFIXES', 'bag_info', 'check_bag', 'iter_frames',
           'read_messages']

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
    intrinsics : Intrinsics
        The colour camera (from its ``camera_info``, else the sidecar, else a guess of
        ``f = width`` with the principal point at the image centre).
    baseline_m : float
        Stereo baseline, metres (sidecar, else ``DEFAULT_BASELINE_M``).
    disparity_px : ndarray (H, W) float32 or None (Bumblebee-style bags)
    meta : dict
    """

    stamp_ns: int
    color_bgr: np.ndarray
    depth_m: np.ndarray | None
    instance_mask: np.ndarray | None
    salient_mask: np.ndarray | None
    objects: list[SynthObject]
    intrinsics: Intrinsics
    baseline_m: float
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
        raise BagError(f'cannot open bag {path}: {one_line(exc)}') from None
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
            raise BagError(f'corrupt or truncated bag {bag_path}: {one_line(exc)}') from None
    finally:
        reader.close()

def _camera_from_info(msg: Any) -> Intrinsics:
    """The camera of a ``sensor_msgs/CameraInfo`` (raises :class:`BagError` if ``K`` is not a
    valid pinhole matrix)."""
    k = np.asarray(msg.k, dtype=np.float64)
    try:
        return Intrinsics(fx=float(k[0]), fy=float(k[4]), cx=float(k[2]), cy=float(k[5]),
                          width=int(msg.width), height=int(msg.height),
                          frame_id=str(msg.header.frame_id))
    except ValueError as exc:
        raise BagError(f'camera_info on {msg.header.frame_id!r}: {exc}') from None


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
    baseline = gt.baseline_m if gt is not None else DEFAULT_BASELINE_M
    by_topic = {v: k for k, v in layout.items()}
    pending: dict[int, dict[str, Any]] = {}
    camera: Intrinsics | None = gt.camera if gt is not None else None

    def build(stamp: int, parts: dict[str, Any]) -> BagFrame | None:
        if 'color' not in parts:
            return None
        cam = camera
        if 'color_info' in parts:
            cam = _camera_from_info(parts['color_info'])
        if cam is None:
            h, w = parts['color'].shape[:2]
            cam = Intrinsics(float(w), float(w), w / 2.0, h / 2.0, w, h, '')
        truth = gt.frames.get(stamp) if gt is not None else None
        sal = parts.get('salient_mask')
        return BagFrame(
            stamp_ns=stamp, color_bgr=parts['color'], depth_m=parts.get('depth'),
            instance_mask=parts.get('instance_mask'),
            salient_mask=None if sal is None else sal > 0,
            objects=list(truth.objects) if truth else [], intrinsics=cam, baseline_m=baseline,
            disparity_px=parts.get('disparity'), meta=dict(truth.meta) if truth else {},
        )

    for topic, msgtype, _t, data in read_messages(bag_path, topics=list(by_topic)):
        key = by_topic[topic]
        msg = deserialize(data, msgtype)
        stamp = stamp_to_ns(msg.header.stamp)
        parts = pending.setdefault(stamp, {})
        if key == 'color':
            parts['color'] = decode_or_bag_error(COLOR_DECODERS[msgtype], msg)
        elif key in ('color_info', 'depth_info'):
            parts[key] = msg
        elif key == 'depth':
            parts['depth'] = decode_or_bag_error(DEPTH_DECODERS[msgtype], msg)
        elif key == 'disparity':
            disp = image_to_array(msg.image).astype(np.float32)
            parts['disparity'] = disp
            parts['depth'] = decode_or_bag_error(image_io.disparity_to_depth_m, msg)
        elif msgtype == COMPRESSED:
            parts[key] = decode_or_bag_error(compressed.compressed_to_array, msg)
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
