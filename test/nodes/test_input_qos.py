"""Inputs as other software sends them: QoS of the subscriptions, depth encodings, boxes.

A camera driver publishes best effort (the sensor-data profile): each node's input
subscriptions must be best-effort and volatile (checked on the graph, not assumed), and a frame
from best-effort publishers must come out. Depth as other producers write it (16UC1 mm,
32FC1 m, 32FC1 with +-inf, far depth beyond 20 m) must give the core's result on the depth
REP 118 defines, at values where a wrong unit or a wrong rule would change the result; ROI
boxes from other producers have fractional centres and sizes (vision_msgs floats).
"""
from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from rclpy.qos import DurabilityPolicy, ReliabilityPolicy
from sensor_msgs.msg import Image
from support.param_rounds import SEC, LiveRounds, header, same
from support.param_scenes import sdp_scene
from vision_msgs.msg import Detection2DArray

from sdp_ros.algorithms.sdp import run_sdp
from sdp_ros.messages import detections, image_io
from sdp_ros.nodes import people_detector as pd
from sdp_ros.nodes import sdp_node as sn
from sdp_ros.tools.ros_context import RosTestContext

#: Output the RGB-D nodes publish for every processed frame.
FRAME_OUTPUT = {'sdp_node': 'rois', 'saliency_node': 'attention',
                'discovery_node': 'candidates', 'passthrough_node': 'depth'}
RGBD_INPUTS = ('color/image', 'depth/image', 'color/camera_info')


def subscription_qos(rounds: LiveRounds, rel: str) -> list[tuple[Any, Any]]:
    """``(reliability, durability)`` of the node's own subscriptions of input ``rel``."""
    topic = f'{rounds.ns}/{rel}'
    return [(i.qos_profile.reliability, i.qos_profile.durability)
            for i in rounds.rt.node.get_subscriptions_info_by_topic(topic)
            if i.node_name == rounds.node and i.node_namespace == rounds.ns]


def qos_problems(rounds: LiveRounds, rels: tuple[str, ...], reliability: Any) -> list[str]:
    problems = []
    for rel in rels:
        got = subscription_qos(rounds, rel)
        want = [(reliability, DurabilityPolicy.VOLATILE)]
        if got != want:
            problems.append(f'{rounds.node} {rel}: subscriptions {got}, want {want}')
    return problems


def send_until(rounds: LiveRounds, bgr: np.ndarray, depth: Any, rel: str,
               tries: int = 5) -> int:
    """Send the pair (best effort may lose one) until ``rel`` comes out; its stamp."""
    for _ in range(tries):
        s = rounds.send(bgr, depth)
        if rounds.wait(s, {rel: 1}, timeout=5.0):
            return s
    raise AssertionError(f'no {rel} for {tries} pairs:\n{rounds.log()[-3000:]}')


@pytest.mark.ros
@pytest.mark.timeout(120)
@pytest.mark.parametrize('node', ['saliency_node', 'discovery_node', 'passthrough_node'])
def test_rgbd_node_takes_a_best_effort_camera(ros_env, node: str) -> None:
    bgr, depth = sdp_scene(160, 120)
    rel = FRAME_OUTPUT[node]
    out_cls = Image if rel == 'depth' else Detection2DArray
    with RosTestContext(f'qos_{node}') as rt, \
            LiveRounds(rt, node, f'/qos_{node[:4]}', {rel: out_cls}, qos='sensor_data') as n:
        problems = qos_problems(n, RGBD_INPUTS, ReliabilityPolicy.BEST_EFFORT)
        send_until(n, bgr, depth, rel)
    assert not problems, problems


# ------------------------------------------------------------------- depth as others write it
def _mm_image(depth_m: np.ndarray, stamp: int) -> Image:
    """16UC1 millimetres, 0 = no data (REP 118), as a Kinect / RealSense driver writes it."""
    mm = np.where(np.isfinite(depth_m), np.round(depth_m * 1000.0), 0).astype(np.uint16)
    return image_io.array_to_image(mm, '16UC1', header(stamp))


