"""``discovery_node``: saliency-based object discovery on RGB-D frames with late fusion.

Runs :func:`sdp_ros.algorithms.discovery.discover_objects` (ICRA 2015 paper, Sec. III: VOCUS2
saliency, salient blobs, segmentations M1-M4, candidates, ranking R1-R3) on every synchronized
colour + depth pair (or colour + stereo_msgs/DisparityImage) and publishes, all with the **colour
image's header** (never restamped):

``~/candidates`` (vision_msgs/Detection2DArray, conventions of :mod:`sdp_ros.messages.detections`)
    One detection per candidate, best first: ``id = str(rank)`` (1 = best; the candidate's
    value in ``~/labels``), ``results[0].hypothesis.class_id`` = the segmentation that produced
    it (``'M1'`` colour, ``'M2'`` depth, ``'M3'`` RGB-D; discovery is class-agnostic),
    ``score`` = the ranking score (higher = better: R1 saliency x sqrt(area), R2 ``-kappa`` in
    metres (the lowest finite float32 without measurable 3D convexity), R3 SVM object
    probability of the late fusion; non-increasing: a demoted duplicate reports at most the
    score of the candidate ranked before it), ``bbox`` = the mask's bounding box (integer
    pixels: top-left ``(x, y)``, size ``w x h``, ``center = (x + w/2, y + h/2)``). Published
    last of the frame's outputs; **the authority on the number of candidates N**.
``~/candidates_3d`` (vision_msgs/Detection3DArray, conventions of
:mod:`sdp_ros.messages.detections3d`, built only while subscribed)
    The candidates with valid depth in metres, colour camera optical frame: same ``id``,
    ``class_id`` and ``score`` as in ``~/candidates``, ``bbox`` = the axis-aligned box of the
    mask's points (mixed-depth pixels at depth edges removed), ``results[0].pose`` =
    their robust centre. Published just before ``~/candidates``.
``~/labels`` (sensor_msgs/Image ``mono16``, full resolution)
    Label image (:mod:`sdp_ros.messages.label_images`): pixel = ``id`` (rank) of the
    best-ranked candidate whose mask covers it, 0 where none does; ``labels == rank`` is the
    exact mask of every candidate no better candidate overlaps. Viewable in rviz / rqt (16-bit
    grey).
``~/candidate_masks`` (sensor_msgs/Image ``mono8``, built only while subscribed)
    Every candidate's own mask, also where better candidates overlap it: the masks cropped to
    their boxes, stacked top to bottom in rank order, left-aligned, 255 inside (the *mask
    atlas* of :mod:`sdp_ros.messages.label_images`; ``sum(h)`` rows x ``max(w)`` columns, a
    ``height = 0`` image when N = 0). Decode with
    :func:`sdp_ros.messages.label_images.decode_mask_atlas` (or by the rule: rows
    ``[o_k, o_k + h_k)``, columns ``[0, w_k)`` of detection k, ``o_k`` = sum of the heights
    before it).
``~/saliency`` (sensor_msgs/Image ``mono8``)
    VOCUS2 saliency map ``round(255 * sal)``, ``sal`` in [0, 1].
``~/debug/overlay`` (sensor_msgs/Image ``bgr8``, built only while subscribed)
    Colour image with the contours of the best ``overlay_max_candidates`` candidates
    (colour by source: M1 orange, M2 cyan, M3 magenta; rank 1 red and thicker) and their rank
    numbers.

Intrinsics: from ``color/camera_info`` or the DisparityImage's focal length (see
:mod:`sdp_ros.nodes.rgbd_base`); without either the node warns (throttled), counts
``intrinsics_fallback`` and uses ``fx = fy = fallback_focal_factor * W``,
``cx = (W - 1) / 2``, ``cy = (H - 1) / 2``.

Working resolution: frames wider than ``work_width`` (640) are processed at that width, as
saliency_node does (:class:`~sdp_ros.algorithms.discovery.DiscoveryConfig`); the outputs keep
the input size (masks up-sampled by nearest neighbour, only when ``~/candidate_masks`` or the
overlay is subscribed; the table's boxes and areas are exact without them).

Parameters: :data:`PARAMS` (the :class:`~sdp_ros.algorithms.discovery.DiscoveryConfig` fields with
its defaults except ``top_n`` = 20 instead of 50, mask bandwidth) and the common RGB-D ones. All
of :data:`PARAMS` can be changed at runtime (taken by the next frame); a value outside its
range, or one :class:`DiscoveryConfig` refuses, or an R3 model file that cannot be loaded, is
rejected with the reason.
"""
from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from sensor_msgs.msg import Image
import threadpoolctl
from vision_msgs.msg import Detection2DArray, Detection3DArray

