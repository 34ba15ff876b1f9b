"""Salient regions and attention order of RGB-D images by background distribution (PLOS ONE 2017).

The one place to import the model from: :func:`compute_saliency` runs the salient region
detection model of "A salient region detection model combining background distribution measure
for indoor robots" (equation numbers are the paper's) on a frame, the segmentation
(:mod:`~sdp_ros.algorithms.bd_segmentation`), primary saliency RS from colour delegation
(:mod:`~sdp_ros.algorithms.bd_color`, Eqs. 1-3), background distribution BD
(:mod:`~sdp_ros.algorithms.bd_regions`, Eqs. 4-7) and, in the default ``'rgbd'`` model, the
depth foreground and refinement (:mod:`~sdp_ros.algorithms.bd_depth`), and combines them here:
``Sal = RS exp(-gamma BD)`` (Eq. 8, min-max normalised over the regions) and the attention-shift
order (regions passing size and saliency gates, in descending saliency). This module re-exports
the parts' public names and :class:`~sdp_ros.algorithms.bd_config.BdConfig`, so that users and
tests need one import. Where the paper is silent and what the measurements chose:
``docs/results/saliency.md``. Pure: no rclpy, no message types.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np
from scipy import ndimage as ndi

from sdp_ros.algorithms.bd_color import (
    ColorDelegation,
    color_delegation,
    color_distance_matrix,
    primary_saliency,
)
from sdp_ros.algorithms.bd_config import MODELS, PRE_TUNING_SEGMENTATION, VARIANTS, BdConfig
from sdp_ros.algorithms.bd_depth import (
    MAX_FOREGROUND_SHARE,
    depth_foreground,
    depth_trust,
    far_plateau,
    guided_filter,
    inverse_depth,
    refine_map,
    region_depth_foreground,
    region_means,
    without_far_plateau,
)
from sdp_ros.algorithms.bd_regions import (
    RegionStats,
    background_distribution,
    boundary_connectivity,
    center_distance,
    region_perimeters,
    region_stats,
    roundness,
)
from sdp_ros.algorithms.bd_segmentation import (
    fill_depth_holes,
    normalise_depth,
    segment_rgbd,
    work_size,
)

__all__ = [
    'MAX_FOREGROUND_SHARE',
    'MODELS',
    'PRE_TUNING_SEGMENTATION',
    'VARIANTS',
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
    'depth_trust',
    'far_plateau',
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
    'without_far_plateau',
    'work_size',
]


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
        with valid depth; all zeros when :func:`depth_trust` rejected the frame's depth); None
        when the depth foreground is off or there is no valid depth.
    """

    saliency: np.ndarray
    labels: np.ndarray
    region_scores: np.ndarray
    attention: list[Focus] = field(default_factory=list)
    rs: np.ndarray | None = None
    bd: np.ndarray | None = None
    fg: np.ndarray | None = None
    fg_conf: np.ndarray | None = None


def _minmax(x: np.ndarray) -> np.ndarray:
    x = np.asarray(x, np.float64)
    if x.size == 0:
        return x
    lo, hi = float(x.min()), float(x.max())
    if hi - lo <= 1e-12:
        return np.zeros_like(x)
    return (x - lo) / (hi - lo)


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
    wh, ww = work_size(h, w, cfg)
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
    # Areas are exact pixel counts; the relative tolerance only absorbs the rounding of
    # frac * h * w (a region of exactly that many pixels enters, one pixel less does not).
    cand = np.flatnonzero((area >= min_area * (1.0 - 1e-9)) & (score >= cfg.min_saliency))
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
