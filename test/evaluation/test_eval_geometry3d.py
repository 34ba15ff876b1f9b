"""The 3-D measures on generated frames of known geometry (no /work/shared/data needed)."""
from __future__ import annotations

import numpy as np
import pytest

from sdp_ros.algorithms.camera import Intrinsics
from sdp_ros.algorithms.geometry3d import RegionGeometry
from sdp_ros.data.frames import EvalFrame
from sdp_ros.evaluation import geometry3d as ev

W, H, F = 320, 240, 300.0
K = (F, F, (W - 1) / 2.0, (H - 1) / 2.0)


def _frame(name: str = '1') -> EvalFrame:
    rng = np.random.default_rng(5)
    bgr = np.full((H, W, 3), 128, np.uint8) + rng.integers(0, 6, (H, W, 3), dtype=np.uint8)
    depth = np.full((H, W), 4.0, np.float32)
    inst = np.zeros((H, W), np.int32)
    depth[40:210, 200:270] = 2.0  # a person-sized block
    bgr[40:210, 200:270] = (90, 90, 90)
    inst[40:210, 200:270] = 2
    depth[120:170, 50:110] = 1.2  # a red box
    bgr[120:170, 50:110] = (20, 20, 230)
    inst[120:170, 50:110] = 1
    return EvalFrame(name, bgr, depth, K, inst, inst == 1, [(200, 40, 70, 170)], [2.0])


def _geom(center: tuple[float, float, float], size: tuple[float, float, float]
          ) -> RegionGeometry:
    return RegionGeometry(np.array(center, float), np.array(size, float),
                          np.array(center, float), 100)


def test_errors_inside_and_contains() -> None:
    ref = (np.zeros(3), np.array([0.3, 0.4, 0.0]))
    ce, se = ev.centre_size_errors(_geom((0.03, 0.04, 0.0), (0.3, 0.4, 0.0)), ref)
    assert ce == pytest.approx(0.05) and se == pytest.approx(0.0)
    ce, se = ev.centre_size_errors(_geom((0.0, 0.0, 0.0), (0.6, 0.8, 0.0)), ref)
    assert ce == 0.0 and se == pytest.approx(1.0)
    g = _geom((0.0, 0.0, 2.0), (0.2, 0.2, 0.4))
    assert ev.gaze_inside(np.array([0.09, -0.09, 2.19]), g)
    assert not ev.gaze_inside(np.array([0.11, 0.0, 2.0]), g)
    assert ev.gaze_inside(np.array([0.11, 0.0, 2.0]), g, tol_m=0.02)
    assert ev.roi_contains(g, 1.8) and ev.roi_contains(g, 2.2)
    assert not ev.roi_contains(g, 2.25) and not ev.roi_contains(g, 1.75)


def test_reference_box_is_the_trimmed_box_of_all_gt_points() -> None:
    f = _frame()
    intr = Intrinsics(*K)
    c, s = ev.reference_box(f.instance_mask == 1, f.depth_m, intr)
    assert c[2] == pytest.approx(1.2) and s[2] == pytest.approx(0.0, abs=1e-6)
    assert s[0] == pytest.approx(0.96 * 59 * 1.2 / F, rel=0.03)  # 2-98 % of 60 columns
    depth = np.full((H, W), np.nan, np.float32)
    assert ev.reference_box(f.instance_mask == 1, depth, intr) is None


def test_objects_on_a_generated_frame_match_both_objects_within_a_centimetre() -> None:
    r = ev.evaluate_objects([_frame()])
    assert (r['frames'], r['objects']) == (1, 2) and r['ms_3d']['n'] == 1
    assert r['matched'] >= 1
    d = r['estimators']['default (trim + edges)']
    assert d['centre_error_m']['n'] == r['matched']
    assert d['centre_error_m']['median'] < 0.01 and d['size_error_rel']['median'] < 0.15
    raw = r['estimators']['raw min/max']
    assert raw['size_error_rel']['median'] >= d['size_error_rel']['median']


def test_gaze_on_a_generated_frame_lies_in_the_first_focus_object_box() -> None:
    r = ev.evaluate_gaze([_frame('1'), _frame('2')])
    assert r['frames'] == 2 and r['gaze_published'] == 2
    assert r['first_focus_on_object'] == 2 and r['inside_fraction'] == 1.0
    assert r['baseline_inside_fraction'] == 1.0  # the box's centre pixel is on the box too


def test_rois_depth_range_holds_the_person_distance() -> None:
    r = ev.evaluate_rois([_frame()])
    assert r['people'] == 1 and r['covered_by_a_roi'] == 1 and r['beyond_sensor_range'] == 0
    e = r['estimators']['rois_3d']
    assert e['contains_fraction'] == 1.0
    # sdp_node's defaults keep context around the person (side search, depth-scaled margin):
    # the ROI holds the block (2 m) and the wall beside it (4 m), no nearer or farther depth
    assert e['median_range_width_m'] == pytest.approx(2.0, abs=1e-6)
    off = _frame()
    off.box_depths_m = [1.5]  # nearer than anything the ROI holds
    assert ev.evaluate_rois([off])['estimators']['rois_3d']['contains_fraction'] == 0.0
    off.box_depths_m = [4.5]  # beyond every depth of the frame
    r = ev.evaluate_rois([off])
    assert r['beyond_sensor_range'] == 1 and r['covered_by_a_roi'] == 0
