"""The late-fusion ranking rules of the discovery method against slow, obvious references.

Rules (``sdp_ros.algorithms.discovery``): box IoU of inclusive pixel boxes; ``fusion='nms'``
(:func:`fuse_ranking`): candidates by decreasing score (ties: input order), a candidate whose
box IoU with an already kept one *exceeds* ``nms_iou`` is a duplicate; the ranking is the kept
candidates scoring at least ``min_score``, then all others by decreasing score;
``fusion='pool'`` with ``dedup_iou`` < 1 (:func:`nms_masks`): a mask whose pixel IoU with a kept
one exceeds ``dedup_iou`` is dropped; then the ``top_n`` cut, reported scores capped by the ones
above. The references count pixels and loop over pairs without the fast code's shortcuts
(the area-ratio and box pre-checks of ``nms_masks``); the boundary tests put an IoU and a score
exactly at their thresholds, just below and just above. Fast: small boxes and masks.
"""
from __future__ import annotations

from collections.abc import Sequence
import math

import numpy as np
import pytest

from sdp_ros.algorithms.discovery import DiscoveryConfig, rank_candidates
from sdp_ros.algorithms.discovery_candidates import CandidatePool
from sdp_ros.algorithms.discovery_fusion import box_iou, fuse_ranking, nms_masks
from sdp_ros.algorithms.discovery_ranking import SvmModel

H, W = 30, 40


# --------------------------------------------------------------------------- references


def ref_box_iou(a: tuple[int, ...], b: tuple[int, ...]) -> float:
    """IoU of two inclusive integer boxes (x0, y0, x1, y1), by counting pixels."""
    pa = {(x, y) for x in range(a[0], a[2] + 1) for y in range(a[1], a[3] + 1)}
    pb = {(x, y) for x in range(b[0], b[2] + 1) for y in range(b[1], b[3] + 1)}
    union = len(pa | pb)
    return len(pa & pb) / union if union else 0.0


def ref_fuse(boxes: Sequence[tuple[int, ...]], scores: list[float], thr: float,
             floor: float = -math.inf) -> tuple[list[int], list[int]]:
    order = sorted(range(len(scores)), key=lambda i: (-scores[i], i))
    kept: list[int] = []
    first: list[int] = []
    rest: list[int] = []
    for i in order:
        if any(ref_box_iou(boxes[i], boxes[k]) > thr for k in kept):
            rest.append(i)
            continue
        kept.append(i)
        (first if scores[i] >= floor else rest).append(i)
    return first, sorted(rest, key=lambda i: (-scores[i], i))


def ref_mask_iou(a: np.ndarray, b: np.ndarray) -> float:
    inter = sum(1 for y in range(a.shape[0]) for x in range(a.shape[1]) if a[y, x] and b[y, x])
    union = sum(1 for y in range(a.shape[0]) for x in range(a.shape[1]) if a[y, x] or b[y, x])
    return inter / union if union else 0.0


def ref_nms_masks(masks: list[np.ndarray], thr: float) -> list[int]:
    keep: list[int] = []
    for i, m in enumerate(masks):
        if not any(ref_mask_iou(m, masks[k]) > thr for k in keep):
            keep.append(i)
    return keep


# --------------------------------------------------------------------------- inputs


def random_boxes(rng: np.random.Generator, n: int) -> list[tuple[int, int, int, int]]:
    """Boxes in a W x H frame, many overlapping (a few near-copies of earlier ones)."""
    out: list[tuple[int, int, int, int]] = []
    for _ in range(n):
        if out and rng.random() < 0.4:
            x0, y0, x1, y1 = out[int(rng.integers(len(out)))]
            d = rng.integers(-2, 3, 4)
            x0, y0 = max(0, x0 + int(d[0])), max(0, y0 + int(d[1]))
            out.append((x0, y0, max(x0, x1 + int(d[2])), max(y0, y1 + int(d[3]))))
        else:
            x0, y0 = int(rng.integers(0, W - 2)), int(rng.integers(0, H - 2))
            out.append((x0, y0, x0 + int(rng.integers(0, 12)), y0 + int(rng.integers(0, 10))))
    return out


