"""Tests of the detector wrappers and their config (sdp_ros.algorithms.detectors)."""
from __future__ import annotations

import os

import cv2
import numpy as np
import pytest

from sdp_ros.algorithms.detectors import (
    DetectorConfig,
    HaarFullBodyDetector,
    HogPeopleDetector,
    build_detector,
    group_rectangles,
    haar_fullbody_path,
    hog_scales,
    make_detector,
)
from sdp_ros.algorithms.params import config_params
from sdp_ros.algorithms.region_detection import detect_in_rois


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


# ------------------------------------------------------------------------------------------
# DetectorConfig
# ------------------------------------------------------------------------------------------
def test_detector_config_declares_every_field_as_a_parameter():
    specs = config_params(DetectorConfig)
    assert [sp.name for sp in specs][:2] == ['detector', 'hog_win_stride_px']
    assert len(specs) == 17 and all(sp.description for sp in specs)
    assert {sp.name: sp.default for sp in specs} == DetectorConfig().__dict__
    by = {sp.name: sp for sp in specs}
    assert by['detector'].choices == ('hog', 'haar')
    assert (by['nms_iou'].min, by['nms_iou'].max) == (0.0, 1.0)
    assert (by['hog_win_stride_px'].min, by['hog_win_stride_px'].max) == (8, 64)


@pytest.mark.parametrize('change', [
    {'hog_win_stride_px': 12}, {'hog_win_stride_px': 4}, {'nms_iou': 1.5},
    {'detector': 'yolo'}, {'box_mode': 'box'}, {'hog_scale': 1.0}, {'min_score': float('nan')},
    {'haar_min_width_px': 0}, {'hog_group_threshold': True},
])
def test_detector_config_rejects(change):
    with pytest.raises(ValueError):
        DetectorConfig(**change)


def test_stride_multiple_of_8_is_required_of_hog_only():
    assert DetectorConfig(detector='haar', hog_win_stride_px=12).hog_win_stride_px == 12
    with pytest.raises(ValueError, match='multiple of 8'):
        DetectorConfig(detector='hog', hog_win_stride_px=12)


def test_from_values_takes_the_fields_and_ignores_the_rest():
    cfg = DetectorConfig.from_values({'detector': 'haar', 'nms_iou': 0.3, 'queue_size': 5})
    assert cfg == DetectorConfig(detector='haar', nms_iou=0.3)


def test_build_detector_passes_the_settings():
    hog = build_detector(DetectorConfig(hog_win_stride_px=16, hog_padding_px=4, hog_scale=1.2,
                                        hog_hit_threshold=0.5, hog_group_threshold=3))
    assert isinstance(hog, HogPeopleDetector)
    assert (hog.win_stride, hog.padding, hog.scale) == ((16, 16), (4, 4), 1.2)
    assert (hog.hit_threshold, hog.group_threshold) == (0.5, 3)
    haar = build_detector(DetectorConfig(detector='haar', haar_scale_factor=1.3,
                                         haar_min_neighbors=5, haar_min_width_px=20,
                                         haar_min_height_px=40, haar_equalize_hist=True))
    assert isinstance(haar, HaarFullBodyDetector)
    assert (haar.scale_factor, haar.min_neighbors, haar.min_size, haar.equalize_hist) == (
        1.3, 5, (20, 40), True)
