"""SDP evaluation: ROI recall / pixels kept and the paper's detector experiment (Figs. 2-3).

Pure module (numpy + OpenCV + scipy, no rclpy); the ``sdp`` subcommand of ``sdp-evaluate``
(:mod:`sdp_ros.evaluation.cli`)::

    sdp-evaluate sdp --frames ../shared/data/mosd_dev --no-detectors --json   # regions only
    sdp-evaluate sdp --bag bags/zed_corridor --sdp-max-depth-m 13 --context-px 48 \\
        --out out/corridor                                                 # + Figs. 2-3
    sdp-evaluate sdp --frames ../shared/data/pcl_no_people --detectors hog haar --rhos 5

Every configuration is a ``(roi_mode, rho, margin_px)`` triple: ``--roi-modes`` (``support``,
the default :class:`~sdp_ros.algorithms.sdp_config.SdpConfig`; ``paper``,
:meth:`SdpConfig.paper <sdp_ros.algorithms.sdp_config.SdpConfig.paper>`, the paper's literal
algorithm) x ``--rhos`` x ``--margins``; the other SDP parameters are the defaults except
``--min-size``, ``--edge-threshold-m`` and ``--sdp-max-depth-m``.

Region statistics (every input)
    ``object_recall``
        share of the ground-truth boxes lying *fully* inside one SDP ROI. Targets
        (``--targets auto``): people for bags that show them (ZED, Kinect corridor: the
        ``person`` objects within ``--max-depth-m`` = 13 m that are at least ``--min-visible``
        visible); the salient objects at least ``--min-visible`` visible for other bags
        (Bumblebee, RealSense desk); the object boxes (labels >= 2, or ``boxes.json``) of
        frames folders;
    ``object_coverage``
        mean share of a ground-truth box's area inside the union of the ROIs (a person whose
        feet are cut off by a few pixels counts 0 in ``object_recall`` but ~0.95 here);
    ``pixels_kept``
        share of the image pixels inside the ROIs (mean over frames);
    ``centre_crop_recall``
        the simple baseline at the same budget: ``object_recall`` of one centred crop of the
        image's aspect ratio holding, per frame, the share of pixels the ROIs keep (the other
        baseline, the full frame, keeps every object and every pixel);
    ``frames``, ``gt_objects``, ``rois_per_frame``, ``sdp_ms_median``.

    The top-level values are those of the first ``--roi-modes`` value (the default
    ``support``) at ``rho = --sdp-rho`` (5) and the first ``--margins`` value; ``paper_mode``
    has the same for ``roi_mode='paper'``; ``regions`` lists every configuration (the recall vs
    pixels-kept curve over rho and ROI mode, also plotted as ``sdp_regions.png``).

Detector experiment (paper Sec. V-A/B; inputs with metric depth; skipped with
``--no-detectors``)
    For every detector in ``--detectors`` (``hog``: OpenCV HOG + linear SVM, the paper's "HOG and
    SVM"; ``haar``: OpenCV's full-body cascade) the *baseline* (detector on the full frame) and
    *SDP* (SDP on the depth map, then the detector on the ROIs,
    :func:`sdp_ros.algorithms.region_detection.detect_in_rois` with ``--context-px`` +
    ``--context-frac`` x ROI height of image context around each ROI, full-frame-aligned HOG
    unless ``--no-aligned``, boxes merged by NMS at ``--nms-iou``) are run side by side on every
    frame, for every configuration:

    * time: per frame the median of ``--repeats`` runs (``cv2.setNumThreads(1)``, the
      configurations interleaved within each repeat so load changes hit all of them alike);
      ``cumulative_time_s`` sums the per-frame medians over the sequence (Fig. 2; for SDP it
      includes the SDP computation and every context pixel the detector reads,
      ``detector_time_s`` excludes the SDP computation); ``median_time_ms`` is the median
      per-frame time; ``speed_ratio`` = SDP cumulative time / baseline cumulative time;
    * accuracy: detections are converted to person boxes (``--box-mode person``: the person
      inside the detector's window,
      :data:`~sdp_ros.algorithms.detectors.PERSON_IN_WINDOW`; ground-truth boxes are tight
      labeller boxes), then Sec. V-B is applied: ground truth and predictions beyond
      ``--max-depth-m`` (a prediction's depth =
      :func:`sdp_ros.evaluation.det_metrics.box_median_depth` on the measured depth map; no valid
      depth = beyond range) are removed, predictions and ground truth are paired by
      Jonker-Volgenant assignment and Eq. 4 ``ACC = (TP + TN) / (TP + TN + FP + FN)`` (TN: a frame
      with no ground truth and no prediction) is reported at ``delta = 0.5`` (``acc``) and for
      every ``--deltas`` value (``acc_vs_iou``, Fig. 3); ``acc_diff_points`` = 100 * (ACC_SDP -
      ACC_baseline) at 0.5;
    * false positives: ``fp_per_frame`` (within range, the FP count of ``acc`` per frame) and
      ``detections_per_frame`` (every detection above ``--min-score``, no range filter: on
      people-free input such as ``pcl_no_people`` each is a false positive of people_detector);
    * metric height check (people_detector's ``min_person_height_m`` /
      ``max_person_height_m``, :mod:`sdp_ros.algorithms.person_height`): with metric depth and
      intrinsics, person boxes whose height at their torso depth is outside
      ``--min-person-height-m`` .. ``--max-person-height-m`` are dropped before scoring (0 =
      off); every row also gives ``without_height_check`` (``acc``, ``counts``,
      ``fp_per_frame``, ``detections_per_frame`` of the same detections unchecked), so one run
      shows both.

    ``paper_check`` answers, for each detector, ROI mode and margin at ``rho = --sdp-rho``: is
    the SDP time <= 0.6 x the full-frame time, and is ACC within 1 point of the full frame
    (``acc_within_1_point``: |diff| <= 1; ``acc_not_lower_by_1``: diff >= -1)?

With ``--out DIR``: ``sdp.json`` (by the dispatcher), ``sdp_regions.png`` (object recall vs
pixels kept per ROI mode over rho), ``sdp_fig2_time.png`` (cumulative detector time vs rho,
baseline in red, one curve per ROI mode and margin), ``sdp_fig3_accuracy.png`` (ACC vs IoU
threshold per rho, baseline in red; one column per ROI mode and margin) and, with
``--overlays N``, ``sdp_overlay_<frame>.png`` for the first N frames (ROIs of the first
configuration in green, ground truth blue when fully inside / red when not, filtered edges red,
the border band dark).
"""
from __future__ import annotations

