"""Tests of the detector wrappers, crop mapping and NMS (sdp_ros.algorithms.detectors)."""
from __future__ import annotations

import os

import cv2
import numpy as np
import pytest

from sdp_ros.algorithms.detectors import (
    HaarFullBodyDetector,
    HogPeopleDetector,
    crop_window,
    detect_in_rois,
    group_rectangles,
    haar_fullbody_path,
    hog_scales,
    make_detector,
    nms,
    nms_numpy,
)


def pictogram(H: int = 360, W: int = 480, x: int = 200, y: int = 60, s: float = 2.0,
              seed: int = 0) -> np.ndarray:
    """Light noisy background with a dark standing-person pictogram (~64 x 220 px at s=2)."""
    rng = np.random.default_rng(seed)
    img = (np.full((H, W, 3), 200, np.int16) + rng.integers(-10, 10, (H, W, 3)))
    img = img.clip(0, 255).astype(np.uint8)
    c = (40, 40, 40)

    def p(a: float, b: float) -> tuple[int, int]:
        return int(x + a * s), int(y + b * s)

    cv2.circle(img, p(16, 12), int(8 * s), c, -1)
    cv2.rectangle(img, p(6, 22), p(26, 62), c, -1)
    cv2.line(img, p(10, 60), p(6, 110), c, int(7 * s))
    cv2.line(img, p(22, 60), p(26, 110), c, int(7 * s))
    cv2.line(img, p(7, 24), p(0, 60), c, int(5 * s))
    cv2.line(img, p(25, 24), p(32, 60), c, int(5 * s))
    return img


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
# Real detectors
# ------------------------------------------------------------------------------------------
def _center_inside(box, x, y) -> bool:
    bx, by, bw, bh = box
    return bx <= x <= bx + bw and by <= y <= by + bh


def test_haar_cascade_file_ships_with_opencv():
    assert os.path.isfile(haar_fullbody_path())


@pytest.mark.parametrize('det', [HogPeopleDetector(), HaarFullBodyDetector(min_neighbors=1)])
def test_detectors_return_well_formed_arrays(det):
    for img in (np.zeros((300, 200, 3), np.uint8), np.zeros((20, 10, 3), np.uint8),
                pictogram()):
        boxes, scores = det.detect(img)
        assert boxes.dtype == np.int32 and boxes.ndim == 2 and boxes.shape[1] == 4
        assert scores.dtype == np.float64 and scores.shape == (boxes.shape[0],)
    blank = np.full((300, 400, 3), 128, np.uint8)
    assert det.detect(blank)[0].shape == (0, 4)
    with pytest.raises(ValueError):
        det.detect(np.zeros((100, 100), np.uint8))


@pytest.mark.parametrize('det', [HogPeopleDetector(), HaarFullBodyDetector(min_neighbors=1)])
def test_detectors_fire_on_person_pictogram_weak(det):
    # Weak sanity check on a synthetic pictogram (no real pedestrian images in the tests):
    # some detection covers the figure's centre, and the SDP-style crop around it agrees.
    img = pictogram()
    cx, cy = 232, 170
    boxes, _ = det.detect(img)
    assert any(_center_inside(b, cx, cy) for b in boxes)
    rb, _ = detect_in_rois(det, img, [(150, 20, 170, 320)])
    assert any(_center_inside(b, cx, cy) for b in rb)
    far, _ = detect_in_rois(det, img, [(330, 20, 140, 320)])  # crop without the figure
    assert far.shape == (0, 4)


def test_hog_min_score_and_validation():
    img = pictogram()
    assert HogPeopleDetector(min_score=1e6).detect(img)[0].shape == (0, 4)
    for kw in ({'scale': 1.0}, {'win_stride': (0, 8)}, {'padding': (8,)},
               {'hit_threshold': float('nan')}, {'group_threshold': -1}):
        with pytest.raises(ValueError):
            HogPeopleDetector(**kw)
    for kw in ({'scale_factor': 0.9}, {'min_neighbors': -1}, {'min_size': (0, 10)}):
        with pytest.raises(ValueError):
            HaarFullBodyDetector(**kw)
    with pytest.raises(FileNotFoundError):
        HaarFullBodyDetector(cascade_path='/nonexistent.xml')
    assert isinstance(make_detector('hog'), HogPeopleDetector)
    assert isinstance(make_detector('haar', min_neighbors=2), HaarFullBodyDetector)
    with pytest.raises(ValueError):
        make_detector('yolo')


