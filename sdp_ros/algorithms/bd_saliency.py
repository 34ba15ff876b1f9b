"""Salient regions from primary saliency and background distribution on RGB-D images.

Pure module (no rclpy). Implements the salient region detection model of the PLOS ONE 2017
paper "A salient region detection model combining background distribution measure for indoor
robots" (equation numbers below are the paper's):

1. graph-based RGB-D segmentation (Felzenszwalb & Huttenlocher graph on colour + depth),
2. colour delegation of each region (N^3-bin RGB histogram, most frequent bins covering phi),
3. primary saliency RS (Eqs. 1-3),
4. background distribution BD from region roundness, boundary connectivity and distance to the
   image centre (Eqs. 4-7),
5. combination Sal = RS * exp(-gamma * BD) (Eq. 8) and the attention-shift order (salient
   regions in descending saliency).

Implementation choices where the paper is silent (parameters in :class:`BdConfig`):

* **Segmentation graph.** The paper cites [21, 30] but gives no edge formula. We use
  Felzenszwalb's 8-connected grid graph whose edge weight is the Euclidean distance in the joint
  space ``(R, G, B, w_d * d_n)`` with colour in [0, 1] and ``d_n`` the depth normalised to [0, 1],
  i.e. ``w(p, q) = sqrt(||c_p - c_q||^2 + (w_d * (d_n(p) - d_n(q)))^2)``; it is run by
  :func:`skimage.segmentation.felzenszwalb` on the stacked 4-channel image (which builds exactly
  this graph, after Gaussian smoothing with ``sigma``), at a reduced *working resolution*; labels
  are upsampled to full resolution with nearest neighbour. ``seg_k`` is Felzenszwalb's ``k`` in
  8-bit colour units (skimage's ``scale`` on [0, 1] data).
* **Depth units.** Depth may be metres, millimetres or any positive 'depth-like' unit
  (e.g. 8-bit relative depth). Non-finite and non-positive values are invalid. Valid depth is
  normalised robustly to [0, 1] with its 1st and 99th percentiles (clipped), so the result is
  invariant to the unit (and, up to the clipping, to the near/far orientation of a depth-like
  value). Depth enters only the segmentation, as in the paper ('depth cues is only used to
  assist the pre-segmentation').
* **Depth holes** (invalid pixels) take the normalised depth of the nearest valid pixel
  before segmentation (:func:`fill_depth_holes`), so the depth term contributes zero edge weight
  across the hole border and inside the hole (except on seams between different nearest
  sources) and hole pixels are segmented by colour. If no depth is valid (or ``depth`` is None)
  the segmentation is colour-only, as in the paper's ECSSD experiment.
* **Spatial units.** Centroids are in normalised image coordinates ``(x / W, y / H)`` in [0, 1]
  (as in Cheng's RC [20]); D_s (Eq. 3) and DC (Eq. 6) are Euclidean distances in these units
  (DC measured to the centre (0.5, 0.5)).
* **Colour.** Delegation and D_c (Eq. 2) use RGB in [0, 1]; ``f`` is the frequency of the bin in
  the whole region (not renormalised over the kept bins).
* **Roundness** (Eq. 5): the contour length ``L_c`` is the 4-direction Cauchy-Crofton
  perimeter estimator (:func:`region_perimeters`), evaluated for all regions at once; the image
  border counts as contour. A digital disc of radius >= 5 px gives rd within 0.05 of 1. rd is
  clipped to [0, 1] (isoperimetric bound; tiny regions can exceed it).
* **Normalisation** (Eq. 8): RS and BD are min-max normalised over the regions of the image;
  the final region saliency is min-max normalised to [0, 1]. Ablations: ``rs_only`` uses the
  normalised RS, ``bd_only`` uses ``exp(-gamma * BD)``.
* **Speed.** Everything runs at the working resolution (default 160 px wide); a 640x480 frame
  takes ~25 ms median on one core (skimage's Felzenszwalb is about half of it).
"""
from __future__ import annotations

from dataclasses import dataclass, field
import math
import warnings

import cv2
import numpy as np
from scipy import ndimage as ndi
from scipy.spatial.distance import cdist
from skimage.segmentation import felzenszwalb

