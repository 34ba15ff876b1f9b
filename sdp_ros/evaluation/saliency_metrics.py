"""Salient-object detection metrics: PR curve, adaptive-threshold F-measure, MAE.

Pure module (no rclpy). Follows the evaluation of the background-distribution paper
(PLOS ONE 2017, Eqs. 9-13), itself after Achanta et al. 2009 and Cheng et al. 2011:

* PR curve (Eqs. 9-10): the saliency map, scaled to 0..255 (``round(255 * S)``), is binarised
  with every fixed threshold ``t = 0..255`` as ``M = S255 >= t``; precision and recall per
  threshold. ``t = 0`` keeps every pixel (recall 1, precision = salient fraction).
* Adaptive threshold (Eq. 11): ``T_a = 2 * mean(S)``, clipped to ``max(S)`` so that the mask is
  never empty for a non-constant map; ``M = S >= T_a``.
* F-measure (Eq. 12) with ``zeta^2 = 0.3``.
* MAE (Eq. 13) between the map in [0, 1] and the binary ground truth.

Conventions for degenerate cases: precision is 0 when ``M`` is empty, recall is 0 when the
ground truth is empty, F is 0 when precision + recall is 0.

Dataset averaging (:func:`evaluate_dataset`): PR curves, precision, recall and MAE are averaged
over images; the dataset F-measure ``f_adaptive`` is computed from the mean adaptive precision and
recall (as Achanta 2009 / Cheng 2011 report it); the mean of per-image F is also returned as
``f_adaptive_per_image``.
"""
from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = [
    'ZETA2',
    'ImageScores',
    'adaptive_threshold',
    'adaptive_prf',
    'binarize_gt',
    'evaluate_dataset',
    'evaluate_image',
    'evaluate_regions',
    'f_measure',
    'mae',
    'pr_curve',
]

ZETA2 = 0.3


def binarize_gt(gt: np.ndarray) -> np.ndarray:
    """Binary ground truth: bool as is; uint8 ``> 127``; float ``> 0.5``."""
    g = np.asarray(gt)
    if g.dtype == bool:
        return g
    if np.issubdtype(g.dtype, np.integer):
        return g > 127
    return g > 0.5


