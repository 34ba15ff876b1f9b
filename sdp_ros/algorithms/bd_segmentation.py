"""Graph-based RGB-D segmentation of the background-distribution saliency model.

The model scores regions, so it starts by cutting the image into them: Felzenszwalb &
Huttenlocher's graph (:func:`skimage.segmentation.felzenszwalb`) on colour and, with a non-zero
``depth_weight``, depth normalised robustly to [0, 1] (so that any positive depth unit gives the
same result) with holes filled from the nearest valid pixel (so that holes are grouped by
colour with their surroundings), at a reduced working resolution that keeps the cost almost
independent of the input size. Pure: no rclpy, no message types.
"""
from __future__ import annotations

import warnings

import cv2
import numpy as np
from scipy import ndimage as ndi
from skimage.segmentation import felzenszwalb

from sdp_ros.algorithms.bd_config import BdConfig

__all__ = ['fill_depth_holes', 'normalise_depth', 'segment_rgbd', 'work_size']


def normalise_depth(depth: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Normalise depth in arbitrary positive units to [0, 1].

    Parameters
    ----------
    depth : (H, W) float
        Depth or depth-like values; NaN, inf and values <= 0 are invalid.

    Returns
    -------
    dn : (H, W) float32
        ``(d - p1) / (p99 - p1)`` clipped to [0, 1] on valid pixels (p1, p99 the 1st/99th
        percentiles of the valid values), 0 on invalid pixels.
    valid : (H, W) bool
        Validity mask.
    """
    d = np.asarray(depth, dtype=np.float32)
    valid = np.isfinite(d) & (d > 0)
    dn = np.zeros(d.shape, np.float32)
    if not valid.any():
        return dn, valid
    vals = d[valid]
    lo, hi = np.percentile(vals, [1.0, 99.0])
    span = float(hi - lo)
    if span <= 1e-12 * max(abs(float(hi)), 1.0):
        return dn, valid
    dn[valid] = np.clip((vals - lo) / span, 0.0, 1.0)
    return dn, valid


def fill_depth_holes(dn: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Fill invalid pixels with the value of the nearest valid pixel (Euclidean).

    With this fill an edge between a hole pixel and its valid neighbour, and between two hole
    pixels fed by the same valid pixel, has zero depth difference, so hole pixels are grouped
    by colour with their surroundings. Depth steps only appear on the seam between hole pixels
    fed from different valid pixels, i.e. where the surrounding depth itself changes.
    (A smooth pull-push interpolation was tried and rejected: it blends foreground and
    background depth across holes and fragmented objects crossed by a hole band.)

    Parameters
    ----------
    dn : (H, W) float32
        Normalised depth (values at invalid pixels are ignored).
    valid : (H, W) bool
        Validity mask.

    Returns
    -------
    (H, W) float32
        Filled depth; zeros if nothing is valid.
    """
    dn = np.asarray(dn, np.float32)
    if valid.all():
        return dn
    if not valid.any():
        return np.zeros(dn.shape, np.float32)
    idx = ndi.distance_transform_edt(~valid, return_distances=False, return_indices=True)
    return dn[idx[0], idx[1]].astype(np.float32)


def work_size(h: int, w: int, cfg: BdConfig) -> tuple[int, int]:
    """Working resolution (height, width) of an h x w image: ``cfg.work_width`` wide, same
    aspect ratio (at least 8 rows); the image's own size if it is not wider."""
    if w <= cfg.work_width:
        return h, w
    ww = int(cfg.work_width)
    wh = max(8, int(round(h * ww / w)))
    return wh, ww


def segment_rgbd(bgr: np.ndarray, depth: np.ndarray | None, cfg: BdConfig) -> np.ndarray:
    """Graph-based RGB-D segmentation at the image's own resolution.

    Parameters
    ----------
    bgr : (H, W, 3) uint8
        Colour image, BGR.
    depth : (H, W) float or None
        Depth in any positive unit (NaN / <= 0 invalid), or None for colour-only.
    cfg : BdConfig
        Uses ``seg_k``, ``seg_sigma``, ``seg_min_size``, ``depth_weight``.

    Returns
    -------
    (H, W) int32
        Region ids 0..R-1 (consecutive).
    """
    rgb = bgr[..., ::-1].astype(np.float32) / 255.0
    chans = [rgb]
    if depth is not None and cfg.depth_weight > 0:
        dn, valid = normalise_depth(depth)
        if valid.any():
            filled = fill_depth_holes(dn, valid)
            if cfg.depth_sigma > 0:
                filled = cv2.GaussianBlur(filled, (0, 0), cfg.depth_sigma,
                                          borderType=cv2.BORDER_REPLICATE)
            chans.append((cfg.depth_weight * filled)[..., None])
    img = np.concatenate(chans, axis=2) if len(chans) > 1 else rgb
    with warnings.catch_warnings():
        warnings.filterwarnings('ignore', message='Got image with third dimension')
        lab = felzenszwalb(img.astype(np.float64), scale=cfg.seg_k, sigma=cfg.seg_sigma,
                           min_size=cfg.seg_min_size, channel_axis=-1)
    # consecutive ids 0..R-1 (a lookup table over the used ids: O(n), no sort)
    flat = np.asarray(lab, np.int64).ravel()
    used = np.bincount(flat) > 0
    lut = (np.cumsum(used) - 1).astype(np.int32)
    return lut[flat].reshape(lab.shape)
