"""``sdp-evaluate sdp`` (sdp_ros.evaluation.sdp and its sdp_* modules): region statistics and
the detector experiment."""
from __future__ import annotations

import argparse
import json
from pathlib import Path
import subprocess
import sys

import cv2
import numpy as np
import pytest

from sdp_ros.algorithms.region_detection import to_person_boxes
from sdp_ros.algorithms.sdp import rois_to_mask, salient_depth_partitioning
from sdp_ros.algorithms.sdp_config import SdpConfig
from sdp_ros.data.frames import EvalFrame, load_frames
from sdp_ros.data.synth_common import SynthObject
from sdp_ros.evaluation import cli as evaluate
from sdp_ros.evaluation import sdp as eval_sdp
from sdp_ros.evaluation import sdp_regions

REPO = Path(__file__).resolve().parents[2]
MOSD = REPO.parent / 'shared' / 'data' / 'mosd_dev'


def _run(argv: list[str], capsys) -> dict:
    assert evaluate.main(argv) == 0
    out = capsys.readouterr().out.strip().splitlines()
    assert len(out) == 1  # --json: exactly one JSON object on stdout
    return json.loads(out[0])


def _in01(v) -> bool:
    return v is not None and 0.0 <= v <= 1.0


# ------------------------------------------------------------------------------ helpers
def test_boxes_inside_and_coverage() -> None:
    rois = [(10, 10, 50, 50), (100, 0, 20, 20)]
    boxes = np.array([[10, 10, 50, 50], [20, 20, 5, 5], [55, 20, 10, 10], [100, 0, 21, 5]])
    assert sdp_regions.boxes_inside(boxes, rois).tolist() == [True, True, False, False]
    assert sdp_regions.boxes_inside(boxes, []).tolist() == [False] * 4
    mask = rois_to_mask(rois, (80, 200))
    cov = sdp_regions.box_coverage(boxes, mask)
    np.testing.assert_allclose(cov, [1.0, 1.0, 0.5, 20 / 21])


def test_centre_crop_baseline_holds_the_share() -> None:
    assert sdp_regions.centre_crop((480, 640), 0.25) == (160, 120, 320, 240)
    assert sdp_regions.centre_crop((480, 640), 1.0) == (0, 0, 640, 480)
    assert sdp_regions.centre_crop((480, 640), 0.0)[2:] == (0, 0)
    x, y, w, h = sdp_regions.centre_crop((720, 1280), 0.5)
    assert abs(w * h / (720 * 1280) - 0.5) < 0.01
    assert abs(x + w / 2 - 640) <= 1 and abs(y + h / 2 - 360) <= 1


def test_to_person_boxes() -> None:
    win = np.array([[100, 200, 64, 128]])
    assert to_person_boxes(win, 'hog').tolist() == [[113, 216, 38, 96]]
    assert to_person_boxes(win, 'hog', 'window').tolist() == win.tolist()
    with pytest.raises(ValueError):
        to_person_boxes(win, 'hog', 'bogus')


def test_frame_ground_truth_bag_people_only_visible_and_in_range() -> None:
    objs = [SynthObject(1, 'person', (0, 0, 10, 20), 5.0, 1.0),
            SynthObject(2, 'person', (5, 5, 10, 20), 14.0, 1.0),   # beyond 13 m
            SynthObject(3, 'person', (9, 9, 10, 20), 4.0, 0.2),    # mostly occluded
            SynthObject(4, 'clutter', (1, 1, 5, 5), 3.0, 1.0)]     # not a person
    f = EvalFrame('x', np.zeros((30, 30, 3), np.uint8), np.ones((30, 30), np.float32), None,
                  None, None, [o.bbox_xywh for o in objs[:3]], [5.0, 14.0, 4.0], True,
                  {'objects': objs})
    assert sdp_regions.frame_ground_truth(f, 13.0, 0.5).tolist() == [[0, 0, 10, 20]]
    assert len(sdp_regions.frame_ground_truth(f, None, 0.0)) == 3
    # Desk scenes: every salient object at least min_visible visible, whatever its range.
    desk = [SynthObject(1, 'cup', (0, 0, 10, 20), 1.0, 1.0, True),
            SynthObject(2, 'hand', (5, 5, 10, 20), 0.8, 1.0, False),   # not salient
            SynthObject(3, 'book', (9, 9, 10, 20), 30.0, 0.9, True),
            SynthObject(4, 'box', (1, 1, 5, 5), 1.0, 0.3, True)]       # mostly hidden
    fd = EvalFrame('d', np.zeros((30, 30, 3), np.uint8), np.ones((30, 30), np.float32), None,
                   None, None, [], [], True, {'objects': desk})
    assert sdp_regions.frame_ground_truth(fd, 13.0, 0.5, 'objects').tolist() == [
        [0, 0, 10, 20], [9, 9, 10, 20]]
    with pytest.raises(ValueError):
        sdp_regions.frame_ground_truth(fd, 13.0, 0.5, 'cars')