__all__ = [
    'BdConfig',
    'BdResult',
    'Focus',
    'RegionStats',
    'background_distribution',
    'boundary_connectivity',
    'center_distance',
    'color_delegation',
    'color_distance_matrix',
    'ColorDelegation',
    'compute_saliency',
    'fill_depth_holes',
    'normalise_depth',
    'primary_saliency',
    'region_perimeters',
    'region_stats',
    'roundness',
    'segment_rgbd',
]

_VARIANTS = ('full', 'rs_only', 'bd_only')


@dataclass(frozen=True)
class BdConfig:
    """Parameters of the background-distribution saliency model.

    Attributes
    ----------
    n_bins : int
        N, quantisation levels per RGB channel of the colour delegation histogram (N^3 bins).
        Paper: 8.
    phi : float
        Area fraction covered by the delegated (most frequent) colours of a region. Paper: 0.75.
    alpha : float
        Strength of the spatial distance D_s in the region weight, Eq. (3). Paper: 3.0.
    beta : float
        Strength of region roundness in BD, Eq. (4). Paper: 1.5.
    gamma : float
        Range of the background distribution in the combination, Eq. (8). Paper: 2.5.
    seg_k : float
        Felzenszwalb threshold constant k (8-bit colour units) at the working resolution.
    seg_sigma : float
        Gaussian pre-smoothing of the segmentation (working-resolution pixels).
    seg_min_size : int
        Minimum segment size at the working resolution, pixels.
    depth_weight : float
        w_d, weight of the normalised depth relative to colour in the edge weight
        (a full-range depth step equals ``w_d`` times the distance black-to-one-channel-white).
    depth_sigma : float
        Extra Gaussian smoothing of the (hole-filled, normalised) depth channel, working pixels,
        before the segmentation's own ``seg_sigma``; spreads the steps of quantised (8-bit)
        depth so that they do not cut smooth surfaces into bands. 0 disables.
    work_width : int
        Width of the working resolution (height follows the aspect ratio); images not wider
        than this are processed at full resolution.
    min_region_area_frac : float
        Minimum region area, as a fraction of the image, to enter the attention order.
    min_saliency : float
        Minimum normalised region saliency in [0, 1] to enter the attention order.
    max_foci : int
        Maximum number of attention foci reported.
    use_rs, use_bd : bool
        Ablation switches: ``rs_only`` (use_bd=False), ``bd_only`` (use_rs=False), ``full``.
    """

    n_bins: int = 8
    phi: float = 0.75
    alpha: float = 3.0
    beta: float = 1.5
    gamma: float = 2.5
    seg_k: float = 150.0
    seg_sigma: float = 0.5
    seg_min_size: int = 20
    depth_weight: float = 1.0
    depth_sigma: float = 0.0
    work_width: int = 160
    min_region_area_frac: float = 0.003
    min_saliency: float = 0.3
    max_foci: int = 10
    use_rs: bool = True
    use_bd: bool = True

    def __post_init__(self) -> None:
        for name in ('phi', 'alpha', 'beta', 'gamma', 'seg_k', 'seg_sigma', 'depth_weight',
                     'depth_sigma', 'min_region_area_frac', 'min_saliency'):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f'{name} must be finite, got {getattr(self, name)}')
        if not 2 <= self.n_bins <= 64:
            raise ValueError(f'n_bins must be in [2, 64], got {self.n_bins}')
        if not 0.0 < self.phi <= 1.0:
            raise ValueError(f'phi must be in (0, 1], got {self.phi}')
        for name in ('alpha', 'beta', 'gamma', 'seg_sigma', 'depth_weight', 'depth_sigma'):
            if getattr(self, name) < 0.0:
                raise ValueError(f'{name} must be >= 0, got {getattr(self, name)}')
        if self.seg_k <= 0.0:
            raise ValueError(f'seg_k must be > 0, got {self.seg_k}')
        if self.seg_min_size < 1:
            raise ValueError(f'seg_min_size must be >= 1, got {self.seg_min_size}')
        if self.work_width < 16:
            raise ValueError(f'work_width must be >= 16, got {self.work_width}')
        if not 0.0 <= self.min_region_area_frac < 1.0:
            raise ValueError(
                f'min_region_area_frac must be in [0, 1), got {self.min_region_area_frac}'
            )
        if not 0.0 <= self.min_saliency <= 1.0:
            raise ValueError(f'min_saliency must be in [0, 1], got {self.min_saliency}')
        if self.max_foci < 0:
            raise ValueError(f'max_foci must be >= 0, got {self.max_foci}')
        if not (self.use_rs or self.use_bd):
            raise ValueError('at least one of use_rs, use_bd must be True')

    @classmethod
    def variant(cls, name: str, **kwargs: object) -> BdConfig:
        """Config of an ablation: ``'full'``, ``'rs_only'`` or ``'bd_only'``."""
        if name not in _VARIANTS:
            raise ValueError(f'unknown variant {name!r}, expected one of {_VARIANTS}')
        return cls(use_rs=name != 'bd_only', use_bd=name != 'rs_only', **kwargs)  # type: ignore[arg-type]


