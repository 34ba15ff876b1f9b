"""Depth foreground and edge-aware refinement: the departures of the ``'rgbd'`` saliency model.

On real Kinect or 8-bit depth the paper's use of depth (a segmentation channel) cuts floors and
tables into bands, while depth answers a question colour contrast cannot: does a region stand
out of the surface behind it? The depth foreground DF measures that per pixel as the relative
nearness to a background surface, the morphological opening of the inverse depth (planes are
linear in inverse depth, so floors, tables and walls stay and what protrudes goes), and per
region as its confidence-weighted mean, the confidence being the region's share of valid depth.
Depth is not always what it claims to be (8-bit formats write holes as a far plateau, other
sensors and pipelines corrupt it), so the model assesses it per frame, without free parameters:
:func:`far_plateau` finds hole fills, :func:`depth_trust` switches DF off where it would mark
most of the image as foreground. The guided filter (He et al. 2010) optionally makes the
region-constant map follow image edges. Pure: no rclpy, no message types.
"""
from __future__ import annotations

import cv2
import numpy as np

from sdp_ros.algorithms.bd_config import BdConfig
from sdp_ros.algorithms.bd_segmentation import fill_depth_holes

__all__ = ['MAX_FOREGROUND_SHARE', 'depth_foreground', 'depth_trust', 'far_plateau',
           'guided_filter', 'inverse_depth', 'refine_map', 'region_depth_foreground',
           'region_means', 'without_far_plateau']

#: Largest share of the image the depth foreground may cover for the depth to be trusted
#: (:func:`depth_trust`): the background is, by the opening's construction, the majority.
MAX_FOREGROUND_SHARE = 0.5
#: Distinct values of the 8-bit depth formats that have no invalid value (:func:`far_plateau`).
_FORMAT_LEVELS = 256


