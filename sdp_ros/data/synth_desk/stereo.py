"""Stereo-matcher model of the desk scenes: disparity noise, quantisation and holes.

The ideal disparity ``d = fx * T / Z`` (pixels) gets the holes a correlation stereo matcher has
(right-camera occlusion shadows left of depth discontinuities, pixels that leave the right
image, textureless regions, random speckle) and small spatially correlated noise, quantised to
1/16 px like SGBM / Triclops. :class:`DeskRenderConfig` holds the parameters of this sensor
model.
"""
from __future__ import annotations

from dataclasses import dataclass
import math

import cv2
import numpy as np

from sdp_ros.data.synth_common import SynthCamera
from sdp_ros.data.synth_desk.scene import BUMBLEBEE_CAMERA


@dataclass(frozen=True)
class DeskRenderConfig:
    """Sensor-model parameters of :func:`~sdp_ros.data.synth_desk.render.render_rgbd_desk`.

    Attributes
    ----------
    colour_noise_sigma : float
        Std of the per-pixel luminance noise added to the 8-bit image (grey levels). Kept mild
        because i.i.d. noise is what makes bags big (zstd cannot compress it).
    disparity_noise_px : float
        Std of the spatially correlated disparity noise, pixels (SGBM-like 0.1-0.3 px).
    disparity_noise_scale_px : int
        Correlation length of that noise, pixels (the matcher's aggregation window).
    disparity_quantum_px : float
        Disparity quantisation step (SGBM and Triclops report 1/16 px).
    occlusion_tolerance_px : float
        A left pixel is occluded in the right view if a surface lands on its right-image column
        with a disparity larger by more than this.
    texture_window : int
        Side of the box window in which horizontal texture energy is measured, pixels (odd),
        at 1024 px image width (scaled with the width).
    texture_threshold : float
        Mean absolute horizontal Sobel response (grey levels) below which matching fails, at
        1024 px width (divided by ``sqrt(width / 1024)`` for smaller images so that the hole
        share stays roughly resolution independent).
    speckle_fraction : float
        Approximate share of pixels dropped by random blob-shaped speckle.
    """

    colour_noise_sigma: float = 0.0
    disparity_noise_px: float = 0.15
    disparity_noise_scale_px: int = 6
    disparity_quantum_px: float = 1.0 / 16.0
    occlusion_tolerance_px: float = 1.0
    texture_window: int = 11
    texture_threshold: float = 1.5
    speckle_fraction: float = 0.015

    def __post_init__(self) -> None:
        if self.colour_noise_sigma < 0:
            raise ValueError('colour_noise_sigma must be >= 0')
        if self.disparity_noise_px < 0:
            raise ValueError('disparity_noise_px must be >= 0')
        if self.disparity_noise_scale_px < 1:
            raise ValueError('disparity_noise_scale_px must be >= 1')
        if not self.disparity_quantum_px > 0:
            raise ValueError('disparity_quantum_px must be > 0')
        if self.occlusion_tolerance_px < 0:
            raise ValueError('occlusion_tolerance_px must be >= 0')
        if self.texture_window < 3 or self.texture_window % 2 == 0:
            raise ValueError('texture_window must be an odd integer >= 3')
        if self.texture_threshold < 0:
            raise ValueError('texture_threshold must be >= 0')
        if not 0.0 <= self.speckle_fraction < 0.5:
            raise ValueError('speckle_fraction must be in [0, 0.5)')


