"""``people_detector``: a people detector behind SDP (or on full frames) -- copy it for yours.

The node a user copies to put their own detector behind :mod:`sdp_ros.nodes.sdp_node`: replace
:func:`build_detector` (anything with ``detect(bgr) -> (boxes (N, 4) xywh, scores (N,))``) and
keep the input handling, crop reassembly, NMS and outputs.

Input modes (parameter ``input_mode``, read-only):

``'full'``
    subscribes ``image`` (sensor_msgs/Image, sensor-data QoS) -- or, with
    ``color_transport:=compressed``, ``<image>/compressed`` (sensor_msgs/CompressedImage) --
    and runs the detector on the whole frame.
``'rois'``
    subscribes ``image`` (the full colour image, sensor-data QoS; ``color_transport`` applies as
    in ``'full'``) and ``rois`` (vision_msgs/Detection2DArray, reliable: sdp_node's ``~/rois``
    or any other producer of regions), pairs them by identical header stamp (sdp_node copies the
    image's header) and runs the detector on each region's box (integer pixels, clipped to the
    image) with :func:`sdp_ros.algorithms.detectors.detect_in_rois`. The pattern any
    third-party detector can use behind SDP: one image message per frame, no crop reassembly.
    An image or ROI list without its partner within ``queue_size``-deep sync queues is dropped
    (counted as ``sync_dropped_*``).
``'crops'``
    subscribes sdp_node's outputs (reliable QoS, as published): ``rois``
    (vision_msgs/Detection2DArray, one detection per crop, published even when empty),
    ``crops/image`` (one bgr8 crop per ROI) and ``crops/camera_info`` (the full camera's
    CameraInfo whose ``roi`` is the crop, image_proc crop convention). Messages are grouped by
    header stamp; a frame is *complete* when its ROI list has arrived and N (= detections) crop
    images and camera infos with that stamp have, whose ``roi`` values match the boxes.
    Incomplete frames are dropped (counted in ``/diagnostics`` as
    ``dropped_incomplete_timeout`` / ``_superseded`` / ``_overflow`` and ``dropped_mismatch``;
    throttled warning) after ``crops_timeout_s``, when a newer frame with at least one crop
    completes (each topic delivers in order, so the older frame's missing crops are lost), or
    when more than ``max_pending_frames`` are pending. Each complete frame's crops are pasted
    at their roi offsets into a black canvas of the full camera size and the detector runs on
    each ROI of it with :func:`sdp_ros.algorithms.detectors.detect_in_rois` (so the result is
    exactly that of ``detect_in_rois`` on the original frame for ROIs at least the detector's
    window); boxes are mapped to full-resolution pixels and merged across crops by NMS.

Every frame: scores below ``min_score`` are dropped, NMS at ``nms_iou`` (all modes), boxes
converted to person boxes (``box_mode = 'person'``: the person inside the detector window,
:data:`sdp_ros.algorithms.detectors.PERSON_IN_WINDOW`; ``'window'``: raw detector windows).

Published topics:

``~/detections`` (vision_msgs/Detection2DArray, conventions of :mod:`sdp_ros.messages.detections`;
header copied from the frame: the colour image in ``full`` and ``rois`` mode, the ROI list --
i.e. the colour image -- in ``crops`` mode)
    one detection per person, by decreasing score: ``id = str(k)`` (k = 0, 1, ...),
    ``results[0].hypothesis.class_id = 'person'``, ``score`` = the detector's confidence (HOG
    SVM margin, Haar final-stage weight: not a probability; the detector is the node's
    ``detector`` parameter), ``bbox`` in full-resolution pixels (integer top-left ``(x, y)``
    and size ``w x h``: ``center = (x + w/2, y + h/2)``). Published for every processed frame,
    empty when nobody is detected.
``~/debug/overlay`` (sensor_msgs/Image bgr8, only built when subscribed)
    the boxes drawn on the frame (``full``, ``rois``; ROI outlines in grey) or on the crops
    pasted onto a black canvas of the full image size (``crops``).
``/diagnostics``
    input rate, processing time, frames processed and drops by reason.

Processing runs on a worker thread behind a bounded FIFO of ``queue_size`` frames (1 = always
the newest frame, older unprocessed ones dropped and counted as ``dropped_stale``).
"""
from __future__ import annotations

