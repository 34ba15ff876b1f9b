"""Training of the R3 candidate-ranking SVM (ICRA 2015 object discovery, Sec. III-D) and the
scene-disjoint cross-validation that measures it.

Evaluation-side: it needs labelled frames and scikit-learn. The model it writes is read by
:class:`sdp_ros.algorithms.discovery_ranking.SvmModel` (format documented there).

Training CLI (evaluation data only; tests never need it)::

    python -m sdp_ros.evaluation.discovery_training train \\
        --frames ../shared/data/mosd_dev ../shared/data/mosd_clutter_dev \\
        --out config/discovery_svm.json

trains on every frame of the given folders; the command line, the frames, the label rule and
the scene groups are written into the model's ``meta``. Its cross-validated recall comes from
``sdp-evaluate discovery --cv`` (:mod:`sdp_ros.evaluation.discovery`), which retrains the same
way on the folds. ``... discovery_training groups --frames ...`` prints the scene groups.

* **Labels** are the evaluation's criterion: a candidate is positive when the IoU of its
  bounding box with a ground-truth object's box is > 0.5 (the paper's Pascal rule on
  boxes).
* **Samples**: the candidates of every source (M1, M2, M3) of every frame, with the
  :data:`~sdp_ros.algorithms.discovery_features.DEFAULT_FEATURE_NAMES` (or ``--features
  paper`` for the paper's 12). Negatives are subsampled to as many as there are positives
  (``--max-neg-ratio 1``), uniformly at random (seed 0): they are plentiful and similar; the
  balanced set halves the support vectors (2.8k instead of 5k), i.e. the ranking time per
  frame, and its cross-validated recall was not lower (docs/results/discovery.md).
* **Scenes**: every fold holds out whole scenes
  (:func:`sdp_ros.evaluation.discovery_pools.scene_groups`; on ``mosd_dev`` +
  ``mosd_clutter_dev`` 9 groups of 1-22 frames, leave one scene group out).
* **Probability**: Platt scaling (logistic regression of the label on the SVM decision
  value) fitted on scene-disjoint out-of-fold decision values (up to 5 group folds); the
  fold models of the cross-validation are not calibrated (ranking only needs the order).
"""
from __future__ import annotations

import argparse
from collections.abc import Iterable, Sequence
import json
import math
from pathlib import Path
import shlex
import sys
from typing import Any

import cv2
import numpy as np

from sdp_ros.algorithms.discovery import DiscoveryConfig
from sdp_ros.algorithms.discovery_features import DEFAULT_FEATURE_NAMES, PAPER_FEATURE_NAMES
from sdp_ros.algorithms.discovery_fusion import box_iou, fuse_ranking
from sdp_ros.algorithms.discovery_ranking import SvmModel
from sdp_ros.data.frames import EvalFrame, iter_frames_folder
from sdp_ros.evaluation.discovery_pools import (
    IOU,
    FramePools,
    collect_pools,
    label_boxes,
    scene_groups,
    support_mask,
    support_plane,
)

__all__ = [
    'FEATURE_SETS',
    'cross_validate_scores',
    'fit_model',
    'choose_fusion_offset',
    'fit_svm',
    'ranked_recall_curve',
    'main',
    'train',
    'train_from_frames',
]

#: ``--features`` choices.
FEATURE_SETS = {'default': DEFAULT_FEATURE_NAMES, 'paper': PAPER_FEATURE_NAMES}
#: Sources whose candidates train the model.
TRAIN_SOURCES = ('M1', 'M2', 'M3')


# --------------------------------------------------------------------------- scenes


# --------------------------------------------------------------------------- candidates


