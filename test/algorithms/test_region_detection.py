"""Tests of detection on regions: NMS, crop windows, boxes mapped to the frame, person boxes
(sdp_ros.algorithms.region_detection)."""
from __future__ import annotations

import numpy as np
import pytest

from sdp_ros.algorithms.region_detection import (
    PERSON_IN_WINDOW,
    crop_window,
    detect_in_rois,
    nms,
    nms_numpy,
    to_person_boxes,
)


class StubDetector:
    """Returns fixed crop-relative boxes and records the crops it sees."""

    def __init__(self, boxes, scores):
        self.boxes = np.asarray(boxes, dtype=np.int32).reshape(-1, 4)
        self.scores = np.asarray(scores, dtype=np.float64)
        self.shapes: list[tuple[int, ...]] = []
        self.first_pixels: list[np.ndarray] = []

    def detect(self, bgr):
        self.shapes.append(bgr.shape)
        self.first_pixels.append(bgr[0, 0].copy())
        return self.boxes.copy(), self.scores.copy()


# ------------------------------------------------------------------------------------------
# NMS
# ------------------------------------------------------------------------------------------
def test_nms_suppresses_overlaps_keeps_disjoint():
    boxes = np.array([[0, 0, 10, 10], [1, 1, 10, 10], [50, 50, 10, 10], [0, 0, 10, 20]])
    scores = np.array([0.8, 0.9, 0.5, 0.7])
    # IoU(0, 1) = 81 / 119 = 0.68 > 0.45; IoU(1, 3) = 81 / 219 = 0.37; IoU(0, 3) = 0.5.
    keep = nms(boxes, scores, 0.45)
    assert keep.tolist() == [1, 3, 2]
    np.testing.assert_array_equal(nms_numpy(boxes, scores, 0.45), keep)
    # Threshold 0.3: box 3 (IoU 0.37 with box 1) is suppressed too.
    assert nms(boxes, scores, 0.3).tolist() == [1, 2]
    assert nms_numpy(boxes, scores, 0.3).tolist() == [1, 2]
    # IoU exactly at the threshold is kept (suppression needs IoU > threshold).
    assert sorted(nms([[0, 0, 10, 10], [0, 0, 10, 20]], [1.0, 0.5], 0.5).tolist()) == [0, 1]
    assert nms(np.zeros((0, 4)), np.zeros(0)).shape == (0,)


def test_nms_matches_numpy_reference_on_random_boxes_and_negative_scores():
    rng = np.random.default_rng(0)
    for _ in range(20):
        n = int(rng.integers(1, 30))
        xy = rng.integers(0, 200, (n, 2))
        wh = rng.integers(5, 80, (n, 2))
        boxes = np.concatenate([xy, wh], axis=1)
        scores = rng.normal(size=n)  # negative scores allowed
        for thr in (0.3, 0.45, 0.7):
            assert nms(boxes, scores, thr).tolist() == nms_numpy(boxes, scores, thr).tolist()
    with pytest.raises(ValueError):
        nms([[0, 0, 1, 1]], [1.0, 2.0])
    with pytest.raises(ValueError):
        nms([[0, 0, 1, 1]], [1.0], 1.5)


# ------------------------------------------------------------------------------------------
# Crop mapping
# ------------------------------------------------------------------------------------------
def test_detect_in_rois_maps_boxes_to_frame():
    img = np.zeros((400, 600, 3), np.uint8)
    stub = StubDetector([[5, 10, 64, 128], [0, 0, 20, 20]], [0.9, 0.3])
    rois = [(100, 50, 200, 300), (400, 20, 150, 350)]
    boxes, scores = detect_in_rois(stub, img, rois, iou_threshold=None)
    assert stub.shapes == [(300, 200, 3), (350, 150, 3)]
    expected = {(105, 60, 64, 128, 0.9), (100, 50, 20, 20, 0.3),
                (405, 30, 64, 128, 0.9), (400, 20, 20, 20, 0.3)}
    got = {(*map(int, b), float(s)) for b, s in zip(boxes, scores, strict=True)}
    assert got == expected
    assert boxes.dtype == np.int32 and boxes.shape == (4, 4) and scores.shape == (4,)
    assert np.all(np.diff(scores) <= 0)  # by decreasing score


