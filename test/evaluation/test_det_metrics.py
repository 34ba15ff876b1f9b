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


# --------------------------------------------------------------------------- exact values
# Brute-force references and boundaries: each test below was written against a mutation that
# survived the tests above (tools/mutation.py det_metrics; docs/results/mutation.md).


def _pixel_iou(a: tuple[int, int, int, int], b: tuple[int, int, int, int]) -> float:
    """IoU of two integer boxes by counting the pixels of each (slow, obvious reference)."""
    size = max(a[0] + a[2], b[0] + b[2], a[1] + a[3], b[1] + b[3]) + 1
    ma = np.zeros((size, size), bool)
    mb = np.zeros((size, size), bool)
    ma[a[1]:a[1] + a[3], a[0]:a[0] + a[2]] = True
    mb[b[1]:b[1] + b[3], b[0]:b[0] + b[2]] = True
    union = np.count_nonzero(ma | mb)
    return np.count_nonzero(ma & mb) / union if union else 0.0


def test_iou_non_square_boxes_width_height_not_swapped():
    # A 4x2 box and a 2x4 box at the same corner share a 2x2 square: IoU 4 / 12. Swapping
    # width and height anywhere in Eq. 3 makes them identical (IoU 1) or changes the union.
    np.testing.assert_allclose(iou_matrix([[0, 0, 4, 2]], [[0, 0, 2, 4]]), [[4 / 12]])
    # Offset, elongated boxes: intersection x 3..7 (4), y 2..3 (1) -> 4 / (16 + 24 - 4).
    pred, gt = [[3, 1, 8, 2]], [[1, 2, 6, 4]]
    np.testing.assert_allclose(iou_matrix(pred, gt), [[4 / 36]])
    np.testing.assert_allclose(iou_matrix(gt, pred), [[4 / 36]])  # symmetric
    # Eq. 3 at delta = 0.5 on a tall ground truth: the transposed prediction is a miss.
    assert match_frame([[0, 0, 10, 20]], [[0, 0, 10, 20]]) == FrameCounts(1, 0, 0, 0)
    assert match_frame([[0, 0, 20, 10]], [[0, 0, 10, 20]]) == FrameCounts(0, 1, 1, 0)


def test_iou_matches_pixel_counting_on_random_boxes():
    rng = np.random.default_rng(16)
    pred = np.column_stack([rng.integers(0, 30, 40), rng.integers(0, 30, 40),
                            rng.integers(0, 25, 40), rng.integers(0, 25, 40)])
    gt = np.column_stack([rng.integers(0, 30, 30), rng.integers(0, 30, 30),
                          rng.integers(1, 25, 30), rng.integers(1, 25, 30)])
    got = iou_matrix(pred, gt)
    want = np.array([[_pixel_iou(tuple(p), tuple(g)) for g in gt] for p in pred])
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)
    assert (got > 0).sum() > 100 and (got == 0).sum() > 100  # both kinds were exercised


def test_iou_is_zero_for_boxes_apart_along_one_axis_or_touching():
    box = [[0, 0, 4, 6]]
    # Apart along x only, along y only (the other axis overlaps), and sharing an edge.
    for other in ([10, 0, 4, 6], [0, 10, 4, 6], [4, 0, 4, 6], [0, 6, 4, 6], [4, 6, 3, 3]):
        assert iou_matrix(box, [other])[0, 0] == 0.0, other
        assert iou_matrix([other], box)[0, 0] == 0.0, other


def test_iou_sub_pixel_boxes_and_empty_union_without_float_warnings():
    # Boxes are float pixels: a union below one pixel is still a real union.
    np.testing.assert_allclose(iou_matrix([[0.25, 0.25, 0.5, 0.5]], [[0.25, 0.25, 0.5, 0.5]]),
                               [[1.0]])
    np.testing.assert_allclose(iou_matrix([[0, 0, 0.5, 0.5]], [[0, 0, 0.5, 0.25]]), [[0.5]])
    with np.errstate(all='raise'):  # zero-area boxes: IoU 0, no 0 / 0 evaluated
        assert iou_matrix([[3, 3, 0, 0], [1, 1, 2, 2]], [[3, 3, 0, 0]]).tolist() == [[0.0],
                                                                                    [0.0]]