@dataclass(frozen=True)
class Focus:
    """One attention focus (a salient region), in full-resolution pixels.

    Attributes
    ----------
    rank : int
        1-based position in the attention-shift sequence.
    label : int
        Region id in :attr:`BdResult.labels`.
    centroid_xy : tuple of float
        Region centroid (x, y), pixels.
    score : float
        Normalised region saliency in [0, 1].
    area_px : int
        Region area, pixels.
    bbox_xywh : tuple of int
        Bounding box (x, y, w, h), pixels.
    """

    rank: int
    label: int
    centroid_xy: tuple[float, float]
    score: float
    area_px: int
    bbox_xywh: tuple[int, int, int, int]


@dataclass
class BdResult:
    """Output of :func:`compute_saliency`.

    Attributes
    ----------
    saliency : (H, W) float32
        Final saliency map in [0, 1] (Eq. 8, or the ablation's term).
    labels : (H, W) int32
        Region ids 0..R-1 at full resolution.
    region_scores : (R,) float32
        Normalised saliency of each region, in [0, 1].
    attention : list of Focus
        Attention-shift order, most salient first.
    rs, bd : (R,) float32
        Min-max normalised primary saliency and background distribution of each region
        (zeros for a term switched off by the ablation).
    """

    saliency: np.ndarray
    labels: np.ndarray
    region_scores: np.ndarray
    attention: list[Focus] = field(default_factory=list)
    rs: np.ndarray | None = None
    bd: np.ndarray | None = None


@dataclass
class RegionStats:
    """Geometry of the regions of a label image (working resolution).

    Attributes
    ----------
    area : (R,) float64
        A(r_i), pixels.
    centroid : (R, 2) float64
        Centroid (x / W, y / H), normalised image coordinates.
    perimeter : (R,) float64
        L_c(r_i), contour length in pixels (Crofton estimator, :func:`region_perimeters`).
    boundary_px : (R,) float64
        L_b(r_i), number of region pixels on the image boundary.
    """

    area: np.ndarray
    centroid: np.ndarray
    perimeter: np.ndarray
    boundary_px: np.ndarray


# --------------------------------------------------------------------------------------------
# Depth handling and segmentation
# --------------------------------------------------------------------------------------------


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


def _work_size(h: int, w: int, cfg: BdConfig) -> tuple[int, int]:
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
    _, inv = np.unique(lab.ravel(), return_inverse=True)
    return inv.reshape(lab.shape).astype(np.int32)


# --------------------------------------------------------------------------------------------
# Region geometry (Eqs. 5-7)
# --------------------------------------------------------------------------------------------

