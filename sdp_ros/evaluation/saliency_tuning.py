"""Choosing the BD saliency defaults on real dev sets, with leave-one-set-out checks.

Evaluation-side (tests never need it). Every parameter of the ``'rgbd'`` model of
:mod:`sdp_ros.algorithms.bd_saliency` that is not the paper's is chosen here, on labelled
frames folders (``sdp_ros.data.frames``), by one rule: maximise ``J`` = the mean over the sets
of ``F_adaptive - MAE`` (each set counts once, whatever its size)::

    python -m sdp_ros.evaluation.saliency_tuning --frames ../shared/data/rgbd_sod_dev \\
        ../shared/data/mosd_dev ../shared/data/mosd_clutter_dev --out out/saliency_tuning

Stage 1 searches :data:`GRID` (every combination; ``--grid wide`` searches past its design
limits, :data:`WIDE_GRID`) with exact region-level metrics
(:func:`sdp_ros.evaluation.saliency_metrics.evaluate_regions`: the map is constant per region
before refinement); stage 2 chooses the refinement (:data:`REFINE_GRID`) for the stage-1 choice
with pixel metrics. The paper's own parameters (N, phi, alpha, beta, gamma) are not searched.

Scene-disjoint check (*leave one set out*): for every set, both stages are rerun on the other
sets only and the choice is scored on the held-out set; those are the numbers to quote as
held out. The result also has the stage-1 profile of every parameter (best ``J`` with the
parameter fixed to each value: a flat profile means the choice hardly matters) and a table of
the departures from the paper, each switched back to its paper value alone.

Output: JSON on stdout (``--json``: one line) and, with ``--out DIR``,
``saliency_tuning.json`` there.
"""
from __future__ import annotations

import argparse
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, replace
import itertools
import json
from pathlib import Path
import sys
from typing import Any

import numpy as np

from sdp_ros.algorithms.bd_saliency import (
    PRE_TUNING_SEGMENTATION,
    BdConfig,
    RegionTerms,
    combine_terms,
    inverse_depth,
    region_depth_foreground,
    region_terms,
    saliency_map,
    without_far_plateau,
)
from sdp_ros.data.frames import FramesError, iter_frames_folder
from sdp_ros.evaluation.common import progress, write_json
from sdp_ros.evaluation.saliency_metrics import (
    ImageScores,
    aggregate_scores,
    evaluate_image,
    evaluate_regions,
)

__all__ = ['GRID', 'GRIDS', 'REFINE_GRID', 'WIDE_GRID', 'TuneFrame', 'Tuner', 'load_sets',
           'main', 'objective', 'tune']

#: Stage-1 grid: segmentation (working width, k, min size, depth in the graph) and the depth
#: foreground (disc radius, saturation, smoothing, weight, BD gate). Its bounds are design
#: limits, not searched: ``seg_min_size`` <= 40 working px (0.2 % of a 160x120 image; a cup
#: on the desk bag is about 80), ``fg_tau`` >= 0.015 (above the relative depth noise of
#: stereo and ToF cameras at working distances, ~1 %), ``fg_weight`` <= 0.9 (colour contrast
#: keeps a tenth of the primary term where depth is valid). ``fg_line_factor`` (2) is fixed by
#: design too: without it the near part of a table whose edge drops to the floor protrudes.
GRID: dict[str, tuple[Any, ...]] = {
    'work_width': (120, 160),
    'seg_k': (100.0, 150.0, 250.0),
    'seg_min_size': (20, 40),
    'depth_weight': (0.0, 1.0),
    'fg_radius_frac': (0.1, 0.15, 0.2),
    'fg_tau': (0.015, 0.03, 0.06),
    'fg_sigma': (0.5, 1.0),
    'fg_weight': (0.5, 0.7, 0.9),
    'fg_bd_gate': (0.0, 0.25, 0.5),
}
#: Beyond the design limits (``--grid wide``): what the dev sets alone would pick.
WIDE_GRID: dict[str, tuple[Any, ...]] = {
    **{k: v for k, v in GRID.items() if k != 'fg_sigma'},
    'seg_min_size': (20, 40, 80),
    'fg_tau': (0.0075, 0.015, 0.03),
    'fg_weight': (0.7, 0.9, 1.0),
}
#: Stage-2 grid: the guided-filter refinement (radius 0 = off).
REFINE_GRID: dict[str, tuple[Any, ...]] = {
    'refine_radius_frac': (0.0, 0.005, 0.01, 0.02),
    'refine_eps': (0.001, 0.01),
}
#: Tiny grids for smoke tests (``--grid quick``).
QUICK_GRID: dict[str, tuple[Any, ...]] = {
    'seg_k': (100.0, 150.0), 'fg_weight': (0.0, 0.7), 'fg_bd_gate': (0.0, 0.5),
}
QUICK_REFINE_GRID: dict[str, tuple[Any, ...]] = {'refine_radius_frac': (0.0, 0.02)}
#: ``--grid`` choices: (stage-1 grid, stage-2 grid).
GRIDS: dict[str, tuple[dict[str, tuple[Any, ...]], dict[str, tuple[Any, ...]]]] = {
    'default': (GRID, REFINE_GRID), 'wide': (WIDE_GRID, REFINE_GRID),
    'quick': (QUICK_GRID, QUICK_REFINE_GRID),
}