from sdp_ros.algorithms.camera import Intrinsics
from sdp_ros.algorithms.discovery import DiscoveryConfig, discover_objects
from sdp_ros.algorithms.discovery_candidates import Candidate
from sdp_ros.algorithms.discovery_ranking import SvmModel, resolve_svm_model_path
from sdp_ros.algorithms.drawing import outlined_text
from sdp_ros.algorithms.params import config_params, spec_of
from sdp_ros.algorithms.segmentation3d import SurfaceClusterConfig
from sdp_ros.algorithms.vocus2 import Vocus2Config
from sdp_ros.messages import detections, detections3d, image_io, label_images
from sdp_ros.messages.unit_maps import unit_map_to_mono8
from sdp_ros.nodes.rgbd_base import ParamSpec, RgbdFrame, RgbdNodeBase, run_node

_V = Vocus2Config.cluttered_indoor()

#: Node default number of candidates (DiscoveryConfig: 50).
DEFAULT_TOP_N = 20

#: Node parameters: the :class:`DiscoveryConfig` fields (``top_n`` = :data:`DEFAULT_TOP_N`),
#: the VOCUS2 sigmas (cluttered-indoor preset) and M2 tolerances the node exposes, prefixed
#: ``vocus2_`` / ``surface_``, and the node's own values.
PARAMS: tuple[ParamSpec, ...] = (
    *config_params(DiscoveryConfig, exclude=('svm_model_path',),
                   overrides={'top_n': {'default': DEFAULT_TOP_N}}),
    *(replace(spec_of(Vocus2Config, n, default=getattr(_V, n)), name=f'vocus2_{n}')
      for n in ('center_sigma', 'surround_sigma')),
    *(replace(spec_of(SurfaceClusterConfig, n), name=f'surface_{n}')
      for n in ('max_angle_deg', 'dist_a_m', 'dist_b_per_m')),
    spec_of(DiscoveryConfig, 'svm_model_path'),
    ParamSpec('fallback_focal_factor', 0.8, 'without CameraInfo / disparity f: fx = fy = '
              'factor * image width, pixels', 0.05, 10.0),
    ParamSpec('overlay_max_candidates', 10, 'candidates drawn on ~/debug/overlay', 0, 1000),
    ParamSpec('blas_threads', 1, 'threads of the BLAS library (the R3 SVM kernel product) in '
              'this process; 0 = the library default (one per core); one thread: a second '
              'one waiting for a busy core made the product 100x slower', 0, 256),
)


#: Overlay contour colours (BGR) per source.
_SOURCE_BGR = {'M1': (0, 165, 255), 'M2': (255, 255, 0), 'M3': (255, 0, 255)}


def parse_thresholds(text: str) -> tuple[float, ...]:
    """``'0.6,0.7'`` -> ``(0.6, 0.7)``; ``ValueError`` naming ``thresholds`` otherwise."""
    try:
        values = tuple(float(t) for t in str(text).replace(' ', '').split(',') if t)
    except ValueError:
        raise ValueError(f'thresholds: cannot parse {text!r} (expected e.g. "0.6,0.7")') \
            from None
    if not values or not all(0.0 < t < 1.0 for t in values):
        raise ValueError(f'thresholds must be non-empty, each in (0, 1): {text!r}')
    return values


def make_discovery_config(values: dict[str, Any]) -> DiscoveryConfig:
    """:class:`DiscoveryConfig` from parameter values (``ValueError`` for a refused value).

    For R3 the model file is resolved (:func:`resolve_svm_model_path`) and loaded once, so a
    missing or corrupt model is refused here rather than on every frame.
    """
    path = resolve_svm_model_path(str(values['svm_model_path']))
    if values['ranking'] == 'R3':
        if not path or not Path(path).is_file():
            raise ValueError(f'svm_model_path: R3 needs the SVM model JSON, not found '
                             f'({path or "config/discovery_svm.json"})')
        try:
            SvmModel.load(path)
        except Exception as exc:  # noqa: BLE001 - any load failure is a refused value
            raise ValueError(f'svm_model_path: cannot load {path}: {exc}') from None
    vocus = Vocus2Config.cluttered_indoor(center_sigma=float(values['vocus2_center_sigma']),
                                          surround_sigma=float(values['vocus2_surround_sigma']))
    surface = SurfaceClusterConfig(max_angle_deg=float(values['surface_max_angle_deg']),
                                   dist_a_m=float(values['surface_dist_a_m']),
                                   dist_b_per_m=float(values['surface_dist_b_per_m']))
    return DiscoveryConfig(
        method=str(values['method']), ranking=str(values['ranking']),
        top_n=int(values['top_n']), thresholds=parse_thresholds(values['thresholds']),
        overlap=float(values['overlap']), felz_k=float(values['felz_k']),
        felz_sigma=float(values['felz_sigma']), felz_min_size=int(values['felz_min_size']),
        felz_scale=float(values['felz_scale']), work_scale=float(values['work_scale']),
        work_width=int(values['work_width']), fusion=str(values['fusion']),
        fusion_lead=str(values['fusion_lead']), nms_iou=float(values['nms_iou']),
        min_score=float(values['min_score']),
        dedup_iou=float(values['dedup_iou']),
        segment_candidates=bool(values['segment_candidates']),
        min_seed_saliency=float(values['min_seed_saliency']),
        max_seeds=int(values['max_seeds']),
        min_candidate_frac=float(values['min_candidate_frac']), vocus2=vocus, surface=surface,
        svm_model_path=path or None)


