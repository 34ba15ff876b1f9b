"""``sdp_node``: Salient Depth Partitioning (Chan, Taylor & Riek, IROS 2017) as a ROS 2 node.

Runs :func:`sdp_ros.algorithms.sdp.run_sdp` (Sec. III: gamma downscale, Sobel depth edges, Eq. 1
patch filter, Eq. 2 ROI, Algorithm 1 plane-sweep subpartitioning) on the depth of every
synchronized colour + depth pair (or colour + stereo_msgs/DisparityImage) and publishes, per frame
and in this order, every message with the **colour image's header** (never restamped):

1. ``~/rois`` (vision_msgs/Detection2DArray, conventions of :mod:`sdp_ros.messages.detections`):
   one detection per region of interest k = 0..N-1, ``id = str(k)``, class ``'roi'``, score
   1.0 (SDP does not score its partitions), box in full-resolution pixels (integer top-left
   ``(x, y)`` and size ``w x h``: ``center = (x + w/2, y + h/2)``, ``size = (w, h)``).
   Published with no detections when SDP finds nothing, so a consumer knows the frame has no
   crops.
   Then, while subscribed, ``~/rois_3d`` (vision_msgs/Detection3DArray, conventions of
   :mod:`sdp_ros.messages.detections3d`): for each ROI with valid depth, same ``id``, class and
   score, ``bbox`` = the box of the rectangle's points in metres (colour camera optical frame,
   depth-edge pixels removed, no outlier removal: its z extent is the ROI's depth range, its
   x / y extent the metric size), ``results[0].pose`` = the points' median. Needs the colour
   CameraInfo (or a DisparityImage's focal length).
2. For each ROI k = 0..N-1 in array order: ``~/crops/image`` (sensor_msgs/Image ``bgr8``, the
   colour pixels of the ROI), then ``~/crops/camera_info`` (sensor_msgs/CameraInfo of the
   full camera with ``roi`` = the crop, image_proc ``crop_decimate`` convention, see
   :func:`sdp_ros.messages.camera_info.crop_camera_info`), then, when ``publish_depth_crops`` is
   true, ``~/crops/depth`` (sensor_msgs/Image ``32FC1``, metres, NaN invalid).
   Completeness rule: a frame's crops are complete when N crop images with that stamp have
   arrived whose CameraInfo ``roi`` values match the N boxes; crop k is detection ``id`` k.
3. ``~/roi_mask`` (sensor_msgs/Image ``mono8``, full resolution, 255 inside the ROIs).
4. ``~/debug/overlay`` (sensor_msgs/Image ``bgr8``, built only while subscribed): the colour
   image with the Eq. 1-filtered edge map tinted red (``debug_overlay_edges``) and the ROIs
   drawn in green with their index.

Output publishers are reliable keep-last (``~/crops/*``: depth :data:`CROP_QUEUE_DEPTH`).

Parameters: :data:`PARAMS` (the :class:`~sdp_ros.algorithms.sdp_config.SdpConfig` fields with its
defaults - the paper's values where the paper has one, else what measured best on real data;
``roi_mode: paper`` with ``eq1_shifted_grid: false``, ``border_band_frac: 0.0`` and
``far_hole_size: 5`` is the paper's literal algorithm; ``gamma = 0`` means
:func:`~sdp_ros.algorithms.sdp_config.auto_gamma`) plus
``publish_depth_crops`` and ``debug_overlay_edges``, and the common RGB-D ones of
:mod:`sdp_ros.nodes.rgbd_base`. All of :data:`PARAMS` can be changed at runtime (taken by the
next frame); a value outside its range or refused by :class:`SdpConfig` (e.g.
``min_depth_m >= max_depth_m``, ``rho >= patch_size ** 2``) is rejected with the reason.
"""
from __future__ import annotations

from dataclasses import fields
from typing import Any

import cv2
import numpy as np
from sensor_msgs.msg import CameraInfo, Image
from vision_msgs.msg import Detection2DArray, Detection3DArray

