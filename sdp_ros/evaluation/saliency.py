"""Salient-region evaluation (PR curve, adaptive F-measure, MAE; ablations, baselines).

Pure module (no rclpy); the ``saliency`` subcommand of ``sdp-evaluate``
(:mod:`sdp_ros.evaluation.cli`). Reproduces the protocol of the background-distribution paper (PLOS
ONE 2017):

*Experiments on datasets* (Eqs. 9-13, :mod:`sdp_ros.evaluation.saliency_metrics`)
    For every frame with a non-empty salient ground-truth mask (others are counted in
    ``frames_without_gt``; e.g. the motorcycle stereo bag has none), the maps of the model
    (``full``: the default ``'rgbd'`` model, Eq. 8 with the depth foreground; ``paper``:
    :meth:`BdConfig.paper`, Eqs. 1-8 literally), its ablations (``rs_only``: the primary
    term, Eqs. 1-3 with the depth foreground; ``bd_only``: ``exp(-gamma BD)``, Eqs. 4-7,
    without the depth gate of the combination) and the baselines ``FT`` (Achanta 2009),
    ``SR`` (Hou & Zhang 2007), ``RC`` (Cheng 2011) and
    ``centre`` (a fixed Gaussian centre prior) are scored: PR curve over the fixed thresholds
    0..255, precision / recall / F-measure (zeta^2 = 0.3) at the adaptive threshold
    ``T_a = 2 mean(S)``, and MAE; averaged over frames as in
    :func:`sdp_ros.evaluation.saliency_metrics.evaluate_dataset` (``f_adaptive`` = F of the mean
    adaptive precision and recall). ``per_image`` lists every frame's adaptive F and MAE per
    method, so that failures are visible.

*Robot experiments* (Section 5, Fig. 23), key ``robot``
    On a Bumblebee-style desk bag (frames tagged ``meta['sequence']`` = ``viewpoint``,
    ``illumination``, ``occlusion``; automatically, or with ``--robot`` for any input with
    instance masks), for each BD variant: where the *first focus* of the attention-shift
    sequence lands and how stable the sequence is, per sequence and overall:

    ``first_focus_on_object``
        share of frames whose first focus lies on a GT salient object (more than half of the
        focus region's pixels salient);
    ``first_focus_same_instance``
        share of consecutive frame pairs (within a sequence) whose first foci lie on the same
        GT instance (the focus's instance = the salient instance covering most of it);
    ``order_kendall_tau``
        mean Kendall tau between the GT-instance orders (instances in order of their first
        focus) of consecutive frames, over the instances both orders contain (pairs with at
        least two common instances; ``order_pairs`` of them);
    ``objects_found``
        mean share of the frame's visible salient instances that some focus lies on;
    ``f_adaptive``, ``mae``
        the dataset metrics restricted to the sequence;
    ``bright_dim_same_first_focus`` (illumination sequence)
        share of viewpoints whose bright and dim frames (``frame_index`` i and
        ``i + ceil(n / 2)``) have their first focus on the same GT instance.

    ``stability`` (:func:`stability_analysis`) treats the frames as one stream, as a robot
    sees them, cut into *static segments* (runs of frames with the same sequence and
    illumination; the camera may move within one), once for the per-frame order and once for
    the order of :class:`~sdp_ros.algorithms.focus_tracking.FocusTracker` run over the
    stream: ``static_same_first`` (share of consecutive pairs within segments whose first
    focus stays on the same GT instance), and per *scene change* (segment boundary) the
    re-target latency: frames from the change until the first focus is on the new segment's
    target, the GT instance the per-frame model finds most salient over that segment (the
    highest mean of its best focus's score, 0 in frames where no focus is on it), 0 = at the
    change frame, None = never in the segment. For the tracker also
    ``id_kept`` (pairs within segments on the same GT instance with the same focus id) and
    ``id_changed`` (consecutive pairs on different GT instances with different ids).

Output (``run``): one JSON-able dict ``{'frames', 'frames_without_gt', 'methods': {name:
{'f_adaptive', 'p_adaptive', 'r_adaptive', 'f_adaptive_per_image', 'f_max', 'mae',
'ms_median'}}, 'per_image': [...], 'robot'?: {...}}``. With ``--out DIR`` also
``saliency_pr_curves.json`` (mean precision / recall at the 256 thresholds per method),
``saliency_pr.png`` (PR curves, adaptive P/R/F bars, MAE bars like the paper's Figs. 15-17),
``saliency_per_image.csv`` and ``saliency_worst.png`` (the frames where ``full`` scores worst:
colour, depth, ground truth and the maps).
"""
from __future__ import annotations

