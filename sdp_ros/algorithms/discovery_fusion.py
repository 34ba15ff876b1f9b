"""Late fusion of ranked object candidates: duplicate suppression across segmentation sources.

The ICRA 2015 paper's late fusion M4 merges the M1 (colour) and M2 (depth) candidate pools and
sorts them by score (``fusion='pool'``, with near-identical masks dropped by
:func:`nms_masks`). On cluttered scenes the colour and the depth version of the same object
then both rank high and their copies fill the first slots. ``fusion='nms'``
(:func:`fuse_ranking`) sorts by score and moves every candidate whose bounding box overlaps a
better-ranked *kept* one by IoU > 0.5 behind all kept candidates (greedy non-maximum
suppression across sources, duplicates demoted rather than dropped); 0.5 is the evaluation's
own Pascal criterion. Score order across sources still lets one source's confident mistakes
push the other's objects out on frames unlike the training ones, so the default rule
(``fusion='lead'``, :func:`lead_ranking`) keeps the lead source's own ranking whole and
appends only the other sources' candidates that duplicate none of its candidates: the fused
list is never below the lead source at any cut-off and adds the objects the lead misses. Pure:
numpy only.
"""
from __future__ import annotations

from collections.abc import Sequence
import math

import numpy as np

__all__ = ['box_iou', 'fuse_ranking', 'lead_ranking', 'nms_masks']


def nms_masks(masks: list[np.ndarray], iou_thr: float) -> list[int]:
    """Greedy duplicate removal: indices (in input order = rank order) kept.

    A mask is dropped if its IoU with an already kept mask is > ``iou_thr``. Only pairs whose
    area ratio could reach that IoU (``min / max > iou_thr``) and whose boxes intersect are
    compared, on the union of their boxes.
    """
    if not masks:
        return []
    area = np.array([int(m.sum()) for m in masks], np.int64)
    boxes = []
    for m in masks:
        ys = np.flatnonzero(m.any(axis=1))
        xs = np.flatnonzero(m.any(axis=0))
        boxes.append((ys[0], ys[-1] + 1, xs[0], xs[-1] + 1) if ys.size else (0, 0, 0, 0))
    keep: list[int] = []
    for i, mi in enumerate(masks):
        dup = False
        for j in keep:
            lo, hi = sorted((area[i], area[j]))
            if hi == 0 or lo / hi <= iou_thr:
                continue
            bi, bj = boxes[i], boxes[j]
            y0, y1 = min(bi[0], bj[0]), max(bi[1], bj[1])
            x0, x1 = min(bi[2], bj[2]), max(bi[3], bj[3])
            if min(bi[1], bj[1]) <= max(bi[0], bj[0]) or min(bi[3], bj[3]) <= max(bi[2], bj[2]):
                continue
            inter = int(np.count_nonzero(mi[y0:y1, x0:x1] & masks[j][y0:y1, x0:x1]))
            union = area[i] + area[j] - inter
            if union > 0 and inter / union > iou_thr:
                dup = True
                break
        if not dup:
            keep.append(i)
    return keep


def box_iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """IoU of inclusive pixel boxes ``(x0, y0, x1, y1)``: ``(len(a), len(b))``."""
    a = np.asarray(a, np.float64).reshape(-1, 4)
    b = np.asarray(b, np.float64).reshape(-1, 4)
    if a.shape[0] == 0 or b.shape[0] == 0:
        return np.zeros((a.shape[0], b.shape[0]))
    ix = np.minimum(a[:, None, 2], b[None, :, 2]) - np.maximum(a[:, None, 0], b[None, :, 0]) + 1
    iy = np.minimum(a[:, None, 3], b[None, :, 3]) - np.maximum(a[:, None, 1], b[None, :, 1]) + 1
    inter = np.clip(ix, 0, None) * np.clip(iy, 0, None)
    aa = (a[:, 2] - a[:, 0] + 1) * (a[:, 3] - a[:, 1] + 1)
    ab = (b[:, 2] - b[:, 0] + 1) * (b[:, 3] - b[:, 1] + 1)
    union = aa[:, None] + ab[None, :] - inter
    return np.where(union > 0, inter / np.maximum(union, 1e-9), 0.0)