from sdp_ros.algorithms.camera import Intrinsics
from sdp_ros.algorithms.drawing import outlined_text
from sdp_ros.algorithms.params import config_params
from sdp_ros.algorithms.sdp import Rect, SdpResult, rois_to_mask, run_sdp
from sdp_ros.algorithms.sdp_config import SdpConfig
from sdp_ros.messages import camera_info, detections, detections3d, image_io
from sdp_ros.nodes.rgbd_base import ParamSpec, RgbdFrame, RgbdNodeBase, run_node

#: Parameters of the node: every :class:`SdpConfig` field (declared there, with ``gamma: 0`` =
#: auto), then the node's own output switches.
PARAMS: tuple[ParamSpec, ...] = config_params(SdpConfig) + (
    ParamSpec('publish_depth_crops', False, 'also publish ~/crops/depth (32FC1 metres) for '
              'every ROI'),
    ParamSpec('debug_overlay_edges', True, 'tint the Eq. 1-filtered edge map in '
              '~/debug/overlay'),
)

#: SdpConfig fields set from the parameters of the same name.
CONFIG_FIELDS: tuple[str, ...] = tuple(f.name for f in fields(SdpConfig))
#: Of those, the ``double`` parameters (a ROS double may arrive as an int).
_FLOAT_FIELDS = tuple(s.name for s in PARAMS
                      if s.name in CONFIG_FIELDS and s.type_name == 'double')

#: ``results[0].hypothesis`` of every ``~/rois`` detection: class id and score.
ROI_CLASS_ID = 'roi'
ROI_SCORE = 1.0

#: Keep-last depth of the reliable ``~/crops/*`` publishers (several crops per frame).
CROP_QUEUE_DEPTH = 32


def make_sdp_config(values: dict[str, Any]) -> SdpConfig:
    """:class:`SdpConfig` from parameter values (``gamma = 0`` -> auto; ``ValueError`` if
    :class:`SdpConfig` refuses a combination)."""
    kw = {name: values[name] for name in CONFIG_FIELDS if name in values}
    if kw.get('gamma', 0) == 0:
        kw['gamma'] = None
    for name in _FLOAT_FIELDS:
        if name in kw:
            kw[name] = float(kw[name])
    return SdpConfig(**kw)


def roi_detections(header: Any, rois: list[Rect]) -> Detection2DArray:
    """The ``~/rois`` message: detection ``id = str(k)`` for ROI k (module docstring)."""
    return detections.detection_array(header, [
        detections.Item(roi, ROI_CLASS_ID, ROI_SCORE, str(k)) for k, roi in enumerate(rois)])


def detection_rois(msg: Detection2DArray) -> list[Rect]:
    """``(x, y, w, h)`` integer rectangles of a ``~/rois`` message, in its order."""
    return [detections.int_box(detections.box_xywh(d)) for d in msg.detections]


def draw_overlay(bgr: np.ndarray, dbg: SdpResult, edges: bool = True) -> np.ndarray:
    """Debug view: ROIs in green with their index, filtered edge map P (Eq. 1) tinted red.

    Parameters
    ----------
    bgr : (H, W, 3) uint8
        Colour image (not modified).
    dbg : SdpResult
        Result of :func:`run_sdp` on the frame's depth.
    edges : bool
        Tint the filtered edge pixels (upscaled by gamma).
    """
    out = bgr.copy()
    h, w = out.shape[:2]
    thick = max(2, int(round(min(h, w) / 240)))
    scale = max(0.5, min(h, w) / 600.0)
    for x, y, rw, rh in dbg.rois:
        cv2.rectangle(out, (x, y), (x + rw - 1, y + rh - 1), (0, 255, 0), thick)
    if edges and dbg.filtered.any():  # after the boxes: edges on a box border stay visible
        g = dbg.gamma
        f = dbg.filtered.astype(np.uint8)
        big = cv2.resize(f, (f.shape[1] * g, f.shape[0] * g), interpolation=cv2.INTER_NEAREST)
        bh, bw = min(h, big.shape[0]), min(w, big.shape[1])
        region = out[:bh, :bw]
        # edge pixels -> colour / 4 + (0, 0, 191): 3/4 red, a trace of the scene
        tint = cv2.add(cv2.convertScaleAbs(region, alpha=0.25), (0.0, 0.0, 191.0, 0.0))
        cv2.copyTo(tint, big[:bh, :bw], region)
    for k, (x, y, _, _) in enumerate(dbg.rois):
        org = (x + thick + 2, y + int(28 * scale) + thick)
        outlined_text(out, str(k), org, scale, (0, 255, 0), thick, outline_px=3)
    return out