_SEG_FIELDS = ('work_width', 'seg_k', 'seg_sigma', 'seg_min_size', 'depth_weight',
               'depth_sigma', 'n_bins', 'phi', 'alpha', 'beta')
_FG_FIELDS = ('fg_radius_frac', 'fg_tau', 'fg_sigma', 'fg_min_valid', 'fg_line_factor',
              'fg_trust')
#: Departures from the paper and their paper values (for the ablation table).
DEPARTURES: dict[str, dict[str, Any]] = {
    'no depth foreground (fg_weight 0, fg_bd_gate 0)': {'fg_weight': 0.0, 'fg_bd_gate': 0.0},
    'no BD gate (fg_bd_gate 0)': {'fg_bd_gate': 0.0},
    'disc opening only (fg_line_factor 0)': {'fg_line_factor': 0.0},
    'no refinement (refine_radius_frac 0)': {'refine_radius_frac': 0.0},
    'depth in the segmentation (depth_weight 1)': {'depth_weight': 1.0},
    "the package's old segmentation (k 150, min size 20, 160 px)": {
        'seg_k': 150.0, 'seg_min_size': 20, 'work_width': 160},
    'paper model (BdConfig.paper())': {'model': 'paper', **PRE_TUNING_SEGMENTATION},
}


@dataclass
class TuneFrame:
    """One labelled frame: colour, depth (as :class:`~sdp_ros.data.frames.EvalFrame`), mask."""

    name: str
    color_bgr: np.ndarray
    depth: np.ndarray | None
    salient: np.ndarray


def objective(per_set: Mapping[str, Mapping[str, float]], sets: Iterable[str]) -> float:
    """J: mean over ``sets`` of ``f_adaptive - mae``."""
    vals = [per_set[s]['f_adaptive'] - per_set[s]['mae'] for s in sets]
    return float(np.mean(vals)) if vals else float('nan')


def _summary(scores: Sequence[ImageScores]) -> dict[str, float]:
    agg = aggregate_scores(scores)
    return {'f_adaptive': agg['f_adaptive'], 'f_max': agg['f_max'], 'mae': agg['mae']}


def _grid(grid: Mapping[str, Sequence[Any]]) -> list[dict[str, Any]]:
    names = list(grid)
    return [dict(zip(names, vals, strict=True))
            for vals in itertools.product(*(grid[n] for n in names))]


