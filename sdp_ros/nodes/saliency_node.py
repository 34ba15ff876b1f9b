"""``saliency_node``: salient regions and the attention-shift order of RGB-D frames.

Runs :func:`sdp_ros.algorithms.bd_saliency.compute_saliency` (primary saliency RS, background
distribution BD, Sal = RS * exp(-gamma * BD), PLOS ONE 2017 Eqs. 1-8) on every synchronized
colour + depth pair (or colour + stereo_msgs/DisparityImage with holes, the paper's
Bumblebee-2) and publishes, all with the **colour image's header** (never restamped):

``~/saliency`` (sensor_msgs/Image ``mono8``)
    Saliency ``round(255 * S)``, S in [0, 1].
``~/saliency_raw`` (sensor_msgs/Image ``32FC1``)
    The map S itself, in [0, 1].
``~/attention`` (vision_msgs/Detection2DArray, conventions of :mod:`sdp_ros.messages.detections`)
    One detection per focus of attention, in the attention-shift order (with ``track_foci``,
    the stable order of :class:`~sdp_ros.algorithms.focus_tracking.FocusTracker`; otherwise
    most salient first; the k-th detection is focus rank k + 1):
    ``results[0].hypothesis.class_id = 'salient_region'``, ``score`` = normalised region
    saliency in [0, 1], ``bbox`` = the region's bounding box (integer pixels: top-left
    ``(x, y)``, size ``w x h``, ``center = (x + w/2, y + h/2)``), and ``id`` =
    :func:`message_ids`: with ``track_foci`` the **stable focus id** (vision_msgs' meaning of
    ``id``: the same id in two messages = the same tracked object, still attended; a new id =
    a new object), otherwise the focus's rank. Ids are decimal integers in 1..65535 (tracker
    ids wrap there, so that they fit the label image).
``~/foci_3d`` (vision_msgs/Detection3DArray, conventions of
:mod:`sdp_ros.messages.detections3d`, built only while it or ``~/gaze`` is subscribed)
    The foci with valid depth in attention order, metres, colour camera optical frame: same
    ``id`` (stable focus id), class and score as in ``~/attention``, ``bbox`` = the box of the
    region's points (mixed-depth pixels at depth edges removed), ``results[0].pose``
    = their robust centre. Needs the colour CameraInfo (or a DisparityImage's focal length).
``~/gaze`` (geometry_msgs/PointStamped)
    The point a head should look at now: the robust centre of the first focus (the one
    ``~/foci_3d`` and ``~/attention`` list first); not published when there is no focus, the
    first focus has no valid depth or there are no intrinsics.
``~/regions`` (sensor_msgs/Image ``mono16``)
    Focus label image: each pixel of a focus's region holds that focus's ``id``, every other
    pixel 0, so ``regions == int(detection.id)`` is the exact mask of a detection.
``~/debug/overlay`` (sensor_msgs/Image ``bgr8``, built only while subscribed)
    Colour image dimmed by the saliency, focus contours and the red attention-shift numbers,
    like the paper's Fig. 22E.

Parameters: :data:`PARAMS` (the :class:`~sdp_ros.algorithms.bd_saliency.BdConfig` fields with
their defaults, plus ``variant``; ``track_foci`` and the ``track_*`` fields of
:class:`~sdp_ros.algorithms.focus_tracking.TrackerConfig`) and the common RGB-D ones of
:mod:`sdp_ros.nodes.rgbd_base`. All of :data:`PARAMS` can be changed at runtime (taken by the
next frame); a value outside its range or that a config refuses is rejected with the reason.
The tracker restarts (ids keep increasing) when the model parameters change, because the
scores it smoothed are then not comparable.
"""
from __future__ import annotations

from dataclasses import replace
from typing import Any, NamedTuple

import cv2
from geometry_msgs.msg import PointStamped
import numpy as np
from sensor_msgs.msg import Image
from vision_msgs.msg import Detection2DArray, Detection3DArray

from sdp_ros.algorithms.bd_saliency import VARIANTS, BdConfig, BdResult, Focus, compute_saliency
from sdp_ros.algorithms.drawing import outlined_text
from sdp_ros.algorithms.focus_tracking import FocusTracker, TrackedFocus, TrackerConfig
from sdp_ros.algorithms.params import config_params, spec_of
from sdp_ros.messages import detections, detections3d, image_io
from sdp_ros.messages.stamps import stamp_ns
from sdp_ros.messages.unit_maps import unit_map_to_mono8
from sdp_ros.nodes.rgbd_base import ParamSpec, RgbdFrame, RgbdNodeBase, run_node

#: The ablation of the combination (:meth:`BdConfig.variant`); node-only, it sets
#: ``use_rs`` / ``use_bd``.
VARIANT_PARAM = ParamSpec(
    'variant', 'full', "'full' (Sal = P exp(-gamma BD'), Eq. 8), 'rs_only' (primary term P: "
    "Eqs. 1-3 + DF) or 'bd_only' (exp(-gamma BD), Eqs. 4-7 without the depth gate)",
    choices=VARIANTS)