def box_mask(b: tuple[int, ...]) -> np.ndarray:
    m = np.zeros((H + 12, W + 12), bool)
    m[b[1]:b[3] + 1, b[0]:b[2] + 1] = True
    return m


def pool_of(boxes: Sequence[tuple[int, ...]], sources: list[str] | None = None) -> CandidatePool:
    masks = [box_mask(b) for b in boxes]
    shape = masks[0].shape if masks else (H + 12, W + 12)
    return CandidatePool(shape, np.zeros(shape, np.float32), np.zeros(shape, np.float32), None,
                         masks, sources or ['M1'] * len(boxes), [1] * len(boxes),
                         np.asarray(boxes, np.float64).reshape(-1, 4), None)


# --------------------------------------------------------------------------- box IoU


@pytest.mark.parametrize('seed', range(3))
def test_box_iou_matches_pixel_counting(seed: int) -> None:
    rng = np.random.default_rng(seed)
    boxes = random_boxes(rng, 14)
    others = random_boxes(rng, 9)
    got = box_iou(np.array(boxes), np.array(others))
    assert got.shape == (14, 9)
    want = [[ref_box_iou(a, b) for b in others] for a in boxes]
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=0)
    # Touching boxes (adjacent pixel columns) do not overlap; one shared column does.
    assert box_iou(np.array([0, 0, 4, 4]), np.array([5, 0, 9, 4]))[0, 0] == 0.0
    assert box_iou(np.array([0, 0, 4, 4]), np.array([4, 0, 8, 4]))[0, 0] == pytest.approx(5 / 45)
    assert box_iou(np.zeros((0, 4)), np.array(boxes)).shape == (0, 14)
    assert box_iou(np.array(boxes), np.zeros((0, 4))).shape == (14, 0)


# --------------------------------------------------------------------------- NMS fusion


@pytest.mark.parametrize('seed', range(6))
def test_fuse_ranking_matches_reference_on_random_inputs(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 16))
    boxes = random_boxes(rng, n)
    scores = [float(s) for s in rng.choice([0.2, 0.5, 0.7, 0.9], n)]  # many ties
    for thr in (0.3, 0.5, 0.8):
        for floor in (-math.inf, 0.5, 0.9):
            got = fuse_ranking(np.array(boxes), scores, thr, floor)
            assert got == ref_fuse(boxes, scores, thr, floor), (seed, thr, floor)


def test_fuse_ranking_iou_and_score_boundaries() -> None:
    # Against a 10 x 10 box: 20 x 10 shares 100 of 200 px (IoU exactly 0.5: not a duplicate
    # at nms_iou 0.5), 19 x 10 gives 100 / 190 (duplicate), 21 x 10 gives 100 / 210.
    a = (0, 0, 9, 9)
    for x1, dup in ((19, False), (18, True), (20, False)):
        b = (0, 0, x1, 9)
        first, rest = fuse_ranking(np.array([a, b]), [0.9, 0.8], 0.5)
        assert (first, rest) == (([0], [1]) if dup else ([0, 1], [])), x1
        assert (first, rest) == ref_fuse([a, b], [0.9, 0.8], 0.5)
    # min_score: a distinct candidate exactly at the floor is first, one ulp below is not.
    c = (30, 20, 39, 29)
    for s, in_first in ((0.5, True), (math.nextafter(0.5, 0.0), False)):
        first, rest = fuse_ranking(np.array([a, c]), [0.9, s], 0.5, 0.5)
        assert (first, rest) == (([0, 1], []) if in_first else ([0], [1]))
    # A kept but implausible candidate still suppresses its duplicates, which follow it.
    first, rest = fuse_ranking(np.array([a, a, c]), [0.3, 0.2, 0.9], 0.5, 0.5)
    assert (first, rest) == ([2], [0, 1])
    # Equal scores: input order decides which copy is kept.
    assert fuse_ranking(np.array([a, a]), [0.5, 0.5], 0.5) == ([0], [1])
    assert fuse_ranking(np.zeros((0, 4)), [], 0.5) == ([], [])


