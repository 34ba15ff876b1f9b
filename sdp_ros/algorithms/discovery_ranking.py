"""R3 ranking of the ICRA 2015 object-discovery paper (Sec. III-D): the SVM object/non-object
classifier and its JSON model format, and the rankings R1 (saliency x sqrt(area)) and R2 (3D
convexity, Eqs. 1-2).

Pure module (no rclpy). The SVM reads the features of
:mod:`sdp_ros.algorithms.discovery_features`.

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

from sdp_ros.algorithms.depth_geometry import convexity_3d
from sdp_ros.algorithms.discovery_features import FEATURE_NAMES, PAPER_FEATURE_NAMES

__all__ = [
    'FORMAT',
    'R2_UNMEASURABLE',
    'SvmModel',
    'default_svm_model_path',
    'resolve_svm_model_path',
    'score_r1',
    'score_r2',
]

#: Format id written into the model JSON (the module's name when the format was defined).
FORMAT = 'sdp_ros.discovery_svm'
FORMAT_VERSION = 2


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
        unknown = [n for n in self.feature_names if n not in FEATURE_NAMES]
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


def score_r1(mask: np.ndarray, sal: np.ndarray, area_scale: float = 1.0) -> float:
    """R1: ``avg_saliency(p) * sqrt(area(p))`` (Sec. III-D); area in pixels x ``area_scale``."""
    m = np.asarray(mask, dtype=bool)
    n = int(m.sum())
    if n == 0:
        return 0.0
    return float(sal[m].mean()) * math.sqrt(n * area_scale)


#: R2 score of a candidate whose 3D convexity cannot be measured (< 4 valid points, or a
#: degenerate point set): below every measurable ``-kappa``, so it ranks last, yet finite, so
#: that it survives float32 tables and JSON (``-inf`` does neither).
R2_UNMEASURABLE = -float(np.finfo(np.float32).max)


def score_r2(mask: np.ndarray, xyz: np.ndarray) -> float:
    """R2: ``-kappa`` (Eqs. 1-2); higher = more convex. :data:`R2_UNMEASURABLE` without a
    measurable convexity."""
    pts = xyz[np.asarray(mask, dtype=bool)]
    k = convexity_3d(pts)
    return -k if math.isfinite(k) else R2_UNMEASURABLE