def test_delta_boundary_within_round_off_tolerance():
    # IoU 3 / 10 == 0.3 exactly in floating point. Eq. 3 is IoU >= delta, with 1e-9 of slack
    # for round-off: delta 0.3 + 1e-9 still counts it, 0.3 + 2e-9 does not.
    pred, gt = [[0, 0, 3, 1]], [[0, 0, 10, 1]]
    assert iou_matrix(pred, gt)[0, 0] == 0.3
    assert match_frame(pred, gt, 0.3) == FrameCounts(1, 0, 0, 0)
    assert match_frame(pred, gt, 0.3 + 1e-9) == FrameCounts(1, 0, 0, 0)
    assert match_frame(pred, gt, 0.3 + 2e-9) == FrameCounts(0, 1, 1, 0)
    assert match_frame(pred, gt, 0.31) == FrameCounts(0, 1, 1, 0)
    assert match_frame(pred, gt, 0.29) == FrameCounts(1, 0, 0, 0)


def test_delta_range_boundaries():
    pred, gt = [[0, 0, 3, 1]], [[0, 0, 10, 1]]
    assert match_frame(pred, gt, 0.0) == FrameCounts(1, 0, 0, 0)
    assert match_frame(pred, pred, 1.0) == FrameCounts(1, 0, 0, 0)
    assert match_frame(pred, gt, 1.0) == FrameCounts(0, 1, 1, 0)
    for bad in (-1e-12, 1.0 + 1e-12, float('nan')):
        with pytest.raises(ValueError, match=r'delta must be in \[0, 1\]'):
            match_frame(pred, gt, bad)
        with pytest.raises(ValueError, match=r'delta must be in \[0, 1\]'):
            counts_vs_iou([pred], [gt], [0.5, bad])


def test_box_validation_names_the_argument():
    with pytest.raises(ValueError, match=r'pred must have shape \(N, 4\)'):
        iou_matrix([[0, 0, 1]], [[0, 0, 1, 1]])
    with pytest.raises(ValueError, match=r'gt must have shape \(N, 4\)'):
        match_frame([[0, 0, 1, 1]], [[0, 0, 1]])
    with pytest.raises(ValueError, match='gt has negative width/height'):
        counts_vs_iou([[[0, 0, 1, 1]]], [[[0, 0, 1, -1]]], [0.5])
    with pytest.raises(ValueError, match='pred has negative width/height'):
        counts_vs_iou([[[0, 0, -1e-9, 1]]], [[[0, 0, 1, 1]]], [0.5])
    with pytest.raises(ValueError, match='boxes must have shape'):
        filter_by_depth([[0, 0, 1]], [1.0], 13.0)
    with pytest.raises(ValueError, match=r'gt must have shape \(N, 4\)'):
        iou_matrix([[0, 0, 1, 1]], [[0, 0, 1]])
    with pytest.raises(ValueError, match=r'pred must have shape \(N, 4\)'):
        match_frame([[0, 0, 1]], [[0, 0, 1, 1]])
    assert iou_matrix([[0, 0, 0, 5]], [[0, 0, 0, 5]])[0, 0] == 0.0  # zero width is allowed


def test_assign_returns_integer_indices_also_when_empty():
    for pred, gt in (([], [[0, 0, 1, 1]]), ([[0, 0, 1, 1]], []), ([], [])):
        r, c, ious = assign(pred, gt)
        assert r.shape == c.shape == ious.shape == (0,)
        assert r.dtype == c.dtype == np.int64 and ious.dtype == np.float64
    r, c, ious = assign([[0, 0, 2, 2], [5, 5, 2, 2]], [[5, 5, 2, 2]])
    assert r.dtype == c.dtype == np.int64
    assert r.tolist() == [1] and c.tolist() == [0] and ious.tolist() == [1.0]


def test_accuracy_of_exactly_four_per_frame_tuples_is_summed():
    # Four (tp, fp, fn, tn) tuples must not be mistaken for one tuple of four counts.
    frames = [(1, 0, 0, 0), (0, 1, 0, 0), (0, 0, 1, 0), (0, 0, 0, 1)]
    assert accuracy(frames) == pytest.approx(2 / 4)
    assert accuracy([FrameCounts(1, 0, 0, 0)] * 4) == 1.0
    assert accuracy(np.array([2, 1, 1, 0])) == pytest.approx(2 / 4)  # numpy ints: one tuple


