"""Tests of the Sec. V-B evaluation (sdp_ros.evaluation.det_metrics; Eq. 3, Eq. 4)."""
from __future__ import annotations

import numpy as np
import pytest

from sdp_ros.evaluation.det_metrics import (
    FrameCounts,
    accuracy,
    accuracy_vs_iou,
    assign,
    box_median_depth,
    counts_vs_iou,
    filter_by_depth,
    iou_matrix,
    match_frame,
    sum_counts,
)


def test_iou_matrix_values():
    pred = [[0, 0, 10, 10], [5, 0, 10, 10], [100, 100, 5, 5]]
    gt = [[0, 0, 10, 10], [0, 0, 20, 10]]
    iou = iou_matrix(pred, gt)
    assert iou.shape == (3, 2)
    np.testing.assert_allclose(iou[0], [1.0, 0.5])
    np.testing.assert_allclose(iou[1], [50 / 150, 100 / 200])
    np.testing.assert_allclose(iou[2], [0.0, 0.0])
    assert iou_matrix(np.zeros((0, 4)), gt).shape == (0, 2)
    assert iou_matrix(pred, []).shape == (3, 0)
    assert iou_matrix([[0, 0, 0, 0]], [[0, 0, 0, 0]])[0, 0] == 0.0  # empty union
    with pytest.raises(ValueError):
        iou_matrix([[0, 0, 1]], gt)
    with pytest.raises(ValueError):
        iou_matrix([[0, 0, -1, 1]], gt)


def test_match_tp_at_exactly_delta_and_fp_fn_below():
    gt = [[0, 0, 20, 10]]
    assert match_frame([[0, 0, 10, 10]], gt, 0.5) == FrameCounts(1, 0, 0, 0)  # IoU = 0.5
    assert match_frame([[0, 0, 10, 10]], gt, 0.51) == FrameCounts(0, 1, 1, 0)
    assert match_frame([[0, 0, 9, 10]], gt, 0.5) == FrameCounts(0, 1, 1, 0)  # IoU 0.45


def test_match_unmatched_preds_fp_unmatched_gt_fn_and_tn():
    gt = [[0, 0, 10, 10], [50, 50, 10, 10]]
    pred = [[0, 0, 10, 10], [1, 1, 10, 10], [200, 200, 10, 10]]
    # pred 0 <-> gt 0 TP; the others can't reach IoU 0.5 -> FP 2, FN 1.
    assert match_frame(pred, gt) == FrameCounts(1, 2, 1, 0)
    assert match_frame([], gt) == FrameCounts(0, 0, 2, 0)
    assert match_frame(pred, []) == FrameCounts(0, 3, 0, 0)
    assert match_frame([], []) == FrameCounts(0, 0, 0, 1)  # the paper's true negative
    assert match_frame(np.zeros((0, 4)), np.zeros((0, 4))) == (0, 0, 0, 1)


def test_assignment_is_one_to_one_best_fit():
    # Greedy matching would give pred 0 to gt 0 (IoU 0.82) and leave pred 1 with IoU 0.33
    # to gt 0 only; the linear assignment pairs pred 0 <-> gt 1 and pred 1 <-> gt 0.
    gt = [[0, 0, 10, 10], [3, 0, 10, 10]]
    pred = [[1, 0, 10, 10], [-5, 0, 10, 10]]
    r, c, ious = assign(pred, gt)
    pairs = dict(zip(r.tolist(), c.tolist(), strict=True))
    assert pairs == {0: 1, 1: 0}
    np.testing.assert_allclose(sorted(ious), sorted([8 / 12, 5 / 15]))
    # Each ground truth can make at most one TP (duplicates are FPs).
    assert match_frame([[0, 0, 10, 10]] * 3, [[0, 0, 10, 10]]) == FrameCounts(1, 2, 0, 0)


def test_accuracy_eq4_and_summing():
    frames = [FrameCounts(2, 1, 0, 0), FrameCounts(0, 0, 0, 1), FrameCounts(1, 0, 2, 0)]
    total = sum_counts(frames)
    assert total == FrameCounts(3, 1, 2, 1)
    assert accuracy(total) == pytest.approx(4 / 7)
    assert accuracy(frames) == pytest.approx(4 / 7)
    assert accuracy((1, 0, 0, 0)) == 1.0
    assert np.isnan(accuracy((0, 0, 0, 0)))
    assert FrameCounts(1, 2, 3, 4) + FrameCounts(1, 1, 1, 1) == FrameCounts(2, 3, 4, 5)


def test_accuracy_vs_iou_monotone_and_pinned():
    preds = [np.array([[0, 0, 10, 10]]), np.zeros((0, 4)), np.array([[0, 0, 10, 10]])]
    gts = [np.array([[0, 0, 20, 10]]), np.zeros((0, 4)), np.array([[0, 0, 10, 10]])]
    deltas = [0.0, 0.5, 0.6, 1.0]
    acc = accuracy_vs_iou(preds, gts, deltas)
    # frame 0: IoU 0.5; frame 1: TN; frame 2: IoU 1.
    np.testing.assert_allclose(acc, [3 / 3, 3 / 3, 2 / 4, 2 / 4])
    c = counts_vs_iou(preds, gts, deltas)
    assert c[2] == FrameCounts(1, 1, 1, 1)
    assert np.all(np.diff(accuracy_vs_iou(preds, gts, np.linspace(0, 1, 11))) <= 0)
    with pytest.raises(ValueError):
        accuracy_vs_iou(preds, gts[:2], deltas)
    with pytest.raises(ValueError):
        match_frame([], [], 1.5)


def test_box_median_depth_uses_centre_and_valid_pixels():
    d = np.full((100, 100), 10.0, dtype=np.float32)
    d[40:60, 40:60] = 3.0  # torso
    d[45:50, 45:50] = np.nan
    d[50:52, 50:52] = 0.0
    assert box_median_depth(d, (30, 30, 40, 40)) == pytest.approx(3.0)  # centre 40..60
    assert box_median_depth(d, (0, 0, 20, 20)) == pytest.approx(10.0)
    d2 = np.full((50, 50), np.nan, dtype=np.float32)
    assert np.isnan(box_median_depth(d2, (10, 10, 20, 20)))
    d2[:] = np.inf
    assert box_median_depth(d2, (10, 10, 20, 20)) == np.inf
    assert np.isnan(box_median_depth(d, (200, 200, 10, 10)))  # outside the image
    with pytest.raises(ValueError):
        box_median_depth(d, (0, 0, 10, 10), 0.0)


def test_filter_by_depth():
    boxes = np.array([[0, 0, 10, 10], [1, 1, 5, 5], [2, 2, 5, 5], [3, 3, 5, 5]])
    depths = [5.0, 13.0, 13.5, np.nan]
    kept, keep = filter_by_depth(boxes, depths, 13.0)
    assert keep.tolist() == [True, True, False, False]
    np.testing.assert_array_equal(kept, boxes[:2])
    assert kept.dtype == boxes.dtype
    _, keep2 = filter_by_depth(boxes, depths, 13.0, keep_unknown=True)
    assert keep2.tolist() == [True, True, False, True]
    kept0, keep0 = filter_by_depth(np.zeros((0, 4)), [], 13.0)
    assert kept0.shape == (0, 4) and keep0.shape == (0,)
    with pytest.raises(ValueError):
        filter_by_depth(boxes, [1.0], 13.0)