# ------------------------------------------------------------------------------ frames folder
def _write_folder(root: Path) -> None:
    """Three 320x240 frames: a red box at 2 m before a 5 m wall; the wall alone; a red box at
    15 m (beyond the 13 m range) before a 20 m wall."""
    root.mkdir(parents=True, exist_ok=True)
    (root / 'intrinsics.json').write_text(json.dumps(
        {'width': 320, 'height': 240, 'fx': 250.0, 'fy': 250.0, 'cx': 159.5, 'cy': 119.5,
         'depth_scale_m_per_unit': 0.001}))
    rng = np.random.default_rng(3)
    for name, obj_z, wall_z in (('f0', 2.0, 5.0), ('f1', None, 5.0), ('f2', 15.0, 19.0)):
        rgb = (np.full((240, 320, 3), 120) + rng.integers(-5, 5, (240, 320, 3))).astype(np.uint8)
        depth = np.full((240, 320), wall_z * 1000, np.uint16)
        lab = np.ones((240, 320), np.uint8)
        if obj_z is not None:
            rgb[62:182, 122:182] = (0, 0, 255)  # edges not on the 5 px patch grid
            depth[62:182, 122:182] = int(obj_z * 1000)
            lab[62:182, 122:182] = 2
        cv2.imwrite(str(root / f'{name}_rgb.png'), rgb)
        cv2.imwrite(str(root / f'{name}_depth_mm.png'), depth)
        cv2.imwrite(str(root / f'{name}_label_objects.png'), lab)


class RedBoxDetector:
    """Stub detector: the bounding boxes of pure-red connected regions."""

    window = (16, 16)

    def detect(self, bgr: np.ndarray):
        m = ((bgr[:, :, 2] > 200) & (bgr[:, :, 1] < 50) & (bgr[:, :, 0] < 50)).astype(np.uint8)
        n, _, st, _ = cv2.connectedComponentsWithStats(m)
        boxes = np.array([st[i, :4] for i in range(1, n) if st[i, 4] >= 50],
                         dtype=np.int32).reshape(-1, 4)
        return boxes, np.ones(boxes.shape[0])


def test_frames_folder_recall_pixels_and_acc(tmp_path, capsys, monkeypatch) -> None:
    root = tmp_path / 'frames'
    _write_folder(root)
    monkeypatch.setattr(eval_sdp, 'make_detector', lambda name: RedBoxDetector())
    res = _run(['sdp', '--frames', str(root), '--json', '--detectors', 'hog', '--rhos', '5',
                '--margins', '8', '--min-size', '16', '16', '--box-mode', 'window',
                '--roi-modes', 'support', '--repeats', '1', '--out', str(tmp_path / 'out'),
                '--overlays', '1', '--min-person-height-m', '0', '--max-person-height-m', '0'],
               capsys)
    assert res['frames'] == 3 and res['roi_mode'] == 'support' and 'paper_mode' not in res
    assert res['gt_objects'] == 1  # the 15 m box is beyond the 13 m range
    assert res['object_recall'] == 1.0
    # pixels_kept = mean share of ROI pixels, recomputed independently
    cfg = SdpConfig(min_width_px=16, min_height_px=16, margin_px=8)
    kept = [rois_to_mask(salient_depth_partitioning(f.depth_m, cfg), f.depth_m.shape).mean()
            / 255 for f in load_frames(frames=root)]
    assert kept[1] == 0.0 and 0 < kept[0] < 0.5
    assert res['pixels_kept'] == pytest.approx(np.mean(kept), abs=1e-6)
    # the same-budget centre crop of the frame with the box
    f0 = next(iter(load_frames(frames=root)))
    gt = sdp_regions.frame_ground_truth(f0, 13.0, 0.5)
    crop = sdp_regions.centre_crop(f0.depth_m.shape, kept[0])
    assert res['regions'][0]['centre_crop_recall'] == float(
        sdp_regions.boxes_inside(gt, [crop]).sum())
    hog = res['detectors']['hog']
    # f0: 1 TP; f1: no GT, no prediction -> TN; f2: GT and prediction beyond 13 m -> TN.
    assert hog['baseline']['counts'] == {'tp': 1, 'fp': 0, 'fn': 0, 'tn': 2}
    assert hog['baseline']['acc'] == 1.0
    (row,) = hog['sdp']
    assert (row['roi_mode'], row['rho'], row['margin_px']) == ('support', 5, 8)
    assert row['counts'] == {'tp': 1, 'fp': 0, 'fn': 0, 'tn': 2}
    assert row['acc_diff_points'] == 0.0 and row['fp_per_frame'] == 0.0
    # f2's box beyond range is a detection of the full frame (not a false positive within
    # range); its 15 m vs 19 m depth step is no SDP edge, so the crops never see it.
    assert hog['baseline']['detections_per_frame'] == pytest.approx(2 / 3, abs=1e-4)
    assert row['detections_per_frame'] == pytest.approx(1 / 3, abs=1e-4)
    assert len(row['acc_vs_iou']) == len(res['deltas']) == 9
    assert row['speed_ratio'] > 0
    for name in ('sdp_fig2_time.png', 'sdp_fig3_accuracy.png', 'sdp_regions.png',
                 'sdp_overlay_f0.png'):
        assert (tmp_path / 'out' / name).stat().st_size > 1000, name
    assert res['overlays'] == [str(tmp_path / 'out' / 'sdp_overlay_f0.png')]
    assert json.loads((tmp_path / 'out' / 'sdp.json').read_text())['frames'] == 3