#: Model parameters: the :class:`BdConfig` fields (``model`` first), then ``variant``.
MODEL_PARAMS: tuple[ParamSpec, ...] = (
    spec_of(BdConfig, 'model'), VARIANT_PARAM, *config_params(BdConfig, exclude=('model',)))

#: Prefix of the parameters that set :class:`TrackerConfig` fields.
TRACK_PREFIX = 'track_'

#: Tracker parameters: ``track_foci`` (node-only) and ``track_<TrackerConfig field>``.
TRACK_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec('track_foci', True, 'track the foci over frames: stable order (hysteresis) and '
              'focus ids; off = per-frame order, id = rank'),
    *(replace(spec, name=TRACK_PREFIX + spec.name) for spec in config_params(TrackerConfig)),
)

PARAMS: tuple[ParamSpec, ...] = MODEL_PARAMS + TRACK_PARAMS

#: BdConfig fields set from parameters of the same name.
CONFIG_FIELDS: tuple[str, ...] = tuple(p.name for p in MODEL_PARAMS if p is not VARIANT_PARAM)
#: TrackerConfig fields set from ``track_<field>`` parameters.
TRACKER_FIELDS: tuple[str, ...] = tuple(p.name[len(TRACK_PREFIX):] for p in TRACK_PARAMS
                                        if p.name != 'track_foci')

#: ``results[0].hypothesis.class_id`` of every ``~/attention`` detection.
FOCUS_CLASS_ID = 'salient_region'


class NodeConfig(NamedTuple):
    """What the node's parameters configure: the model and (None = off) the tracker."""

    model: BdConfig
    tracker: TrackerConfig | None

#: Largest ``Detection2D.id`` (and ``~/regions`` value); tracker ids wrap into 1..MAX_ID.
MAX_ID = 65535


def make_bd_config(values: dict[str, Any]) -> BdConfig:
    """:class:`BdConfig` from parameter values (raises ``ValueError`` for a refused value)."""
    return BdConfig.variant(str(values['variant']),
                            **{name: values[name] for name in CONFIG_FIELDS})


def make_tracker_config(values: dict[str, Any]) -> TrackerConfig | None:
    """:class:`TrackerConfig` from the ``track_*`` values (None when ``track_foci`` is off)."""
    if not values['track_foci']:
        return None
    return TrackerConfig(**{name: values[TRACK_PREFIX + name] for name in TRACKER_FIELDS})


def make_node_config(values: dict[str, Any]) -> NodeConfig:
    """Model and tracker configs (raises ``ValueError`` for a refused value)."""
    return NodeConfig(make_bd_config(values), make_tracker_config(values))


def message_ids(n_foci: int, focus_ids: list[int] | None) -> list[int]:
    """``Detection2D.id`` values of the foci in attention order, in 1..:data:`MAX_ID`.

    ``focus_ids`` are the tracker's stable ids (>= 1), wrapped into the range (an id is reused
    only after 65535 newer tracks); ``None`` (no tracking) gives the ranks 1..K.
    """
    if focus_ids is None:
        return list(range(1, n_foci + 1))
    return [(int(i) - 1) % MAX_ID + 1 for i in focus_ids]


def region_image(labels: np.ndarray, attention: list[Focus], ids: list[int]) -> np.ndarray:
    """The ``~/regions`` mono16 image: focus k's region holds ``ids[k]``, the rest 0.

    Parameters
    ----------
    labels : (H, W) int
        Region ids 0..R-1 (:attr:`BdResult.labels`).
    attention : list of Focus
    ids : list of int
        One value in 1..:data:`MAX_ID` per focus (:func:`message_ids`).

    Returns
    -------
    (H, W) uint16
    """
    lab = np.asarray(labels)
    if lab.size == 0:
        return np.zeros(lab.shape, np.uint16)
    lut = np.zeros(int(lab.max()) + 1, np.uint16)
    for f, i in zip(attention, ids, strict=True):
        lut[f.label] = i
    return lut[lab]


def attention_detections(header: Any, attention: list[Focus], ids: list[int]
                         ) -> Detection2DArray:
    """The ``~/attention`` message: foci in attention order (module docstring)."""
    return detections.detection_array(header, [
        detections.Item(f.bbox_xywh, FOCUS_CLASS_ID, float(f.score), str(int(i)))
        for f, i in zip(attention, ids, strict=True)])


