"""Metric 3-D geometry of an image region: the points, box and centre a robot can act on.

Every attention output of sdp_ros is an image region (a discovery candidate's mask, a saliency
focus's region, an SDP ROI). A robot that grasps, points a head or checks a walking distance
needs the region in metres, in the camera's optical frame (x right, y down, z forward, REP 103
``_optical``). :func:`region_points` back-projects the region's pixels with their depth and the
pinhole model of :class:`~sdp_ros.algorithms.camera.Intrinsics`, and drops the pixels whose depth
does not belong to the region's surface: *mixed-depth* pixels within ``edge_px`` of a depth
discontinuity (a sensor blends foreground and background there, and a mask that is one pixel
too wide picks up the background) and, optionally, depth outliers by the median absolute
deviation (MAD).
:func:`region_geometry` summarises the points as an axis-aligned box from robust percentiles
(centre and size, metres) and a robust centre point (the per-axis median: inside the box, on
or near the visible surface). Only the visible surface is measured: the box's z extent is the
depth range of the surface the camera sees, not the depth of the whole object. Pure: numpy and
OpenCV.
"""
from __future__ import annotations

from dataclasses import dataclass
import math

import cv2
import numpy as np

from sdp_ros.algorithms.camera import Intrinsics
from sdp_ros.algorithms.params import param

__all__ = ['Geometry3dConfig', 'RegionGeometry', 'depth_edges', 'region_geometry',
           'region_points', 'robust_box']

#: Scale from the MAD to the standard deviation of a normal distribution.
MAD_TO_SIGMA = 1.4826


@dataclass(frozen=True)
class Geometry3dConfig:
    """How the points of a region are cleaned and summarised (fixed in the nodes: not exposed
    as node parameters, declared with ``param`` for their descriptions and ranges).

    Attributes
    ----------
    edge_px : int
        Pixels within this many pixels (Chebyshev distance) of a depth discontinuity are
        dropped as mixed-depth pixels; 0 keeps them. A discontinuity is a pixel whose
        ``(2 edge_px + 1)``-square neighbourhood spans more than ``jump_rel`` times its depth.
    jump_rel : float
        Depth jump that makes a discontinuity, relative to the depth (0.03 = 3 cm at 1 m:
        above the quantisation of Kinect-class sensors, below the step from a tabletop object
        to the table behind it). Also the floor of the MAD scale, so that a flat region
        (MAD 0) keeps the points within ``mad_k * jump_rel * median depth``.
    mad_k : float
        Depth outliers: with ``mad_k > 0``, points with ``|z - median(z)| > mad_k *
        max(1.4826 * MAD, jump_rel * median(z))`` are dropped (3 is the usual robust 3-sigma
        rule). 0 (the default) keeps them: on the mOSD dev and clutter frames the MAD step cut
        true object points (objects deep along the line of sight) more often than it removed
        wrong ones, and made the median centre and size errors worse on both
        (docs/results/geometry3d.md).
    trim_percent : float
        The box spans the ``[trim_percent, 100 - trim_percent]`` percentiles of the points
        on each axis (2: a stray point does not stretch the box).
    min_points : int
        Fewer valid points than this: no geometry (None).
    """

    edge_px: int = param(1, 'pixels within this distance of a depth discontinuity are dropped '
                         '(mixed depth), px; 0 keeps them', min=0, max=10)
    jump_rel: float = param(0.03, 'depth jump of a discontinuity, relative to the depth',
                            min=1e-6, max=10.0)
    mad_k: float = param(0.0, 'depth outliers beyond mad_k robust sigmas (1.4826 MAD, floor '
                         'jump_rel * median depth) are dropped; 0 = off', min=0.0, max=100.0)
    trim_percent: float = param(2.0, 'the box spans the [p, 100 - p] percentiles per axis, %',
                                min=0.0, max=49.999)
    min_points: int = param(10, 'fewer valid points: no geometry', min=1, max=1_000_000)

    def __post_init__(self) -> None:
        if not 0 <= self.edge_px <= 10:
            raise ValueError(f'edge_px must be in [0, 10], got {self.edge_px}')
        if not (math.isfinite(self.jump_rel) and self.jump_rel > 0):
            raise ValueError(f'jump_rel must be > 0, got {self.jump_rel}')
        if not (math.isfinite(self.mad_k) and self.mad_k >= 0):
            raise ValueError(f'mad_k must be >= 0, got {self.mad_k}')
        if not 0.0 <= self.trim_percent < 50.0:
            raise ValueError(f'trim_percent must be in [0, 50), got {self.trim_percent}')
        if self.min_points < 1:
            raise ValueError(f'min_points must be >= 1, got {self.min_points}')


@dataclass(frozen=True)
class RegionGeometry:
    """The 3-D summary of one region, camera optical frame, metres.

    Attributes
    ----------
    center : (3,) float64
        Centre of the axis-aligned box (midpoint of the trimmed percentiles).
    size : (3,) float64
        Extent of the box along x, y, z (>= 0).
    centroid : (3,) float64
        Robust centre point: the per-axis median of the points (inside the box).
    n_points : int
        Points kept.
    """

    center: np.ndarray
    size: np.ndarray
    centroid: np.ndarray
    n_points: int