def test_detect_in_rois_nms_merges_duplicates_across_crops():
    img = np.zeros((400, 600, 3), np.uint8)
    # Two overlapping crops; the stub reports the same frame box from both.
    stub = StubDetector([[50, 0, 64, 128]], [1.0])
    boxes, scores = detect_in_rois(stub, img, [(100, 100, 200, 200), (102, 100, 200, 200)])
    assert boxes.shape == (1, 4) and boxes[0].tolist() in ([150, 100, 64, 128],
                                                           [152, 100, 64, 128])
    boxes2, _ = detect_in_rois(stub, img, [(100, 100, 200, 200), (102, 100, 200, 200)],
                               iou_threshold=None)
    assert boxes2.shape == (2, 4)


def test_small_rois_are_grown_with_context_and_boxes_clipped():
    img = np.zeros((300, 400, 3), np.uint8)
    img[:, :, 0] = (np.arange(400) // 2).astype(np.uint8)[None, :]  # encodes x / 2 in blue
    stub = StubDetector([[-10, -10, 100, 400]], [1.0])
    boxes, _ = detect_in_rois(stub, img, [(380, 10, 10, 20)], min_size=(64, 128))
    # ROI 10 x 20 near the right border -> crop 64 x 128 inside the frame, shifted left.
    assert stub.shapes == [(128, 64, 3)]
    assert stub.first_pixels[0][0] == (400 - 64) // 2  # crop starts at x = 336 (context)
    assert crop_window((380, 10, 10, 20), img.shape, (64, 128)) == (336, 0, 64, 128)
    # The box (-10, -10, 100, 400) relative to the crop is clipped to the frame.
    assert boxes.tolist() == [[326, 0, 74, 300]]
    assert crop_window((500, 10, 10, 10), img.shape, (64, 128)) is None
    assert crop_window((100, 100, 200, 150), img.shape, (64, 128)) == (100, 100, 200, 150)


def test_context_grows_crops_and_is_clipped():
    img = np.zeros((400, 600, 3), np.uint8)
    stub = StubDetector([[0, 0, 64, 128]], [1.0])
    boxes, _ = detect_in_rois(stub, img, [(100, 50, 200, 300), (20, 10, 100, 200)],
                              context_px=30, iou_threshold=None)
    # (100, 50, 200, 300) -> (70, 20, 260, 360); (20, 10, 100, 200) -> (0, 0, 150, 240).
    assert stub.shapes == [(360, 260, 3), (240, 150, 3)]
    assert sorted(boxes.tolist()) == [[0, 0, 64, 128], [70, 20, 64, 128]]
    with pytest.raises(ValueError):
        detect_in_rois(stub, img, [(0, 0, 10, 10)], context_px=-1)
    stub2 = StubDetector([[0, 0, 64, 128]], [1.0])
    detect_in_rois(stub2, img, [(100, 50, 200, 300)], context_px=10, context_frac=0.1)
    assert stub2.shapes == [(300 + 2 * 40, 200 + 2 * 40, 3)]  # 10 + 0.1 * 300 on every side
    with pytest.raises(ValueError):
        detect_in_rois(stub, img, [(0, 0, 10, 10)], context_frac=-0.5)


def test_tiny_frame_is_padded():
    img = np.full((50, 40, 3), 7, np.uint8)
    stub = StubDetector([[0, 0, 64, 128]], [1.0])
    boxes, _ = detect_in_rois(stub, img, [(0, 0, 40, 50)])
    assert stub.shapes == [(128, 64, 3)]
    assert boxes.tolist() == [[0, 0, 40, 50]]


def test_no_rois_no_detections():
    stub = StubDetector([[0, 0, 64, 128]], [1.0])
    boxes, scores = detect_in_rois(stub, np.zeros((200, 200, 3), np.uint8), [])
    assert boxes.shape == (0, 4) and scores.shape == (0,) and stub.shapes == []


# ------------------------------------------------------------------------------------------
# Person boxes
# ------------------------------------------------------------------------------------------
def test_person_boxes_are_the_window_fractions_rounded():
    win = np.array([[100, 200, 64, 128], [0, 0, 14, 28]])
    fx, fy, fw, fh = PERSON_IN_WINDOW['haar']
    got = to_person_boxes(win, 'haar')
    assert got.dtype == np.int32
    assert got[0].tolist() == [round(100 + fx * 64), round(200 + fy * 128), round(fw * 64),
                               round(fh * 128)]
    assert to_person_boxes(np.array([[0, 0, 1, 1]]), 'hog').tolist() == [[0, 0, 1, 1]]
    assert to_person_boxes(win, 'hog', 'window').tolist() == win.tolist()
    with pytest.raises(ValueError):
        to_person_boxes(win, 'hog', 'bogus')