def _check(sal: np.ndarray, gt: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    s = np.asarray(sal, np.float64)
    g = binarize_gt(gt)
    if s.shape != g.shape:
        raise ValueError(f'saliency shape {s.shape} != ground truth shape {g.shape}')
    if s.size == 0:
        raise ValueError('empty saliency map')
    if not np.isfinite(s).all():
        raise ValueError('saliency map has non-finite values')
    return np.clip(s, 0.0, 1.0), g


def _pr(mask: np.ndarray, g: np.ndarray) -> tuple[float, float]:
    tp = float(np.count_nonzero(mask & g))
    npos = float(np.count_nonzero(mask))
    ngt = float(np.count_nonzero(g))
    return (tp / npos if npos > 0 else 0.0), (tp / ngt if ngt > 0 else 0.0)


def f_measure(precision: float | np.ndarray, recall: float | np.ndarray,
              zeta2: float = ZETA2) -> np.ndarray:
    """F-measure (Eq. 12), ``(1 + z2) P R / (z2 P + R)``, 0 where the denominator is 0."""
    p = np.asarray(precision, np.float64)
    r = np.asarray(recall, np.float64)
    den = zeta2 * p + r
    return np.where(den > 0, (1.0 + zeta2) * p * r / np.where(den > 0, den, 1.0), 0.0)


def pr_curve(sal: np.ndarray, gt: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Precision and recall at the fixed thresholds 0..255 (Eqs. 9-10).

    Parameters
    ----------
    sal : (H, W) float
        Saliency map in [0, 1] (clipped).
    gt : (H, W) bool or uint8 or float
        Ground truth (see :func:`binarize_gt`).

    Returns
    -------
    precision, recall : (256,) float64
        Index t is the threshold ``S255 >= t``.
    """
    s, g = _check(sal, gt)
    return _level_pr(s.ravel(), None, g.ravel())


def _level_pr(values: np.ndarray, counts: np.ndarray | None,
              positives: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """PR curve of values in [0, 1] with pixel counts (None: 1 each) and salient counts."""
    s255 = np.rint(values * 255.0).astype(np.int64)
    # Histograms of positives / all pixels per level; cumulative from the top gives >= t.
    h_all = np.bincount(s255, weights=counts, minlength=256)
    h_pos = np.bincount(s255, weights=positives.astype(np.float64), minlength=256)
    n_sel = np.cumsum(h_all[::-1])[::-1].astype(np.float64)
    tp = np.cumsum(h_pos[::-1])[::-1].astype(np.float64)
    ngt = float(positives.sum())
    prec = np.where(n_sel > 0, tp / np.maximum(n_sel, 1.0), 0.0)
    rec = tp / ngt if ngt > 0 else np.zeros(256)
    return prec, rec


def adaptive_threshold(sal: np.ndarray) -> float:
    """Adaptive threshold T_a = 2 * mean(S) (Eq. 11), clipped to max(S)."""
    s = np.asarray(sal, np.float64)
    return float(min(2.0 * float(s.mean()), float(s.max())))


def adaptive_prf(sal: np.ndarray, gt: np.ndarray,
                 zeta2: float = ZETA2) -> tuple[float, float, float]:
    """Precision, recall and F-measure at the adaptive threshold (Eqs. 9-12)."""
    s, g = _check(sal, gt)
    t = adaptive_threshold(s)
    m = s >= t if s.max() > 0 else np.zeros_like(g)
    p, r = _pr(m, g)
    return p, r, float(f_measure(p, r, zeta2))


def mae(sal: np.ndarray, gt: np.ndarray) -> float:
    """Mean absolute error between the map in [0, 1] and the binary ground truth (Eq. 13)."""
    s, g = _check(sal, gt)
    return float(np.abs(s - g.astype(np.float64)).mean())


@dataclass(frozen=True)
class ImageScores:
    """Scores of one map: PR curve (256 thresholds), adaptive P/R/F, MAE."""

    precision: np.ndarray
    recall: np.ndarray
    p_adaptive: float
    r_adaptive: float
    f_adaptive: float
    mae: float


def evaluate_image(sal: np.ndarray, gt: np.ndarray, zeta2: float = ZETA2) -> ImageScores:
    """All metrics of one saliency map against its ground truth."""
    prec, rec = pr_curve(sal, gt)
    p, r, f = adaptive_prf(sal, gt, zeta2)
    return ImageScores(precision=prec, recall=rec, p_adaptive=p, r_adaptive=r, f_adaptive=f,
                       mae=mae(sal, gt))


def evaluate_regions(values: np.ndarray, counts: np.ndarray, positives: np.ndarray,
                     zeta2: float = ZETA2) -> ImageScores:
    """All metrics of a piecewise-constant map, from its pieces (no image needed).

    Equal (to rounding) to :func:`evaluate_image` of the map that has value ``values[k]`` on
    ``counts[k]`` pixels, ``positives[k]`` of them salient; much faster for region maps.

    Parameters
    ----------
    values : (K,) float
        Value of each piece (clipped to [0, 1]).
    counts : (K,) float
        Pixels of each piece (>= 0; the total must be > 0).
    positives : (K,) float
        Salient ground-truth pixels of each piece (<= counts).
    """
    v = np.clip(np.asarray(values, np.float64), 0.0, 1.0)
    n = np.asarray(counts, np.float64)
    pos = np.asarray(positives, np.float64)
    if not (v.shape == n.shape == pos.shape) or v.ndim != 1:
        raise ValueError('values, counts and positives must be 1-D of one length')
    total = float(n.sum())
    if total <= 0 or not np.isfinite(v).all():
        raise ValueError('the pieces must cover > 0 pixels with finite values')
    prec, rec = _level_pr(v, n, pos)
    present = n > 0
    t = min(2.0 * float((v * n).sum()) / total, float(v[present].max()))
    sel = (v >= t) & present if v[present].max() > 0 else np.zeros_like(present)
    tp, n_sel, ngt = float(pos[sel].sum()), float(n[sel].sum()), float(pos.sum())
    p = tp / n_sel if n_sel > 0 else 0.0
    r = tp / ngt if ngt > 0 else 0.0
    err = float((v * (n - pos)).sum() + ((1.0 - v) * pos).sum()) / total
    return ImageScores(precision=prec, recall=rec, p_adaptive=p, r_adaptive=r,
                       f_adaptive=float(f_measure(p, r, zeta2)), mae=err)


def evaluate_dataset(pairs: Iterable[tuple[np.ndarray, np.ndarray]],
                     zeta2: float = ZETA2) -> dict[str, Any]:
    """Average the metrics over images (see module docstring).

    Parameters
    ----------
    pairs : iterable of (saliency, gt)
    zeta2 : float

    Returns
    -------
    dict
        ``precision``, ``recall`` (256,) mean PR curve; ``f_max`` (max over thresholds of F of
        the mean curve); ``p_adaptive``, ``r_adaptive`` (means); ``f_adaptive`` (F of the mean
        adaptive P and R); ``f_adaptive_per_image`` (mean per-image F); ``mae`` (mean);
        ``n_images``.
    """
    return aggregate_scores([evaluate_image(s, g, zeta2) for s, g in pairs], zeta2)


def aggregate_scores(scores: Sequence[ImageScores], zeta2: float = ZETA2) -> dict[str, Any]:
    """Dataset averages of per-image :class:`ImageScores` (the maps need not be kept).

    Returns the dict of :func:`evaluate_dataset`; ValueError if ``scores`` is empty.
    """
    if not scores:
        raise ValueError('no images to evaluate')
    prec = np.mean([s.precision for s in scores], axis=0)
    rec = np.mean([s.recall for s in scores], axis=0)
    pa = float(np.mean([s.p_adaptive for s in scores]))
    ra = float(np.mean([s.r_adaptive for s in scores]))
    return {
        'precision': prec,
        'recall': rec,
        'f_max': float(f_measure(prec, rec, zeta2).max()),
        'p_adaptive': pa,
        'r_adaptive': ra,
        'f_adaptive': float(f_measure(pa, ra, zeta2)),
        'f_adaptive_per_image': float(np.mean([s.f_adaptive for s in scores])),
        'mae': float(np.mean([s.mae for s in scores])),
        'n_images': len(scores),
    }