from collections import Counter, OrderedDict, deque
from dataclasses import dataclass, field
import threading
import time
from typing import Any

import cv2
import numpy as np
from rclpy.qos import QoSProfile, qos_profile_sensor_data
from sensor_msgs.msg import CameraInfo, Image
from std_msgs.msg import Header
from vision_msgs.msg import Detection2DArray

from sdp_ros.algorithms.detectors import (
    Detector,
    detect_in_rois,
    make_detector,
    to_person_boxes,
)
from sdp_ros.messages import compressed, detections, image_io
from sdp_ros.messages.sync import ApproximateTimeSynchronizer
from sdp_ros.nodes.param_node import (
    DIAGNOSTICS_PARAMS,
    ParamNode,
    ParamSpec,
    SlidingWindow,
    window_stats,
)
from sdp_ros.nodes.rgbd_base import image_input, run_node, stamp_ns

PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec('detector', 'hog', "detector: 'hog' (OpenCV HOG + linear SVM) or 'haar' "
              '(OpenCV full-body cascade)', choices=('hog', 'haar')),
    ParamSpec('input_mode', 'full', "'full' (subscribe image), 'rois' (image + a "
              "Detection2DArray of regions on rois, paired by stamp) or 'crops' (sdp_node's "
              'rois, crops/image, crops/camera_info)', choices=('full', 'rois', 'crops'),
              read_only=True),
    ParamSpec('color_transport', 'raw', "full and rois modes: 'raw' (sensor_msgs/Image on "
              "image) or 'compressed' (sensor_msgs/CompressedImage, JPEG/PNG, on "
              "<image>/compressed)",
              choices=tuple(compressed.COLOR_TRANSPORTS), read_only=True),
    ParamSpec('hog_win_stride_px', 8, 'HOG sliding-window step, px (multiple of 8)', 8, 64),
    ParamSpec('hog_padding_px', 8, 'HOG detectMultiScale padding, px', 0, 64),
    ParamSpec('hog_scale', 1.05, 'HOG pyramid scale step', 1.01, 2.0),
    ParamSpec('hog_hit_threshold', 0.0, 'HOG SVM decision threshold', -10.0, 10.0),
    ParamSpec('hog_aligned_crops', False, "rois / crops modes: true = HOG on the full frame's "
              'pyramid restricted to the regions (every window sees the pixels it sees on the '
              'full frame; one core), false = detectMultiScale on each region (default: 2.0x '
              'the full-frame rate at the same ACC behind sdp_node margin_px 64, '
              'docs/results/benchmark.md)'),
    ParamSpec('hog_group_threshold', 2, 'HOG rectangle-grouping threshold (0 = no grouping)',
              0, 20),
    ParamSpec('haar_scale_factor', 1.1, 'Haar pyramid scale step', 1.01, 2.0),
    ParamSpec('haar_min_neighbors', 3, 'Haar neighbouring raw detections required', 0, 50),
    ParamSpec('haar_min_width_px', 32, 'Haar smallest object width, px', 1, 4096),
    ParamSpec('haar_min_height_px', 64, 'Haar smallest object height, px', 1, 4096),
    ParamSpec('haar_equalize_hist', False, 'Haar: histogram-equalise the grey image first'),
    ParamSpec('nms_iou', 0.45, 'IoU above which NMS suppresses the lower-scored box', 0.0, 1.0),
    ParamSpec('min_score', 0.0, 'drop detections scoring below this', -100.0, 100.0),
    ParamSpec('box_mode', 'person', "'person' (person box inside the detector window) or "
              "'window' (raw detector window)", choices=('person', 'window')),
    ParamSpec('queue_size', 1, 'frames waiting for the detector (1 = newest only)', 1, 1000,
              read_only=True),
    ParamSpec('crops_timeout_s', 1.0, 'crops mode: drop a frame incomplete for this long, s',
              0.01, 60.0),
    ParamSpec('max_pending_frames', 8, 'crops mode: incomplete frames buffered at most', 1, 1000,
              read_only=True),
)

