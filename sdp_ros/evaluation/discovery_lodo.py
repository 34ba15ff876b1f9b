"""Leave-one-dataset-out (LODO) evaluation of object discovery: every dataset row is scored with an
R3 model, fusion offset and lead source chosen without that dataset.

The scene-group cross-validation of :mod:`sdp_ros.evaluation.discovery_recall` pools mOSD learn and
mOSD clutter, so a value chosen on the pool has seen both; the project's rule for defaults is
stricter: a value is scored only on datasets it was not chosen on, each dataset on its own row next
to the paper's algorithm and the single sources. For every held-out dataset the R3 SVM is trained
exactly as the shipped one (``discovery_training.fit_model``: scene-disjoint inner folds, Platt
scaling, the M1 offset of ``fusion='nms'``) on the other datasets, the ``fusion='lead'`` source is
the one of M1 / M2 with the higher mean recall (n = 1..50) on the training frames, and the held-out
frames are ranked by M1, M2, M3 alone and by the M4 fusions ``lead`` (default), ``nms`` and
``pool`` (the paper's), and ``lead`` with the other lead source. Extra rows (e.g. the stereo-
degraded copy of a dataset) are scored with the model of the dataset they were made from and never
choose anything. With ``--paper`` the paper's whole pipeline
(:func:`~sdp_ros.evaluation.discovery_recall.paper_config`, its 12 features) is trained and scored
the same way, as one more M4 column. Box IoU > 0.5, recall pooled over frames, per object-count
bucket as well.
"""
from __future__ import annotations

import argparse
from collections.abc import Iterable, Sequence
from dataclasses import replace
import json
from pathlib import Path
import pickle
import sys
from typing import Any

import cv2
import numpy as np

from sdp_ros.algorithms.discovery import LEADS, SOURCES, DiscoveryConfig, rank_candidates
from sdp_ros.algorithms.discovery_ranking import SvmModel
from sdp_ros.data.frames import EvalFrame, iter_bag_frames
from sdp_ros.evaluation.discovery_metrics import box_iou_matrix
from sdp_ros.evaluation.discovery_pools import FramePools, collect_pools, scene_groups
from sdp_ros.evaluation.discovery_recall import (
    BUCKETS,
    KS,
    box_xyxy,
    bucket_of,
    paper_config,
    pooled_curves,
)
from sdp_ros.evaluation.discovery_training import FEATURE_SETS, fit_model, iter_folders

__all__ = ['COLUMNS', 'choose_lead', 'lodo_splits', 'main', 'markdown_tables', 'run_lodo',
           'score_frames']

#: Result columns: name -> (method, fusion); 'M4' is the default fusion.
COLUMNS = {'M1': ('M1', 'lead'), 'M2': ('M2', 'lead'), 'M3': ('M3', 'lead'),
           'M4': ('M4', 'lead'), 'M4 nms': ('M4', 'nms'), 'M4 pool': ('M4', 'pool')}


def lodo_splits(datasets: Sequence[str]) -> list[tuple[str, tuple[str, ...]]]:
    """``(held-out dataset, training datasets)`` for every dataset, in order.

    Raises
    ------
    ValueError
        Fewer than two datasets, or a name given twice.
    """
    names = list(datasets)
    if len(set(names)) != len(names):
        raise ValueError(f'datasets must be distinct: {names}')
    if len(names) < 2:
        raise ValueError('leave-one-dataset-out needs at least 2 datasets')
    return [(d, tuple(o for o in names if o != d)) for d in names]


def _frame_ious(fp: FramePools, model: SvmModel | None, cfg: DiscoveryConfig,
                max_n: int) -> np.ndarray:
    """Box IoU (candidates x objects) of the top ``max_n`` of one frame, ranked by ``cfg``."""
    pm = 'M3' if cfg.method == 'M3' else 'M4'
    pool = fp.pools[pm]
    sel = [i for i, s in enumerate(pool.sources) if s in SOURCES[cfg.method]]
    sub = pool.subset(SOURCES[cfg.method])
    scores = None
    if cfg.ranking == 'R3' and len(sub):
        assert model is not None and sub.features is not None
        scores = model.predict_proba(sub.features,
                                     sub.sources if cfg.fusion == 'nms' else None)
    elif cfg.ranking == 'R3':
        scores = np.zeros(0)
    assert len(sel) == len(sub)
    res = rank_candidates(sub, replace(cfg, top_n=max_n), model, scores=scores)
    gt = [(int(b[0]), int(b[1]), int(b[2]), int(b[3])) for b in fp.gt_boxes]
    box = box_iou_matrix([box_xyxy(c.bbox_xywh) for c in res.candidates], gt)
    return np.asarray(box).reshape(len(res.candidates), len(gt))


