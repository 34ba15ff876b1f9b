"""Deterministic Bumblebee-style stereo RGB-D desk scenes, plus the real Motorcycle stereo pair.

Pure package (no rclpy). Two sources of :class:`~sdp_ros.data.synth_common.SynthFrame` sequences:

* :func:`generate` ray-casts an indoor desk scene modelled on the robot experiments of the
  background-distribution saliency paper (Section 5, Figs. 21-23: a Bumblebee-2 stereo camera at
  the height of a child, 1.2 m, looking at objects on a desk; three experiments: different
  viewpoints, two illumination conditions (curtains closed / open) and partial occlusions).
  A z-buffer gives exact instance masks and metric depth; the disparity image ``d = fx * T / Z``
  (pixels) gets the holes a real correlation stereo matcher has (right-camera occlusion shadows
  left of depth discontinuities, pixels that leave the right image, textureless regions, random
  speckle) and small spatially correlated noise, quantised to 1/16 px like SGBM / Triclops.
* :func:`motorcycle` runs OpenCV StereoSGBM on scikit-image's copy of the Middlebury 2014
  Motorcycle pair, so the nodes can also be fed real stereo.

Conventions (``docs/design.md``): colour ``(H, W, 3) uint8`` BGR; depth ``(H, W) float32`` metres
along the optical axis, NaN invalid; disparity ``(H, W) float32`` pixels, ``0.0`` = hole (the
``stereo_msgs/DisparityImage`` reading ``d <= min_disparity`` = invalid); instance mask
``(H, W) uint16`` with 0 = background (table, wall, floor). Every random draw comes from
``numpy.random.default_rng`` seeded by ``(seed, ...)`` so the same arguments give bit-identical
frames.

The public API is re-exported here; the modules, lowest first:

:mod:`~sdp_ros.data.synth_desk.scene`
    World frame, table / wall / floor geometry, the Bumblebee camera and camera poses.
:mod:`~sdp_ros.data.synth_desk.primitives`
    Ray-castable boxes and cylinders, desk objects made of them.
:mod:`~sdp_ros.data.synth_desk.patterns`
    Colours, object albedo patterns, table / wall / floor textures.
:mod:`~sdp_ros.data.synth_desk.layout`
    Seeded desk layouts (:func:`make_layout`) and the occluding hand (:func:`make_occluder`).
:mod:`~sdp_ros.data.synth_desk.stereo`
    Stereo-matcher model: disparity noise, quantisation and holes (:class:`DeskRenderConfig`).
:mod:`~sdp_ros.data.synth_desk.ground_truth`
    Amodal areas, visible fractions, salient masks, :func:`visible_bboxes`.
:mod:`~sdp_ros.data.synth_desk.render`
    Ray casting and shading of one frame (:func:`render_rgbd_desk`).
:mod:`~sdp_ros.data.synth_desk.sequences`
    The viewpoint / illumination / occlusion sequences (:func:`generate`).
:mod:`~sdp_ros.data.synth_desk.motorcycle`
    The Middlebury 2014 Motorcycle pair through StereoSGBM (:func:`motorcycle`).
"""
from __future__ import annotations

from sdp_ros.data.synth_desk.ground_truth import visible_bboxes
from sdp_ros.data.synth_desk.layout import DeskLayout, make_layout, make_occluder
from sdp_ros.data.synth_desk.motorcycle import (
    MOTORCYCLE_BASELINE_M,
    MOTORCYCLE_DOFFS_PX,
    MOTORCYCLE_FX_PX,
    motorcycle,
    motorcycle_camera,
    motorcycle_ground_truth_disparity,
)
from sdp_ros.data.synth_desk.render import DeskRender, render_rgbd_desk
from sdp_ros.data.synth_desk.scene import (
    BUMBLEBEE_CAMERA,
    CameraPose,
    bumblebee_camera,
    camera_pose,
)
from sdp_ros.data.synth_desk.sequences import SEQUENCES, generate
from sdp_ros.data.synth_desk.stereo import DeskRenderConfig

__all__ = [
    'BUMBLEBEE_CAMERA',
    'CameraPose',
    'DeskLayout',
    'DeskRender',
    'DeskRenderConfig',
    'MOTORCYCLE_BASELINE_M',
    'MOTORCYCLE_DOFFS_PX',
    'MOTORCYCLE_FX_PX',
    'SEQUENCES',
    'bumblebee_camera',
    'camera_pose',
    'generate',
    'make_layout',
    'make_occluder',
    'motorcycle',
    'motorcycle_camera',
    'motorcycle_ground_truth_disparity',
    'render_rgbd_desk',
    'visible_bboxes',
]
