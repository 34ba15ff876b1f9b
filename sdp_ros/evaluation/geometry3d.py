"""How well the 3-D outputs locate what they claim to: candidates, gaze target, SDP depth range.

Three measures of issue 24, each on the frames the node would see, with the node's defaults:

* ``objects`` (frames folder with depth, intrinsics and instance masks, e.g. mOSD): every
  ground-truth object's best-matching ``discovery_node`` candidate (largest mask IoU, at least
  ``--min-iou``) is summarised by :func:`~sdp_ros.algorithms.geometry3d.region_geometry`, and
  its box centre and size are compared with the *reference box* of the object's own
  ground-truth points (all of them, ``[2, 98]`` percentile box, no cleaning: the same
  reference for every estimator). Centre error = Euclidean distance, metres; size error =
  ``|s - s_ref| / |s_ref|`` of the size vectors. The estimators: the default
  (:class:`~sdp_ros.algorithms.geometry3d.Geometry3dConfig`), each cleaning step alone, the raw
  min / max box of the candidate's points (the simple baseline), and the default on the
  ground-truth mask (the estimator's own error without segmentation error).
* ``gaze`` (a desk bag with instance masks): ``saliency_node``'s first focus (tracked, node
  defaults) gives the gaze point (its robust centre); it should lie inside the 3-D box of the
  ground-truth object the focus is on (min / max box of the object's cleaned points). The
  simple baseline: the pixel at the centre of the focus's 2-D box, back-projected with its
  depth.
* ``rois`` (a ZED bag with people and their distances): the ``~/rois_3d`` depth range of the
  SDP ROI that covers most of a person's box should contain the person's distance; the width
  of those ranges tells how much the range narrows the search.

``python -m sdp_ros.evaluation.geometry3d {objects,gaze,rois} PATH [--limit N] [--json]``
prints a table (or one JSON object). Each also reports ``ms_3d``: the CPU time per frame of
the node's 3-D message builder (:mod:`sdp_ros.messages.detections3d`) on that frame's regions,
median and 90th percentile (indicative: measured inside the evaluation; CPU rather than wall
time, so that other load on the machine counts less). Pure: no rclpy.
"""
from __future__ import annotations

import argparse
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import replace
import json
from pathlib import Path
import sys
import time
from typing import Any

import numpy as np

from sdp_ros.algorithms.camera import Intrinsics
from sdp_ros.algorithms.geometry3d import (
    Geometry3dConfig,
    RegionGeometry,
    region_geometry,
    region_points,
    robust_box,
)
from sdp_ros.data.frames import EvalFrame, iter_bag_frames, iter_frames_folder

__all__ = ['ESTIMATORS', 'centre_size_errors', 'evaluate_gaze', 'evaluate_objects',
           'evaluate_rois', 'gaze_inside', 'main', 'reference_box', 'roi_contains']

_D = Geometry3dConfig()
#: The estimators compared on each candidate mask (name -> config).
ESTIMATORS: dict[str, Geometry3dConfig] = {
    'default (trim + edges)': _D,
    'raw min/max': replace(_D, edge_px=0, mad_k=0.0, trim_percent=0.0),
    'trim only': replace(_D, edge_px=0, mad_k=0.0),
    'trim + MAD': replace(_D, edge_px=0, mad_k=3.0),
    'trim + edges + MAD': replace(_D, mad_k=3.0),
}
#: Percentile trim of the reference box of the ground-truth points.
REFERENCE_TRIM = 2.0


def reference_box(mask: np.ndarray, depth_m: np.ndarray, intrinsics: Intrinsics
                  ) -> tuple[np.ndarray, np.ndarray] | None:
    """Centre and size of the ``[2, 98]`` percentile box of all of a mask's valid points."""
    pts = region_points(mask, depth_m, intrinsics, replace(_D, edge_px=0, mad_k=0.0))
    if len(pts) < _D.min_points:
        return None
    return robust_box(pts, REFERENCE_TRIM)


def centre_size_errors(geom: RegionGeometry, ref: tuple[np.ndarray, np.ndarray]
                       ) -> tuple[float, float]:
    """``(centre error m, relative size error)`` of ``geom`` against a reference box."""
    c, s = ref
    return (float(np.linalg.norm(geom.center - c)),
            float(np.linalg.norm(geom.size - s) / max(float(np.linalg.norm(s)), 1e-9)))