def test_errors_say_what_is_wrong():
    with pytest.raises(ValueError, match='3 boxes but 1 depths'):
        filter_by_depth(np.zeros((3, 4)), [1.0], 13.0)
    with pytest.raises(ValueError, match='2 prediction frames but 1 GT frames'):
        counts_vs_iou([[], []], [[]], [0.5])
    with pytest.raises(ValueError, match=r'center_frac must be in \(0, 1\]'):
        box_median_depth(np.ones((4, 4)), (0, 0, 2, 2), 1.5)
    with pytest.raises(ValueError, match='max_depth_m must be > 0'):
        filter_by_depth(np.zeros((1, 4)), [1.0], 0.0)


def test_box_median_depth_window_is_the_exact_centre():
    # Unique depths per pixel: the median identifies the window exactly.
    rng = np.random.default_rng(5)
    d = (1.0 + rng.permutation(60 * 80)).reshape(60, 80).astype(np.float64)

    def window(x0: int, x1: int, y0: int, y1: int) -> float:
        return float(np.median(d[y0:y1, x0:x1]))
    # (x, y, w, h) = (10, 20, 8, 12), centre (14, 26), half sizes 2 and 3 -> x 12..16, y 23..29.
    assert box_median_depth(d, (10, 20, 8, 12)) == window(12, 16, 23, 29)
    assert box_median_depth(d, (10, 20, 8, 12), 1.0) == window(10, 18, 20, 32)
    assert box_median_depth(d, (20, 10, 12, 8), 0.25) == window(24, 28, 13, 15)
    # A 1x1 box reads its own pixel (half size clamped to half a pixel), also at the border.
    assert box_median_depth(d, (10, 20, 1, 1)) == d[20, 10]
    assert box_median_depth(d, (0, 0, 1, 1)) == d[0, 0]
    assert box_median_depth(d, (0, 0, 2, 2), 1.0) == window(0, 2, 0, 2)
    assert box_median_depth(d, (79, 59, 1, 1)) == d[59, 79]
    assert box_median_depth(d, (78, 58, 4, 4), 1.0) == window(78, 80, 58, 60)  # clipped


def test_box_median_depth_valid_samples_boundaries():
    d = np.full((10, 10), np.nan)
    d[4:6, 4:6] = [[0.0, 0.0], [0.0, 0.25]]  # zeros are invalid; 0.25 m is a valid depth
    assert box_median_depth(d, (4, 4, 2, 2), 1.0) == 0.25  # exactly one valid sample
    d[4:6, 4:6] = [[0.0, 0.5], [0.75, 0.0]]
    assert box_median_depth(d, (4, 4, 2, 2), 1.0) == pytest.approx(0.625)
    d[4:6, 4:6] = [[0.0, -1.0], [np.nan, 0.0]]
    assert np.isnan(box_median_depth(d, (4, 4, 2, 2), 1.0))
    assert np.isnan(box_median_depth(d, (200, 4, 2, 2)))  # outside along x only
    assert np.isnan(box_median_depth(d, (4, -50, 2, 2)))  # outside along y only


def test_filter_by_depth_boundaries():
    boxes = np.zeros((5, 4))
    z = [13.0 - 1e-9, 13.0, 13.0 + 1e-9, 0.4, np.nan]
    _, keep = filter_by_depth(boxes, z, 13.0)
    assert keep.tolist() == [True, True, False, True, False]
    _, keep = filter_by_depth(boxes, z, 0.5)  # a range below 1 m is valid
    assert keep.tolist() == [False, False, False, True, False]
    _, keep = filter_by_depth(boxes, z, 1e-6)
    assert keep.tolist() == [False] * 5


def test_unsigned_integer_boxes_do_not_wrap():
    # ROI tables decode to uint32 columns: x1 - x0 of disjoint boxes must not wrap around.
    for dt in (np.uint8, np.uint32):
        a = np.array([[0, 0, 2, 2]], dt)
        b = np.array([[5, 5, 2, 2], [1, 1, 2, 2]], dt)
        np.testing.assert_allclose(iou_matrix(a, b), [[0.0, 1 / 7]])
        assert match_frame(a, b[:1]) == FrameCounts(0, 1, 1, 0)