class Tuner:
    """Caches the per-frame terms so that a grid costs little more than its segmentations."""

    def __init__(self, sets: Mapping[str, Sequence[TuneFrame]], base: BdConfig | None = None
                 ) -> None:
        self.sets = dict(sets)
        # Stage 1 without refinement (region-level metrics); stage 2 sets it.
        self.base = BdConfig(refine_radius_frac=0.0) if base is None else base
        self._terms: dict[tuple[Any, ...], tuple[RegionTerms, np.ndarray, np.ndarray]] = {}
        self._fg: dict[tuple[Any, ...], tuple[np.ndarray | None, np.ndarray | None]] = {}
        self._inv: dict[tuple[Any, ...], tuple[np.ndarray, np.ndarray]] = {}

    def config(self, params: Mapping[str, Any]) -> BdConfig:
        return replace(self.base, **params)

    def _frame_terms(self, s: str, i: int, cfg: BdConfig
                     ) -> tuple[RegionTerms, np.ndarray, np.ndarray]:
        key = (s, i) + tuple(getattr(cfg, f) for f in _SEG_FIELDS)
        hit = self._terms.get(key)
        if hit is None:
            fr = self.sets[s][i]
            seg_cfg = replace(cfg, use_rs=True, use_bd=True)
            terms = region_terms(fr.color_bgr, fr.depth, seg_cfg, depth_foreground_terms=False)
            flat = terms.full_labels().ravel()
            r = terms.n_regions
            area = np.bincount(flat, minlength=r).astype(np.float64)
            pos = np.bincount(flat, weights=fr.salient.ravel().astype(np.float64), minlength=r)
            hit = self._terms[key] = (terms, area, pos)
        return hit

    def terms(self, s: str, i: int, cfg: BdConfig) -> tuple[RegionTerms, np.ndarray, np.ndarray]:
        """Region terms (with the depth foreground of ``cfg``), full-res areas, GT counts."""
        terms, area, pos = self._frame_terms(s, i, cfg)
        fr = self.sets[s][i]
        if fr.depth is None or not cfg.uses_depth_foreground:
            return terms, area, pos
        key = (s, i) + tuple(getattr(cfg, f) for f in _SEG_FIELDS + _FG_FIELDS)
        fg = self._fg.get(key)
        if fg is None:
            inv_key = (s, i, terms.labels.shape, cfg.fg_trust)
            inv = self._inv.get(inv_key)
            if inv is None:
                depth = without_far_plateau(fr.depth) if cfg.fg_trust else fr.depth
                inv = self._inv[inv_key] = inverse_depth(depth, terms.labels.shape)
            fg = self._fg[key] = region_depth_foreground(fr.depth, terms.labels, cfg, inv)
        return replace(terms, fg=fg[0], fg_conf=fg[1]), area, pos

    def evaluate(self, params: Mapping[str, Any], sets: Iterable[str] | None = None
                 ) -> dict[str, dict[str, float]]:
        """Per-set ``f_adaptive``, ``f_max``, ``mae`` of the full model with ``params``."""
        cfg = self.config(params)
        out = {}
        for s in (self.sets if sets is None else sets):
            scores = []
            for i, fr in enumerate(self.sets[s]):
                terms, area, pos = self.terms(s, i, cfg)
                score = combine_terms(terms, cfg)
                if cfg.refines:
                    sal = saliency_map(fr.color_bgr, terms.full_labels(), score, cfg)
                    scores.append(evaluate_image(sal, fr.salient))
                else:
                    scores.append(evaluate_regions(score, area, pos))
            out[s] = _summary(scores)
        return out

    def search(self, grid: Mapping[str, Sequence[Any]], fixed: Mapping[str, Any] | None = None,
               tag: str = 'grid') -> list[tuple[dict[str, Any], dict[str, dict[str, float]]]]:
        """Every combination of ``grid`` (on top of ``fixed``), evaluated on every set."""
        combos = _grid(grid)
        rows = []
        for k, combo in enumerate(combos):
            params = {**(fixed or {}), **combo}
            rows.append((params, self.evaluate(params)))
            if (k + 1) % 100 == 0 or k + 1 == len(combos):
                progress('saliency-tuning', f'{tag}: {k + 1}/{len(combos)}')
        return rows


def _best(rows: Sequence[tuple[dict[str, Any], dict[str, dict[str, float]]]],
          sets: Sequence[str]) -> tuple[dict[str, Any], dict[str, dict[str, float]]]:
    """Row with the highest J on ``sets`` (first of equals: grid order)."""
    return max(rows, key=lambda row: objective(row[1], sets))


def _profiles(rows: Sequence[tuple[dict[str, Any], dict[str, dict[str, float]]]],
              grid: Mapping[str, Sequence[Any]], sets: Sequence[str]
              ) -> dict[str, dict[str, float]]:
    out: dict[str, dict[str, float]] = {}
    for name, values in grid.items():
        out[name] = {str(v): max(objective(r, sets) for p, r in rows if p[name] == v)
                     for v in values}
    return out