def inverse_depth(depth: np.ndarray, shape: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """Inverse depth at ``shape`` by area averaging of the valid pixels only.

    Parameters
    ----------
    depth : (H, W) float
        Depth in any positive unit proportional to distance; NaN, inf, <= 0 invalid.
    shape : (h, w)
        Output size (h <= H, w <= W).

    Returns
    -------
    inv : (h, w) float32
        Mean of ``1 / depth`` over the valid full-resolution pixels each output pixel covers
        (0 where none is valid). Averaging, not sampling, also smooths the steps of quantised
        depth.
    valid_frac : (h, w) float32
        Share of valid full-resolution pixels under each output pixel, in [0, 1].
    """
    d = np.asarray(depth, np.float32)
    valid = np.isfinite(d) & (d > 0)
    inv: np.ndarray = np.zeros(d.shape, np.float32)
    np.divide(1.0, d, out=inv, where=valid)
    vf: np.ndarray = valid.astype(np.float32)
    h, w = shape
    if d.shape != (h, w):
        inv = cv2.resize(inv, (w, h), interpolation=cv2.INTER_AREA)
        vf = cv2.resize(vf, (w, h), interpolation=cv2.INTER_AREA)
    out = np.zeros((h, w), np.float32)
    np.divide(inv, vf, out=out, where=vf > 1e-6)
    return out, np.clip(vf, 0.0, 1.0)


def depth_foreground(inv: np.ndarray, valid_frac: np.ndarray, radius_px: int, tau: float,
                     sigma: float = 0.0, min_valid: float = 0.25, line_factor: float = 0.0
                     ) -> tuple[np.ndarray, np.ndarray]:
    """How much nearer every pixel is than the local background surface, in [0, 1].

    The background surface is the morphological opening of the inverse depth ``u = 1 / Z``
    by a disc of radius ``radius_px``: a plane in space is a plane in ``(x, y, u)`` (for a
    pinhole camera ``u`` is linear in the pixel coordinates on a plane), and an opening keeps
    every surface a flat disc can slide under, so floors, tables and walls stay while anything
    that protrudes towards the camera and is narrower than the disc is cut off. The image is
    padded by point reflection (``2 u_edge - u_mirror``), which continues planes linearly, so
    a floor running into the image border is not mistaken for a protrusion.

    A flat disc cannot slide under the end of a steep ramp either: the near part of a table
    whose front edge drops to the floor would come out as protruding, in a strip as wide as
    the table. With ``line_factor`` > 0 the background is the larger of the disc opening and
    the opening by a horizontal segment of half-length ``line_factor * radius_px``: along the
    table edge the segment stays on the table, while an object (narrower than the segment)
    still has the surface behind it on both sides.

    With ``b`` the background, ``(u - b) / u = 1 - Z / Z_background`` is the relative
    nearness, and ``DF = clip((u - b) / (u tau), 0, 1)``.

    Parameters
    ----------
    inv : (h, w) float
        Inverse depth (:func:`inverse_depth`), any positive scale.
    valid_frac : (h, w) float
        Share of valid depth per pixel, in [0, 1].
    radius_px : int
        Disc radius, pixels (>= 1).
    tau : float
        Relative nearness at which DF saturates (> 0).
    sigma : float
        Gaussian smoothing of the hole-filled inverse depth before the opening, pixels.
    min_valid : float
        Pixels with ``valid_frac < min_valid`` are holes: filled from the nearest valid pixel
        for the opening, and with confidence 0.
    line_factor : float
        Half-length of the horizontal segment in units of ``radius_px`` (0 = disc only).

    Returns
    -------
    df : (h, w) float32
        Depth foreground in [0, 1] (0 where nothing is valid).
    conf : (h, w) float32
        Confidence: ``valid_frac`` where ``valid_frac >= min_valid``, else 0.
    """
    u = np.asarray(inv, np.float32)
    vf = np.asarray(valid_frac, np.float32)
    valid = (vf >= min_valid) & (u > 0)
    if not valid.any():
        return np.zeros(u.shape, np.float32), np.zeros(u.shape, np.float32)
    filled = fill_depth_holes(u, valid)
    if sigma > 0:
        filled = cv2.GaussianBlur(filled, (0, 0), sigma, borderType=cv2.BORDER_REPLICATE)
    r = max(1, int(radius_px))
    background = _opening(filled, r)
    if line_factor > 0:
        np.maximum(background, _line_opening(filled, max(1, int(round(line_factor * r)))),
                   out=background)
    nearness = np.zeros(u.shape, np.float32)
    np.divide(filled - background, filled, out=nearness, where=filled > 0)
    df = np.clip(nearness / float(tau), 0.0, 1.0).astype(np.float32)
    return df, np.where(valid, vf, 0.0).astype(np.float32)


def _opening(u: np.ndarray, r: int) -> np.ndarray:
    """Opening of ``u`` by a disc of radius ``r`` with point-reflection padding.

    Discs of radius >= 8 px are applied at half resolution (radius r / 2, the result upsampled
    bilinearly): the background surface is smooth, and the cost of an elliptic kernel grows
    with its area (about 10x less time at r = 18).
    """
    h, w = u.shape
    half = r >= 8 and min(h, w) >= 32
    src = cv2.resize(u, ((w + 1) // 2, (h + 1) // 2), interpolation=cv2.INTER_AREA) \
        if half else u
    rr = (r + 1) // 2 if half else r
    padded = np.pad(src, rr, mode='reflect', reflect_type='odd')
    disc = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * rr + 1, 2 * rr + 1))
    out = cv2.morphologyEx(padded, cv2.MORPH_OPEN, disc,
                           borderType=cv2.BORDER_REPLICATE)[rr:-rr, rr:-rr]
    if half:
        out = cv2.resize(out, (w, h), interpolation=cv2.INTER_LINEAR)
    return np.asarray(out, np.float32)


def _line_opening(u: np.ndarray, half: int) -> np.ndarray:
    """Opening of ``u`` by a horizontal segment of ``2 half + 1`` px (point-reflection padded
    left and right)."""
    padded = np.pad(u, ((0, 0), (half, half)), mode='reflect', reflect_type='odd')
    line = cv2.getStructuringElement(cv2.MORPH_RECT, (2 * half + 1, 1))
    out = cv2.morphologyEx(padded, cv2.MORPH_OPEN, line, borderType=cv2.BORDER_REPLICATE)
    return np.ascontiguousarray(out[:, half:-half], dtype=np.float32)


def far_plateau(depth: np.ndarray) -> np.ndarray | None:
    """Hole plateau of a depth format without an invalid value, or None.

    Relative 8-bit depth (RGB-D salient-object sets, ``(d8 + 1) / 256``) has no value for "no
    data": stereo holes and a sensor's out-of-range pixels are written as the far end, a flat
    plateau at the farthest level. To the opening of :func:`depth_foreground` such a plateau is
    a far background next to everything, so that most of the image protrudes. The rule has no
    free parameter: in a frame where every pixel is valid and that has at most
    :data:`_FORMAT_LEVELS` (256) distinct values (an 8-bit format), the farthest value is a
    hole fill when it is also the frame's most frequent value (a real scene's farthest level
    is a sliver of it: with real min-max normalised depth a few pixels). Float depth with any
    more levels (a simulator's exact depth of a frontal wall, say) is left alone.

    Parameters
    ----------
    depth : (H, W) float
        Depth, any positive unit (smaller = nearer); NaN, inf, <= 0 invalid.

    Returns
    -------
    (H, W) bool or None
        The pixels at the farthest value, when they are a hole plateau; None otherwise (also
        when any pixel is invalid: the format then has a value for holes).
    """
    d = np.asarray(depth)
    if d.size == 0 or not bool(np.all(np.isfinite(d) & (d > 0))):
        return None
    far = d == d.max()
    n_far = int(np.count_nonzero(far))
    # With at most 256 values the most frequent one has at least size / 256 pixels: cheap exit
    # (real metric depth) before the histogram.
    if n_far * _FORMAT_LEVELS < d.size:
        return None
    _, counts = np.unique(d, return_counts=True)
    if counts.size > _FORMAT_LEVELS or n_far < int(counts.max()):
        return None
    return far


def without_far_plateau(depth: np.ndarray) -> np.ndarray:
    """``depth`` with its :func:`far_plateau` (if any) set to NaN (a copy then; else as given)."""
    mask = far_plateau(depth)
    if mask is None:
        return np.asarray(depth)
    out = np.array(depth, np.float32)
    out[mask] = np.nan
    return out


def depth_trust(df: np.ndarray, conf: np.ndarray) -> float:
    """Whether a frame's depth foreground can be trusted: 1.0, or 0.0 where it cannot help.

    A self-assessment without a free parameter. The depth foreground is, by the opening's
    construction, what is narrower than the disc and nearer than the surface under it; the
    surface (floor, table, walls) is the larger part of a scene. When the confidence-weighted
    DF covers more than :data:`MAX_FOREGROUND_SHARE` of the image (pixels without valid depth
    count as background), the opening did not find the scene's background: depth that a
    format or a matcher corrupted (hole plateaus, depth in the wrong unit or scale, a depth
    image from another view). Such depth cannot help and the colour-only map is returned.

    Parameters
    ----------
    df, conf : (h, w) float
        Pixel depth foreground and confidence (:func:`depth_foreground`).

    Returns
    -------
    float
        1.0 when ``mean(df * conf) <= MAX_FOREGROUND_SHARE``, else 0.0.
    """
    share = float(np.mean(np.asarray(df, np.float64) * np.asarray(conf, np.float64))) \
        if np.size(df) else 0.0
    return 1.0 if share <= MAX_FOREGROUND_SHARE else 0.0


def region_means(labels: np.ndarray, values: np.ndarray, weights: np.ndarray,
                 n_regions: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Weighted mean of ``values`` per region and the region's mean weight.

    Returns
    -------
    mean : (R,) float64
        ``sum(w v) / sum(w)`` over the region (0 where ``sum(w) == 0``).
    mean_weight : (R,) float64
        ``sum(w) / area``.
    """
    flat = np.asarray(labels).ravel()
    r = int(flat.max()) + 1 if n_regions is None else int(n_regions)
    w = np.asarray(weights, np.float64).ravel()
    sw = np.bincount(flat, weights=w, minlength=r)
    swv = np.bincount(flat, weights=w * np.asarray(values, np.float64).ravel(), minlength=r)
    area = np.bincount(flat, minlength=r).astype(np.float64)
    mean = np.divide(swv, sw, out=np.zeros(r), where=sw > 0)
    return mean, sw / np.maximum(area, 1.0)


def region_depth_foreground(depth: np.ndarray, labels: np.ndarray, cfg: BdConfig,
                            inv: tuple[np.ndarray, np.ndarray] | None = None
                            ) -> tuple[np.ndarray | None, np.ndarray | None]:
    """Region depth foreground DF and its confidence (``fg_*`` fields of ``cfg``).

    Parameters
    ----------
    depth : (H, W) float
        Full-resolution depth (see :func:`compute_saliency`).
    labels : (h, w) int
        Working-resolution regions.
    cfg : BdConfig
    inv : (inv, valid_frac), optional
        ``inverse_depth(depth, labels.shape)`` if already computed (of
        ``without_far_plateau(depth)`` when ``cfg.fg_trust``).

    Returns
    -------
    fg, conf : (R,) float64, or (None, None) when no pixel has valid depth
        Confidence-weighted mean of :func:`depth_foreground` over each region, and the
        region's mean confidence (its share of valid depth). With ``cfg.fg_trust`` the
        :func:`far_plateau` of the depth is invalid, and ``conf`` is multiplied by
        :func:`depth_trust` (all zeros for untrusted depth: :func:`combine_terms` then gives
        the colour-only map).
    """
    wh = labels.shape[0]
    if inv is None:
        inv = inverse_depth(without_far_plateau(depth) if cfg.fg_trust else depth,
                            labels.shape)
    u, vfrac = inv
    df_px, conf_px = depth_foreground(u, vfrac, int(round(cfg.fg_radius_frac * wh)),
                                      cfg.fg_tau, cfg.fg_sigma, cfg.fg_min_valid,
                                      cfg.fg_line_factor)
    if not conf_px.any():
        return None, None
    fg, conf = region_means(labels, df_px, conf_px, int(labels.max()) + 1)
    if cfg.fg_trust:
        conf = conf * depth_trust(df_px, conf_px)
    return fg, conf


def guided_filter(guide: np.ndarray, src: np.ndarray, radius: int, eps: float,
                  out_guide: np.ndarray | None = None) -> np.ndarray:
    """Grey-guide guided filter (He, Sun & Tang, ECCV 2010, Alg. 1), box windows.

    ``q = mean(a) I + mean(b)`` with ``a = cov(I, p) / (var(I) + eps)`` and
    ``b = mean(p) - a mean(I)`` over (2 radius + 1)^2 windows: ``q`` follows the edges of the
    guide ``I``. With ``out_guide`` (a larger version of the guide), the coefficient means are
    upsampled bilinearly and applied to it (He & Sun's fast guided filter).

    Parameters
    ----------
    guide : (h, w) float
        Guide image, [0, 1].
    src : (h, w) float
        Image to filter.
    radius : int
        Window radius, pixels (>= 1).
    eps : float
        Regularisation (> 0), squared guide units.
    out_guide : (H, W) float, optional
        Full-resolution guide to apply the coefficients to.

    Returns
    -------
    (h, w) or (H, W) float32
    """
    size = (2 * max(1, int(radius)) + 1,) * 2

    def box(x: np.ndarray) -> np.ndarray:
        return cv2.boxFilter(x, cv2.CV_32F, size, borderType=cv2.BORDER_REFLECT)

    i = np.asarray(guide, np.float32)
    p = np.asarray(src, np.float32)
    mean_i, mean_p = box(i), box(p)
    a = (box(i * p) - mean_i * mean_p) / (box(i * i) - mean_i * mean_i + float(eps))
    mean_a, mean_b = box(a), box(mean_p - a * mean_i)
    if out_guide is None:
        return mean_a * i + mean_b
    big = np.asarray(out_guide, np.float32)
    hh, ww = big.shape
    return (cv2.resize(mean_a, (ww, hh), interpolation=cv2.INTER_LINEAR) * big
            + cv2.resize(mean_b, (ww, hh), interpolation=cv2.INTER_LINEAR))


def refine_map(bgr: np.ndarray, sal: np.ndarray, radius_frac: float, eps: float) -> np.ndarray:
    """Edge-aware refinement of a saliency map: guided filter on the grey image, clipped.

    Images taller than 240 px are filtered at half resolution and the coefficients applied to
    the full-resolution grey image (:func:`guided_filter` with ``out_guide``).

    Parameters
    ----------
    bgr : (H, W, 3) uint8
    sal : (H, W) float
        Map in [0, 1].
    radius_frac : float
        Window radius as a fraction of H (> 0).
    eps : float
        Regularisation, squared grey levels in [0, 1].

    Returns
    -------
    (H, W) float32 in [0, 1]
    """
    h, w = sal.shape
    grey = cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY).astype(np.float32) / 255.0
    if h > 240:
        size = (w // 2, h // 2)
        small_grey = cv2.resize(grey, size, interpolation=cv2.INTER_AREA)
        small_sal = cv2.resize(np.asarray(sal, np.float32), size, interpolation=cv2.INTER_AREA)
        out = guided_filter(small_grey, small_sal, int(round(radius_frac * size[1])), eps,
                            out_guide=grey)
    else:
        out = guided_filter(grey, sal, int(round(radius_frac * h)), eps)
    return np.clip(out, 0.0, 1.0).astype(np.float32)
