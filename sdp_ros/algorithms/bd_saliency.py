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

Two models (:attr:`BdConfig.model`):

``'paper'``
    Eqs. 1-8 literally: depth only assists the segmentation, the map is constant per region.
    :meth:`BdConfig.paper` gives it with the parameters this package used before they were
    chosen on real data (working width 160 px, k = 150, min size 20, depth weight 1).
``'rgbd'`` (default)
    The paper's model plus three measured departures, each a parameter whose neutral value
    turns it off (values, and the measurements that chose them, in ``config/saliency.yaml`` and
    ``docs/results/saliency.md``). On real Kinect / 8-bit depth the paper's way of using depth
    (an extra channel of the segmentation graph) *hurts*: 8-bit or noisy depth cuts floors and
    tables into bands. Depth is a strong cue for a different question, "does this region stand
    out of the surface behind it?", which colour contrast cannot answer for textured or
    grey objects:

    * **Depth foreground** DF (:func:`depth_foreground`): how much nearer each pixel is than the
      local background surface, from a morphological opening of the inverse depth (planes are
      linear in inverse depth, so floors, tables and walls are kept by the opening and
      everything that protrudes from them, up to the structuring element's size, is not).
      Region DF is the confidence-weighted mean over the region; the confidence of a region is
      its share of valid depth, so regions without depth (holes, out of range) keep the colour
      model. The primary term becomes ``P = (1 - w c) RS + w c DF`` (``fg_weight`` w,
      ``c`` the confidence), and ``fg_bd_gate`` lowers BD of depth-foreground regions
      (``BD (1 - g c DF)``), so an object cut by the image border is not suppressed as
      background when depth says it protrudes.
    * **Edge-aware refinement** (``refine_radius_frac`` > 0): the region map is filtered with a
      guided filter (He et al. 2010) on the grey image, so that it follows image edges and is
      not constant per region.

Implementation choices where the paper is silent (parameters in :class:`BdConfig`):

* **Segmentation graph.** The paper cites [21, 30] but gives no edge formula. We use
  Felzenszwalb's 8-connected grid graph whose edge weight is the Euclidean distance in the joint
  space ``(R, G, B, w_d * d_n)`` with colour in [0, 1] and ``d_n`` the depth normalised to [0, 1],
  i.e. ``w(p, q) = sqrt(||c_p - c_q||^2 + (w_d * (d_n(p) - d_n(q)))^2)``; it is run by
  :func:`skimage.segmentation.felzenszwalb` on the stacked 4-channel image (which builds exactly
  this graph, after Gaussian smoothing with ``sigma``), at a reduced *working resolution*; labels
  are upsampled to full resolution with nearest neighbour. ``seg_k`` is Felzenszwalb's ``k`` in
  8-bit colour units (skimage's ``scale`` on [0, 1] data). ``depth_weight`` 0 segments by colour
  only (the paper's ECSSD setting).
* **Depth units.** Depth may be metres, millimetres or any positive 'depth-like' unit
  (e.g. 8-bit relative depth). Non-finite and non-positive values are invalid. For the
  segmentation, valid depth is normalised robustly to [0, 1] with its 1st and 99th percentiles
  (clipped), so the result is invariant to the unit (and, up to the clipping, to the near/far
  orientation of a depth-like value). The depth foreground uses the inverse depth and relative
  differences, so it is invariant to the unit (not to the orientation: smaller = nearer).
* **Depth holes** (invalid pixels) take the value of the nearest valid pixel
  (:func:`fill_depth_holes`), so the depth term contributes zero edge weight across the hole
  border and inside the hole (except on seams between different nearest sources) and hole
  pixels are segmented by colour. If no depth is valid (or ``depth`` is None) the segmentation
  is colour-only, as in the paper's ECSSD experiment, and the depth foreground is off.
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
  normalised primary term (RS, or P in the ``'rgbd'`` model), ``bd_only`` uses
  ``exp(-gamma * BD)`` of Eqs. 4-7 (without the depth gate of the combination).
* **Speed.** Everything but the refinement runs at the working resolution (default 160 px
  wide), so the cost hardly depends on the input size (figures: ``docs/results/benchmark.md``).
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
    'PAPER_DEFAULTS',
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
    'RegionTerms',
    'combine_terms',
    'compute_saliency',
    'depth_foreground',
    'fill_depth_holes',
    'guided_filter',
    'inverse_depth',
    'normalise_depth',
    'primary_saliency',
    'refine_map',
    'region_depth_foreground',
    'region_means',
    'region_perimeters',
    'region_stats',
    'region_terms',
    'roundness',
    'saliency_map',
    'segment_rgbd',
]

_VARIANTS = ('full', 'rs_only', 'bd_only')
_MODELS = ('rgbd', 'paper')

#: Values of the shared fields in the paper model as this package ran it before the defaults
#: were chosen on real data (:meth:`BdConfig.paper`).
PAPER_DEFAULTS: dict[str, float | int] = {
    'seg_k': 150.0, 'seg_min_size': 20, 'depth_weight': 1.0, 'depth_sigma': 0.0,
    'work_width': 160,
}


@dataclass(frozen=True)
class BdConfig:
    """Parameters of the background-distribution saliency model.

    Defaults: the paper's values for N, phi, alpha, beta, gamma; the others were chosen on the
    real dev sets (``config/saliency.yaml`` names the measurement of each).

    Attributes
    ----------
    model : {'rgbd', 'paper'}
        ``'paper'``: Eqs. 1-8 only (the ``fg_*`` and ``refine_*`` fields are ignored);
        ``'rgbd'``: with the depth foreground and the refinement (module docstring).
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
        w_d, weight of the normalised depth relative to colour in the segmentation's edge weight
        (a full-range depth step equals ``w_d`` times the distance black-to-one-channel-white);
        0 segments by colour only.
    depth_sigma : float
        Extra Gaussian smoothing of the (hole-filled, normalised) depth channel of the
        segmentation, working pixels, before the segmentation's own ``seg_sigma``. 0 disables.
    work_width : int
        Width of the working resolution (height follows the aspect ratio); images not wider
        than this are processed at full resolution.
    fg_weight : float
        w in [0, 1], weight of the depth foreground DF in the primary term
        ``P = (1 - w c) RS + w c DF``; 0 disables the depth foreground.
    fg_radius_frac : float
        Radius of the disc structuring element of the depth foreground's opening, as a fraction
        of the working height: roughly the half-size of the largest object that still counts as
        protruding.
    fg_tau : float
        Relative nearness at which DF saturates: DF = 1 where the point is nearer than the local
        background surface by at least this fraction of its distance.
    fg_sigma : float
        Gaussian smoothing of the inverse depth before the opening, working pixels (removes
        the steps of quantised depth). 0 disables.
    fg_min_valid : float
        Share of valid full-resolution pixels a working pixel needs for its depth to count
        (below it the pixel is a hole: filled, and with confidence 0).
    fg_line_factor : float
        Half-length, in disc radii, of the horizontal segment whose opening also bounds the
        background (:func:`depth_foreground`; keeps table edges from protruding); 0 = disc
        only.
    fg_bd_gate : float
        g in [0, 1]: the background distribution of a region becomes ``BD (1 - g c DF)``.
    refine_radius_frac : float
        Radius of the guided filter refining the map, as a fraction of the image height
        (0 = off: the map is constant per region, as in the paper).
    refine_eps : float
        Regularisation of the guided filter (grey levels in [0, 1], squared); larger is smoother.
    min_region_area_frac : float
        Minimum region area, as a fraction of the image, to enter the attention order.
    min_saliency : float
        Minimum normalised region saliency in [0, 1] to enter the attention order.
    max_foci : int
        Maximum number of attention foci reported.
    use_rs, use_bd : bool
        Ablation switches: ``rs_only`` (use_bd=False), ``bd_only`` (use_rs=False), ``full``.
    """

    model: str = 'rgbd'
    n_bins: int = 8
    phi: float = 0.75
    alpha: float = 3.0
    beta: float = 1.5
    gamma: float = 2.5
    seg_k: float = 100.0
    seg_sigma: float = 0.5
    seg_min_size: int = 40
    depth_weight: float = 0.0
    depth_sigma: float = 0.0
    work_width: int = 160
    fg_weight: float = 0.9
    fg_radius_frac: float = 0.2
    fg_tau: float = 0.015
    fg_sigma: float = 1.0
    fg_min_valid: float = 0.25
    fg_line_factor: float = 2.0
    fg_bd_gate: float = 0.5
    refine_radius_frac: float = 0.0
    refine_eps: float = 0.001
    min_region_area_frac: float = 0.003
    min_saliency: float = 0.3
    max_foci: int = 10
    use_rs: bool = True
    use_bd: bool = True

    def __post_init__(self) -> None:
        if self.model not in _MODELS:
            raise ValueError(f'model must be one of {_MODELS}, got {self.model!r}')
        for name in ('phi', 'alpha', 'beta', 'gamma', 'seg_k', 'seg_sigma', 'depth_weight',
                     'depth_sigma', 'fg_weight', 'fg_radius_frac', 'fg_tau', 'fg_sigma',
                     'fg_min_valid', 'fg_line_factor', 'fg_bd_gate', 'refine_radius_frac',
                     'refine_eps',
                     'min_region_area_frac', 'min_saliency'):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f'{name} must be finite, got {getattr(self, name)}')
        if not 2 <= self.n_bins <= 64:
            raise ValueError(f'n_bins must be in [2, 64], got {self.n_bins}')
        if not 0.0 < self.phi <= 1.0:
            raise ValueError(f'phi must be in (0, 1], got {self.phi}')
        for name in ('alpha', 'beta', 'gamma', 'seg_sigma', 'depth_weight', 'depth_sigma',
                     'fg_sigma', 'fg_line_factor', 'refine_radius_frac'):
            if getattr(self, name) < 0.0:
                raise ValueError(f'{name} must be >= 0, got {getattr(self, name)}')
        for name in ('fg_weight', 'fg_bd_gate', 'fg_min_valid'):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f'{name} must be in [0, 1], got {getattr(self, name)}')
        for name in ('fg_radius_frac', 'fg_tau', 'refine_eps'):
            if getattr(self, name) <= 0.0:
                raise ValueError(f'{name} must be > 0, got {getattr(self, name)}')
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

    @property
    def uses_depth_foreground(self) -> bool:
        """Whether the depth foreground enters the model (``'rgbd'`` with a non-zero weight)."""
        return self.model == 'rgbd' and (self.fg_weight > 0.0 or self.fg_bd_gate > 0.0)

    @property
    def refines(self) -> bool:
        """Whether the map is refined by the guided filter."""
        return self.model == 'rgbd' and self.refine_radius_frac > 0.0

    @classmethod
    def variant(cls, name: str, **kwargs: object) -> BdConfig:
        """Config of an ablation: ``'full'``, ``'rs_only'`` or ``'bd_only'``."""
        if name not in _VARIANTS:
            raise ValueError(f'unknown variant {name!r}, expected one of {_VARIANTS}')
        return cls(use_rs=name != 'bd_only', use_bd=name != 'rs_only', **kwargs)  # type: ignore[arg-type]

    @classmethod
    def paper(cls, variant: str = 'full', **kwargs: object) -> BdConfig:
        """The paper's model (Eqs. 1-8) with the parameters of :data:`PAPER_DEFAULTS`."""
        return cls.variant(variant, **{'model': 'paper', **PAPER_DEFAULTS, **kwargs})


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
        Min-max normalised primary saliency (RS, Eqs. 1-3) and background distribution (BD,
        Eqs. 4-7, before the depth gate) of each region (zeros for a term switched off by the
        ablation).
    fg, fg_conf : (R,) float32 or None
        Depth foreground DF of each region in [0, 1] and its confidence (share of the region
        with valid depth); None when the depth foreground is off or there is no valid depth.
    """

    saliency: np.ndarray
    labels: np.ndarray
    region_scores: np.ndarray
    attention: list[Focus] = field(default_factory=list)
    rs: np.ndarray | None = None
    bd: np.ndarray | None = None
    fg: np.ndarray | None = None
    fg_conf: np.ndarray | None = None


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
    # consecutive ids 0..R-1 (a lookup table over the used ids: O(n), no sort)
    flat = np.asarray(lab, np.int64).ravel()
    used = np.bincount(flat) > 0
    lut = (np.cumsum(used) - 1).astype(np.int32)
    return lut[flat].reshape(lab.shape)


# --------------------------------------------------------------------------------------------
# Depth foreground and map refinement (departures of the 'rgbd' model)
# --------------------------------------------------------------------------------------------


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


@dataclass
class RegionTerms:
    """The per-region terms of one frame, before they are combined (:func:`region_terms`).

    Attributes
    ----------
    labels : (h, w) int32
        Regions at the working resolution, ids 0..R-1.
    rows, cols : (H,), (W,) intp
        Working row / column shown by each full-resolution row / column (nearest).
    stats : RegionStats
        Region geometry at the working resolution.
    rs, bd : (R,) float64
        Min-max normalised RS (Eqs. 1-3) and BD (Eqs. 4-7); zeros when not computed.
    fg, fg_conf : (R,) float64 or None
        Region depth foreground and its confidence (None when off or without valid depth).
    """

    labels: np.ndarray
    rows: np.ndarray
    cols: np.ndarray
    stats: RegionStats
    rs: np.ndarray
    bd: np.ndarray
    fg: np.ndarray | None = None
    fg_conf: np.ndarray | None = None

    @property
    def n_regions(self) -> int:
        return int(self.rs.size)

    def full_labels(self) -> np.ndarray:
        """(H, W) int32 region ids at full resolution (nearest-neighbour upsampling)."""
        if (self.rows.size, self.cols.size) == self.labels.shape:
            return np.ascontiguousarray(self.labels, dtype=np.int32)
        return np.ascontiguousarray(self.labels[self.rows[:, None], self.cols[None, :]],
                                    dtype=np.int32)


def _check_inputs(bgr: np.ndarray, depth: np.ndarray | None) -> np.ndarray:
    bgr = np.asarray(bgr)
    if bgr.ndim != 3 or bgr.shape[2] != 3 or bgr.dtype != np.uint8:
        raise ValueError(f'bgr must be (H, W, 3) uint8, got {bgr.shape} {bgr.dtype}')
    if depth is not None and np.shape(depth) != bgr.shape[:2]:
        raise ValueError(f'depth shape {np.shape(depth)} != image shape {bgr.shape[:2]}')
    return bgr


def region_terms(bgr: np.ndarray, depth: np.ndarray | None, cfg: BdConfig,
                 depth_foreground_terms: bool = True) -> RegionTerms:
    """Segmentation, RS, BD and (``'rgbd'`` model) the region depth foreground of a frame.

    RS is computed when ``cfg.use_rs``, BD when ``cfg.use_bd``; the depth foreground when
    ``cfg.uses_depth_foreground`` and ``depth_foreground_terms`` (see :func:`compute_saliency`
    for the inputs). :func:`region_depth_foreground` and :func:`combine_terms` take it from
    here.
    """
    bgr = _check_inputs(bgr, depth)
    h, w = bgr.shape[:2]
    wh, ww = _work_size(h, w, cfg)
    resized = (wh, ww) != (h, w)
    small = cv2.resize(bgr, (ww, wh), interpolation=cv2.INTER_AREA) if resized else bgr
    seg_depth: np.ndarray | None = None
    if depth is not None and cfg.depth_weight > 0:
        seg_depth = np.asarray(depth, np.float32)
        if resized:
            seg_depth = cv2.resize(seg_depth, (ww, wh), interpolation=cv2.INTER_NEAREST)
    labels = segment_rgbd(small, seg_depth, cfg)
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
    # Full-resolution row i / column j shows working row rows[i] / column cols[j] (monotone
    # maps, identity without downsampling).
    rows = np.minimum(((np.arange(h) + 0.5) * wh / h).astype(np.intp), wh - 1)
    cols = np.minimum(((np.arange(w) + 0.5) * ww / w).astype(np.intp), ww - 1)
    terms = RegionTerms(labels=labels, rows=rows, cols=cols, stats=st, rs=rs, bd=bd)
    if depth is not None and cfg.uses_depth_foreground and depth_foreground_terms:
        terms.fg, terms.fg_conf = region_depth_foreground(depth, labels, cfg)
    return terms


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
        ``inverse_depth(depth, labels.shape)`` if already computed.

    Returns
    -------
    fg, conf : (R,) float64, or (None, None) when no pixel has valid depth
        Confidence-weighted mean of :func:`depth_foreground` over each region, and the
        region's mean confidence (its share of valid depth).
    """
    wh = labels.shape[0]
    u, vfrac = inverse_depth(depth, labels.shape) if inv is None else inv
    df_px, conf_px = depth_foreground(u, vfrac, int(round(cfg.fg_radius_frac * wh)),
                                      cfg.fg_tau, cfg.fg_sigma, cfg.fg_min_valid,
                                      cfg.fg_line_factor)
    if not conf_px.any():
        return None, None
    return region_means(labels, df_px, conf_px, int(labels.max()) + 1)


