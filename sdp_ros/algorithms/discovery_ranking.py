"""R3 ranking of the ICRA 2015 object-discovery paper (Sec. III-D): the candidate features, the
SVM object/non-object classifier and its JSON model format.

Pure module (no rclpy). **Paper features** per candidate mask (paper's numbering,
:data:`PAPER_FEATURE_NAMES`):

1-7. Hu's image moments [12] (``cv2.HuMoments``), log-compressed as
     ``-sign(h) * log10(|h|)`` (monotone; raw Hu moments span ~30 decades);
8.   3D convexity ``kappa`` (Eqs. 1-2, metres;
     :func:`sdp_ros.algorithms.segmentation3d.convexity_3d`), ``NO_DEPTH_CONVEXITY_M`` if the
     candidate has < 4 depth points;
9.   area / image area;
10.  mean saliency;
11.  perimeter (pixels) / image area (as the paper says);
12.  ``depth_norm``: mean depth of the candidate / maximum valid depth of the frame (1.0
     without depth).

**Extra features** (:data:`EXTRA_FEATURE_NAMES`; not in the paper). Feature 12 is a poor cue
on real data: its normaliser, the frame's largest valid depth, is wherever the sensor or the
dataset stopped (in mOSD the far edge of the table, since floor and walls were cropped away),
so the same object gets a different value in every scene. The default model
(:data:`DEFAULT_FEATURE_NAMES`) replaces it by features that do not depend on what lies
outside the candidate's neighbourhood:

* ``fill_ratio``: mask area / bounding-box area (objects are compact);
* ``depth_valid_frac``: share of the mask with a depth value;
* ``depth_contrast_m``: mean depth of the ring around the candidate (its bounding box grown
  by a quarter of ``sqrt(area)`` on each side, minus the mask; valid pixels only) minus its
  own mean depth, metres (> 0: it stands out in front of its surroundings; 0 without depth);
* ``saliency_contrast``: mean saliency inside minus in that ring;
* ``extent_3d_m``: ``sqrt(12 (var X + var Y + var Z))`` of its 3D points, metres (the
  diagonal of a uniformly filled box of that spread: the physical size; tabletop objects
  are 5-40 cm, table and wall far larger);
* ``depth_std_m``: standard deviation of its depth, metres;
* ``n_segments``: segments glued into the candidate;
* ``source_m1``, ``source_m2``, ``source_m3``: one-hot segmentation that produced it (the
  SVM learns how far each source's candidates can be trusted; one model ranks all sources,
  so the scores of the late fusion M4 are comparable).

Model: ``sklearn.svm.SVC(kernel='rbf')`` on standardised features, stored as versioned JSON
(no pickle): the feature names it was trained on (any subset of :data:`FEATURE_NAMES`, in
order), scaler mean/scale, support vectors, dual coefficients, intercept, gamma and the
probability calibration. Format ``sdp_ros.discovery_svm``:

* version 1 (12 paper features only): libsvm's Platt parameters ``probA``/``probB`` of
  ``SVC(probability=True)``; :meth:`SvmModel.predict_proba` reproduces libsvm (tested equal
  to scikit-learn);
* version 2: ``probability: 'sigmoid'``, ``P(object) = 1 / (1 + exp(probA * f + probB))`` of
  the decision value ``f`` (Platt scaling fitted on scene-disjoint out-of-fold decision
  values, :mod:`sdp_ros.evaluation.discovery_training`), ``source_offsets`` (the late-fusion
  interleaving, see :class:`SvmModel`) and ``meta`` with the training command. Both are
  read; version 2 is written.

Training lives in :mod:`sdp_ros.evaluation.discovery_training` (it needs labelled frames and
scikit-learn); this module only reads and applies a trained model.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
import json
import math
import os
from pathlib import Path
import sys
from typing import Any

import numpy as np

from sdp_ros.algorithms.segmentation3d import convexity_3d

__all__ = [
    'DEFAULT_FEATURE_NAMES',
    'EXTRA_FEATURE_NAMES',
    'FEATURE_NAMES',
    'FORMAT',
    'NO_DEPTH_CONVEXITY_M',
    'PAPER_FEATURE_NAMES',
    'SvmModel',
    'candidate_features',
    'default_svm_model_path',
    'hu_moments',
    'pool_features',
    'resolve_svm_model_path',
]

#: Format id written into the model JSON (the module's name when the format was defined).
FORMAT = 'sdp_ros.discovery_svm'
FORMAT_VERSION = 2
NO_DEPTH_CONVEXITY_M = 0.05
PAPER_FEATURE_NAMES: tuple[str, ...] = (
    'hu1', 'hu2', 'hu3', 'hu4', 'hu5', 'hu6', 'hu7', 'convexity_m', 'area_norm',
    'mean_saliency', 'perimeter_norm', 'depth_norm',
)
EXTRA_FEATURE_NAMES: tuple[str, ...] = (
    'fill_ratio', 'depth_valid_frac', 'depth_contrast_m', 'saliency_contrast', 'extent_3d_m',
    'depth_std_m', 'n_segments', 'source_m1', 'source_m2', 'source_m3',
)
#: Every feature :func:`candidate_features` computes.
FEATURE_NAMES: tuple[str, ...] = PAPER_FEATURE_NAMES + EXTRA_FEATURE_NAMES
#: Features of the shipped model: the paper's 1-7 and 9-11 and the extras (not ``depth_norm``,
#: see above, and not ``convexity_m``: one convex hull per candidate costs ~0.4 ms, 60-80 ms
#: per cluttered frame, and leaving it out did not lower the cross-validated recall).
DEFAULT_FEATURE_NAMES: tuple[str, ...] = (PAPER_FEATURE_NAMES[:7] + PAPER_FEATURE_NAMES[8:11]
                                          + EXTRA_FEATURE_NAMES)
_INDEX = {n: i for i, n in enumerate(FEATURE_NAMES)}
_HU = set(PAPER_FEATURE_NAMES[:7])
_RING = {'depth_contrast_m', 'saliency_contrast'}
_DEPTH = {'convexity_m', 'depth_norm', 'depth_valid_frac', 'depth_contrast_m', 'extent_3d_m',
          'depth_std_m'}


def _multiclass_probability_2(r01: np.ndarray) -> np.ndarray:
    """libsvm ``multiclass_probability`` for two classes, vectorised over samples.

    Parameters
    ----------
    r01 : (n,) float
        Pairwise probability of class 0 over class 1.

    Returns
    -------
    (n, 2) float
        Class probabilities (p0, p1).
    """
    k = 2
    r10 = 1.0 - r01
    n = r01.shape[0]
    q = np.empty((n, 2, 2))
    q[:, 0, 0] = r10 * r10
    q[:, 1, 1] = r01 * r01
    q[:, 0, 1] = -r10 * r01
    q[:, 1, 0] = q[:, 0, 1]
    p = np.full((n, 2), 1.0 / k)
    eps = 0.005 / k
    active = np.ones(n, bool)
    for _ in range(max(100, k)):
        qp = np.einsum('nij,nj->ni', q, p)
        pqp = (p * qp).sum(axis=1)
        err = np.abs(qp - pqp[:, None]).max(axis=1)
        active &= ~(err < eps)
        if not active.any():
            break
        for t in range(k):
            a = active
            diff = (-qp[a, t] + pqp[a]) / q[a, t, t]
            p[a, t] += diff
            pqp[a] = ((pqp[a] + diff * (diff * q[a, t, t] + 2 * qp[a, t]))
                      / (1 + diff) / (1 + diff))
            qp[a] = (qp[a] + diff[:, None] * q[a, t, :]) / (1 + diff)[:, None]
            p[a] = p[a] / (1 + diff)[:, None]
    return p


def _box_sums(integral: np.ndarray, y0: np.ndarray, y1: np.ndarray, x0: np.ndarray,
              x1: np.ndarray) -> np.ndarray:
    """Sums over the half-open boxes ``[y0, y1) x [x0, x1)`` of an ``(h+1, w+1, k)``
    integral image: ``(n, k)``."""
    return (integral[y1, x1] - integral[y0, x1] - integral[y1, x0] + integral[y0, x0])


def hu_moments(m: np.ndarray) -> np.ndarray:
    """Hu's 7 invariants [12] from the raw moments of binary masks (``cv2.HuMoments`` of
    ``cv2.moments(mask, binaryImage=True)``, vectorised).

    Parameters
    ----------
    m : (n, 10) float64
        Raw moments ``m00, m10, m01, m20, m11, m02, m30, m21, m12, m03`` (``x`` = column,
        ``y`` = row, pixel units); rows with ``m00 = 0`` give zeros.

    Returns
    -------
    (n, 7) float64
    """
    m00, m10, m01, m20, m11, m02, m30, m21, m12, m03 = (m[:, k] for k in range(10))
    ok = m00 > 0
    a = np.where(ok, m00, 1.0)
    xb, yb = m10 / a, m01 / a
    mu20 = m20 - xb * m10
    mu11 = m11 - xb * m01
    mu02 = m02 - yb * m01
    mu30 = m30 - 3 * xb * m20 + 2 * xb * xb * m10
    mu21 = m21 - 2 * xb * m11 - yb * m20 + 2 * xb * xb * m01
    mu12 = m12 - 2 * yb * m11 - xb * m02 + 2 * yb * yb * m10
    mu03 = m03 - 3 * yb * m02 + 2 * yb * yb * m01
    s2, s3 = a ** 2, a ** 2.5
    n20, n11, n02 = mu20 / s2, mu11 / s2, mu02 / s2
    n30, n21, n12, n03 = mu30 / s3, mu21 / s3, mu12 / s3, mu03 / s3
    t0, t1 = n30 + n12, n21 + n03
    q0, q1 = n30 - 3 * n12, 3 * n21 - n03
    hu = np.stack([
        n20 + n02,
        (n20 - n02) ** 2 + 4 * n11 ** 2,
        q0 ** 2 + q1 ** 2,
        t0 ** 2 + t1 ** 2,
        q0 * t0 * (t0 ** 2 - 3 * t1 ** 2) + q1 * t1 * (3 * t0 ** 2 - t1 ** 2),
        (n20 - n02) * (t0 ** 2 - t1 ** 2) + 4 * n11 * t0 * t1,
        q1 * t0 * (t0 ** 2 - 3 * t1 ** 2) - q0 * t1 * (3 * t0 ** 2 - t1 ** 2),
    ], axis=1)
    hu[~ok] = 0.0
    return hu


def pool_features(masks: Sequence[np.ndarray], saliency: np.ndarray, xyz: np.ndarray | None,
                  max_depth_m: float, image_area_px: float, px_scale: float = 1.0,
                  names: Sequence[str] = PAPER_FEATURE_NAMES,
                  sources: Sequence[str] | None = None,
                  n_segments: Sequence[int] | None = None) -> np.ndarray:
    """R3 features of many candidates of one frame, vectorised over the candidates.

    Sums over each mask (area, saliency, depth moments, image moments) are one sparse product
    of the masks (candidates x pixels) with the per-pixel values. The perimeter is the
    4-connected crack length (pixel edges between the mask and its outside: ``4 area - 2
    (horizontal + vertical inner neighbour pairs)``; for a digital disc it is ~1.2x the
    contour length ``cv2.arcLength``, the definition of the version-1 model). The ring
    around a candidate (for the contrasts) is its bounding box grown by a quarter of
    ``sqrt(area)`` on each side, minus the mask, summed with integral images. Only the
    convexity needs a loop (one convex hull per candidate) and is computed only when asked
    for.

    Parameters
    ----------
    masks : sequence of (h, w) bool
        Candidate masks (possibly at a reduced working resolution).
    saliency : (h, w) float32
        Saliency map at the same resolution.
    xyz : (h, w, 3) float32 or None
        Organised cloud at the same resolution (NaN invalid), metres.
    max_depth_m : float
        Largest valid depth of the frame (normaliser of ``depth_norm`` only).
    image_area_px : float
        Full-resolution image area in pixels (normaliser of features 9 and 11).
    px_scale : float
        Full-resolution pixels per working pixel; areas scale with its square, perimeters
        linearly.
    names : sequence of str
        Features, in this order (each one of :data:`FEATURE_NAMES`; default the paper's 12).
    sources : sequence of str, optional
        Segmentation of each candidate ('M1', 'M2', 'M3') for ``source_*``.
    n_segments : sequence of int, optional
        Segments glued into each candidate (default 1).

    Returns
    -------
    (n, len(names)) float64
        Rows of empty masks are all zeros.
    """
    unknown = [n for n in names if n not in _INDEX]
    if unknown:
        raise ValueError(f'unknown R3 features {unknown}; known: {FEATURE_NAMES}')
    n = len(masks)
    out = np.zeros((n, len(names)), np.float64)
    if n == 0 or not names:
        return out
    from scipy import sparse

    want = set(names)
    h, w = saliency.shape
    stack = np.stack([np.asarray(m, dtype=bool) for m in masks])
    flat = stack.reshape(n, h * w)
    idx_list = [np.flatnonzero(r) for r in flat]
    counts = np.array([a.size for a in idx_list], np.int64)
    nz = counts > 0
    if not nz.any():
        return out
    # per-pixel values; one sparse product (masks x pixels) @ (pixels x values) sums them all
    yy, xx = np.mgrid[0:h, 0:w]
    xf, yf = xx.ravel().astype(np.float64), yy.ravel().astype(np.float64)
    if xyz is not None:
        pts = xyz.reshape(-1, 3).astype(np.float64)
        valid = np.isfinite(pts[:, 2])
        zref = float(np.median(pts[valid, 2])) if valid.any() else 0.0
        pts[~valid] = 0.0
        pts[valid, 2] -= zref  # centred on the frame's median: no cancellation in var z
    else:
        valid = np.zeros(h * w, bool)
        zref = 0.0
        pts = np.zeros((h * w, 3))
    v = valid.astype(np.float64)
    sal = np.asarray(saliency, np.float64).ravel()
    cols = [np.ones(h * w), sal, v, pts[:, 0], pts[:, 1], pts[:, 2], pts[:, 0] ** 2,
            pts[:, 1] ** 2, pts[:, 2] ** 2]
    if want & _HU:
        cols += [xf, yf, xf * xf, xf * yf, yf * yf, xf ** 3, xf * xf * yf, xf * yf * yf,
                 yf ** 3]
    indptr = np.concatenate([[0], np.cumsum(counts)])
    smat = sparse.csr_matrix((np.ones(int(indptr[-1])), np.concatenate(idx_list), indptr),
                             shape=(n, h * w))
    sums = np.asarray(smat @ np.column_stack(cols))
    area = sums[:, 0]
    safe = np.where(nz, area, 1.0)
    f: dict[str, np.ndarray] = {}
    f['area_norm'] = area * px_scale * px_scale / image_area_px
    f['mean_saliency'] = sums[:, 1] / safe
    nv = sums[:, 2]
    has_d = nv > 0
    nv_safe = np.where(has_d, nv, 1.0)
    mean = sums[:, 3:6] / nv_safe[:, None]
    var = np.maximum(sums[:, 6:9] / nv_safe[:, None] - mean * mean, 0.0)
    mean_z = mean[:, 2] + zref
    f['depth_valid_frac'] = nv / safe
    f['depth_std_m'] = np.where(has_d, np.sqrt(var[:, 2]), 0.0)
    f['extent_3d_m'] = np.where(has_d, np.sqrt(12.0 * var.sum(axis=1)), 0.0)
    f['depth_norm'] = np.where(has_d & (max_depth_m > 0), mean_z / max(max_depth_m, 1e-12),
                               1.0)
    rows_any: np.ndarray = np.asarray(stack.any(axis=2))
    cols_any: np.ndarray = np.asarray(stack.any(axis=1))
    y0 = np.argmax(rows_any, axis=1)
    y1 = h - np.argmax(rows_any[:, ::-1], axis=1)
    x0 = np.argmax(cols_any, axis=1)
    x1 = w - np.argmax(cols_any[:, ::-1], axis=1)
    f['fill_ratio'] = area / np.maximum((y1 - y0) * (x1 - x0), 1)
    f['n_segments'] = (np.ones(n) if n_segments is None
                       else np.asarray(n_segments, np.float64))
    src = list(sources) if sources is not None else [''] * n
    for s_ in ('M1', 'M2', 'M3'):
        f[f'source_{s_.lower()}'] = np.array([1.0 if x == s_ else 0.0 for x in src])
    if want & _RING:
        pad = np.maximum(2, np.rint(0.25 * np.sqrt(area))).astype(np.intp)
        ry0, ry1 = np.maximum(0, y0 - pad), np.minimum(h, y1 + pad)
        rx0, rx1 = np.maximum(0, x0 - pad), np.minimum(w, x1 + pad)
        zv = np.where(valid, pts[:, 2] + zref, 0.0)
        planes = np.dstack([np.ones((h, w)), v.reshape(h, w), zv.reshape(h, w),
                            sal.reshape(h, w)])
        integral = np.zeros((h + 1, w + 1, 4))
        integral[1:, 1:] = planes.cumsum(axis=0).cumsum(axis=1)
        ring = _box_sums(integral, ry0, ry1, rx0, rx1) - np.column_stack(
            [area, nv, mean_z * nv, sums[:, 1]])
        f['saliency_contrast'] = np.where(
            nz, f['mean_saliency'] - ring[:, 3] / np.maximum(ring[:, 0], 1.0), 0.0)
        ok = has_d & (ring[:, 1] > 0.5)
        f['depth_contrast_m'] = np.where(
            ok, ring[:, 2] / np.maximum(ring[:, 1], 1.0) - mean_z, 0.0)
    if 'perimeter_norm' in want:
        pairs = ((stack[:, 1:, :] & stack[:, :-1, :]).sum(axis=(1, 2))
                 + (stack[:, :, 1:] & stack[:, :, :-1]).sum(axis=(1, 2)))
        f['perimeter_norm'] = (4.0 * area - 2.0 * pairs) * px_scale / image_area_px
    if want & _HU:
        raw = np.column_stack([area, sums[:, 9:18]])
        hu = hu_moments(raw)
        logs = -np.sign(hu) * np.log10(np.maximum(np.abs(hu), 1e-30))
        for j in range(7):
            f[f'hu{j + 1}'] = logs[:, j]
    if 'convexity_m' in want:
        kappa = np.full(n, NO_DEPTH_CONVEXITY_M)
        if xyz is not None:
            cloud = xyz.reshape(-1, 3)
            for i in np.flatnonzero(nz):
                # a regular subsample of ~500 points suffices (<= 128 are used)
                st = max(1, int(math.sqrt(area[i] / 512.0)))
                p3 = cloud[idx_list[i][::st]]
                p3 = p3[np.isfinite(p3[:, 2])]
                if p3.shape[0] >= 4:
                    k = convexity_3d(p3)
                    if math.isfinite(k):
                        kappa[i] = k
        f['convexity_m'] = kappa
    for j, name in enumerate(names):
        out[:, j] = f[name]
    out[~nz] = 0.0
    return out


def candidate_features(mask: np.ndarray, saliency: np.ndarray, xyz: np.ndarray | None,
                       max_depth_m: float, image_area_px: float,
                       px_scale: float = 1.0, names: Sequence[str] = PAPER_FEATURE_NAMES,
                       source: str = '', n_segments: int = 1) -> np.ndarray:
    """R3 features of one candidate (:func:`pool_features` for a single mask).

    Parameters
    ----------
    mask : (h, w) bool
        Candidate mask (possibly at a reduced working resolution).
    saliency : (h, w) float32
        Saliency map at the same resolution.
    xyz : (h, w, 3) float32 or None
        Organised cloud at the same resolution (NaN invalid), metres.
    max_depth_m : float
        Largest valid depth of the frame (normaliser of ``depth_norm`` only).
    image_area_px : float
        Full-resolution image area in pixels (normaliser of features 9 and 11).
    px_scale : float
        Full-resolution pixels per working pixel (1 / work_scale).
    names : sequence of str
        Features to compute, in this order; default the paper's 12.
    source : str
        Segmentation that produced the candidate ('M1', 'M2', 'M3').
    n_segments : int
        Segments glued into the candidate.

    Returns
    -------
    (len(names),) float64
    """
    return pool_features([mask], saliency, xyz, max_depth_m, image_area_px, px_scale, names,
                         [source], [n_segments])[0]


#: Probability calibrations of :class:`SvmModel`.
PROBABILITIES = ('libsvm', 'sigmoid')


@dataclass(frozen=True)
class SvmModel:
    """RBF-SVM with a probability calibration, reconstructed from JSON (see :meth:`to_json`).

    ``decision(x) = sum_i dual_i * exp(-gamma * |z - sv_i|^2) + intercept`` with
    ``z = (x - mean) / scale`` (sklearn's sign: > 0 = object). ``probability`` 'sigmoid':
    ``P(object | x) = 1 / (1 + exp(prob_a * decision + prob_b))``; 'libsvm' (format version
    1): libsvm's Platt scaling and pairwise coupling (see :meth:`predict_proba`).

    ``source_offsets`` (version 2, optional) are added to the decision value of the
    candidates of each segmentation when they are ranked together (late fusion,
    ``DiscoveryConfig.fusion='nms'``): the *calibrated interleaving* of the sources, chosen
    at training time on scene-disjoint out-of-fold decision values so that the merged
    ranking finds the most objects (:mod:`sdp_ros.evaluation.discovery_training`).
    """

    mean: np.ndarray
    scale: np.ndarray
    support_vectors: np.ndarray
    dual_coef: np.ndarray
    intercept: float
    gamma: float
    prob_a: float
    prob_b: float
    feature_names: tuple[str, ...] = PAPER_FEATURE_NAMES
    meta: Any = None
    probability: str = 'libsvm'
    source_offsets: dict[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        unknown = [n for n in self.feature_names if n not in _INDEX]
        if unknown or len(set(self.feature_names)) != len(self.feature_names):
            raise ValueError(f'feature names must be distinct, each one of {FEATURE_NAMES}; '
                             f'got {self.feature_names}')
        if self.probability not in PROBABILITIES:
            raise ValueError(f'probability must be one of {PROBABILITIES}, got '
                             f'{self.probability!r}')
        d = len(self.feature_names)
        if self.mean.shape != (d,) or self.scale.shape != (d,) or \
                self.support_vectors.ndim != 2 or self.support_vectors.shape[1] != d:
            raise ValueError(f'model arrays do not match its {d} features')
        bad = [k for k, v in self.source_offsets.items()
               if k not in ('M1', 'M2', 'M3') or not math.isfinite(float(v))]
        if bad:
            raise ValueError(f'source_offsets must map M1 / M2 / M3 to finite values: {bad}')

    def offsets(self, sources: Sequence[str] | None, n: int) -> np.ndarray:
        """Decision offsets ``(n,)`` of candidates of the given sources (zeros for None)."""
        if sources is None or not self.source_offsets:
            return np.zeros(n)
        return np.array([float(self.source_offsets.get(s, 0.0)) for s in sources])

    def decision_function(self, x: np.ndarray,
                          sources: Sequence[str] | None = None) -> np.ndarray:
        """sklearn-convention decision value (> 0 = object) of ``(n, d)`` features, plus the
        :attr:`source_offsets` of ``sources`` (one per row) when given."""
        z = (np.atleast_2d(np.asarray(x, np.float64)) - self.mean) / self.scale
        sv = self._sv32
        out = np.empty(z.shape[0])
        sv2 = (self.support_vectors ** 2).sum(axis=1).astype(np.float32)
        for i in range(0, z.shape[0], 256):  # bounded memory: 256 x n_sv distances at a time
            zc = z[i:i + 256]
            # single precision for the kernel matrix (decision error ~1e-5), double for sums
            d2 = ((zc * zc).sum(axis=1).astype(np.float32)[:, None] + sv2[None, :]
                  - np.float32(2.0) * (zc.astype(np.float32) @ sv.T))
            k = np.exp(np.float32(-self.gamma) * np.maximum(d2, np.float32(0.0)))
            out[i:i + 256] = k.astype(np.float64) @ self.dual_coef
        return out + self.intercept + self.offsets(sources, z.shape[0])

    @property
    def _sv32(self) -> np.ndarray:
        cached = self.__dict__.get('_sv32_cache')
        if cached is None:
            cached = np.ascontiguousarray(self.support_vectors, np.float32)
            object.__setattr__(self, '_sv32_cache', cached)
        return cached

    def probability_of(self, f: np.ndarray) -> np.ndarray:
        """The calibration applied to decision values ``f`` (see :meth:`predict_proba`)."""
        f = np.asarray(f, np.float64)
        if self.probability == 'sigmoid':
            t = self.prob_a * f + self.prob_b
            e = np.exp(-np.abs(t))
            return np.where(t >= 0, e / (1.0 + e), 1.0 / (1.0 + e))
        f_ap_b = -f * self.prob_a + self.prob_b
        e = np.exp(-np.abs(f_ap_b))
        sig = np.where(f_ap_b >= 0, e / (1.0 + e), 1.0 / (1.0 + e))
        r01 = np.clip(sig, 1e-7, 1.0 - 1e-7)
        return _multiclass_probability_2(np.atleast_1d(r01))[:, 1]

    def predict_proba(self, x: np.ndarray,
                      sources: Sequence[str] | None = None) -> np.ndarray:
        """Object probability ``(n,)`` (with ``sources``: of the offset decision values, the
        late-fusion ranking score).

        'sigmoid': ``1 / (1 + exp(prob_a * f + prob_b))``. 'libsvm' replicates libsvm (as
        bundled with scikit-learn, column 1 of ``predict_proba``): the Platt sigmoid gives the
        pairwise probability ``r01`` of libsvm's first label (whose decision value is the
        negated sklearn value), clipped to ``[1e-7, 1 - 1e-7]``; the class probabilities are
        then obtained with libsvm's iterative ``multiclass_probability`` (k = 2, tolerance
        ``0.005 / k``), which is why they differ slightly from ``r01`` itself.
        """
        return self.probability_of(self.decision_function(x, sources))

    def to_json(self) -> dict[str, Any]:
        return {
            'format': FORMAT,
            'version': FORMAT_VERSION,
            'kernel': 'rbf',
            'feature_names': list(self.feature_names),
            'probability': self.probability,
            'scaler_mean': self.mean.tolist(),
            'scaler_scale': self.scale.tolist(),
            'support_vectors': self.support_vectors.tolist(),
            'dual_coef': self.dual_coef.tolist(),
            'intercept': float(self.intercept),
            'gamma': float(self.gamma),
            'probA': float(self.prob_a),
            'probB': float(self.prob_b),
            'source_offsets': {k: float(v) for k, v in self.source_offsets.items()},
            'meta': self.meta,
        }

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> SvmModel:
        if d.get('format') != FORMAT:
            raise ValueError(f'not a {FORMAT} model: format={d.get("format")!r}')
        version = int(d.get('version', -1))
        if version not in (1, 2):
            raise ValueError(f'unsupported model version {d.get("version")!r}')
        if d.get('kernel') != 'rbf':
            raise ValueError(f'unsupported kernel {d.get("kernel")!r}')
        names = tuple(d['feature_names'])
        if version == 1 and names != PAPER_FEATURE_NAMES:
            raise ValueError(f'version 1 feature names {names} are not {PAPER_FEATURE_NAMES}')
        return cls(
            mean=np.asarray(d['scaler_mean'], np.float64),
            scale=np.asarray(d['scaler_scale'], np.float64),
            support_vectors=np.asarray(d['support_vectors'], np.float64).reshape(
                -1, len(names)),
            dual_coef=np.asarray(d['dual_coef'], np.float64).ravel(),
            intercept=float(d['intercept']),
            gamma=float(d['gamma']),
            prob_a=float(d['probA']),
            prob_b=float(d['probB']),
            feature_names=names,
            meta=d.get('meta'),
            probability='libsvm' if version == 1 else str(d.get('probability', 'sigmoid')),
            source_offsets={str(k): float(v)
                            for k, v in (d.get('source_offsets') or {}).items()},
        )

    def save(self, path: str | Path) -> None:
        """Write the JSON: the header fields indented, one support vector per line (exact
        float round trip)."""
        d = self.to_json()
        sv = d.pop('support_vectors')
        head = json.dumps(d, indent=1)
        rows = ',\n'.join('  ' + json.dumps(r) for r in sv)
        Path(path).write_text(head[:-2] + ',\n "support_vectors": [\n' + rows + '\n ]\n}\n')

    @classmethod
    def load(cls, path: str | Path) -> SvmModel:
        return cls.from_json(json.loads(Path(path).read_text()))

    @classmethod
    def from_sklearn(cls, scaler: Any, svc: Any, meta: Any = None,
                     feature_names: Sequence[str] = PAPER_FEATURE_NAMES,
                     sigmoid: tuple[float, float] | None = None,
                     source_offsets: dict[str, float] | None = None) -> SvmModel:
        """Export a fitted ``StandardScaler`` + binary rbf ``SVC``.

        With ``sigmoid = (a, b)`` the probability is ``1 / (1 + exp(a * f + b))``; without it
        the SVC must have been fitted with ``probability=True`` (libsvm's Platt scaling).
        """
        if list(svc.classes_) != [0, 1]:
            raise ValueError(f'expected classes [0, 1], got {list(svc.classes_)}')
        if sigmoid is None:
            pa, pb, kind = float(svc.probA_[0]), float(svc.probB_[0]), 'libsvm'
        else:
            pa, pb, kind = float(sigmoid[0]), float(sigmoid[1]), 'sigmoid'
        return cls(
            mean=np.asarray(scaler.mean_, np.float64),
            scale=np.asarray(scaler.scale_, np.float64),
            support_vectors=np.asarray(svc.support_vectors_, np.float64),
            dual_coef=np.asarray(svc.dual_coef_, np.float64).ravel(),
            intercept=float(svc.intercept_[0]),
            gamma=float(svc._gamma),
            prob_a=pa,
            prob_b=pb,
            feature_names=tuple(feature_names),
            meta=meta,
            probability=kind,
            source_offsets=dict(source_offsets or {}),
        )


#: Where the shipped model lives, relative to a package share directory or the source tree.
MODEL_RELPATH = Path('config') / 'discovery_svm.json'


def default_svm_model_path() -> Path | None:
    """``config/discovery_svm.json`` of the source tree or of a package installed in
    ``sys.prefix`` (``None`` if neither exists)."""
    cands = [Path(__file__).resolve().parents[2] / MODEL_RELPATH,
             Path(sys.prefix) / 'share' / 'sdp_ros' / MODEL_RELPATH]
    for p in cands:
        if p.is_file():
            return p
    return None


def _ament_share_directory(package: str) -> Path | None:
    """``<prefix>/share/<package>`` of the first ``AMENT_PREFIX_PATH`` entry whose ament
    resource index registers ``package`` (what ``ament_index_python`` looks up), else None."""
    for prefix in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        if prefix and (Path(prefix) / 'share' / 'ament_index' / 'resource_index' / 'packages'
                       / package).is_file():
            return Path(prefix) / 'share' / package
    return None


def resolve_svm_model_path(value: str = '') -> str:
    """The R3 model file (used by ``discovery_node``, the evaluation and the benchmark).

    ``''`` means ``<share>/sdp_ros/config/discovery_svm.json`` of the package registered on
    ``AMENT_PREFIX_PATH`` (a colcon install, where :func:`default_svm_model_path` does not
    look), falling back to :func:`default_svm_model_path`; ``''`` is returned if neither
    exists. Any other value is returned with ``~`` expanded.
    """
    if value:
        return str(Path(value).expanduser())
    share = _ament_share_directory('sdp_ros')
    if share is not None and (share / MODEL_RELPATH).is_file():
        return str(share / MODEL_RELPATH)
    src = default_svm_model_path()
    return str(src) if src is not None else ''
