"""Object-discovery evaluation protocol (Sec. IV of the ICRA 2015 late-fusion paper): recall and
precision of the ranked candidates of every frame, pooled over frames, for every method and
ranking, with R3 cross-validated over scenes whenever an evaluated frame trained the shipped
model, so that the published numbers never score a model on its own training frames (the
rules are in :func:`evaluate_frames`).
"""
from __future__ import annotations

from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
import re
import sys
import time
from typing import Any

import numpy as np

from sdp_ros.algorithms.discovery import (
    METHODS,
    RANKINGS,
    SOURCES,
    DiscoveryConfig,
    rank_candidates,
)
from sdp_ros.algorithms.discovery_ranking import SvmModel, resolve_svm_model_path
from sdp_ros.data.frames import EvalFrame, FramesError
from sdp_ros.evaluation.discovery_metrics import box_iou_matrix, mask_iou_matrix
from sdp_ros.evaluation.discovery_pools import FramePools, collect_pools, scene_groups
from sdp_ros.evaluation.discovery_training import FEATURE_SETS, cross_validate_scores

__all__ = ['BUCKETS', 'IOU', 'KS', 'WORST_K', 'box_xyxy', 'bucket_of', 'evaluate_frames',
           'frame_index', 'paper_config', 'pooled_curves', 'select_split']


KS = (1, 5, 10, 20, 50)


IOU = 0.5


#: Object-count buckets: name -> (min, max) objects in the frame.
BUCKETS = {'2-3': (2, 3), '4-7': (4, 7), '8+': (8, 10 ** 9)}


#: Candidates per frame in the worst-frame overlays (and their ranking criterion).
WORST_K = 20


def paper_config(cfg: DiscoveryConfig | None = None) -> DiscoveryConfig:
    """The paper's pipeline: ``fusion='pool'``, no object hypotheses, planar M2 patches
    without gap filling, plain M3 supervoxels."""
    cfg = cfg or DiscoveryConfig()
    return replace(cfg, fusion='pool', segment_candidates=False,
                   surface=replace(cfg.surface, fill_gaps=False, convex_groups=False),
                   supervoxel=replace(cfg.supervoxel, convex_groups=False))


def bucket_of(n_objects: int) -> str | None:
    """Name of the :data:`BUCKETS` entry for a frame with ``n_objects`` (None: 0-1)."""
    for name, (lo, hi) in BUCKETS.items():
        if lo <= n_objects <= hi:
            return name
    return None


def frame_index(name: str, position: int) -> int:
    digits = re.findall(r'\d+', name)
    return int(digits[-1]) if digits else position


def select_split(frames: Iterable[EvalFrame], split: str, bag: bool = False
                 ) -> Iterator[EvalFrame]:
    """Frames of ``split`` ('odd', 'even', 'all'); the index is the last number in the name
    (frames folders) or the position in the bag."""
    if split == 'all':
        yield from frames
        return
    want = 1 if split == 'odd' else 0
    for pos, f in enumerate(frames):
        idx = pos if bag else frame_index(f.name, pos)
        if idx % 2 == want:
            yield f


def pooled_curves(ious: Sequence[np.ndarray], n_gt: int, max_n: int,
                  iou: float = IOU) -> tuple[np.ndarray, np.ndarray]:
    """Pooled precision and recall for n = 1..max_n from per-frame IoU matrices.

    Same definitions as :func:`sdp_ros.evaluation.discovery_metrics.precision_recall_at` (tested
    equal): precision = correct candidates among the top n / candidates considered, recall = GT
    objects matched by one of the top n / ``n_gt``. Returns ``(precision, recall)``, each
    shape ``(max_n,)``.
    """
    prec = np.zeros(max_n)
    rec = np.zeros(max_n)
    for i, n in enumerate(range(1, max_n + 1)):
        correct = considered = found = 0
        for m in ious:
            top = m[:n] > iou
            considered += top.shape[0]
            if top.size:
                correct += int(top.any(axis=1).sum())
                found += int(top.any(axis=0).sum())
        prec[i] = correct / considered if considered else 0.0
        rec[i] = found / n_gt if n_gt else 0.0
    return prec, rec


def _block(ious: Sequence[np.ndarray], n_gt: int, max_n: int) -> dict[str, Any]:
    prec, rec = pooled_curves(ious, n_gt, max_n)
    ks = [k for k in KS if k <= max_n] + ([max_n] if max_n not in KS else [])
    return {'recall_at': {str(k): float(rec[k - 1]) for k in ks},
            'precision_at': {str(k): float(prec[k - 1]) for k in ks},
            'auc': float(rec.mean()),
            'curve_recall': rec, 'curve_precision': prec}


@dataclass
class _FrameIoU:
    """Per frame and configuration: IoU matrices (candidates x GT objects)."""

    box: np.ndarray
    mask: np.ndarray
    gt_ids: list[int]