import argparse
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
import math
from pathlib import Path
import sys
import time
from typing import Any

import cv2
import numpy as np

from sdp_ros.algorithms.detectors import Detector, DetectorConfig, make_detector
from sdp_ros.algorithms.person_height import plausible_person_mask
from sdp_ros.algorithms.region_detection import (
    DETECTOR_IDS,
    detect_in_rois,
    to_person_boxes,
)
from sdp_ros.algorithms.sdp import rois_to_mask, run_sdp
from sdp_ros.algorithms.sdp_config import SdpConfig
from sdp_ros.data.frames import EvalFrame
from sdp_ros.evaluation.det_metrics import (
    accuracy,
    box_median_depth,
    counts_vs_iou,
    filter_by_depth,
)
from sdp_ros.evaluation.sdp_figures import draw_evaluation_overlay, plot_regions, plot_results
from sdp_ros.evaluation.sdp_regions import (
    ROI_MODES,
    bag_targets,
    box_coverage,
    boxes_inside,
    centre_crop,
    frame_ground_truth,
    mode_config,
)

__all__ = ['add_arguments', 'run']

DEFAULT_DELTAS = (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9)

Key = tuple[str, int, int]  # (roi_mode, rho, margin_px)


# --------------------------------------------------------------------------------------------
# CLI
# --------------------------------------------------------------------------------------------
def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``sdp-evaluate sdp`` (see the module docstring)."""
    parser.add_argument('--detectors', nargs='+', choices=sorted(DETECTOR_IDS),
                        default=['hog', 'haar'], help='detectors of the experiment')
    parser.add_argument('--roi-modes', nargs='+', choices=ROI_MODES, default=list(ROI_MODES),
                        help="'support' (the default SdpConfig) and/or 'paper' (the paper's "
                             'literal algorithm, SdpConfig.paper())')
    parser.add_argument('--rhos', nargs='+', type=int, default=[1, 3, 5, 7, 9],
                        help='Eq. 1 edge-sensitivity thresholds (paper Figs. 2-3)')
    parser.add_argument('--margins', nargs='+', type=int, default=[0],
                        help='SDP margin_px values (context around each partition, px)')
    parser.add_argument('--deltas', nargs='+', type=float, default=list(DEFAULT_DELTAS),
                        help='IoU thresholds of the ACC curve (Fig. 3)')
    parser.add_argument('--max-depth-m', type=float, default=13.0,
                        help='remove ground truth and predictions beyond this range (Sec. V-B)')
    parser.add_argument('--sdp-max-depth-m', type=float, default=None,
                        help='SDP max_depth_m (default: the SdpConfig default, 20 m)')
    parser.add_argument('--min-visible', type=float, default=0.5,
                        help='bag ground truth: objects at least this visible (share of their '
                             'projected area)')
    parser.add_argument('--targets', choices=('auto', 'person', 'objects'), default='auto',
                        help="bag ground truth: people ('person'), salient objects "
                             "('objects'); 'auto' = people for ZED-style bags")
    parser.add_argument('--sdp-rho', type=int, default=5,
                        help='rho of the top-level object_recall / pixels_kept')
    parser.add_argument('--min-size', nargs=2, type=int, metavar=('W', 'H'), default=[64, 128],
                        help="SDP's minimum partition size (detector window), px")
    parser.add_argument('--edge-threshold-m', type=float, default=SdpConfig().edge_threshold_m,
                        help='SDP edge threshold (SdpConfig.edge_threshold_m)')
    parser.add_argument('--context-px', type=int, default=0,
                        help='image context around each ROI given to the detector '
                             '(detect_in_rois; 0 = the crops exactly as sdp_node publishes them)')
    parser.add_argument('--context-frac', type=float, default=0.0,
                        help='more context: this share of each ROI height on every side '
                             '(detect_in_rois context_frac)')
    parser.add_argument('--no-aligned', action='store_true',
                        help='run HOG on each crop separately instead of on the full frame '
                             "pyramid restricted to the crops (detect_in_rois 'aligned')")
    parser.add_argument('--nms-iou', type=float, default=0.45,
                        help='NMS IoU merging detections (baseline and SDP alike)')
    parser.add_argument('--min-score', type=float, default=0.0,
                        help='drop detections scoring below this (as people_detector does)')
    parser.add_argument('--box-mode', choices=('person', 'window'), default='person',
                        help='compare person boxes inside the detector windows (default) or the '
                             'raw windows with the ground truth')
    parser.add_argument('--repeats', type=int, default=3,
                        help='timing runs per frame and configuration (median)')
    parser.add_argument('--overlays', type=int, default=0,
                        help='with --out: write overlays of the first N frames')
    parser.add_argument('--min-person-height-m', type=float,
                        default=DetectorConfig().min_person_height_m,
                        help='reject detections shorter than this at their torso depth, m '
                             '(sdp_ros.algorithms.person_height; 0 = off; default: '
                             "people_detector's)")
    parser.add_argument('--max-person-height-m', type=float,
                        default=DetectorConfig().max_person_height_m,
                        help='reject detections taller than this at their torso depth, m '
                             '(0 = off)')
    parser.add_argument('--no-detectors', action='store_true',
                        help='region statistics only (quick)')


@dataclass
class _RunAcc:
    """Per-configuration accumulators of the detector experiment."""

    times_s: list[float] = field(default_factory=list)
    det_times_s: list[float] = field(default_factory=list)
    preds: list[np.ndarray] = field(default_factory=list)
    n_raw: int = 0
    preds_unchecked: list[np.ndarray] = field(default_factory=list)  # no height check
    n_raw_unchecked: int = 0


@dataclass
class _RegionAcc:
    inside: int = 0
    gt: int = 0
    coverage: list[float] = field(default_factory=list)
    kept: list[float] = field(default_factory=list)
    n_rois: list[int] = field(default_factory=list)
    sdp_ms: list[float] = field(default_factory=list)
    centre_inside: int = 0


def _r(v: float, nd: int = 6) -> float | None:
    """JSON-safe rounded float (NaN -> None)."""
    v = float(v)
    return None if not math.isfinite(v) else round(v, nd)


def _median(values: Sequence[float]) -> float:
    return float(np.median(values)) if len(values) else float('nan')


def _timed(fn: Any, *a: Any, **k: Any) -> tuple[Any, float]:
    t0 = time.perf_counter()
    out = fn(*a, **k)
    return out, time.perf_counter() - t0


def _predictions(boxes: np.ndarray, scores: np.ndarray, min_score: float, name: str, mode: str,
                 frame: EvalFrame, max_depth_m: float | None, heights_m: tuple[float, float]
                 ) -> tuple[np.ndarray, int, np.ndarray, int]:
    """Person boxes within range after / before the metric height check, with the number of
    detections before the range filter (each)."""
    person = to_person_boxes(np.asarray(boxes).reshape(-1, 4)[scores >= min_score], name, mode)
    keep = np.ones(person.shape[0], dtype=bool)
    if frame.metric_depth and frame.intrinsics is not None and person.shape[0]:
        # the check judges the person inside the window whatever box_mode reports
        keep = plausible_person_mask(to_person_boxes(person, name, 'person')
                                     if mode == 'window' else person,
                                     frame.depth_m, float(frame.intrinsics[1]), *heights_m)
    checked = _in_range(person[keep], frame.depth_m, max_depth_m)
    unchecked = _in_range(person, frame.depth_m, max_depth_m)
    return checked, int(keep.sum()), unchecked, int(person.shape[0])


def _in_range(person: np.ndarray, depth_m: np.ndarray, max_depth_m: float | None) -> np.ndarray:
    if max_depth_m is None or person.shape[0] == 0:
        return person.astype(np.int64).reshape(-1, 4)
    z = np.array([box_median_depth(depth_m, b) for b in person], dtype=np.float64)
    kept, _ = filter_by_depth(person, z, max_depth_m)
    return np.asarray(kept, dtype=np.int64).reshape(-1, 4)


def _validate(args: argparse.Namespace) -> None:
    if any(not 0 <= r < 25 for r in args.rhos) or not 0 <= args.sdp_rho < 25:
        raise ValueError('rho values must be in [0, 25) (patch 5 x 5)')
    if any(m < 0 for m in args.margins):
        raise ValueError('margins must be >= 0')
    if any(not 0.0 <= d <= 1.0 for d in args.deltas):
        raise ValueError('deltas must be in [0, 1]')
    if args.repeats < 1:
        raise ValueError('--repeats must be >= 1')
    if getattr(args, 'context_px', 0) < 0 or not getattr(args, 'context_frac', 0.0) >= 0:
        raise ValueError('--context-px and --context-frac must be >= 0')


def _targets(args: argparse.Namespace) -> str:
    targets = str(getattr(args, 'targets', 'auto'))
    if targets != 'auto':
        return targets
    bag = getattr(args, 'bag', None)
    if bag is None:
        return 'person'  # frames folders: their object boxes whatever the name
    return bag_targets(bag)


def _configs(args: argparse.Namespace) -> tuple[dict[Key, SdpConfig], list[Key], dict[str, Any]]:
    """Region configurations (every mode x rho x margin, incl. ``--sdp-rho``), the detector
    run keys (without the extra ``--sdp-rho``) and the shared SdpConfig keyword arguments."""
    modes = list(dict.fromkeys(getattr(args, 'roi_modes', None) or ['support']))
    margins = list(dict.fromkeys(int(m) for m in args.margins))
    rhos = list(dict.fromkeys(int(r) for r in args.rhos))
    region_rhos = list(dict.fromkeys([int(args.sdp_rho)] + rhos))
    kw: dict[str, Any] = {'min_width_px': int(args.min_size[0]),
                          'min_height_px': int(args.min_size[1]),
                          'edge_threshold_m': float(args.edge_threshold_m)}
    sdp_max = getattr(args, 'sdp_max_depth_m', None)
    if sdp_max is not None:
        kw['max_depth_m'] = float(sdp_max)
    cfgs = {(md, r, m): mode_config(md, rho=r, margin_px=m, **kw)
            for md in modes for r in region_rhos for m in margins}
    run_keys = [(md, r, m) for md in modes for m in margins for r in rhos]
    return cfgs, run_keys, kw


def run(args: argparse.Namespace, frames: Iterable[EvalFrame]) -> dict[str, Any]:
    """Evaluate SDP on ``frames`` (see the module docstring); returns a JSON-able dict."""
    _validate(args)
    cv2.setNumThreads(1)
    cfgs, run_keys, kw = _configs(args)
    first = next(iter(cfgs))
    targets = _targets(args)
    want_det = not args.no_detectors
    detectors: dict[str, Detector] = {}
    if want_det:
        detectors = {name: make_detector(name) for name in dict.fromkeys(args.detectors)}
    deltas = [float(d) for d in args.deltas]
    context = int(getattr(args, 'context_px', 0))
    context_frac = float(getattr(args, 'context_frac', 0.0))
    aligned = not getattr(args, 'no_aligned', False)
    out_dir = getattr(args, 'out', None)
    n_overlays = int(getattr(args, 'overlays', 0)) if out_dir is not None else 0
    regions = {k: _RegionAcc() for k in cfgs}
    base_acc = {n: _RunAcc() for n in detectors}
    sdp_acc = {(n, k): _RunAcc() for n in detectors for k in run_keys}
    gts: list[np.ndarray] = []
    gts_det: list[np.ndarray] = []  # ground truth of the frames the detectors ran on
    overlays: list[str] = []
    n_frames = 0
    metric = True
    det_skipped = ''
    for frame in frames:
        n_frames += 1
        metric = metric and frame.metric_depth
        H, W = frame.depth_m.shape
        max_d = float(args.max_depth_m) if frame.metric_depth else None
        gt = frame_ground_truth(frame, max_d, float(args.min_visible), targets)
        gts.append(gt)
        rois: dict[Key, list[tuple[int, int, int, int]]] = {}
        run_sdp(frame.depth_m, cfgs[first])  # untimed: the frame's first read is not SDP's
        for key, cfg in cfgs.items():
            times = []
            for _ in range(args.repeats if want_det else 1):
                dbg, dt = _timed(run_sdp, frame.depth_m, cfg)
                times.append(dt)
            out = dbg.rois
            rois[key] = out
            acc = regions[key]
            acc.sdp_ms.append(1e3 * _median(times))
            mask = rois_to_mask(out, (H, W))
            acc.kept.append(float(np.count_nonzero(mask)) / (H * W))
            acc.n_rois.append(len(out))
            acc.gt += gt.shape[0]
            acc.inside += int(boxes_inside(gt, out).sum())
            acc.coverage.extend(box_coverage(gt, mask).tolist())
            acc.centre_inside += int(boxes_inside(gt, [centre_crop((H, W), acc.kept[-1])]).sum())
            if key == first and n_frames <= n_overlays and out_dir is not None:
                path = Path(out_dir) / f'sdp_overlay_{_safe(frame.name)}.png'
                path.parent.mkdir(parents=True, exist_ok=True)
                cv2.imwrite(str(path), draw_evaluation_overlay(frame.color_bgr, dbg, gt))
                overlays.append(str(path))
        if not want_det:
            continue
        if not frame.metric_depth:
            det_skipped = 'relative depth: the detector experiment needs metric depth'
            continue
        gts_det.append(gt)
        sdp_s = {k: 1e-3 * regions[k].sdp_ms[-1] for k in run_keys}
        for name, det in detectors.items():
            _run_detector(name, det, frame, rois, run_keys, args, (context, context_frac),
                          aligned, n_frames,
                          base_acc[name], {k: sdp_acc[(name, k)] for k in run_keys}, sdp_s,
                          max_d)
        print(f'[sdp-evaluate] frame {n_frames} done', file=sys.stderr)
    if n_frames == 0:
        raise ValueError('no frames to evaluate')

    def region_row(key: Key) -> dict[str, Any]:
        a = regions[key]
        return {'roi_mode': key[0], 'rho': key[1], 'margin_px': key[2],
                'object_recall': _r(a.inside / a.gt) if a.gt else None,
                'object_coverage': _r(float(np.mean(a.coverage))) if a.coverage else None,
                'centre_crop_recall': _r(a.centre_inside / a.gt) if a.gt else None,
                'pixels_kept': _r(float(np.mean(a.kept))),
                'rois_per_frame': _r(float(np.mean(a.n_rois)), 3),
                'sdp_ms_median': _r(_median(a.sdp_ms), 4)}

    top_key = (first[0], int(args.sdp_rho), first[2])
    top = region_row(top_key)
    source = getattr(args, 'bag', None) or getattr(args, 'frames', None)
    result: dict[str, Any] = {
        'input': str(source) if source is not None else None,
        'frames': n_frames,
        'gt_objects': int(sum(g.shape[0] for g in gts)),
        'targets': targets,
        'roi_mode': top_key[0],
        'object_recall': top['object_recall'],
        'object_coverage': top['object_coverage'],
        'pixels_kept': top['pixels_kept'],
        'rois_per_frame': top['rois_per_frame'],
        'sdp_ms_median': top['sdp_ms_median'],
        'rho': int(args.sdp_rho),
        'margin_px': top_key[2],
        'max_depth_m': float(args.max_depth_m) if metric else None,
        'min_visible': float(args.min_visible),
        'sdp_config': {k: (v if not isinstance(v, float) else _r(v))
                       for k, v in vars(cfgs[first]).items() if k not in ('rho', 'margin_px')},
        'regions': [region_row(k) for k in sorted(cfgs)],
    }
    paper_key = ('paper', int(args.sdp_rho), top_key[2])
    if paper_key in cfgs and paper_key != top_key:
        result['paper_mode'] = region_row(paper_key)
    if overlays:
        result['overlays'] = overlays
    if out_dir is not None:
        result['figures'] = [str(plot_regions(result, out_dir))]
    if not want_det:
        return result
    if not gts_det:
        result['detectors_skipped'] = det_skipped or 'no frames'
        return result
    result.update({'deltas': deltas, 'box_mode': args.box_mode, 'nms_iou': args.nms_iou,
                   'context_px': context, 'context_frac': context_frac, 'aligned': aligned,
                   'repeats': int(args.repeats),
                   'min_score': float(args.min_score),
                   'min_person_height_m': float(args.min_person_height_m),
                   'max_person_height_m': float(args.max_person_height_m),
                   'cv2_threads': int(cv2.getNumThreads())})
    dets: dict[str, Any] = {}
    for name in detectors:
        b_row = _acc_row(base_acc[name], gts_det, deltas)
        sdp_rows = []
        for k in run_keys:
            row = _acc_row(sdp_acc[(name, k)], gts_det, deltas)
            row = {'roi_mode': k[0], 'rho': k[1], 'margin_px': k[2], **row}
            row['speed_ratio'] = _ratio(row['cumulative_time_s'], b_row['cumulative_time_s'])
            row['detector_speed_ratio'] = _ratio(row['detector_time_s'],
                                                 b_row['detector_time_s'])
            row['acc_diff_points'] = _r(100.0 * (row['acc'] - b_row['acc']), 3) \
                if row['acc'] is not None and b_row['acc'] is not None else None
            sdp_rows.append(row)
        dets[name] = {'baseline': b_row, 'sdp': sdp_rows}
    result['detectors'] = dets
    result['paper_check'] = _paper_check(dets, int(args.sdp_rho))
    if out_dir is not None:
        result['figures'] += [str(p) for p in plot_results(result, out_dir)]
    return result


def _safe(name: str) -> str:
    return ''.join(c if c.isalnum() or c in '-_' else '_' for c in name)


def _ratio(a: float | None, b: float | None) -> float | None:
    return _r(a / b, 4) if a is not None and b else None


def _run_detector(name: str, det: Detector, frame: EvalFrame,
                  rois: dict[Key, list[tuple[int, int, int, int]]], run_keys: list[Key],
                  args: argparse.Namespace, context: tuple[int, float], aligned: bool,
                  n_frame: int,
                  base: _RunAcc, accs: dict[Key, _RunAcc], sdp_s: dict[Key, float],
                  max_d: float | None) -> None:
    """One frame of the detector experiment: baseline and every configuration, interleaved."""
    H, W = frame.depth_m.shape
    runs: dict[Any, list[float]] = {'base': []}
    runs.update({k: [] for k in run_keys})
    results: dict[Any, tuple[np.ndarray, np.ndarray]] = {}
    window = tuple(getattr(det, 'window', (1, 1)))
    for rep in range(args.repeats):
        order: list[Any] = ['base', *run_keys]
        shift = (n_frame + rep) % len(order)  # rotate the order between repeats
        for key in order[shift:] + order[:shift]:
            if key == 'base':
                res, dt = _timed(detect_in_rois, det, frame.color_bgr, [(0, 0, W, H)], (1, 1),
                                 args.nms_iou)
            else:
                res, dt = _timed(detect_in_rois, det, frame.color_bgr, rois[key], window,
                                 args.nms_iou, context[0], aligned, context[1])
            runs[key].append(dt)
            results.setdefault(key, res)
    base.times_s.append(_median(runs['base']))
    base.det_times_s.append(_median(runs['base']))
    heights = (float(args.min_person_height_m), float(args.max_person_height_m))
    _add_predictions(base, _predictions(*results['base'], args.min_score, name, args.box_mode,
                                        frame, max_d, heights))
    for k in run_keys:
        a = accs[k]
        a.det_times_s.append(_median(runs[k]))
        a.times_s.append(_median(runs[k]) + sdp_s[k])
        _add_predictions(a, _predictions(*results[k], args.min_score, name, args.box_mode,
                                         frame, max_d, heights))


def _add_predictions(acc: _RunAcc, preds: tuple[np.ndarray, int, np.ndarray, int]) -> None:
    acc.preds.append(preds[0])
    acc.n_raw += preds[1]
    acc.preds_unchecked.append(preds[2])
    acc.n_raw_unchecked += preds[3]


def _acc_row(a: _RunAcc, gts: list[np.ndarray], deltas: list[float]) -> dict[str, Any]:
    c05 = counts_vs_iou(a.preds, gts, [0.5])[0]
    curve = [accuracy(c) for c in counts_vs_iou(a.preds, gts, deltas)]
    n = max(1, len(a.preds))
    return {
        'cumulative_time_s': _r(float(np.sum(a.times_s)), 4),
        'detector_time_s': _r(float(np.sum(a.det_times_s)), 4),
        'median_time_ms': _r(1e3 * _median(a.times_s), 3),
        'acc': _r(accuracy(c05)),
        'counts': {'tp': c05.tp, 'fp': c05.fp, 'fn': c05.fn, 'tn': c05.tn},
        'fp_per_frame': _r(c05.fp / n, 4),
        'detections_per_frame': _r(a.n_raw / n, 4),
        'acc_vs_iou': [_r(v) for v in curve],
        'without_height_check': _unchecked_row(a, gts),
    }


def _unchecked_row(a: _RunAcc, gts: list[np.ndarray]) -> dict[str, Any]:
    """ACC, FP and detections per frame without the metric height check."""
    c05 = counts_vs_iou(a.preds_unchecked, gts, [0.5])[0]
    n = max(1, len(a.preds_unchecked))
    return {'acc': _r(accuracy(c05)),
            'counts': {'tp': c05.tp, 'fp': c05.fp, 'fn': c05.fn, 'tn': c05.tn},
            'fp_per_frame': _r(c05.fp / n, 4),
            'detections_per_frame': _r(a.n_raw_unchecked / n, 4)}


def _paper_check(dets: dict[str, Any], rho: int) -> list[dict[str, Any]]:
    checks = []
    for name, d in dets.items():
        for row in d['sdp']:
            if row['rho'] != rho:
                continue
            diff, ratio = row['acc_diff_points'], row['speed_ratio']
            checks.append({
                'detector': name, 'roi_mode': row['roi_mode'], 'rho': rho,
                'margin_px': row['margin_px'], 'speed_ratio': ratio, 'acc_diff_points': diff,
                'time_le_0_6': bool(ratio is not None and ratio <= 0.6),
                'acc_within_1_point': bool(diff is not None and abs(diff) <= 1.0),
                'acc_not_lower_by_1': bool(diff is not None and diff >= -1.0)})
    return checks
