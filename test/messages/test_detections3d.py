"""Detection3DArray builders: fields, order, ids, regions without depth, the gaze point."""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from std_msgs.msg import Header

from sdp_ros.algorithms.camera import Intrinsics
from sdp_ros.algorithms.geometry3d import region_geometry
from sdp_ros.messages import detections3d as d3

W, H = 120, 90
K = Intrinsics(100.0, 100.0, 59.5, 44.5, W, H, 'cam')


def _header() -> Header:
    h = Header(frame_id='cam_optical')
    h.stamp.sec, h.stamp.nanosec = 12, 345
    return h


def _scene() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    depth = np.full((H, W), 3.0, np.float32)
    labels = np.zeros((H, W), np.int32)
    depth[10:40, 10:50] = 1.0
    labels[10:40, 10:50] = 1
    depth[50:80, 60:110] = 2.0
    labels[50:80, 60:110] = 2
    depth[0:8, 100:120] = np.nan  # region 3 has no depth
    labels[0:8, 100:120] = 3
    return depth, labels, labels > 0


def test_candidates_3d_keep_rank_ids_classes_scores_and_skip_regions_without_depth() -> None:
    depth, labels, _ = _scene()
    cands = [SimpleNamespace(mask=labels == 2, bbox_xywh=(60, 50, 50, 30), source='M2',
                             score=0.9, rank=1),
             SimpleNamespace(mask=labels == 3, bbox_xywh=(100, 0, 20, 8), source='M1',
                             score=0.5, rank=2),
             SimpleNamespace(mask=labels == 1, bbox_xywh=(10, 10, 40, 30), source='M3',
                             score=0.4, rank=3)]
    msg = d3.candidate_detections_3d(_header(), cands, depth, K)
    assert msg.header == _header()
    assert [d.id for d in msg.detections] == ['1', '3']
    assert [(d.results[0].hypothesis.class_id, d.results[0].hypothesis.score)
            for d in msg.detections] == [('M2', 0.9), ('M3', 0.4)]
    g = region_geometry(labels == 2, depth, K)
    det = msg.detections[0]
    assert det.header == _header()
    assert (det.bbox.center.position.x, det.bbox.center.position.y,
            det.bbox.center.position.z) == tuple(g.center)
    assert (det.bbox.size.x, det.bbox.size.y, det.bbox.size.z) == tuple(g.size)
    p = det.results[0].pose.pose.position
    assert (p.x, p.y, p.z) == tuple(g.centroid)
    assert det.bbox.center.orientation.w == 1.0
    assert msg.detections[1].bbox.center.position.z == pytest.approx(1.0)


def test_foci_3d_in_attention_order_with_message_ids_and_first_focus_geometry() -> None:
    depth, labels, _ = _scene()
    foci = [SimpleNamespace(label=2, bbox_xywh=(60, 50, 50, 30), score=1.0),
            SimpleNamespace(label=1, bbox_xywh=(10, 10, 40, 30), score=0.5)]
    msg, first = d3.focus_detections_3d(_header(), labels, foci, [7, 3], 'salient_region',
                                        depth, K)
    assert [d.id for d in msg.detections] == ['7', '3']
    assert [d.results[0].hypothesis.score for d in msg.detections] == [1.0, 0.5]
    assert first is not None and first.centroid[2] == pytest.approx(2.0)
    gaze = d3.gaze_point(_header(), first)
    assert gaze.header == _header()
    assert (gaze.point.x, gaze.point.y, gaze.point.z) == tuple(first.centroid)
    no_depth = [SimpleNamespace(label=3, bbox_xywh=(100, 0, 20, 8), score=1.0), foci[0]]
    msg, first = d3.focus_detections_3d(_header(), labels, no_depth, [1, 2], 's', depth, K)
    assert first is None and [d.id for d in msg.detections] == ['2']
    msg, first = d3.focus_detections_3d(_header(), labels, [], [], 's', depth, K)
    assert first is None and msg.detections == []


def test_rois_3d_depth_range_spans_every_surface_in_the_rectangle() -> None:
    depth, _, _ = _scene()
    rect = (5, 5, 60, 50)  # the near box (1 m) and the wall (3 m) around it
    msg = d3.roi_detections_3d(_header(), [rect, (100, 0, 20, 8)], 'roi', 1.0, depth, K)
    assert [d.id for d in msg.detections] == ['0']  # ROI 1 has no depth
    b = msg.detections[0].bbox
    lo, hi = b.center.position.z - b.size.z / 2, b.center.position.z + b.size.z / 2
    assert lo == pytest.approx(1.0) and hi == pytest.approx(3.0)
    depth[49:53, 38:42] = 2.5  # 16 px at another depth (4 off its edges): in the range
    msg = d3.roi_detections_3d(_header(), [(30, 45, 20, 10)], 'roi', 1.0, depth, K)
    b = msg.detections[0].bbox
    assert b.center.position.z + b.size.z / 2 == pytest.approx(3.0)
    assert b.center.position.z - b.size.z / 2 == pytest.approx(2.5)
    assert msg.detections[0].results[0].hypothesis.class_id == 'roi'


def test_candidate_crop_of_a_working_resolution_mask_is_the_full_mask_cut_to_its_box() -> None:
    from sdp_ros.algorithms.discovery_candidates import Candidate

    rng = np.random.default_rng(2)
    work = np.zeros((12, 16), bool)
    work[3:9, 4:11] = rng.random((6, 7)) > 0.3
    rows = np.full(12, 4, np.int64)
    rows[::3] = 5  # uneven up-sampling, as for sizes that are not multiples
    cols = np.full(16, 4, np.int64)
    cols[1::4] = 3
    cand = Candidate(work_mask=work, maps=(rows, cols), rank=1, source='M1')
    crop, (x, y) = d3.candidate_crop(cand)
    _, _, w, h = cand.bbox_xywh
    np.testing.assert_array_equal(crop, cand.mask[y:y + h, x:x + w])
    assert crop.any(axis=0)[[0, -1]].all() and crop.any(axis=1)[[0, -1]].all()
    full = Candidate(mask=cand.mask, rank=2, source='M2')
    crop2, origin2 = d3.candidate_crop(full)
    assert origin2 == (x, y)
    np.testing.assert_array_equal(crop2, crop)