@dataclass
class _ConfigResults:
    """Per-frame results of one (method, ranking) configuration, in frame order."""

    cfg: DiscoveryConfig
    frames: list[_FrameIoU] = field(default_factory=list)
    wall_ms: list[float] = field(default_factory=list)
    cpu_ms: list[float] = field(default_factory=list)
    n_cands: list[int] = field(default_factory=list)
    ranked: list[list[Any]] = field(default_factory=list)


def _over_time(acc: _ConfigResults, max_n: int) -> dict[str, Any]:
    seen: set[int] = set()
    found: set[int] = set()
    discovered = []
    for f in acc.frames:
        seen.update(f.gt_ids)
        # (n_gt,), all False without candidates
        hit = np.asarray((f.box[:max_n] > IOU).any(axis=0)).tolist()
        found.update(k for k, h in zip(f.gt_ids, hit, strict=True) if h)
        discovered.append(len(found))
    return {'discovered': discovered, 'objects_total': len(seen),
            'fraction_final': len(found) / len(seen) if seen else 0.0}


def _label(cfg: DiscoveryConfig) -> str:
    return f'{cfg.method}+{cfg.ranking}'


def box_xyxy(box_xywh: Sequence[int]) -> tuple[int, int, int, int]:
    x, y, w, h = (int(v) for v in box_xywh)
    return (x, y, x + w - 1, y + h - 1)


def _progress_bar(total: int | None, desc: str, unit: str = 'frame') -> Any:
    from tqdm import tqdm
    return tqdm(total=total, desc=desc, unit=unit, file=sys.stderr, dynamic_ncols=True,
                leave=True, mininterval=0.5)


def _model_frames(model: SvmModel | None) -> set[str]:
    meta = model.meta if model is not None and isinstance(model.meta, dict) else {}
    return set(meta.get('frames', []))


