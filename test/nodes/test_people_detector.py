"""people_detector: config file, live full / crops modes, sdp_node end to end
(crops and rois modes side by side)."""
from __future__ import annotations

from pathlib import Path
import time
from typing import Any

import numpy as np
import pytest
from sensor_msgs.msg import CameraInfo, Image
from support.harness import MAX_DDS_LOST, NodeDiagnostics, pairs_handled, set_parameters, stamp_of
from vision_msgs.msg import Detection2DArray

from sdp_ros.algorithms.camera import Intrinsics
from sdp_ros.algorithms.sdp import salient_depth_partitioning
from sdp_ros.algorithms.sdp_config import SdpConfig
from sdp_ros.data import bags, ground_truth
from sdp_ros.evaluation.det_metrics import iou_matrix
from sdp_ros.messages import camera_info, detections, image_io, topics
from sdp_ros.nodes.people_detector import (
    DEFAULTS,
    detect_frame,
    make_config,
    person_detections,
    roi_boxes,
)
from sdp_ros.tools.node_process import NodeProcess
from sdp_ros.tools.replay import replay_bag
from sdp_ros.tools.ros_context import OutputCollector, RosTestContext

REPO = Path(__file__).resolve().parents[2]
ZED_IMAGE = topics.ZED_TOPICS['color/image']


def _boxes(msg: Detection2DArray) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """``(boxes (N, 4) int64 xywh, scores (N,), class ids)`` of a ``~/detections`` message."""
    items = detections.items_of(msg)
    b = np.array([detections.int_box(it.box) for it in items], dtype=np.int64).reshape(-1, 4)
    return b, np.array([it.score for it in items], np.float64), [it.class_id for it in items]


# ------------------------------------------------------------------------------ pure parts
def _header(stamp_ns: int, frame_id: str = 'cam'):
    return bags_header(stamp_ns, frame_id)


