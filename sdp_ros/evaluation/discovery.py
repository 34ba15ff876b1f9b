"""Object-discovery evaluation: recall / precision vs number of candidates, AUC (M1-M4, R1-R3).

Pure module (no rclpy); the ``discovery`` subcommand of ``sdp-evaluate``
(:mod:`sdp_ros.evaluation.cli`). Protocol of Sec. IV of the ICRA 2015 late-fusion paper, on the
metrics of :mod:`sdp_ros.evaluation.discovery_metrics`:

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

**R3 is never scored on its training frames.** The shipped model (``config/discovery_svm.json``)
names the frames it was trained on in its ``meta``. ``--cv auto`` (default) therefore
cross-validates whenever an evaluated frame is one of them: the frames are grouped into
scenes by camera pose (:func:`sdp_ros.evaluation.discovery_training.scene_groups`), and every
frame is ranked by an SVM trained exactly like the shipped one on the other scene groups
(leave one scene group out). ``--cv on`` forces it, ``--cv off`` uses the model and refuses
its training frames. Several frames folders are evaluated together with ``--extra-frames``
(e.g. ``--frames mosd_dev --extra-frames mosd_clutter_dev``). ``--paper`` evaluates the paper's
pipeline instead of the defaults (plain pool merge, planar patches only, no object
hypotheses, the paper's 12 R3 features).

Output of :func:`run` (one JSON object): ``frames``, ``objects``, ``split``, ``source``,
``iou``, ``criterion``, ``max_n``, ``r3`` (how R3 was scored: ``model`` or ``cross-validated``
with the folds), ``config`` (``default`` or ``paper``), ``methods`` and ``rankings`` (per
entry: ``recall_at`` and ``precision_at`` with keys ``"1" "5" "10" "20" "50"``, ``auc``,
``mask`` (the same with mask IoU), ``mean_candidates``, ``wall_ms_median``,
``cpu_ms_median`` (the candidate generation of the pool it came from -- M1 and M2 share the M4
pool -- plus its ranking), ``config``; with ``--max-n`` above 50 also the recall at
``max_n``, e.g. the recall of the whole pool with ``--max-n 400``), ``buckets``
(``frames``, ``objects`` and ``methods`` per bucket), ``worst_frames`` and, for sequences,
``over_time``. A progress bar with ETA runs on stderr, and a summary table is printed there
at the end. With ``--out DIR`` also
``discovery_curves.json`` (recall and precision for n = 1..max_n, per method and bucket),
``discovery_recall.png`` and ``worst_frames/*.png`` (the ``--worst`` frames with the lowest
recall@20 of M4, or of the first method without M4: ground-truth boxes green when found, red
when missed, and the top-20 candidate contours coloured by source with their ranks).
"""
from __future__ import annotations

import argparse
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, field, replace
import math
from pathlib import Path
import re
import sys
import time
from typing import Any

import numpy as np

from sdp_ros.algorithms.camera import Intrinsics
from sdp_ros.algorithms.discovery import (
    METHODS,
    RANKINGS,
    SOURCES,
    DiscoveryConfig,
    rank_candidates,
)
from sdp_ros.algorithms.discovery_ranking import SvmModel, resolve_svm_model_path
from sdp_ros.data.frames import EvalFrame, FramesError, iter_frames_folder
from sdp_ros.evaluation.common import output_dir, pyplot, save_figure, write_json
from sdp_ros.evaluation.discovery_metrics import box_iou_matrix, mask_iou_matrix
from sdp_ros.evaluation.discovery_training import (
    FEATURE_SETS,
    FramePools,
    collect_pools,
    cross_validate_scores,
    scene_groups,
)

__all__ = [
    'BUCKETS',
    'KS',
    'add_arguments',
    'bucket_of',
    'evaluate_frames',
    'paper_config',
    'plot_results',
    'pooled_curves',
    'resolve_svm_model_path',
    'run',
    'select_split',
]