# --------------------------------------------------------------------------- mask dedup


def _blob(rng: np.random.Generator) -> np.ndarray:
    m = np.zeros((16, 20), bool)
    y0, x0 = int(rng.integers(0, 10)), int(rng.integers(0, 14))
    m[y0:y0 + int(rng.integers(1, 7)), x0:x0 + int(rng.integers(1, 7))] = True
    if rng.random() < 0.5:  # ragged, not box-shaped
        m &= rng.random(m.shape) < 0.8
    return m


@pytest.mark.parametrize('seed', range(5))
def test_nms_masks_matches_pixel_iou_reference(seed: int) -> None:
    rng = np.random.default_rng(seed)
    masks = [_blob(rng) for _ in range(10)]
    masks += [m.copy() for m in masks[:3]]  # exact duplicates
    masks.insert(4, np.zeros((16, 20), bool))  # an empty mask (kept, duplicates nothing)
    masks.append(np.zeros((16, 20), bool))
    for thr in (0.0, 0.3, 0.5, 0.9):
        assert nms_masks(masks, thr) == ref_nms_masks(masks, thr), (seed, thr)


def test_nms_masks_iou_exactly_at_the_threshold_is_kept() -> None:
    a = np.zeros((10, 30), bool)
    a[:, :10] = True  # 100 px
    for x1, dup in ((20, False), (19, True), (21, False)):  # IoU 0.5, 100/190, 100/210
        b = np.zeros((10, 30), bool)
        b[:, :x1] = True
        assert nms_masks([a, b], 0.5) == ([0] if dup else [0, 1]), x1
        # The area ratio alone (100 / 200 = 0.5 <= 0.5) already rules the pair out; in the
        # other order too.
        assert nms_masks([b, a], 0.5) == ([0] if dup else [0, 1]), x1
    assert nms_masks([], 0.5) == []


# --------------------------------------------------------------------------- rank_candidates


def ref_rank(boxes: Sequence[tuple[int, ...]], scores: list[float], cfg: DiscoveryConfig
             ) -> tuple[list[int], int]:
    """Indices of the ranked candidates (before the top_n cut) and their number."""
    order = sorted(range(len(scores)), key=lambda i: (-scores[i], i))
    if cfg.fusion == 'nms':
        floor = cfg.min_score if cfg.ranking == 'R3' else -math.inf
        first, rest = ref_fuse(boxes, scores, cfg.nms_iou, floor)
        order = first + rest
    elif cfg.dedup_iou < 1.0:
        masks = [box_mask(boxes[i]) for i in order]
        order = [order[j] for j in ref_nms_masks(masks, cfg.dedup_iou)]
    return order, len(order)