#: Every parameter's default (:data:`PARAMS` + ``diagnostics_period_s`` from ParamNode).
DEFAULTS: dict[str, Any] = {s.name: s.default for s in (*PARAMS, *DIAGNOSTICS_PARAMS)}

#: ``results[0].hypothesis.class_id`` of every ``~/detections`` detection.
PERSON_CLASS_ID = 'person'

#: ``rois`` mode: images / ROI lists kept per stream while waiting for the partner's stamp
#: (1 s of a 30 Hz camera: the ROIs of a frame arrive after the producer's latency).
ROIS_SYNC_QUEUE = 30


def build_detector(values: dict[str, Any]) -> Detector:
    """The detector for the parameter ``values`` (replace this to plug in your own).

    Raises ValueError for invalid combinations (the parameter update is then rejected).
    """
    name = values['detector']
    if name == 'hog':
        s, p = int(values['hog_win_stride_px']), int(values['hog_padding_px'])
        if s % 8:
            raise ValueError(f'hog_win_stride_px must be a multiple of 8, got {s}')
        return make_detector('hog', win_stride=(s, s), padding=(p, p),
                             scale=float(values['hog_scale']),
                             hit_threshold=float(values['hog_hit_threshold']),
                             group_threshold=int(values['hog_group_threshold']))
    return make_detector('haar', scale_factor=float(values['haar_scale_factor']),
                         min_neighbors=int(values['haar_min_neighbors']),
                         min_size=(int(values['haar_min_width_px']),
                                   int(values['haar_min_height_px'])),
                         equalize_hist=bool(values['haar_equalize_hist']))


@dataclass(frozen=True)
class DetectorConfig:
    """Everything a frame is processed with (swapped atomically on parameter updates)."""

    name: str
    detector: Detector
    nms_iou: float
    min_score: float
    box_mode: str
    aligned: bool = True

    @property
    def window(self) -> tuple[int, int]:
        """Smallest crop (w, h) the detector accepts."""
        w = getattr(self.detector, 'window', (1, 1))
        if self.name == 'haar':
            ms = getattr(self.detector, 'min_size', w)
            return int(max(w[0], ms[0])), int(max(w[1], ms[1]))
        return int(w[0]), int(w[1])


def make_config(values: dict[str, Any]) -> DetectorConfig:
    """:class:`DetectorConfig` from parameter values (ValueError if invalid)."""
    return DetectorConfig(values['detector'], build_detector(values), float(values['nms_iou']),
                          float(values['min_score']), values['box_mode'],
                          bool(values.get('hog_aligned_crops', False)))


