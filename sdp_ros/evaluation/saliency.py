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
    On a Bumblebee-style desk bag (frames tagged ``meta['sequence']``; automatically, or with
    ``--robot`` for any input with instance masks), where the first focus of the
    attention-shift sequence lands and how stable the order is, per frame and behind
    :class:`~sdp_ros.algorithms.focus_tracking.FocusTracker`
    (:mod:`sdp_ros.evaluation.saliency_robot`).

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
from collections.abc import Iterable, Sequence
import csv
from dataclasses import dataclass, field, replace
import math
from pathlib import Path
import time
from typing import Any

import cv2
import numpy as np

from sdp_ros.algorithms.bd_saliency import BdConfig, compute_saliency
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
from sdp_ros.evaluation.saliency_robot import RobotFrame, focus_instances, robot_analysis

__all__ = [
    'BD_METHODS',
    'BASELINES',
    'METHODS',
    'add_arguments',
    'aggregate',
    'bd_config',
    'plot_results',
    'plot_worst',
    'run',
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


@dataclass
class _MethodAccumulator:
    """Per-method accumulators."""

    scores: list[ImageScores] = field(default_factory=list)
    ms: list[float] = field(default_factory=list)
    robot: list[RobotFrame] = field(default_factory=list)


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
    acc = {m: _MethodAccumulator() for m in methods}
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
                acc[m].robot.append(RobotFrame(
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