def test_metric_height_check_and_the_unchecked_row(tmp_path, capsys, monkeypatch) -> None:
    """The red boxes are 120 px windows (90 px person boxes, fy 250): 0.72 m at 2 m (f0),
    5.4 m at 15 m (f2); each limit rejects its box, the unchecked row keeps both."""
    root = tmp_path / 'frames'
    _write_folder(root)
    monkeypatch.setattr(eval_sdp, 'make_detector', lambda name: RedBoxDetector())
    base = ['sdp', '--frames', str(root), '--json', '--detectors', 'hog', '--rhos', '5',
            '--margins', '8', '--min-size', '16', '16', '--box-mode', 'window',
            '--roi-modes', 'support', '--repeats', '1']
    res = _run(base, capsys)  # defaults: 0.8 .. 2.5 m
    assert (res['min_person_height_m'], res['max_person_height_m']) == (0.8, 2.5)
    hog = res['detectors']['hog']['baseline']
    assert hog['counts'] == {'tp': 0, 'fp': 0, 'fn': 1, 'tn': 2}  # f0's box is too short
    assert hog['detections_per_frame'] == 0.0
    unchecked = hog['without_height_check']
    assert unchecked['counts'] == {'tp': 1, 'fp': 0, 'fn': 0, 'tn': 2}
    assert unchecked['detections_per_frame'] == pytest.approx(2 / 3, abs=1e-4)
    res = _run([*base, '--min-person-height-m', '0.7'], capsys)
    hog = res['detectors']['hog']['baseline']
    assert hog['counts'] == {'tp': 1, 'fp': 0, 'fn': 0, 'tn': 2}
    assert hog['detections_per_frame'] == pytest.approx(1 / 3, abs=1e-4)  # f2's: too tall
    res = _run([*base, '--min-person-height-m', '0.7', '--max-person-height-m', '6'], capsys)
    assert res['detectors']['hog']['baseline']['detections_per_frame'] == pytest.approx(
        2 / 3, abs=1e-4)


def test_frames_folder_flat_depth_keeps_nothing(tmp_path, capsys) -> None:
    root = tmp_path / 'flat'
    root.mkdir()
    cv2.imwrite(str(root / 'a_rgb.png'), np.full((120, 160, 3), 100, np.uint8))
    cv2.imwrite(str(root / 'a_depth_mm.png'), np.full((120, 160), 3000, np.uint16))
    lab = np.ones((120, 160), np.uint8)
    lab[10:30, 10:30] = 2  # an "object" without any depth edge
    cv2.imwrite(str(root / 'a_label_objects.png'), lab)
    res = _run(['sdp', '--frames', str(root), '--json', '--no-detectors'], capsys)
    assert res['frames'] == 1 and res['gt_objects'] == 1
    assert res['object_recall'] == 0.0 and res['pixels_kept'] == 0.0
    assert 'detectors' not in res


