"""Frames folders with target boxes (``boxes.json``) and per-frame cameras (``camera.json``),
scored by ``sdp-evaluate sdp --frames`` (generated folders: no shared data needed)."""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from sdp_ros.data.frames import FramesError, iter_frames_folder
from sdp_ros.evaluation import sdp as sdp_eval

H, W = 480, 640
PERSON = (200, 40, 120, 400)  # x, y, w, h


def write_folder(root: Path, boxes: dict, cameras: dict | None = None) -> Path:
    """Frame 'a': a person at 2 m in front of a wall at 5 m; frame 'b': the wall alone."""
    root.mkdir(parents=True, exist_ok=True)
    for name in ('a', 'b'):
        depth = np.full((H, W), 5000, np.uint16)
        if name == 'a':
            x, y, w, h = PERSON
            depth[y:y + h, x:x + w] = 2000
            depth[y + 10:y + 20, x + 10:x + 20] = 0  # a hole: the box depth ignores it
        cv2.imwrite(str(root / f'{name}_depth_mm.png'), depth)
        cv2.imwrite(str(root / f'{name}_rgb.png'), np.zeros((H, W, 3), np.uint8))
    (root / 'boxes.json').write_text(json.dumps(boxes))
    if cameras is not None:
        (root / 'camera.json').write_text(json.dumps(cameras))
    return root


def camera(fx: float, w: int = W, h: int = H) -> dict:
    return {'fx': fx, 'fy': fx, 'cx': w / 2, 'cy': h / 2, 'width': w, 'height': h}


def test_boxes_and_cameras_per_frame(tmp_path):
    root = write_folder(tmp_path / 'f', {'a': [list(PERSON)], 'b': []},
                        {'a': camera(525.0), 'b': camera(600.0)})
    a, b = iter_frames_folder(root)
    assert a.boxes_xywh == [PERSON] and b.boxes_xywh == []
    assert a.box_depths_m == pytest.approx([2.0]) and b.box_depths_m == []
    assert a.intrinsics == (525.0, 525.0, 320.0, 240.0) and b.intrinsics[0] == 600.0
    assert a.instance_mask is None and a.metric_depth and a.meta['format'] == 'boxes'
    assert np.isnan(a.depth_m[PERSON[1] + 15, PERSON[0] + 15])


@pytest.mark.parametrize('boxes, cameras, message', [
    ({'a': []}, None, "no entry for frame 'b'"),
    ({'a': [[1, 2, 0, 5]], 'b': []}, None, 'w, h > 0'),
    ({'a': [[1, 2, 3]], 'b': []}, None, '[x, y, w, h]'),
    ({'a': [], 'b': []}, {'a': camera(525.0, w=1280, h=720)}, 'its depth image 640x480'),
    ({'a': [], 'b': []}, {'a': {'fx': 525.0}}, "frame 'a'"),
])
def test_bad_boxes_or_cameras_are_errors(tmp_path, boxes, cameras, message):
    root = write_folder(tmp_path / 'f', boxes, cameras)
    with pytest.raises(FramesError, match=message.replace('[', r'\[').replace(']', r'\]')):
        list(iter_frames_folder(root))


def test_other_boxes_json_layout_is_ignored(tmp_path):
    root = write_folder(tmp_path / 'f', {'a': {'n_objects': 1, 'boxes_xyxy': []}})
    a, b = iter_frames_folder(root)
    assert a.boxes_xywh == [] and a.meta['format'] == 'objects'


def test_sdp_evaluate_scores_the_boxes(tmp_path):
    root = write_folder(tmp_path / 'f', {'a': [list(PERSON)], 'b': []},
                        {'a': camera(525.0), 'b': camera(525.0)})
    parser = argparse.ArgumentParser()
    sdp_eval.add_arguments(parser)
    args = parser.parse_args(['--no-detectors', '--rhos', '5', '--roi-modes', 'support'])
    args.frames, args.bag, args.out = str(root), None, None
    res = sdp_eval.run(args, iter_frames_folder(root))
    assert res['gt_objects'] == 1 and res['object_recall'] == 1.0
    assert 0.0 < res['pixels_kept'] < 0.5
    # a box beyond the evaluation range is no target
    args.max_depth_m = 1.5
    assert sdp_eval.run(args, iter_frames_folder(root))['gt_objects'] == 0
