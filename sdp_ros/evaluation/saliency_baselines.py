"""Classic colour saliency baselines for evaluation (not used by the nodes).

Pure module (no rclpy). All functions take a colour image ``(H, W, 3) uint8`` BGR and return a
``(H, W) float32`` saliency map min-max normalised to [0, 1] (all zeros for a constant map).

* :func:`frequency_tuned` -- Achanta et al., CVPR 2009 (FT): ``S = ||I_mu - I_whc||`` in Lab, with
  ``I_mu`` the mean Lab colour of the image and ``I_whc`` the Lab colour of the image blurred
  with a 5x5 Gaussian (binomial-like) kernel.
* :func:`spectral_residual` -- Hou & Zhang, CVPR 2007 (SR): at 64 px width, the log-amplitude
  spectrum minus its 3x3 local average, recombined with the phase, squared magnitude of the
  inverse FFT, Gaussian-smoothed (sigma 2.5 px at 64 px), resized back (bilinear).
* :func:`region_contrast` -- Cheng et al., CVPR 2011 / TPAMI 2015 (RC, without the later
  refinements): Felzenszwalb regions (on Lab, k=20 Lab units, sigma 0.5, min size 200 px at
  400x300 scaled with the area), colours quantised to 12 levels per RGB channel keeping the most
  frequent colours covering 95 % of the pixels (the rest mapped to the nearest kept colour), region
  contrast ``S(r_k) = sum_{i != k} exp(-D_s(r_k, r_i) / sigma_s^2) w(r_i) D_r(r_k, r_i)`` with
  ``sigma_s^2 = 0.4`` (centroids in normalised coordinates), ``w`` the region size and ``D_r`` the
  frequency-weighted Lab distance of the two colour histograms. Runs at ``work_width`` (default
  320 px) and upsamples the labels (nearest).
* :func:`centre_prior` -- the image-independent centre bias: an isotropic Gaussian in normalised
  image coordinates ``exp(-((x/W - 0.5)^2 + (y/H - 0.5)^2) / (2 sigma^2))``, ``sigma = 0.2``
  (fixed, not tuned: with sigma 0.15 / 0.25 its MAE on the real dev sets is lower / higher,
  its adaptive F lower / about equal; a model that cannot beat it has learnt nothing about the
  image).
"""
from __future__ import annotations

import warnings

import cv2
import numpy as np
from skimage.segmentation import felzenszwalb

__all__ = ['centre_prior', 'frequency_tuned', 'region_contrast', 'spectral_residual']


def _check_bgr(bgr: np.ndarray) -> np.ndarray:
    a = np.asarray(bgr)
    if a.ndim != 3 or a.shape[2] != 3 or a.dtype != np.uint8:
        raise ValueError(f'bgr must be (H, W, 3) uint8, got {a.shape} {a.dtype}')
    return a


def _norm01(x: np.ndarray) -> np.ndarray:
    x = np.asarray(x, np.float64)
    lo, hi = float(x.min()), float(x.max())
    if hi - lo <= 1e-12:
        return np.zeros(x.shape, np.float32)
    return ((x - lo) / (hi - lo)).astype(np.float32)


def _lab(bgr: np.ndarray) -> np.ndarray:
    """Lab (L in [0, 100]) of a uint8 or [0, 1] float BGR image, float32."""
    f = bgr.astype(np.float32) / 255.0 if bgr.dtype == np.uint8 else bgr.astype(np.float32)
    return cv2.cvtColor(f, cv2.COLOR_BGR2Lab)


def frequency_tuned(bgr: np.ndarray) -> np.ndarray:
    """Frequency-tuned saliency (Achanta et al. 2009).

    Parameters
    ----------
    bgr : (H, W, 3) uint8

    Returns
    -------
    (H, W) float32 in [0, 1]
    """
    img = _check_bgr(bgr)
    lab = _lab(img)
    mean = lab.reshape(-1, 3).mean(axis=0)
    blur = cv2.GaussianBlur(lab, (5, 5), 0)
    return _norm01(np.sqrt(((blur - mean) ** 2).sum(axis=2)))