import argparse
from collections import Counter
from collections.abc import Iterable, Sequence
import csv
from dataclasses import dataclass, field, replace
import math
from pathlib import Path
import time
from typing import Any

import cv2
import numpy as np

from sdp_ros.algorithms.bd_saliency import BdConfig, BdResult, compute_saliency
from sdp_ros.algorithms.focus_tracking import FocusTracker
from sdp_ros.data.frames import EvalFrame, FramesError
from sdp_ros.evaluation import saliency_baselines as baselines
from sdp_ros.evaluation.common import output_dir, pyplot, save_figure, write_json
from sdp_ros.evaluation.common import progress as progress_line
from sdp_ros.evaluation.saliency_metrics import (
    ZETA2,
    ImageScores,
    aggregate_scores,
    evaluate_image,
)

__all__ = [
    'BD_METHODS',
    'BASELINES',
    'METHODS',
    'add_arguments',
    'aggregate',
    'bd_config',
    'focus_instances',
    'kendall_tau',
    'plot_results',
    'plot_worst',
    'robot_analysis',
    'run',
    'stability_analysis',
    'worst_frames',
    'write_per_image_csv',
]

BD_METHODS = ('full', 'paper', 'rs_only', 'bd_only')
BASELINES = {
    'FT': baselines.frequency_tuned,
    'SR': baselines.spectral_residual,
    'RC': baselines.region_contrast,
    'centre': baselines.centre_prior,
}
METHODS = BD_METHODS + tuple(BASELINES)
ROBOT_SEQUENCES = ('viewpoint', 'illumination', 'occlusion')
#: Frames shown in ``saliency_worst.png``.
N_WORST = 6
_THUMB_WIDTH = 160


