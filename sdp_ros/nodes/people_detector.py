"""``people_detector``: a people detector behind SDP (or on full frames) -- copy it for yours.

The node a user copies to put their own detector behind :mod:`sdp_ros.nodes.sdp_node`: replace
:func:`build_detector` (anything with ``detect(bgr) -> (boxes (N, 4) xywh, scores (N,))``) and
keep the input handling, crop reassembly, NMS and outputs.

Input modes (parameter ``input_mode``, read-only):

``'full'``
    subscribes ``image`` (sensor_msgs/Image, sensor-data QoS) -- or, with
    ``color_transport:=compressed``, ``<image>/compressed`` (sensor_msgs/CompressedImage) --
    and runs the detector on the whole frame.
``'crops'``
    subscribes sdp_node's outputs (reliable QoS, as published): ``rois`` (the ROI table,
    sensor_msgs/PointCloud2 with uint32 columns ``index, count, x_offset, y_offset, width,
    height``, published even with zero rows), ``crops/image`` (one bgr8 crop per ROI) and
    ``crops/camera_info`` (the full camera's CameraInfo whose ``roi`` is the crop, image_proc
    crop convention). Messages are grouped by header stamp; a frame is *complete* when its
    table has arrived and N (= table rows) crop images and camera infos with that stamp have,
    whose ``roi`` values match the table rows. Incomplete frames are dropped (counted in
    ``/diagnostics`` as ``dropped_incomplete_timeout`` / ``_superseded`` / ``_overflow`` and
    ``dropped_mismatch``; throttled warning) after ``crops_timeout_s``, when a newer frame with
    at least one crop completes (each topic delivers in order, so the older frame's missing
    crops are lost), or when more than ``max_pending_frames`` are pending. Each complete frame's
    crops are pasted at their roi offsets into a black canvas of the full camera size and the
    detector runs on each ROI of it with :func:`sdp_ros.algorithms.detectors.detect_in_rois` (so
    the result is exactly that of ``detect_in_rois`` on the original frame for ROIs at least the
    detector's window); boxes are mapped to full-resolution pixels and merged across crops by
    NMS.

Every frame: scores below ``min_score`` are dropped, NMS at ``nms_iou`` (both modes), boxes
converted to person boxes (``box_mode = 'person'``: the person inside the detector window,
:data:`sdp_ros.algorithms.detectors.PERSON_IN_WINDOW`; ``'window'``: raw detector windows).

Published topics:

``~/detections`` (sensor_msgs/PointCloud2 table, :mod:`sdp_ros.messages.tables`; header copied from
the frame: the colour image in ``full`` mode, the ROI table in ``crops`` mode)
    one row per detection, by decreasing score: ``x``, ``y``, ``width``, ``height`` (int32,
    full-resolution pixels, top-left corner), ``score`` (float32, the detector's confidence:
    HOG SVM margin, Haar final-stage weight), ``detector`` (uint8: 0 = hog, 1 = haar).
    Published for every processed frame, with zero rows when nothing is detected.
``~/debug/overlay`` (sensor_msgs/Image bgr8, only built when subscribed)
    the boxes drawn on the frame (``full``) or on the crops pasted onto a black canvas of the
    full image size (``crops``; ROI outlines in grey).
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
from sensor_msgs.msg import CameraInfo, Image, PointCloud2
from std_msgs.msg import Header

from sdp_ros.algorithms.detectors import (
    DETECTOR_IDS,
    Detector,
    detect_in_rois,
    make_detector,
    to_person_boxes,
)
from sdp_ros.messages import image_io, tables
from sdp_ros.nodes.param_node import DIAGNOSTICS_PARAMS, ParamNode, ParamSpec
from sdp_ros.nodes.rgbd_base import image_input, run_node, stamp_ns

PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec('detector', 'hog', "detector: 'hog' (OpenCV HOG + linear SVM) or 'haar' "
              '(OpenCV full-body cascade)', choices=('hog', 'haar')),
    ParamSpec('input_mode', 'full', "'full' (subscribe image) or 'crops' (subscribe sdp_node's "
              'rois, crops/image, crops/camera_info)', choices=('full', 'crops'),
              read_only=True),
    ParamSpec('color_transport', 'raw', "full mode: 'raw' (sensor_msgs/Image on image) or "
              "'compressed' (sensor_msgs/CompressedImage, JPEG/PNG, on <image>/compressed)",
              choices=tuple(image_io.COLOR_TRANSPORTS), read_only=True),
    ParamSpec('hog_win_stride_px', 8, 'HOG sliding-window step, px (multiple of 8)', 8, 64),
    ParamSpec('hog_padding_px', 8, 'HOG detectMultiScale padding, px', 0, 64),
    ParamSpec('hog_scale', 1.05, 'HOG pyramid scale step', 1.01, 2.0),
    ParamSpec('hog_hit_threshold', 0.0, 'HOG SVM decision threshold', -10.0, 10.0),
    ParamSpec('hog_aligned_crops', True, "crops mode: run HOG on the full frame's pyramid "
              'restricted to the crops (every window sees the pixels it sees on the full frame) '
              'instead of on each crop separately'),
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

_ROI_COLUMNS = ('x_offset', 'y_offset', 'width', 'height')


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
                          bool(values.get('hog_aligned_crops', True)))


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


def detections_table(header: Header, boxes: np.ndarray, scores: np.ndarray,
                     detector: str) -> PointCloud2:
    """The ``~/detections`` table (columns in the module docstring)."""
    b = np.asarray(boxes, dtype=np.int64).reshape(-1, 4)
    return tables.encode_table(header, {
        'x': b[:, 0].astype(np.int32), 'y': b[:, 1].astype(np.int32),
        'width': b[:, 2].astype(np.int32), 'height': b[:, 3].astype(np.int32),
        'score': np.asarray(scores, dtype=np.float32).reshape(-1),
        'detector': np.full(b.shape[0], DETECTOR_IDS[detector], dtype=np.uint8)})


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
    """Groups sdp_node's ROI table, crop images and crop camera infos into frames by stamp.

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
        the table), ``late_messages`` (for a frame already completed or dropped).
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

    def add_table(self, msg: PointCloud2) -> list[CropFrame]:
        cols = tables.decode_table(msg)
        missing = [c for c in _ROI_COLUMNS if c not in cols]
        if missing:
            raise tables.TableError(f'ROI table lacks columns {missing}')
        rows = [tuple(int(cols[c][i]) for c in _ROI_COLUMNS) for i in range(len(cols['width']))]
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
                # all arrived, an older frame's missing crops are lost. A zero-row table says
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
        self._proc_ms: deque[float] = deque(maxlen=200)
        self._det_pub = self.create_publisher(PointCloud2, '~/detections', QoSProfile(depth=10))
        self._overlay_pub = self.create_publisher(Image, '~/debug/overlay', QoSProfile(depth=2))
        self.assembler: CropAssembler | None = None
        self._decode_image = image_io.image_to_bgr
        if self.mode == 'full':
            image = image_input(self, 'image', v['color_transport'], 'color')
            self._decode_image = image.decode
            self.create_subscription(image.msg_type, image.topic, self._on_image,
                                     qos_profile_sensor_data)
        else:
            self.assembler = CropAssembler(float(v['crops_timeout_s']),
                                           int(v['max_pending_frames']))
            self.create_subscription(PointCloud2, 'rois', self._on_rois, QoSProfile(depth=20))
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
        if self.assembler is not None:
            self.assembler.timeout_s = float(values['crops_timeout_s'])

    # ---------------------------------------------------------------- inputs
    def _on_image(self, msg: Image) -> None:
        self.stats['received'] += 1
        self._fifo.put(('full', msg))

    def _feed(self, fn: Any, msg: Any) -> None:
        assert self.assembler is not None
        try:
            done = fn(msg)
        except (tables.TableError, image_io.ImageConversionError) as exc:
            self.stats['dropped_bad_input'] += 1
            self.warn_throttled('bad_input', f'ignoring bad input: {exc}')
            return
        for frame in done:
            self.stats['received'] += 1
            self._fifo.put(('crops', frame))
        self._warn_drops()

    def _on_rois(self, msg: PointCloud2) -> None:
        assert self.assembler is not None
        self._feed(self.assembler.add_table, msg)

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
        self._det_pub.publish(detections_table(header, boxes, scores, cfg.name))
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
                else:
                    self.process_crops(payload)
                self.stats['processed'] += 1
                self._proc_ms.append(1e3 * (time.perf_counter() - t0))
            except image_io.ImageConversionError as exc:
                self.drop('bad_input', str(exc))
            except Exception as exc:  # a bad frame must never kill the node
                self.processing_failed(exc)

    # ---------------------------------------------------------------- diagnostics
    def diagnostic_values(self) -> dict[str, str]:
        rate = self.input_rate_hz('received')
        ms = sorted(self._proc_ms)
        values = {'input_mode': self.mode, 'detector': self.config.name,
                  'input_rate_hz': f'{rate:.2f}',
                  'processing_median_ms': f'{ms[len(ms) // 2]:.1f}' if ms else 'nan'}
        counts = Counter({k: v for k, v in self.stats.items() if not k.startswith('_')})
        counts['dropped_stale'] = self._fifo.dropped
        if self.assembler is not None:
            counts.update(self.assembler.stats)
            counts['pending_frames'] = self.assembler.pending()
        for key in sorted(counts):
            values[key] = str(counts[key])
        return values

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
