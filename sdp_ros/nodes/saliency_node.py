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
import numpy as np
from sensor_msgs.msg import Image
from vision_msgs.msg import Detection2DArray

from sdp_ros.algorithms.bd_saliency import BdConfig, BdResult, Focus, compute_saliency
from sdp_ros.algorithms.drawing import outlined_text
from sdp_ros.algorithms.focus_tracking import FocusTracker, TrackedFocus, TrackerConfig
from sdp_ros.messages import detections, image_io
from sdp_ros.messages.unit_maps import unit_map_to_mono8
from sdp_ros.nodes.rgbd_base import ParamSpec, RgbdFrame, RgbdNodeBase, run_node, stamp_ns

_D = BdConfig()
_T = TrackerConfig()

#: Model parameters (names, defaults = :class:`BdConfig` defaults, ranges, units).
MODEL_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec('model', _D.model, "'rgbd': the paper's model with the measured departures "
              "(depth foreground, refinement; docs/nodes/saliency_node.md); 'paper': Eqs. 1-8 "
              'only (the fg_* and refine_* parameters are then ignored)',
              choices=('rgbd', 'paper')),
    ParamSpec('variant', 'full', "model: 'full' (Sal = P exp(-gamma BD), Eq. 8), 'rs_only' "
              "(primary term, Eqs. 1-3) or 'bd_only' (exp(-gamma BD), Eqs. 4-7)",
              choices=('full', 'rs_only', 'bd_only')),
    ParamSpec('n_bins', _D.n_bins, 'N, quantisation levels per RGB channel of the colour '
              'delegation histogram (N^3 bins)', 2, 64),
    ParamSpec('phi', _D.phi, 'area fraction of a region covered by its delegated colours, '
              '(0, 1]', 0.0, 1.0),
    ParamSpec('alpha', _D.alpha, 'strength of the spatial distance in the primary saliency '
              '(Eq. 3), 1 / normalised image units', 0.0, 100.0),
    ParamSpec('beta', _D.beta, 'strength of the region roundness in the background '
              'distribution (Eq. 4)', 0.0, 100.0),
    ParamSpec('gamma', _D.gamma, 'range of the background distribution in the combination '
              '(Eq. 8)', 0.0, 100.0),
    ParamSpec('seg_k', _D.seg_k, 'Felzenszwalb threshold k of the RGB-D segmentation, 8-bit '
              'colour units, > 0', 0.0, 100000.0),
    ParamSpec('seg_sigma', _D.seg_sigma, 'Gaussian pre-smoothing of the segmentation, '
              'working-resolution pixels', 0.0, 20.0),
    ParamSpec('seg_min_size', _D.seg_min_size, 'minimum segment size, working-resolution '
              'pixels', 1, 1000000),
    ParamSpec('depth_weight', _D.depth_weight, 'weight of the normalised depth relative to '
              'colour in the segmentation edge weight (0 = colour only)', 0.0, 100.0),
    ParamSpec('depth_sigma', _D.depth_sigma, 'extra Gaussian smoothing of the depth channel '
              'of the segmentation, working-resolution pixels (0 = off)', 0.0, 50.0),
    ParamSpec('work_width', _D.work_width, 'width of the working resolution, pixels (narrower '
              'images run at full resolution)', 16, 8192),
    ParamSpec('fg_weight', _D.fg_weight, 'weight of the depth foreground in the primary term '
              'P = (1 - w c) RS + w c DF (0 = off), [0, 1]', 0.0, 1.0),
    ParamSpec('fg_radius_frac', _D.fg_radius_frac, 'radius of the depth foreground opening '
              '(about the half-size of the largest protruding object), fraction of the '
              'working height, > 0', 0.0, 1.0),
    ParamSpec('fg_tau', _D.fg_tau, 'relative nearness to the background surface at which the '
              'depth foreground saturates, > 0', 0.0, 1.0),
    ParamSpec('fg_sigma', _D.fg_sigma, 'Gaussian smoothing of the inverse depth before the '
              'opening, working-resolution pixels (0 = off)', 0.0, 20.0),
    ParamSpec('fg_min_valid', _D.fg_min_valid, 'share of valid depth a working pixel needs '
              'to count, [0, 1]', 0.0, 1.0),
    ParamSpec('fg_line_factor', _D.fg_line_factor, 'half-length, in opening radii, of the '
              'horizontal segment that also bounds the background (keeps table edges from '
              'protruding; 0 = disc only)', 0.0, 20.0),
    ParamSpec('fg_bd_gate', _D.fg_bd_gate, 'BD of a region becomes BD (1 - g c DF), [0, 1]',
              0.0, 1.0),
    ParamSpec('refine_radius_frac', _D.refine_radius_frac, 'guided-filter refinement radius, '
              'fraction of the image height (0 = off: constant per region)', 0.0, 0.5),
    ParamSpec('refine_eps', _D.refine_eps, 'guided-filter regularisation, squared grey levels '
              'in [0, 1], > 0', 0.0, 1.0),
    ParamSpec('min_region_area_frac', _D.min_region_area_frac, 'minimum region area to enter '
              'the attention order, fraction of the image, [0, 1)', 0.0, 1.0),
    ParamSpec('min_saliency', _D.min_saliency, 'minimum normalised region saliency to enter '
              'the attention order', 0.0, 1.0),
    ParamSpec('max_foci', _D.max_foci, 'maximum number of foci in the attention order', 0,
              1000),
)

