"""Choosing the BD saliency defaults by leave-one-dataset-out, with one row per dataset.

Evaluation-side (tests never need it). The ``'rgbd'`` model's values that are not the paper's
are fixed by design except the few of :data:`GRID` (the weight of the depth foreground and of
its BD gate; the depth-trust measure of :mod:`sdp_ros.algorithms.bd_depth` has no parameter).
A value is only ever scored on a dataset it was not chosen on: for every selection set, the
grid point with the highest ``J`` = mean over the *other* sets of ``F_adaptive - MAE`` (each
set counts once) is scored on the held-out set; the shipped default is the choice on all of
them. Report-only sets (``--report``: stereo-degraded copies, 8-bit re-quantised copies with
``--requantise``) are never used to choose; each is scored with the choice that did not see
its source set (the selection set whose name its own name starts with)::

    python -m sdp_ros.evaluation.saliency_tuning --frames ../shared/data/rgbd_sod_dev \\
        ../shared/data/mosd_dev ../shared/data/mosd_clutter_dev \\
        --report out/degraded/*_stereo --requantise --out out/saliency_tuning

Every row lists the held-out default, the paper's model (:meth:`BdConfig.paper`), the
colour-only map, the baselines of :mod:`sdp_ros.evaluation.saliency_baselines` (FT, SR, RC,
centre) in F and MAE, and whether the default is never worse than the paper and the centre
prior on both. Region-level metrics are exact (the map is constant per region, no refinement).
Output: JSON on stdout (``--json``: one line) and, with ``--out DIR``, ``saliency_tuning.json``.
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
from sdp_ros.evaluation import saliency_baselines as baselines
from sdp_ros.evaluation.common import progress, write_json
from sdp_ros.evaluation.saliency_metrics import (
    ImageScores,
    aggregate_scores,
    evaluate_image,
    evaluate_regions,
)

__all__ = ['BASELINES', 'GRID', 'GRIDS', 'MODEL_ROWS', 'TuneFrame', 'Tuner', 'choose',
           'load_sets', 'lodo', 'main', 'objective', 'requantise_8bit', 'source_of', 'tune']

#: The grid searched by leave-one-dataset-out: the two weights of the depth foreground (in the
#: primary term and in the BD gate). Everything else is by design or the paper's.
GRID: dict[str, tuple[Any, ...]] = {
    'fg_weight': (0.5, 0.7, 0.9),
    'fg_bd_gate': (0.0, 0.25, 0.5),
}
#: Tiny grid for smoke tests (``--grid quick``).
QUICK_GRID: dict[str, tuple[Any, ...]] = {'fg_weight': (0.0, 0.9)}
#: ``--grid`` choices.
GRIDS: dict[str, dict[str, tuple[Any, ...]]] = {'default': GRID, 'quick': QUICK_GRID}
#: Baseline maps scored on every row (name: function of the BGR image).
BASELINES: dict[str, Callable[[np.ndarray], np.ndarray]] = {
    'FT': baselines.frequency_tuned, 'SR': baselines.spectral_residual,
    'RC': baselines.region_contrast, 'centre': baselines.centre_prior,
}
#: Rows of the report besides the held-out default (params on top of the default).
MODEL_ROWS: dict[str, dict[str, Any]] = {
    'paper': {'model': 'paper', **PRE_TUNING_SEGMENTATION},
    'colour_only': {'fg_weight': 0.0, 'fg_bd_gate': 0.0},
    'no_trust': {'fg_trust': False},
}

_SEG_FIELDS = ('work_width', 'seg_k', 'seg_sigma', 'seg_min_size', 'depth_weight',
               'depth_sigma', 'n_bins', 'phi', 'alpha', 'beta')
_FG_FIELDS = ('fg_radius_frac', 'fg_tau', 'fg_sigma', 'fg_min_valid', 'fg_line_factor',
              'fg_trust')
#: Departures from the paper and their paper values (for the ablation table).
DEPARTURES: dict[str, dict[str, Any]] = {
    'depth always trusted (fg_trust false)': {'fg_trust': False},
    'no depth foreground (fg_weight 0, fg_bd_gate 0)': {'fg_weight': 0.0, 'fg_bd_gate': 0.0},
    'no BD gate (fg_bd_gate 0)': {'fg_bd_gate': 0.0},
    'disc opening only (fg_line_factor 0)': {'fg_line_factor': 0.0},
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
        # Without refinement: region-level metrics are exact.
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

    def untrusted_frames(self, params: Mapping[str, Any], s: str) -> list[str]:
        """Frames of set ``s`` whose depth :func:`~sdp_ros.algorithms.bd_depth.depth_trust`
        rejects with ``params`` (their map is the colour-only one)."""
        cfg = self.config(params)
        out = []
        for i, fr in enumerate(self.sets[s]):
            terms = self.terms(s, i, cfg)[0]
            if terms.fg_conf is not None and not terms.fg_conf.any():
                out.append(fr.name)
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


def choose(rows: Sequence[tuple[dict[str, Any], dict[str, dict[str, float]]]],
           on: Sequence[str]) -> dict[str, Any]:
    """Parameters of the grid row with the highest J on the sets ``on`` (first of equals)."""
    if not on:
        raise ValueError('no sets to choose on')
    return dict(_best(rows, on)[0])


def source_of(name: str, selection: Sequence[str]) -> str | None:
    """The selection set a report-only set was made from: the longest selection name that
    ``name`` starts with (``rgbd_sod_dev_stereo`` -> ``rgbd_sod_dev``), or None."""
    hits = [s for s in selection if name.startswith(s)]
    return max(hits, key=len) if hits else None


def lodo(rows: Sequence[tuple[dict[str, Any], dict[str, dict[str, float]]]],
         selection: Sequence[str], report: Sequence[str] = ()) -> dict[str, dict[str, Any]]:
    """Leave-one-dataset-out choices: for every row name, the params and the sets chosen on.

    A selection set gets the choice on all the other selection sets; a report-only set the
    choice without its :func:`source_of` set (all selection sets when it has none). With a
    single selection set there is nothing to hold out: its row gets the choice on itself,
    marked ``held_out: False``.
    """
    out: dict[str, dict[str, Any]] = {}
    for name in list(selection) + list(report):
        src = name if name in selection else source_of(name, selection)
        on = [s for s in selection if s != src] or list(selection)
        out[name] = {'params': choose(rows, on), 'chosen_on': on,
                     'held_out': src is None or src not in on}
    return out


def _baseline_scores(frames: Sequence[TuneFrame]) -> dict[str, dict[str, float]]:
    return {name: _summary([evaluate_image(fn(f.color_bgr), f.salient) for f in frames])
            for name, fn in BASELINES.items()}


def tune(sets: Mapping[str, Sequence[TuneFrame]], grid: Mapping[str, Sequence[Any]] = GRID,
         report: Mapping[str, Sequence[TuneFrame]] | None = None,
         with_baselines: bool = True) -> dict[str, Any]:
    """The leave-one-dataset-out selection and its per-dataset table.

    Parameters
    ----------
    sets : mapping of name to frames
        Selection sets (each counts once in J).
    grid : mapping of parameter to values
        Searched on top of :class:`BdConfig`'s other defaults.
    report : mapping of name to frames, optional
        Report-only sets (degraded, re-quantised): scored, never chosen on.
    with_baselines : bool
        Score the :data:`BASELINES` maps on every row.

    Returns
    -------
    dict
        ``selected`` (params chosen on all selection sets, per-set metrics, J), ``rows`` (per
        dataset: ``default`` = the held-out choice, ``chosen_on``, ``held_out``, ``params``,
        ``untrusted_frames`` (where the depth-trust check switched DF off), the
        :data:`MODEL_ROWS` and baselines, and ``never_worse``: the default's F >= and MAE
        <= the paper's and the centre prior's), ``departures`` (each departure switched back
        alone, on the selection sets), ``profiles`` (best J on all selection sets per value),
        ``grid``.
    """
    names = list(sets)
    if not names:
        raise ValueError('no sets to tune on')
    report = dict(report or {})
    tuner = Tuner({**sets, **report})
    rows = tuner.search(grid, tag='grid')
    chosen = choose(rows, names)
    table: dict[str, Any] = {}
    for name, fold in lodo(rows, names, list(report)).items():
        row: dict[str, Any] = dict(fold)
        row['frames'] = len(tuner.sets[name])
        row['default'] = tuner.evaluate(fold['params'], [name])[name]
        row['untrusted_frames'] = tuner.untrusted_frames(fold['params'], name)
        for label, change in MODEL_ROWS.items():
            row[label] = tuner.evaluate({**fold['params'], **change}, [name])[name]
        if with_baselines:
            row.update(_baseline_scores(tuner.sets[name]))
        refs = [r for r in ('paper', 'centre') if r in row]
        row['never_worse'] = all(
            row['default']['f_adaptive'] >= row[r]['f_adaptive']
            and row['default']['mae'] <= row[r]['mae'] for r in refs)
        table[name] = row
        progress('saliency-tuning', f'row {name} done')
    per_set = tuner.evaluate(chosen, names)
    departures = {label: tuner.evaluate({**chosen, **change}, names)
                  for label, change in DEPARTURES.items()}
    return _round({
        'sets': {s: len(frames) for s, frames in sets.items()},
        'report_sets': {s: len(frames) for s, frames in report.items()},
        'objective': 'J = mean over the sets chosen on of (f_adaptive - mae)',
        'selected': {'params': chosen, 'per_set': per_set, 'J': objective(per_set, names)},
        'rows': table,
        'departures': departures,
        'profiles': _profiles(rows, grid, names),
        'grid': {k: list(v) for k, v in grid.items()},
    })


def requantise_8bit(depth: np.ndarray | None) -> np.ndarray | None:
    """``depth`` as an RGB-D salient-object set stores it: 8-bit relative, no invalid value.

    Valid depth is min-max normalised to 0..254, invalid pixels become 255 (the far end, as
    stereo holes arrive in that format) and the result is the loader's ``(d8 + 1) / 256``.
    """
    if depth is None:
        return None
    d = np.asarray(depth, np.float32)
    valid = np.isfinite(d) & (d > 0)
    d8 = np.full(d.shape, 255.0, np.float32)
    if valid.any():
        lo, hi = float(d[valid].min()), float(d[valid].max())
        d8[valid] = np.round(254.0 * (d[valid] - lo) / max(hi - lo, 1e-12))
    return ((d8 + 1.0) / 256.0).astype(np.float32)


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


def _requantised(sets: Mapping[str, Sequence[TuneFrame]]) -> dict[str, list[TuneFrame]]:
    """8-bit copies of the sets that are not 8-bit already (any pixel invalid or > 256 levels)."""
    out = {}
    for name, frames in sets.items():
        if all(f.depth is None or (np.all(np.isfinite(f.depth) & (f.depth > 0))
                                   and np.unique(f.depth).size <= 256) for f in frames):
            continue
        out[f'{name}_8bit'] = [replace(f, depth=requantise_8bit(f.depth)) for f in frames]
    return out


def main(argv: list[str] | None = None,
         loader: Callable[..., dict[str, list[TuneFrame]]] = load_sets) -> int:
    p = argparse.ArgumentParser(prog='python -m sdp_ros.evaluation.saliency_tuning',
                                description=__doc__.split('\n')[0])
    p.add_argument('--frames', nargs='+', required=True, type=Path,
                   help='labelled frames folders to choose on, one set each')
    p.add_argument('--report', nargs='*', default=[], type=Path,
                   help='frames folders only to report (degraded copies), never chosen on')
    p.add_argument('--requantise', action='store_true',
                   help='also report an 8-bit re-quantised copy of every set with metric depth')
    p.add_argument('--limit', type=int, default=None, help='at most N frames per set')
    p.add_argument('--grid', choices=list(GRIDS), default='default',
                   help='default: the LODO grid; quick: smoke test')
    p.add_argument('--no-baselines', action='store_true', help='skip FT, SR, RC, centre')
    p.add_argument('--json', action='store_true', help='print one JSON line on stdout')
    p.add_argument('--out', type=Path, default=None, help='write saliency_tuning.json here')
    args = p.parse_args(argv)
    try:
        sets = loader(args.frames, args.limit)
        report = loader(args.report, args.limit) if args.report else {}
    except FramesError as exc:
        print(f'saliency_tuning: error: {exc}', file=sys.stderr)
        return 2
    if args.requantise:
        report.update(_requantised({**sets, **report}))
    result = tune(sets, GRIDS[args.grid], report, with_baselines=not args.no_baselines)
    result['grid_name'] = args.grid
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        write_json(args.out / 'saliency_tuning.json', result)
    print(json.dumps(result) if args.json else json.dumps(result, indent=2))
    return 0


if __name__ == '__main__':
    sys.exit(main())