def evaluate_frames(frames: Iterable[tuple[Path | None, EvalFrame]],
                    methods: Sequence[str] = METHODS, ranking: str = 'R3',
                    rankings: Sequence[str] = RANKINGS, rankings_method: str = 'M4',
                    max_n: int = 50, sequence: bool = False, progress: bool = False,
                    svm_model_path: str = '', cv: str = 'auto', paper: bool = False,
                    total: int | None = None) -> dict[str, Any]:
    """Run every configuration on every frame and compute the Sec. IV numbers.

    The protocol, on the metrics of :mod:`sdp_ros.evaluation.discovery_metrics`:

    * a candidate is **correct** if its IoU with a ground-truth object is > 0.5 (Pascal); the
      paper fits a bounding rectangle to every candidate mask (the Washington ground truth is
      boxes), which is the main criterion here (``methods``, ``rankings``, ``buckets``); the same
      numbers with mask IoU are under ``mask``;
    * for the top ``n`` candidates of every frame: precision@n = correct / candidates considered,
      recall@n = objects matched by at least one of them / objects; pooled over frames;
      ``auc`` = mean recall over n = 1..``--max-n`` (50), in [0, 1] (the paper prints x 100);
    * ``methods``: M1 colour, M2 depth, M3 RGB-D, M4 late fusion, each ranked with ``--ranking``
      (default R3, the paper's best); ``rankings``: R1, R2, R3, each with ``--rankings-method``
      (default M4), as in the paper's Fig. 6;
    * ``buckets``: the same per number of objects in the frame (2-3, 4-7, 8+), where clutter
      makes the difference;
    * ``over_time`` (sequences: bags, or ``--sequence``): objects discovered over time as in
      Fig. 9 right -- after frame t, the number of distinct ground-truth instances (ids kept
      across the sequence) matched by some top-``max_n`` candidate in frames 0..t.

    Ground truth: every instance of ``EvalFrame.instance_mask`` (frames folders: labels >= 2;
    bags: ``/ground_truth/instance_mask``, the occluding hand of the desk bag included).

    **R3 is never scored on its training frames.** The shipped model
    (``config/discovery_svm.json``) names the frames it was trained on in its ``meta``. ``--cv
    auto`` (default) therefore cross-validates whenever an evaluated frame is one of them: the
    frames are grouped into scenes by camera pose
    (:func:`sdp_ros.evaluation.discovery_pools.scene_groups`), and every frame is ranked by an
    SVM trained exactly like the shipped one on the other scene groups (leave one scene group
    out). ``--cv on`` forces it, ``--cv off`` uses the model and refuses its training frames.
    Several frames folders are evaluated together with ``--extra-frames`` (e.g. ``--frames
    mosd_dev --extra-frames mosd_clutter_dev``). ``--paper`` evaluates the paper's pipeline
    instead of the defaults (plain pool merge, planar patches only, no object hypotheses, the
    paper's 12 R3 features).

    Parameters
    ----------
    frames : iterable of (frames folder or None, EvalFrame)
        The folder names the frame for the model's training list and its support labels.
    methods, ranking, rankings, rankings_method, max_n, sequence
        See ``sdp-evaluate discovery --help``.
    progress : bool
        Progress bars (tqdm, stderr).
    svm_model_path : str
        R3 model ('' = the shipped one).
    cv : str
        'auto', 'on' or 'off' (see above).
    paper : bool
        Evaluate :func:`paper_config` (and the paper's R3 features).
    total : int, optional
        Number of frames, for the progress bar's ETA.

    Returns
    -------
    dict
        The result of :func:`run` plus the curves (``curve_recall``, ``curve_precision``
        arrays in every block) and the ranked candidates (``_ranked``, ``_pools``).
    """
    if max_n < 1:
        raise ValueError(f'max_n must be >= 1, got {max_n}')
    if cv not in ('auto', 'on', 'off'):
        raise ValueError(f"cv must be 'auto', 'on' or 'off', got {cv!r}")
    path = resolve_svm_model_path(svm_model_path) or None
    keys = [(m, ranking) for m in methods] + [(rankings_method, r) for r in rankings]
    need_r3 = any(r == 'R3' for _, r in keys)
    model = SvmModel.load(path) if (need_r3 and path and Path(path).is_file()) else None
    base = paper_config() if paper else DiscoveryConfig()
    names = FEATURE_SETS['paper' if paper else 'default']
    if model is not None and not paper and cv != 'on':
        names = model.feature_names
    pool_methods = sorted({'M3' if m == 'M3' else 'M4' for m, _ in keys})
    bar = _progress_bar(total, 'discovery: candidates') if progress else None

    def tick(fp: FramePools) -> None:
        if bar is not None:
            bar.set_postfix_str(fp.key, refresh=False)
            bar.update(1)

    n_skipped = 0

    def checked() -> Iterator[tuple[Path | None, EvalFrame]]:
        nonlocal n_skipped
        for frames_dir, frame in frames:
            if frame.instance_mask is None:
                n_skipped += 1
                continue
            if frame.intrinsics is None or not frame.metric_depth:
                raise FramesError(f'frame {frame.name}: discovery needs metric depth and '
                                  'intrinsics (object-format frames folder or bag)')
            yield frames_dir, frame

    frame_pools = collect_pools(checked(), replace(base, ranking='R1', top_n=max_n), pool_methods,
                        names if need_r3 else (), tick, pack=True)
    if bar is not None:
        bar.close()
    if not frame_pools:
        raise FramesError('no frames with ground-truth object instances to evaluate')
    trained_on = _model_frames(model)
    overlap = [fp.key for fp in frame_pools if fp.key in trained_on]
    use_cv = need_r3 and (cv == 'on' or paper or (cv == 'auto' and bool(overlap)))
    if need_r3 and not use_cv and overlap:
        raise FramesError(f'{len(overlap)} of these frames trained the R3 model {path} '
                          f'(e.g. {overlap[0]}): use --cv on (or auto) for held-out numbers')
    if need_r3 and not use_cv and model is None:
        raise FramesError('R3 ranking needs the SVM model config/discovery_svm.json '
                          '(or --svm-model, or --cv on)')
    groups = scene_groups([fp.plane for fp in frame_pools], [fp.folder for fp in frame_pools])
    r3_scores: list[dict[str, np.ndarray]] = []
    r3_info: dict[str, Any] = ({'scoring': 'model', 'model': path} if need_r3
                               else {'scoring': 'not used'})
    if use_cv:
        n_groups = len(set(groups))
        if n_groups < 2:
            raise FramesError('cross-validation needs frames of at least 2 scene groups')
        fbar = _progress_bar(n_groups, 'discovery: R3 folds', 'fold') if progress else None

        def fold_tick(grp: int, n_train: int, n_sv: int) -> None:
            if fbar is not None:
                fbar.set_postfix_str(f'group {grp}: {n_train} training frames, {n_sv} SVs',
                                     refresh=False)
                fbar.update(1)

        t0 = time.perf_counter()
        r3_scores, offsets = cross_validate_scores(frame_pools, groups, names,
                                                   fusion_offsets=not paper,
                                                   progress=fold_tick,
                                                   apply_offsets=base.fusion == 'nms')
        if fbar is not None:
            fbar.close()
        r3_info = {'scoring': 'cross-validated, leave one scene group out',
                   'features': 'paper' if paper else 'default', 'n_groups': n_groups,
                   'groups': {fp.key: int(g) for fp, g in zip(frame_pools, groups, strict=True)},
                   'fusion_offsets': {str(g): o for g, o in offsets.items()},
                   'train_s': round(time.perf_counter() - t0, 1)}
    elif need_r3:
        assert model is not None
        for fp in frame_pools:
            r3_scores.append({m: model.predict_proba(
                p.features, p.sources if base.fusion == 'nms' else None) if len(p) and
                              p.features is not None else np.zeros(0)
                              for m, p in fp.pools.items()})

    configs: dict[tuple[str, str], _ConfigResults] = {}
    for key in keys:
        if key not in configs:
            configs[key] = _ConfigResults(replace(base, method=key[0], ranking=key[1], top_n=max_n,
                                        svm_model_path=path))
    n_objects = 0
    for k, fp in enumerate(frame_pools):
        n_objects += len(fp.gt_masks)
        ids = list(range(1, len(fp.gt_masks) + 1))
        gt_boxes = [(int(b[0]), int(b[1]), int(b[2]), int(b[3])) for b in fp.gt_boxes]
        for (m, r), acc in configs.items():
            pm = 'M3' if m == 'M3' else 'M4'
            pool = fp.pools[pm]
            sub = pool.subset(SOURCES[m]) if m in ('M1', 'M2') else pool
            sel = [i for i, s in enumerate(pool.sources) if s in SOURCES[m]]
            t0, c0 = time.perf_counter(), time.process_time()
            scores = r3_scores[k][pm][sel] if r == 'R3' else None
            res = rank_candidates(sub, acc.cfg, scores=scores)
            acc.wall_ms.append(fp.wall_ms[pm] + (time.perf_counter() - t0) * 1e3)
            acc.cpu_ms.append(fp.cpu_ms[pm] + (time.process_time() - c0) * 1e3)
            cands = res.candidates
            acc.n_cands.append(len(cands))
            box = box_iou_matrix([box_xyxy(c.bbox_xywh) for c in cands], gt_boxes)
            mask = mask_iou_matrix(cands, fp.gt_masks)
            acc.frames.append(_FrameIoU(box.reshape(len(cands), len(ids)),
                                        mask.reshape(len(cands), len(ids)), ids))
            acc.ranked.append(cands[:WORST_K])

    def entry(acc: _ConfigResults, sel: Sequence[int] | None = None) -> dict[str, Any]:
        idx = range(len(acc.frames)) if sel is None else sel
        n_gt = sum(len(acc.frames[i].gt_ids) for i in idx)
        d = _block([acc.frames[i].box for i in idx], n_gt, max_n)
        d['mask'] = _block([acc.frames[i].mask for i in idx], n_gt, max_n)
        d['mean_candidates'] = float(np.mean([acc.n_cands[i] for i in idx]))
        if sel is None:
            d['wall_ms_median'] = float(np.median(acc.wall_ms))
            d['cpu_ms_median'] = float(np.median(acc.cpu_ms))
        d['config'] = _label(acc.cfg)
        return d

    buckets: dict[str, Any] = {}
    for name in BUCKETS:
        sel = [i for i, fp in enumerate(frame_pools) if bucket_of(len(fp.gt_masks)) == name]
        if sel:
            buckets[name] = {
                'frames': len(sel), 'objects': sum(len(frame_pools[i].gt_masks) for i in sel),
                'methods': {m: entry(configs[(m, ranking)], sel) for m in methods}}
    main = 'M4' if 'M4' in methods else (methods[0] if methods else None)
    first = configs[(main, ranking)] if main else next(iter(configs.values()))
    r20 = []
    for i, f in enumerate(first.frames):
        hit = (f.box[:WORST_K] > IOU).any(axis=0) if f.box.size else np.zeros(0, bool)
        r20.append((float(hit.mean()) if len(f.gt_ids) else 1.0, -len(f.gt_ids), i))
    worst = [{'frame': frame_pools[i].key, 'objects': len(frame_pools[i].gt_masks),
              f'recall_at_{WORST_K}': rec, 'method': _label(first.cfg)}
             for rec, _, i in sorted(r20)]
    out: dict[str, Any] = {
        'frames': len(frame_pools), 'frames_without_gt': n_skipped, 'objects': n_objects,
        'iou': IOU, 'criterion': 'box IoU > 0.5 (boxes fitted to the masks); mask: mask IoU',
        'max_n': max_n, 'config': 'paper' if paper else 'default', 'r3': r3_info,
        'methods': {m: entry(configs[(m, ranking)]) for m in methods},
        'rankings': {r: entry(configs[(rankings_method, r)]) for r in rankings},
        'buckets': buckets, 'worst_frames': worst,
        '_ranked': first.ranked, '_pools': frame_pools,
    }
    if sequence:
        out['over_time'] = {
            'objects_total': _over_time(first, max_n)['objects_total'],
            'candidates_per_frame': max_n,
            'methods': {m: _over_time(configs[(m, ranking)], max_n) for m in methods}}
    return out
