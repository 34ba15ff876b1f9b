"""Object-discovery evaluation: precision / recall vs number of candidates, AUC (M1-M4, R1-R3).

Pure module (no rclpy); the ``discovery`` subcommand of ``sdp-evaluate``
(:mod:`sdp_ros.evaluation.cli`). Protocol of Sec. IV of the ICRA 2015 late-fusion paper, on the
metrics of :mod:`sdp_ros.evaluation.discovery_metrics`:

* a candidate is **correct** if its IoU with a ground-truth object is > 0.5 (Pascal); the
  paper fits a bounding rectangle to every candidate mask (the Washington ground truth is
  boxes), which is the main criterion here (``methods``, ``rankings``); the same numbers with
  mask IoU are under ``mask``;
* for the top ``n`` candidates of every frame: precision@n = correct / candidates considered,
  recall@n = objects matched by at least one of them / objects; pooled over frames;
  ``auc`` = mean recall over n = 1..``--max-n`` (50), in [0, 1] (the paper prints x 100);
* ``methods``: M1 colour, M2 depth, M3 RGB-D, M4 late fusion, each ranked with ``--ranking``
  (default R3, the paper's best); ``rankings``: R1, R2, R3, each with ``--rankings-method``
  (default M4), as in the paper's Fig. 6;
* ``over_time`` (sequences: bags, or ``--sequence``): objects discovered over time as in
  Fig. 9 right -- after frame t, the number of distinct ground-truth instances (ids kept
  across the sequence) matched by some top-``max_n`` candidate in frames 0..t.

Ground truth: every instance of ``EvalFrame.instance_mask`` (frames folders: labels >= 2;
bags: ``/ground_truth/instance_mask``, the occluding hand of the desk bag included).

**Training / evaluation split.** The shipped R3 model (``config/discovery_svm.json``) was
trained on the *even* frames of mOSD (``learn0, learn2, ...``). ``--split auto`` (default)
therefore evaluates only the *odd* frames of a frames folder whose name contains ``mosd``
and all frames otherwise; ``--split odd|even|all`` overrides (the index is the number in the
frame name; bag frames are numbered 0, 1, ... in order).

Output of :func:`run` (one JSON object): ``frames``, ``objects``, ``split``, ``source``,
``iou``, ``criterion``, ``max_n``, ``methods`` and ``rankings`` (per entry: ``recall_at`` and
``precision_at`` with keys ``"1" "5" "10" "20" "50"``, ``auc``, ``mask`` (the same with mask
IoU), ``mean_candidates``, ``wall_ms_median``, ``cpu_ms_median``, ``config``) and, for
sequences, ``over_time``. With ``--out DIR`` also ``discovery_curves.json`` (recall and
precision for n = 1..max_n) and ``discovery_recall.png``.
"""
from __future__ import annotations

import argparse
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
import math
from pathlib import Path
import re
import time
from typing import Any

import numpy as np

from sdp_ros.algorithms.discovery import (
    METHODS,
    RANKINGS,
    DiscoveryConfig,
    discover_objects,
)
from sdp_ros.algorithms.discovery_ranking import resolve_svm_model_path
from sdp_ros.data.frames import EvalFrame, FramesError
from sdp_ros.evaluation.common import output_dir, pyplot, save_figure, write_json
from sdp_ros.evaluation.common import progress as progress_line
from sdp_ros.evaluation.discovery_metrics import box_iou_matrix, mask_iou_matrix

__all__ = [
    'KS',
    'add_arguments',
    'evaluate_frames',
    'plot_results',
    'pooled_curves',
    'resolve_svm_model_path',
    'run',
    'select_split',
]