def spectral_residual(bgr: np.ndarray, width: int = 64, sigma: float = 2.5) -> np.ndarray:
    """Spectral residual saliency (Hou & Zhang 2007).

    Parameters
    ----------
    bgr : (H, W, 3) uint8
    width : int
        Analysis width in pixels (height keeps the aspect ratio). Paper: 64.
    sigma : float
        Gaussian smoothing of the squared inverse transform, pixels at the analysis scale.

    Returns
    -------
    (H, W) float32 in [0, 1]
    """
    img = _check_bgr(bgr)
    h, w = img.shape[:2]
    sh = max(4, int(round(h * width / w)))
    gray = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY).astype(np.float32) / 255.0
    small = cv2.resize(gray, (width, sh), interpolation=cv2.INTER_AREA)
    if float(small.max() - small.min()) < 1e-6:  # constant image: only numerical noise
        return np.zeros((h, w), np.float32)
    spec = np.fft.fft2(small)
    log_amp = np.log(np.abs(spec) + 1e-9)
    phase = np.angle(spec)
    residual = log_amp - cv2.blur(log_amp, (3, 3), borderType=cv2.BORDER_REPLICATE)
    sal = np.abs(np.fft.ifft2(np.exp(residual + 1j * phase))) ** 2
    sal = cv2.GaussianBlur(sal.astype(np.float32), (0, 0), sigma)
    return _norm01(cv2.resize(_norm01(sal), (w, h), interpolation=cv2.INTER_LINEAR))


def _quantise_colors(bgr01: np.ndarray, levels: int, coverage: float) -> tuple[np.ndarray,
                                                                                np.ndarray]:
    """Cheng's colour quantisation: returns per-pixel colour index and kept colours' mean Lab."""
    px = bgr01.reshape(-1, 3)
    q = np.minimum((px * levels).astype(np.int64), levels - 1)
    code = (q[:, 0] * levels + q[:, 1]) * levels + q[:, 2]
    cnt = np.bincount(code, minlength=levels ** 3)
    order = np.argsort(-cnt, kind='stable')
    cs = np.cumsum(cnt[order])
    n_keep = int(np.searchsorted(cs, coverage * px.shape[0]) + 1)
    n_keep = max(1, min(n_keep, int(np.count_nonzero(cnt))))
    kept = order[:n_keep]
    lut = np.full(levels ** 3, -1, np.int64)
    lut[kept] = np.arange(n_keep)
    idx = lut[code]
    miss = idx < 0
    if miss.any():
        # Replace the rare colours by the nearest kept quantised colour (RGB bin centres).
        def centres(c: np.ndarray) -> np.ndarray:
            b, r = np.divmod(c, levels * levels)
            g, rr = np.divmod(r, levels)
            return np.stack([b, g, rr], axis=1).astype(np.float64)

        rare = np.unique(code[miss])
        d = ((centres(rare)[:, None, :] - centres(kept)[None, :, :]) ** 2).sum(axis=2)
        lut[rare] = np.argmin(d, axis=1)
        idx = lut[code]
    lab = _lab(bgr01.astype(np.float32)).reshape(-1, 3).astype(np.float64)
    n = np.maximum(np.bincount(idx, minlength=n_keep), 1)
    mean_lab = np.stack([np.bincount(idx, weights=lab[:, c], minlength=n_keep) / n
                         for c in range(3)], axis=1)
    return idx.reshape(bgr01.shape[:2]), mean_lab