def depth_edges(depth_m: np.ndarray, edge_px: int, jump_rel: float) -> np.ndarray:
    """Pixels within ``edge_px`` of a depth discontinuity (see :class:`Geometry3dConfig`).

    Parameters
    ----------
    depth_m : (H, W) float
        Depth in metres, NaN or <= 0 invalid (invalid neighbours are ignored).
    edge_px : int
        Neighbourhood radius, pixels (0: no pixel is an edge).
    jump_rel : float
        Relative depth jump of a discontinuity.

    Returns
    -------
    (H, W) bool
        True where ``max - min`` of the valid depths in the ``(2 edge_px + 1)`` square around
        the pixel exceeds ``jump_rel`` times the pixel's depth.
    """
    z = np.asarray(depth_m, dtype=np.float32)
    if edge_px <= 0 or z.size == 0:
        return np.zeros(z.shape, bool)
    valid = z > 0  # False for NaN
    hi = np.where(valid, z, np.float32(0.0))
    lo = np.where(valid, z, np.float32(np.inf))
    kernel = np.ones((2 * edge_px + 1, 2 * edge_px + 1), np.uint8)
    zmax = cv2.dilate(hi, kernel, borderType=cv2.BORDER_REPLICATE)
    zmin = cv2.erode(lo, kernel, borderType=cv2.BORDER_REPLICATE)
    with np.errstate(invalid='ignore'):
        return valid & ((zmax - zmin) > np.float32(jump_rel) * z)


def region_points(mask: np.ndarray, depth_m: np.ndarray, intrinsics: Intrinsics,
                  config: Geometry3dConfig | None = None,
                  origin: tuple[int, int] = (0, 0)) -> np.ndarray:
    """The region's points ``X = (u - cx) Z / fx``, ``Y = (v - cy) Z / fy``, ``Z``, cleaned.

    Parameters
    ----------
    mask : (h, w) bool
        Region pixels: the whole image (``origin = (0, 0)``) or a crop of it whose top-left
        pixel is ``origin`` (e.g. a mask cut to its bounding box); must lie inside ``depth_m``.
    depth_m : (H, W) float
        Depth in metres registered to the mask's image, NaN or <= 0 invalid.
    intrinsics : Intrinsics
        Pinhole model of that image, pixels.
    config : Geometry3dConfig, optional
    origin : (x, y)
        Image column and row of ``mask[0, 0]``.

    Returns
    -------
    (N, 3) float64
        Points in metres in the camera optical frame, mixed-depth pixels and MAD depth
        outliers removed (``N`` may be 0). Depth discontinuities are found on the depth around
        the crop too, so a crop gives the same points as the full mask.
    """
    cfg = config or Geometry3dConfig()
    m = np.asarray(mask, dtype=bool)
    d = np.asarray(depth_m, dtype=np.float32)
    ox, oy = int(origin[0]), int(origin[1])
    mh, mw = m.shape
    if ox < 0 or oy < 0 or oy + mh > d.shape[0] or ox + mw > d.shape[1]:
        raise ValueError(f'mask {m.shape} at {origin} is not inside depth {d.shape}')
    if m.size == 0:
        return np.zeros((0, 3))
    pad = cfg.edge_px
    y0, x0 = max(oy - pad, 0), max(ox - pad, 0)
    padded = d[y0:min(oy + mh + pad, d.shape[0]), x0:min(ox + mw + pad, d.shape[1])]
    dc = padded[oy - y0:oy - y0 + mh, ox - x0:ox - x0 + mw]
    keep = m & (dc > 0) & np.isfinite(dc)
    if cfg.edge_px > 0:
        edges = depth_edges(padded, cfg.edge_px, cfg.jump_rel)
        keep &= ~edges[oy - y0:oy - y0 + mh, ox - x0:ox - x0 + mw]
    vv, uu = np.nonzero(keep)
    z = dc[vv, uu].astype(np.float64)
    if z.size and cfg.mad_k > 0:
        med = float(np.median(z))
        scale = max(MAD_TO_SIGMA * float(np.median(np.abs(z - med))), cfg.jump_rel * med)
        inlier = np.abs(z - med) <= cfg.mad_k * scale
        vv, uu, z = vv[inlier], uu[inlier], z[inlier]
    fx, fy, cx, cy = intrinsics.fxfycxcy
    x = (uu + ox - cx) * z / fx
    y = (vv + oy - cy) * z / fy
    return np.stack([x, y, z], axis=1)


def robust_box(points: np.ndarray, trim_percent: float = 2.0
               ) -> tuple[np.ndarray, np.ndarray]:
    """Axis-aligned box of the ``[p, 100 - p]`` percentiles of each coordinate.

    Parameters
    ----------
    points : (N, 3) float, N >= 1
    trim_percent : float
        ``p`` in percent (0: the min / max box).

    Returns
    -------
    center, size : (3,) float64
        Box centre and extent, units of ``points``.
    """
    p = np.asarray(points, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3 or len(p) == 0:
        raise ValueError(f'points must be (N >= 1, 3), got {p.shape}')
    lo, hi = np.percentile(p, [trim_percent, 100.0 - trim_percent], axis=0)
    return (lo + hi) / 2.0, hi - lo


def region_geometry(mask: np.ndarray, depth_m: np.ndarray, intrinsics: Intrinsics,
                    config: Geometry3dConfig | None = None, origin: tuple[int, int] = (0, 0)
                    ) -> RegionGeometry | None:
    """Box (its z extent = the depth range) and robust centre of a region's points.

    :func:`region_points` (same parameters), then :func:`robust_box` and the per-axis median.

    Returns
    -------
    RegionGeometry or None
        None when fewer than ``config.min_points`` points survive (no valid depth).
    """
    cfg = config or Geometry3dConfig()
    pts = region_points(mask, depth_m, intrinsics, cfg, origin)
    if len(pts) < cfg.min_points:
        return None
    # one selection pass for the three order statistics (most of the summary's cost)
    q = [cfg.trim_percent, 50.0, 100.0 - cfg.trim_percent]
    lo, med, hi = np.percentile(pts, q, axis=0)
    return RegionGeometry(center=(lo + hi) / 2.0, size=hi - lo, centroid=med,
                          n_points=int(len(pts)))
