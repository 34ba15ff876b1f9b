"""``fusion='lead'`` (:func:`lead_ranking`): the lead source's ranking kept whole, then the other
sources' candidates that duplicate none of the lead's, then their duplicates.

Checked against a slow reference written from the rule (pairwise loops, pixel-free box IoU of
the fast code is tested elsewhere) on random candidate lists, and on hand-made scenes: the lead's
top-k survive unchanged, a colour copy of a depth object is suppressed, a colour-only object
survives right after the depth list, and ``rank_candidates`` follows ``fusion_lead``.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from sdp_ros.algorithms.discovery import DiscoveryConfig, rank_candidates
from sdp_ros.algorithms.discovery_candidates import CandidatePool
from sdp_ros.algorithms.discovery_fusion import box_iou, fuse_ranking, lead_ranking

H, W = 40, 60


def ref_lead(boxes: list[tuple[int, int, int, int]], scores: list[float], sources: list[str],
             lead: str, thr: float, floor: float) -> list[int]:
    """The rule, literally: lead alone (kept plausible, then the rest by score); others by
    score, a duplicate of any lead box or of a kept other box goes to the end."""
    def iou(i: int, j: int) -> float:
        return float(box_iou(np.array(boxes[i]), np.array(boxes[j]))[0, 0])

    li = [i for i in range(len(boxes)) if sources[i] == lead]
    oi = [i for i in range(len(boxes)) if sources[i] != lead]
    kept: list[int] = []
    first: list[int] = []
    rest: list[int] = []
    for i in sorted(li, key=lambda i: (-scores[i], i)):
        if any(iou(i, k) > thr for k in kept):
            rest.append(i)
            continue
        kept.append(i)
        (first if scores[i] >= floor else rest).append(i)
    ranking = first + sorted(rest, key=lambda i: (-scores[i], i))
    kept_o: list[int] = []
    novel: list[int] = []
    other: list[int] = []
    for i in sorted(oi, key=lambda i: (-scores[i], i)):
        if any(iou(i, k) > thr for k in li) or any(iou(i, k) > thr for k in kept_o):
            other.append(i)
            continue
        kept_o.append(i)
        (novel if scores[i] >= floor else other).append(i)
    return ranking + novel + sorted(other, key=lambda i: (-scores[i], i))


def random_candidates(rng: np.random.Generator, n: int
                      ) -> tuple[list[tuple[int, int, int, int]], list[float], list[str]]:
    """``n`` boxes of which about half are near-copies of an earlier one (often of the other
    source), scores with ties and some below the floor, random sources."""
    xy = np.column_stack([rng.integers(0, W - 2, n), rng.integers(0, H - 2, n)])
    wh = np.column_stack([rng.integers(0, 14, n), rng.integers(0, 12, n)])
    boxes = np.column_stack([xy, xy + wh])
    for i in np.flatnonzero(rng.random(n) < 0.5):
        if i > 0:
            jitter = rng.integers(-2, 3, 4)
            b = boxes[int(rng.integers(i))] + jitter
            b[:2] = np.maximum(b[:2], 0)
            boxes[i] = (b[0], b[1], max(b[0], b[2]), max(b[1], b[3]))
    scores = [float(s) for s in rng.choice([0.05, 0.3, 0.6, 0.9], n)]  # ties, some implausible
    sources = [str(s) for s in rng.choice(['M1', 'M2'], n)]
    return [tuple(int(v) for v in b) for b in boxes], scores, sources  # type: ignore[misc]


@pytest.mark.parametrize('seed', range(8))
def test_lead_ranking_matches_the_reference_rule(seed: int) -> None:
    rng = np.random.default_rng(seed)
    boxes, scores, sources = random_candidates(rng, int(rng.integers(1, 18)))
    for lead in ('M1', 'M2'):
        for thr, floor in ((0.5, 0.1), (0.3, -math.inf), (0.8, 0.5)):
            got = lead_ranking(np.array(boxes), scores, sources, lead, thr, floor)
            assert got == ref_lead(boxes, scores, sources, lead, thr, floor), (lead, thr, floor)
            assert sorted(got) == list(range(len(boxes)))


@pytest.mark.parametrize('seed', range(6))
def test_the_lead_sources_ranking_is_the_prefix(seed: int) -> None:
    # M4's top k = the lead's own top k while it has candidates: the fused list contains
    # every object the lead's top k find, at every k.
    rng = np.random.default_rng(100 + seed)
    boxes, scores, sources = random_candidates(rng, 16)
    b = np.array(boxes)
    for lead in ('M1', 'M2'):
        idx = [i for i, s in enumerate(sources) if s == lead]
        first, rest = fuse_ranking(b[idx], [scores[i] for i in idx], 0.5, 0.1)
        alone = [idx[j] for j in first + rest]
        assert lead_ranking(b, scores, sources, lead, 0.5, 0.1)[:len(alone)] == alone


def test_without_lead_candidates_it_is_the_nms_rule() -> None:
    rng = np.random.default_rng(7)
    boxes, scores, _ = random_candidates(rng, 12)
    first, rest = fuse_ranking(np.array(boxes), scores, 0.5, 0.1)
    assert lead_ranking(np.array(boxes), scores, ['M1'] * 12, 'M2', 0.5, 0.1) == first + rest


# --------------------------------------------------------------------------- scenes

#: Objects A, B (depth finds them) and C (flat on the table: only colour finds it).
A, B, C = (2, 2, 11, 11), (20, 2, 29, 11), (40, 20, 49, 29)
#: A colour copy of A (IoU 81/100 with A), a colour part of B (IoU 0.5 exactly: not a copy).
A_COPY, B_HALF = (2, 2, 10, 10), (20, 2, 24, 11)


def scene() -> tuple[np.ndarray, list[float], list[str]]:
    boxes = [A, B, A_COPY, C, B_HALF]
    scores = [0.6, 0.5, 0.95, 0.9, 0.8]  # the colour candidates score higher
    sources = ['M2', 'M2', 'M1', 'M1', 'M1']
    return np.array(boxes, np.float64), scores, sources


def test_colour_copy_is_suppressed_and_colour_only_object_survives() -> None:
    boxes, scores, sources = scene()
    # Depth first in its own order; C (novel) and B_HALF (IoU exactly 0.5 with B: not a
    # duplicate) by score; the copy of A last although it scores highest.
    assert lead_ranking(boxes, scores, sources, 'M2', 0.5, 0.1) == [0, 1, 3, 4, 2]
    # Score order ('nms') puts the copy first and takes a slot from B at k = 2.
    first, rest = fuse_ranking(boxes, scores, 0.5, 0.1)
    assert (first + rest)[:2] == [2, 3]
    # Just above the threshold the half of B is a duplicate too.
    assert lead_ranking(boxes, scores, sources, 'M2', 0.49, 0.1) == [0, 1, 3, 2, 4]
    # An implausible novel candidate ranks with the duplicates, by score.
    low = [0.6, 0.5, 0.95, 0.05, 0.8]
    assert lead_ranking(boxes, low, sources, 'M2', 0.5, 0.1) == [0, 1, 4, 2, 3]


def test_fused_top_k_holds_every_sources_top_objects() -> None:
    boxes, scores, sources = scene()
    order = lead_ranking(boxes, scores, sources, 'M2', 0.5, 0.1)
    gt = np.array([A, B, C], np.float64)

    def found(idx: list[int]) -> set[int]:
        hit = box_iou(boxes[idx], gt) > 0.5
        return set(np.flatnonzero(hit.any(axis=0)).tolist())

    m1 = sorted((i for i in range(5) if sources[i] == 'M1'), key=lambda i: -scores[i])
    m2 = [0, 1]
    for k in (1, 2, 3):
        # the objects of M2's top k, and of M1's top k within len(M2) + k
        assert found(m2[:k]) <= found(order[:k])
        assert found(m1[:k]) <= found(order[:len(m2) + k])
    assert found(order[:3]) == {0, 1, 2}  # more than either source's top 3 alone


def _pool(boxes: np.ndarray, sources: list[str]) -> CandidatePool:
    masks = []
    for b in boxes.astype(int):
        m = np.zeros((H, W), bool)
        m[b[1]:b[3] + 1, b[0]:b[2] + 1] = True
        masks.append(m)
    return CandidatePool((H, W), np.zeros((H, W), np.float32), np.zeros((H, W), np.float32),
                         None, masks, sources, [1] * len(masks), boxes, None)


def test_rank_candidates_follows_fusion_lead() -> None:
    boxes, scores, sources = scene()
    pool = _pool(boxes, sources)
    got = {}
    for lead in ('M2', 'M1'):
        cfg = DiscoveryConfig(fusion='lead', fusion_lead=lead, ranking='R3', top_n=5)
        res = rank_candidates(pool, cfg, scores=scores)
        got[lead] = [c.source for c in res.candidates]
        assert [c.raw_score for c in res.candidates] == [
            scores[i] for i in lead_ranking(boxes, scores, sources, lead, 0.5, 0.1)]
        s = [c.score for c in res.candidates]
        assert all(a >= b for a, b in zip(s, s[1:], strict=False))  # capped, non-increasing
    assert got['M2'] == ['M2', 'M2', 'M1', 'M1', 'M1']
    assert got['M1'][:3] == ['M1', 'M1', 'M1']
    with pytest.raises(ValueError, match='fusion_lead'):
        DiscoveryConfig(fusion_lead='M3')
    assert DiscoveryConfig().fusion == 'lead' and DiscoveryConfig().fusion_lead == 'M2'
