"""R3 ranking of the ICRA 2015 object-discovery paper (Sec. III-D): the 12 candidate features,
the SVM object/non-object classifier and its JSON model format.

Pure module (no rclpy). Features per candidate mask (paper's numbering):

1-7. Hu's image moments [12] (``cv2.HuMoments``), log-compressed as
     ``-sign(h) * log10(|h|)`` (monotone; raw Hu moments span ~30 decades);
8.   3D convexity ``kappa`` (Eqs. 1-2, metres;
     :func:`sdp_ros.algorithms.segmentation3d.convexity_3d`), ``NO_DEPTH_CONVEXITY_M`` if the
     candidate has < 4 depth points;
9.   area / image area;
10.  mean saliency;
11.  perimeter (pixels) / image area (as the paper says);
12.  mean depth of the candidate / maximum valid depth of the frame (1.0 without depth).

Model: ``sklearn.svm.SVC(kernel='rbf', probability=True)`` on standardised features. It is
stored as versioned JSON (no pickle): scaler mean/scale, support vectors, dual coefficients,
intercept, gamma and the Platt parameters ``probA``/``probB``; :class:`SvmModel`
reconstructs ``predict_proba`` with numpy (tested equal to scikit-learn).

Training lives in :mod:`sdp_ros.evaluation.discovery_training` (it needs labelled frames and
scikit-learn); this module only reads and applies a trained model.
"""
from __future__ import annotations

from dataclasses import dataclass
import json
import math
import os
from pathlib import Path
import sys
from typing import Any

import cv2
import numpy as np

from sdp_ros.algorithms.segmentation3d import convexity_3d

__all__ = [
    'FEATURE_NAMES',
    'FORMAT',
    'NO_DEPTH_CONVEXITY_M',
    'SvmModel',
    'candidate_features',
    'default_svm_model_path',
    'resolve_svm_model_path',
]

#: Format id written into the model JSON (the module's name when the format was defined).
FORMAT = 'sdp_ros.discovery_svm'
FORMAT_VERSION = 1
NO_DEPTH_CONVEXITY_M = 0.05
FEATURE_NAMES = (
    'hu1', 'hu2', 'hu3', 'hu4', 'hu5', 'hu6', 'hu7', 'convexity_m', 'area_norm',
    'mean_saliency', 'perimeter_norm', 'depth_norm',
)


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