def set_blas_threads(n: int) -> None:
    """Limit the process's BLAS thread pools to ``n`` threads (0: restore the default)."""
    global _BLAS_LIMIT
    if _BLAS_LIMIT is not None:
        _BLAS_LIMIT.restore_original_limits()
        _BLAS_LIMIT = None
    if n > 0:
        _BLAS_LIMIT = threadpoolctl.threadpool_limits(limits=n, user_api='blas')


_BLAS_LIMIT: threadpoolctl.threadpool_limits | None = None


def fallback_intrinsics(width: int, height: int, factor: float) -> Intrinsics:
    """Intrinsics used without camera intrinsics: ``fx = fy = factor * width``, centred."""
    f = float(factor) * float(width)
    return Intrinsics(f, f, (width - 1) / 2.0, (height - 1) / 2.0, int(width), int(height))


def candidate_detections(header: Any, cands: list[Candidate]) -> Detection2DArray:
    """The ``~/candidates`` message: rank order, ``id = str(rank)``, class = source."""
    return detections.detection_array(header, [
        detections.Item(c.bbox_xywh, c.source, float(c.score), str(c.rank)) for c in cands])


def candidate_labels(cands: list[Candidate], shape: tuple[int, int]) -> np.ndarray:
    """The ``~/labels`` image: ``(H, W) uint16``, best-ranked covering candidate's rank.

    When every candidate holds its mask at working resolution with the frame's shared
    up-sampling maps, the label image is painted there and up-sampled once (the same image
    as painting the up-sampled masks, without building them).
    """
    ranks = [c.rank for c in cands]
    maps = cands[0].work_maps if cands else None
    if maps is not None and all(c.work_maps is maps and c.work_mask is not None
                                for c in cands):
        rows, cols = maps
        small = label_images.label_image([c.work_mask for c in cands], ranks,
                                         (len(rows), len(cols)))
        out = small.repeat(rows, axis=0).repeat(cols, axis=1)
        if out.shape == tuple(shape):
            return out
    return label_images.label_image([c.mask for c in cands], ranks, shape)


def candidate_atlas(cands: list[Candidate]) -> np.ndarray:
    """The ``~/candidate_masks`` atlas: masks cropped to their boxes, in rank order."""
    return label_images.mask_atlas([c.mask for c in cands], [c.bbox_xywh for c in cands])


def _label_anchor(mask: np.ndarray, bbox: tuple[int, int, int, int]) -> tuple[int, int]:
    """Interior point of a mask farthest from its border (x, y), for the rank label."""
    x, y, bw, bh = bbox
    crop = np.zeros((bh + 2, bw + 2), np.uint8)
    crop[1:-1, 1:-1] = mask[y:y + bh, x:x + bw]
    dist = cv2.distanceTransform(crop, cv2.DIST_L2, 3)
    r, c = np.unravel_index(int(np.argmax(dist)), dist.shape)
    return (x + int(c) - 1, y + int(r) - 1)


