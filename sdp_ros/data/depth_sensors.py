"""Depth of active RGB-D cameras (RealSense, Kinect): working range and disparity steps.

The RealSense- and Kinect-style bags should carry depth with the artefacts of those sensors,
not the renderer's exact depth: a :class:`DepthSensorModel` triangulates the scene's depth into
disparity, quantises it in the sensor's sub-pixel steps, drops what lies outside the working
range and reports 16UC1 millimetres with 0 = no return, as the drivers publish registered depth.
Pure module (numpy only).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ['KINECT_V1', 'REALSENSE_D435', 'DepthSensorModel']


@dataclass(frozen=True)
class DepthSensorModel:
    """Depth of an active RGB-D camera registered to its colour image, as 16UC1 millimetres.

    The sensor triangulates ``d = fb / z`` (pixels) and reports it in steps of
    ``disparity_step_px``, so the depth step grows as ``z^2 * step / fb``; outside
    ``[min_range_m, max_range_m]`` (and where the scene has no depth) it reports 0.

    Attributes
    ----------
    min_range_m, max_range_m : float
        Working range, metres.
    fb_px_m : float
        Focal length (pixels) times baseline (metres) of the depth measurement.
    disparity_step_px : float
        Disparity quantisation step, pixels.
    """

    min_range_m: float
    max_range_m: float
    fb_px_m: float
    disparity_step_px: float

    def __post_init__(self) -> None:
        if not 0 < self.min_range_m < self.max_range_m:
            raise ValueError('need 0 < min_range_m < max_range_m')
        if not (self.fb_px_m > 0 and self.disparity_step_px > 0):
            raise ValueError('fb_px_m and disparity_step_px must be > 0')

    def to_mm(self, depth_m: np.ndarray) -> np.ndarray:
        """``(H, W)`` metres (NaN invalid) -> ``(H, W) uint16`` millimetres, 0 invalid."""
        z = np.asarray(depth_m, dtype=np.float64)
        with np.errstate(invalid='ignore', divide='ignore'):
            valid = np.isfinite(z) & (z >= self.min_range_m) & (z <= self.max_range_m)
            d = np.where(valid, self.fb_px_m / np.where(valid, z, 1.0), 0.0)
            d = np.round(d / self.disparity_step_px) * self.disparity_step_px
            zq = np.where(valid & (d > 0), self.fb_px_m / np.where(d > 0, d, 1.0), 0.0)
        return np.clip(np.round(zq * 1000.0), 0, 65535).astype(np.uint16)


#: Intel RealSense D435 depth aligned to colour: ~0.28-10 m, 50 mm baseline, colour
#: f = 615 px at 640x480, 1/32 px sub-pixel disparity.
REALSENSE_D435 = DepthSensorModel(0.28, 10.0, 615.0 * 0.050, 1.0 / 32)
#: Kinect v1 (PrimeSense) registered depth: 0.5-4.5 m, 75 mm baseline, f = 580 px, disparity
#: in 1/8 px steps.
KINECT_V1 = DepthSensorModel(0.5, 4.5, 580.0 * 0.075, 1.0 / 8)
