"""Evaluation of object candidates as in Sec. IV of the ICRA 2015 object-discovery paper.

Pure module (no rclpy). A candidate is *correct* if it satisfies the Pascal criterion, IoU
with a ground-truth object > 0.5 (on bounding boxes, as for the Washington dataset, or on
masks). For the top ``k`` candidates of every frame:

* precision@k = (# correct candidates among the top k) / (# candidates considered);
* recall@k = (# ground-truth objects matched by at least one of the top k) / (# objects);

both pooled over all frames. :func:`recall_auc` is the area under recall(n) for n = 1..N,
normalised by N (so in [0, 1]; the paper prints it x 100).

:func:`load_frames` reads a "frames folder" (``/work/shared/data/README.md``): mOSD-style
``<name>_rgb.png``, ``<name>_depth_mm.png``, ``<name>_label_objects.png`` (labels >= 2 are
objects) and ``intrinsics.json``.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
import json
from pathlib import Path
from typing import Any

import cv2
import numpy as np

__all__ = [
    'Frame',
    'box_iou_matrix',
    'load_frames',
    'mask_iou_matrix',
    'precision_recall_at',
    'recall_auc',
    'recall_curve',
]


@dataclass
class Frame:
    """One RGB-D frame with ground-truth object masks."""

    name: str
    bgr: np.ndarray
    depth_m: np.ndarray
    intrinsics: tuple[float, float, float, float]
    gt_masks: list[np.ndarray]


def load_frames(frames_dir: str | Path, names: Sequence[str] | None = None) -> list[Frame]:
    """Load a mOSD-style frames folder (sorted by the frame's number)."""
    d = Path(frames_dir)
    intr_d = json.loads((d / 'intrinsics.json').read_text())
    intr = (float(intr_d['fx']), float(intr_d['fy']), float(intr_d['cx']), float(intr_d['cy']))
    scale = float(intr_d.get('depth_scale_m_per_unit', 0.001))
    if names is None:
        found = [p.name[:-len('_rgb.png')] for p in d.glob('*_rgb.png')]
        names = sorted(found, key=lambda n: (int(''.join(c for c in n if c.isdigit()) or 0), n))
    out: list[Frame] = []
    for n in names:
        bgr = cv2.imread(str(d / f'{n}_rgb.png'), cv2.IMREAD_COLOR)
        dep = cv2.imread(str(d / f'{n}_depth_mm.png'), cv2.IMREAD_UNCHANGED)
        lab = cv2.imread(str(d / f'{n}_label_objects.png'), cv2.IMREAD_UNCHANGED)
        if bgr is None or dep is None or lab is None:
            raise FileNotFoundError(f'incomplete frame {n} in {d}')
        depth = dep.astype(np.float32) * np.float32(scale)
        depth[dep == 0] = np.nan
        gts = [lab == v for v in np.unique(lab) if v >= 2]
        out.append(Frame(n, bgr, depth, intr, gts))
    return out


def _as_mask(c: Any) -> np.ndarray:
    return np.asarray(getattr(c, 'mask', c), dtype=bool)


def _box(m: np.ndarray) -> tuple[int, int, int, int]:
    ys = np.flatnonzero(m.any(axis=1))
    xs = np.flatnonzero(m.any(axis=0))
    if ys.size == 0:
        return (0, 0, -1, -1)
    return (int(xs[0]), int(ys[0]), int(xs[-1]), int(ys[-1]))


def box_iou_matrix(a: Sequence[tuple[int, int, int, int]],
                   b: Sequence[tuple[int, int, int, int]]) -> np.ndarray:
    """IoU of inclusive pixel boxes ``(x0, y0, x1, y1)``, shape (len(a), len(b))."""
    if len(a) == 0 or len(b) == 0:
        return np.zeros((len(a), len(b)))
    A = np.asarray(a, np.float64)
    B = np.asarray(b, np.float64)
    ix = np.minimum(A[:, None, 2], B[None, :, 2]) - np.maximum(A[:, None, 0], B[None, :, 0]) + 1
    iy = np.minimum(A[:, None, 3], B[None, :, 3]) - np.maximum(A[:, None, 1], B[None, :, 1]) + 1
    inter = np.clip(ix, 0, None) * np.clip(iy, 0, None)
    aa = np.clip(A[:, 2] - A[:, 0] + 1, 0, None) * np.clip(A[:, 3] - A[:, 1] + 1, 0, None)
    ab = np.clip(B[:, 2] - B[:, 0] + 1, 0, None) * np.clip(B[:, 3] - B[:, 1] + 1, 0, None)
    union = aa[:, None] + ab[None, :] - inter
    return np.where(union > 0, inter / np.maximum(union, 1e-9), 0.0)


def mask_iou_matrix(a: Sequence[Any], b: Sequence[Any]) -> np.ndarray:
    """IoU of boolean masks (or objects with ``.mask``), shape (len(a), len(b))."""
    if len(a) == 0 or len(b) == 0:
        return np.zeros((len(a), len(b)))
    A = np.stack([_as_mask(m).ravel() for m in a]).astype(np.float32)
    B = np.stack([_as_mask(m).ravel() for m in b]).astype(np.float32)
    inter = A @ B.T
    union = A.sum(1)[:, None] + B.sum(1)[None, :] - inter
    return np.where(union > 0, inter / np.maximum(union, 1e-9), 0.0)


def _iou(cands: Sequence[Any], gts: Sequence[Any], use_boxes: bool) -> np.ndarray:
    if use_boxes:
        return box_iou_matrix([_box(_as_mask(c)) for c in cands],
                              [_box(_as_mask(g)) for g in gts])
    return mask_iou_matrix(cands, gts)


def precision_recall_at(candidates_per_frame: Sequence[Sequence[Any]],
                        gt_masks_per_frame: Sequence[Sequence[Any]],
                        ks: Sequence[int] = (1, 5, 10, 20, 50), iou: float = 0.5,
                        use_boxes: bool = True) -> dict[int, tuple[float, float]]:
    """Pooled precision and recall of the top-k candidates (paper Sec. IV).

    Parameters
    ----------
    candidates_per_frame : sequence of sequences
        Per frame, ranked candidates (best first): bool masks or objects with ``.mask``.
    gt_masks_per_frame : sequence of sequences of (H, W) bool
        Ground-truth object masks per frame.
    ks : sequence of int
        Cut-offs.
    iou : float
        Pascal threshold (correct if IoU > ``iou``).
    use_boxes : bool
        Compare bounding rectangles (paper, Washington) instead of masks.

    Returns
    -------
    dict
        ``{k: (precision, recall)}``.
    """
    if len(candidates_per_frame) != len(gt_masks_per_frame):
        raise ValueError('candidates and ground truth must have the same number of frames')
    ious = [_iou(list(c), list(g), use_boxes)
            for c, g in zip(candidates_per_frame, gt_masks_per_frame, strict=True)]
    n_gt = sum(len(g) for g in gt_masks_per_frame)
    out: dict[int, tuple[float, float]] = {}
    for k in ks:
        correct = 0
        considered = 0
        found = 0
        for m in ious:
            top = m[:k] > iou
            considered += top.shape[0]
            if top.size:
                correct += int(top.any(axis=1).sum())
                found += int(top.any(axis=0).sum())
        prec = correct / considered if considered else 0.0
        rec = found / n_gt if n_gt else 0.0
        out[int(k)] = (prec, rec)
    return out


def recall_curve(candidates_per_frame: Sequence[Sequence[Any]],
                 gt_masks_per_frame: Sequence[Sequence[Any]], max_n: int = 50,
                 iou: float = 0.5, use_boxes: bool = True) -> np.ndarray:
    """Pooled recall for ``n = 1 .. max_n`` candidates per frame, shape (max_n,)."""
    res = precision_recall_at(candidates_per_frame, gt_masks_per_frame,
                              ks=range(1, max_n + 1), iou=iou, use_boxes=use_boxes)
    return np.array([res[n][1] for n in range(1, max_n + 1)])


def recall_auc(candidates_per_frame: Sequence[Sequence[Any]],
               gt_masks_per_frame: Sequence[Sequence[Any]], max_n: int = 50,
               iou: float = 0.5, use_boxes: bool = True) -> float:
    """Area under recall vs number of candidates (1..max_n), normalised to [0, 1]."""
    return float(recall_curve(candidates_per_frame, gt_masks_per_frame, max_n, iou,
                              use_boxes).mean())


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m sdp_ros.evaluation.discovery_metrics --frames DIR [--split odd]
    [--methods ...]``.

    Prints recall / precision at k and the recall AUC (1..50) per method and ranking, and
    the median wall / CPU time per frame.
    """
    import argparse
    import time

    from sdp_ros.algorithms.discovery import DiscoveryConfig, discover_objects

    ap = argparse.ArgumentParser(prog='python -m sdp_ros.evaluation.discovery_metrics')
    ap.add_argument('--frames', required=True)
    ap.add_argument('--split', default='odd', choices=('odd', 'even', 'all'))
    ap.add_argument('--methods', default='M1,M2,M3,M4')
    ap.add_argument('--rankings', default='R1')
    ap.add_argument('--max-frames', type=int, default=0)
    ap.add_argument('--masks', action='store_true', help='mask IoU instead of box IoU')
    ap.add_argument('--threads', type=int, default=1, help='cv2.setNumThreads (default 1)')
    args = ap.parse_args(argv)
    cv2.setNumThreads(args.threads)
    frames = load_frames(args.frames)

    def idx(n: str) -> int:
        return int(''.join(c for c in n if c.isdigit()) or 0)

    if args.split != 'all':
        want = 1 if args.split == 'odd' else 0
        frames = [f for f in frames if idx(f.name) % 2 == want]
    if args.max_frames:
        frames = frames[:args.max_frames]
    ks = (1, 5, 10, 20, 50)
    gts = [f.gt_masks for f in frames]
    print(f'{len(frames)} frames ({args.split}), {sum(len(g) for g in gts)} objects, '
          f'{"mask" if args.masks else "box"} IoU > 0.5')
    for meth in args.methods.split(','):
        for rk in args.rankings.split(','):
            cfg = DiscoveryConfig(method=meth.strip(), ranking=rk.strip(), top_n=50)
            cands = []
            wall, cpu = [], []
            for f in frames:
                t0, c0 = time.perf_counter(), time.process_time()
                res = discover_objects(f.bgr, f.depth_m, f.intrinsics, cfg)
                wall.append(time.perf_counter() - t0)
                cpu.append(time.process_time() - c0)
                cands.append(res.candidates)
            pr = precision_recall_at(cands, gts, ks, use_boxes=not args.masks)
            auc = recall_auc(cands, gts, 50, use_boxes=not args.masks)
            rec = ' '.join(f'R@{k}={pr[k][1]:.2f}' for k in ks)
            prec = ' '.join(f'P@{k}={pr[k][0]:.2f}' for k in ks)
            print(f'{meth}+{rk}: {rec} | {prec} | AUC={auc:.3f} | '
                  f'n={np.mean([len(c) for c in cands]):.1f} | '
                  f'median wall {1000 * np.median(wall):.0f} ms, '
                  f'cpu {1000 * np.median(cpu):.0f} ms')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