class SdpNode(RgbdNodeBase):
    """Salient Depth Partitioning: ROI detections, colour crops, ROI mask (module docstring)."""

    PARAMS = PARAMS

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('sdp_node', **kwargs)
        self._pub_rois = self.output_publisher(Detection2DArray, '~/rois')
        self._pub_rois_3d = self.output_publisher(Detection3DArray, '~/rois_3d')
        self._pub_crop = self.output_publisher(Image, '~/crops/image', depth=CROP_QUEUE_DEPTH)
        self._pub_crop_info = self.output_publisher(CameraInfo, '~/crops/camera_info',
                                                    depth=CROP_QUEUE_DEPTH)
        self._pub_crop_depth = self.output_publisher(Image, '~/crops/depth',
                                                     depth=CROP_QUEUE_DEPTH)
        self._pub_mask = self.output_publisher(Image, '~/roi_mask')
        self._pub_overlay = self.output_publisher(Image, '~/debug/overlay')

    def make_config(self, values: dict[str, Any]) -> SdpConfig:
        return make_sdp_config(values)

    def _calibration(self, frame: RgbdFrame) -> CameraInfo | Intrinsics:
        """Full-camera calibration for the crop CameraInfos (colour CameraInfo preferred)."""
        h, w = frame.color_bgr.shape[:2]
        info = frame.camera_info
        if info is not None and (int(info.width), int(info.height)) in ((w, h), (0, 0)):
            return info
        if frame.intrinsics is not None:
            return frame.intrinsics
        self.warn_throttled('no_camera_info', 'no colour CameraInfo / intrinsics: crop '
                            'CameraInfo carries an identity K')
        return Intrinsics(1.0, 1.0, 0.0, 0.0, w, h, frame.header.frame_id)

    def process(self, frame: RgbdFrame) -> None:
        cfg: SdpConfig = self.config
        values = self.values
        header = frame.header
        color = frame.color_bgr
        h, w = color.shape[:2]
        dbg = run_sdp(frame.depth_m, cfg)
        rois = dbg.rois
        self._pub_rois.publish(roi_detections(header, rois))
        self.stats['rois'] += len(rois)
        if self.wanted(self._pub_rois_3d) and frame.intrinsics is not None:
            self._pub_rois_3d.publish(detections3d.roi_detections_3d(
                header, rois, ROI_CLASS_ID, ROI_SCORE, frame.depth_m, frame.intrinsics))
        if not rois:
            self.stats['frames_without_rois'] += 1
        else:
            calib = self._calibration(frame)
            with_depth = bool(values['publish_depth_crops'])
            for x, y, rw, rh in rois:
                self._pub_crop.publish(
                    image_io.bgr_to_image(color[y:y + rh, x:x + rw], header))
                self._pub_crop_info.publish(
                    camera_info.crop_camera_info(calib, header, x, y, rw, rh, w, h))
                if with_depth:
                    self._pub_crop_depth.publish(
                        image_io.float32_to_image(frame.depth_m[y:y + rh, x:x + rw], header))
        self._pub_mask.publish(image_io.mono8_to_image(rois_to_mask(rois, (h, w)), header))
        if self.wanted(self._pub_overlay):
            self._pub_overlay.publish(image_io.bgr_to_image(
                draw_overlay(color, dbg, bool(values['debug_overlay_edges'])), header))
            self.stats['overlay_published'] += 1


def main(args: list[str] | None = None) -> None:
    run_node(SdpNode, args)


if __name__ == '__main__':
    main()