def _round(obj: Any) -> Any:
    if isinstance(obj, float):
        return round(obj, 4)
    if isinstance(obj, dict):
        return {k: _round(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_round(v) for v in obj]
    return obj


def tune(sets: Mapping[str, Sequence[TuneFrame]], grid: Mapping[str, Sequence[Any]] = GRID,
         refine_grid: Mapping[str, Sequence[Any]] = REFINE_GRID) -> dict[str, Any]:
    """Both stages on all sets, the leave-one-set-out check and the departures table.

    Returns
    -------
    dict
        ``selected`` (params, per-set metrics, J), ``loso`` (per held-out set: the params
        chosen on the others and the held-out metrics), ``paper`` (per-set metrics of
        :meth:`BdConfig.paper`), ``departures`` (per-set metrics with each departure switched
        back), ``profiles`` (stage-1 best J per parameter value), ``stage2`` (every refinement
        of the all-sets stage-1 choice with its J), ``grid``, ``refine_grid``.
    """
    names = list(sets)
    if not names:
        raise ValueError('no sets to tune on')
    tuner = Tuner(sets)
    rows = tuner.search(grid, tag='stage 1')

    stage2: list[dict[str, Any]] = []

    def choose(on: Sequence[str]) -> tuple[dict[str, Any], dict[str, dict[str, float]]]:
        params, _ = _best(rows, on)
        refine_rows = tuner.search(refine_grid, fixed=params, tag=f'stage 2 on {"+".join(on)}')
        if not stage2:  # the first call: on all sets
            stage2.extend({'params': {k: p[k] for k in refine_grid}, 'J': objective(r, on),
                           'per_set': r} for p, r in refine_rows)
        return _best(refine_rows, on)

    chosen, per_set = choose(names)
    loso: dict[str, Any] = {}
    if len(names) > 1:
        for held in names:
            others = [s for s in names if s != held]
            p, r = choose(others)
            loso[held] = {'params': p, 'chosen_on': others, 'held_out': r[held],
                          'on_chosen_sets_J': objective(r, others)}
    departures = {label: tuner.evaluate({**chosen, **change})
                  for label, change in DEPARTURES.items()}
    return _round({
        'sets': {s: len(frames) for s, frames in sets.items()},
        'objective': 'J = mean over sets of (f_adaptive - mae)',
        'selected': {'params': chosen, 'per_set': per_set, 'J': objective(per_set, names)},
        'loso': loso,
        'paper': tuner.evaluate(dict(DEPARTURES['paper model (BdConfig.paper())'])),
        'departures': departures,
        'profiles': _profiles(rows, grid, names),
        'stage2': stage2,
        'grid': {k: list(v) for k, v in grid.items()},
        'refine_grid': {k: list(v) for k, v in refine_grid.items()},
    })


def load_sets(folders: Sequence[str | Path], limit: int | None = None
              ) -> dict[str, list[TuneFrame]]:
    """Frames with a non-empty salient mask of each folder, keyed by the folder's name."""
    out: dict[str, list[TuneFrame]] = {}
    for folder in folders:
        frames = [TuneFrame(f.name, f.color_bgr, f.depth_m, np.asarray(f.salient_mask, bool))
                  for f in iter_frames_folder(folder, limit)
                  if f.salient_mask is not None and f.salient_mask.any()]
        if not frames:
            raise FramesError(f'{folder}: no frames with a salient ground-truth mask')
        out[Path(folder).name] = frames
    return out


def main(argv: list[str] | None = None,
         loader: Callable[..., dict[str, list[TuneFrame]]] = load_sets) -> int:
    p = argparse.ArgumentParser(prog='python -m sdp_ros.evaluation.saliency_tuning',
                                description=__doc__.split('\n')[0])
    p.add_argument('--frames', nargs='+', required=True, type=Path,
                   help='labelled frames folders, one set each')
    p.add_argument('--limit', type=int, default=None, help='at most N frames per set')
    p.add_argument('--grid', choices=list(GRIDS), default='default',
                   help='default: within the design limits; wide: beyond them; quick: smoke test')
    p.add_argument('--json', action='store_true', help='print one JSON line on stdout')
    p.add_argument('--out', type=Path, default=None, help='write saliency_tuning.json here')
    args = p.parse_args(argv)
    try:
        sets = loader(args.frames, args.limit)
    except FramesError as exc:
        print(f'saliency_tuning: error: {exc}', file=sys.stderr)
        return 2
    result = tune(sets, *GRIDS[args.grid])
    result['grid_name'] = args.grid
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        write_json(args.out / 'saliency_tuning.json', result)
    print(json.dumps(result) if args.json else json.dumps(result, indent=2))
    return 0


if __name__ == '__main__':
    sys.exit(main())
