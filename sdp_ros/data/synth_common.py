"""Shared containers for the deterministic synthetic RGB-D generators.

The scene renderers (:mod:`sdp_ros.data.synth_zed`, :mod:`sdp_ros.data.synth_desk`) yield
:class:`SynthFrame` objects with :class:`SynthObject` ground truth, seen by a
:class:`SynthCamera` (a stereo rig: the reference camera's
:class:`~sdp_ros.algorithms.camera.Intrinsics` extended by the baseline);
:mod:`sdp_ros.data.bag_gen` writes them to rosbag2 bags. Pure module (no rclpy).
"""
from __future__ import annotations

from dataclasses import dataclass, field
import math
from typing import Any

import numpy as np

from sdp_ros.algorithms.camera import Intrinsics


@dataclass(frozen=True)
class SynthCamera(Intrinsics):
    """Stereo rig of a synthetic sequence: the reference camera's intrinsics plus the baseline.

    An :class:`~sdp_ros.algorithms.camera.Intrinsics` (fields ``fx, fy, cx, cy, width, height,
    frame_id`` and their validation are inherited), so it goes wherever a camera does.

    Attributes
    ----------
    baseline_m : float
        Stereo baseline T in metres (used for disparity, ``d = fx * T / Z``); finite, > 0.
    """

    baseline_m: float = 0.12

    def __post_init__(self) -> None:
        super().__post_init__()
        if not (math.isfinite(self.baseline_m) and self.baseline_m > 0):
            raise ValueError(f'camera: baseline_m must be finite and > 0, got {self.baseline_m}')

    @property
    def intrinsics(self) -> Intrinsics:
        """The reference (left / colour) camera alone, as a plain :class:`Intrinsics`."""
        return Intrinsics(fx=self.fx, fy=self.fy, cx=self.cx, cy=self.cy, width=self.width,
                          height=self.height, frame_id=self.frame_id)


@dataclass
class SynthObject:
    """Ground truth of one object instance in one frame.

    Attributes
    ----------
    instance_id : int
        Value of this object in :attr:`SynthFrame.instance_mask` (>= 1).
    category : str
        ``'person'``, ``'book'``, ``'cup'``, ``'box'``, ``'bottle'``, ``'notebook'``,
        ``'clutter'``...
    bbox_xywh : tuple of int
        Box of the *full* (amodal) object extent clipped to the image, pixels, x/y of top-left.
        For people this is the annotation a human labeller would draw around the visible person.
    distance_m : float
        Distance of the object from the camera along the optical axis, metres.
    visible_fraction : float
        Share of the object's pixels not occluded and inside the image, in [0, 1].
    salient : bool
        Whether the object is part of the salient-object mask (desk scenes).
    """

    instance_id: int
    category: str
    bbox_xywh: tuple[int, int, int, int]
    distance_m: float
    visible_fraction: float
    salient: bool = False

    def to_json(self) -> dict[str, Any]:
        return {
            'instance_id': int(self.instance_id),
            'category': self.category,
            'bbox_xywh': [int(v) for v in self.bbox_xywh],
            'distance_m': float(self.distance_m),
            'visible_fraction': float(self.visible_fraction),
            'salient': bool(self.salient),
        }


@dataclass
class SynthFrame:
    """One rendered RGB-D frame with ground truth.

    Attributes
    ----------
    stamp_ns : int
        Capture time in nanoseconds (header stamp of every message of this frame).
    color_bgr : ndarray, shape (H, W, 3), uint8
        Colour image, BGR channel order.
    depth_m : ndarray, shape (H, W), float32 or None
        Metric depth along the optical axis, metres; NaN where the sensor has no value.
    disparity_px : ndarray, shape (H, W), float32 or None
        Disparity in pixels for stereo-style sequences; values <= 0 or non-finite are holes.
    instance_mask : ndarray, shape (H, W), uint16
        0 = background, k = visible pixels of the object with ``instance_id == k``.
    salient_mask : ndarray, shape (H, W), bool or None
        Salient-object ground truth (desk scenes), else None.
    objects : list of SynthObject
        Ground truth per instance present in the frame.
    meta : dict
        Free-form per-frame tags, e.g. ``{'sequence': 'viewpoint', 'illumination': 'dim'}``.
    """

    stamp_ns: int
    color_bgr: np.ndarray
    depth_m: np.ndarray | None
    disparity_px: np.ndarray | None
    instance_mask: np.ndarray
    salient_mask: np.ndarray | None = None
    objects: list[SynthObject] = field(default_factory=list)
    meta: dict[str, Any] = field(default_factory=dict)
