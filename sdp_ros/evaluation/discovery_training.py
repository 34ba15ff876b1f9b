"""Training of the R3 candidate-ranking SVM (ICRA 2015 object discovery, Sec. III-D).

Evaluation-side: it needs labelled frames and scikit-learn. The model it writes is read by
:class:`sdp_ros.algorithms.discovery_ranking.SvmModel` (format documented there).

Training CLI (evaluation data only; tests never need it)::

    python -m sdp_ros.evaluation.discovery_training train --frames ../shared/data/mosd_dev \\
        --out config/discovery_svm.json

uses frames with an even index (``learn0, learn2, ...``) for training and keeps the odd ones
for evaluation (``--split even|odd|all``). A candidate is a positive example when its mask
IoU with some ground-truth object is > 0.5.
"""
from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path
import sys
from typing import Any

import numpy as np

from sdp_ros.algorithms.discovery import DiscoveryConfig, discover_objects
from sdp_ros.algorithms.discovery_ranking import FEATURE_NAMES, SvmModel
from sdp_ros.evaluation.discovery_metrics import load_frames, mask_iou_matrix

__all__ = ['main', 'train', 'train_from_frames']


def train(features: np.ndarray, labels: np.ndarray, c: float = 1.0,
          class_weight: str | None = 'balanced', seed: int = 0,
          meta: Any = None) -> tuple[SvmModel, Any, Any]:
    """Fit ``StandardScaler`` + ``SVC(kernel='rbf', gamma='scale', probability=True)``.

    Parameters
    ----------
    features : (n, 12) float
    labels : (n,) int
        1 = object (IoU > 0.5 with a ground-truth object), 0 = not.

    Returns
    -------
    (SvmModel, scaler, svc)
        The numpy model and the fitted scikit-learn objects.
    """
    from sklearn.preprocessing import StandardScaler
    from sklearn.svm import SVC

    x = np.asarray(features, np.float64)
    y = np.asarray(labels, np.int64)
    if x.ndim != 2 or x.shape[1] != len(FEATURE_NAMES):
        raise ValueError(f'features must be (n, {len(FEATURE_NAMES)}), got {x.shape}')
    if set(np.unique(y).tolist()) != {0, 1}:
        raise ValueError('labels must contain both classes 0 and 1')
    scaler = StandardScaler().fit(x)
    svc = SVC(kernel='rbf', C=c, gamma='scale', probability=True,
              class_weight=class_weight, random_state=seed)
    svc.fit(scaler.transform(x), y)
    return SvmModel.from_sklearn(scaler, svc, meta=meta), scaler, svc


def _frame_index(name: str) -> int:
    digits = ''.join(ch for ch in name if ch.isdigit())
    return int(digits) if digits else 0


def train_from_frames(frames_dir: str | Path, split: str = 'even',
                      methods: Sequence[str] = ('M1', 'M2', 'M3'),
                      iou: float = 0.5, verbose: bool = True) -> SvmModel:
    """Collect candidate features from a frames folder and train the R3 SVM.

    Candidates of all ``methods`` (each with R1 ranking, all candidates kept) are labelled
    positive if their mask IoU with a ground-truth object is > ``iou``.
    """
    frames = load_frames(frames_dir)
    if split == 'even':
        frames = [f for f in frames if _frame_index(f.name) % 2 == 0]
    elif split == 'odd':
        frames = [f for f in frames if _frame_index(f.name) % 2 == 1]
    elif split != 'all':
        raise ValueError(f'split must be even, odd or all, got {split!r}')
    xs: list[np.ndarray] = []
    ys: list[int] = []
    for fr in frames:
        for meth in methods:
            cfg = DiscoveryConfig(method=meth, ranking='R1', top_n=100000,
                                  return_features=True)
            res = discover_objects(fr.bgr, fr.depth_m, fr.intrinsics, cfg)
            if not res.candidates:
                continue
            ious = mask_iou_matrix([c.mask for c in res.candidates], fr.gt_masks)
            best = ious.max(axis=1) if ious.size else np.zeros(len(res.candidates))
            for cand, b in zip(res.candidates, best, strict=True):
                assert cand.features is not None
                xs.append(cand.features)
                ys.append(int(b > iou))
        if verbose:
            print(f'{fr.name}: {len(ys)} samples, {sum(ys)} positive', file=sys.stderr)
    x = np.asarray(xs, np.float64)
    y = np.asarray(ys, np.int64)
    meta = {
        'frames_dir': str(frames_dir), 'split': split, 'methods': list(methods),
        'n_samples': int(y.size), 'n_positive': int(y.sum()), 'iou': iou,
        'frames': [f.name for f in frames],
    }
    model, _, _ = train(x, y, meta=meta)
    return model


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog='python -m sdp_ros.evaluation.discovery_training',
                                 description='Train the R3 candidate-ranking SVM.')
    sub = ap.add_subparsers(dest='cmd', required=True)
    t = sub.add_parser('train', help='train on a frames folder (see shared/data/README.md)')
    t.add_argument('--frames', required=True, help='frames folder, e.g. .../mosd_dev')
    t.add_argument('--out', required=True, help='output JSON, e.g. config/discovery_svm.json')
    t.add_argument('--split', default='even', choices=('even', 'odd', 'all'))
    t.add_argument('--methods', default='M1,M2,M3')
    args = ap.parse_args(argv)
    model = train_from_frames(args.frames, split=args.split,
                              methods=tuple(m.strip() for m in args.methods.split(',')))
    model.save(args.out)
    print(f'saved {args.out}: {model.support_vectors.shape[0]} support vectors, '
          f'meta={model.meta}', file=sys.stderr)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
