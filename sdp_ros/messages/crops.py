"""Reassembly of sdp_node's crop outputs into frames, by header stamp.

sdp_node publishes one frame's regions on three topics: the ROI list (vision_msgs/
Detection2DArray), one bgr8 crop image per ROI and one CameraInfo per crop whose ``roi`` is the
crop (image_proc's crop convention). A consumer that wants the frame back must group the
messages by stamp, decide when a frame is complete (its ROI list and N crops and camera infos
whose ``roi`` values match the boxes) and give up on frames that will never complete (timeout,
a newer frame completing, too many pending). :class:`CropAssembler` does that without touching
rclpy, so the rule is unit-testable; :func:`paste_crops` puts a complete frame's crops back on
a canvas of the full camera size. Message types only, no rclpy.
"""
from __future__ import annotations

from collections import Counter, OrderedDict, deque
from collections.abc import Callable
from dataclasses import dataclass, field
import threading
import time
from typing import Any

import numpy as np
from sensor_msgs.msg import CameraInfo, Image
from std_msgs.msg import Header
from vision_msgs.msg import Detection2DArray

from sdp_ros.messages import detections, image_io
from sdp_ros.messages.stamps import stamp_ns

__all__ = ['CropAssembler', 'CropFrame', 'paste_crops']


@dataclass
class CropFrame:
    """One complete frame of crops: header, full size, ROIs and their crop images."""

    header: Header
    width: int
    height: int
    rois: list[tuple[int, int, int, int]]
    crops: list[np.ndarray]
    camera_info: CameraInfo | None


@dataclass
class _Pending:
    first_seen: float
    header: Header | None = None
    rows: list[tuple[int, int, int, int]] | None = None
    images: list[Image] = field(default_factory=list)
    infos: list[CameraInfo] = field(default_factory=list)


def _info_roi(info: CameraInfo) -> tuple[int, int, int, int]:
    r = info.roi
    w, h = int(r.width), int(r.height)
    if w == 0 or h == 0:  # image_proc: an all-zero roi means the full image
        return 0, 0, int(info.width), int(info.height)
    return int(r.x_offset), int(r.y_offset), w, h