def detect_frame(cfg: DetectorConfig, bgr: np.ndarray,
                 rois: list[tuple[int, int, int, int]] | None = None
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Detections of one frame (``rois`` None = the whole frame): person/window boxes, scores.

    Returns ``(boxes (N, 4) int32 full-resolution xywh, scores (N,) float64)`` by decreasing
    score after the ``min_score`` filter and NMS.
    """
    H, W = bgr.shape[:2]
    if rois is None:
        boxes, scores = detect_in_rois(cfg.detector, bgr, [(0, 0, W, H)], (1, 1), cfg.nms_iou)
    else:
        boxes, scores = detect_in_rois(cfg.detector, bgr, rois, cfg.window, cfg.nms_iou,
                                       aligned=cfg.aligned)
    keep = scores >= cfg.min_score
    boxes, scores = boxes[keep], scores[keep]
    return to_person_boxes(boxes, cfg.name, cfg.box_mode), scores


def person_detections(header: Header, boxes: np.ndarray,
                      scores: np.ndarray) -> Detection2DArray:
    """The ``~/detections`` message: class ``'person'``, ``id = str(k)`` (module docstring)."""
    b = np.asarray(boxes, dtype=np.int64).reshape(-1, 4)
    sc = np.asarray(scores, dtype=np.float64).reshape(-1)
    return detections.detection_array(header, [
        detections.Item(tuple(int(v) for v in box), PERSON_CLASS_ID, float(score), str(k))
        for k, (box, score) in enumerate(zip(b, sc, strict=True))])


def roi_boxes(msg: Detection2DArray, width: int, height: int
              ) -> list[tuple[int, int, int, int]]:
    """Integer ``(x, y, w, h)`` boxes of a ROI list, clipped to a ``width x height`` image
    (empty boxes left out)."""
    out = []
    for det in msg.detections:
        x, y, w, h = detections.int_box(detections.box_xywh(det))
        x0, y0 = max(x, 0), max(y, 0)
        x1, y1 = min(x + w, width), min(y + h, height)
        if x1 > x0 and y1 > y0:
            out.append((x0, y0, x1 - x0, y1 - y0))
    return out


def draw_overlay(bgr: np.ndarray, boxes: np.ndarray, scores: np.ndarray,
                 rois: list[tuple[int, int, int, int]] | None = None) -> np.ndarray:
    """A copy of ``bgr`` with ROI outlines (grey) and detections (green, with scores)."""
    out = np.array(bgr, dtype=np.uint8, copy=True)
    for x, y, w, h in rois or []:
        cv2.rectangle(out, (int(x), int(y)), (int(x + w) - 1, int(y + h) - 1), (128, 128, 128), 1)
    for (x, y, w, h), s in zip(np.asarray(boxes).reshape(-1, 4), np.asarray(scores).reshape(-1),
                               strict=True):
        cv2.rectangle(out, (int(x), int(y)), (int(x + w) - 1, int(y + h) - 1), (0, 255, 0), 2)
        cv2.putText(out, f'{s:.2f}', (int(x), max(int(y) - 4, 10)), cv2.FONT_HERSHEY_SIMPLEX,
                    0.5, (0, 255, 0), 1, cv2.LINE_AA)
    return out


# --------------------------------------------------------------------------------------------
# Crop reassembly (pure Python, no rclpy calls; unit-testable)
# --------------------------------------------------------------------------------------------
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
                 clock: Any = time.monotonic) -> None:
        self.timeout_s = float(timeout_s)
        self.max_pending = int(max_pending)
        self._clock = clock
        self._lock = threading.Lock()
        self._pending: OrderedDict[int, _Pending] = OrderedDict()
        self._finished: deque[int] = deque(maxlen=256)
        self._finished_set: set[int] = set()
        self.stats: Counter[str] = Counter()

    def pending(self) -> int:
        with self._lock:
            return len(self._pending)

    def add_rois(self, msg: Detection2DArray) -> list[CropFrame]:
        rows = [detections.int_box(detections.box_xywh(d)) for d in msg.detections]
        return self._add(msg.header, 'rows', rows)

    def add_image(self, msg: Image) -> list[CropFrame]:
        return self._add(msg.header, 'image', msg)

    def add_info(self, msg: CameraInfo) -> list[CropFrame]:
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


class _Fifo:
    """Bounded FIFO mailbox: the oldest item is dropped (counted) when full."""

    def __init__(self, size: int) -> None:
        self._q: deque[Any] = deque()
        self._size = size
        self._cond = threading.Condition()
        self._closed = False
        self.dropped = 0

    def put(self, item: Any) -> None:
        with self._cond:
            if self._closed:
                return
            self._q.append(item)
            while len(self._q) > self._size:
                self._q.popleft()
                self.dropped += 1
            self._cond.notify()

    def get(self, timeout: float) -> Any:
        with self._cond:
            if not self._q and not self._closed:
                self._cond.wait(timeout)
            return self._q.popleft() if self._q and not self._closed else None

    def close(self) -> None:
        with self._cond:
            self._closed = True
            self._cond.notify_all()


# --------------------------------------------------------------------------------------------
# Node
# --------------------------------------------------------------------------------------------
class PeopleDetectorNode(ParamNode):
    """People detection on full frames or on SDP crops (module docstring)."""

    PARAMS = PARAMS
    DIAGNOSTIC_NAME = 'people detection'
    DIAGNOSTIC_DROPS_MESSAGE = '{drops} drops'

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('people_detector', **kwargs)
        v = self.values
        self.mode = v['input_mode']
        self._fifo = _Fifo(int(v['queue_size']))
        self.processing = SlidingWindow(float(v['diagnostics_window_s']))
        self._det_pub = self.create_publisher(Detection2DArray, '~/detections',
                                              QoSProfile(depth=10))
        self._overlay_pub = self.create_publisher(Image, '~/debug/overlay', QoSProfile(depth=2))
        self.assembler: CropAssembler | None = None
        self._decode_image = image_io.image_to_bgr
        self._sync: ApproximateTimeSynchronizer | None = None
        if self.mode in ('full', 'rois'):
            image = image_input(self, 'image', v['color_transport'], 'color')
            self._decode_image = image.decode
        if self.mode == 'full':
            self.create_subscription(image.msg_type, image.topic, self._on_image,
                                     qos_profile_sensor_data)
        elif self.mode == 'rois':
            # sdp_node (like any producer of regions) copies the image's header: exact stamps
            self._sync = ApproximateTimeSynchronizer(
                2, queue_size=ROIS_SYNC_QUEUE, exact_sync=True, callback=self._on_image_rois)
            self._sync_lock = threading.Lock()
            self.create_subscription(image.msg_type, image.topic, lambda m: self._sync_add(0, m),
                                     qos_profile_sensor_data)
            self.create_subscription(Detection2DArray, 'rois', lambda m: self._sync_add(1, m),
                                     QoSProfile(depth=20))
        else:
            self.assembler = CropAssembler(float(v['crops_timeout_s']),
                                           int(v['max_pending_frames']))
            self.create_subscription(Detection2DArray, 'rois', self._on_rois,
                                     QoSProfile(depth=20))
            self.create_subscription(Image, 'crops/image', self._on_crop, QoSProfile(depth=100))
            self.create_subscription(CameraInfo, 'crops/camera_info', self._on_crop_info,
                                     QoSProfile(depth=100))
            self.create_timer(0.1, self._expire)
        self._running = True
        self._worker = threading.Thread(target=self._work, name='people_detector_worker',
                                        daemon=True)
        self._worker.start()

    def make_config(self, values: dict[str, Any]) -> DetectorConfig:
        return make_config(values)

    def on_config_changed(self, values: dict[str, Any]) -> None:
        self.processing.window_s = float(values['diagnostics_window_s'])
        if self.assembler is not None:
            self.assembler.timeout_s = float(values['crops_timeout_s'])

    # ---------------------------------------------------------------- inputs
    def _on_image(self, msg: Image) -> None:
        self.stats['received'] += 1
        self._fifo.put(('full', msg))

    def _sync_add(self, stream: int, msg: Any) -> None:
        assert self._sync is not None
        self.stats['received_image' if stream == 0 else 'received_rois'] += 1
        with self._sync_lock:
            self._sync.add(stream, stamp_ns(msg.header), msg)

    def _on_image_rois(self, items: tuple[Any, ...]) -> None:
        self.stats['received'] += 1
        self._fifo.put(('rois', items))

    def _feed(self, fn: Any, msg: Any) -> None:
        assert self.assembler is not None
        try:
            done = fn(msg)
        except (detections.DetectionError, image_io.ImageConversionError) as exc:
            self.stats['dropped_bad_input'] += 1
            self.warn_throttled('bad_input', f'ignoring bad input: {exc}')
            return
        for frame in done:
            self.stats['received'] += 1
            self._fifo.put(('crops', frame))
        self._warn_drops()

    def _on_rois(self, msg: Detection2DArray) -> None:
        assert self.assembler is not None
        self._feed(self.assembler.add_rois, msg)

    def _on_crop(self, msg: Image) -> None:
        assert self.assembler is not None
        self._feed(self.assembler.add_image, msg)

    def _on_crop_info(self, msg: CameraInfo) -> None:
        assert self.assembler is not None
        self._feed(self.assembler.add_info, msg)

    def _expire(self) -> None:
        assert self.assembler is not None
        self.assembler.expire()
        self._warn_drops()

    def _warn_drops(self) -> None:
        assert self.assembler is not None
        dropped = {k: v for k, v in self.assembler.stats.items()
                   if k.startswith('dropped_')}
        total = sum(dropped.values())
        if total > self.stats['_warned_incomplete']:
            self.stats['_warned_incomplete'] = total
            self.warn_throttled('incomplete', f'dropped incomplete crop frames so far: {dropped}')

    # ---------------------------------------------------------------- processing
    def process_full(self, msg: Image) -> None:
        cfg: DetectorConfig = self.config
        bgr = self._decode_image(msg)
        boxes, scores = detect_frame(cfg, bgr)
        self._publish(msg.header, cfg, boxes, scores, lambda: draw_overlay(bgr, boxes, scores))

    def process_rois(self, image: Image, rois_msg: Detection2DArray) -> None:
        cfg: DetectorConfig = self.config
        bgr = self._decode_image(image)
        rois = roi_boxes(rois_msg, bgr.shape[1], bgr.shape[0])
        if rois:
            boxes, scores = detect_frame(cfg, bgr, rois)
        else:
            boxes, scores = np.zeros((0, 4), np.int32), np.zeros((0,), np.float64)
        self._publish(image.header, cfg, boxes, scores,
                      lambda: draw_overlay(bgr, boxes, scores, rois))

    def process_crops(self, frame: CropFrame) -> None:
        cfg: DetectorConfig = self.config
        if not frame.rois:
            boxes, scores = np.zeros((0, 4), np.int32), np.zeros((0,), np.float64)
            canvas = None
        else:
            canvas = paste_crops(frame)
            boxes, scores = detect_frame(cfg, canvas, frame.rois)

        def overlay() -> np.ndarray | None:
            if canvas is None:
                return None
            return draw_overlay(canvas, boxes, scores, frame.rois)
        self._publish(frame.header, cfg, boxes, scores, overlay)

    def _publish(self, header: Header, cfg: DetectorConfig, boxes: np.ndarray,
                 scores: np.ndarray, overlay: Any) -> None:
        self._det_pub.publish(person_detections(header, boxes, scores))
        if self._overlay_pub.get_subscription_count() > 0:
            img = overlay()
            if img is not None:
                self._overlay_pub.publish(image_io.bgr_to_image(img, header))

    def _work(self) -> None:
        while self._running:
            item = self._fifo.get(timeout=0.1)
            if item is None:
                continue
            kind, payload = item
            t0 = time.perf_counter()
            try:
                if kind == 'full':
                    self.process_full(payload)
                elif kind == 'rois':
                    self.process_rois(*payload)
                else:
                    self.process_crops(payload)
                self.stats['processed'] += 1
                self.processing.add(1e3 * (time.perf_counter() - t0))
            except (image_io.ImageConversionError, detections.DetectionError) as exc:
                self.drop('bad_input', str(exc))
            except Exception as exc:  # a bad frame must never kill the node
                self.processing_failed(exc)

    # ---------------------------------------------------------------- diagnostics
    def diagnostic_values(self) -> dict[str, str]:
        return {'input_mode': self.mode, 'detector': self.config.name,
                'input_rate_hz': f'{self.input_rate_hz("received"):.2f}',
                **window_stats(self.processing, 'processing')}

    def diagnostic_counts(self) -> dict[str, int]:
        counts = Counter({k: v for k, v in self.stats.items() if not k.startswith('_')})
        counts['dropped_stale'] = self._fifo.dropped
        if self.assembler is not None:
            counts.update(self.assembler.stats)
            counts['pending_frames'] = self.assembler.pending()
        if self._sync is not None:
            for key, val in self._sync.stats.items():
                if key.startswith('dropped_'):
                    counts[f'sync_{key}'] = val
        return dict(counts)

    def destroy_node(self) -> None:
        self._running = False
        self._fifo.close()
        if self._worker.is_alive() and threading.current_thread() is not self._worker:
            self._worker.join(timeout=5.0)
        super().destroy_node()


def main(args: list[str] | None = None) -> None:
    run_node(PeopleDetectorNode, args)


if __name__ == '__main__':
    main()