def region_perimeters(labels: np.ndarray, n_regions: int | None = None) -> np.ndarray:
    """Contour length L_c of every region (Eq. 5), vectorised over the label image.

    Cauchy-Crofton estimator with 4 directions: ``L = (pi / 8) * sum_theta d_theta * N_theta``,
    where ``N_theta`` counts the region's boundary crossings along the pixel lines of direction
    theta (0, 45, 90, 135 degrees; i.e. pairs of adjacent pixels with exactly one in the
    region) and ``d_theta`` is the line spacing (1 for the axes, 1/sqrt(2) for the diagonals).
    The outside of the image counts as background, so the image border is part of the
    contour. Asymptotically exact for discs (and unbiased over orientations), so a digital
    disc has roundness close to 1.

    Parameters
    ----------
    labels : (H, W) int
        Region ids 0..R-1.
    n_regions : int, optional
        R (defaults to ``labels.max() + 1``).

    Returns
    -------
    (R,) float64
        Perimeter in pixels.
    """
    lab = np.asarray(labels)
    r = int(lab.max()) + 1 if n_regions is None else int(n_regions)
    p = np.pad(lab, 1, mode='constant', constant_values=-1).astype(np.int64)
    total = np.zeros(r + 1, np.float64)
    inv_sqrt2 = 1.0 / np.sqrt(2.0)
    pairs = (
        (p[:, :-1], p[:, 1:], 1.0),  # horizontal lines
        (p[:-1, :], p[1:, :], 1.0),  # vertical lines
        (p[:-1, :-1], p[1:, 1:], inv_sqrt2),  # 45-degree lines
        (p[:-1, 1:], p[1:, :-1], inv_sqrt2),  # 135-degree lines
    )
    for a, b, spacing in pairs:
        diff = a != b
        cross = np.concatenate([a[diff], b[diff]]) + 1  # -1 (outside) -> bin 0
        total += spacing * np.bincount(cross, minlength=r + 1)[:r + 1]
    return (np.pi / 8.0) * total[1:]


def region_stats(labels: np.ndarray, n_regions: int | None = None) -> RegionStats:
    """Area, normalised centroid, perimeter and boundary pixel count of every region.

    Parameters
    ----------
    labels : (H, W) int
        Region ids 0..R-1.
    n_regions : int, optional
        R (defaults to ``labels.max() + 1``).

    Returns
    -------
    RegionStats
    """
    lab = np.asarray(labels)
    h, w = lab.shape
    r = int(lab.max()) + 1 if n_regions is None else int(n_regions)
    flat = lab.ravel()
    area = np.bincount(flat, minlength=r).astype(np.float64)
    ys, xs = np.divmod(np.arange(h * w), w)
    sa = np.maximum(area, 1.0)
    cx = np.bincount(flat, weights=(xs + 0.5) / w, minlength=r) / sa
    cy = np.bincount(flat, weights=(ys + 0.5) / h, minlength=r) / sa
    edge = np.zeros((h, w), bool)
    edge[0, :] = edge[-1, :] = edge[:, 0] = edge[:, -1] = True
    lb = np.bincount(lab[edge], minlength=r).astype(np.float64)
    return RegionStats(area=area, centroid=np.stack([cx, cy], axis=1),
                       perimeter=region_perimeters(lab, r), boundary_px=lb)


def roundness(area: np.ndarray, perimeter: np.ndarray) -> np.ndarray:
    """Region roundness rd = 4 pi A / L_c^2 (Eq. 5), clipped to [0, 1] (1 if L_c == 0)."""
    a = np.asarray(area, np.float64)
    per = np.asarray(perimeter, np.float64)
    rd = np.ones_like(a)
    ok = per > 0
    rd[ok] = 4.0 * np.pi * a[ok] / per[ok] ** 2
    return np.clip(rd, 0.0, 1.0)


def boundary_connectivity(boundary_px: np.ndarray, area: np.ndarray) -> np.ndarray:
    """Boundary connectivity BC = L_b / sqrt(A) (Eq. 7), L_b in boundary pixels."""
    return np.asarray(boundary_px, np.float64) / np.sqrt(np.maximum(area, 1.0))


def center_distance(centroid: np.ndarray) -> np.ndarray:
    """DC, distance of normalised centroids (x/W, y/H) to the image centre (0.5, 0.5)."""
    return np.hypot(centroid[:, 0] - 0.5, centroid[:, 1] - 0.5)


def background_distribution(stats: RegionStats, beta: float) -> np.ndarray:
    """Background distribution BD of every region (Eqs. 4-7), not normalised.

    ``omega_BD = 1 - exp(-(BC / delta_BC + DC / delta_DC))`` (Eq. 6) with delta_BC, delta_DC
    set to the maxima of BC and DC over the image's regions (1 if the maximum is 0), and
    ``BD = omega_BD * exp(-beta * rd)`` (Eq. 4).

    Parameters
    ----------
    stats : RegionStats
    beta : float

    Returns
    -------
    (R,) float64
    """
    bc = boundary_connectivity(stats.boundary_px, stats.area)
    dc = center_distance(stats.centroid)
    d_bc = float(bc.max()) if bc.size and bc.max() > 0 else 1.0
    d_dc = float(dc.max()) if dc.size and dc.max() > 0 else 1.0
    w_bd = 1.0 - np.exp(-(bc / d_bc + dc / d_dc))
    return w_bd * np.exp(-beta * roundness(stats.area, stats.perimeter))


