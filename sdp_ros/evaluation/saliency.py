"""Salient-region evaluation (PR curve, adaptive F-measure, MAE; ablations, baselines).

Pure module (no rclpy); the ``saliency`` subcommand of ``sdp-evaluate``
(:mod:`sdp_ros.evaluation.cli`). Reproduces the protocol of the background-distribution paper (PLOS
ONE 2017):

*Experiments on datasets* (Eqs. 9-13, :mod:`sdp_ros.evaluation.saliency_metrics`)
    For every frame with a non-empty salient ground-truth mask (others are counted in
    ``frames_without_gt``; e.g. the motorcycle stereo bag has none), the maps of the model
    (``full``, Eq. 8), its ablations (``rs_only``: primary saliency, Eqs. 1-3; ``bd_only``:
    ``exp(-gamma BD)``, Eqs. 4-7) and the baselines ``FT`` (Achanta 2009), ``SR`` (Hou & Zhang
    2007) and ``RC`` (Cheng 2011) are scored: PR curve over the fixed thresholds 0..255,
    precision / recall / F-measure (zeta^2 = 0.3) at the adaptive threshold
    ``T_a = 2 mean(S)``, and MAE; averaged over frames as in
    :func:`sdp_ros.evaluation.saliency_metrics.evaluate_dataset` (``f_adaptive`` = F of the mean
    adaptive precision and recall).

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

Output (``run``): one JSON-able dict ``{'frames', 'frames_without_gt', 'methods': {name:
{'f_adaptive', 'p_adaptive', 'r_adaptive', 'f_adaptive_per_image', 'f_max', 'mae',
'ms_median'}}, 'robot'?: {...}}``. With ``--out DIR`` also ``saliency_pr_curves.json`` (mean
precision / recall at the 256 thresholds per method) and ``saliency_pr.png`` (PR curves,
adaptive P/R/F bars, MAE bars like the paper's Figs. 15-17).
"""
from __future__ import annotations

import argparse
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
import math
from pathlib import Path
import time
from typing import Any

import numpy as np

from sdp_ros.algorithms.bd_saliency import BdConfig, BdResult, compute_saliency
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
    'focus_instances',
    'kendall_tau',
    'plot_results',
    'robot_analysis',
    'run',
]

BD_METHODS = ('full', 'rs_only', 'bd_only')
BASELINES = {
    'FT': baselines.frequency_tuned,
    'SR': baselines.spectral_residual,
    'RC': baselines.region_contrast,
}
METHODS = BD_METHODS + tuple(BASELINES)
ROBOT_SEQUENCES = ('viewpoint', 'illumination', 'occlusion')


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
    return out


# --------------------------------------------------------------------------- main loop


def _wants_robot(args: argparse.Namespace, frame: EvalFrame) -> bool:
    flag = getattr(args, 'robot', None)
    if flag is False or frame.instance_mask is None:
        return False
    return bool(flag) or frame.meta.get('sequence') in ROBOT_SEQUENCES


def evaluate_frames(frames: Iterable[EvalFrame], methods: Sequence[str] = METHODS,
                    robot: bool | None = None, progress: bool = False) -> dict[str, Any]:
    """Evaluate ``methods`` on ``frames``; returns the full result (with PR arrays).

    Returns
    -------
    dict
        ``frames``, ``frames_without_gt``, ``methods`` (each with ``precision`` / ``recall``
        arrays besides the scalars) and ``robot`` (when the analysis ran).
    """
    for m in methods:
        if m not in METHODS:
            raise ValueError(f'unknown method {m!r}; choose from {METHODS}')
    args = argparse.Namespace(robot=robot)
    acc = {m: _Acc() for m in methods}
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
        for m in methods:
            t0 = time.perf_counter()
            if m in BD_METHODS:
                res = compute_saliency(frame.color_bgr, frame.depth_m, BdConfig.variant(m))
                sal = res.saliency
            else:
                res = None
                sal = BASELINES[m](frame.color_bgr)
            acc[m].ms.append((time.perf_counter() - t0) * 1e3)
            sc = evaluate_image(sal, gt)
            acc[m].scores.append(sc)
            if do_robot and res is not None:
                inst = np.asarray(frame.instance_mask)
                n_sal = len(set(np.unique(inst[gt & (inst > 0)]).tolist()))
                acc[m].robot.append(_RobotFrame(
                    sequence=str(frame.meta.get('sequence', 'all')),
                    illumination=frame.meta.get('illumination'),
                    frame_index=frame.meta.get('frame_index'),
                    foci=focus_instances(res, inst, gt), n_salient_instances=n_sal,
                    scores=sc))
        if progress:
            f_full = acc[methods[0]].scores[-1].f_adaptive
            progress_line('saliency', f'{n:4d} {frame.name}: F({methods[0]})={f_full:.3f}')
    if n == 0:
        raise FramesError('no frames with a salient ground-truth mask to evaluate')
    out: dict[str, Any] = {'frames': n, 'frames_without_gt': skipped, 'methods': {}}
    for m in methods:
        agg = aggregate(acc[m].scores)
        agg['ms_median'] = float(np.median(acc[m].ms))
        out['methods'][m] = agg
    if any_robot:
        out['robot'] = {m: robot_analysis(acc[m].robot) for m in methods if acc[m].robot}
    return out


def _scalars(result: dict[str, Any]) -> dict[str, Any]:
    """The result without the PR arrays (what stdout gets)."""
    out = {k: v for k, v in result.items() if k != 'methods'}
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


def run(args: argparse.Namespace, frames: Iterable[EvalFrame]) -> dict[str, Any]:
    """``sdp-evaluate saliency``: evaluate, write PR data / plot to ``--out``, return scalars."""
    methods = list(getattr(args, 'methods', None) or METHODS)
    result = evaluate_frames(frames, methods, getattr(args, 'robot', None), progress=True)
    src = getattr(args, 'bag', None) or getattr(args, 'frames', None)
    out_dir = output_dir(args)
    if out_dir is not None:
        curves = {m: {'precision': [round(float(v), 6) for v in d['precision']],
                      'recall': [round(float(v), 6) for v in d['recall']],
                      'thresholds': list(range(256))}
                  for m, d in result['methods'].items()}
        write_json(out_dir / 'saliency_pr_curves.json',
                   {'source': str(src), 'frames': result['frames'], 'methods': curves})
        plot_results(result, out_dir / 'saliency_pr.png',
                     f'{Path(str(src)).name}: {result["frames"]} frames')
    scalars = _round(_scalars(result))
    scalars['source'] = str(src) if src is not None else None
    return scalars