class CropAssembler:
    """Groups sdp_node's ROI list, crop images and crop camera infos into frames by stamp.

    Parameters
    ----------
    timeout_s : float
        An incomplete frame older than this (monotonic time since its first message) is
        dropped by :meth:`expire`.
    max_pending : int
        At most this many incomplete frames are kept (the oldest is dropped beyond).
    clock : callable
        Monotonic clock (seconds).

    Attributes
    ----------
    stats : Counter
        ``complete``, ``dropped_incomplete_timeout``, ``dropped_incomplete_superseded``,
        ``dropped_incomplete_overflow``, ``dropped_mismatch`` (frames whose crops do not fit
        the ROI list), ``late_messages`` (for a frame already completed or dropped).
    """

    def __init__(self, timeout_s: float = 1.0, max_pending: int = 8,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.timeout_s = float(timeout_s)
        self.max_pending = int(max_pending)
        self._clock = clock
        self._lock = threading.Lock()
        self._pending: OrderedDict[int, _Pending] = OrderedDict()
        self._finished: deque[int] = deque(maxlen=256)
        self._finished_set: set[int] = set()
        self.stats: Counter[str] = Counter()

    def pending(self) -> int:
        """Number of incomplete frames held."""
        with self._lock:
            return len(self._pending)

    def add_rois(self, msg: Detection2DArray) -> list[CropFrame]:
        """Add a frame's ROI list; returns the frames this completes (zero or one)."""
        rows = [detections.int_box(detections.box_xywh(d)) for d in msg.detections]
        return self._add(msg.header, 'rows', rows)

    def add_image(self, msg: Image) -> list[CropFrame]:
        """Add one crop image; returns the frames this completes (zero or one)."""
        return self._add(msg.header, 'image', msg)

    def add_info(self, msg: CameraInfo) -> list[CropFrame]:
        """Add one crop's CameraInfo; returns the frames this completes (zero or one)."""
        return self._add(msg.header, 'info', msg)

    def expire(self) -> int:
        """Drop incomplete frames older than ``timeout_s``; returns how many."""
        now = self._clock()
        with self._lock:
            old = [k for k, p in self._pending.items() if now - p.first_seen > self.timeout_s]
            for k in old:
                self._finish(k, 'dropped_incomplete_timeout')
        return len(old)

    # ---------------------------------------------------------------- internals
    def _finish(self, stamp: int, stat: str) -> None:
        self._pending.pop(stamp, None)
        self.stats[stat] += 1
        if len(self._finished) == self._finished.maxlen:
            self._finished_set.discard(self._finished[0])
        self._finished.append(stamp)
        self._finished_set.add(stamp)

    def _add(self, header: Header, kind: str, item: Any) -> list[CropFrame]:
        stamp = stamp_ns(header)
        with self._lock:
            if stamp in self._finished_set:
                self.stats['late_messages'] += 1
                return []
            p = self._pending.get(stamp)
            if p is None:
                p = self._pending[stamp] = _Pending(self._clock())
                # keep the dict ordered by stamp (messages of newer frames usually come last)
                for k in [k for k in self._pending if k > stamp]:
                    self._pending.move_to_end(k)
                while len(self._pending) > self.max_pending:
                    self._finish(next(iter(self._pending)), 'dropped_incomplete_overflow')
                if stamp not in self._pending:
                    return []
            if kind == 'rows':
                p.rows = item
                p.header = image_io.copy_header(header)
            elif kind == 'image':
                p.images.append(item)
            else:
                p.infos.append(item)
            frame = self._try_complete(stamp, p)
            if frame is None:
                return []
            self._finish(stamp, 'complete')
            if frame.rois:
                # Each topic delivers in publication order, so once a newer frame's crops have
                # all arrived, an older frame's missing crops are lost. An empty ROI list says
                # nothing about the crop topics (it may overtake the previous frame's crops).
                for k in [k for k in self._pending if k < stamp]:
                    self._finish(k, 'dropped_incomplete_superseded')
            return [frame]

    def _try_complete(self, stamp: int, p: _Pending) -> CropFrame | None:
        if p.rows is None or p.header is None:
            return None
        n = len(p.rows)
        if len(p.images) < n or len(p.infos) < n:
            return None
        info_rois = [_info_roi(i) for i in p.infos]
        if sorted(info_rois) != sorted(p.rows) or len(p.images) != n:
            if len(p.infos) > n or len(p.images) > n:
                self._finish(stamp, 'dropped_mismatch')
            return None
        # Pair each camera info with a crop image of its size, in arrival order.
        free = list(range(n))
        crops: list[np.ndarray] = [np.zeros((0, 0, 3), np.uint8)] * n
        for k, roi in enumerate(info_rois):
            j = next((j for j in free if int(p.images[j].width) == roi[2]
                      and int(p.images[j].height) == roi[3]), None)
            if j is None:
                self._finish(stamp, 'dropped_mismatch')
                return None
            free.remove(j)
            crops[k] = image_io.image_to_bgr(p.images[j])
        if n:
            ref = p.infos[0]
            width, height = int(ref.width), int(ref.height)
            if width <= 0 or height <= 0:  # unknown camera size: the crops' extent
                width = max(r[0] + r[2] for r in info_rois)
                height = max(r[1] + r[3] for r in info_rois)
            info = ref
        else:
            width = height = 0
            info = None
        return CropFrame(p.header, width, height, info_rois, crops, info)


def paste_crops(frame: CropFrame) -> np.ndarray:
    """The crops pasted at their roi offsets into a black ``(H, W, 3)`` canvas."""
    canvas = np.zeros((max(frame.height, 1), max(frame.width, 1), 3), dtype=np.uint8)
    for (x, y, w, h), crop in zip(frame.rois, frame.crops, strict=True):
        x1, y1 = min(x + w, canvas.shape[1]), min(y + h, canvas.shape[0])
        if x1 > x and y1 > y:
            canvas[y:y1, x:x1] = crop[:y1 - y, :x1 - x]
    return canvas