KS = (1, 5, 10, 20, 50)
IOU = 0.5
#: Object-count buckets: name -> (min, max) objects in the frame.
BUCKETS = {'2-3': (2, 3), '4-7': (4, 7), '8+': (8, 10 ** 9)}
#: Candidates per frame in the worst-frame overlays (and their ranking criterion).
WORST_K = 20


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``sdp-evaluate discovery`` (besides the common ones)."""
    parser.add_argument('--extra-frames', nargs='+', type=Path, default=[],
                        help='more frames folders evaluated together with --frames')
    parser.add_argument('--split', choices=('all', 'odd', 'even'), default='all',
                        help='frames evaluated by the parity of the number in their name '
                             '(bags: position); default all')
    parser.add_argument('--cv', choices=('auto', 'on', 'off'), default='auto',
                        help="R3 scoring: 'on' = scene-disjoint cross-validation (an SVM per "
                             "held-out scene group), 'off' = the model (refused on its "
                             "training frames), 'auto' = 'on' exactly when some frame trained "
                             'the model')
    parser.add_argument('--paper', action='store_true',
                        help="the paper's pipeline: plain pool merge, planar patches only, no "
                             'object hypotheses, the 12 paper features (R3 cross-validated)')
    parser.add_argument('--methods', nargs='+', choices=METHODS, default=list(METHODS),
                        help='segmentations compared (default M1 M2 M3 M4)')
    parser.add_argument('--ranking', choices=RANKINGS, default='R3',
                        help='ranking used for the methods (default R3)')
    parser.add_argument('--rankings', nargs='*', choices=RANKINGS, default=list(RANKINGS),
                        help='rankings compared with --rankings-method (default R1 R2 R3)')
    parser.add_argument('--rankings-method', choices=METHODS, default='M4',
                        help='segmentation used for the ranking comparison (default M4)')
    parser.add_argument('--max-n', type=int, default=50,
                        help='candidates per frame evaluated (curves 1..max_n, AUC)')
    seq = parser.add_mutually_exclusive_group()
    seq.add_argument('--sequence', dest='sequence', action='store_true', default=None,
                     help='objects-over-time analysis (instance ids consistent across '
                          'frames; default: only for bags)')
    seq.add_argument('--no-sequence', dest='sequence', action='store_false')
    parser.add_argument('--svm-model', default='',
                        help="R3 model JSON (default '': the installed package's "
                             'config/discovery_svm.json, else the source tree)')
    parser.add_argument('--worst', type=int, default=6,
                        help='overlays of this many worst frames under --out (default 6)')
    parser.add_argument('--threads', type=int, default=1,
                        help='cv2.setNumThreads for the run (default 1: one core)')


# --------------------------------------------------------------------------- pieces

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


def _frame_index(name: str, position: int) -> int:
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
        idx = pos if bag else _frame_index(f.name, pos)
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


def _xyxy(box_xywh: Sequence[int]) -> tuple[int, int, int, int]:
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
        'auto', 'on' or 'off' (see the module docstring).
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
                                                   progress=fold_tick)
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
            r3_scores.append({m: model.predict_proba(p.features, p.sources) if len(p) and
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
            box = box_iou_matrix([_xyxy(c.bbox_xywh) for c in cands], gt_boxes)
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


# --------------------------------------------------------------------------- output


def _strip(result: dict[str, Any]) -> dict[str, Any]:
    """The result without the curve arrays and private keys, floats rounded (stdout)."""
    def clean(obj: Any) -> Any:
        if isinstance(obj, dict):
            return {k: clean(v) for k, v in obj.items()
                    if not k.startswith('curve_') and not k.startswith('_')}
        if isinstance(obj, list):
            return [clean(v) for v in obj]
        if isinstance(obj, float):
            return obj if math.isnan(obj) else round(obj, 4)
        return obj
    return clean(result)


def _curve_entry(d: dict[str, Any]) -> dict[str, Any]:
    return {'n': list(range(1, len(d['curve_recall']) + 1)),
            'recall': [round(float(v), 6) for v in d['curve_recall']],
            'precision': [round(float(v), 6) for v in d['curve_precision']],
            'mask_recall': [round(float(v), 6) for v in d['mask']['curve_recall']],
            'mask_precision': [round(float(v), 6) for v in d['mask']['curve_precision']]}


def _curves(result: dict[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for group in ('methods', 'rankings'):
        out[group] = {name: _curve_entry(d) for name, d in result[group].items()}
    out['buckets'] = {b: {name: _curve_entry(d) for name, d in v['methods'].items()}
                      for b, v in result.get('buckets', {}).items()}
    return out


def summary_table(result: dict[str, Any]) -> str:
    """Plain-text table of recall@k and AUC per method, ranking and bucket."""
    ks = [k for k in KS if k <= result['max_n']]
    head = f"{'':16s}" + ''.join(f'{"R@" + str(k):>7s}' for k in ks) + f'{"AUC":>7s}' + \
        f'{"ms":>7s}'
    lines = [f"discovery: {result['frames']} frames, {result['objects']} objects, box IoU > "
             f"0.5, {result['config']} config, R3 {result['r3']['scoring']}", head]

    def row(name: str, d: dict[str, Any]) -> str:
        ms = d.get('cpu_ms_median')
        return f'{name:16s}' + ''.join(f"{d['recall_at'][str(k)]:7.3f}" for k in ks) + \
            f"{d['auc']:7.3f}" + (f'{ms:7.0f}' if ms is not None else '')

    for d in result['methods'].values():
        lines.append(row(d['config'], d))
    for d in result['rankings'].values():
        lines.append(row(d['config'] + ' (rank)', d))
    for b, v in result.get('buckets', {}).items():
        lines.append(f"objects {b}: {v['frames']} frames, {v['objects']} objects")
        for d in v['methods'].values():
            lines.append(row('  ' + d['config'], d))
    worst = result.get('worst_frames', [])[:5]
    if worst:
        lines.append('worst frames (recall@20 of ' + worst[0]['method'] + '): ' + ', '.join(
            f"{w['frame']} {w['recall_at_20']:.2f} ({w['objects']} obj.)" for w in worst))
    return '\n'.join(lines)


def plot_results(result: dict[str, Any], path: str | Path, title: str = '') -> Path:
    """Recall / precision vs number of candidates (paper Figs. 6, 8, 9) and recall per
    object-count bucket, as one PNG."""
    plt = pyplot()

    buckets = result.get('buckets', {})
    panels = 3 + len(buckets) + (1 if 'over_time' in result else 0)
    fig, axes = plt.subplots(1, panels, figsize=(4.1 * panels, 3.6), dpi=80)
    axes = np.atleast_1d(axes)
    n = np.arange(1, result['max_n'] + 1)
    spec = [(axes[0], result['methods'], 'curve_recall', 'recall', 'recall, box IoU > 0.5'),
            (axes[1], result['methods'], 'curve_precision', 'precision',
             'precision, box IoU > 0.5'),
            (axes[2], result['rankings'], 'curve_recall', 'recall', 'rankings (recall)')]
    for j, (b, v) in enumerate(buckets.items()):
        spec.append((axes[3 + j], v['methods'], 'curve_recall', 'recall',
                     f"{b} objects ({v['frames']} frames)"))
    for ax, group, key, ylab, ttl in spec:
        for name, d in group.items():
            lw = 2.2 if name in ('M4', 'R3') else 1.3
            ax.plot(n, d[key], lw=lw, label=f"{d['config']} (AUC {100 * d['auc']:.0f})")
        ax.set_xlabel('number of candidates')
        ax.set_ylabel(ylab)
        ax.set_ylim(0, 1.02)
        ax.set_xlim(1, result['max_n'])
        ax.grid(alpha=0.3)
        if group:
            ax.legend(fontsize=7, loc='lower right' if ylab == 'recall' else 'upper right')
        ax.set_title(ttl, fontsize=9)
    if 'over_time' in result:
        ax = axes[-1]
        ot = result['over_time']
        styles = {'M1': '--', 'M2': ':', 'M3': '-.', 'M4': '-'}
        for name, d in ot['methods'].items():  # equal curves stay visible by line style
            ax.step(np.arange(1, len(d['discovered']) + 1), d['discovered'], where='post',
                    ls=styles.get(name, '-'), lw=2.4 if name == 'M4' else 1.6,
                    label=f"{name} ({d['discovered'][-1]}/{ot['objects_total']})")
        ax.axhline(ot['objects_total'], color='k', lw=0.8, ls='--')
        ax.set_ylim(0, ot['objects_total'] + 0.5)
        ax.yaxis.get_major_locator().set_params(integer=True)
        ax.set_xlabel('frame')
        ax.set_ylabel('objects discovered')
        ax.set_title(f"over time (top {ot['candidates_per_frame']}/frame)", fontsize=9)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc='lower right')
    return save_figure(fig, path, title)


_SOURCE_BGR = {'M1': (0, 165, 255), 'M2': (255, 255, 0), 'M3': (255, 0, 255)}


def draw_worst_frame(bgr: np.ndarray, gt_boxes: np.ndarray, cands: Sequence[Any],
                     title: str) -> np.ndarray:
    """Overlay: ground-truth boxes (green found by a top candidate, red missed), candidate
    contours coloured by source (M1 orange, M2 cyan, M3 magenta) with their ranks."""
    import cv2

    out = bgr.copy()
    gtb = [(int(b[0]), int(b[1]), int(b[2]), int(b[3])) for b in gt_boxes]
    found: list[bool] = [False] * len(gtb)
    if len(cands) and gtb:
        iou = box_iou_matrix([_xyxy(c.bbox_xywh) for c in cands], gtb)
        found = np.asarray((iou > IOU).any(axis=0)).tolist()
    for c in reversed(list(cands)):
        m = np.ascontiguousarray(c.mask, dtype=np.uint8)
        cnts, _ = cv2.findContours(m, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
        cv2.drawContours(out, cnts, -1, _SOURCE_BGR.get(c.source, (0, 255, 0)), 1,
                         cv2.LINE_AA)
    for c in cands:
        x, y, _, _ = c.bbox_xywh
        cv2.putText(out, str(c.rank), (int(x) + 2, int(y) + 12), cv2.FONT_HERSHEY_SIMPLEX,
                    0.4, (255, 255, 255), 2, cv2.LINE_AA)
        cv2.putText(out, str(c.rank), (int(x) + 2, int(y) + 12), cv2.FONT_HERSHEY_SIMPLEX,
                    0.4, (0, 0, 0), 1, cv2.LINE_AA)
    for b, f in zip(gt_boxes, found, strict=True):
        cv2.rectangle(out, (int(b[0]), int(b[1])), (int(b[2]), int(b[3])),
                      (0, 200, 0) if f else (0, 0, 255), 2)
    cv2.rectangle(out, (0, 0), (out.shape[1], 18), (0, 0, 0), -1)
    cv2.putText(out, title, (4, 13), cv2.FONT_HERSHEY_SIMPLEX, 0.42, (255, 255, 255), 1,
                cv2.LINE_AA)
    return out


def _write_worst(result: dict[str, Any], frames: dict[str, np.ndarray], out_dir: Path,
                 n: int) -> list[str]:
    import cv2

    pool_of = {fp.key: (i, fp) for i, fp in enumerate(result['_pools'])}
    d = out_dir / 'worst_frames'
    d.mkdir(parents=True, exist_ok=True)
    written = []
    for rank, w in enumerate(result['worst_frames'][:n], start=1):
        i, fp = pool_of[w['frame']]
        bgr = frames.get(w['frame'])
        if bgr is None:
            continue
        title = (f"{w['frame']}: {w['method']} recall@{WORST_K} {w['recall_at_20']:.2f} "
                 f"of {w['objects']} objects (green found, red missed)")
        img = draw_worst_frame(bgr, fp.gt_boxes, result['_ranked'][i], title)
        p = d / f"{rank:02d}_{w['frame'].replace('/', '_')}.png"
        cv2.imwrite(str(p), img)
        written.append(str(p))
    return written


def _count_frames(dirs: Sequence[Path], limit: int | None, split: str) -> int | None:
    total = 0
    for d in dirs:
        names = [p.name[:-len('_rgb.png')] for p in Path(d).glob('*_rgb.png')]
        if limit is not None:
            names = sorted(names)[:limit]
        if split != 'all':
            want = 1 if split == 'odd' else 0
            names = [n for k, n in enumerate(names) if _frame_index(n, k) % 2 == want]
        total += len(names)
    return total


def run(args: argparse.Namespace, frames: Iterable[EvalFrame]) -> dict[str, Any]:
    """``sdp-evaluate discovery``: evaluate, write curves / plot to ``--out``, return scalars."""
    import cv2

    frames_dir = getattr(args, 'frames', None)
    extra = [Path(p) for p in (getattr(args, 'extra_frames', None) or [])]
    bag = getattr(args, 'bag', None)
    split = getattr(args, 'split', 'all')
    if split == 'auto':
        split = 'all'
    sequence = getattr(args, 'sequence', None)
    if sequence is None:
        sequence = bag is not None
    max_n = int(getattr(args, 'max_n', 50))
    if max_n < 1:
        raise ValueError(f'max_n must be >= 1, got {max_n}')
    limit = getattr(args, 'limit', None)
    keep: dict[str, np.ndarray] = {}  # colour images, for the worst-frame overlays

    def tagged() -> Iterator[tuple[Path | None, EvalFrame]]:
        main_dir = Path(frames_dir) if frames_dir is not None else None
        for f in select_split(frames, split, bag=bag is not None):
            keep[f'{main_dir.name}/{f.name}' if main_dir else f.name] = f.color_bgr
            yield main_dir, f
        for d in extra:
            for f in select_split(iter_frames_folder(d, limit), split):
                keep[f'{d.name}/{f.name}'] = f.color_bgr
                yield d, f

    total = None
    if bag is None and frames_dir is not None:
        total = _count_frames([Path(frames_dir)] + extra, limit, split)
    old_threads = cv2.getNumThreads()
    cv2.setNumThreads(int(getattr(args, 'threads', 1)))
    try:
        result = evaluate_frames(
            tagged(), methods=list(getattr(args, 'methods', None) or METHODS),
            ranking=getattr(args, 'ranking', 'R3'),
            rankings=list(getattr(args, 'rankings', RANKINGS)),
            rankings_method=getattr(args, 'rankings_method', 'M4'),
            max_n=max_n, sequence=bool(sequence), progress=True,
            svm_model_path=str(getattr(args, 'svm_model', '') or ''),
            cv=getattr(args, 'cv', 'auto'), paper=bool(getattr(args, 'paper', False)),
            total=total)
    finally:
        cv2.setNumThreads(old_threads)
    src = bag if bag is not None else frames_dir
    result['split'] = split
    result['source'] = [str(src)] + [str(p) for p in extra] if extra else (
        str(src) if src is not None else None)
    out_dir = output_dir(args)
    if out_dir is not None:
        write_json(out_dir / 'discovery_curves.json',
                   {'source': result['source'], 'frames': result['frames'], **_curves(result)})
        names = ', '.join(Path(str(s)).name for s in ([src] + extra))
        plot_results(result, out_dir / 'discovery_recall.png',
                     f'{names}: {result["frames"]} frames ({split}), '
                     f'{result["objects"]} objects, {result["config"]} config')
        result['worst_frame_overlays'] = _write_worst(result, keep, out_dir,
                                                      int(getattr(args, 'worst', 6)))
    print(summary_table(result), file=sys.stderr)
    return _strip(result)



# --------------------------------------------------------------------------- segments figure

def _frame_intrinsics(folder: Path, frame: EvalFrame) -> Intrinsics:
    """The frame's intrinsics, else the folder's per-frame ``camera.json``, else the nodes'
    fallback ``fx = fy = 0.8 W``."""
    import json

    if frame.intrinsics is not None:
        return Intrinsics(*frame.intrinsics)
    cam = folder / 'camera.json'
    if cam.is_file():
        d = json.loads(cam.read_text()).get(frame.name)
        if d:
            return Intrinsics(float(d['fx']), float(d['fy']), float(d['cx']), float(d['cy']))
    h, w = frame.depth_m.shape
    return Intrinsics(0.8 * w, 0.8 * w, (w - 1) / 2.0, (h - 1) / 2.0)


def segments_figure(items: Sequence[tuple[Path, EvalFrame]], path: str | Path,
                    cfg: DiscoveryConfig | None = None, width: int = 256) -> Path:
    """Rows of: colour with the 10 best M4 candidates, M1 segments, M2 convex groups, M3
    supervoxels and their groups (random colours, black = no segment), each ``width`` px
    wide. Works on unlabelled frames (e.g. the RealSense tabletop set)."""
    import cv2

    from sdp_ros.algorithms.discovery import _segmentations, discover_objects
    from sdp_ros.algorithms.supervoxels import supervoxel_segmentation

    cfg = cfg or DiscoveryConfig()

    def colours(lab: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
        lut = np.random.default_rng(1).integers(40, 255, (int(lab.max()) + 1, 3)).astype(
            np.uint8)
        lut[0] = 0
        return cv2.resize(lut[lab], (shape[1], shape[0]), interpolation=cv2.INTER_NEAREST)

    def titled(img: np.ndarray, text: str) -> np.ndarray:
        h = int(round(img.shape[0] * width / img.shape[1]))
        out = cv2.resize(img, (width, h), interpolation=cv2.INTER_AREA)
        cv2.rectangle(out, (0, 0), (width, 16), (0, 0, 0), -1)
        cv2.putText(out, text, (3, 12), cv2.FONT_HERSHEY_SIMPLEX, 0.38, (255, 255, 255), 1,
                    cv2.LINE_AA)
        return out

    rows = []
    for folder, fr in items:
        intr = _frame_intrinsics(folder, fr)
        bgr, depth = fr.color_bgr, fr.depth_m
        h, w = bgr.shape[:2]
        work = (max(1, round(h * cfg.work_scale)), max(1, round(w * cfg.work_scale)))
        res = discover_objects(bgr, depth, intr, replace(cfg, top_n=10))
        top = draw_worst_frame(bgr, np.zeros((0, 4)), res.candidates, '')
        segs = {s.source: s for s in _segmentations(('M1', 'M2'), bgr, depth, intr, cfg, work)}
        m3 = supervoxel_segmentation(bgr, depth, intr, cfg.supervoxel, out_shape=work)
        tiles = [titled(top, f'{folder.name}/{fr.name}: top 10 M4 candidates'),
                 titled(colours(segs['M1'].glue[0], (h, w)),
                        f"M1 Felzenszwalb: {int(segs['M1'].glue[0].max())} segments")]
        g2 = segs['M2'].single[0] if segs['M2'].single else segs['M2'].glue[0]
        tiles.append(titled(colours(g2, (h, w)), f'M2 convex groups: {len(np.unique(g2)) - 1}'))
        tiles.append(titled(colours(m3.patches, (h, w)),
                            f'M3 supervoxels: {len(np.unique(m3.patches)) - 1}'))
        if m3.groups is not None:
            tiles.append(titled(colours(m3.groups, (h, w)),
                                f'M3 groups: {len(np.unique(m3.groups)) - 1}'))
        rows.append(np.hstack(tiles))
    widest = max(r.shape[1] for r in rows)
    img = np.vstack([np.pad(r, ((0, 0), (0, widest - r.shape[1]), (0, 0))) for r in rows])
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(path), img)
    return path


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m sdp_ros.evaluation.discovery segments --frames DIR[:name,...] ... --out
    PNG``: the :func:`segments_figure` of the named (default: first two) frames of each
    folder."""
    import cv2

    ap = argparse.ArgumentParser(prog='python -m sdp_ros.evaluation.discovery')
    sub = ap.add_subparsers(dest='cmd', required=True)
    s = sub.add_parser('segments', help='figure of the segmentations and the best candidates')
    s.add_argument('--frames', nargs='+', required=True,
                   help='frames folders, each optionally with :name1,name2 (frame names)')
    s.add_argument('--out', type=Path, required=True)
    args = ap.parse_args(argv)
    cv2.setNumThreads(1)
    items = []
    for spec in args.frames:
        folder, _, names = spec.partition(':')
        want = [n for n in names.split(',') if n]
        got = [f for f in iter_frames_folder(Path(folder))
               if (f.name in want if want else True)]
        items += [(Path(folder), f) for f in (got if want else got[:2])]
    print(segments_figure(items, args.out))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