# ------------------------------------------------------------------------------ bags
@pytest.mark.timeout(120)
def test_bag_quick_and_detector_sections(bag_dir, capsys) -> None:
    bag = bag_dir('zed_corridor')
    quick = _run(['sdp', '--bag', str(bag), '--json', '--no-detectors', '--limit', '2',
                  '--rhos', '1', '5', '--margins', '0', '64'], capsys)
    for key in ('object_recall', 'pixels_kept', 'object_coverage'):
        assert _in01(quick[key]), key
    assert quick['frames'] == 2 and 'detectors' not in quick and quick['targets'] == 'person'
    assert {(r['roi_mode'], r['rho'], r['margin_px']) for r in quick['regions']} == {
        (m, r, g) for m in ('support', 'paper') for r in (1, 5) for g in (0, 64)}
    assert quick['paper_mode']['roi_mode'] == 'paper' and quick['roi_mode'] == 'support'
    by = {(r['roi_mode'], r['rho'], r['margin_px']): r for r in quick['regions']}
    # A margin only adds context: more pixels, recall never lower.
    for mode in ('support', 'paper'):
        assert by[(mode, 5, 64)]['pixels_kept'] >= by[(mode, 5, 0)]['pixels_kept']
        if by[(mode, 5, 0)]['object_recall'] is not None:
            assert by[(mode, 5, 64)]['object_recall'] >= by[(mode, 5, 0)]['object_recall']
    res = _run(['sdp', '--bag', str(bag), '--json', '--detectors', 'hog', '--rhos', '5',
                '--limit', '2', '--repeats', '1', '--roi-modes', 'support', '--context-px',
                '16'], capsys)
    assert res['frames'] == 2 and res['context_px'] == 16 and res['aligned'] is True
    assert set(res['detectors']) == {'hog'}
    hog = res['detectors']['hog']
    base = hog['baseline']
    assert base['cumulative_time_s'] > 0 and base['median_time_ms'] > 0
    assert len(base['acc_vs_iou']) == 9 and all(_in01(v) for v in base['acc_vs_iou'])
    (row,) = hog['sdp']
    assert row['rho'] == 5 and row['margin_px'] == 0 and row['roi_mode'] == 'support'
    for key in ('cumulative_time_s', 'detector_time_s', 'median_time_ms', 'speed_ratio',
                'acc', 'acc_diff_points', 'acc_vs_iou', 'counts'):
        assert key in row, key
    assert _in01(row['acc']) and _in01(base['acc'])
    assert row['acc_diff_points'] == pytest.approx(100 * (row['acc'] - base['acc']), abs=1e-3)
    assert row['cumulative_time_s'] >= row['detector_time_s']
    (check,) = res['paper_check']
    assert (check['detector'], check['rho'], check['roi_mode']) == ('hog', 5, 'support')
    assert check['acc_within_1_point'] == (abs(row['acc_diff_points']) <= 1.0)


@pytest.mark.timeout(120)
def test_desk_bag_targets_its_objects(bag_dir, capsys) -> None:
    res = _run(['sdp', '--bag', str(bag_dir('bumblebee_desk')), '--json', '--no-detectors',
                '--limit', '2', '--rhos', '5'], capsys)
    assert res['targets'] == 'objects' and res['gt_objects'] > 0
    assert _in01(res['object_recall']) and _in01(res['paper_mode']['pixels_kept'])


def test_cli_subprocess_prints_one_json(bag_dir) -> None:
    bag = bag_dir('zed_outdoor')
    out = subprocess.run([sys.executable, '-m', 'sdp_ros.evaluation.cli', 'sdp', '--bag', str(bag),
                          '--json', '--no-detectors', '--limit', '1'], capture_output=True,
                         text=True, cwd=str(REPO), timeout=120, check=True)
    res = json.loads(out.stdout)
    assert res['frames'] == 1 and _in01(res['pixels_kept'])


def test_bad_arguments_rejected(tmp_path) -> None:
    args = argparse.Namespace(rhos=[30], sdp_rho=5, margins=[0], deltas=[0.5], repeats=1)
    with pytest.raises(ValueError):
        eval_sdp.run(args, iter(()))
    with pytest.raises(ValueError):
        sdp_regions.mode_config('grow')
    assert sdp_regions.mode_config('paper', rho=7) == SdpConfig.paper(rho=7)


@pytest.mark.skipif(not MOSD.is_dir(), reason='../shared/data/mosd_dev not available')
@pytest.mark.timeout(120)
def test_mosd_dev_region_statistics(capsys) -> None:
    res = _run(['sdp', '--frames', str(MOSD), '--json', '--no-detectors', '--limit', '10'],
               capsys)
    assert res['frames'] == 10 and res['gt_objects'] > 0
    assert _in01(res['object_recall']) and _in01(res['pixels_kept'])
    assert res['pixels_kept'] > 0  # the table edge against the removed floor is salient
    # The tabletop goal on the first 10 frames (full-set numbers: docs/results/sdp.md).
    assert res['object_recall'] >= 0.99 and res['pixels_kept'] <= 0.70
