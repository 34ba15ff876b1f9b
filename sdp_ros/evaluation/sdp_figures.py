"""Figures of the SDP evaluation: per-frame overlays and the paper's Figs. 2-3.

What ``sdp-evaluate sdp --out DIR`` draws from a result of :func:`sdp_ros.evaluation.sdp.run`:
the overlay of one frame (ROIs, ground truth kept or cut, filtered edges, border band), the
object recall vs pixels kept curve over rho and ROI mode, the cumulative detector time vs rho
(Fig. 2) and ACC vs IoU threshold (Fig. 3). Headless matplotlib
(:func:`sdp_ros.evaluation.common.pyplot`).
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

import cv2
import numpy as np

from sdp_ros.algorithms.sdp import SdpResult
from sdp_ros.evaluation.common import pyplot, save_figure
from sdp_ros.evaluation.sdp_regions import boxes_inside

__all__ = ['draw_evaluation_overlay', 'plot_regions', 'plot_results']


def draw_evaluation_overlay(bgr: np.ndarray, dbg: SdpResult, gt: np.ndarray) -> np.ndarray:
    """Colour image with the filtered edges (red), the border band (darkened), the ROIs
    (green) and the ground-truth boxes (blue: fully inside an ROI, red: not)."""
    out = bgr.copy()
    h, w = out.shape[:2]
    g = dbg.gamma
    for mask, colour in ((dbg.band, None), (dbg.filtered, (0, 0, 255))):
        if mask is None or not mask.any():
            continue
        big = cv2.resize(mask.astype(np.uint8), (mask.shape[1] * g, mask.shape[0] * g),
                         interpolation=cv2.INTER_NEAREST)[:h, :w].astype(bool)
        out[big] = (out[big] // 4) if colour is None else colour
    t = max(2, int(round(min(h, w) / 240)))
    for x, y, rw, rh in dbg.rois:
        cv2.rectangle(out, (x, y), (x + rw - 1, y + rh - 1), (0, 255, 0), t)
    for (x, y, bw, bh), ok in zip(gt.tolist(), boxes_inside(gt, dbg.rois).tolist(),
                                  strict=True):
        cv2.rectangle(out, (x, y), (x + bw - 1, y + bh - 1), (255, 0, 0) if ok else (0, 0, 255),
                      max(1, t - 1))
    return out


def plot_regions(result: dict[str, Any], out_dir: str | Path, dpi: int = 90) -> Path:
    """Object recall vs pixels kept, one curve per ROI mode and margin over rho
    (``sdp_regions.png``; without ground truth, pixels kept vs rho)."""
    plt = pyplot()
    rows = result['regions']
    fig, ax = plt.subplots(figsize=(4.6, 3.6))
    has_gt = any(r['object_recall'] is not None for r in rows)
    margins = sorted({r['margin_px'] for r in rows})
    for mode, margin in sorted(dict.fromkeys((r['roi_mode'], r['margin_px']) for r in rows),
                               reverse=True):
        sel = sorted((r for r in rows if (r['roi_mode'], r['margin_px']) == (mode, margin)),
                     key=lambda r: r['rho'])
        xs = [r['pixels_kept'] for r in sel]
        ys = [r['object_recall'] for r in sel] if has_gt else [r['rho'] for r in sel]
        ax.plot(xs, ys, 'o-' if mode == 'support' else 's--',
                color=f'C{2 * margins.index(margin) + (mode != "support")}',
                label=f'{mode}, margin {margin} px')
        for r, x, y in zip(sel, xs, ys, strict=True):
            ax.annotate(f'{r["rho"]}', (x, y), fontsize=6, xytext=(2, 2),
                        textcoords='offset points')
    ax.set_xlabel('pixels kept')
    ax.set_ylabel('object recall' if has_gt else 'rho')
    ax.set_title(f'{Path(str(result.get("input", ""))).name}: labels = rho', fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    return save_figure(fig, Path(out_dir) / 'sdp_regions.png', dpi=dpi)


def plot_results(result: dict[str, Any], out_dir: str | Path, title: str | None = None,
                 dpi: int = 90) -> list[Path]:
    """Write the Fig. 2 / Fig. 3 analogues for ``result`` (needs a ``detectors`` section).

    ``title`` prefixes every panel title (default: the input's name, ``result['input']``).
    Returns the written paths (``sdp_fig2_time.png``, ``sdp_fig3_accuracy.png``).
    """
    plt = pyplot()

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    dets = result.get('detectors') or {}
    if not dets:
        return []
    names = list(dets)
    if title is None:
        title = Path(str(result.get('input', ''))).name
    pre = f'{title}: ' if title else ''
    combos = list(dict.fromkeys((row.get('roi_mode', 'paper'), row['margin_px'])
                                for n in names for row in dets[n]['sdp']))
    paths = []
    # Fig. 2: cumulative time vs rho.
    fig, axes = plt.subplots(1, len(names), figsize=(4.2 * len(names), 3.4), squeeze=False)
    for ax, name in zip(axes[0], names, strict=True):
        d = dets[name]
        ax.axhline(d['baseline']['cumulative_time_s'], color='red', lw=2,
                   label='baseline (full frame)')
        for mode, m in combos:
            rows = sorted((r for r in d['sdp']
                           if (r.get('roi_mode', 'paper'), r['margin_px']) == (mode, m)),
                          key=lambda r: r['rho'])
            ax.plot([r['rho'] for r in rows], [r['cumulative_time_s'] for r in rows],
                    'o-' if mode == 'support' else 's--', label=f'SDP {mode}, margin {m} px')
        ax.set_xlabel('rho')
        ax.set_ylabel('cumulative time (s)')
        ax.set_title(f'{pre}{name.upper()}, {result["frames"]} frames', fontsize=10)
        ax.set_ylim(bottom=0)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    paths.append(save_figure(fig, out / 'sdp_fig2_time.png', dpi=dpi))
    # Fig. 3: ACC vs IoU threshold.
    deltas = result['deltas']
    fig, axes = plt.subplots(len(names), len(combos), figsize=(3.6 * len(combos),
                                                               3.0 * len(names)),
                             squeeze=False)
    for i, name in enumerate(names):
        d = dets[name]
        for j, (mode, m) in enumerate(combos):
            ax = axes[i][j]
            ax.plot(deltas, d['baseline']['acc_vs_iou'], color='red', lw=2.5, label='baseline')
            rows = sorted((r for r in d['sdp']
                           if (r.get('roi_mode', 'paper'), r['margin_px']) == (mode, m)),
                          key=lambda r: r['rho'])
            for r in rows:
                ax.plot(deltas, r['acc_vs_iou'], '.-', lw=1, label=f'rho={r["rho"]}')
            ax.set_title(f'{pre}{name.upper()}, {mode}, margin {m} px', fontsize=9)
            ax.set_xlabel('IoU threshold delta')
            ax.set_ylabel('ACC')
            ax.set_ylim(0, max(0.05, max(max(v or 0 for v in d['baseline']['acc_vs_iou']),
                                         *(max(v or 0 for v in r['acc_vs_iou']) for r in rows))
                               * 1.1))
            ax.grid(alpha=0.3)
            ax.legend(fontsize=6)
    paths.append(save_figure(fig, out / 'sdp_fig3_accuracy.png', dpi=max(30, dpi - 10)))
    return paths