def score_frames(frame_pools: Sequence[FramePools], model: SvmModel | None,
                 cfg: DiscoveryConfig, max_n: int = 50) -> dict[str, Any]:
    """Pooled box recall at :data:`KS` and AUC of ``cfg`` on the frames, overall and per
    object-count bucket."""
    ious = [_frame_ious(fp, model, cfg, max_n) for fp in frame_pools]
    n_gt = [len(fp.gt_boxes) for fp in frame_pools]

    def block(idx: Sequence[int]) -> dict[str, Any]:
        _, rec = pooled_curves([ious[i] for i in idx], sum(n_gt[i] for i in idx), max_n)
        return {'recall_at': {str(k): float(rec[k - 1]) for k in KS if k <= max_n},
                'auc': float(rec.mean()), 'frames': len(idx),
                'objects': int(sum(n_gt[i] for i in idx))}

    out = block(range(len(frame_pools)))
    out['buckets'] = {}
    for name in BUCKETS:
        idx = [i for i, k in enumerate(n_gt) if bucket_of(k) == name]
        if idx:
            out['buckets'][name] = block(idx)
    return out


def choose_lead(frame_pools: Sequence[FramePools], model: SvmModel,
                cfg: DiscoveryConfig, max_n: int = 50) -> tuple[str, dict[str, float]]:
    """The ``fusion_lead`` of the training frames: the source of :data:`LEADS` whose own
    ranking has the higher mean recall over n = 1..``max_n`` (ties: the first of LEADS)."""
    auc = {s: score_frames(frame_pools, model, replace(cfg, method=s), max_n)['auc']
           for s in LEADS}
    best = max(LEADS, key=lambda s: (auc[s], -LEADS.index(s)))
    return best, auc


def _train(frame_pools: Sequence[FramePools], names: Sequence[str],
           fusion_offsets: bool) -> SvmModel:
    groups = scene_groups([fp.plane for fp in frame_pools], [fp.folder for fp in frame_pools])
    return fit_model(frame_pools, groups, names, fusion_offsets=fusion_offsets)


def run_lodo(pools: dict[str, list[FramePools]], extra: dict[str, tuple[str, list[FramePools]]],
             paper_pools: dict[str, list[FramePools]] | None = None, max_n: int = 50,
             log: Any = None) -> dict[str, Any]:
    """The LODO table (see the module docstring).

    Parameters
    ----------
    pools : dict
        Dataset name -> its frames' pools (default pipeline, default R3 features).
    extra : dict
        Extra row name -> (the dataset it was made from, its pools): scored with that
        dataset's held-out model and lead.
    paper_pools : dict, optional
        The same datasets' (and extra rows') pools of the paper's pipeline and features:
        adds the column 'paper'.
    max_n : int
    log : callable, optional
        ``log(message)``.
    """
    base = DiscoveryConfig()
    rows: dict[str, Any] = {}
    for held, train in lodo_splits(list(pools)):
        tr = [fp for d in train for fp in pools[d]]
        model = _train(tr, FEATURE_SETS['default'], True)
        lead, auc = choose_lead(tr, model, base, max_n)
        if log is not None:
            log(f'held out {held}: trained on {", ".join(train)} ({len(tr)} frames), lead '
                f'{lead} (training AUC {auc}), M1 offset {model.source_offsets}')
        paper_model = None
        if paper_pools is not None:
            ptr = [fp for d in train for fp in paper_pools[d]]
            paper_model = _train(ptr, FEATURE_SETS['paper'], False)
        targets = [(held, held)] + [(name, name) for name, (src, _) in extra.items()
                                    if src == held]
        for row, key in targets:
            fps = pools[key] if key in pools else extra[key][1]
            cols = {}
            for col, (method, fusion) in COLUMNS.items():
                cfg = replace(base, method=method, fusion=fusion, fusion_lead=lead)
                cols[col] = score_frames(fps, model, cfg, max_n)
            other = next(s for s in LEADS if s != lead)  # what the choice of the lead gave up
            cols[f'M4 lead {other}'] = score_frames(
                fps, model, replace(base, method='M4', fusion_lead=other), max_n)
            if paper_pools is not None:
                pfps = paper_pools[key]
                cols['paper'] = score_frames(pfps, paper_model,
                                             replace(paper_config(), method='M4'), max_n)
            rows[row] = {'trained_on': list(train), 'lead': lead, 'training_auc': auc,
                         'fusion_offsets': dict(model.source_offsets),
                         'chooses': row == held, 'columns': cols}
    return {'criterion': 'box IoU > 0.5', 'max_n': max_n, 'ks': [k for k in KS if k <= max_n],
            'rows': rows}