def draw_overlay(bgr: np.ndarray, cands: list[Candidate], max_candidates: int = 10
                 ) -> np.ndarray:
    """Debug view: contours of the best ``max_candidates`` and their rank numbers.

    Contours are coloured by source (:data:`_SOURCE_BGR`), rank 1 red and thicker; worse
    candidates are drawn first so better ones stay on top. The rank is written in red with a
    white outline at the interior point of the mask farthest from its border, moved down
    when it would cover the label of a better candidate.
    """
    out = np.ascontiguousarray(bgr).copy()
    h, w = out.shape[:2]
    thick = max(1, int(round(min(h, w) / 320)))
    scale = max(0.35, min(h, w) / 640.0)
    shown = [c for c in cands if c.rank <= max_candidates and c.bbox_xywh[2] > 0
             and c.bbox_xywh[3] > 0]
    for c in sorted(shown, key=lambda c: -c.rank):
        x, y, bw, bh = c.bbox_xywh
        m = np.ascontiguousarray(c.mask[y:y + bh, x:x + bw], dtype=np.uint8)
        contours, _ = cv2.findContours(m, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE,
                                       offset=(x, y))
        colour = (0, 0, 255) if c.rank == 1 else _SOURCE_BGR.get(c.source, (0, 255, 0))
        cv2.drawContours(out, contours, -1, colour, thick * (2 if c.rank == 1 else 1),
                         cv2.LINE_AA)
    placed: list[tuple[int, int, int, int]] = []
    for c in sorted(shown, key=lambda c: c.rank):
        text = str(c.rank)
        (tw, th), _ = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, scale, thick)
        ax, ay = _label_anchor(c.mask, c.bbox_xywh)
        x0, y0 = ax - tw // 2, ay - th // 2
        for _ in range(8):  # step below labels already placed
            if not any(x0 < px1 and px0 < x0 + tw and y0 < py1 and py0 < y0 + th
                       for px0, py0, px1, py1 in placed):
                break
            y0 += th + 4
        x0 = int(min(max(x0, 0), max(w - tw, 0)))
        y0 = int(min(max(y0, 0), max(h - th - 1, 0)))
        placed.append((x0, y0, x0 + tw, y0 + th))
        org = (x0, y0 + th)
        outlined_text(out, text, org, scale, (0, 0, 255), thick, outline=(255, 255, 255))
    return out


class DiscoveryNode(RgbdNodeBase):
    """Object candidates from RGB-D frames (see module docstring)."""

    PARAMS = PARAMS

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('discovery_node', **kwargs)
        self._pub_candidates = self.output_publisher(Detection2DArray, '~/candidates')
        self._pub_candidates_3d = self.output_publisher(Detection3DArray, '~/candidates_3d')
        self._pub_labels = self.output_publisher(Image, '~/labels')
        self._pub_masks = self.output_publisher(Image, '~/candidate_masks')
        self._pub_saliency = self.output_publisher(Image, '~/saliency')
        self._pub_overlay = self.output_publisher(Image, '~/debug/overlay')

        self._apply_blas_threads(int(self.values['blas_threads']))

    def make_config(self, values: dict[str, Any]) -> DiscoveryConfig:
        return make_discovery_config(values)

    def on_config_changed(self, values: dict[str, Any]) -> None:
        super().on_config_changed(values)  # slop_s reaches the synchronizer
        self._apply_blas_threads(int(values['blas_threads']))

    def _apply_blas_threads(self, n: int) -> None:
        # A second OpenBLAS thread on a busy core makes the 100 x 4000 kernel product wait
        # (measured 24-32 ms instead of 0.3 ms, docs/results/benchmark.md#discovery_node).
        set_blas_threads(n)

    def _intrinsics(self, frame: RgbdFrame) -> Intrinsics:
        frame = self.wait_camera_info(frame)  # first frame before the first CameraInfo
        if frame.intrinsics is not None:
            return frame.intrinsics
        h, w = frame.depth_m.shape
        factor = float(self.values['fallback_focal_factor'])
        self.stats['intrinsics_fallback'] += 1
        self.warn_throttled('no_intrinsics', 'no CameraInfo / disparity focal length: using '
                            f'fx = fy = {factor:g} * width = {factor * w:.1f} px')
        return fallback_intrinsics(w, h, factor)

    def process(self, frame: RgbdFrame) -> None:
        cfg: DiscoveryConfig = self.config
        header = frame.header
        intrinsics = self._intrinsics(frame)
        res = discover_objects(frame.color_bgr, frame.depth_m, intrinsics, cfg)
        h, w = frame.color_bgr.shape[:2]
        cands = res.candidates
        self._pub_labels.publish(
            image_io.mono16_to_image(candidate_labels(cands, (h, w)), header))
        if self.wanted(self._pub_masks):
            self._pub_masks.publish(label_images.atlas_to_image(candidate_atlas(cands), header))
            self.stats['masks_published'] += 1
        self._pub_saliency.publish(unit_map_to_mono8(res.saliency, header))
        if self.wanted(self._pub_overlay):
            self._pub_overlay.publish(image_io.bgr_to_image(
                draw_overlay(frame.color_bgr, cands,
                             int(self.values['overlay_max_candidates'])), header))
            self.stats['overlay_published'] += 1
        if self.wanted(self._pub_candidates_3d):
            self._pub_candidates_3d.publish(detections3d.candidate_detections_3d(
                header, cands, frame.depth_m, intrinsics))
        # the detections last: when they arrive, the frame's other outputs have been sent
        self._pub_candidates.publish(candidate_detections(header, cands))
        self.stats['candidates_total'] += len(cands)


def main(args: list[str] | None = None) -> None:
    run_node(DiscoveryNode, args)


if __name__ == '__main__':
    main()