def candidate_features(mask: np.ndarray, saliency: np.ndarray, xyz: np.ndarray | None,
                       max_depth_m: float, image_area_px: float,
                       px_scale: float = 1.0) -> np.ndarray:
    """The paper's 12 R3 features of one candidate.

    Parameters
    ----------
    mask : (h, w) bool
        Candidate mask (possibly at a reduced working resolution).
    saliency : (h, w) float32
        Saliency map at the same resolution.
    xyz : (h, w, 3) float32 or None
        Organised cloud at the same resolution (NaN invalid), metres.
    max_depth_m : float
        Largest valid depth of the frame (normaliser of feature 12).
    image_area_px : float
        Full-resolution image area in pixels (normaliser of features 9 and 11).
    px_scale : float
        Full-resolution pixels per working pixel (1 / work_scale); areas scale with its
        square, perimeters linearly.

    Returns
    -------
    (12,) float64
    """
    m = np.asarray(mask, dtype=bool)
    f = np.zeros(12, np.float64)
    rows = np.flatnonzero(m.any(axis=1))
    cols = np.flatnonzero(m.any(axis=0))
    if rows.size == 0:
        return f
    y0, y1, x0, x1 = int(rows[0]), int(rows[-1]) + 1, int(cols[0]), int(cols[-1]) + 1
    cm = m[y0:y1, x0:x1]
    crop = cm.astype(np.uint8)
    n_px = int(np.count_nonzero(cm))
    hu = cv2.HuMoments(cv2.moments(crop, binaryImage=True)).ravel()
    f[0:7] = -np.sign(hu) * np.log10(np.maximum(np.abs(hu), 1e-30))
    kappa = float('nan')
    mean_depth = float('nan')
    if xyz is not None:
        # a regular subsample of ~500 points suffices for kappa (<= 128 used) and mean depth
        st = max(1, int(math.sqrt(n_px / 512.0)))
        pts = xyz[y0:y1:st, x0:x1:st][cm[::st, ::st]]
        pts = pts[np.isfinite(pts[:, 2])]
        if pts.shape[0] >= 4:
            kappa = convexity_3d(pts)
        if pts.shape[0] > 0:
            mean_depth = float(pts[:, 2].mean())
    f[7] = kappa if math.isfinite(kappa) else NO_DEPTH_CONVEXITY_M
    f[8] = n_px * px_scale * px_scale / image_area_px
    f[9] = float(saliency[y0:y1, x0:x1][cm].mean())
    cnts, _ = cv2.findContours(crop, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    per = sum(cv2.arcLength(c, True) for c in cnts)
    f[10] = per * px_scale / image_area_px
    f[11] = (mean_depth / max_depth_m
             if math.isfinite(mean_depth) and max_depth_m > 0 else 1.0)
    return f


@dataclass(frozen=True)
class SvmModel:
    """RBF-SVM with Platt scaling, reconstructed from JSON (see :meth:`to_json`).

    ``decision(x) = sum_i dual_i * exp(-gamma * |z - sv_i|^2) + intercept`` with
    ``z = (x - mean) / scale``; ``P(object | x) = 1 / (1 + exp(probA * decision + probB))``
    evaluated in libsvm's numerically stable form (see :meth:`predict_proba`).
    """

    mean: np.ndarray
    scale: np.ndarray
    support_vectors: np.ndarray
    dual_coef: np.ndarray
    intercept: float
    gamma: float
    prob_a: float
    prob_b: float
    feature_names: tuple[str, ...] = FEATURE_NAMES
    meta: Any = None

    def decision_function(self, x: np.ndarray) -> np.ndarray:
        """sklearn-convention decision value (> 0 = object) of ``(n, 12)`` features."""
        z = (np.atleast_2d(np.asarray(x, np.float64)) - self.mean) / self.scale
        d2 = ((z[:, None, :] - self.support_vectors[None, :, :]) ** 2).sum(axis=2)
        k = np.exp(-self.gamma * d2)
        return k @ self.dual_coef + self.intercept

    def predict_proba(self, x: np.ndarray) -> np.ndarray:
        """Object probability ``(n,)`` (column 1 of sklearn's ``predict_proba``).

        Replicates libsvm (as bundled with scikit-learn): the Platt sigmoid gives the
        pairwise probability ``r01`` of libsvm's first label (whose decision value is the
        negated sklearn value), clipped to ``[1e-7, 1 - 1e-7]``; the class probabilities
        are then obtained with libsvm's iterative ``multiclass_probability`` (k = 2,
        tolerance ``0.005 / k``), which is why they differ slightly from ``r01`` itself.
        """
        f_ap_b = -self.decision_function(x) * self.prob_a + self.prob_b
        e = np.exp(-np.abs(f_ap_b))
        sig = np.where(f_ap_b >= 0, e / (1.0 + e), 1.0 / (1.0 + e))
        r01 = np.clip(sig, 1e-7, 1.0 - 1e-7)
        return _multiclass_probability_2(r01)[:, 1]

    def to_json(self) -> dict[str, Any]:
        return {
            'format': FORMAT,
            'version': FORMAT_VERSION,
            'kernel': 'rbf',
            'feature_names': list(self.feature_names),
            'scaler_mean': self.mean.tolist(),
            'scaler_scale': self.scale.tolist(),
            'support_vectors': self.support_vectors.tolist(),
            'dual_coef': self.dual_coef.tolist(),
            'intercept': float(self.intercept),
            'gamma': float(self.gamma),
            'probA': float(self.prob_a),
            'probB': float(self.prob_b),
            'meta': self.meta,
        }

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> SvmModel:
        if d.get('format') != FORMAT:
            raise ValueError(f'not a {FORMAT} model: format={d.get("format")!r}')
        if int(d.get('version', -1)) != FORMAT_VERSION:
            raise ValueError(f'unsupported model version {d.get("version")!r}')
        if d.get('kernel') != 'rbf':
            raise ValueError(f'unsupported kernel {d.get("kernel")!r}')
        names = tuple(d['feature_names'])
        if names != FEATURE_NAMES:
            raise ValueError(f'feature names {names} do not match {FEATURE_NAMES}')
        return cls(
            mean=np.asarray(d['scaler_mean'], np.float64),
            scale=np.asarray(d['scaler_scale'], np.float64),
            support_vectors=np.asarray(d['support_vectors'], np.float64).reshape(
                -1, len(FEATURE_NAMES)),
            dual_coef=np.asarray(d['dual_coef'], np.float64).ravel(),
            intercept=float(d['intercept']),
            gamma=float(d['gamma']),
            prob_a=float(d['probA']),
            prob_b=float(d['probB']),
            feature_names=names,
            meta=d.get('meta'),
        )

    def save(self, path: str | Path) -> None:
        Path(path).write_text(json.dumps(self.to_json(), indent=1) + '\n')

    @classmethod
    def load(cls, path: str | Path) -> SvmModel:
        return cls.from_json(json.loads(Path(path).read_text()))

    @classmethod
    def from_sklearn(cls, scaler: Any, svc: Any, meta: Any = None) -> SvmModel:
        """Export a fitted ``StandardScaler`` + binary rbf ``SVC(probability=True)``."""
        if list(svc.classes_) != [0, 1]:
            raise ValueError(f'expected classes [0, 1], got {list(svc.classes_)}')
        return cls(
            mean=np.asarray(scaler.mean_, np.float64),
            scale=np.asarray(scaler.scale_, np.float64),
            support_vectors=np.asarray(svc.support_vectors_, np.float64),
            dual_coef=np.asarray(svc.dual_coef_, np.float64).ravel(),
            intercept=float(svc.intercept_[0]),
            gamma=float(svc._gamma),
            prob_a=float(svc.probA_[0]),
            prob_b=float(svc.probB_[0]),
            meta=meta,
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