def markdown_tables(result: dict[str, Any]) -> str:
    """Per row (and bucket): recall at every k of each column, M4's margin over the best of
    M1-M3."""
    ks = result['ks']
    out = []
    for row, r in result['rows'].items():
        cols = r['columns']
        names = list(cols)
        out.append(f"\n**{row}** (trained on {', '.join(r['trained_on'])}; lead "
                   f"{r['lead']}; {cols['M4']['frames']} frames, {cols['M4']['objects']} "
                   'objects)\n')
        out.append('| bucket | k | ' + ' | '.join(names) + ' | M4 - max(M1, M2, M3) |')
        out.append('|---' * (len(names) + 3) + '|')
        parts = [('all', {c: cols[c] for c in names})]
        for b in BUCKETS:
            if b in cols['M4']['buckets']:
                parts.append((b, {c: cols[c]['buckets'][b] for c in names}))
        for bname, blk in parts:
            for k in ks:
                rec = {c: blk[c]['recall_at'][str(k)] for c in names}
                margin = rec['M4'] - max(rec['M1'], rec['M2'], rec['M3'])
                label = (f"{bname} ({blk['M4']['frames']}, {blk['M4']['objects']})"
                         if k == ks[0] else '')
                out.append(f'| {label} | {k} | ' + ' | '.join(f'{rec[c]:.3f}' for c in names)
                           + f' | {margin:+.3f} |')
    return '\n'.join(out)


def _load_pools(folder: Path, cfg: DiscoveryConfig, names: Sequence[str],
                cache: Path | None, tag: str) -> list[FramePools]:
    """Pools of a frames folder or of a generated bag (a directory with ``metadata.yaml``),
    named by the folder (bags: one scene group each)."""
    path = None if cache is None else cache / f'{folder.name}.{tag}.pkl'
    if path is not None and path.is_file():
        return list(pickle.loads(path.read_bytes()))
    if (folder / 'metadata.yaml').is_file():
        frames: Iterable[tuple[Path | None, EvalFrame]] = (
            (None, f) for f in iter_bag_frames(folder))
    else:
        frames = iter_folders([folder])
    fps = collect_pools(frames, replace(cfg, ranking='R1'), ('M4', 'M3'), names, None,
                        pack=True)
    for fp in fps:
        fp.folder = folder.name
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(pickle.dumps(fps))
    return fps


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m sdp_ros.evaluation.discovery_lodo --frames DIR DIR ... [--extra
    NAME=DIR ...] [--paper] [--cache DIR] [--json PATH]``: prints the markdown tables."""
    ap = argparse.ArgumentParser(prog='python -m sdp_ros.evaluation.discovery_lodo')
    ap.add_argument('--frames', nargs='+', type=Path, required=True,
                    help='labelled frames folders or generated bags with instance masks, '
                         'one dataset each (>= 2)')
    ap.add_argument('--extra', nargs='*', default=[],
                    help='DATASET=DIR: an extra row made from DATASET (e.g. its stereo-'
                         'degraded copy), scored with the model trained without DATASET')
    ap.add_argument('--paper', action='store_true', help="add the paper's pipeline column")
    ap.add_argument('--cache', type=Path, default=None,
                    help='directory for the candidate pools (reused when present)')
    ap.add_argument('--json', type=Path, default=None, help='write the result here')
    args = ap.parse_args(argv)
    cv2.setNumThreads(1)
    base = DiscoveryConfig()
    names = FEATURE_SETS['default']
    pools = {d.name: _load_pools(d, base, names, args.cache, 'default') for d in args.frames}
    extra: dict[str, tuple[str, list[FramePools]]] = {}
    dirs = {d.name: d for d in args.frames}
    for spec in args.extra:
        src, sep, folder = spec.partition('=')
        if not sep or src not in pools:
            raise SystemExit(f'--extra {spec!r}: expected DATASET=DIR with DATASET one of '
                             f'{sorted(pools)}')
        d = Path(folder)
        extra[d.name] = (src, _load_pools(d, base, names, args.cache, 'default'))
        dirs[d.name] = d
    paper_pools = None
    if args.paper:
        pcfg = paper_config()
        paper_pools = {n: _load_pools(d, pcfg, FEATURE_SETS['paper'], args.cache, 'paper')
                       for n, d in dirs.items()}
    result = run_lodo(pools, extra, paper_pools,
                      log=lambda m: print(m, file=sys.stderr, flush=True))
    result['command'] = 'python -m sdp_ros.evaluation.discovery_lodo ' + ' '.join(
        sys.argv[1:] if argv is None else argv)
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(result, indent=1))
    print(markdown_tables(result))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