# --------------------------------------------------------------------------------------------
# Colour delegation and primary saliency (Eqs. 1-3)
# --------------------------------------------------------------------------------------------


@dataclass
class ColorDelegation:
    """Delegated colours of all regions, flattened and grouped by region.

    Attributes
    ----------
    region : (K,) int
        Region of each delegated colour (non-decreasing).
    color : (K, 3) float64
        Mean RGB (in [0, 1]) of the region's pixels in the bin.
    freq : (K,) float64
        Occurrence frequency f of the bin in its region (count / region area).
    bin : (K,) int
        Histogram bin index ``(r * N + g) * N + b``.
    """

    region: np.ndarray
    color: np.ndarray
    freq: np.ndarray
    bin: np.ndarray


def color_delegation(rgb01: np.ndarray, labels: np.ndarray, n_bins: int, phi: float,
                     n_regions: int | None = None) -> ColorDelegation:
    """Colour delegation of every region (paper, 'Primary saliency measure').

    Each RGB channel is quantised to ``n_bins`` levels; per region the N^3-bin histogram is
    sorted in non-increasing order and the shortest prefix of bins whose counts cover at least
    ``phi`` of the region's area is kept; each kept bin is represented by the mean colour of the
    region's pixels falling in it, with its occurrence frequency in the region.

    Parameters
    ----------
    rgb01 : (H, W, 3) float
        RGB in [0, 1].
    labels : (H, W) int
        Region ids 0..R-1.
    n_bins : int
        N.
    phi : float
        Coverage fraction.
    n_regions : int, optional
        R.

    Returns
    -------
    ColorDelegation
    """
    lab = np.asarray(labels).ravel()
    r = int(lab.max()) + 1 if n_regions is None else int(n_regions)
    px = np.asarray(rgb01, np.float64).reshape(-1, 3)
    q = np.minimum((px * n_bins).astype(np.int64), n_bins - 1)
    nb3 = n_bins ** 3
    b = (q[:, 0] * n_bins + q[:, 1]) * n_bins + q[:, 2]
    key = lab.astype(np.int64) * nb3 + b
    cnt = np.bincount(key, minlength=r * nb3).reshape(r, nb3)
    order = np.argsort(-cnt, axis=1, kind='stable')
    sc = np.take_along_axis(cnt, order, axis=1)
    before = np.cumsum(sc, axis=1) - sc
    area = cnt.sum(axis=1)
    keep = (before < phi * area[:, None] - 1e-9) & (sc > 0)
    reg, pos = np.nonzero(keep)
    bins = order[reg, pos]
    k_cnt = sc[reg, pos].astype(np.float64)
    # Mean colour of the pixels of each (region, bin) pair.
    keys = reg.astype(np.int64) * nb3 + bins
    sums = np.stack([np.bincount(key, weights=px[:, ch], minlength=r * nb3)[keys]
                     for ch in range(3)], axis=1)
    color = sums / k_cnt[:, None]
    freq = k_cnt / np.maximum(area[reg], 1)
    return ColorDelegation(region=reg, color=color, freq=freq, bin=bins)