def region_contrast(bgr: np.ndarray, work_width: int = 320, sigma_s2: float = 0.4,
                    levels: int = 12, coverage: float = 0.95, seg_k: float = 20.0,
                    seg_sigma: float = 0.5, seg_min_size_400x300: int = 200) -> np.ndarray:
    """Global region contrast saliency (Cheng et al. 2011 / 2015, RC).

    Parameters
    ----------
    bgr : (H, W, 3) uint8
    work_width : int
        Processing width (the map is upsampled to the input size).
    sigma_s2 : float
        sigma_s^2 of the spatial weighting, normalised coordinates. Paper: 0.4.
    levels : int
        Quantisation levels per channel. Paper: 12.
    coverage : float
        Pixel fraction covered by the kept colours. Paper: 0.95.
    seg_k, seg_sigma : float
        Felzenszwalb k (Lab units) and sigma.
    seg_min_size_400x300 : int
        Minimum segment size for a 400x300 image, scaled with the working area.

    Returns
    -------
    (H, W) float32 in [0, 1]
    """
    img = _check_bgr(bgr)
    h, w = img.shape[:2]
    if w > work_width:
        ww, wh = work_width, max(8, int(round(h * work_width / w)))
        small = cv2.resize(img, (ww, wh), interpolation=cv2.INTER_AREA)
    else:
        ww, wh, small = w, h, img
    bgr01 = small.astype(np.float32) / 255.0
    lab = _lab(bgr01)
    min_size = max(1, int(round(seg_min_size_400x300 * ww * wh / 120000.0)))
    with warnings.catch_warnings():
        warnings.simplefilter('ignore')
        # skimage's scale is k in 1/255 of the data units.
        seg = felzenszwalb(lab.astype(np.float64), scale=seg_k * 255.0, sigma=seg_sigma,
                           min_size=min_size, channel_axis=-1)
    _, inv = np.unique(seg.ravel(), return_inverse=True)
    labels: np.ndarray = inv.reshape(seg.shape)
    r = int(labels.max()) + 1
    cidx, col_lab = _quantise_colors(bgr01, levels, coverage)
    nc = col_lab.shape[0]
    flat = labels.ravel()
    area = np.bincount(flat, minlength=r).astype(np.float64)
    counts = np.bincount(flat * nc + cidx.ravel(), minlength=r * nc).reshape(r, nc)
    hist = counts / np.maximum(area[:, None], 1.0)
    cdist = np.sqrt(((col_lab[:, None, :] - col_lab[None, :, :]) ** 2).sum(axis=2))
    dr = hist @ cdist @ hist.T
    ys, xs = np.divmod(np.arange(wh * ww), ww)
    cx = np.bincount(flat, weights=(xs + 0.5) / ww, minlength=r) / np.maximum(area, 1.0)
    cy = np.bincount(flat, weights=(ys + 0.5) / wh, minlength=r) / np.maximum(area, 1.0)
    ds = np.sqrt((cx[:, None] - cx[None, :]) ** 2 + (cy[:, None] - cy[None, :]) ** 2)
    wgt = np.exp(-ds / sigma_s2) * area[None, :]
    np.fill_diagonal(wgt, 0.0)
    score = _norm01((wgt * dr).sum(axis=1))
    if (wh, ww) != (h, w):
        rows = np.minimum(((np.arange(h) + 0.5) * wh / h).astype(np.intp), wh - 1)
        cols = np.minimum(((np.arange(w) + 0.5) * ww / w).astype(np.intp), ww - 1)
        labels = labels[rows[:, None], cols[None, :]]
    return score[labels].astype(np.float32)


def centre_prior(bgr: np.ndarray, sigma: float = 0.2) -> np.ndarray:
    """Centre prior: a Gaussian around the image centre, whatever the image shows.

    Parameters
    ----------
    bgr : (H, W, 3) uint8
        Only its size is used.
    sigma : float
        Standard deviation in normalised image coordinates (x / W, y / H), > 0.

    Returns
    -------
    (H, W) float32 in [0, 1]
    """
    img = _check_bgr(bgr)
    if not sigma > 0:
        raise ValueError(f'sigma must be > 0, got {sigma}')
    h, w = img.shape[:2]
    gx = np.exp(-(((np.arange(w) + 0.5) / w - 0.5) ** 2) / (2.0 * sigma ** 2))
    gy = np.exp(-(((np.arange(h) + 0.5) / h - 0.5) ** 2) / (2.0 * sigma ** 2))
    return _norm01(np.outer(gy, gx))