def _intrinsics(frame: EvalFrame) -> Intrinsics:
    if frame.intrinsics is None:
        raise ValueError(f'frame {frame.name}: no intrinsics (metric 3-D needs them)')
    h, w = frame.depth_m.shape
    return Intrinsics(*frame.intrinsics, width=w, height=h)


def _labelled(frames: Iterable[EvalFrame]
              ) -> Iterator[tuple[EvalFrame, Intrinsics, np.ndarray]]:
    """The frames with an instance mask, with their intrinsics and the mask."""
    for frame in frames:
        if frame.instance_mask is not None:
            yield frame, _intrinsics(frame), frame.instance_mask


def _mask_iou(a: np.ndarray, b: np.ndarray) -> float:
    union = np.count_nonzero(a | b)
    return np.count_nonzero(a & b) / union if union else 0.0


def _summary(values: Sequence[float]) -> dict[str, Any]:
    v = np.asarray(values, dtype=np.float64)
    if v.size == 0:
        return {'n': 0}
    return {'n': int(v.size), 'median': float(np.median(v)), 'p90': float(np.percentile(v, 90)),
            'mean': float(v.mean())}


def evaluate_objects(frames: Iterable[EvalFrame], min_iou: float = 0.5) -> dict[str, Any]:
    """The ``objects`` measure (module docstring) with ``discovery_node``'s defaults."""
    from sdp_ros.algorithms.discovery import discover_objects
    from sdp_ros.messages.detections3d import candidate_detections_3d
    from sdp_ros.nodes.discovery_node import PARAMS, make_discovery_config

    cfg = make_discovery_config({p.name: p.default for p in PARAMS})
    errors: dict[str, tuple[list[float], list[float]]] = {
        k: ([], []) for k in (*ESTIMATORS, 'default on GT mask')}
    n_obj = n_matched = n_frames = 0
    ms: list[float] = []
    for frame, intr, inst in _labelled(frames):
        n_frames += 1
        cands = discover_objects(frame.color_bgr, frame.depth_m, intr, cfg).candidates
        t0 = time.process_time()
        candidate_detections_3d(None, cands, frame.depth_m, intr)
        ms.append(1000.0 * (time.process_time() - t0))
        for k in np.unique(inst[inst > 0]):
            gt = inst == k
            ref = reference_box(gt, frame.depth_m, intr)
            if ref is None:
                continue
            n_obj += 1
            ious = [_mask_iou(c.mask, gt) for c in cands]
            if not ious or max(ious) < min_iou:
                continue
            n_matched += 1
            best = cands[int(np.argmax(ious))].mask
            for name, gcfg in ESTIMATORS.items():
                geom = region_geometry(best, frame.depth_m, intr, gcfg)
                if geom is not None:
                    ce, se = centre_size_errors(geom, ref)
                    errors[name][0].append(ce)
                    errors[name][1].append(se)
            geom = region_geometry(gt, frame.depth_m, intr)
            if geom is not None:
                ce, se = centre_size_errors(geom, ref)
                errors['default on GT mask'][0].append(ce)
                errors['default on GT mask'][1].append(se)
    return {'frames': n_frames, 'objects': n_obj, 'matched': n_matched, 'min_iou': min_iou,
            'ms_3d': _summary(ms),
            'estimators': {k: {'centre_error_m': _summary(c), 'size_error_rel': _summary(s)}
                           for k, (c, s) in errors.items()}}


def gaze_inside(point: np.ndarray, geom: RegionGeometry, tol_m: float = 0.0) -> bool:
    """Whether ``point`` lies inside ``geom``'s box (grown by ``tol_m`` on every side)."""
    lo = geom.center - geom.size / 2.0 - tol_m
    hi = geom.center + geom.size / 2.0 + tol_m
    return bool(np.all(point >= lo) & np.all(point <= hi))


