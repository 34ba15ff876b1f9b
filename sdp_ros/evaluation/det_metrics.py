"""Detection-accuracy evaluation of SDP (paper Sec. V-B, Eq. 3 and Eq. 4).

Pure module (numpy + scipy, no rclpy). Boxes are ``(x, y, w, h)`` in pixels; areas are
``w * h`` (no +1 convention).

Per frame (Sec. V-B): predicted and ground-truth boxes are paired by best-fit linear
assignment minimising the summed ``1 - IoU`` (:func:`scipy.optimize.linear_sum_assignment`, a
Jonker-Volgenant-type shortest augmenting path solver, the paper's [45]). An assigned pair with
``IoU >= delta`` (Eq. 3) is a true positive; an assigned pair below ``delta`` counts its
prediction as a false positive and its ground truth as a false negative; unassigned predictions
are false positives and unassigned ground truths false negatives. Hence per frame
``FP = P - TP`` and ``FN = G - TP``. A frame with no ground truth and no prediction is one true
negative. Accuracy (Eq. 4) is ``(TP + TN) / (TP + TN + FP + FN)`` over the summed counts.

Note: the assignment maximises the total IoU, not the number of pairs above ``delta``; this is
the paper's rule (it can, rarely, give fewer TPs than a threshold-aware matching).

Depth-range filtering (Sec. V-B): ground truth and predictions of pedestrians beyond the
camera's depth range (13 m for the ZED at 720p) are removed before matching
(:func:`filter_by_depth`); a prediction's depth is :func:`box_median_depth`.
"""
from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import NamedTuple

import numpy as np
import numpy.typing as npt
from scipy.optimize import linear_sum_assignment

_IOU_EPS = 1e-9  # IoU >= delta is tested as IoU >= delta - eps (float round-off)


class FrameCounts(NamedTuple):
    """True/false positive/negative counts (of one frame or summed)."""

    tp: int
    fp: int
    fn: int
    tn: int

    def __add__(self, other: object) -> FrameCounts:  # type: ignore[override]
        if not isinstance(other, FrameCounts):
            return NotImplemented
        return FrameCounts(self.tp + other.tp, self.fp + other.fp, self.fn + other.fn,
                           self.tn + other.tn)


def _boxes(b: npt.ArrayLike, name: str) -> np.ndarray:
    a = np.asarray(b, dtype=np.float64)
    if a.size == 0:
        return np.zeros((0, 4), dtype=np.float64)
    if a.ndim != 2 or a.shape[1] != 4:
        raise ValueError(f'{name} must have shape (N, 4) (x, y, w, h), got {a.shape}')
    if (a[:, 2:] < 0).any():
        raise ValueError(f'{name} has negative width/height')
    return a


def iou_matrix(pred_xywh: npt.ArrayLike, gt_xywh: npt.ArrayLike) -> np.ndarray:
    """Eq. 3 intersection over union of every prediction with every ground truth.

    Parameters
    ----------
    pred_xywh : array, shape (P, 4)
    gt_xywh : array, shape (G, 4)

    Returns
    -------
    ndarray, shape (P, G), float64
        IoU in [0, 1] (0 when the union is empty).
    """
    p = _boxes(pred_xywh, 'pred')
    g = _boxes(gt_xywh, 'gt')
    x0 = np.maximum(p[:, None, 0], g[None, :, 0])
    y0 = np.maximum(p[:, None, 1], g[None, :, 1])
    x1 = np.minimum(p[:, None, 0] + p[:, None, 2], g[None, :, 0] + g[None, :, 2])
    y1 = np.minimum(p[:, None, 1] + p[:, None, 3], g[None, :, 1] + g[None, :, 3])
    inter = np.clip(x1 - x0, 0, None) * np.clip(y1 - y0, 0, None)
    union = (p[:, None, 2] * p[:, None, 3]) + (g[None, :, 2] * g[None, :, 3]) - inter
    out: np.ndarray = np.where(union > 0, inter / np.where(union > 0, union, 1.0), 0.0)
    return out