def bd_config(method: str) -> BdConfig:
    """The :class:`BdConfig` of a BD method (``paper`` = :meth:`BdConfig.paper`)."""
    if method == 'paper':
        return BdConfig.paper()
    return BdConfig.variant(method)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``sdp-evaluate saliency`` (besides the common ones)."""
    parser.add_argument('--methods', nargs='+', choices=METHODS, default=list(METHODS),
                        help='methods to evaluate (default: all)')
    robot = parser.add_mutually_exclusive_group()
    robot.add_argument('--robot', dest='robot', action='store_true', default=None,
                       help='robot-experiment analysis (first focus, attention order) even '
                            'without desk sequence tags (needs instance masks)')
    robot.add_argument('--no-robot', dest='robot', action='store_false',
                       help='skip the robot-experiment analysis')


# --------------------------------------------------------------------------- aggregation


def aggregate(scores: Sequence[ImageScores], zeta2: float = ZETA2) -> dict[str, Any]:
    """Dataset averages of per-image scores, exactly as
    :func:`sdp_ros.evaluation.saliency_metrics.evaluate_dataset` computes them (maps need not
    be kept).
    """
    return aggregate_scores(scores, zeta2)


# --------------------------------------------------------------------------- robot analysis


def focus_instances(result: BdResult, instances: np.ndarray,
                    salient: np.ndarray) -> list[int]:
    """GT instance of every focus of ``result.attention`` (0 = not on a salient object).

    A focus lies on a salient object when more than half of its region's pixels are salient;
    its instance is then the instance id (>= 1) covering most of its salient pixels.
    """
    out = []
    for f in result.attention:
        x, y, w, h = f.bbox_xywh
        m = result.labels[y:y + h, x:x + w] == f.label
        sal = salient[y:y + h, x:x + w][m]
        if sal.size == 0 or sal.mean() <= 0.5:
            out.append(0)
            continue
        ids = instances[y:y + h, x:x + w][m][sal]
        ids = ids[ids > 0]
        out.append(int(np.bincount(ids).argmax()) if ids.size else 0)
    return out


def kendall_tau(order_a: Sequence[int], order_b: Sequence[int]) -> float | None:
    """Kendall tau-a between two orders over their common items (None if < 2 common)."""
    common = [k for k in order_a if k in set(order_b)]
    n = len(common)
    if n < 2:
        return None
    rb = {k: i for i, k in enumerate(order_b)}
    ra = {k: i for i, k in enumerate(order_a)}
    s = 0
    for i in range(n):
        for j in range(i + 1, n):
            a = ra[common[i]] - ra[common[j]]
            b = rb[common[i]] - rb[common[j]]
            s += 1 if a * b > 0 else -1
    return s / (n * (n - 1) / 2)


def _order(instances_per_focus: Sequence[int]) -> list[int]:
    """Distinct GT instances in order of their first focus (non-object foci skipped)."""
    seen: list[int] = []
    for k in instances_per_focus:
        if k > 0 and k not in seen:
            seen.append(k)
    return seen


@dataclass
class _RobotFrame:
    sequence: str
    illumination: str | None
    frame_index: int | None
    foci: list[int]  # GT instance per focus
    n_salient_instances: int
    scores: ImageScores
    tracked_foci: list[int] | None = None  # GT instance per focus, tracked order
    tracked_ids: list[int] | None = None  # focus id per focus, tracked order
    focus_scores: list[float] | None = None  # score per focus, per-frame order


@dataclass
class _Acc:
    """Per-method accumulators."""

    scores: list[ImageScores] = field(default_factory=list)
    ms: list[float] = field(default_factory=list)
    robot: list[_RobotFrame] = field(default_factory=list)


def _mean(values: Iterable[float]) -> float | None:
    v = list(values)
    return float(np.mean(v)) if v else None


def _robot_block(frames: Sequence[_RobotFrame]) -> dict[str, Any]:
    first = [f.foci[0] if f.foci else 0 for f in frames]
    same = [a > 0 and a == b for a, b in zip(first[:-1], first[1:], strict=True)]
    taus = [kendall_tau(_order(a.foci), _order(b.foci))
            for a, b in zip(frames[:-1], frames[1:], strict=True)]
    taus_ok = [t for t in taus if t is not None]
    found = [len(set(k for k in f.foci if k > 0)) / f.n_salient_instances
             for f in frames if f.n_salient_instances > 0]
    agg = aggregate([f.scores for f in frames])
    return {
        'frames': len(frames),
        'first_focus_on_object': _mean(k > 0 for k in first),
        'first_focus_same_instance': _mean(same),
        'order_kendall_tau': _mean(taus_ok),
        'order_pairs': len(taus_ok),
        'objects_found': _mean(found),
        'mean_foci': _mean(len(f.foci) for f in frames),
        'f_adaptive': agg['f_adaptive'],
        'mae': agg['mae'],
    }


def robot_analysis(frames: Sequence[_RobotFrame]) -> dict[str, Any]:
    """Robot-experiment statistics of one method (see module docstring)."""
    by_seq: dict[str, list[_RobotFrame]] = {}
    for f in frames:
        by_seq.setdefault(f.sequence, []).append(f)
    out: dict[str, Any] = {'sequences': {}}
    pooled_first, pooled_same, pooled_tau = [], [], []
    for seq, fr in by_seq.items():
        block = _robot_block(fr)
        if seq == 'illumination':
            n_bright = sum(f.illumination == 'bright' for f in fr)
            by_idx = {f.frame_index: f for f in fr if f.frame_index is not None}
            pairs = []
            for i in range(n_bright):
                a, b = by_idx.get(i), by_idx.get(i + n_bright)
                if a is None or b is None or a.illumination != 'bright' or \
                        b.illumination != 'dim':
                    continue
                fa = a.foci[0] if a.foci else 0
                fb = b.foci[0] if b.foci else 0
                pairs.append(fa > 0 and fa == fb)
            block['bright_dim_same_first_focus'] = _mean(pairs)
            block['bright_dim_pairs'] = len(pairs)
            for illum in ('bright', 'dim'):
                sub = [f for f in fr if f.illumination == illum]
                if sub:
                    block[illum] = {k: v for k, v in _robot_block(sub).items()
                                    if k in ('frames', 'first_focus_on_object', 'f_adaptive',
                                             'mae', 'objects_found')}
        out['sequences'][seq] = block
        first = [f.foci[0] if f.foci else 0 for f in fr]
        pooled_first += [k > 0 for k in first]
        pooled_same += [a > 0 and a == b for a, b in zip(first[:-1], first[1:], strict=True)]
        pooled_tau += [t for t in (kendall_tau(_order(a.foci), _order(b.foci))
                                   for a, b in zip(fr[:-1], fr[1:], strict=True))
                       if t is not None]
    out['overall'] = {
        'frames': len(frames),
        'first_focus_on_object': _mean(pooled_first),
        'first_focus_same_instance': _mean(pooled_same),
        'order_kendall_tau': _mean(pooled_tau),
        'order_pairs': len(pooled_tau),
    }
    out['stability'] = stability_analysis(frames)
    return out


def _segments(frames: Sequence[_RobotFrame]) -> list[tuple[int, int]]:
    """[start, end) of the runs of frames with the same (sequence, illumination)."""
    cuts = [0] + [i for i in range(1, len(frames))
                  if (frames[i].sequence, frames[i].illumination)
                  != (frames[i - 1].sequence, frames[i - 1].illumination)] + [len(frames)]
    return [(a, b) for a, b in zip(cuts[:-1], cuts[1:], strict=True) if b > a]


def _first(instances: Sequence[int] | None) -> int:
    return int(instances[0]) if instances else 0


def _stream_block(firsts: Sequence[int], targets: Sequence[int | None],
                  segments: Sequence[tuple[int, int]]) -> dict[str, Any]:
    same = [firsts[i] > 0 and firsts[i] == firsts[i + 1]
            for a, b in segments for i in range(a, b - 1)]
    changes = []
    for (a, b), target in zip(segments[1:], targets[1:], strict=True):
        latency = None
        if target is not None:
            latency = next((i - a for i in range(a, b) if firsts[i] == target), None)
        changes.append({'frame': a, 'target': target, 'latency': latency})
    lat = [c['latency'] for c in changes]
    return {
        'static_pairs': len(same),
        'static_same_first': _mean(same),
        'first_focus_on_object': _mean(k > 0 for k in firsts),
        'changes': changes,
        'max_latency': (None if not lat or any(v is None for v in lat)
                        else max(v for v in lat if v is not None)),
    }


def _segment_target(frames: Sequence[_RobotFrame]) -> int | None:
    """The GT instance the per-frame model finds most salient over a segment: the highest
    mean over its frames of the instance's score (its best focus's score, 0 when no focus is
    on it); without scores, the instance most often first (ties: the one first earliest)."""
    if all(f.focus_scores is not None for f in frames):
        total: Counter[int] = Counter()
        for f in frames:
            best: dict[int, float] = {}
            for k, sc in zip(f.foci, f.focus_scores or [], strict=True):
                if k > 0:
                    best[k] = max(best.get(k, 0.0), float(sc))
            total.update(best)
        return max(total, key=lambda k: total[k]) if total else None
    firsts = [_first(f.foci) for f in frames]
    votes = Counter(k for k in firsts if k > 0)
    return max(votes, key=lambda k: (votes[k], -firsts.index(k))) if votes else None


def stability_analysis(frames: Sequence[_RobotFrame]) -> dict[str, Any]:
    """Static-segment stability and re-target latency of the first focus (module docstring).

    Parameters
    ----------
    frames : sequence of _RobotFrame
        The stream in order; ``tracked_foci`` / ``tracked_ids`` set when a tracker ran.

    Returns
    -------
    dict
        ``segments`` (``[start, end)``, sequence, illumination, target), ``per_frame`` and (if
        tracked) ``tracked``: ``static_same_first``, ``static_pairs``,
        ``first_focus_on_object``, ``changes`` (``frame``, ``target``, ``latency``),
        ``max_latency``; ``tracked`` also ``id_kept``, ``id_changed`` (and their pair counts).
    """
    segments = _segments(frames)
    per_frame = [_first(f.foci) for f in frames]
    targets: list[int | None] = []
    for a, b in segments:
        targets.append(_segment_target(frames[a:b]))
    out: dict[str, Any] = {
        'segments': [{'start': a, 'end': b, 'sequence': frames[a].sequence,
                      'illumination': frames[a].illumination, 'target': t}
                     for (a, b), t in zip(segments, targets, strict=True)],
        'per_frame': _stream_block(per_frame, targets, segments),
    }
    if frames and all(f.tracked_foci is not None for f in frames):
        tracked = [_first(f.tracked_foci) for f in frames]
        block = _stream_block(tracked, targets, segments)
        ids = [f.tracked_ids[0] if f.tracked_ids else 0 for f in frames]
        kept = [ids[i] == ids[i + 1] for a, b in segments for i in range(a, b - 1)
                if tracked[i] > 0 and tracked[i] == tracked[i + 1]]
        changed = [ids[i] != ids[i + 1] for i in range(len(frames) - 1)
                   if tracked[i] > 0 and tracked[i + 1] > 0 and tracked[i] != tracked[i + 1]]
        block.update({'id_kept': _mean(kept), 'id_kept_pairs': len(kept),
                      'id_changed': _mean(changed), 'id_changed_pairs': len(changed)})
        out['tracked'] = block
    return out


# --------------------------------------------------------------------------- main loop


def _wants_robot(args: argparse.Namespace, frame: EvalFrame) -> bool:
    flag = getattr(args, 'robot', None)
    if flag is False or frame.instance_mask is None:
        return False
    return bool(flag) or frame.meta.get('sequence') in ROBOT_SEQUENCES


@dataclass
class _Thumbs:
    """Small copies of one frame for the worst-images plot."""

    name: str
    color: np.ndarray
    depth: np.ndarray
    gt: np.ndarray
    maps: dict[str, np.ndarray] = field(default_factory=dict)


def _thumb(img: np.ndarray, interpolation: int = cv2.INTER_AREA) -> np.ndarray:
    h, w = img.shape[:2]
    if w <= _THUMB_WIDTH:
        return np.array(img)
    size = (_THUMB_WIDTH, max(1, int(round(h * _THUMB_WIDTH / w))))
    return cv2.resize(np.asarray(img), size, interpolation=interpolation)


def _thumbs(frame: EvalFrame, gt: np.ndarray) -> _Thumbs:
    d = np.asarray(frame.depth_m, np.float32)
    valid = np.isfinite(d) & (d > 0)
    d8 = np.zeros(d.shape, np.uint8)
    if valid.any():
        lo, hi = np.percentile(d[valid], [1.0, 99.0])
        d8[valid] = np.clip(255.0 * (d[valid] - lo) / max(hi - lo, 1e-9), 0, 255).astype(
            np.uint8)
    return _Thumbs(frame.name, _thumb(frame.color_bgr), _thumb(d8, cv2.INTER_NEAREST),
                   _thumb(gt.astype(np.uint8) * 255, cv2.INTER_NEAREST))


def evaluate_frames(frames: Iterable[EvalFrame], methods: Sequence[str] = METHODS,
                    robot: bool | None = None, progress: bool = False,
                    keep_thumbs: bool = False) -> dict[str, Any]:
    """Evaluate ``methods`` on ``frames``; returns the full result (with PR arrays).

    Returns
    -------
    dict
        ``frames``, ``frames_without_gt``, ``methods`` (each with ``precision`` / ``recall``
        arrays besides the scalars), ``per_image`` (name, salient share and per method
        ``f_adaptive`` / ``mae`` of every frame), ``robot`` (when the analysis ran) and, with
        ``keep_thumbs``, ``thumbs`` (small images and maps for :func:`plot_worst`).
    """
    for m in methods:
        if m not in METHODS:
            raise ValueError(f'unknown method {m!r}; choose from {METHODS}')
    args = argparse.Namespace(robot=robot)
    acc = {m: _Acc() for m in methods}
    trackers = {m: FocusTracker() for m in methods if m in BD_METHODS}
    configs = {m: bd_config(m) for m in methods if m in BD_METHODS}
    per_image: list[dict[str, Any]] = []
    thumbs: list[_Thumbs] = []
    n = skipped = 0
    any_robot = False
    for frame in frames:
        gt = frame.salient_mask
        if gt is None or not np.any(gt):  # recall is undefined without salient pixels
            skipped += 1
            continue
        n += 1
        do_robot = _wants_robot(args, frame)
        any_robot |= do_robot
        row: dict[str, Any] = {'name': frame.name, 'salient_frac': float(np.mean(gt))}
        th = _thumbs(frame, gt) if keep_thumbs else None
        for m in methods:
            t0 = time.perf_counter()
            if m in BD_METHODS:
                res = compute_saliency(frame.color_bgr, frame.depth_m, configs[m])
                sal = res.saliency
            else:
                res = None
                sal = BASELINES[m](frame.color_bgr)
            acc[m].ms.append((time.perf_counter() - t0) * 1e3)
            sc = evaluate_image(sal, gt)
            acc[m].scores.append(sc)
            row[m] = {'f_adaptive': sc.f_adaptive, 'mae': sc.mae}
            if th is not None:
                th.maps[m] = _thumb(np.clip(sal, 0.0, 1.0).astype(np.float32))
            if do_robot and res is not None:
                inst = np.asarray(frame.instance_mask)
                n_sal = len(set(np.unique(inst[gt & (inst > 0)]).tolist()))
                tracked = trackers[m].update(frame.color_bgr, res.labels, res.attention)
                tracked_res = replace(res, attention=[t.focus for t in tracked])
                acc[m].robot.append(_RobotFrame(
                    sequence=str(frame.meta.get('sequence', 'all')),
                    illumination=frame.meta.get('illumination'),
                    frame_index=frame.meta.get('frame_index'),
                    foci=focus_instances(res, inst, gt), n_salient_instances=n_sal,
                    scores=sc, tracked_foci=focus_instances(tracked_res, inst, gt),
                    tracked_ids=[t.focus_id for t in tracked],
                    focus_scores=[f.score for f in res.attention]))
        per_image.append(row)
        if th is not None:
            thumbs.append(th)
        if progress:
            f_full = acc[methods[0]].scores[-1].f_adaptive
            progress_line('saliency', f'{n:4d} {frame.name}: F({methods[0]})={f_full:.3f}')
    if n == 0:
        raise FramesError('no frames with a salient ground-truth mask to evaluate')
    out: dict[str, Any] = {'frames': n, 'frames_without_gt': skipped, 'methods': {},
                           'per_image': per_image}
    for m in methods:
        agg = aggregate(acc[m].scores)
        agg['ms_median'] = float(np.median(acc[m].ms))
        out['methods'][m] = agg
    if any_robot:
        out['robot'] = {m: robot_analysis(acc[m].robot) for m in methods if acc[m].robot}
    if keep_thumbs:
        out['thumbs'] = thumbs
    return out


def _scalars(result: dict[str, Any]) -> dict[str, Any]:
    """The result without the PR arrays (what stdout gets)."""
    out = {k: v for k, v in result.items() if k not in ('methods', 'thumbs')}
    out['methods'] = {m: {k: v for k, v in d.items() if k not in ('precision', 'recall')}
                      for m, d in result['methods'].items()}
    return out


def _round(obj: Any) -> Any:
    if isinstance(obj, float):
        return obj if math.isnan(obj) else round(obj, 4)
    if isinstance(obj, dict):
        return {k: _round(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_round(v) for v in obj]
    return obj


def plot_results(result: dict[str, Any], path: str | Path, title: str = '') -> Path:
    """PR curves, adaptive P/R/F bars and MAE bars (paper Figs. 15-17) as one PNG."""
    plt = pyplot()

    methods = list(result['methods'])
    fig, axes = plt.subplots(1, 3, figsize=(13.5, 4.0), dpi=90,
                             gridspec_kw={'width_ratios': [1.2, 1.2, 0.8]})
    ax = axes[0]
    for m in methods:
        d = result['methods'][m]
        style = '-' if m in BD_METHODS else '--'
        lw = 2.2 if m == 'full' else 1.3
        ax.plot(d['recall'], d['precision'], style, lw=lw,
                label=f"{m} (F={d['f_adaptive']:.3f})")
    ax.set_xlabel('recall')
    ax.set_ylabel('precision')
    ax.set_xlim(0, 1)
    ax.set_ylim(0, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc='lower left')
    ax.set_title('PR curve (thresholds 0..255)')
    ax = axes[1]
    x = np.arange(len(methods))
    for i, (key, lab) in enumerate((('p_adaptive', 'precision'), ('r_adaptive', 'recall'),
                                    ('f_adaptive', 'F-measure'))):
        ax.bar(x + (i - 1) * 0.27, [result['methods'][m][key] for m in methods], 0.27,
               label=lab)
    ax.set_xticks(x, methods, fontsize=9)
    ax.set_ylim(0, 1)
    ax.grid(axis='y', alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title('adaptive threshold 2 mean(S), zeta^2 = 0.3')
    ax = axes[2]
    ax.bar(x, [result['methods'][m]['mae'] for m in methods], 0.6, color='tab:gray')
    ax.set_xticks(x, methods, fontsize=8, rotation=30)
    ax.grid(axis='y', alpha=0.3)
    ax.set_title('MAE')
    return save_figure(fig, path, title)


def worst_frames(result: dict[str, Any], method: str = 'full', k: int = N_WORST) -> list[int]:
    """Indices (into ``per_image``) of the ``k`` frames where ``method`` scores worst: lowest
    ``f_adaptive - mae`` first."""
    rows = result['per_image']
    score = [r[method]['f_adaptive'] - r[method]['mae'] for r in rows]
    return sorted(range(len(rows)), key=lambda i: score[i])[:k]


def plot_worst(result: dict[str, Any], path: str | Path, method: str = 'full',
               k: int = N_WORST, title: str = '') -> Path:
    """The ``k`` worst frames of ``method``: colour, depth, ground truth and the BD maps.

    Needs ``result['thumbs']`` (:func:`evaluate_frames` with ``keep_thumbs``).
    """
    plt = pyplot()
    idx = worst_frames(result, method, k)
    thumbs = result['thumbs']
    shown = [m for m in ('full', 'paper', 'RC') if m in thumbs[0].maps]
    cols = 3 + len(shown)
    fig, axes = plt.subplots(len(idx), cols, figsize=(2.1 * cols, 1.75 * len(idx) + 0.3),
                             dpi=72, squeeze=False)
    for row, i in enumerate(idx):
        th, rec = thumbs[i], result['per_image'][i]
        panels = [(th.color[..., ::-1], f'{th.name}', None), (th.depth, 'depth', 'viridis'),
                  (th.gt, f'GT ({100 * rec["salient_frac"]:.0f} %)', 'gray')]
        panels += [(th.maps[m], f"{m} F {rec[m]['f_adaptive']:.2f} MAE {rec[m]['mae']:.2f}",
                    'gray') for m in shown]
        for c, (img, label, cmap) in enumerate(panels):
            ax = axes[row][c]
            ax.imshow(img, cmap=cmap, vmin=0, vmax=1 if img.dtype != np.uint8 else 255,
                      interpolation='nearest')
            ax.set_title(label, fontsize=7)
            ax.axis('off')
    return save_figure(fig, path, title)


def write_per_image_csv(result: dict[str, Any], path: str | Path) -> Path:
    """``per_image`` as CSV: name, salient share, then adaptive F and MAE per method."""
    methods = list(result['methods'])
    path = Path(path)
    with path.open('w', newline='') as fh:
        w = csv.writer(fh)
        w.writerow(['name', 'salient_frac'] + [f'{m}_{k}' for m in methods
                                                for k in ('f_adaptive', 'mae')])
        for r in result['per_image']:
            w.writerow([r['name'], f"{r['salient_frac']:.4f}"]
                       + [f'{r[m][k]:.4f}' for m in methods for k in ('f_adaptive', 'mae')])
    return path


def run(args: argparse.Namespace, frames: Iterable[EvalFrame]) -> dict[str, Any]:
    """``sdp-evaluate saliency``: evaluate, write PR data / plots to ``--out``, return scalars."""
    methods = list(getattr(args, 'methods', None) or METHODS)
    out_dir = output_dir(args)
    result = evaluate_frames(frames, methods, getattr(args, 'robot', None), progress=True,
                             keep_thumbs=out_dir is not None)
    src = getattr(args, 'bag', None) or getattr(args, 'frames', None)
    if out_dir is not None:
        curves = {m: {'precision': [round(float(v), 6) for v in d['precision']],
                      'recall': [round(float(v), 6) for v in d['recall']],
                      'thresholds': list(range(256))}
                  for m, d in result['methods'].items()}
        write_json(out_dir / 'saliency_pr_curves.json',
                   {'source': str(src), 'frames': result['frames'], 'methods': curves})
        name = Path(str(src)).name
        plot_results(result, out_dir / 'saliency_pr.png', f'{name}: {result["frames"]} frames')
        write_per_image_csv(result, out_dir / 'saliency_per_image.csv')
        worst = methods[0] if 'full' not in methods else 'full'
        plot_worst(result, out_dir / 'saliency_worst.png', worst,
                   title=f'{name}: the {min(N_WORST, result["frames"])} frames where {worst} '
                         'scores worst (lowest F - MAE)')
    scalars = _round(_scalars(result))
    scalars['source'] = str(src) if src is not None else None
    return scalars