def evaluate_gaze(frames: Iterable[EvalFrame]) -> dict[str, Any]:
    """The ``gaze`` measure (module docstring) with ``saliency_node``'s defaults."""
    from sdp_ros.algorithms.bd_saliency import compute_saliency
    from sdp_ros.algorithms.focus_tracking import FocusTracker
    from sdp_ros.evaluation.saliency_robot import focus_instances
    from sdp_ros.messages.detections3d import focus_detections_3d
    from sdp_ros.nodes.saliency_node import PARAMS, make_node_config

    cfg = make_node_config({p.name: p.default for p in PARAMS})
    tracker = FocusTracker(cfg.tracker) if cfg.tracker is not None else None
    box_cfg = replace(_D, trim_percent=0.0)
    n = on_object = with_gaze = inside = no_depth = base_inside = 0
    ms: list[float] = []
    for frame, intr, inst in _labelled(frames):
        n += 1
        res = compute_saliency(frame.color_bgr, frame.depth_m, cfg.model)
        if tracker is not None:
            t_s = int(frame.name) * 1e-9 if frame.name.isdigit() else float(n)
            tracked = tracker.update(frame.color_bgr, res.labels, res.attention, t_s)
            res = replace(res, attention=[t.focus for t in tracked])
        t0 = time.process_time()
        ids = list(range(1, len(res.attention) + 1))
        focus_detections_3d(None, res.labels, res.attention, ids, 'salient_region',
                            frame.depth_m, intr)
        ms.append(1000.0 * (time.process_time() - t0))
        if not res.attention:
            continue
        first = res.attention[0]
        salient = frame.salient_mask if frame.salient_mask is not None else inst > 0
        k = focus_instances(replace(res, attention=[first]), inst, salient)[0]
        x, y, w, h = first.bbox_xywh
        focus = region_geometry(res.labels[y:y + h, x:x + w] == first.label, frame.depth_m,
                                intr, origin=(x, y))
        if focus is None:
            no_depth += 1
            continue
        with_gaze += 1
        if k <= 0:
            continue
        on_object += 1
        obj = region_geometry(inst == k, frame.depth_m, intr, box_cfg)
        if obj is not None and gaze_inside(focus.centroid, obj):
            inside += 1
        u, v = min(x + w // 2, intr.width - 1), min(y + h // 2, intr.height - 1)
        z = float(frame.depth_m[v, u])
        if obj is not None and np.isfinite(z) and z > 0:
            base = np.array([(u - intr.cx) * z / intr.fx, (v - intr.cy) * z / intr.fy, z])
            base_inside += int(gaze_inside(base, obj))
    return {'frames': n, 'ms_3d': _summary(ms), 'gaze_published': with_gaze,
            'first_focus_without_depth': no_depth,
            'first_focus_on_object': on_object, 'gaze_inside_object_box': inside,
            'inside_fraction': inside / on_object if on_object else None,
            'baseline_box_centre_pixel_inside': base_inside,
            'baseline_inside_fraction': base_inside / on_object if on_object else None}


def roi_contains(geom: RegionGeometry, distance_m: float) -> bool:
    """Whether the depth range (z extent of the box) holds ``distance_m``."""
    z0 = geom.center[2] - geom.size[2] / 2.0
    z1 = geom.center[2] + geom.size[2] / 2.0
    return bool(z0 <= distance_m <= z1)


def evaluate_rois(frames: Iterable[EvalFrame]) -> dict[str, Any]:
    """The ``rois`` measure (module docstring) with ``sdp_node``'s defaults.

    Reported for ``~/rois_3d``'s estimator (:data:`~sdp_ros.messages.detections3d.ROI_GEOMETRY`)
    and, as the alternative, the same with the ``[2, 98]`` percentile trim. People farther than
    every valid depth of their frame (beyond the sensor's range: no pixel can hold their
    distance) are counted apart.
    """
    from sdp_ros.algorithms.sdp import run_sdp
    from sdp_ros.messages.detections3d import ROI_GEOMETRY, roi_detections_3d
    from sdp_ros.nodes.sdp_node import PARAMS, make_sdp_config

    cfg = make_sdp_config({p.name: p.default for p in PARAMS})
    variants = {'rois_3d': ROI_GEOMETRY, 'trimmed 2-98 %': replace(ROI_GEOMETRY, trim_percent=2.0)}
    people = covered = beyond = 0
    contains = dict.fromkeys(variants, 0)
    widths: dict[str, list[float]] = {k: [] for k in variants}
    misses: list[dict[str, Any]] = []
    ms: list[float] = []
    for frame in frames:
        intr = _intrinsics(frame)
        rois = run_sdp(frame.depth_m, cfg).rois
        t0 = time.process_time()
        roi_detections_3d(None, rois, 'roi', 1.0, frame.depth_m, intr)
        ms.append(1000.0 * (time.process_time() - t0))
        valid = frame.depth_m[np.isfinite(frame.depth_m) & (frame.depth_m > 0)]
        far = float(valid.max()) if valid.size else 0.0
        geoms = {k: [region_geometry(np.ones((h, w), bool), frame.depth_m, intr, g, (x, y))
                     for x, y, w, h in rois] for k, g in variants.items()}
        for (px, py, pw, ph), dist in zip(frame.boxes_xywh, frame.box_depths_m, strict=True):
            if not np.isfinite(dist) or pw <= 0 or ph <= 0:
                continue
            people += 1
            if dist > far:
                beyond += 1
                continue
            inter = [max(0, min(px + pw, x + w) - max(px, x)) *
                     max(0, min(py + ph, y + h) - max(py, y)) for x, y, w, h in rois]
            if not inter or max(inter) < 0.5 * pw * ph:
                continue
            covered += 1
            for k in variants:
                g = geoms[k][int(np.argmax(inter))]
                if g is not None:
                    widths[k].append(float(g.size[2]))
                if g is not None and roi_contains(g, dist):
                    contains[k] += 1
                elif k == 'rois_3d':
                    misses.append({'frame': frame.name, 'distance_m': dist, 'z_range_m': None
                                   if g is None else [float(g.center[2] - g.size[2] / 2),
                                                      float(g.center[2] + g.size[2] / 2)]})
    return {'people': people, 'ms_3d': _summary(ms), 'beyond_sensor_range': beyond,
            'covered_by_a_roi': covered,
            'estimators': {k: {'range_contains_distance': contains[k],
                               'contains_fraction': contains[k] / covered if covered else None,
                               'median_range_width_m':
                                   float(np.median(widths[k])) if widths[k] else None}
                           for k in variants},
            'misses': misses[:10]}


def _table(task: str, name: str, r: dict[str, Any]) -> str:
    if task == 'objects':
        t = r['ms_3d']
        lines = [f'{name}: {r["frames"]} frames, {r["objects"]} objects, {r["matched"]} '
                 f'matched (mask IoU >= {r["min_iou"]}); ~/candidates_3d '
                 f'{t.get("median", float("nan")):.1f} ms/frame median, '
                 f'{t.get("p90", float("nan")):.1f} p90',
                 '| estimator | n | median centre error (mm) | p90 (mm) | median size error (%) '
                 '| p90 (%) |', '|---|---|---|---|---|---|']
        for k, v in r['estimators'].items():
            c, s = v['centre_error_m'], v['size_error_rel']
            if not c['n']:
                continue
            lines.append(f'| {k} | {c["n"]} | {1000 * c["median"]:.1f} | {1000 * c["p90"]:.1f} '
                         f'| {100 * s["median"]:.1f} | {100 * s["p90"]:.1f} |')
        return '\n'.join(lines)
    return f'{name}: ' + json.dumps(r)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='python -m sdp_ros.evaluation.geometry3d',
                                     description=__doc__.split('\n')[0])
    parser.add_argument('task', choices=('objects', 'gaze', 'rois'))
    parser.add_argument('path', type=Path, help='frames folder (objects) or bag (gaze, rois)')
    parser.add_argument('--limit', type=int, default=None)
    parser.add_argument('--min-iou', type=float, default=0.5)
    parser.add_argument('--json', action='store_true')
    args = parser.parse_args(argv)
    bag = args.path.is_dir() and any(args.path.glob('*.mcap')) or any(args.path.glob('*.db3'))
    frames = iter_bag_frames(args.path, args.limit) if bag \
        else iter_frames_folder(args.path, args.limit)
    if args.task == 'objects':
        result = evaluate_objects(frames, args.min_iou)
    elif args.task == 'gaze':
        result = evaluate_gaze(frames)
    else:
        result = evaluate_rois(frames)
    print(json.dumps(result) if args.json else _table(args.task, args.path.name, result))
    return 0


if __name__ == '__main__':
    sys.exit(main())