def _inf_scene() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The SDP scene with +inf (too far) and -inf (too near) patches as a 32FC1 driver may
    write them, and the depth the node must see (REP 118: not finite = no valid depth)."""
    bgr, depth = sdp_scene()
    sent = depth.copy()
    sent[60:100, 200:260] = np.inf
    sent[300:330, 240:280] = -np.inf
    seen = np.where(np.isfinite(sent), sent, np.nan).astype(np.float32)
    return bgr, sent, seen


@pytest.mark.ros
@pytest.mark.timeout(150)
def test_sdp_node_best_effort_camera_and_depth_encodings(ros_env) -> None:
    bgr, depth = sdp_scene()
    # inpainted holes: far depth read as no depth would change the result
    start = {'min_height_px': 64, 'min_width_px': 32, 'nan_policy': 'inpaint'}
    cfg = sn.make_sdp_config({**{s.name: s.default for s in sn.PARAMS}, **start})

    def rois(d: np.ndarray) -> list[Any]:
        return run_sdp(d, cfg).rois

    # the cases would notice a wrong rule: a millimetre image read with another unit, far
    # depth (25 m window) lost, +-inf passed on to SDP as depths
    mm = np.where(np.isfinite(depth), np.round(depth * 1000.0) / 1000.0, np.nan)
    mm = mm.astype(np.float32)
    assert not same(rois(mm), rois(mm * 10)) and not same(rois(mm), rois(mm / 10))
    assert not same(rois(depth), rois(np.where(depth > 20, np.nan, depth)))
    _, sent, seen = _inf_scene()
    assert not same(rois(seen), rois(sent))
    with RosTestContext('qos_sdp') as rt, \
            LiveRounds(rt, 'sdp_node', '/qos_sdp', {'rois': Detection2DArray}, start,
                       qos='sensor_data') as n:
        problems = qos_problems(n, RGBD_INPUTS, ReliabilityPolicy.BEST_EFFORT)
        got = {}
        for name, msg in (('32FC1 m, far depth', depth), ('16UC1 mm', _mm_image(depth, 0)),
                          ('32FC1 +-inf', sent)):
            s = send_until(n, bgr, msg, 'rois')
            got[name] = sn.detection_rois(n.outputs('rois', s)[0])
    assert not problems, problems
    assert got['32FC1 m, far depth'] == rois(depth)
    assert got['16UC1 mm'] == rois(mm)
    assert got['32FC1 +-inf'] == rois(seen)


# ------------------------------------------------------------------- people_detector inputs
@pytest.mark.ros
@pytest.mark.timeout(60)
def test_people_detector_full_mode_takes_a_best_effort_camera(ros_env) -> None:
    bgr, _ = sdp_scene(160, 120)
    inputs = {'image': (Image, True)}
    with RosTestContext('qos_pd_full') as rt, \
            LiveRounds(rt, 'people_detector', '/qos_pdf', {'detections': Detection2DArray},
                       inputs=inputs, qos='sensor_data') as n:
        problems = qos_problems(n, ('image',), ReliabilityPolicy.BEST_EFFORT)
        for _ in range(10):  # best effort may lose an image (the node keeps the newest)
            n.stamp += SEC // 10
            n.pubs['image'].publish(image_io.bgr_to_image(bgr, header(n.stamp)))
            if n.wait(n.stamp, {'detections': 1}, timeout=5.0):
                break
        else:
            problems.append(f'no detections from a best-effort image:\n{n.log()[-2000:]}')
    assert not problems, problems


#: ROI lists as another producer writes them: float top-left / size (so vision_msgs centres
#: and sizes are not integers), one partly outside the image; and the integer boxes of the
#: documented rule (edges rounded to the nearest pixel, then clipped to the image).
FRACTIONAL_ROIS = [(272.6, 212.7, 359.2, 506.6), (760.8, 228.6, 243.3, 371.1),
                   (-10.3, 356.8, 206.4, 380.0)]
FRACTIONAL_AS_INT = [(273, 213, 359, 506), (761, 229, 243, 371), (0, 357, 196, 363)]


@pytest.mark.ros
@pytest.mark.timeout(150)
def test_people_detector_rois_mode_qos_and_fractional_boxes(ros_env, zed_frame) -> None:
    bgr = zed_frame.color_bgr
    cfg = pd.make_config(pd.DEFAULTS)

    def expect(rois: list[Any]) -> list[Any]:
        boxes, scores = pd.detect_frame(cfg, bgr, rois)
        return [(tuple(int(v) for v in b), float(sc)) for b, sc in zip(boxes, scores,
                                                                         strict=True)]
    want = expect(FRACTIONAL_AS_INT)
    truncated = [(int(x), int(y), int(w), int(h)) for x, y, w, h in FRACTIONAL_ROIS]
    truncated = [(max(x, 0), y, w + min(x, 0), h) for x, y, w, h in truncated]
    assert want and not same(want, expect(truncated))  # the rounding rule matters here
    inputs = {'image': (Image, True), 'rois': (Detection2DArray, True)}
    with RosTestContext('qos_pd_rois') as rt, \
            LiveRounds(rt, 'people_detector', '/qos_pdr', {'detections': Detection2DArray},
                       {'input_mode': 'rois'}, inputs=inputs, qos='sensor_data',
                       input_qos={'rois': 'reliable'}) as n:
        problems = qos_problems(n, ('image',), ReliabilityPolicy.BEST_EFFORT)
        problems += qos_problems(n, ('rois',), ReliabilityPolicy.RELIABLE)
        got = None
        for _ in range(5):
            n.stamp += SEC // 10
            s = n.stamp
            roi_msg = detections.detection_array(header(s), [
                detections.Item(r, 'roi', 1.0, str(k)) for k, r in enumerate(FRACTIONAL_ROIS)])
            n.pubs['rois'].publish(roi_msg)
            n.pubs['image'].publish(image_io.bgr_to_image(bgr, header(s)))
            if n.wait(s, {'detections': 1}, timeout=10.0):
                got = [(detections.int_box(it.box), it.score)
                       for it in detections.items_of(n.outputs('detections', s)[0])]
                break
    assert not problems, problems
    assert got is not None and same(got, want), (got, want)