@pytest.mark.parametrize('seed', range(4))
def test_rank_candidates_matches_reference(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = 12
    boxes = random_boxes(rng, n)
    sources = [str(s) for s in rng.choice(['M1', 'M2', 'M3'], n)]
    scores = [float(s) for s in rng.choice([0.05, 0.3, 0.6, 0.9], n)]
    pool = pool_of(boxes, sources)
    for cfg in (DiscoveryConfig(ranking='R3', fusion='nms', min_score=0.3, top_n=5),
                DiscoveryConfig(ranking='R1', fusion='nms', min_score=0.3, top_n=50),
                DiscoveryConfig(ranking='R3', fusion='nms', nms_iou=0.3, top_n=n),
                DiscoveryConfig(ranking='R3', fusion='pool', dedup_iou=0.5, top_n=4),
                DiscoveryConfig(ranking='R3', fusion='pool', dedup_iou=1.0, top_n=n - 1)):
        res = rank_candidates(pool, cfg, scores=scores)
        order, total = ref_rank(boxes, scores, cfg)
        assert res.n_candidates_total == total
        assert [c.rank for c in res.candidates] == list(range(1, min(cfg.top_n, total) + 1))
        top = order[:cfg.top_n]
        assert [c.raw_score for c in res.candidates] == [scores[i] for i in top]
        assert [c.source for c in res.candidates] == [sources[i] for i in top]
        assert [c.bbox_xywh for c in res.candidates] == [
            (boxes[i][0], boxes[i][1], boxes[i][2] - boxes[i][0] + 1,
             boxes[i][3] - boxes[i][1] + 1) for i in top]
        capped = np.minimum.accumulate([scores[i] for i in top]).tolist()
        assert [c.score for c in res.candidates] == capped


def test_rank_candidates_top_n_and_empty_pool() -> None:
    boxes = [(0, 0, 4, 4), (10, 0, 14, 4), (20, 0, 24, 4)]
    pool = pool_of(boxes)
    res = rank_candidates(pool, DiscoveryConfig(top_n=1), scores=[0.2, 0.9, 0.5])
    assert [c.raw_score for c in res.candidates] == [0.9] and res.n_candidates_total == 3
    res = rank_candidates(pool, DiscoveryConfig(top_n=3), scores=[0.2, 0.9, 0.5])
    assert [c.raw_score for c in res.candidates] == [0.9, 0.5, 0.2]
    empty = rank_candidates(pool_of([]), DiscoveryConfig(), scores=[])
    assert empty.candidates == [] and empty.n_candidates_total == 0
    with pytest.raises(ValueError, match='2 scores for 3 candidates'):
        rank_candidates(pool, DiscoveryConfig(), scores=[0.1, 0.2])


def test_box_iou_one_pixel_boxes_and_dtype() -> None:
    one = np.array([[3, 4, 3, 4]])
    got = box_iou(one, np.array([[3, 4, 3, 4], [4, 4, 4, 4]]))
    assert got.dtype == np.float64
    assert got.tolist() == [[1.0, 0.0]]  # exactly 1: union 1 px


def test_fuse_ranking_default_threshold_is_the_pascal_half() -> None:
    a, over, at = (0, 0, 9, 9), (0, 0, 18, 9), (0, 0, 19, 9)  # IoU 100/190, exactly 0.5
    assert fuse_ranking(np.array([a, over]), [0.9, 0.8]) == ([0], [1])
    assert fuse_ranking(np.array([a, at]), [0.9, 0.8]) == ([0, 1], [])


def test_nms_masks_one_pixel_duplicates_and_iou_exactly_at_a_third() -> None:
    px = np.zeros((4, 4), bool)
    px[1, 2] = True
    assert nms_masks([px, px.copy()], 0.5) == [0]
    # Two 10 x 10 squares: shifted 5 px they share 50 of 150 px (IoU exactly 1/3), 4 px
    # give 60 / 140, 6 px give 40 / 160; same areas, so the area ratio rules nothing out.
    a = np.zeros((10, 30), bool)
    a[:, :10] = True
    for shift, dup in ((5, False), (4, True), (6, False)):
        b = np.zeros_like(a)
        b[:, shift:shift + 10] = True
        assert nms_masks([a, b], 1 / 3) == ([0] if dup else [0, 1]), shift
        assert ref_nms_masks([a, b], 1 / 3) == ([0] if dup else [0, 1])


def test_nms_masks_checks_every_kept_mask_after_a_ruled_out_one() -> None:
    # Kept: A (far away, same size: ruled out by the boxes), B (much bigger: ruled out by the
    # area ratio), C; D duplicates C and must still be found.
    def rect(y0: int, x0: int, hh: int, ww: int) -> np.ndarray:
        m = np.zeros((30, 40), bool)
        m[y0:y0 + hh, x0:x0 + ww] = True
        return m
    a, b, c = rect(0, 30, 5, 5), rect(10, 0, 20, 20), rect(0, 0, 5, 5)
    d = rect(0, 0, 5, 6)
    assert nms_masks([a, b, c, d], 0.5) == [0, 1, 2]
    assert nms_masks([b, a, c, d], 0.5) == [0, 1, 2]
    assert ref_nms_masks([a, b, c, d], 0.5) == [0, 1, 2]


def test_rank_candidates_reports_the_pools_region_count() -> None:
    pool = pool_of([(0, 0, 4, 4), (10, 0, 14, 4)])
    pool.n_regions = 7
    res = rank_candidates(pool, DiscoveryConfig(), scores=[0.2, 0.9])
    assert res.n_regions == 7 and res.n_candidates_total == 2


def test_rank_candidates_r3_uses_the_given_model_and_its_source_offsets() -> None:
    # A hand-made 3-feature model (not the shipped one) with a decision offset for M2: the
    # late fusion ranks by P(object) of the offset decision values, the pool merge without.
    rng = np.random.default_rng(5)
    names = ('area_norm', 'mean_saliency', 'perimeter_norm')
    model = SvmModel(mean=np.zeros(3), scale=np.ones(3), support_vectors=rng.normal(size=(4, 3)),
                     dual_coef=np.array([1.0, -0.5, 0.8, -1.2]), intercept=0.1, gamma=0.7,
                     prob_a=-2.0, prob_b=0.0, feature_names=names, probability='sigmoid',
                     source_offsets={'M2': 1.5})
    boxes = [(10 * k, 0, 10 * k + 5, 5) for k in range(6)]  # disjoint: no duplicates
    sources = ['M1', 'M2', 'M1', 'M2', 'M3', 'M2']
    pool = pool_of(boxes, sources)
    pool.features = rng.normal(size=(6, 3))
    pool.feature_names = names
    for fusion, src in (('nms', sources), ('pool', None)):
        cfg = DiscoveryConfig(ranking='R3', fusion=fusion, min_score=0.0, dedup_iou=1.0)
        res = rank_candidates(pool, cfg, model=model)
        p = model.predict_proba(pool.features, src)
        assert sorted(c.raw_score for c in res.candidates) == pytest.approx(sorted(p))
        assert [c.raw_score for c in res.candidates] == sorted(p, reverse=True)
    z = model.decision_function(pool.features)
    np.testing.assert_allclose(model.decision_function(pool.features, sources),
                               z + np.where(np.array(sources) == 'M2', 1.5, 0.0), rtol=1e-12)
    np.testing.assert_array_equal(model.offsets(sources, 6), [0, 1.5, 0, 1.5, 0, 1.5])
    np.testing.assert_array_equal(model.offsets(None, 6), np.zeros(6))


def test_decision_function_matches_the_rbf_sum_over_many_rows() -> None:
    # More rows than two 256-row blocks, some of them on a support vector (distance 0):
    # sum_i dual_i exp(-gamma |z - sv_i|^2) + intercept + offset, in float64 loops.
    rng = np.random.default_rng(2)
    names = ('area_norm', 'mean_saliency', 'perimeter_norm')
    mean, scale = np.array([0.5, -1.0, 2.0]), np.array([2.0, 0.5, 1.5])
    sv = rng.normal(size=(5, 3))
    model = SvmModel(mean=mean, scale=scale, support_vectors=sv,
                     dual_coef=rng.normal(size=5), intercept=-0.3, gamma=0.4, prob_a=-1.0,
                     prob_b=0.2, feature_names=names, probability='sigmoid',
                     source_offsets={'M3': -0.7})
    x = rng.normal(size=(600, 3)) * 2.0
    x[[0, 300, 599]] = sv[[0, 1, 2]] * scale + mean  # z exactly on support vectors 0, 1, 2
    sources = ['M3' if i % 3 == 0 else 'M1' for i in range(600)]
    want = [sum(model.dual_coef[j] * math.exp(-0.4 * sum((((x[i, d] - mean[d]) / scale[d])
                                                          - sv[j, d]) ** 2 for d in range(3)))
                for j in range(5)) - 0.3 - (0.7 if i % 3 == 0 else 0.0) for i in range(600)]
    np.testing.assert_allclose(model.decision_function(x, sources), want, atol=2e-5)
