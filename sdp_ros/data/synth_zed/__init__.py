"""Deterministic ZED-style RGB-D pedestrian sequences (synthetic).

Pure numpy / OpenCV package (no rclpy). :func:`generate` renders a simple 3D world (textured
planar quads and boxes) plus walking pedestrians (articulated 2.5D billboards: head, neck,
shoulders, torso, swinging arms, striding legs) with a pinhole camera that is pushed forward at
walking pace and pans slowly. Everything is z-buffered, so colour, depth and the instance mask
agree exactly.

The depth channel imitates a stereo (ZED) camera, following the stereo relation
``d = fx * T / Z`` that SDP uses for its disparity-domain edges:

* disparity noise of constant std ``sigma_d`` (spatially correlated, as block matching is), so
  the depth std grows as ``sigma_Z = Z**2 * sigma_d / (fx * T)``;
* disparity quantised to 1/16 px (sub-pixel interpolation steps) and depth to 1 mm;
* NaN beyond a per-frame maximum range drawn in [13, 20] m, in the sky, in occlusion shadows
  (pixels of the left image that the right camera cannot see: left of depth discontinuities, a
  band as wide as the disparity difference), on textureless areas and in small speckles.

Colour gets mild sensor noise and a small horizontal motion blur proportional to the image
motion caused by the pan and the forward push (colour only).

Same ``seed`` -> bit-identical arrays. Frames are produced one at a time.

Ground truth: people are listed (category ``'person'``) while at 2-20 m and visible, with the
full-extent (amodal) box of the silhouette clipped to the image; clutter items (bins, plants,
benches, cabinets, trolleys / trees, poles, parked cars, bins) as ``'clutter'`` with the box of
their visible pixels. ``visible_fraction`` is visible pixels over the full projected area
(including any part outside the image). OpenCV's default HOG people detector finds ~70 % of the
people at <= 13 m that are >= 60 % visible and >= 128 px tall (IoU >= 0.5 after
:func:`hog_window_to_person_box`).

The public API is re-exported here; the modules, lowest first:

:mod:`~sdp_ros.data.synth_zed.sensor`
    The ZED camera; stereo depth noise and holes, colour noise, motion blur.
:mod:`~sdp_ros.data.synth_zed.textures`
    Tileable procedural textures, mip-mapped by pre-blurring.
:mod:`~sdp_ros.data.synth_zed.people`
    Pedestrians: appearance, spawning, the articulated sprite.
:mod:`~sdp_ros.data.synth_zed.world`
    Scene layout: the corridor and the street as textured quads and boxes, with clutter.
:mod:`~sdp_ros.data.synth_zed.render`
    Z-buffered rendering of the world and the pedestrian billboards.
:mod:`~sdp_ros.data.synth_zed.ground_truth`
    Person and clutter objects of a frame, :func:`hog_window_to_person_box`.
:mod:`~sdp_ros.data.synth_zed.sequences`
    Camera motion, walking people and the frame loop (:func:`generate`).
"""
from __future__ import annotations

from sdp_ros.data.synth_zed.ground_truth import hog_window_to_person_box
from sdp_ros.data.synth_zed.sensor import ZED_CAMERA, camera_for_size
from sdp_ros.data.synth_zed.sequences import SCENES, generate

__all__ = ['ZED_CAMERA', 'SCENES', 'camera_for_size', 'generate', 'hog_window_to_person_box']
