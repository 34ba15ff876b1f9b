"""Evaluation rules checked on both sides of every edge, against pixel-set references.

Each box rule (containment, coverage, IoU of ``(x, y, w, h)`` half-open boxes and of inclusive
``(x0, y0, x1, y1)`` boxes, boxes of instance masks) is compared with a slow reference that
paints the boxes as pixel sets; containment is checked with the box touching, then crossing by
one pixel, each of the four edges of the ROI; the thresholds (IoU >= delta for the SDP
accuracy, IoU > 0.5 for discovery) with a pair exactly at the threshold and one just off it.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from sdp_ros.data.frames import boxes_from_instances
from sdp_ros.evaluation.det_metrics import (
    box_median_depth,
    filter_by_depth,
    iou_matrix,
    match_frame,
)
from sdp_ros.evaluation.discovery_metrics import (
    box_iou_matrix,
    mask_iou_matrix,
    precision_recall_at,
)
from sdp_ros.evaluation.discovery_pools import gt_boxes_of, label_boxes
from sdp_ros.evaluation.discovery_recall import box_xyxy
from sdp_ros.evaluation.sdp_regions import box_coverage, boxes_inside

H, W = 40, 50


def paint(box: tuple[int, int, int, int], shape: tuple[int, int] = (H, W),
          inclusive: bool = False) -> np.ndarray:
    """Pixel set of a box: ``(x, y, w, h)`` covers columns x .. x + w - 1; inclusive
    ``(x0, y0, x1, y1)`` covers x0 .. x1. Pixels off the canvas are left out."""
    m = np.zeros(shape, bool)
    if inclusive:
        x0, y0, x1, y1 = box
        xe, ye = x1 + 1, y1 + 1
    else:
        x0, y0, w, h = box
        xe, ye = x0 + w, y0 + h
    m[max(y0, 0):max(ye, 0), max(x0, 0):max(xe, 0)] = True
    return m


def ref_iou(a: np.ndarray, b: np.ndarray) -> float:
    union = np.count_nonzero(a | b)
    return np.count_nonzero(a & b) / union if union else 0.0


def random_boxes(n: int, seed: int) -> list[tuple[int, int, int, int]]:
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        x, y = int(rng.integers(0, W - 2)), int(rng.integers(0, H - 2))
        out.append((x, y, int(rng.integers(1, W - x)), int(rng.integers(1, H - y))))
    return out


# ----------------------------------------------------------------------------- containment
ROI = (10, 8, 20, 15)  # columns 10..29, rows 8..22
#: Boxes touching each edge of ROI from inside, and the same box one pixel across it.
EDGE_CASES = {
    'left': ((10, 12, 5, 5), (9, 12, 5, 5)),
    'top': ((15, 8, 5, 5), (15, 7, 5, 5)),
    'right': ((25, 12, 5, 5), (26, 12, 5, 5)),
    'bottom': ((15, 18, 5, 5), (15, 19, 5, 5)),
    'right by size': ((20, 12, 10, 5), (20, 12, 11, 5)),
    'bottom by size': ((15, 13, 5, 10), (15, 13, 5, 11)),
}


@pytest.mark.parametrize('edge', sorted(EDGE_CASES))
def test_containment_on_both_sides_of_every_edge(edge: str) -> None:
    inside, across = EDGE_CASES[edge]
    roi_px = paint(ROI)
    for box, want in ((inside, True), (across, False)):
        assert bool((paint(box) <= roi_px).all()) is want  # the reference agrees
        assert boxes_inside(np.array([box]), [ROI]).tolist() == [want], (edge, box)
        # another ROI that does not hold it changes nothing; one that does, makes it inside
        assert boxes_inside(np.array([box]), [(40, 30, 5, 5), ROI]).tolist() == [want]
        assert boxes_inside(np.array([box]), [ROI, (0, 0, W, H)]).tolist() == [True]


def test_containment_equals_the_pixel_reference_on_random_boxes() -> None:
    boxes, rois = random_boxes(60, 1), random_boxes(4, 2)
    got = boxes_inside(np.array(boxes), rois)
    want = [any((paint(b) <= paint(r)).all() for r in rois) for b in boxes]
    assert got.tolist() == want
    assert 0 < sum(want) < len(want)
    for empty in (boxes_inside(np.zeros((0, 4)), rois), boxes_inside(np.array(boxes[:3]), [])):
        assert empty.dtype == bool
    assert boxes_inside(np.zeros((0, 4)), rois).shape == (0,)
    assert boxes_inside(np.array(boxes[:3]), []).tolist() == [False] * 3


def test_coverage_equals_the_pixel_reference_with_clipping_at_every_image_edge() -> None:
    mask = paint((12, 5, 20, 25)) | paint((35, 30, 10, 8)) | paint((0, 0, 3, 40))
    # boxes off the image (empty after clipping: first, so that the rest still count), then
    # boxes across each image edge, then random ones
    boxes = [(50, 10, 5, 5), (10, 40, 5, 5), (60, 10, 5, 5), (-4, 10, 10, 6), (-3, 6, 20, 5),
             (10, -3, 6, 10), (45, 20, 10, 6), (20, 36, 6, 10), (11, 4, 1, 1)]
    boxes += random_boxes(40, 3)
    for values, dtype in ((255, np.int64), (1, np.float64)):  # any non-zero; float boxes
        got = box_coverage(np.array(boxes, dtype), mask.astype(np.uint8) * values)
        assert got.dtype == np.float64
        for box, g in zip(boxes, got, strict=True):
            px = paint(box)
            want = np.count_nonzero(px & mask) / np.count_nonzero(px) if px.any() else 0.0
            assert g == pytest.approx(want, abs=1e-12), box


# ----------------------------------------------------------------------------- IoU
def test_iou_of_half_open_boxes_equals_the_pixel_reference() -> None:
    a, b = random_boxes(25, 4), random_boxes(20, 5)
    # edge cases: touching (IoU 0), one pixel of overlap, identical, nested
    a += [(0, 0, 10, 10), (0, 0, 10, 10), (5, 5, 4, 4)]
    b += [(10, 0, 10, 10), (9, 9, 10, 10), (0, 0, 10, 10)]
    got = iou_matrix(a, b)
    want = np.array([[ref_iou(paint(p), paint(g)) for g in b] for p in a])
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
    assert got[-3, -3] == 0.0 and got[-2, -2] == pytest.approx(1 / 199)


def test_iou_of_inclusive_boxes_equals_the_pixel_reference() -> None:
    xywh = random_boxes(25, 6) + [(0, 0, 10, 10), (9, 9, 1, 1)]
    xyxy = [box_xyxy(b) for b in xywh]
    for b, c in zip(xywh, xyxy, strict=True):  # the conversion: inclusive last pixel
        assert (paint(b) == paint(c, inclusive=True)).all()
    got = box_iou_matrix(xyxy, xyxy[::-1])
    want = np.array([[ref_iou(paint(p, inclusive=True), paint(g, inclusive=True))
                      for g in xyxy[::-1]] for p in xyxy])
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)


def test_instance_boxes_cover_exactly_their_pixels() -> None:
    inst = np.zeros((H, W), np.int32)
    inst[3:9, 0:4] = 1  # on the left edge
    inst[30:40, 44:50] = 2  # in the bottom-right corner
    inst[15, 20] = 3  # one pixel
    inst[10:12, 30:33] = 5  # ids need not be contiguous
    xywh = boxes_from_instances(inst)
    xyxy, masks = gt_boxes_of(inst)
    for k, (b, c, m) in enumerate(zip(xywh, xyxy, masks, strict=True)):
        ys, xs = np.nonzero(m)
        tight = np.zeros_like(m)
        tight[ys.min():ys.max() + 1, xs.min():xs.max() + 1] = True
        assert (paint(tuple(b)) == tight).all(), k
        assert (paint(tuple(int(v) for v in c), inclusive=True) == tight).all(), k


# ----------------------------------------------------------------------------- thresholds
def test_accuracy_threshold_counts_iou_equal_to_delta_as_a_hit() -> None:
    gt = [(0, 0, 10, 10)]
    at_half, below_half = [(0, 0, 10, 5)], [(0, 0, 10, 4)]  # IoU 0.5 and 0.4
    assert iou_matrix(at_half, gt)[0, 0] == 0.5
    assert match_frame(at_half, gt, 0.5) == (1, 0, 0, 0)
    assert match_frame(below_half, gt, 0.5) == (0, 1, 1, 0)
    assert match_frame(below_half, gt, 0.4) == (1, 0, 0, 0)
    assert match_frame([], [], 0.5) == (0, 0, 0, 1)
    assert match_frame(at_half, [], 0.5) == (0, 1, 0, 0)
    assert match_frame([], gt, 0.5) == (0, 0, 1, 0)


def test_discovery_threshold_needs_iou_above_one_half() -> None:
    gt = [paint((0, 0, 10, 10))]
    at_half, above_half = paint((0, 0, 10, 5)), paint((0, 0, 10, 6))  # 0.5, 0.6
    for use_boxes in (True, False):
        pr = precision_recall_at([[at_half]], [gt], ks=(1,), use_boxes=use_boxes)
        assert pr[1] == (0.0, 0.0)
        pr = precision_recall_at([[above_half, at_half]], [gt], ks=(1, 2),
                                 use_boxes=use_boxes)
        assert pr[1] == (1.0, 1.0) and pr[2] == (0.5, 1.0)
    boxes = np.array([box_xyxy((0, 0, 10, 5)), box_xyxy((0, 0, 10, 6))], np.float64)
    assert label_boxes(boxes, np.array([box_xyxy((0, 0, 10, 10))], np.float64)).tolist() == \
        [0, 1]


def test_depth_range_keeps_the_limit_and_drops_beyond_it() -> None:
    boxes = np.array([[0, 0, 1, 1]] * 4)
    kept, keep = filter_by_depth(boxes, [13.0, math.nextafter(13.0, 14.0), math.nan, 0.5], 13.0)
    assert keep.tolist() == [True, False, False, True] and kept.shape == (2, 4)
    _, keep = filter_by_depth(boxes, [13.0, 14.0, math.nan, 0.5], 13.0, keep_unknown=True)
    assert keep.tolist() == [True, False, True, True]


def test_box_median_depth_reads_the_central_half_and_counts_inf_as_far() -> None:
    d = np.full((H, W), 1.0, np.float32)
    d[10:20, 10:20] = 3.0  # the central half of the box (5, 5, 20, 20)
    assert box_median_depth(d, (5, 5, 20, 20)) == 3.0
    d[10:20, 10:15] = np.nan  # ignored
    assert box_median_depth(d, (5, 5, 20, 20)) == 3.0
    d[10:20, 15:20] = np.inf  # too far: a far sample
    d[10:20, 10:13] = 2.0
    assert box_median_depth(d, (5, 5, 20, 20)) == np.inf
    d[10:20, 10:20] = 0.0  # no data
    assert math.isnan(box_median_depth(d, (5, 5, 20, 20)))


def _ref_pr(cands: list[list[np.ndarray]], gts: list[list[np.ndarray]], k: int,
            use_boxes: bool) -> tuple[float, float]:
    """Pooled top-k precision / recall by loops: a candidate is correct if its IoU with some
    ground truth exceeds 0.5 (masks, or their bounding rectangles); a ground truth is found
    if some top-k candidate overlaps it so."""
    def region(m: np.ndarray) -> np.ndarray:
        if not use_boxes or not m.any():
            return m
        ys, xs = np.nonzero(m)
        return paint((xs.min(), ys.min(), xs.max(), ys.max()), m.shape, inclusive=True)
    correct = considered = found = 0
    for cs, gs in zip(cands, gts, strict=True):
        top = [region(c) for c in cs[:k]]
        hit = [[ref_iou(c, region(g)) > 0.5 for g in gs] for c in top]
        considered += len(top)
        correct += sum(any(row) for row in hit)
        found += sum(any(hit[i][j] for i in range(len(top))) for j in range(len(gs)))
    n_gt = sum(len(g) for g in gts)
    return (correct / considered if considered else 0.0, found / n_gt if n_gt else 0.0)


def test_pooled_precision_recall_equals_the_loop_reference() -> None:
    rng = np.random.default_rng(9)

    def blob() -> np.ndarray:
        m = paint(random_boxes(1, int(rng.integers(1 << 30)))[0])
        m[rng.random(m.shape) < 0.2] = False  # masks are not their boxes
        return m
    gts = [[paint((2, 2, 10, 8)), paint((30, 20, 12, 12))], [paint((5, 5, 20, 20))], []]
    cands = [[paint((2, 2, 10, 9)), blob(), paint((30, 20, 12, 11)), np.zeros((H, W), bool)],
             [blob(), paint((5, 5, 19, 20)), paint((5, 5, 20, 19)), blob()],
             [blob(), blob()]]
    for use_boxes in (True, False):
        got = precision_recall_at(cands, gts, ks=(1, 2, 3, 4, 10), use_boxes=use_boxes)
        for k, (p, r) in got.items():
            assert (p, r) == pytest.approx(_ref_pr(cands, gts, k, use_boxes)), (use_boxes, k)
    default = precision_recall_at(cands, gts, ks=(3,))
    assert default == precision_recall_at(cands, gts, ks=(3,), use_boxes=True)
    assert precision_recall_at([[], []], [[], []], ks=(1,)) == {1: (0.0, 0.0)}
    with pytest.raises(ValueError, match='same number of frames'):
        precision_recall_at(cands, gts[:2])


def test_mask_iou_equals_the_pixel_reference_and_empty_shapes() -> None:
    masks = [paint(b) for b in random_boxes(6, 11)] + [np.zeros((H, W), bool)]
    got = mask_iou_matrix(masks, masks[::-1])
    want = np.array([[ref_iou(a, b) for b in masks[::-1]] for a in masks])
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-6)
    for a, b in (([], masks), (masks, []), ([], [])):
        assert mask_iou_matrix(a, b).shape == (len(a), len(b))
        assert box_iou_matrix([(0, 0, 1, 1)] * len(a), [(0, 0, 1, 1)] * len(b)).shape == \
            (len(a), len(b))


def test_discovery_boxes_are_the_masks_bounding_rectangles() -> None:
    # A hollow candidate: its bounding rectangle (9 x 6 px, inclusive) overlaps the 10 x 10
    # ground truth by IoU 0.54, one pixel less of it by 0.48; its mask only by 0.26.
    gt = [paint((0, 0, 10, 10))]
    ring = paint((0, 0, 9, 6)) & ~paint((1, 1, 7, 4))
    assert precision_recall_at([[ring]], [gt], ks=(1,))[1] == (1.0, 1.0)
    assert precision_recall_at([[ring]], [gt], ks=(1,), use_boxes=True)[1] == (1.0, 1.0)
    assert precision_recall_at([[ring]], [gt], ks=(1,), use_boxes=False)[1] == (0.0, 0.0)
    for shrunk in (paint((1, 0, 8, 6)) & ring, paint((0, 0, 8, 6)) & ring,
                   paint((0, 1, 9, 5)) & ring, paint((0, 0, 9, 5)) & ring):
        assert precision_recall_at([[shrunk]], [gt], ks=(1,))[1] == (0.0, 0.0)
    # the rectangle spans the first to the last pixel, whatever lies between: a ground truth
    # with an empty second column, a candidate with an empty second-to-last one
    gapped_gt = [gt[0] & ~paint((1, 0, 1, 10))]
    assert precision_recall_at([[ring]], [gapped_gt], ks=(1,))[1] == (1.0, 1.0)
    gapped = ring & ~paint((7, 0, 1, 6))
    assert precision_recall_at([[gapped]], [gt], ks=(1,))[1] == (1.0, 1.0)


def test_one_pixel_and_empty_ious() -> None:
    px = paint((3, 3, 1, 1))
    assert mask_iou_matrix([px], [px])[0, 0] == 1.0
    assert box_iou_matrix([(3, 3, 3, 3)], [(3, 3, 3, 3)])[0, 0] == 1.0
    assert box_iou_matrix([(0, 0, -1, -1)], [(0, 0, -1, -1)])[0, 0] == 0.0
    empty = np.zeros((H, W), bool)
    assert mask_iou_matrix([empty], [empty])[0, 0] == 0.0