#: Tracker parameters (``track_<TrackerConfig field>``, defaults = :class:`TrackerConfig`).
TRACK_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec('track_foci', True, 'track the foci over frames: stable order (hysteresis) and '
              'focus ids; off = per-frame order, focus_id 0'),
    ParamSpec('track_width', _T.width, 'width of the tracker images, pixels', 16, 4096),
    ParamSpec('track_iou_min', _T.iou_min, 'smallest region IoU associating a focus with a '
              'track, (0, 1]', 0.0, 1.0),
    ParamSpec('track_center_dist_max', _T.center_dist_max, 'second association of what the '
              'IoU left: centroids at most this many region diameters apart (0 = off)', 0.0,
              100.0),
    ParamSpec('track_max_misses', _T.max_misses, 'frames a track survives unseen', 0, 1000),
    ParamSpec('track_score_smoothing', _T.score_smoothing, 'weight of the current score in '
              'the smoothed score, (0, 1] (1 = none)', 0.0, 1.0),
    ParamSpec('track_switch_margin', _T.switch_margin, 'smoothed-score lead needed to pass a '
              'higher focus in the order', 0.0, 1.0),
    ParamSpec('track_switch_frames', _T.switch_frames, 'frames of lead before the first focus '
              'changes', 1, 1000),
    ParamSpec('track_motion', _T.motion, 'compensate the global image shift (phase '
              'correlation) before associating'),
    ParamSpec('track_min_response', _T.min_response, 'phase-correlation peak below which the '
              'frames count as unrelated (scene change), [0, 1]', 0.0, 1.0),
    ParamSpec('track_min_matched', _T.min_matched, 'scene change below this share of the '
              "previous foci's score matched again, [0, 1]", 0.0, 1.0),
    ParamSpec('track_max_brightness_ratio', _T.max_brightness_ratio, 'scene change when the '
              'mean grey level changes by more than this factor', 1.0, 100.0),
    ParamSpec('track_settle_frames', _T.settle_frames, 'frames without hysteresis after a '
              'scene change', 1, 1000),
    ParamSpec('track_max_gap_s', _T.max_gap_s, 'a larger stamp gap (or time going back) '
              'restarts the tracker, s', 0.001, 3600.0),
)

PARAMS: tuple[ParamSpec, ...] = MODEL_PARAMS + TRACK_PARAMS

#: BdConfig fields set from parameters of the same name.
CONFIG_FIELDS: tuple[str, ...] = tuple(p.name for p in MODEL_PARAMS if p.name != 'variant')
#: TrackerConfig fields set from ``track_<field>`` parameters.
TRACKER_FIELDS: tuple[str, ...] = tuple(p.name[len('track_'):] for p in TRACK_PARAMS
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
    return TrackerConfig(**{name: values[f'track_{name}'] for name in TRACKER_FIELDS})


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
        regions = region_image(res.labels, res.attention, msg_ids)
        self._pub_regions.publish(image_io.mono16_to_image(regions, header))
        sal = np.clip(res.saliency, 0.0, 1.0)
        self._pub_saliency.publish(unit_map_to_mono8(sal, header))
        self._pub_raw.publish(image_io.float32_to_image(sal, header))
        if self.wanted(self._pub_overlay):
            self._pub_overlay.publish(
                image_io.bgr_to_image(draw_overlay(frame.color_bgr, res, ids), header))
            self.stats['overlay_published'] += 1



def main(args: list[str] | None = None) -> None:
    run_node(SaliencyNode, args)


if __name__ == '__main__':
    main()