# ------------------------------------------------------------------------------------------
# HOG on crops aligned with the full frame
# ------------------------------------------------------------------------------------------
def street(seed: int = 1) -> np.ndarray:
    """A 640 x 400 frame with three person pictograms of different sizes on a textured ground."""
    rng = np.random.default_rng(seed)
    img = (np.full((400, 640, 3), 170, np.int16) + rng.integers(-25, 25, (400, 640, 3)))
    img = cv2.GaussianBlur(img.clip(0, 255).astype(np.uint8), (3, 3), 0)
    for x, y, s in ((60, 40, 2.6), (300, 90, 2.0), (480, 150, 1.4)):
        fig = pictogram(400, 640, x, y, s, seed)
        m = fig.max(axis=2) < 80
        img[m] = fig[m]
    return img


def test_group_rectangles_clusters_like_opencv():
    rng = np.random.default_rng(5)
    for trial in range(20):
        centres = rng.integers(0, 500, (4, 2))
        rects = []
        for cx, cy in centres:
            for _ in range(int(rng.integers(1, 7))):
                w = int(rng.integers(40, 80))
                rects.append([int(cx + rng.integers(-6, 6)), int(cy + rng.integers(-6, 6)),
                              w, 2 * w + int(rng.integers(-5, 5))])
        weights = rng.random(len(rects))
        for thr in (1, 2, 3):
            ref, _ = cv2.groupRectangles(rects, thr, 0.2)
            got, gw = group_rectangles(rects, weights, thr)
            assert sorted(map(tuple, np.asarray(ref).reshape(-1, 4).tolist())) == \
                sorted(map(tuple, got.tolist())), (trial, thr)
            assert gw.shape == (got.shape[0],) and np.all(gw <= weights.max())
    assert group_rectangles([[0, 0, 10, 20]], [0.5], 0)[0].tolist() == [[0, 0, 10, 20]]
    with pytest.raises(ValueError):
        group_rectangles([[0, 0, 10, 20]], [0.5, 0.1], 1)


def test_hog_scales_follow_opencv_levels():
    s = hog_scales(640, 400, 1.05)
    assert s[0] == 1.0
    assert all(b == pytest.approx(a * 1.05) for a, b in zip(s, s[1:], strict=False))
    assert round(400 / s[-2]) >= 128 and round(400 / s[-1]) < 128  # last level holds none
    assert hog_scales(640, 400, 1.0) == [1.0]


def test_hog_detect_regions_equals_full_frame_detection():
    det = HogPeopleDetector()
    img = street()
    full_b, full_s = det.detect(img)
    assert full_b.shape[0] >= 2  # the pictograms are found
    b, s = det.detect_regions(img, [(0, 0, 640, 400)])
    np.testing.assert_array_equal(b, full_b)
    np.testing.assert_allclose(s, full_s)
    # Regions around each full-frame detection (its window +-50 %): the same boxes, and the
    # pixels outside the regions do not matter (people_detector pastes crops on black).
    regs = [(int(x - w / 2), int(y - h / 2), int(2 * w), int(2 * h)) for x, y, w, h in full_b]
    b2, s2 = det.detect_regions(img, regs)
    assert sorted(map(tuple, b2.tolist())) == sorted(map(tuple, full_b.tolist()))
    canvas = np.zeros_like(img)
    for x, y, w, h in regs:
        x0, y0 = max(x, 0), max(y, 0)
        canvas[y0:y + h, x0:x + w] = img[y0:y + h, x0:x + w]
    b3, s3 = det.detect_regions(canvas, regs)
    np.testing.assert_array_equal(b3, b2)
    np.testing.assert_allclose(s3, s2)
    assert det.detect_regions(img, [(700, 0, 10, 10)])[0].shape == (0, 4)
    # detect_in_rois uses it (aligned, default) and can fall back to per-crop detection.
    got, _ = detect_in_rois(det, img, regs, iou_threshold=None)
    assert sorted(map(tuple, got.tolist())) == sorted(map(tuple, b2.tolist()))
    per_crop, _ = detect_in_rois(det, img, regs, iou_threshold=None, aligned=False)
    assert per_crop.shape[1] == 4
