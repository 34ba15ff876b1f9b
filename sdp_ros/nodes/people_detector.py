"""``people_detector``: a people detector behind SDP (or on full frames) -- copy it for yours.

The node a user copies to put their own detector behind :mod:`sdp_ros.nodes.sdp_node`: replace
the detector :func:`make_config` builds (anything with ``detect(bgr) -> (boxes (N, 4) xywh,
scores (N,))``) and keep the input handling, crop reassembly, NMS and outputs.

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
    image) with :func:`sdp_ros.algorithms.region_detection.detect_in_rois`. The pattern any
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
    when more than ``max_pending_frames`` are pending (:class:`sdp_ros.messages.crops.
    CropAssembler`). Each complete frame's crops are pasted at their roi offsets into a black
    canvas of the full camera size and the detector runs on each ROI of it with
    :func:`sdp_ros.algorithms.region_detection.detect_in_rois` (so the result is exactly that
    of ``detect_in_rois`` on the original frame for ROIs at least the detector's window); boxes
    are mapped to full-resolution pixels and merged across crops by NMS.

Every frame: scores below ``min_score`` are dropped, NMS at ``nms_iou`` (all modes), boxes
converted to person boxes (``box_mode = 'person'``: the person inside the detector window,
:data:`sdp_ros.algorithms.region_detection.PERSON_IN_WINDOW`; ``'window'``: raw detector
windows).

Metric height check (every mode, issue 25 point 5): when a depth image within ``depth_slop_s``
of the frame's stamp (the nearest of the last 30) has arrived on ``depth/image``
(sensor_msgs/Image 16UC1 mm or 32FC1 m, **registered to the colour image at its resolution**,
sensor-data QoS; the topic sdp_node reads; with ``depth_transport:=compressedDepth``
``<depth/image>/compressedDepth``) -- or with ``depth_mode:=disparity`` on ``disparity``
(stereo_msgs/DisparityImage of the left colour camera, converted with its ``f`` and ``t``) --
and the focal length is known (newest ``color/camera_info``, or in ``crops`` mode the crops'
own CameraInfo), each person whose height at its torso depth (``h_px * Z / fy``) lies outside
``min_person_height_m`` .. ``max_person_height_m`` is dropped
(:func:`sdp_ros.algorithms.person_height.plausible_person_mask`: boxes without valid depth and,
for the lower limit, boxes touching the top / bottom image border are kept). Without depth the
frame's detections are published unchecked (``height_check_no_depth`` in ``/diagnostics``): a
plain ``ros2 run sdp_ros people_detector`` on a colour stream works as before, and remapping
``depth/image`` and ``color/camera_info`` to the camera's turns the check on. Depth images are
only decoded for frames with detections; ``height_rejected`` counts the dropped boxes.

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

from collections import Counter, deque
from dataclasses import dataclass
import threading
import time
from typing import Any

import cv2
import numpy as np
from rclpy.qos import QoSProfile, qos_profile_sensor_data
from sensor_msgs.msg import CameraInfo, Image
from std_msgs.msg import Header
from stereo_msgs.msg import DisparityImage
from vision_msgs.msg import Detection2DArray

from sdp_ros.algorithms.detectors import Detector, DetectorConfig, build_detector
from sdp_ros.algorithms.params import ParamSpec, config_params, spec_of
from sdp_ros.algorithms.person_height import plausible_person_mask
from sdp_ros.algorithms.region_detection import detect_in_rois, to_person_boxes
from sdp_ros.messages import camera_info, compressed, detections, image_io
from sdp_ros.messages.crops import CropAssembler, CropFrame, paste_crops
from sdp_ros.messages.stamps import stamp_ns
from sdp_ros.messages.sync import ApproximateTimeSynchronizer, LatestValue
from sdp_ros.nodes.param_node import DIAGNOSTICS_PARAMS, ParamNode, SlidingWindow, window_stats
from sdp_ros.nodes.rgbd_base import image_input, run_node

PARAMS: tuple[ParamSpec, ...] = (
    spec_of(DetectorConfig, 'detector'),
    ParamSpec('input_mode', 'full', "'full' (subscribe image), 'rois' (image + a "
              "Detection2DArray of regions on rois, paired by identical stamp) or 'crops' "
              "(sdp_node's rois, crops/image, crops/camera_info, reassembled per stamp); see "
              'docs/nodes/people_detector.md#input-modes', choices=('full', 'rois', 'crops'),
              read_only=True),
    ParamSpec('color_transport', 'raw', "full and rois modes' colour input: 'raw' "
              "(sensor_msgs/Image on image) or 'compressed' (sensor_msgs/CompressedImage, "
              'JPEG/PNG, on <image>/compressed)',
              choices=tuple(compressed.COLOR_TRANSPORTS), read_only=True),
    ParamSpec('depth_mode', 'depth', "metric height check's depth input: 'depth' "
              "(sensor_msgs/Image on depth/image) or 'disparity' (stereo_msgs/DisparityImage on "
              'disparity); docs/nodes/people_detector.md#metric-height-check',
              choices=('depth', 'disparity'), read_only=True),
    ParamSpec('depth_transport', 'raw', "depth_mode 'depth': 'raw' (sensor_msgs/Image on "
              "depth/image) or 'compressedDepth' (sensor_msgs/CompressedImage, PNG or RVL, on "
              '<depth/image>/compressedDepth)', choices=tuple(compressed.DEPTH_TRANSPORTS),
              read_only=True),
    ParamSpec('depth_slop_s', 0.05, 'metric height check: largest stamp difference between a '
              'frame and the depth it is checked with (the nearest is used; drivers that '
              'stamp registered depth apart from colour), s', 0.0, 1.0),
    *config_params(DetectorConfig, exclude=('detector',)),
    ParamSpec('queue_size', 1, 'frames waiting for the detector (FIFO; 1 = always the newest '
              'frame, older unprocessed ones are dropped as dropped_stale; raise it to process '
              'every frame of a replayed bag)', 1, 1000, read_only=True),
    ParamSpec('crops_timeout_s', 1.0, 'crops mode: drop a frame still incomplete this long '
              'after its first message (dropped_incomplete_timeout), s', 0.01, 60.0),
    ParamSpec('max_pending_frames', 8, 'crops mode: incomplete frames buffered at most (the '
              'oldest is dropped beyond: dropped_incomplete_overflow)', 1, 1000,
              read_only=True),
)

#: Every parameter's default (:data:`PARAMS` + ``diagnostics_period_s`` from ParamNode).
DEFAULTS: dict[str, Any] = {s.name: s.default for s in (*PARAMS, *DIAGNOSTICS_PARAMS)}

#: ``results[0].hypothesis.class_id`` of every ``~/detections`` detection.
PERSON_CLASS_ID = 'person'

#: ``rois`` mode: images / ROI lists kept per stream while waiting for the partner's stamp
#: (1 s of a 30 Hz camera: the ROIs of a frame arrive after the producer's latency).
ROIS_SYNC_QUEUE = 30


@dataclass(frozen=True)
class NodeConfig:
    """Everything a frame is processed with (swapped atomically on parameter updates)."""

    params: DetectorConfig
    detector: Detector

    @property
    def name(self) -> str:
        """The detector's name (``'hog'`` or ``'haar'``)."""
        return self.params.detector

    @property
    def window(self) -> tuple[int, int]:
        """Smallest crop (w, h) the detector accepts."""
        w = getattr(self.detector, 'window', (1, 1))
        if self.name == 'haar':
            ms = getattr(self.detector, 'min_size', w)
            return int(max(w[0], ms[0])), int(max(w[1], ms[1]))
        return int(w[0]), int(w[1])