KS = (1, 5, 10, 20, 50)
IOU = 0.5


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``sdp-evaluate discovery`` (besides the common ones)."""
    parser.add_argument('--split', choices=('auto', 'odd', 'even', 'all'), default='auto',
                        help="frames evaluated by index parity; 'auto' = odd for a frames "
                             "folder named like mosd (the R3 SVM was trained on the even "
                             "mOSD frames), else all")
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
    parser.add_argument('--threads', type=int, default=1,
                        help='cv2.setNumThreads for the run (default 1: one core)')


# --------------------------------------------------------------------------- pieces





def _frame_index(name: str, position: int) -> int:
    digits = re.findall(r'\d+', name)
    return int(digits[-1]) if digits else position


def select_split(frames: Iterable[EvalFrame], split: str, bag: bool = False
                 ) -> Iterable[EvalFrame]:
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


def resolve_split(split: str, frames_dir: Path | None) -> str:
    """``'auto'`` -> ``'odd'`` for a frames folder whose name contains 'mosd', else 'all'."""
    if split != 'auto':
        return split
    if frames_dir is not None and 'mosd' in Path(frames_dir).resolve().name.lower():
        return 'odd'
    return 'all'


def _gt_instances(frame: EvalFrame) -> tuple[list[int], list[np.ndarray]]:
    inst = frame.instance_mask
    if inst is None:
        return [], []
    ids = [int(k) for k in np.unique(inst) if k > 0]
    return ids, [inst == k for k in ids]


def _xyxy(box_xywh: Sequence[int]) -> tuple[int, int, int, int]:
    x, y, w, h = (int(v) for v in box_xywh)
    return (x, y, x + w - 1, y + h - 1)


def _gt_box(mask: np.ndarray) -> tuple[int, int, int, int]:
    ys = np.flatnonzero(mask.any(axis=1))
    xs = np.flatnonzero(mask.any(axis=0))
    return (int(xs[0]), int(ys[0]), int(xs[-1]), int(ys[-1]))


@dataclass
class _FrameIoU:
    """Per frame and configuration: IoU matrices (candidates x GT objects)."""

    box: np.ndarray
    mask: np.ndarray
    gt_ids: list[int]


@dataclass
class _Acc:
    cfg: DiscoveryConfig
    frames: list[_FrameIoU] = field(default_factory=list)
    wall_ms: list[float] = field(default_factory=list)
    cpu_ms: list[float] = field(default_factory=list)
    n_cands: list[int] = field(default_factory=list)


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
    ks = [k for k in KS if k <= max_n]
    return {'recall_at': {str(k): float(rec[k - 1]) for k in ks},
            'precision_at': {str(k): float(prec[k - 1]) for k in ks},
            'auc': float(rec.mean()),
            'curve_recall': rec, 'curve_precision': prec}


def _over_time(acc: _Acc, max_n: int) -> dict[str, Any]:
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


def evaluate_frames(frames: Iterable[EvalFrame], methods: Sequence[str] = METHODS,
                    ranking: str = 'R3', rankings: Sequence[str] = RANKINGS,
                    rankings_method: str = 'M4', max_n: int = 50,
                    sequence: bool = False, progress: bool = False,
                    svm_model_path: str = '') -> dict[str, Any]:
    """Run every configuration on every frame and compute the Sec. IV numbers.

    Returns the result of :func:`run` plus the curves (``curve_recall``, ``curve_precision``
    arrays in every block).
    """
    if max_n < 1:
        raise ValueError(f'max_n must be >= 1, got {max_n}')
    model = resolve_svm_model_path(svm_model_path) or None
    configs: dict[tuple[str, str], _Acc] = {}
    for key in [(m, ranking) for m in methods] + [(rankings_method, r) for r in rankings]:
        if key not in configs:
            configs[key] = _Acc(DiscoveryConfig(method=key[0], ranking=key[1], top_n=max_n,
                                                svm_model_path=model))
    n_frames = n_objects = 0
    skipped = 0
    for frame in frames:
        if frame.instance_mask is None:
            skipped += 1
            continue
        if frame.intrinsics is None or not frame.metric_depth:
            raise FramesError(f'frame {frame.name}: discovery needs metric depth and '
                              'intrinsics (object-format frames folder or bag)')
        ids, gts = _gt_instances(frame)
        gt_boxes = [_gt_box(g) for g in gts]
        n_frames += 1
        n_objects += len(ids)
        line = []
        for acc in configs.values():
            t0, c0 = time.perf_counter(), time.process_time()
            res = discover_objects(frame.color_bgr, frame.depth_m, frame.intrinsics, acc.cfg)
            acc.wall_ms.append((time.perf_counter() - t0) * 1e3)
            acc.cpu_ms.append((time.process_time() - c0) * 1e3)
            cands = res.candidates
            acc.n_cands.append(len(cands))
            box = box_iou_matrix([_xyxy(c.bbox_xywh) for c in cands], gt_boxes)
            mask = mask_iou_matrix(cands, gts)
            acc.frames.append(_FrameIoU(box.reshape(len(cands), len(ids)),
                                        mask.reshape(len(cands), len(ids)), ids))
            if progress:
                hit = int((box[:10] > IOU).any(axis=0).sum()) if box.size else 0
                line.append(f'{_label(acc.cfg)} {hit}/{len(ids)}')
        if progress:
            progress_line('discovery',
                          f'{n_frames:3d} {frame.name}: recall@10 ' + ', '.join(line))
    if n_frames == 0:
        raise FramesError('no frames with ground-truth object instances to evaluate')

    def entry(acc: _Acc) -> dict[str, Any]:
        d = _block([f.box for f in acc.frames], n_objects, max_n)
        d['mask'] = _block([f.mask for f in acc.frames], n_objects, max_n)
        d['mean_candidates'] = float(np.mean(acc.n_cands))
        d['wall_ms_median'] = float(np.median(acc.wall_ms))
        d['cpu_ms_median'] = float(np.median(acc.cpu_ms))
        d['config'] = _label(acc.cfg)
        return d

    out: dict[str, Any] = {
        'frames': n_frames, 'frames_without_gt': skipped, 'objects': n_objects,
        'iou': IOU, 'criterion': 'box IoU > 0.5 (boxes fitted to the masks); mask: mask IoU',
        'max_n': max_n,
        'methods': {m: entry(configs[(m, ranking)]) for m in methods},
        'rankings': {r: entry(configs[(rankings_method, r)]) for r in rankings},
    }
    if sequence:
        first = next(iter(configs.values()))
        out['over_time'] = {
            'objects_total': _over_time(first, max_n)['objects_total'],
            'candidates_per_frame': max_n,
            'methods': {m: _over_time(configs[(m, ranking)], max_n) for m in methods}}
    return out


# --------------------------------------------------------------------------- output


def _strip(result: dict[str, Any]) -> dict[str, Any]:
    """The result without the curve arrays, floats rounded (what stdout gets)."""
    def clean(obj: Any) -> Any:
        if isinstance(obj, dict):
            return {k: clean(v) for k, v in obj.items() if not k.startswith('curve_')}
        if isinstance(obj, list):
            return [clean(v) for v in obj]
        if isinstance(obj, float):
            return obj if math.isnan(obj) else round(obj, 4)
        return obj
    return clean(result)


def _curves(result: dict[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for group in ('methods', 'rankings'):
        out[group] = {}
        for name, d in result[group].items():
            out[group][name] = {
                'n': list(range(1, len(d['curve_recall']) + 1)),
                'recall': [round(float(v), 6) for v in d['curve_recall']],
                'precision': [round(float(v), 6) for v in d['curve_precision']],
                'mask_recall': [round(float(v), 6) for v in d['mask']['curve_recall']],
                'mask_precision': [round(float(v), 6) for v in d['mask']['curve_precision']]}
    return out


def plot_results(result: dict[str, Any], path: str | Path, title: str = '') -> Path:
    """Recall / precision vs number of candidates (paper Figs. 6, 8, 9) as one PNG."""
    plt = pyplot()

    panels = 4 if 'over_time' in result else 3
    fig, axes = plt.subplots(1, panels, figsize=(4.1 * panels, 3.6), dpi=80)
    n = np.arange(1, result['max_n'] + 1)
    for ax, group, key, ylab in ((axes[0], 'methods', 'curve_recall', 'recall'),
                                 (axes[1], 'methods', 'curve_precision', 'precision'),
                                 (axes[2], 'rankings', 'curve_recall', 'recall')):
        for name, d in result[group].items():
            lw = 2.2 if name in ('M4', 'R3') else 1.3
            ax.plot(n, d[key], lw=lw, label=f"{d['config']} (AUC {100 * d['auc']:.0f})")
        ax.set_xlabel('number of candidates')
        ax.set_ylabel(ylab)
        ax.set_ylim(0, 1.02)
        ax.set_xlim(1, result['max_n'])
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc='lower right' if ylab == 'recall' else 'upper right')
    axes[0].set_title('recall, box IoU > 0.5', fontsize=9)
    axes[1].set_title('precision, box IoU > 0.5', fontsize=9)
    axes[2].set_title('rankings (recall)', fontsize=9)
    if 'over_time' in result:
        ax = axes[3]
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


def run(args: argparse.Namespace, frames: Iterable[EvalFrame]) -> dict[str, Any]:
    """``sdp-evaluate discovery``: evaluate, write curves / plot to ``--out``, return scalars."""
    import cv2

    frames_dir = getattr(args, 'frames', None)
    bag = getattr(args, 'bag', None)
    split = resolve_split(getattr(args, 'split', 'auto'), frames_dir)
    sequence = getattr(args, 'sequence', None)
    if sequence is None:
        sequence = bag is not None
    old_threads = cv2.getNumThreads()
    cv2.setNumThreads(int(getattr(args, 'threads', 1)))
    try:
        result = evaluate_frames(
            select_split(frames, split, bag=bag is not None),
            methods=list(getattr(args, 'methods', None) or METHODS),
            ranking=getattr(args, 'ranking', 'R3'),
            rankings=list(getattr(args, 'rankings', RANKINGS)),
            rankings_method=getattr(args, 'rankings_method', 'M4'),
            max_n=int(getattr(args, 'max_n', 50)), sequence=bool(sequence), progress=True,
            svm_model_path=str(getattr(args, 'svm_model', '') or ''))
    finally:
        cv2.setNumThreads(old_threads)
    src = bag if bag is not None else frames_dir
    result['split'] = split
    result['source'] = str(src) if src is not None else None
    out_dir = output_dir(args)
    if out_dir is not None:
        write_json(out_dir / 'discovery_curves.json',
                   {'source': result['source'], 'frames': result['frames'], **_curves(result)})
        plot_results(result, out_dir / 'discovery_recall.png',
                     f'{Path(str(src)).name}: {result["frames"]} frames ({split}), '
                     f'{result["objects"]} objects')
    return _strip(result)
