"""Leave-one-dataset-out choice of SDP's ROI-extent defaults (``margin_px``, ``margin_px_per_m``,
``side_search_px``).

A default is only credible on data it was not chosen on: :func:`score_grid` measures every
configuration of a small grid (object recall and pixels kept, as ``sdp-evaluate sdp``) on
every dataset, and :func:`leave_one_out` chooses, for each dataset in turn, the configuration
from the *other* choosing datasets alone and reports it on the held-out one; the overall
choice uses every choosing dataset. The rule (:func:`choose`): a configuration is feasible when
every choosing dataset with targets keeps >= ``min_recall`` of them whole and every dataset of
``budget_sets`` keeps <= ``max_kept`` of its pixels; among the feasible the lowest mean pixels
kept wins, ties going to the configuration with fewer terms switched on (fewer free
parameters); without a feasible one the highest worst-case recall wins. Extra datasets (the
stereo-degraded copies) are scored, never chosen on. Pure (numpy); the command::

    python -m sdp_ros.evaluation.sdp_lodo --frames ../shared/data/mosd_dev ... \\
        --bags bags/zed_corridor ... --extra-frames out/degraded/mosd_dev_stereo ... --out DIR
"""
from __future__ import annotations

import argparse
from collections.abc import Iterable, Sequence
import itertools
import json
from pathlib import Path
import sys
from typing import Any

import numpy as np

from sdp_ros.algorithms.sdp import rois_to_mask, run_sdp
from sdp_ros.algorithms.sdp_config import SdpConfig
from sdp_ros.data.frames import EvalFrame, load_frames
from sdp_ros.evaluation.sdp_regions import (
    bag_targets,
    boxes_inside,
    centre_crop,
    frame_ground_truth,
)

__all__ = ['GRID_FIELDS', 'choose', 'default_grid', 'leave_one_out', 'main', 'score_grid']

#: The SdpConfig fields the grid varies.
GRID_FIELDS = ('margin_px', 'margin_px_per_m', 'side_search_px')


def default_grid() -> list[dict[str, Any]]:
    """Every ``margin_px`` in (0, 8, 16, 32) x ``margin_px_per_m`` in (0, 1, 1.5, 2, 3) x
    ``side_search_px`` in (0, 32, 64)."""
    return [dict(zip(GRID_FIELDS, v, strict=True)) for v in
            itertools.product((0, 8, 16, 32), (0.0, 1.0, 1.5, 2.0, 3.0), (0, 32, 64))]


def score_grid(frames: Sequence[EvalFrame], grid: Sequence[dict[str, Any]], targets: str,
               max_depth_m: float = 13.0, min_visible: float = 0.5) -> list[dict[str, Any]]:
    """Object recall, pixels kept and the same-budget centre-crop recall of every grid
    configuration (``SdpConfig(**g)``) and of :meth:`SdpConfig.paper` (the last row,
    ``'paper': True``) on ``frames``; ground truth as in ``sdp-evaluate sdp``."""
    gts = [frame_ground_truth(f, max_depth_m if f.metric_depth else None, min_visible,
                              targets) for f in frames]
    rows = []
    for g in [*grid, {'paper': True}]:
        cfg = SdpConfig.paper() if g.get('paper') else SdpConfig(**g)
        inside = centre = n = 0
        kept = []
        for f, gt in zip(frames, gts, strict=True):
            rois = run_sdp(f.depth_m, cfg).rois
            share = float(np.count_nonzero(rois_to_mask(rois, f.depth_m.shape))) / f.depth_m.size
            kept.append(share)
            inside += int(boxes_inside(gt, rois).sum())
            centre += int(boxes_inside(gt, [centre_crop(f.depth_m.shape, share)]).sum())
            n += gt.shape[0]
        rows.append({**g, 'object_recall': inside / n if n else None,
                     'centre_crop_recall': centre / n if n else None,
                     'pixels_kept': float(np.mean(kept)), 'gt_objects': n})
    return rows


def _terms(row: dict[str, Any]) -> int:
    return sum(1 for k in GRID_FIELDS if row.get(k))