def draw_overlay(bgr: np.ndarray, result: BdResult,
                 focus_ids: list[int] | None = None) -> np.ndarray:
    """Debug view like the paper's Fig. 22E: saliency-dimmed image, numbered foci.

    The colour image is scaled by ``0.35 + 0.65 * S``; each focus's region contour is drawn
    (first focus red, the others yellow) and its rank is written in red (white outline) at the
    region centroid, followed by ``#<focus id>`` in yellow when ``focus_ids`` are given.
    """
    sal = np.clip(result.saliency, 0.0, 1.0)[..., None]
    out = (bgr.astype(np.float32) * (0.35 + 0.65 * sal)).astype(np.uint8)
    h, w = out.shape[:2]
    thick = max(1, int(round(min(h, w) / 240)))
    scale = max(0.4, min(h, w) / 480.0)
    for f in result.attention:
        x, y, bw, bh = f.bbox_xywh
        mask = (result.labels[y:y + bh, x:x + bw] == f.label).astype(np.uint8)
        contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE,
                                       offset=(x, y))
        colour = (0, 0, 255) if f.rank == 1 else (0, 220, 255)
        cv2.drawContours(out, contours, -1, colour, thick, cv2.LINE_AA)
    font = cv2.FONT_HERSHEY_SIMPLEX
    for k, f in enumerate(result.attention):
        text = str(f.rank)
        (tw, th), _ = cv2.getTextSize(text, font, scale, 2 * thick)
        org = (int(round(f.centroid_xy[0] - tw / 2)), int(round(f.centroid_xy[1] + th / 2)))
        outlined_text(out, text, org, scale, (0, 0, 255), 2 * thick, outline=(255, 255, 255),
                      outline_px=3, font=font)
        if focus_ids is not None:
            tag = f'#{focus_ids[k]}'
            at = (org[0] + tw + 2, org[1])
            outlined_text(out, tag, at, 0.6 * scale, (0, 220, 255), thick, font=font)
    return out


class SaliencyNode(RgbdNodeBase):
    """Background-distribution RGB-D saliency and attention order (see module docstring)."""

    PARAMS = PARAMS

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('saliency_node', **kwargs)
        self._pub_attention = self.output_publisher(Detection2DArray, '~/attention')
        self._pub_foci_3d = self.output_publisher(Detection3DArray, '~/foci_3d')
        self._pub_gaze = self.output_publisher(PointStamped, '~/gaze')
        self._pub_regions = self.output_publisher(Image, '~/regions')
        self._pub_saliency = self.output_publisher(Image, '~/saliency')
        self._pub_raw = self.output_publisher(Image, '~/saliency_raw')
        self._pub_overlay = self.output_publisher(Image, '~/debug/overlay')
        self._tracker: FocusTracker | None = None
        self._tracked_model: BdConfig | None = None

    def make_config(self, values: dict[str, Any]) -> NodeConfig:
        return make_node_config(values)

    def track(self, frame: RgbdFrame, res: BdResult, cfg: NodeConfig
              ) -> tuple[BdResult, list[int] | None]:
        """The tracked attention order and focus ids (unchanged, None without tracking)."""
        if cfg.tracker is None:
            self._tracker = None
            return res, None
        if self._tracker is None or self._tracked_model != cfg.model:
            if self._tracker is None:
                self._tracker = FocusTracker(cfg.tracker)
            else:  # scores of another model are not comparable: restart (ids go on)
                self._tracker.reset()
            self._tracked_model = cfg.model
        self._tracker.cfg = cfg.tracker
        tracked: list[TrackedFocus] = self._tracker.update(
            frame.color_bgr, res.labels, res.attention, stamp_ns(frame.header) * 1e-9)
        if self._tracker.state.scene_change:
            self.stats['scene_changes'] += 1
        return replace(res, attention=[t.focus for t in tracked]), [t.focus_id for t in tracked]

    def process(self, frame: RgbdFrame) -> None:
        cfg: NodeConfig = self.config
        res = compute_saliency(frame.color_bgr, frame.depth_m, cfg.model)
        res, ids = self.track(frame, res, cfg)
        header = frame.header
        msg_ids = message_ids(len(res.attention), ids)
        self._pub_attention.publish(attention_detections(header, res.attention, msg_ids))
        if self.wanted(self._pub_foci_3d) or self.wanted(self._pub_gaze):
            self.publish_3d(frame, res, msg_ids)
        regions = region_image(res.labels, res.attention, msg_ids)
        self._pub_regions.publish(image_io.mono16_to_image(regions, header))
        sal = np.clip(res.saliency, 0.0, 1.0)
        self._pub_saliency.publish(unit_map_to_mono8(sal, header))
        self._pub_raw.publish(image_io.float32_to_image(sal, header))
        if self.wanted(self._pub_overlay):
            self._pub_overlay.publish(
                image_io.bgr_to_image(draw_overlay(frame.color_bgr, res, ids), header))
            self.stats['overlay_published'] += 1


    def publish_3d(self, frame: RgbdFrame, res: BdResult, msg_ids: list[int]) -> None:
        """``~/foci_3d`` and ``~/gaze`` (none without intrinsics)."""
        if frame.intrinsics is None:
            self.warn_throttled('no_intrinsics_3d', 'no CameraInfo / disparity focal length: '
                                'no ~/foci_3d or ~/gaze')
            self.stats['frames_without_3d'] += 1
            return
        msg, first = detections3d.focus_detections_3d(
            frame.header, res.labels, res.attention, msg_ids, FOCUS_CLASS_ID, frame.depth_m,
            frame.intrinsics)
        self._pub_foci_3d.publish(msg)
        if first is not None:
            self._pub_gaze.publish(detections3d.gaze_point(frame.header, first))


def main(args: list[str] | None = None) -> None:
    run_node(SaliencyNode, args)


if __name__ == '__main__':
    main()