def _samples(frame_pools: Sequence[FramePools], sources: Sequence[str]
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Features, box-IoU labels, frame index and source of every candidate of ``sources``
    (each source taken from the first pool of a frame that has it)."""
    xs, ys, gs, ss = [], [], [], []
    for k, fp in enumerate(frame_pools):
        seen: set[str] = set()
        for pool in fp.pools.values():
            for src in sources:
                if src in seen or src not in pool.sources:
                    continue
                seen.add(src)
                sub = pool.subset((src,))
                if not len(sub) or sub.features is None:
                    continue
                xs.append(sub.features)
                ys.append(label_boxes(sub.boxes, fp.gt_boxes))
                gs.append(np.full(len(sub), k))
                ss.append(np.full(len(sub), src))
    if not xs:
        raise ValueError('no candidates to train on')
    return np.vstack(xs), np.concatenate(ys), np.concatenate(gs), np.concatenate(ss)


# --------------------------------------------------------------------------- SVM

def _subsample(y: np.ndarray, max_neg_ratio: float | None, seed: int) -> np.ndarray:
    idx = np.arange(y.size)
    if max_neg_ratio is None:
        return idx
    pos, neg = idx[y == 1], idx[y == 0]
    keep = int(math.ceil(max_neg_ratio * max(pos.size, 1)))
    if neg.size > keep:
        rng = np.random.default_rng(seed)
        neg = np.sort(rng.choice(neg, keep, replace=False))
    return np.sort(np.concatenate([pos, neg]))


def fit_svm(features: np.ndarray, labels: np.ndarray, groups: np.ndarray | None = None,
            feature_names: Sequence[str] = DEFAULT_FEATURE_NAMES, c: float = 1.0,
            calibrate: bool = True, max_neg_ratio: float | None = 1.0, seed: int = 0,
            meta: Any = None) -> SvmModel:
    """``StandardScaler`` + ``SVC(kernel='rbf', gamma='scale', class_weight='balanced')``.

    Parameters
    ----------
    features : (n, d) float
    labels : (n,) int
        1 = object (box IoU > 0.5 with a ground-truth object), 0 = not.
    groups : (n,) int, optional
        Scene group of each sample: the Platt calibration uses scene-disjoint folds.
    feature_names : sequence of str
        Names of the ``d`` columns.
    c : float
        SVM ``C``.
    calibrate : bool
        Fit the probability sigmoid on out-of-fold decision values (else ``P = 1 / (1 +
        exp(-f))``, order only).
    max_neg_ratio : float or None
        Negatives kept per positive (random subsample); None keeps all.
    seed : int
    meta : any
        Stored in the model.

    Returns
    -------
    SvmModel
        Format version 2 (``probability='sigmoid'``).
    """
    from sklearn.linear_model import LogisticRegression
    from sklearn.model_selection import GroupKFold, StratifiedKFold
    from sklearn.preprocessing import StandardScaler
    from sklearn.svm import SVC

    x = np.asarray(features, np.float64)
    y = np.asarray(labels, np.int64)
    if x.ndim != 2 or x.shape[1] != len(feature_names):
        raise ValueError(f'features must be (n, {len(feature_names)}), got {x.shape}')
    if set(np.unique(y).tolist()) != {0, 1}:
        raise ValueError('labels must contain both classes 0 and 1')
    keep = _subsample(y, max_neg_ratio, seed)
    x, y = x[keep], y[keep]
    g = None if groups is None else np.asarray(groups)[keep]

    def fit(xa: np.ndarray, ya: np.ndarray) -> tuple[Any, Any]:
        sc = StandardScaler().fit(xa)
        svc = SVC(kernel='rbf', C=c, gamma='scale', class_weight='balanced',
                  random_state=seed)
        return sc, svc.fit(sc.transform(xa), ya)

    scaler, svc = fit(x, y)
    sig = (-1.0, 0.0)
    if calibrate:
        oof = np.zeros(y.size)
        if g is not None and np.unique(g).size >= 2:
            splits = GroupKFold(n_splits=min(5, int(np.unique(g).size))).split(x, y, g)
        else:
            splits = StratifiedKFold(n_splits=3, shuffle=True, random_state=seed).split(x, y)
        for tr, te in splits:
            if np.unique(y[tr]).size < 2:
                continue
            sc, sv = fit(x[tr], y[tr])
            oof[te] = sv.decision_function(sc.transform(x[te]))
        lr = LogisticRegression(C=1e4).fit(oof[:, None], y)
        sig = (-float(lr.coef_[0, 0]), -float(lr.intercept_[0]))
    return SvmModel.from_sklearn(scaler, svc, meta=meta, feature_names=feature_names,
                                 sigmoid=sig)


def train(features: np.ndarray, labels: np.ndarray, c: float = 1.0, seed: int = 0,
          meta: Any = None, feature_names: Sequence[str] = PAPER_FEATURE_NAMES,
          calibrate: bool = True) -> SvmModel:
    """:func:`fit_svm` on all samples (no negative subsampling, no groups)."""
    return fit_svm(features, labels, None, feature_names, c, calibrate, None, seed, meta)


#: Candidate M1 decision offsets of the late-fusion interleaving (M2's is 0).
OFFSET_GRID = tuple(float(v) for v in np.round(np.arange(-6.0, 6.0001, 0.25), 2))
#: Cut-offs at which the late fusion must not be worse than its parts (the evaluation's).
FUSION_KS = (1, 5, 10, 20, 50)


def _sigmoid(t: np.ndarray) -> np.ndarray:
    e = np.exp(-np.abs(t))
    return np.where(t >= 0, 1.0 / (1.0 + e), e / (1.0 + e))


def ranked_recall_curve(frame_pools: Sequence[FramePools], decisions: Sequence[np.ndarray | None],
                        sources: Sequence[str] = ('M1', 'M2'), offset_m1: float = 0.0,
                        sigmoid: tuple[float, float] = (-1.0, 0.0),
                        min_score: float = 0.0, max_n: int = 50,
                        nms_iou: float = 0.5) -> np.ndarray:
    """Pooled box recall for n = 1..max_n of the ``fusion='nms'`` ranking of the M4 pools'
    candidates of ``sources``: scores ``1 / (1 + exp(a (f + o) + b))`` of the decision values
    ``f`` (``o = offset_m1`` for M1 candidates, ``(a, b) = sigmoid``), plausibility floor
    ``min_score``.

    Parameters
    ----------
    frame_pools : sequence of FramePools
        Frames with an 'M4' pool.
    decisions : sequence of (n,) float or None
        Decision values of each frame's M4 pool (None: frame skipped).
    """
    a, b = sigmoid
    found = np.zeros(max_n)
    n_gt = 0
    for fp, d in zip(frame_pools, decisions, strict=True):
        pool = fp.pools.get('M4')
        if pool is None or d is None:
            continue
        n_gt += len(fp.gt_boxes)
        src = np.asarray(pool.sources)
        idx = np.flatnonzero(np.isin(src, list(sources)))
        if not idx.size or not len(fp.gt_boxes):
            continue
        f = d[idx] + np.where(src[idx] == 'M1', offset_m1, 0.0)
        first, rest = fuse_ranking(pool.boxes[idx], _sigmoid(-(a * f + b)), nms_iou, min_score)
        order = idx[(first + rest)[:max_n]]
        hit = box_iou(pool.boxes[order], fp.gt_boxes) > IOU
        first_hit = np.where(hit.any(axis=0), hit.argmax(axis=0), max_n)
        found += np.cumsum(np.bincount(first_hit[first_hit < max_n], minlength=max_n))
    return found / max(n_gt, 1)


def choose_fusion_offset(frame_pools: Sequence[FramePools], decisions: Sequence[np.ndarray | None],
                         sigmoid: tuple[float, float] = (-1.0, 0.0), min_score: float = 0.0,
                         grid: Sequence[float] = OFFSET_GRID,
                         ks: Sequence[int] = FUSION_KS) -> tuple[float, dict[str, float]]:
    """The M1 offset of the late-fusion interleaving: on (out-of-fold) decision values, the
    offset whose M4 ranking is least worse -- best *worst margin* -- than the better of M1
    and M2 alone over the cut-offs ``ks``; ties by the M4 mean recall over 1..max(ks), then
    by the smallest magnitude. ``sigmoid`` and ``min_score`` as in
    :func:`ranked_recall_curve`.

    Returns
    -------
    (offset, info)
        ``info``: the chosen offset's worst margin and M4 mean recall.
    """
    n = max(ks)
    r1 = ranked_recall_curve(frame_pools, decisions, ('M1',), 0.0, sigmoid, min_score, n)
    r2 = ranked_recall_curve(frame_pools, decisions, ('M2',), 0.0, sigmoid, min_score, n)
    best_part = np.maximum(r1, r2)
    kk = np.asarray(ks) - 1
    best: tuple[float, float, float] | None = None
    chosen = 0.0
    for o in grid:
        r4 = ranked_recall_curve(frame_pools, decisions, ('M1', 'M2'), o, sigmoid, min_score, n)
        key = (round(float((r4[kk] - best_part[kk]).min()), 9), round(float(r4.mean()), 9),
               -abs(o))
        if best is None or key > best:
            best, chosen = key, float(o)
    assert best is not None
    return chosen, {'worst_margin': best[0], 'm4_mean_recall': best[1]}


def fit_model(frame_pools: Sequence[FramePools], groups: Sequence[int],
              feature_names: Sequence[str] = DEFAULT_FEATURE_NAMES,
              sources: Sequence[str] = TRAIN_SOURCES, c: float = 1.0,
              max_neg_ratio: float | None = 1.0, seed: int = 0, inner_folds: int = 4,
              calibrate: bool = True, fusion_offsets: bool = True, meta: Any = None,
              progress: Any = None, min_score: float | None = None) -> SvmModel:
    """Train the R3 model on labelled frames, with its calibration and fusion offsets.

    The SVM is fitted on all candidates of ``sources`` (:func:`fit_svm`). Out-of-fold
    decision values come from ``inner_folds`` scene-disjoint folds (``GroupKFold`` over
    ``groups``); on them the M1 offset of the late-fusion interleaving is chosen
    (:func:`choose_fusion_offset`), and the Platt sigmoid is fitted to the offset values.

    Parameters
    ----------
    frame_pools : sequence of FramePools
    groups : sequence of int
        Scene group of each frame.
    feature_names : sequence of str
    sources : sequence of str
        Sources whose candidates train the SVM.
    c, max_neg_ratio, seed
        See :func:`fit_svm`.
    inner_folds : int
        Scene-disjoint folds for the out-of-fold decision values (<= number of groups).
    calibrate : bool
        Fit the probability sigmoid (else ``P = 1 / (1 + exp(-f))``).
    fusion_offsets : bool
        Choose the M1 offset (else none).
    meta : any
    progress : callable, optional
        ``progress(message)`` per fitted SVM.
    min_score : float, optional
        Plausibility floor of the fusion rule the offset is chosen for (default
        ``DiscoveryConfig().min_score``).

    Returns
    -------
    SvmModel
    """
    from dataclasses import replace

    from sklearn.linear_model import LogisticRegression
    from sklearn.model_selection import GroupKFold

    if min_score is None:
        min_score = DiscoveryConfig().min_score
    g = np.asarray(groups)
    x, y, frame_of, src_of = _samples(frame_pools, sources)
    final = fit_svm(x, y, None, feature_names, c, False, max_neg_ratio, seed, meta)
    if progress is not None:
        progress(f'model: {final.support_vectors.shape[0]} support vectors')
    n_groups = int(np.unique(g).size)
    if not (calibrate or fusion_offsets) or n_groups < 2:
        return final
    oof = np.zeros(y.size)
    dec: list[np.ndarray | None] = [None] * len(frame_pools)
    frame_groups = g
    folds = GroupKFold(n_splits=min(inner_folds, n_groups)).split(
        np.zeros(len(frame_pools)), None, frame_groups)
    for tr_frames, te_frames in folds:
        tr = np.isin(frame_of, tr_frames)
        if np.unique(y[tr]).size < 2:
            continue
        m = fit_svm(x[tr], y[tr], None, feature_names, c, False, max_neg_ratio, seed)
        te = ~tr
        oof[te] = m.decision_function(x[te])
        for k in te_frames.tolist():
            pool = frame_pools[k].pools.get('M4')
            if pool is not None and len(pool) and pool.features is not None:
                dec[k] = m.decision_function(pool.features)
        if progress is not None:
            progress(f'inner fold: {len(tr_frames)} frames, {m.support_vectors.shape[0]} SVs')
    def platt(f: np.ndarray) -> tuple[float, float]:
        lr = LogisticRegression(C=1e4).fit(f[:, None], y)
        return -float(lr.coef_[0, 0]), -float(lr.intercept_[0])

    sig = platt(oof) if calibrate else (-1.0, 0.0)
    offsets: dict[str, float] = {}
    if fusion_offsets and any(d is not None for d in dec):
        off, info = choose_fusion_offset(frame_pools, dec, sig, min_score if calibrate else 0.0)
        offsets = {'M1': off}
        if progress is not None:
            progress(f'fusion offset M1 {off:+.2f} (out-of-fold worst margin '
                     f"{info['worst_margin']:+.4f}, M4 mean recall {info['m4_mean_recall']:.4f})")
        if calibrate:
            sig = platt(oof + np.where(src_of == 'M1', off, 0.0))
    return replace(final, prob_a=sig[0], prob_b=sig[1], probability='sigmoid',
                   source_offsets=offsets)


def cross_validate_scores(frame_pools: Sequence[FramePools], groups: Sequence[int],
                          feature_names: Sequence[str] = DEFAULT_FEATURE_NAMES,
                          sources: Sequence[str] = TRAIN_SOURCES, c: float = 1.0,
                          max_neg_ratio: float | None = 1.0, seed: int = 0,
                          fusion_offsets: bool = True, progress: Any = None,
                          apply_offsets: bool = True
                          ) -> tuple[list[dict[str, np.ndarray]], dict[int, dict[str, float]]]:
    """Scene-disjoint R3 scores: every frame scored by the model trained (as :func:`fit_model`,
    inner folds, calibration and fusion offset included) without its scene group.

    Returns, per frame and pool method, the object probabilities of that pool's candidates
    (with the fold model's source offsets when ``apply_offsets``: the score order of
    ``fusion='nms'``), and the offsets chosen per held-out group.
    """
    g = np.asarray(groups)
    out: list[dict[str, np.ndarray]] = [{} for _ in frame_pools]
    chosen: dict[int, dict[str, float]] = {}
    for grp in np.unique(g):
        tr = [k for k in range(len(frame_pools)) if g[k] != grp]
        model = fit_model([frame_pools[k] for k in tr], g[tr].tolist(), feature_names, sources, c,
                          max_neg_ratio, seed, fusion_offsets=fusion_offsets)
        chosen[int(grp)] = dict(model.source_offsets)
        for k in np.flatnonzero(g == grp).tolist():
            for m, pool in frame_pools[k].pools.items():
                out[k][m] = (model.predict_proba(pool.features,
                                                 pool.sources if apply_offsets else None)
                             if len(pool) and pool.features is not None else np.zeros(0))
        if progress is not None:
            progress(int(grp), len(tr), int(model.support_vectors.shape[0]))
    return out, chosen


# --------------------------------------------------------------------------- CLI

def iter_folders(dirs: Sequence[str | Path]) -> Iterable[tuple[Path, EvalFrame]]:
    """(folder, frame) of every frame of the given frames folders, in order."""
    for d in dirs:
        p = Path(d)
        for fr in iter_frames_folder(p):
            yield p, fr


def train_from_frames(frames_dirs: Sequence[str | Path], features: str = 'default',
                      c: float = 1.0, max_neg_ratio: float | None = 1.0,
                      command: str = '', verbose: bool = True,
                      cfg: DiscoveryConfig | None = None) -> SvmModel:
    """Collect the candidates of every frame of ``frames_dirs`` and train the R3 SVM."""
    cfg = cfg or DiscoveryConfig()
    names = FEATURE_SETS[features]

    def report(fp: FramePools) -> None:
        if verbose:
            n = sum(len(p) for p in fp.pools.values())
            print(f'{fp.key}: {n} candidates', file=sys.stderr)

    frame_pools = collect_pools(iter_folders(frames_dirs), cfg, ('M4', 'M3'), names, report,
                        pack=True)
    groups = scene_groups([fp.plane for fp in frame_pools], [fp.folder for fp in frame_pools])
    x, y, _, _ = _samples(frame_pools, TRAIN_SOURCES)
    meta = {
        'command': command,
        'frames_dirs': [Path(d).name for d in frames_dirs],
        'frames': [fp.key for fp in frame_pools],
        'scene_groups': {fp.key: int(gi) for fp, gi in zip(frame_pools, groups, strict=True)},
        'sources': list(TRAIN_SOURCES), 'label': f'box IoU > {IOU} with a ground-truth box',
        'feature_set': features, 'C': c, 'max_neg_ratio': max_neg_ratio,
        'n_samples': int(y.size), 'n_positive': int(y.sum()),
        'cross_validated_recall': 'sdp-evaluate discovery --cv (docs/results/discovery.md)',
    }

    def say(msg: str) -> None:
        if verbose:
            print(msg, file=sys.stderr)

    return fit_model(frame_pools, groups, names, TRAIN_SOURCES, c, max_neg_ratio, 0, 5, True, True,
                     meta, say)


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog='python -m sdp_ros.evaluation.discovery_training',
                                 description='Train the R3 candidate-ranking SVM.')
    sub = ap.add_subparsers(dest='cmd', required=True)
    t = sub.add_parser('train', help='train on frames folders (see shared/data/README.md)')
    t.add_argument('--frames', nargs='+', required=True,
                   help='frames folders, e.g. .../mosd_dev .../mosd_clutter_dev')
    t.add_argument('--out', required=True, help='output JSON, e.g. config/discovery_svm.json')
    t.add_argument('--features', choices=sorted(FEATURE_SETS), default='default')
    t.add_argument('--c', type=float, default=1.0, help='SVM C (default 1)')
    t.add_argument('--max-neg-ratio', type=float, default=1.0,
                   help='negatives kept per positive (default 1; 0 = all)')
    g = sub.add_parser('groups', help='print the scene groups (cross-validation folds)')
    g.add_argument('--frames', nargs='+', required=True)
    args = ap.parse_args(argv)
    cv2.setNumThreads(1)
    if args.cmd == 'groups':
        names, planes, folders = [], [], []
        for d, fr in iter_folders(args.frames):
            sup = support_mask(d, fr.name)
            planes.append(None if sup is None or fr.intrinsics is None
                          else support_plane(fr.depth_m, sup, fr.intrinsics))
            names.append(f'{d.name}/{fr.name}')
            folders.append(d.name)
        groups = scene_groups(planes, folders)
        for gi in sorted(set(groups)):
            print(f'{gi}: ' + ' '.join(n for n, x in zip(names, groups, strict=True) if x == gi))
        return 0
    cmd = 'python -m sdp_ros.evaluation.discovery_training ' + ' '.join(
        shlex.quote(a) for a in (sys.argv[1:] if argv is None else argv))
    ratio = args.max_neg_ratio if args.max_neg_ratio > 0 else None
    model = train_from_frames(args.frames, args.features, args.c, ratio, cmd)
    model.save(args.out)
    short = {k: v for k, v in model.meta.items() if k not in ('frames', 'scene_groups')}
    print(f'saved {args.out}: {model.support_vectors.shape[0]} support vectors, '
          f'{json.dumps(short)}', file=sys.stderr)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