def choose(results: dict[str, list[dict[str, Any]]], sets: Iterable[str],
           budget_sets: Iterable[str] = (), min_recall: float = 0.99,
           max_kept: float = 0.70) -> int:
    """Index of the grid configuration chosen on ``sets`` (rule: module docstring).

    ``results[name]`` are :func:`score_grid` rows of one dataset (same grid order; a last
    ``'paper'`` row is never chosen).
    """
    sets = list(sets)
    budget = [s for s in budget_sets if s in sets]
    n = min(sum(1 for r in results[s] if not r.get('paper')) for s in sets)
    best: tuple[Any, ...] | None = None
    best_i = 0
    for i in range(n):
        recalls = [results[s][i]['object_recall'] for s in sets
                   if results[s][i]['object_recall'] is not None]
        worst = min(recalls) if recalls else 1.0
        kept = float(np.mean([results[s][i]['pixels_kept'] for s in sets]))
        feasible = worst >= min_recall and all(
            results[s][i]['pixels_kept'] <= max_kept for s in budget)
        key = (0, kept, _terms(results[sets[0]][i])) if feasible else (1, -worst, kept)
        if best is None or key < best:
            best, best_i = key, i
    return best_i


def leave_one_out(results: dict[str, list[dict[str, Any]]], choosing: Sequence[str],
                  budget_sets: Iterable[str] = (), min_recall: float = 0.99,
                  max_kept: float = 0.70) -> dict[str, Any]:
    """Per held-out choosing dataset: the configuration chosen on the others and its row on
    the held-out one; ``all``: the choice on every choosing dataset and its row on every
    dataset of ``results`` (extra datasets included)."""
    budget = list(budget_sets)
    folds = {}
    for held in choosing:
        i = choose(results, [s for s in choosing if s != held], budget, min_recall, max_kept)
        folds[held] = results[held][i]
    i_all = choose(results, choosing, budget, min_recall, max_kept)
    return {'folds': folds, 'chosen': {k: results[choosing[0]][i_all][k] for k in GRID_FIELDS},
            'all': {s: rows[i_all] for s, rows in results.items()},
            'paper': {s: rows[-1] for s, rows in results.items() if rows[-1].get('paper')}}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog='python -m sdp_ros.evaluation.sdp_lodo',
                                description=__doc__.split('\n')[0])
    p.add_argument('--frames', nargs='*', default=[], help='choosing frames folders')
    p.add_argument('--bags', nargs='*', default=[], help='choosing generated bags')
    p.add_argument('--extra-frames', nargs='*', default=[],
                   help='frames folders scored but never chosen on (stereo-degraded copies)')
    p.add_argument('--budget', nargs='*', default=['mosd_dev', 'mosd_clutter_dev'],
                   help='datasets whose pixels kept must stay <= --max-kept')
    p.add_argument('--min-recall', type=float, default=0.99)
    p.add_argument('--max-kept', type=float, default=0.70)
    p.add_argument('--out', type=Path, default=None, help='write lodo.json here')
    args = p.parse_args(argv)
    sources: list[tuple[str, dict[str, Any], str, bool]] = []
    for d in args.frames:
        sources.append((Path(d).name, {'frames': d}, 'person', True))
    for b in args.bags:
        sources.append((Path(b).name, {'bag': b}, bag_targets(b), True))
    for d in args.extra_frames:
        sources.append((Path(d).name, {'frames': d}, 'person', False))
    grid = default_grid()
    results: dict[str, list[dict[str, Any]]] = {}
    for name, src, targets, _ in sources:
        results[name] = score_grid(list(load_frames(**src)), grid, targets)
        print(f'[sdp_lodo] {name} done', file=sys.stderr)
    choosing = [name for name, _, _, c in sources if c]
    out = leave_one_out(results, choosing, args.budget, args.min_recall, args.max_kept)
    out['grid'] = results
    text = json.dumps(out, indent=1)
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / 'lodo.json').write_text(text)
    print(json.dumps({k: out[k] for k in ('chosen', 'folds', 'all', 'paper')}, indent=1))
    return 0


if __name__ == '__main__':
    sys.exit(main())