def make_config(values: dict[str, Any]) -> NodeConfig:
    """:class:`NodeConfig` from parameter values (ValueError if invalid).

    Plug in your own detector here: anything with ``detect(bgr) -> (boxes (N, 4) xywh,
    scores (N,))`` in place of :func:`sdp_ros.algorithms.detectors.build_detector`.
    """
    params = DetectorConfig.from_values(values)
    return NodeConfig(params, build_detector(params))


def detect_frame(cfg: NodeConfig, bgr: np.ndarray,
                 rois: list[tuple[int, int, int, int]] | None = None
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Detections of one frame (``rois`` None = the whole frame): person/window boxes, scores.

    Returns ``(boxes (N, 4) int32 full-resolution xywh, scores (N,) float64)`` by decreasing
    score after the ``min_score`` filter and NMS.
    """
    H, W = bgr.shape[:2]
    p = cfg.params
    if rois is None:
        boxes, scores = detect_in_rois(cfg.detector, bgr, [(0, 0, W, H)], (1, 1), p.nms_iou)
    else:
        boxes, scores = detect_in_rois(cfg.detector, bgr, rois, cfg.window, p.nms_iou,
                                       aligned=p.hog_aligned_crops)
    keep = scores >= p.min_score
    boxes, scores = boxes[keep], scores[keep]
    return to_person_boxes(boxes, cfg.name, p.box_mode), scores


def check_heights(cfg: NodeConfig, boxes: np.ndarray, scores: np.ndarray,
                  depth_m: np.ndarray, fy: float) -> tuple[np.ndarray, np.ndarray]:
    """The detections of :func:`detect_frame` that can be a person at their depth.

    ``depth_m`` is the registered depth of the frame (metres, NaN invalid, the colour image's
    size) and ``fy`` the colour camera's focal length in pixels; the limits are the config's
    ``min_person_height_m`` / ``max_person_height_m``
    (:func:`sdp_ros.algorithms.person_height.plausible_person_mask`; in ``box_mode 'window'``
    the person inside each window is judged, the window is returned).
    """
    p = cfg.params
    b = np.asarray(boxes).reshape(-1, 4)
    if b.shape[0] == 0 or (not p.min_person_height_m and not p.max_person_height_m):
        return boxes, scores
    person = to_person_boxes(b, cfg.name, 'person') if p.box_mode == 'window' else b
    keep = plausible_person_mask(person, depth_m, fy, p.min_person_height_m,
                                 p.max_person_height_m)
    return boxes[keep], scores[keep]


class _StampCache:
    """The last ``size`` messages of a stream by header stamp (thread-safe)."""

    def __init__(self, size: int) -> None:
        self._items: dict[int, Any] = {}
        self._size = size
        self._lock = threading.Lock()

    def put(self, msg: Any) -> None:
        with self._lock:
            self._items[stamp_ns(msg.header)] = msg
            while len(self._items) > self._size:
                del self._items[next(iter(self._items))]

    def nearest(self, stamp: int, slop_ns: int) -> Any:
        """The message whose stamp is nearest ``stamp``, if within ``slop_ns`` (else None)."""
        with self._lock:
            if not self._items:
                return None
            best = min(self._items, key=lambda s: abs(s - stamp))
            return self._items[best] if abs(best - stamp) <= slop_ns else None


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
        # Metric height check: registered depth + the colour camera's focal length (docstring).
        self._depth = _StampCache(ROIS_SYNC_QUEUE)
        self._depth_slop_ns = int(round(1e9 * float(v['depth_slop_s'])))
        self._camera_info = LatestValue()
        if v['depth_mode'] == 'disparity':
            self._decode_depth: Any = image_io.disparity_to_depth_m
            self.create_subscription(DisparityImage, 'disparity', self._depth.put,
                                     qos_profile_sensor_data)
        else:
            depth = image_input(self, 'depth/image', v['depth_transport'], 'depth')
            self._decode_depth = depth.decode
            self.create_subscription(depth.msg_type, depth.topic, self._depth.put,
                                     qos_profile_sensor_data)
        self.create_subscription(CameraInfo, 'color/camera_info', self._camera_info.set,
                                 qos_profile_sensor_data)
        self._running = True
        self._worker = threading.Thread(target=self._work, name='people_detector_worker',
                                        daemon=True)
        self._worker.start()

    def make_config(self, values: dict[str, Any]) -> NodeConfig:
        return make_config(values)

    def on_config_changed(self, values: dict[str, Any]) -> None:
        self.processing.window_s = float(values['diagnostics_window_s'])
        self._depth_slop_ns = int(round(1e9 * float(values['depth_slop_s'])))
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
        cfg: NodeConfig = self.config
        bgr = self._decode_image(msg)
        boxes, scores = self._check_heights(msg.header, cfg, *detect_frame(cfg, bgr),
                                            bgr.shape[:2])
        self._publish(msg.header, cfg, boxes, scores, lambda: draw_overlay(bgr, boxes, scores))

    def process_rois(self, image: Image, rois_msg: Detection2DArray) -> None:
        cfg: NodeConfig = self.config
        bgr = self._decode_image(image)
        rois = roi_boxes(rois_msg, bgr.shape[1], bgr.shape[0])
        if rois:
            boxes, scores = self._check_heights(image.header, cfg,
                                                *detect_frame(cfg, bgr, rois), bgr.shape[:2])
        else:
            boxes, scores = np.zeros((0, 4), np.int32), np.zeros((0,), np.float64)
        self._publish(image.header, cfg, boxes, scores,
                      lambda: draw_overlay(bgr, boxes, scores, rois))

    def process_crops(self, frame: CropFrame) -> None:
        cfg: NodeConfig = self.config
        if not frame.rois:
            boxes, scores = np.zeros((0, 4), np.int32), np.zeros((0,), np.float64)
            canvas = None
        else:
            canvas = paste_crops(frame)
            boxes, scores = self._check_heights(frame.header, cfg,
                                                *detect_frame(cfg, canvas, frame.rois),
                                                canvas.shape[:2], frame.camera_info)

        def overlay() -> np.ndarray | None:
            if canvas is None:
                return None
            return draw_overlay(canvas, boxes, scores, frame.rois)
        self._publish(frame.header, cfg, boxes, scores, overlay)

    def _check_heights(self, header: Header, cfg: NodeConfig, boxes: np.ndarray,
                       scores: np.ndarray, shape: tuple[int, int],
                       crop_info: CameraInfo | None = None) -> tuple[np.ndarray, np.ndarray]:
        """:func:`check_heights` with the frame's depth and focal length, if both exist."""
        p = cfg.params
        if boxes.shape[0] == 0 or (not p.min_person_height_m and not p.max_person_height_m):
            return boxes, scores
        depth_msg = self._depth.nearest(stamp_ns(header), self._depth_slop_ns)
        info = self._camera_info.get() or crop_info
        if depth_msg is None or info is None:
            self.stats['height_check_no_depth'] += 1
            return boxes, scores
        try:
            depth_m = self._decode_depth(depth_msg)
            fy = camera_info.camera_info_to_intrinsics(info).fy
        except (image_io.ImageConversionError, ValueError) as exc:  # detections stay
            self.stats['height_check_no_depth'] += 1
            self.warn_throttled('depth_bad', f'no height check: {exc}')
            return boxes, scores
        if depth_m.shape != tuple(shape):
            self.stats['height_check_no_depth'] += 1
            self.warn_throttled('depth_size', f'depth/image is {depth_m.shape[::-1]}, the colour '
                                f'image {tuple(shape)[::-1]}: no height check (register the '
                                'depth to the colour image)')
            return boxes, scores
        kept, kept_scores = check_heights(cfg, boxes, scores, depth_m, fy)
        self.stats['height_rejected'] += int(boxes.shape[0] - kept.shape[0])
        return kept, kept_scores

    def _publish(self, header: Header, cfg: NodeConfig, boxes: np.ndarray,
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
