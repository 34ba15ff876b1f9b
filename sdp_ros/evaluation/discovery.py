"""The ``discovery`` subcommand of ``sdp-evaluate`` (:mod:`sdp_ros.evaluation.cli`): recall /
precision vs number of candidates and AUC of M1-M4 and R1-R3, its summary table, curves and
figures.

The protocol and its scoring are :mod:`sdp_ros.evaluation.discovery_recall`; this module turns
command-line options into that evaluation and writes what it found, so that the numbers in
docs/results/discovery.md come from one command. Output of :func:`run` (one JSON object):
``frames``, ``objects``, ``split``, ``source``, ``iou``, ``criterion``, ``max_n``, ``r3`` (how R3
was scored: ``model`` or ``cross-validated`` with the folds), ``config`` (``default`` or
``paper``), ``methods`` and ``rankings`` (per entry: ``recall_at`` and ``precision_at`` with keys
``"1" "5" "10" "20" "50"``, ``auc``, ``mask`` (the same with mask IoU), ``mean_candidates``,
``wall_ms_median``, ``cpu_ms_median`` (the candidate generation of the pool it came from -- M1 and
M2 share the M4 pool -- plus its ranking), ``config``; with ``--max-n`` above 50 also the recall
at ``max_n``, e.g. the recall of the whole pool with ``--max-n 400``), ``buckets`` (``frames``,
``objects`` and ``methods`` per bucket), ``worst_frames`` and, for sequences, ``over_time``. A
progress bar with ETA runs on stderr, and a summary table is printed there at the end. With
``--out DIR`` also ``discovery_curves.json`` (recall and precision for n = 1..max_n, per method
and bucket), ``discovery_recall.png`` and ``worst_frames/*.png`` (the ``--worst`` frames with the
lowest recall@20 of M4, or of the first method without M4: ground-truth boxes green when found,
red when missed, and the top-20 candidate contours coloured by source with their ranks).
"""
from __future__ import annotations

import argparse
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import replace
import math
from pathlib import Path
import sys
from typing import Any

import numpy as np

from sdp_ros.algorithms.camera import Intrinsics
from sdp_ros.algorithms.discovery import METHODS, RANKINGS, DiscoveryConfig
from sdp_ros.algorithms.drawing import outlined_text
from sdp_ros.data.frames import EvalFrame, iter_frames_folder
from sdp_ros.evaluation.common import output_dir, pyplot, save_figure, write_json
from sdp_ros.evaluation.discovery_metrics import box_iou_matrix
from sdp_ros.evaluation.discovery_recall import (
    IOU,
    KS,
    WORST_K,
    box_xyxy,
    evaluate_frames,
    frame_index,
    select_split,
)