def fuse_ranking(boxes: np.ndarray, scores: Sequence[float] | np.ndarray,
                 iou_thr: float = 0.5, min_score: float = -math.inf
                 ) -> tuple[list[int], list[int]]:
    """Late-fusion ranking rule of ``fusion='nms'``: greedy NMS with demotion.

    Candidates are taken by decreasing score (ties: input order). One whose box IoU with an
    already *kept* candidate exceeds ``iou_thr`` is a duplicate. The ranking is every kept
    candidate whose score is at least ``min_score`` (the distinct, plausible ones), then all
    the others -- duplicates and implausible candidates -- by decreasing score. So a
    duplicate never takes a slot from a distinct, plausible candidate; it only competes with
    candidates the ranker itself finds unlikely (in clutter a "duplicate" is sometimes a
    second object whose box overlaps the first one's). With ``iou_thr`` at the evaluation's
    Pascal threshold (0.5), a duplicate overlaps its better-ranked twin as much as a match
    must overlap the object.

    Parameters
    ----------
    boxes : (n, 4) float
        Inclusive ``(x0, y0, x1, y1)`` boxes.
    scores : (n,) float
        Higher = better.
    iou_thr : float
    min_score : float
        Plausibility floor (default: none).

    Returns
    -------
    (first, rest) : lists of int
        Indices into ``boxes``; ``first + rest`` is the ranking.
    """
    s = np.asarray(scores, np.float64)
    order = sorted(range(s.size), key=lambda i: (-s[i], i))
    b = np.asarray(boxes, np.float64).reshape(-1, 4)
    iou = box_iou(b, b)
    first: list[int] = []
    rest: list[int] = []
    suppressed = np.zeros(s.size, bool)
    for i in order:
        if suppressed[i]:
            rest.append(i)
            continue
        suppressed |= iou[i] > iou_thr
        (first if s[i] >= min_score else rest).append(i)
    rest.sort(key=lambda i: (-s[i], i))
    return first, rest


def lead_ranking(boxes: np.ndarray, scores: Sequence[float] | np.ndarray,
                 sources: Sequence[str], lead: str, iou_thr: float = 0.5,
                 min_score: float = -math.inf) -> list[int]:
    """Late-fusion ranking rule of ``fusion='lead'``: the lead source's ranking, then the
    other sources' novel candidates.

    The candidates of ``lead`` are ranked exactly as that source alone
    (:func:`fuse_ranking`: distinct plausible ones, then the rest). The other sources'
    candidates follow, ranked by :func:`fuse_ranking` among themselves, except that a
    candidate whose box IoU with *any* lead candidate exceeds ``iou_thr`` is a duplicate from
    the start (a second copy of an object the lead already proposes, the colour path
    repeating the depth path): novel plausible candidates first, then the rest. So the top
    ``k`` of the fused list equal the lead's top ``k`` while the lead has candidates, the
    fused recall at every ``k`` is at least the lead's, and the other sources add only the
    objects the lead misses. Without lead candidates this is :func:`fuse_ranking`.

    Parameters
    ----------
    boxes : (n, 4) float
        Inclusive ``(x0, y0, x1, y1)`` boxes.
    scores : (n,) float
        Higher = better (compared only within a source and with ``min_score``).
    sources : (n,) str
        Source of each candidate ('M1', 'M2', ...).
    lead : str
        The source whose ranking is kept whole.
    iou_thr, min_score : float
        As in :func:`fuse_ranking`.

    Returns
    -------
    list of int
        The ranking, indices into ``boxes``.
    """
    s = np.asarray(scores, np.float64)
    b = np.asarray(boxes, np.float64).reshape(-1, 4)
    src = np.asarray(sources)
    if src.shape != s.shape or b.shape[0] != s.size:
        raise ValueError(f'{b.shape[0]} boxes, {s.size} scores, {src.size} sources')
    is_lead = src == lead
    li, oi = np.flatnonzero(is_lead), np.flatnonzero(~is_lead)
    first, rest = fuse_ranking(b[li], s[li], iou_thr, min_score)
    ranking = [int(li[j]) for j in first + rest]
    if not oi.size:
        return ranking
    dup = np.zeros(oi.size, bool)
    if li.size:
        dup = np.asarray((box_iou(b[oi], b[li]) > iou_thr).any(axis=1))
    order = sorted(range(oi.size), key=lambda j: (-s[oi[j]], int(oi[j])))
    iou = box_iou(b[oi], b[oi])
    novel: list[int] = []
    other: list[int] = []
    for j in order:
        if dup[j]:
            other.append(j)
            continue
        dup |= iou[j] > iou_thr
        (novel if s[oi[j]] >= min_score else other).append(j)
    other.sort(key=lambda j: (-s[oi[j]], int(oi[j])))
    return ranking + [int(oi[j]) for j in novel + other]