def bags_header(stamp_ns: int, frame_id: str):
    """A std_msgs/Header with ``stamp_ns`` nanoseconds."""
    from builtin_interfaces.msg import Time
    from std_msgs.msg import Header
    return Header(stamp=Time(sec=stamp_ns // 10**9, nanosec=stamp_ns % 10**9),
                  frame_id=frame_id)


def roi_table(header, rois) -> Detection2DArray:
    """A ROI list as sdp_node publishes it (class 'roi', id = index)."""
    return detections.detection_array(header, [
        detections.Item(tuple(int(v) for v in r), 'roi', 1.0, str(k))
        for k, r in enumerate(rois)])


def crop_msgs(header, bgr: np.ndarray, rois, intr: Intrinsics):
    H, W = bgr.shape[:2]
    out = []
    for x, y, w, h in rois:
        img = image_io.bgr_to_image(np.ascontiguousarray(bgr[y:y + h, x:x + w]), header)
        info = camera_info.crop_camera_info(intr, header, int(x), int(y), int(w), int(h), W, H)
        out.append((img, info))
    return out


def test_person_detections_message() -> None:
    boxes = np.array([[1, 2, 30, 40], [5, 6, 7, 8]])
    msg = person_detections(_header(7, 'f'), boxes, np.array([1.5, -0.25]))
    assert msg.header.frame_id == 'f' and stamp_of(msg) == 7
    assert [d.id for d in msg.detections] == ['0', '1']
    d = msg.detections[0]
    assert d.header == msg.header
    assert (d.bbox.center.position.x, d.bbox.center.position.y) == (16.0, 22.0)
    assert (d.bbox.size_x, d.bbox.size_y) == (30.0, 40.0)
    b, sc, cls = _boxes(msg)
    np.testing.assert_array_equal(b, boxes)
    assert sc.tolist() == [1.5, -0.25] and cls == ['person', 'person']
    assert person_detections(_header(7), np.zeros((0, 4)), np.zeros(0)).detections == []


def test_roi_boxes_clip_to_the_image_and_skip_empty() -> None:
    msg = roi_table(_header(1), [(0, 0, 20, 30), (70, 50, 20, 20), (90, 0, 5, 5)])
    assert roi_boxes(msg, 80, 60) == [(0, 0, 20, 30), (70, 50, 10, 10)]


# ------------------------------------------------------------------------------ live nodes
def _large_people(frame: bags.BagFrame, W: int, H: int) -> np.ndarray:
    """GT people a full-frame HOG should find: >= 200 px tall, >= 90 % visible, <= 13 m,
    not touching the image border."""
    out = []
    for o in frame.objects:
        x, y, w, h = o.bbox_xywh
        if (o.category == 'person' and h >= 200 and o.visible_fraction >= 0.9
                and o.distance_m <= 13.0 and x > 0 and y > 0 and x + w < W and y + h < H):
            out.append(o.bbox_xywh)
    return np.asarray(out, dtype=np.int64).reshape(-1, 4)


# On the committed 1280x720 zed_corridor bag, default HOG finds 0.59 of these people
# (measured: 13 of 22 person-frames = 0.59, IoU >= 0.5 on person boxes; 27 of 30 on
# zed_outdoor); asserted with margin.
MIN_LARGE_PERSON_HIT_RATE = 0.35


@pytest.mark.ros
@pytest.mark.timeout(120)
def test_full_mode_detects_people_on_zed_bag(ros_env, bag_dir) -> None:
    bag = bag_dir('zed_corridor')
    gt = ground_truth.read_ground_truth(bag)
    truth = {f.stamp_ns: f for f in bags.iter_frames(bag)}
    ns = '/pd_full'
    args = ['-r', f'image:={ZED_IMAGE}', '-r', f'__ns:={ns}', '-p', 'queue_size:=100']
    out = f'{ns}/people_detector/detections'
    with RosTestContext('pd_probe') as rt:
        col = OutputCollector(rt.node, {out: Detection2DArray}, spin=rt.spin_once)
        with NodeProcess('sdp_ros/people_detector', args=args, namespace=ns,
                         graph_node=rt.node) as proc:
            stats = replay_bag(rt.node, bag, rate=1.0, topics=[ZED_IMAGE])
            assert stats.subscribers_ready
            col.wait_for({out: len(truth)}, timeout=90.0)
            log = proc.output()
        msgs = col.messages(out)
    assert len(msgs) == len(truth), log
    hits = total = 0
    for msg in msgs:
        assert stamp_of(msg) in truth
        assert msg.header.frame_id == gt.camera.frame_id
        boxes, scores, cls = _boxes(msg)
        assert set(cls) <= {'person'} and np.all(np.diff(scores) <= 1e-6)
        frame = truth[stamp_of(msg)]
        H, W = frame.color_bgr.shape[:2]
        assert ((boxes[:, 0] >= 0) & (boxes[:, 1] >= 0) & (boxes[:, 0] + boxes[:, 2] <= W)
                & (boxes[:, 1] + boxes[:, 3] <= H)).all()
        large = _large_people(frame, W, H)
        if large.shape[0] and boxes.shape[0]:
            hits += int((iou_matrix(boxes, large).max(axis=0) >= 0.5).sum())
        total += large.shape[0]
    if gt.camera.width >= 1280 and total:
        assert hits / total >= MIN_LARGE_PERSON_HIT_RATE, (hits, total)
    # content = the detector on the same image (first and last frame: HOG at 720p costs ~1 s)
    det_cfg = make_config(DEFAULTS)
    by_stamp = {stamp_of(m): m for m in msgs}
    for stamp in (min(truth), max(truth)):
        want_b, want_s = detect_frame(det_cfg, truth[stamp].color_bgr)
        boxes, scores, _ = _boxes(by_stamp[stamp])
        np.testing.assert_array_equal(boxes, want_b)
        np.testing.assert_allclose(scores, want_s, rtol=1e-12)


def _publish_contract(node, frames, cfg: SdpConfig, ns: str):
    """Publish sdp_node's output contract for ``frames`` (reliable, like sdp_node)."""
    from rclpy.qos import QoSProfile
    pub_t = node.create_publisher(Detection2DArray, f'{ns}/rois', QoSProfile(depth=20))
    pub_i = node.create_publisher(Image, f'{ns}/crops/image', QoSProfile(depth=100))
    pub_c = node.create_publisher(CameraInfo, f'{ns}/crops/camera_info', QoSProfile(depth=100))
    return pub_t, pub_i, pub_c


def _set_param(rt, node_path: str, name: str, value) -> tuple[bool, str]:
    """Set one parameter of a running node through its set_parameters service."""
    res = set_parameters(rt, node_path, {name: value})[0]
    return bool(res.successful), str(res.reason)


#: Valid runtime updates of the crops-mode test, applied in this order; on the first committed
#: zed_corridor frame each one changes the detections (measured with detect_frame: 1 person box
#: -> 1 larger window box -> 2 boxes without HOG grouping -> 7 without NMS (nms_iou 1.0; the
#: default 0.45 keeps 2) -> 4 with the coarser hog_scale -> 0 with the Haar cascade).
RUNTIME_UPDATES: list[tuple[str, Any]] = [
    ('box_mode', 'window'), ('hog_group_threshold', 0), ('nms_iou', 1.0), ('hog_scale', 1.2),
    ('detector', 'haar')]


@pytest.mark.ros
@pytest.mark.timeout(150)
def test_crops_mode_matches_detect_in_rois(ros_env, bag_dir) -> None:
    bag = bag_dir('zed_corridor')
    frames = [f for _, f in zip(range(3), bags.iter_frames(bag), strict=False)]
    cfg = SdpConfig(margin_px=64)
    ns = '/pd_crops'
    src = '/fake_sdp'
    args = ['-r', f'__ns:={ns}', '-p', 'input_mode:=crops', '-p', 'queue_size:=100',
            '-r', f'rois:={src}/rois', '-r', f'crops/image:={src}/crops/image',
            '-r', f'crops/camera_info:={src}/crops/camera_info']
    out = f'{ns}/people_detector/detections'
    det_cfg = make_config(DEFAULTS)
    expected = {}
    with RosTestContext('pd_crops_probe') as rt:
        col = OutputCollector(rt.node, {out: Detection2DArray}, spin=rt.spin_once)
        pub_t, pub_i, pub_c = _publish_contract(rt.node, frames, cfg, src)
        with NodeProcess('sdp_ros/people_detector', args=args, namespace=ns,
                         graph_node=rt.node) as proc:
            assert rt.spin_until(lambda: pub_t.get_subscription_count() > 0
                                 and pub_i.get_subscription_count() > 0
                                 and pub_c.get_subscription_count() > 0, 20.0)
            cam = frames[0].intrinsics
            intr = Intrinsics(cam.fx, cam.fy, cam.cx, cam.cy, cam.width, cam.height,
                              cam.frame_id)
            sent = []
            for k, f in enumerate(frames):
                rois = salient_depth_partitioning(f.depth_m, cfg)
                assert rois, 'SDP found no ROI on a ZED frame'
                header = bags_header(f.stamp_ns, cam.frame_id)
                msgs = crop_msgs(header, f.color_bgr, rois, intr)
                expected[f.stamp_ns] = detect_frame(det_cfg, f.color_bgr, rois)
                if k == 1:  # crops before the ROI list, reversed order
                    for img, info in reversed(msgs):
                        pub_i.publish(img)
                        pub_c.publish(info)
                    pub_t.publish(roi_table(header, rois))
                else:
                    pub_t.publish(roi_table(header, rois))
                    for img, info in msgs:
                        pub_i.publish(img)
                        pub_c.publish(info)
                sent.append(f.stamp_ns)
                rt.spin_once(0.01)
            # a frame without ROIs: empty detections, same header
            empty_stamp = frames[-1].stamp_ns + 1000
            pub_t.publish(roi_table(bags_header(empty_stamp, cam.frame_id), []))
            col.wait_for({out: len(frames) + 1}, timeout=60.0)
            log = proc.output()
            # runtime parameter validation: ranges, detector-specific rules, read-only
            node_path = f'{ns}/people_detector'
            ok, why = _set_param(rt, node_path, 'hog_scale', 0.5)
            assert not ok and ('minimum' in why or 'out of range' in why)
            ok, why = _set_param(rt, node_path, 'hog_win_stride_px', 12)
            assert not ok and 'multiple of 8' in why
            ok, _ = _set_param(rt, node_path, 'input_mode', 'full')
            assert not ok
            ok, why = _set_param(rt, node_path, 'detector', 'yolo')
            assert not ok and 'not one of' in why
            # each valid update, then the first frame again (a later stamp): its detections
            # are detect_frame with the new configuration
            f0 = frames[0]
            rois0 = salient_depth_partitioning(f0.depth_m, cfg)
            values = dict(DEFAULTS)
            updated = {}
            for k, (name, value) in enumerate(RUNTIME_UPDATES, start=1):
                assert _set_param(rt, node_path, name, value) == (True, ''), name
                values[name] = value
                stamp = empty_stamp + k * 1000
                header = bags_header(stamp, cam.frame_id)
                pub_t.publish(roi_table(header, rois0))
                for img, info in crop_msgs(header, f0.color_bgr, rois0, intr):
                    pub_i.publish(img)
                    pub_c.publish(info)
                assert col.wait_for(lambda c, s=stamp: any(stamp_of(m) == s
                                                           for m in c.messages(out)), 60.0)
                updated[stamp] = (name, detect_frame(make_config(values), f0.color_bgr, rois0))
        msgs = {stamp_of(m): m for m in col.messages(out)}
    assert set(msgs) == set(sent) | {empty_stamp} | set(updated), log
    assert _boxes(msgs[empty_stamp])[0].shape == (0, 4)
    n_boxes = 0
    for stamp in sent:
        boxes, scores, _ = _boxes(msgs[stamp])
        want_b, want_s = expected[stamp]
        np.testing.assert_array_equal(boxes, want_b)
        np.testing.assert_allclose(scores, want_s, rtol=1e-12)
        assert msgs[stamp].header.frame_id == frames[0].intrinsics.frame_id
        n_boxes += boxes.shape[0]
    previous = expected[frames[0].stamp_ns]
    changed = []
    for stamp, (name, (want_b, want_s)) in sorted(updated.items()):
        boxes, scores, _ = _boxes(msgs[stamp])
        np.testing.assert_array_equal(boxes, want_b, err_msg=name)
        np.testing.assert_allclose(scores, want_s, rtol=1e-12, err_msg=name)
        if not (np.array_equal(want_b, previous[0]) and np.array_equal(want_s, previous[1])):
            changed.append(name)
        previous = (want_b, want_s)
    if frames[0].color_bgr.shape[1] >= 1280:
        assert n_boxes > 0  # the comparison is not vacuous on the committed bag
        # and the updates change the output on it (each one after its predecessor)
        assert changed == [name for name, _ in RUNTIME_UPDATES], changed


@pytest.mark.ros
@pytest.mark.timeout(120)
@pytest.mark.skipif(not (REPO / 'sdp_ros' / 'nodes' / 'sdp_node.py').is_file(),
                    reason='sdp_node not available')
def test_sdp_node_and_people_detector_end_to_end(ros_env, bag_dir) -> None:
    """sdp_node -> people_detector in ``crops`` mode and, side by side, in ``rois`` mode
    (full image + sdp_node's Detection2DArray paired by stamp): both give detect_in_rois."""
    bag = bag_dir('zed_corridor')
    truth = {f.stamp_ns: f for f in bags.iter_frames(bag)}
    margin = 64
    ns = '/pd_e2e'
    sdp_args = topics.camera_ros_args('zed') + ['-r', f'__ns:={ns}', '-p',
                                                f'margin_px:={margin}',
                                                '-p', 'diagnostics_period_s:=0.2']
    sdp = f'{ns}/sdp_node'
    pd_args = ['-r', f'__ns:={ns}', '-p', 'input_mode:=crops', '-p', 'queue_size:=100',
               '-r', f'rois:={sdp}/rois', '-r', f'crops/image:={sdp}/crops/image',
               '-r', f'crops/camera_info:={sdp}/crops/camera_info']
    pr_args = ['-r', f'__ns:={ns}', '-r', '__node:=people_rois', '-p', 'input_mode:=rois',
               '-p', 'queue_size:=100', '-p', 'diagnostics_period_s:=0.2',
               '-r', f'rois:={sdp}/rois', '-r', f'image:={ZED_IMAGE}']
    out = f'{ns}/people_detector/detections'
    out_r = f'{ns}/people_rois/detections'
    rois_topic = f'{sdp}/rois'
    with RosTestContext('pd_e2e_probe') as rt:
        col = OutputCollector(rt.node, {out: Detection2DArray, out_r: Detection2DArray,
                                        rois_topic: Detection2DArray},
                              spin=rt.spin_once)
        diag_sdp = NodeDiagnostics(rt, sdp)
        diag_pr = NodeDiagnostics(rt, f'{ns}/people_rois')
        with NodeProcess('sdp_ros/sdp_node', args=sdp_args, namespace=ns,
                         graph_node=rt.node) as p_sdp, \
                NodeProcess('sdp_ros/people_detector', args=pd_args, namespace=ns,
                            graph_node=rt.node) as p_pd, \
                NodeProcess('sdp_ros/people_detector', args=pr_args, namespace=ns,
                            node_name='people_rois', graph_node=rt.node) as p_pr:
            # both detectors listen before the replay starts (it waits for one image reader);
            # the rois readers: this probe and the two detectors
            assert rt.spin_until(lambda: rt.node.count_subscribers(f'{sdp}/crops/image') > 0
                                 and rt.node.count_subscribers(rois_topic) > 2
                                 and rt.node.count_subscribers(ZED_IMAGE) > 1, 20.0)
            stats = replay_bag(rt.node, bag, rate=0.5,
                               topics=list(topics.STYLE_TOPICS['zed'].values()))
            assert stats.subscribers_ready
            n = stats.published[ZED_IMAGE]
            # sdp_node may skip frames when the machine is loaded (newest-frame policy), all
            # counted; its last frame is never replaced, so its ROI list always comes. Every
            # ROI list it publishes gives one detection message per detector (crops: reliable
            # all the way; rois: the image may be lost best-effort, counted by the detector).
            assert col.wait_for(lambda c: any(stamp_of(m) == max(truth)
                                              for m in c.messages(rois_topic)), timeout=60.0)
            c_sdp = diag_sdp.wait_accounted(n)
            assert col.wait_for(lambda c: c.count(rois_topic) >= c_sdp['processed']
                                and c.count(out) >= c_sdp['processed'], timeout=60.0), \
                (c_sdp, col.count(rois_topic), col.count(out), p_pd.output()[-3000:])

            t_pr = time.time()

            def rois_settled(_: Any) -> bool:  # two statuses made from now on agree
                c, before = diag_pr.counters(since=t_pr), diag_pr.counters(2, since=t_pr)
                keys = ('received_image', 'received_rois', 'received', 'processed')
                return (bool(before) and c.get('received_rois', 0) >= c_sdp['processed']
                        and all(c.get(k) == before.get(k) for k in keys)
                        and c.get('received', 0) == pairs_handled(c))
            assert diag_pr.collector.wait_for(rois_settled, timeout=30.0), diag_pr.counters()
            c_pr = diag_pr.counters(since=t_pr)
            rt.spin_until(lambda: False, timeout=0.3)
        log = p_sdp.output()[-2000:] + p_pd.output()[-2000:] + p_pr.output()[-2000:]
        msgs = {stamp_of(m): m for m in col.messages(out)}
        msgs_r = {stamp_of(m): m for m in col.messages(out_r)}
        rois_in = {stamp_of(m): m for m in col.messages(rois_topic)}
    assert len(rois_in) == c_sdp['processed'] and max(truth) in rois_in, log
    assert set(msgs) == set(rois_in), log
    # rois mode reads the camera image best-effort (sensor-data QoS, like every node's camera
    # input): on a loaded machine a 720p image can be lost there although sdp_node got it, and
    # that frame has no partner -- at most MAX_DDS_LOST of them. Every pair it formed was
    # processed or dropped (counted), and every frame that comes out must be right.
    lost = n - c_pr['received_image']
    assert 0 <= lost <= MAX_DDS_LOST, (n, c_pr)
    assert c_pr['received'] >= len(rois_in) - lost, (len(rois_in), c_pr)
    assert set(msgs_r) <= set(rois_in) and len(msgs_r) == c_pr['processed'], (c_pr, log)
    assert 'people_rois stats:' in p_pr.output() and 'people_detector stats:' in p_pd.output()
    det_cfg = make_config(DEFAULTS)
    cfg = SdpConfig(margin_px=margin)
    n_boxes = 0
    for k, stamp in enumerate(sorted(msgs)):
        f = truth[stamp]
        assert msgs[stamp].header == rois_in[stamp].header
        rois = [detections.int_box(it.box) for it in detections.items_of(rois_in[stamp])]
        assert rois == salient_depth_partitioning(f.depth_m, cfg)
        boxes, _, _ = _boxes(msgs[stamp])
        if stamp in msgs_r:  # one image + ROIs == reassembled crops
            assert msgs_r[stamp].header == msgs[stamp].header
            np.testing.assert_array_equal(_boxes(msgs_r[stamp])[0], boxes)
        n_boxes += boxes.shape[0]
        if k < 4:  # exact equality on a few frames (the crops test covers it in depth)
            want_b, _ = detect_frame(det_cfg, f.color_bgr, rois)
            np.testing.assert_array_equal(boxes, want_b)
    if next(iter(truth.values())).color_bgr.shape[1] >= 1280:
        assert n_boxes > 0