def _correlated_noise(rng: np.random.Generator, shape: tuple[int, int], scale: int) -> np.ndarray:
    """Zero-mean unit-std noise with correlation length ``scale`` pixels."""
    H, W = shape
    small = rng.standard_normal((H // scale + 2, W // scale + 2)).astype(np.float32)
    big = cv2.resize(small, ((W // scale + 2) * scale, (H // scale + 2) * scale),
                     interpolation=cv2.INTER_LINEAR)[:H, :W]
    # bilinear interpolation of unit-variance lattice noise has mean variance 4/9
    return big * np.float32(1.5)


def _stereo_holes(color_bgr: np.ndarray, d: np.ndarray, rng: np.random.Generator,
                  cfg: DeskRenderConfig) -> dict[str, np.ndarray]:
    """Where a correlation stereo matcher returns no disparity.

    * ``'occlusion'``: the left pixel's surface is hidden in the right view (the band left of
      every depth discontinuity, width ~ disparity jump) - found exactly by forward-splatting
      the disparities into the right image, keeping the largest per column.
    * ``'border'``: the pixel maps outside the right image (``u - d < 0``).
    * ``'textureless'``: mean |horizontal Sobel| of the grey image in a window below threshold.
    * ``'speckle'``: random blobs (the matcher's speckle / uniqueness filters).
    """
    H, W = d.shape
    u = np.arange(W, dtype=np.float32)[None, :]
    xr = u - d
    border = xr < 0
    xf = np.floor(xr).astype(np.int32)
    rows = np.arange(H, dtype=np.int32)[:, None] * np.int32(W)
    buf = np.zeros(H * W, np.float32)
    for off in (0, 1):
        xi = xf + off
        ok = (xi >= 0) & (xi < W)
        np.maximum.at(buf, (rows + xi)[ok], d[ok])
    xi = np.clip(np.rint(xr).astype(np.int32), 0, W - 1)
    occl = (buf[rows + xi] > d + np.float32(cfg.occlusion_tolerance_px)) & ~border

    grey = cv2.cvtColor(color_bgr, cv2.COLOR_BGR2GRAY)
    gx = np.abs(cv2.Sobel(grey, cv2.CV_32F, 1, 0, ksize=3))
    # window, threshold and blob sizes are defined at 1024 px width and scaled with the image
    # (a texture gives larger per-pixel gradients in a smaller image; ~1/sqrt(scale) empirically)
    scale = W / float(BUMBLEBEE_CAMERA.width)
    win = max(3, int(round(cfg.texture_window * scale)) | 1)
    energy = cv2.blur(gx, (win, win))
    weak = (energy < cfg.texture_threshold / math.sqrt(min(scale, 1.0))).astype(np.uint8)
    kk = max(3, int(round(5 * scale)) | 1)
    weak = cv2.morphologyEx(weak, cv2.MORPH_OPEN, np.ones((kk, kk), np.uint8)).astype(bool)

    cell = max(3, int(round(12 * scale)))
    small = rng.standard_normal((H // cell + 2, W // cell + 2)).astype(np.float32)
    blob = cv2.resize(small, ((W // cell + 2) * cell, (H // cell + 2) * cell),
                      interpolation=cv2.INTER_LINEAR)[:H, :W] * 1.5
    # P(N(0,1) > z) = speckle_fraction, z from the inverse normal CDF approximation
    z = _norm_ppf(1.0 - cfg.speckle_fraction) if cfg.speckle_fraction > 0 else np.inf
    speckle = blob > z
    speckle |= rng.random((H, W), dtype=np.float32) < 0.15 * cfg.speckle_fraction
    return {'occlusion': occl, 'border': border, 'textureless': weak, 'speckle': speckle}


def _norm_ppf(p: float) -> float:
    """Inverse standard normal CDF (Acklam's rational approximation, |err| < 1.2e-9)."""
    a = (-3.969683028665376e+01, 2.209460984245205e+02, -2.759285104469687e+02,
         1.383577518672690e+02, -3.066479806614716e+01, 2.506628277459239e+00)
    b = (-5.447609879822406e+01, 1.615858368580409e+02, -1.556989798598866e+02,
         6.680131188771972e+01, -1.328068155288572e+01)
    c = (-7.784894002430293e-03, -3.223964580411365e-01, -2.400758277161838e+00,
         -2.549732539343734e+00, 4.374664141464968e+00, 2.938163982698783e+00)
    dd = (7.784695709041462e-03, 3.224671290700398e-01, 2.445134137142996e+00,
          3.754408661907416e+00)
    if p < 0.02425:
        q = math.sqrt(-2 * math.log(p))
        return (((((c[0] * q + c[1]) * q + c[2]) * q + c[3]) * q + c[4]) * q + c[5]) / \
            ((((dd[0] * q + dd[1]) * q + dd[2]) * q + dd[3]) * q + 1)
    if p > 1 - 0.02425:
        return -_norm_ppf(1 - p)
    q = p - 0.5
    r = q * q
    return (((((a[0] * r + a[1]) * r + a[2]) * r + a[3]) * r + a[4]) * r + a[5]) * q / \
        (((((b[0] * r + b[1]) * r + b[2]) * r + b[3]) * r + b[4]) * r + 1)


def _stereo_disparity(color_bgr: np.ndarray, depth: np.ndarray, camera: SynthCamera,
                      rng: np.random.Generator, cfg: DeskRenderConfig
                      ) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    """What the stereo matcher reports for the exact z-buffer ``depth`` (metres).

    Returns
    -------
    disparity_px : ndarray, shape (H, W), float32
        ``fx * T / Z`` plus correlated noise, quantised, 0.0 at holes.
    depth_m : ndarray, shape (H, W), float32
        ``fx * T / disparity``, NaN at holes.
    holes : dict of str -> ndarray (H, W) bool
        The holes by cause (:func:`_stereo_holes`).
    """
    H, W = depth.shape
    fT = camera.fx * camera.baseline_m
    d_true = (fT / depth.astype(np.float64)).astype(np.float32)
    holes = _stereo_holes(color_bgr, d_true, rng, cfg)
    noise = _correlated_noise(rng, (H, W), cfg.disparity_noise_scale_px)
    q = np.float32(cfg.disparity_quantum_px)
    disp = np.maximum(np.rint((d_true + noise * np.float32(cfg.disparity_noise_px)) / q) * q, q)
    invalid = np.zeros((H, W), bool)
    for m in holes.values():
        invalid |= m
    disp = np.where(invalid, np.float32(0.0), disp).astype(np.float32)
    with np.errstate(divide='ignore'):
        depth_m = np.where(invalid, np.nan, fT / disp.astype(np.float64)).astype(np.float32)
    return disp, depth_m, holes