def color_distance_matrix(deleg: ColorDelegation, n_regions: int) -> np.ndarray:
    """Region colour distance D_c(i, j) of Eq. (2) for all region pairs.

    ``D_c(i, j) = sum_p sum_q f(c_i^p) f(c_j^q) ||c_i^p - c_j^q||`` (Euclidean RGB in [0, 1]).

    Returns
    -------
    (R, R) float64
        Symmetric, zero diagonal not enforced (the diagonal is unused by Eq. 1).
    """
    c, f, reg = deleg.color, deleg.freq, deleg.region
    out = np.zeros((n_regions, n_regions), np.float64)
    if len(reg) == 0:
        return out
    new = np.r_[True, reg[1:] != reg[:-1]]
    starts = np.flatnonzero(new)
    group = np.cumsum(new) - 1  # region group of each delegated colour
    part = np.zeros((len(starts), len(starts)), np.float64)
    # Rows in chunks: memory O(chunk * K) instead of the (K, K, 3) difference array (K = all
    # delegated colours; a textured 160x120 frame has K ~ 11000, i.e. 3 GB and 40 s).
    chunk = 512
    for a in range(0, len(c), chunk):
        b = min(len(c), a + chunk)
        wd = cdist(c[a:b], c) * f[a:b, None] * f[None, :]
        np.add.at(part, group[a:b], np.add.reduceat(wd, starts, axis=1))
    out[np.ix_(reg[starts], reg[starts])] = part
    return out


def primary_saliency(dc: np.ndarray, area_ratio: np.ndarray, centroid: np.ndarray,
                     alpha: float) -> np.ndarray:
    """Primary saliency RS of every region (Eqs. 1 and 3), not normalised.

    ``RS(r_i) = sum_{j != i} AR(r_j) exp(-alpha D_s(r_i, r_j)) D_c(i, j)``.

    Parameters
    ----------
    dc : (R, R) float
        D_c from :func:`color_distance_matrix`.
    area_ratio : (R,) float
        AR(r_j), region area / image area.
    centroid : (R, 2) float
        Centroids in normalised coordinates (x/W, y/H); D_s is their Euclidean distance.
    alpha : float

    Returns
    -------
    (R,) float64
    """
    d = centroid[:, None, :] - centroid[None, :, :]
    ds = np.sqrt((d ** 2).sum(axis=2))
    w = area_ratio[None, :] * np.exp(-alpha * ds)
    np.fill_diagonal(w, 0.0)
    return (w * dc).sum(axis=1)


def _minmax(x: np.ndarray) -> np.ndarray:
    x = np.asarray(x, np.float64)
    if x.size == 0:
        return x
    lo, hi = float(x.min()), float(x.max())
    if hi - lo <= 1e-12:
        return np.zeros_like(x)
    return (x - lo) / (hi - lo)


# --------------------------------------------------------------------------------------------
# Full model
# --------------------------------------------------------------------------------------------


def compute_saliency(bgr: np.ndarray, depth: np.ndarray | None,
                     cfg: BdConfig | None = None) -> BdResult:
    """Salient regions and attention order of an RGB-D frame (Eqs. 1-8).

    Parameters
    ----------
    bgr : (H, W, 3) uint8
        Colour image, BGR.
    depth : (H, W) float or None
        Depth in metres or any positive depth-like unit; NaN / inf / <= 0 invalid. None
        (or all invalid) gives colour-only segmentation, as in the paper's ECSSD experiment.
    cfg : BdConfig, optional
        Parameters (paper defaults).

    Returns
    -------
    BdResult
        Full-resolution saliency in [0, 1], labels, region scores, attention order.
    """
    cfg = BdConfig() if cfg is None else cfg
    bgr = np.asarray(bgr)
    if bgr.ndim != 3 or bgr.shape[2] != 3 or bgr.dtype != np.uint8:
        raise ValueError(f'bgr must be (H, W, 3) uint8, got {bgr.shape} {bgr.dtype}')
    h, w = bgr.shape[:2]
    if depth is not None and np.shape(depth) != (h, w):
        raise ValueError(f'depth shape {np.shape(depth)} != image shape {(h, w)}')
    wh, ww = _work_size(h, w, cfg)
    if (wh, ww) != (h, w):
        small = cv2.resize(bgr, (ww, wh), interpolation=cv2.INTER_AREA)
        sdepth = None if depth is None else cv2.resize(
            np.asarray(depth, np.float32), (ww, wh), interpolation=cv2.INTER_NEAREST)
    else:
        small = bgr
        sdepth = None if depth is None else np.asarray(depth, np.float32)

    labels = segment_rgbd(small, sdepth, cfg)
    r = int(labels.max()) + 1
    st = region_stats(labels, r)
    rs = np.zeros(r)
    bd = np.zeros(r)
    if cfg.use_rs:
        rgb01 = small[..., ::-1].astype(np.float64) / 255.0
        deleg = color_delegation(rgb01, labels, cfg.n_bins, cfg.phi, r)
        dcm = color_distance_matrix(deleg, r)
        rs = _minmax(primary_saliency(dcm, st.area / float(labels.size), st.centroid,
                                      cfg.alpha))
    if cfg.use_bd:
        bd = _minmax(background_distribution(st, cfg.beta))
    if cfg.use_rs and cfg.use_bd:
        score = rs * np.exp(-cfg.gamma * bd)
    elif cfg.use_rs:
        score = rs
    else:
        score = np.exp(-cfg.gamma * bd)
    score = _minmax(score).astype(np.float32)

    # Nearest-neighbour upsampling: full-resolution row i / column j shows working row rows[i]
    # / column cols[j] (monotone maps, identity without downsampling).
    rows = np.minimum(((np.arange(h) + 0.5) * wh / h).astype(np.intp), wh - 1)
    cols = np.minimum(((np.arange(w) + 0.5) * ww / w).astype(np.intp), ww - 1)
    if (wh, ww) != (h, w):
        labels_full = labels[rows[:, None], cols[None, :]]
    else:
        labels_full = labels
    labels_full = np.ascontiguousarray(labels_full, dtype=np.int32)
    sal = score[labels_full]
    attention = _attention(labels, rows, cols, score, cfg)
    return BdResult(saliency=sal, labels=labels_full, region_scores=score, attention=attention,
                    rs=rs.astype(np.float32), bd=bd.astype(np.float32))