def assign(pred_xywh: npt.ArrayLike, gt_xywh: npt.ArrayLike
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Best-fit linear assignment of predictions to ground truth on ``1 - IoU``.

    Returns
    -------
    pred_idx, gt_idx : ndarray of int
        Assigned pairs (``min(P, G)`` of them).
    ious : ndarray of float
        IoU of each assigned pair.
    """
    iou = iou_matrix(pred_xywh, gt_xywh)
    if iou.size == 0:
        e = np.zeros((0,), dtype=np.int64)
        return e, e.copy(), np.zeros((0,), dtype=np.float64)
    r, c = linear_sum_assignment(1.0 - iou)
    return r.astype(np.int64), c.astype(np.int64), iou[r, c]


def _counts(n_pred: int, n_gt: int, ious: np.ndarray, delta: float) -> FrameCounts:
    if n_pred == 0 and n_gt == 0:
        return FrameCounts(0, 0, 0, 1)
    tp = int(np.count_nonzero(ious >= delta - _IOU_EPS))
    return FrameCounts(tp, n_pred - tp, n_gt - tp, 0)


def _check_delta(delta: float) -> float:
    if not 0.0 <= delta <= 1.0:
        raise ValueError(f'delta must be in [0, 1], got {delta!r}')
    return float(delta)


def match_frame(pred: npt.ArrayLike, gt: npt.ArrayLike, delta: float = 0.5) -> FrameCounts:
    """Counts ``(tp, fp, fn, tn)`` of one frame (Sec. V-B rules, module docstring).

    Parameters
    ----------
    pred : array, shape (P, 4)
        Predicted ``(x, y, w, h)`` boxes.
    gt : array, shape (G, 4)
        Ground-truth boxes.
    delta : float
        IoU threshold of Eq. 3 (paper's base value 0.5).
    """
    delta = _check_delta(delta)
    p, g = _boxes(pred, 'pred'), _boxes(gt, 'gt')
    _, _, ious = assign(p, g)
    return _counts(p.shape[0], g.shape[0], ious, delta)


def sum_counts(counts: Iterable[Sequence[int]]) -> FrameCounts:
    """Sum per-frame ``(tp, fp, fn, tn)`` tuples."""
    tot = np.zeros(4, dtype=np.int64)
    for c in counts:
        tot += np.asarray(c, dtype=np.int64).reshape(4)
    return FrameCounts(*(int(v) for v in tot))


def accuracy(counts: Sequence[int] | Iterable[Sequence[int]]) -> float:
    """Eq. 4: ``(TP + TN) / (TP + TN + FP + FN)``.

    ``counts`` is one ``(tp, fp, fn, tn)`` tuple (e.g. already summed) or an iterable of
    per-frame tuples (summed first). Returns NaN when all counts are zero.
    """
    seq: list = list(counts)
    if len(seq) == 4 and all(isinstance(v, (int, np.integer)) for v in seq):
        c = FrameCounts(*(int(v) for v in seq))
    else:
        c = sum_counts(seq)
    total = c.tp + c.tn + c.fp + c.fn
    return float('nan') if total == 0 else (c.tp + c.tn) / total


def box_median_depth(depth_m: np.ndarray, box: Sequence[float], center_frac: float = 0.5
                     ) -> float:
    """Median valid depth in the central region of a box (a person's torso for a full body).

    Parameters
    ----------
    depth_m : ndarray, shape (H, W)
        Depth in metres; NaN / <= 0 are ignored, +inf (too far) counts as a far sample.
    box : (x, y, w, h)
        Box in pixels (clipped to the image).
    center_frac : float
        Side fraction of the central region used (0.5 = the middle half in x and y).

    Returns
    -------
    float
        Median depth in metres, ``inf`` if mostly too far, NaN if no valid sample.
    """
    if not 0.0 < center_frac <= 1.0:
        raise ValueError(f'center_frac must be in (0, 1], got {center_frac!r}')
    d = np.asarray(depth_m)
    H, W = d.shape[:2]
    x, y, w, h = (float(v) for v in box)
    cx, cy = x + w / 2.0, y + h / 2.0
    hw, hh = max(w * center_frac / 2.0, 0.5), max(h * center_frac / 2.0, 0.5)
    x0, x1 = max(int(np.floor(cx - hw)), 0), min(int(np.ceil(cx + hw)), W)
    y0, y1 = max(int(np.floor(cy - hh)), 0), min(int(np.ceil(cy + hh)), H)
    if x1 <= x0 or y1 <= y0:
        return float('nan')
    patch = d[y0:y1, x0:x1]
    vals = patch[patch > 0]  # drops NaN and <= 0, keeps +inf
    if vals.size == 0:
        return float('nan')
    return float(np.median(vals))


def filter_by_depth(boxes: npt.ArrayLike, depths: npt.ArrayLike, max_depth_m: float,
                    keep_unknown: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Remove boxes whose depth is beyond the camera range (Sec. V-B).

    Parameters
    ----------
    boxes : array, shape (N, 4)
    depths : array, shape (N,)
        Depth of each box in metres (ground-truth distance, or :func:`box_median_depth` for a
        prediction); NaN = unknown.
    max_depth_m : float
        Range limit (paper: 13 m for the ZED at 1280x720); boxes with depth <= it are kept.
    keep_unknown : bool
        Keep boxes of unknown (NaN) depth. Default False: a prediction without any valid depth
        is treated as beyond range (stereo returns no depth there).

    Returns
    -------
    kept : ndarray, shape (K, 4)
    keep : ndarray, shape (N,), bool
        Mask of the kept boxes (to filter matching scores).
    """
    b = _boxes(boxes, 'boxes')
    z = np.asarray(depths, dtype=np.float64).reshape(-1)
    if z.shape[0] != b.shape[0]:
        raise ValueError(f'{b.shape[0]} boxes but {z.shape[0]} depths')
    if not max_depth_m > 0:
        raise ValueError(f'max_depth_m must be > 0, got {max_depth_m!r}')
    unknown = np.isnan(z)
    keep = np.where(unknown, bool(keep_unknown), z <= max_depth_m)
    arr = np.asarray(boxes).reshape(-1, 4)  # original dtype
    return arr[keep], keep


def counts_vs_iou(per_frame_preds: Sequence[npt.ArrayLike],
                  per_frame_gts: Sequence[npt.ArrayLike], deltas: Sequence[float]
                  ) -> list[FrameCounts]:
    """Summed counts for each IoU threshold in ``deltas`` (assignment computed once a frame)."""
    if len(per_frame_preds) != len(per_frame_gts):
        raise ValueError(
            f'{len(per_frame_preds)} prediction frames but {len(per_frame_gts)} GT frames')
    ds = [_check_delta(d) for d in deltas]
    totals = [FrameCounts(0, 0, 0, 0) for _ in ds]
    for pred, gt in zip(per_frame_preds, per_frame_gts, strict=True):
        p, g = _boxes(pred, 'pred'), _boxes(gt, 'gt')
        _, _, ious = assign(p, g)
        for k, d in enumerate(ds):
            totals[k] = totals[k] + _counts(p.shape[0], g.shape[0], ious, d)
    return totals


def accuracy_vs_iou(per_frame_preds: Sequence[npt.ArrayLike],
                    per_frame_gts: Sequence[npt.ArrayLike], deltas: Sequence[float]
                    ) -> np.ndarray:
    """Detection accuracy (Eq. 4) as a function of the IoU threshold delta (paper Fig. 3).

    Parameters
    ----------
    per_frame_preds, per_frame_gts : sequences of arrays, shape (N_i, 4)
        Predicted and ground-truth boxes of each frame (already depth-filtered if wanted).
    deltas : sequence of float
        IoU thresholds in [0, 1].

    Returns
    -------
    ndarray, shape (len(deltas),), float64
    """
    return np.array([accuracy(c) for c in counts_vs_iou(per_frame_preds, per_frame_gts,
                                                         deltas)], dtype=np.float64)