__all__ = ['add_arguments', 'draw_worst_frame', 'main', 'plot_results', 'run', 'segments_figure',
           'summary_table']


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``sdp-evaluate discovery`` (besides the common ones)."""
    parser.add_argument('--extra-frames', nargs='+', type=Path, default=[],
                        help='more frames folders evaluated together with --frames')
    parser.add_argument('--split', choices=('all', 'odd', 'even'), default='all',
                        help='frames evaluated by the parity of the number in their name '
                             '(bags: position); default all')
    parser.add_argument('--cv', choices=('auto', 'on', 'off'), default='auto',
                        help="R3 scoring: 'on' = scene-disjoint cross-validation (an SVM per "
                             "held-out scene group), 'off' = the model (refused on its "
                             "training frames), 'auto' = 'on' exactly when some frame trained "
                             'the model')
    parser.add_argument('--paper', action='store_true',
                        help="the paper's pipeline: plain pool merge, planar patches only, no "
                             'object hypotheses, the 12 paper features (R3 cross-validated)')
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
    parser.add_argument('--worst', type=int, default=6,
                        help='overlays of this many worst frames under --out (default 6)')
    parser.add_argument('--threads', type=int, default=1,
                        help='cv2.setNumThreads for the run (default 1: one core)')


# --------------------------------------------------------------------------- pieces


# --------------------------------------------------------------------------- output


def _strip(result: dict[str, Any]) -> dict[str, Any]:
    """The result without the curve arrays and private keys, floats rounded (stdout)."""
    def clean(obj: Any) -> Any:
        if isinstance(obj, dict):
            return {k: clean(v) for k, v in obj.items()
                    if not k.startswith('curve_') and not k.startswith('_')}
        if isinstance(obj, list):
            return [clean(v) for v in obj]
        if isinstance(obj, float):
            return obj if math.isnan(obj) else round(obj, 4)
        return obj
    return clean(result)


def _curve_entry(d: dict[str, Any]) -> dict[str, Any]:
    return {'n': list(range(1, len(d['curve_recall']) + 1)),
            'recall': [round(float(v), 6) for v in d['curve_recall']],
            'precision': [round(float(v), 6) for v in d['curve_precision']],
            'mask_recall': [round(float(v), 6) for v in d['mask']['curve_recall']],
            'mask_precision': [round(float(v), 6) for v in d['mask']['curve_precision']]}


def _curves(result: dict[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for group in ('methods', 'rankings'):
        out[group] = {name: _curve_entry(d) for name, d in result[group].items()}
    out['buckets'] = {b: {name: _curve_entry(d) for name, d in v['methods'].items()}
                      for b, v in result.get('buckets', {}).items()}
    return out


def summary_table(result: dict[str, Any]) -> str:
    """Plain-text table of recall@k and AUC per method, ranking and bucket."""
    ks = [k for k in KS if k <= result['max_n']]
    head = f"{'':16s}" + ''.join(f'{"R@" + str(k):>7s}' for k in ks) + f'{"AUC":>7s}' + \
        f'{"ms":>7s}'
    lines = [f"discovery: {result['frames']} frames, {result['objects']} objects, box IoU > "
             f"0.5, {result['config']} config, R3 {result['r3']['scoring']}", head]

    def row(name: str, d: dict[str, Any]) -> str:
        ms = d.get('cpu_ms_median')
        return f'{name:16s}' + ''.join(f"{d['recall_at'][str(k)]:7.3f}" for k in ks) + \
            f"{d['auc']:7.3f}" + (f'{ms:7.0f}' if ms is not None else '')

    for d in result['methods'].values():
        lines.append(row(d['config'], d))
    for d in result['rankings'].values():
        lines.append(row(d['config'] + ' (rank)', d))
    for b, v in result.get('buckets', {}).items():
        lines.append(f"objects {b}: {v['frames']} frames, {v['objects']} objects")
        for d in v['methods'].values():
            lines.append(row('  ' + d['config'], d))
    worst = result.get('worst_frames', [])[:5]
    if worst:
        lines.append('worst frames (recall@20 of ' + worst[0]['method'] + '): ' + ', '.join(
            f"{w['frame']} {w['recall_at_20']:.2f} ({w['objects']} obj.)" for w in worst))
    return '\n'.join(lines)


def plot_results(result: dict[str, Any], path: str | Path, title: str = '') -> Path:
    """Recall / precision vs number of candidates (paper Figs. 6, 8, 9) and recall per
    object-count bucket, as one PNG."""
    plt = pyplot()

    buckets = result.get('buckets', {})
    panels = 3 + len(buckets) + (1 if 'over_time' in result else 0)
    fig, axes = plt.subplots(1, panels, figsize=(4.1 * panels, 3.6), dpi=80)
    axes = np.atleast_1d(axes)
    n = np.arange(1, result['max_n'] + 1)
    spec = [(axes[0], result['methods'], 'curve_recall', 'recall', 'recall, box IoU > 0.5'),
            (axes[1], result['methods'], 'curve_precision', 'precision',
             'precision, box IoU > 0.5'),
            (axes[2], result['rankings'], 'curve_recall', 'recall', 'rankings (recall)')]
    for j, (b, v) in enumerate(buckets.items()):
        spec.append((axes[3 + j], v['methods'], 'curve_recall', 'recall',
                     f"{b} objects ({v['frames']} frames)"))
    for ax, group, key, ylab, ttl in spec:
        for name, d in group.items():
            lw = 2.2 if name in ('M4', 'R3') else 1.3
            ax.plot(n, d[key], lw=lw, label=f"{d['config']} (AUC {100 * d['auc']:.0f})")
        ax.set_xlabel('number of candidates')
        ax.set_ylabel(ylab)
        ax.set_ylim(0, 1.02)
        ax.set_xlim(1, result['max_n'])
        ax.grid(alpha=0.3)
        if group:
            ax.legend(fontsize=7, loc='lower right' if ylab == 'recall' else 'upper right')
        ax.set_title(ttl, fontsize=9)
    if 'over_time' in result:
        ax = axes[-1]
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


_SOURCE_BGR = {'M1': (0, 165, 255), 'M2': (255, 255, 0), 'M3': (255, 0, 255)}


def draw_worst_frame(bgr: np.ndarray, gt_boxes: np.ndarray, cands: Sequence[Any],
                     title: str) -> np.ndarray:
    """Overlay: ground-truth boxes (green found by a top candidate, red missed), candidate
    contours coloured by source (M1 orange, M2 cyan, M3 magenta) with their ranks."""
    import cv2

    out = bgr.copy()
    gtb = [(int(b[0]), int(b[1]), int(b[2]), int(b[3])) for b in gt_boxes]
    found: list[bool] = [False] * len(gtb)
    if len(cands) and gtb:
        iou = box_iou_matrix([box_xyxy(c.bbox_xywh) for c in cands], gtb)
        found = np.asarray((iou > IOU).any(axis=0)).tolist()
    for c in reversed(list(cands)):
        m = np.ascontiguousarray(c.mask, dtype=np.uint8)
        cnts, _ = cv2.findContours(m, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
        cv2.drawContours(out, cnts, -1, _SOURCE_BGR.get(c.source, (0, 255, 0)), 1,
                         cv2.LINE_AA)
    for c in cands:
        x, y, _, _ = c.bbox_xywh
        outlined_text(out, str(c.rank), (int(x) + 2, int(y) + 12), 0.4, (0, 0, 0), 1,
                      outline=(255, 255, 255), outline_px=1)
    for b, f in zip(gt_boxes, found, strict=True):
        cv2.rectangle(out, (int(b[0]), int(b[1])), (int(b[2]), int(b[3])),
                      (0, 200, 0) if f else (0, 0, 255), 2)
    cv2.rectangle(out, (0, 0), (out.shape[1], 18), (0, 0, 0), -1)
    cv2.putText(out, title, (4, 13), cv2.FONT_HERSHEY_SIMPLEX, 0.42, (255, 255, 255), 1,
                cv2.LINE_AA)
    return out


def _write_worst(result: dict[str, Any], frames: dict[str, np.ndarray], out_dir: Path,
                 n: int) -> list[str]:
    import cv2

    pool_of = {fp.key: (i, fp) for i, fp in enumerate(result['_pools'])}
    d = out_dir / 'worst_frames'
    d.mkdir(parents=True, exist_ok=True)
    written = []
    for rank, w in enumerate(result['worst_frames'][:n], start=1):
        i, fp = pool_of[w['frame']]
        bgr = frames.get(w['frame'])
        if bgr is None:
            continue
        title = (f"{w['frame']}: {w['method']} recall@{WORST_K} {w['recall_at_20']:.2f} "
                 f"of {w['objects']} objects (green found, red missed)")
        img = draw_worst_frame(bgr, fp.gt_boxes, result['_ranked'][i], title)
        p = d / f"{rank:02d}_{w['frame'].replace('/', '_')}.png"
        cv2.imwrite(str(p), img)
        written.append(str(p))
    return written


def _count_frames(dirs: Sequence[Path], limit: int | None, split: str) -> int | None:
    total = 0
    for d in dirs:
        names = [p.name[:-len('_rgb.png')] for p in Path(d).glob('*_rgb.png')]
        if limit is not None:
            names = sorted(names)[:limit]
        if split != 'all':
            want = 1 if split == 'odd' else 0
            names = [n for k, n in enumerate(names) if frame_index(n, k) % 2 == want]
        total += len(names)
    return total


def run(args: argparse.Namespace, frames: Iterable[EvalFrame]) -> dict[str, Any]:
    """``sdp-evaluate discovery``: evaluate, write curves / plot to ``--out``, return scalars."""
    import cv2

    frames_dir = getattr(args, 'frames', None)
    extra = [Path(p) for p in (getattr(args, 'extra_frames', None) or [])]
    bag = getattr(args, 'bag', None)
    split = getattr(args, 'split', 'all')
    if split == 'auto':
        split = 'all'
    sequence = getattr(args, 'sequence', None)
    if sequence is None:
        sequence = bag is not None
    max_n = int(getattr(args, 'max_n', 50))
    if max_n < 1:
        raise ValueError(f'max_n must be >= 1, got {max_n}')
    limit = getattr(args, 'limit', None)
    keep: dict[str, np.ndarray] = {}  # colour images, for the worst-frame overlays

    def tagged() -> Iterator[tuple[Path | None, EvalFrame]]:
        main_dir = Path(frames_dir) if frames_dir is not None else None
        for f in select_split(frames, split, bag=bag is not None):
            keep[f'{main_dir.name}/{f.name}' if main_dir else f.name] = f.color_bgr
            yield main_dir, f
        for d in extra:
            for f in select_split(iter_frames_folder(d, limit), split):
                keep[f'{d.name}/{f.name}'] = f.color_bgr
                yield d, f

    total = None
    if bag is None and frames_dir is not None:
        total = _count_frames([Path(frames_dir)] + extra, limit, split)
    old_threads = cv2.getNumThreads()
    cv2.setNumThreads(int(getattr(args, 'threads', 1)))
    try:
        result = evaluate_frames(
            tagged(), methods=list(getattr(args, 'methods', None) or METHODS),
            ranking=getattr(args, 'ranking', 'R3'),
            rankings=list(getattr(args, 'rankings', RANKINGS)),
            rankings_method=getattr(args, 'rankings_method', 'M4'),
            max_n=max_n, sequence=bool(sequence), progress=True,
            svm_model_path=str(getattr(args, 'svm_model', '') or ''),
            cv=getattr(args, 'cv', 'auto'), paper=bool(getattr(args, 'paper', False)),
            total=total)
    finally:
        cv2.setNumThreads(old_threads)
    src = bag if bag is not None else frames_dir
    result['split'] = split
    result['source'] = [str(src)] + [str(p) for p in extra] if extra else (
        str(src) if src is not None else None)
    out_dir = output_dir(args)
    if out_dir is not None:
        write_json(out_dir / 'discovery_curves.json',
                   {'source': result['source'], 'frames': result['frames'], **_curves(result)})
        names = ', '.join(Path(str(s)).name for s in ([src] + extra))
        plot_results(result, out_dir / 'discovery_recall.png',
                     f'{names}: {result["frames"]} frames ({split}), '
                     f'{result["objects"]} objects, {result["config"]} config')
        result['worst_frame_overlays'] = _write_worst(result, keep, out_dir,
                                                      int(getattr(args, 'worst', 6)))
    print(summary_table(result), file=sys.stderr)
    return _strip(result)


# --------------------------------------------------------------------------- segments figure

def _frame_intrinsics(folder: Path, frame: EvalFrame) -> Intrinsics:
    """The frame's intrinsics, else the folder's per-frame ``camera.json``, else the nodes'
    fallback ``fx = fy = 0.8 W``."""
    import json

    if frame.intrinsics is not None:
        return Intrinsics(*frame.intrinsics)
    cam = folder / 'camera.json'
    if cam.is_file():
        d = json.loads(cam.read_text()).get(frame.name)
        if d:
            return Intrinsics(float(d['fx']), float(d['fy']), float(d['cx']), float(d['cy']))
    h, w = frame.depth_m.shape
    return Intrinsics(0.8 * w, 0.8 * w, (w - 1) / 2.0, (h - 1) / 2.0)


def segments_figure(items: Sequence[tuple[Path, EvalFrame]], path: str | Path,
                    cfg: DiscoveryConfig | None = None, width: int = 256) -> Path:
    """Rows of: colour with the 10 best M4 candidates, M1 segments, M2 convex groups, M3
    supervoxels and their groups (random colours, black = no segment), each ``width`` px
    wide. Works on unlabelled frames (e.g. the RealSense tabletop set)."""
    import cv2

    from sdp_ros.algorithms.discovery import _segmentations, discover_objects
    from sdp_ros.algorithms.supervoxels import supervoxel_segmentation

    cfg = cfg or DiscoveryConfig()

    def colours(lab: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
        lut = np.random.default_rng(1).integers(40, 255, (int(lab.max()) + 1, 3)).astype(
            np.uint8)
        lut[0] = 0
        return cv2.resize(lut[lab], (shape[1], shape[0]), interpolation=cv2.INTER_NEAREST)

    def titled(img: np.ndarray, text: str) -> np.ndarray:
        h = int(round(img.shape[0] * width / img.shape[1]))
        out = cv2.resize(img, (width, h), interpolation=cv2.INTER_AREA)
        cv2.rectangle(out, (0, 0), (width, 16), (0, 0, 0), -1)
        cv2.putText(out, text, (3, 12), cv2.FONT_HERSHEY_SIMPLEX, 0.38, (255, 255, 255), 1,
                    cv2.LINE_AA)
        return out

    rows = []
    for folder, fr in items:
        intr = _frame_intrinsics(folder, fr)
        bgr, depth = fr.color_bgr, fr.depth_m
        h, w = bgr.shape[:2]
        work = (max(1, round(h * cfg.work_scale)), max(1, round(w * cfg.work_scale)))
        res = discover_objects(bgr, depth, intr, replace(cfg, top_n=10))
        top = draw_worst_frame(bgr, np.zeros((0, 4)), res.candidates, '')
        segs = {s.source: s for s in _segmentations(('M1', 'M2'), bgr, depth, intr, cfg, work)}
        m3 = supervoxel_segmentation(bgr, depth, intr, cfg.supervoxel, out_shape=work)
        tiles = [titled(top, f'{folder.name}/{fr.name}: top 10 M4 candidates'),
                 titled(colours(segs['M1'].glue[0], (h, w)),
                        f"M1 Felzenszwalb: {int(segs['M1'].glue[0].max())} segments")]
        g2 = segs['M2'].single[0] if segs['M2'].single else segs['M2'].glue[0]
        tiles.append(titled(colours(g2, (h, w)), f'M2 convex groups: {len(np.unique(g2)) - 1}'))
        tiles.append(titled(colours(m3.patches, (h, w)),
                            f'M3 supervoxels: {len(np.unique(m3.patches)) - 1}'))
        if m3.groups is not None:
            tiles.append(titled(colours(m3.groups, (h, w)),
                                f'M3 groups: {len(np.unique(m3.groups)) - 1}'))
        rows.append(np.hstack(tiles))
    widest = max(r.shape[1] for r in rows)
    img = np.vstack([np.pad(r, ((0, 0), (0, widest - r.shape[1]), (0, 0))) for r in rows])
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(path), img)
    return path


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m sdp_ros.evaluation.discovery segments --frames DIR[:name,...] ... --out
    PNG``: the :func:`segments_figure` of the named (default: first two) frames of each
    folder."""
    import cv2

    ap = argparse.ArgumentParser(prog='python -m sdp_ros.evaluation.discovery')
    sub = ap.add_subparsers(dest='cmd', required=True)
    s = sub.add_parser('segments', help='figure of the segmentations and the best candidates')
    s.add_argument('--frames', nargs='+', required=True,
                   help='frames folders, each optionally with :name1,name2 (frame names)')
    s.add_argument('--out', type=Path, required=True)
    args = ap.parse_args(argv)
    cv2.setNumThreads(1)
    items = []
    for spec in args.frames:
        folder, _, names = spec.partition(':')
        want = [n for n in names.split(',') if n]
        got = [f for f in iter_frames_folder(Path(folder))
               if (f.name in want if want else True)]
        items += [(Path(folder), f) for f in (got if want else got[:2])]
    print(segments_figure(items, args.out))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