def _attention(labels: np.ndarray, rows: np.ndarray, cols: np.ndarray, score: np.ndarray,
               cfg: BdConfig) -> list[Focus]:
    """Attention-shift sequence: regions passing size/saliency gates, descending saliency.

    Statistics are exact for the full-resolution (nearest-upsampled) labels but computed on the
    working-resolution ``labels``: working pixel (y, x) covers ``nr[y] * nc[x]`` full pixels.
    """
    wh, ww = labels.shape
    h, w = rows.size, cols.size
    r = score.size
    nr = np.bincount(rows, minlength=wh).astype(np.float64)
    nc = np.bincount(cols, minlength=ww).astype(np.float64)
    sr = np.bincount(rows, weights=np.arange(h, dtype=np.float64), minlength=wh)
    sc = np.bincount(cols, weights=np.arange(w, dtype=np.float64), minlength=ww)
    flat = labels.ravel()
    area = np.bincount(flat, weights=np.outer(nr, nc).ravel(), minlength=r)
    min_area = max(1.0, cfg.min_region_area_frac * h * w)
    cand = np.flatnonzero((area >= min_area - 0.5) & (score >= cfg.min_saliency))
    if cand.size == 0 or cfg.max_foci == 0:
        return []
    cand = cand[np.argsort(-score[cand], kind='stable')][:cfg.max_foci]
    sa = np.maximum(area, 1.0)
    cx = np.bincount(flat, weights=np.outer(nr, sc).ravel(), minlength=r) / sa
    cy = np.bincount(flat, weights=np.outer(sr, nc).ravel(), minlength=r) / sa
    # First / last full-resolution row and column of every working row / column.
    r_first = np.searchsorted(rows, np.arange(wh), side='left')
    r_last = np.searchsorted(rows, np.arange(wh), side='right') - 1
    c_first = np.searchsorted(cols, np.arange(ww), side='left')
    c_last = np.searchsorted(cols, np.arange(ww), side='right') - 1
    boxes = ndi.find_objects(labels + 1, max_label=r)
    foci = []
    for rank, lbl in enumerate(cand, start=1):
        sl = boxes[lbl]
        assert sl is not None
        y0, y1 = int(r_first[sl[0].start]), int(r_last[sl[0].stop - 1])
        x0, x1 = int(c_first[sl[1].start]), int(c_last[sl[1].stop - 1])
        foci.append(Focus(rank=rank, label=int(lbl),
                          centroid_xy=(float(cx[lbl]), float(cy[lbl])),
                          score=float(score[lbl]), area_px=int(round(area[lbl])),
                          bbox_xywh=(x0, y0, x1 - x0 + 1, y1 - y0 + 1)))
    return foci
