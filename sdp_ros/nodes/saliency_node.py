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
    One detection per focus of attention, in attention-shift order (most salient first; the
    k-th detection is focus rank k + 1): ``id`` = :func:`focus_id` (today the focus's region
    value in ``~/regions``, so ``regions == int(id)`` is its exact mask),
    ``results[0].hypothesis.class_id = 'salient_region'``, ``score`` = normalised region
    saliency in [0, 1], ``bbox`` = the region's bounding box (integer pixels: top-left
    ``(x, y)``, size ``w x h``, ``center = (x + w/2, y + h/2)``).
``~/regions`` (sensor_msgs/Image ``mono16``)
    Region label image: pixel value = region id, so ``regions == label`` is the exact mask of
    a focus. With more than 65535 regions (only possible with a huge ``work_width`` and tiny
    ``seg_min_size``) the foci are renumbered ``0..k-1`` (their ids say so) and every other
    region becomes :data:`OTHER_REGION` (65535); the ids in ``~/attention`` follow.
``~/debug/overlay`` (sensor_msgs/Image ``bgr8``, built only while subscribed)
    Colour image dimmed by the saliency, focus contours and the red attention-shift numbers,
    like the paper's Fig. 22E.

Parameters: :data:`PARAMS` (the :class:`~sdp_ros.algorithms.bd_saliency.BdConfig` fields with the
paper's defaults, plus ``variant``) and the common RGB-D ones of :mod:`sdp_ros.nodes.rgbd_base`.
All of :data:`PARAMS` can be changed at runtime (taken by the next frame); a value outside its
range or that :class:`BdConfig` refuses is rejected with the reason.
"""
from __future__ import annotations

from typing import Any

import cv2
import numpy as np
from sensor_msgs.msg import Image
from vision_msgs.msg import Detection2DArray

from sdp_ros.algorithms.bd_saliency import BdConfig, BdResult, Focus, compute_saliency
from sdp_ros.messages import detections, image_io
from sdp_ros.nodes.rgbd_base import ParamSpec, RgbdFrame, RgbdNodeBase, run_node

_D = BdConfig()

#: Model parameters (names, defaults = :class:`BdConfig` defaults, ranges, units).
PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec('variant', 'full', "model: 'full' (Sal = RS exp(-gamma BD), Eq. 8), 'rs_only' "
              "(primary saliency, Eqs. 1-3) or 'bd_only' (exp(-gamma BD), Eqs. 4-7)",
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
              'colour in the segmentation edge weight', 0.0, 100.0),
    ParamSpec('depth_sigma', _D.depth_sigma, 'extra Gaussian smoothing of the depth channel, '
              'working-resolution pixels (0 = off)', 0.0, 50.0),
    ParamSpec('work_width', _D.work_width, 'width of the working resolution, pixels (narrower '
              'images run at full resolution)', 16, 8192),
    ParamSpec('min_region_area_frac', _D.min_region_area_frac, 'minimum region area to enter '
              'the attention order, fraction of the image, [0, 1)', 0.0, 1.0),
    ParamSpec('min_saliency', _D.min_saliency, 'minimum normalised region saliency to enter '
              'the attention order', 0.0, 1.0),
    ParamSpec('max_foci', _D.max_foci, 'maximum number of foci in the attention order', 0,
              1000),
)

#: BdConfig fields set from parameters of the same name.
CONFIG_FIELDS: tuple[str, ...] = tuple(p.name for p in PARAMS if p.name != 'variant')

#: ``results[0].hypothesis.class_id`` of every ``~/attention`` detection.
FOCUS_CLASS_ID = 'salient_region'

#: ``~/regions`` value of the non-focus regions when there are more than 65535 regions.
OTHER_REGION = 65535


def make_bd_config(values: dict[str, Any]) -> BdConfig:
    """:class:`BdConfig` from parameter values (raises ``ValueError`` for a refused value)."""
    return BdConfig.variant(str(values['variant']),
                            **{name: values[name] for name in CONFIG_FIELDS})


def region_image(labels: np.ndarray, attention: list[Focus]) -> tuple[np.ndarray, np.ndarray]:
    """The ``~/regions`` mono16 image and each focus's value in it.

    Parameters
    ----------
    labels : (H, W) int
        Region ids 0..R-1 (:attr:`BdResult.labels`).
    attention : list of Focus

    Returns
    -------
    image : (H, W) uint16
        ``labels`` itself when R <= 65535; otherwise focus k (0-based) has value k and every
        other region :data:`OTHER_REGION`.
    focus_labels : (K,) uint32
        Value of each focus's region in ``image``.
    """
    lab = np.asarray(labels)
    if lab.size == 0 or int(lab.max()) < OTHER_REGION:
        return lab.astype(np.uint16), np.array([f.label for f in attention], np.uint32)
    lut = np.full(int(lab.max()) + 1, OTHER_REGION, np.uint16)
    for k, f in enumerate(attention):
        lut[f.label] = k
    return lut[lab], np.arange(len(attention), dtype=np.uint32)


def focus_id(focus: Focus, region_label: int) -> str:
    """``Detection2D.id`` of a focus: its region's value in ``~/regions`` (as text).

    The single place where a stable focus id (one that follows the same region from frame to
    frame) plugs in; until there is one, the id is the region value, which links the
    detection to its mask (``regions == int(id)``).
    """
    return str(int(region_label))


def attention_detections(header: Any, attention: list[Focus],
                         focus_labels: np.ndarray) -> Detection2DArray:
    """The ``~/attention`` message: foci in attention order (module docstring)."""
    return detections.detection_array(header, [
        detections.Item(f.bbox_xywh, FOCUS_CLASS_ID, float(f.score), focus_id(f, int(label)))
        for f, label in zip(attention, focus_labels, strict=True)])


def draw_overlay(bgr: np.ndarray, result: BdResult) -> np.ndarray:
    """Debug view like the paper's Fig. 22E: saliency-dimmed image, numbered foci.

    The colour image is scaled by ``0.35 + 0.65 * S``; each focus's region contour is drawn
    (first focus red, the others yellow) and its rank is written in red (white outline) at the
    region centroid.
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
    for f in result.attention:
        text = str(f.rank)
        (tw, th), _ = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, scale, 2 * thick)
        org = (int(round(f.centroid_xy[0] - tw / 2)), int(round(f.centroid_xy[1] + th / 2)))
        cv2.putText(out, text, org, cv2.FONT_HERSHEY_SIMPLEX, scale, (255, 255, 255),
                    2 * thick + 3, cv2.LINE_AA)
        cv2.putText(out, text, org, cv2.FONT_HERSHEY_SIMPLEX, scale, (0, 0, 255), 2 * thick,
                    cv2.LINE_AA)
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

    def make_config(self, values: dict[str, Any]) -> BdConfig:
        return make_bd_config(values)

    def process(self, frame: RgbdFrame) -> None:
        cfg: BdConfig = self.config
        res = compute_saliency(frame.color_bgr, frame.depth_m, cfg)
        header = frame.header
        regions, focus_labels = region_image(res.labels, res.attention)
        self._pub_attention.publish(attention_detections(header, res.attention, focus_labels))
        self._pub_regions.publish(image_io.mono16_to_image(regions, header))
        sal = np.clip(res.saliency, 0.0, 1.0)
        self._pub_saliency.publish(
            image_io.mono8_to_image(np.rint(sal * 255.0).astype(np.uint8), header))
        self._pub_raw.publish(image_io.float32_to_image(sal, header))
        if self.wanted(self._pub_overlay):
            self._pub_overlay.publish(
                image_io.bgr_to_image(draw_overlay(frame.color_bgr, res), header))
            self.stats['overlay_published'] += 1


def main(args: list[str] | None = None) -> None:
    run_node(SaliencyNode, args)


if __name__ == '__main__':
    main()