def combine_terms(terms: RegionTerms, cfg: BdConfig) -> np.ndarray:
    """Region saliency in [0, 1]: Eq. 8 (or the ablation's term) on the model's terms.

    ``'paper'``: ``minmax(RS exp(-gamma BD))``. ``'rgbd'`` with a depth foreground:
    ``minmax(P exp(-gamma BD'))`` with ``P = (1 - w c) RS + w c DF`` and
    ``BD' = BD (1 - g c DF)`` (w = ``fg_weight``, g = ``fg_bd_gate``, c the confidence).
    The ablations keep one term each: ``rs_only`` the primary term P, ``bd_only`` the
    background distribution of Eqs. 4-7, ``exp(-gamma BD)`` (the gate, which brings DF into
    the BD factor, is part of the combination).

    Returns
    -------
    (R,) float32
    """
    primary, bd = terms.rs, terms.bd
    if cfg.uses_depth_foreground and terms.fg is not None and terms.fg_conf is not None:
        wc = cfg.fg_weight * terms.fg_conf
        primary = (1.0 - wc) * terms.rs + wc * terms.fg
        if cfg.use_rs:
            bd = terms.bd * (1.0 - cfg.fg_bd_gate * terms.fg_conf * terms.fg)
    if cfg.use_rs and cfg.use_bd:
        score = primary * np.exp(-cfg.gamma * bd)
    elif cfg.use_rs:
        score = primary
    else:
        score = np.exp(-cfg.gamma * bd)
    return _minmax(score).astype(np.float32)


