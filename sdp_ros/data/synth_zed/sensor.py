"""The ZED camera and its sensor models: stereo depth noise and holes, colour noise, motion blur.

The depth channel follows the stereo relation ``d = fx * T / Z``: disparity noise of constant
std (spatially correlated, as block matching is), so the depth std grows as
``sigma_Z = Z**2 * sigma_d / (fx * T)``; disparity quantised to 1/16 px and depth to 1 mm; NaN
beyond the frame's maximum range, in the sky, in occlusion shadows, on textureless areas and in
small speckles. Colour gets sparse +-1 grey-level noise and a horizontal motion blur.
"""
from __future__ import annotations

import math

import cv2
import numpy as np

from sdp_ros.data.synth_common import SynthCamera

#: ZED 2 left camera at HD720, rectified (fx ~ 700 px, 12 cm baseline).
ZED_CAMERA = SynthCamera(
    width=1280, height=720, fx=700.0, fy=700.0, cx=640.0, cy=360.0,
    frame_id='zed_left_camera_frame_optical', baseline_m=0.12,
)

_NEAR_M = 0.3              # ZED minimum depth
_SIGMA_DISP_PX = 0.08      # disparity noise std (sub-pixel matching error)
_DISP_STEP_PX = 1.0 / 16.0  # sub-pixel disparity quantisation
# share of colour samples with +-1 grey-level sensor noise (brighter outdoor scene: less)
_COLOR_NOISE = {'corridor': 0.02, 'outdoor': 0.01}


def camera_for_size(width: int = 1280, height: int = 720) -> SynthCamera:
    """ZED intrinsics scaled to another image size.

    The focal length scales with the width (horizontal field of view kept, square pixels), the
    principal point is the image centre.
    """
    if width < 32 or height < 32:
        raise ValueError(f'image size too small: {width}x{height}')
    f = ZED_CAMERA.fx * width / ZED_CAMERA.width
    return SynthCamera(width=int(width), height=int(height), fx=f, fy=f, cx=width / 2.0,
                       cy=height / 2.0, frame_id=ZED_CAMERA.frame_id,
                       baseline_m=ZED_CAMERA.baseline_m)


def _stereo_depth(rng: np.random.Generator, cam: SynthCamera, z_true: np.ndarray,
                  gray: np.ndarray, max_range: float) -> np.ndarray:
    """ZED-like depth from the ideal z-buffer: disparity noise/quantisation and holes."""
    H, W = z_true.shape
    fb = np.float32(cam.fx * cam.baseline_m)
    finite = np.isfinite(z_true)
    with np.errstate(divide='ignore'):
        disp = np.where(finite, fb / z_true, np.float32(0.0)).astype(np.float32)
    # occlusion shadows: left-image pixels whose right-image position falls at/after that of a
    # nearer pixel to their right (ordering violated -> not visible in the right camera)
    xr = np.arange(W, dtype=np.float32)[None, :] - disp
    xr[~finite] = np.float32(np.inf)
    suf = np.minimum.accumulate(xr[:, ::-1], axis=1)[:, ::-1]
    suf_excl = np.empty_like(suf)
    suf_excl[:, :-1] = suf[:, 1:]
    suf_excl[:, -1] = np.inf
    occl = (xr > suf_excl + np.float32(0.25)) | (xr < 0)
    # spatially correlated disparity noise (block matching), std constant in disparity
    sh, sw = max(2, H // 4), max(2, W // 4)
    nlow = rng.standard_normal((sh, sw), dtype=np.float32)
    noise = cv2.resize(nlow, (W, H), interpolation=cv2.INTER_LINEAR) * np.float32(
        _SIGMA_DISP_PX * 1.6)
    dn = disp + noise
    dn = np.round(dn / np.float32(_DISP_STEP_PX)) * np.float32(_DISP_STEP_PX)
    with np.errstate(divide='ignore', invalid='ignore'):
        z = fb / dn
    bad = ~finite | occl | (dn <= 0) | ~(z > _NEAR_M) | (z > max_range)
    # textureless areas: low local gradient energy (computed at quarter resolution)
    small = cv2.resize(gray, (sw, sh), interpolation=cv2.INTER_AREA)
    gx = cv2.Sobel(small, cv2.CV_32F, 1, 0, ksize=3)
    gy = cv2.Sobel(small, cv2.CV_32F, 0, 1, ksize=3)
    energy = cv2.boxFilter(np.abs(gx) + np.abs(gy), -1, (5, 5))
    low = (energy < 2.0).astype(np.uint8)
    low = cv2.resize(low, (W, H), interpolation=cv2.INTER_NEAREST).astype(bool)
    bad |= low
    # speckle: small holes
    n_sp = int(rng.integers(H * W // 8000, H * W // 3000 + 2))
    ys = rng.integers(0, H, n_sp)
    xs = rng.integers(0, W, n_sp)
    r = max(1, W // 640)
    for y, x in zip(ys.tolist(), xs.tolist(), strict=True):
        bad[max(0, y - r):y + r, max(0, x - r):x + r] = True
    z = np.round(z * np.float32(1000.0)) / np.float32(1000.0)
    z = z.astype(np.float32)
    z[bad] = np.nan
    z[~(z > 0)] = np.nan
    return z


def _sensor_noise(rng: np.random.Generator, img: np.ndarray, share: float) -> np.ndarray:
    """Mild sparse +-1 grey-level sensor noise on a ``share`` of the samples.

    Dense Gaussian noise would triple the compressed size of the bags; this keeps the image
    from being unnaturally clean at a fraction of the cost.
    """
    k = int(round(share * 128))
    if k <= 0:
        return img
    r = rng.integers(0, 256, img.shape, dtype=np.uint8)
    out = img.astype(np.int16)
    out += (r < k).astype(np.int16)
    out -= (r >= 256 - k).astype(np.int16)
    return np.clip(out, 0, 255).astype(np.uint8)


def _motion_blur(img: np.ndarray, length_px: float) -> np.ndarray:
    if length_px < 0.3:
        return img
    n = int(math.ceil(length_px)) | 1
    k = np.ones(n, np.float32)
    excess = (n - length_px) / 2.0
    k[0] -= excess
    k[-1] -= excess
    k = np.clip(k, 0.0, 1.0)
    k /= k.sum()
    return cv2.filter2D(img, -1, k[None, :], borderType=cv2.BORDER_REFLECT)