def saliency_map(bgr: np.ndarray, labels_full: np.ndarray, score: np.ndarray,
                 cfg: BdConfig) -> np.ndarray:
    """Full-resolution map: region scores, refined by :func:`refine_map` if ``cfg.refines``."""
    sal = np.asarray(score, np.float32)[labels_full]
    if cfg.refines:
        sal = refine_map(bgr, sal, cfg.refine_radius_frac, cfg.refine_eps)
    return sal


def compute_saliency(bgr: np.ndarray, depth: np.ndarray | None,
                     cfg: BdConfig | None = None) -> BdResult:
    """Salient regions and attention order of an RGB-D frame (Eqs. 1-8; ``'rgbd'`` model).

    Parameters
    ----------
    bgr : (H, W, 3) uint8
        Colour image, BGR.
    depth : (H, W) float or None
        Depth in metres or any positive depth-like unit (smaller = nearer); NaN / inf / <= 0
        invalid. None (or all invalid) gives colour-only segmentation, as in the paper's ECSSD
        experiment, and no depth foreground.
    cfg : BdConfig, optional
        Parameters (defaults: :class:`BdConfig`).

    Returns
    -------
    BdResult
        Full-resolution saliency in [0, 1], labels, region scores, attention order.
    """
    cfg = BdConfig() if cfg is None else cfg
    terms = region_terms(bgr, depth, cfg)
    score = combine_terms(terms, cfg)
    labels_full = terms.full_labels()
    sal = saliency_map(np.asarray(bgr), labels_full, score, cfg)
    attention = _attention(terms.labels, terms.rows, terms.cols, score, cfg)

    def f32(x: np.ndarray | None) -> np.ndarray | None:
        return None if x is None else x.astype(np.float32)

    return BdResult(saliency=sal, labels=labels_full, region_scores=score, attention=attention,
                    rs=f32(terms.rs), bd=f32(terms.bd), fg=f32(terms.fg),
                    fg_conf=f32(terms.fg_conf))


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
