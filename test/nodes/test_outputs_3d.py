"""The 3-D outputs of the live nodes against their 2-D outputs on a scene of known geometry.

A 320x240 frame: a wall at 4 m, a person-sized grey block at 2 m (SDP finds it) and a red box
at 1.2 m (saliency and discovery find it), CameraInfo ``fx = fy = 300``. Each node runs as a
process subscribed to its 2-D and 3-D topics; per stamp, the 3-D detections have the 2-D ids,
classes and scores, the image's header, a robust centre that projects into the 2-D box, and
the depth of the object they are on.
"""
from __future__ import annotations

from typing import Any

from geometry_msgs.msg import PointStamped
import numpy as np
import pytest
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import CameraInfo, Image
from support.harness import stamp_of
from support.live_node import camera_info, header
from vision_msgs.msg import Detection2DArray, Detection3DArray

from sdp_ros.messages import detections, image_io
from sdp_ros.tools.node_process import NodeProcess
from sdp_ros.tools.ros_context import OutputCollector, RosTestContext

W, H, F = 320, 240, 300.0
WALL_M, BLOCK_M, BOX_M = 4.0, 2.0, 1.2
BLOCK = (200, 40, 70, 170)  # x, y, w, h
BOX = (50, 120, 60, 50)
N_FRAMES = 3


def scene() -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(3)
    bgr = np.full((H, W, 3), 128, np.uint8) + rng.integers(0, 6, (H, W, 3), dtype=np.uint8)
    depth = np.full((H, W), WALL_M, np.float32)
    x, y, w, h = BLOCK
    depth[y:y + h, x:x + w] = BLOCK_M
    bgr[y:y + h, x:x + w] = (90, 90, 90)
    x, y, w, h = BOX
    depth[y:y + h, x:x + w] = BOX_M
    bgr[y:y + h, x:x + w] = (20, 20, 230)
    return bgr, depth


def _project(p: Any) -> tuple[float, float]:
    cx, cy = (W - 1) / 2.0, (H - 1) / 2.0
    return F * p.x / p.z + cx, F * p.y / p.z + cy


def _inside(uv: tuple[float, float], box: tuple[float, float, float, float],
            tol: float = 1.0) -> bool:
    x, y, w, h = box
    return x - tol <= uv[0] <= x + w + tol and y - tol <= uv[1] <= y + h + tol


def run_node(node: str, outputs: dict[str, Any], params: tuple[str, ...] = ()
             ) -> dict[str, dict[int, Any]]:
    """Start ``node``, send :data:`N_FRAMES` frames of :func:`scene`, outputs by stamp."""
    ns = f'/g3d_{node}'
    bgr, depth = scene()
    qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=50,
                     reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.VOLATILE)
    args = ['-r', f'__ns:={ns}', *[a for p in params for a in ('-p', p)]]
    with RosTestContext(f'g3d_{node}') as rt:
        topics = {f'{ns}/{node}/{t}': cls for t, cls in outputs.items()}
        col = OutputCollector(rt.node, topics, spin=rt.spin_once)
        pub_c = rt.node.create_publisher(Image, f'{ns}/color/image', qos)
        pub_d = rt.node.create_publisher(Image, f'{ns}/depth/image', qos)
        pub_i = rt.node.create_publisher(CameraInfo, f'{ns}/color/camera_info', qos)
        with NodeProcess(f'sdp_ros/{node}', args=args, namespace=ns, node_name=node,
                         graph_node=rt.node, ready_timeout=60.0) as proc:
            assert col.wait_for_publishers(timeout=30.0, executor=rt.executor)
            stamps = []
            for k in range(N_FRAMES):
                s = (1000 + k) * 1_000_000_000
                pub_i.publish(camera_info(s, F, F, W, H))
                rt.spin_until(lambda: False, timeout=0.3)
                pub_d.publish(image_io.float32_to_image(depth, header(s)))
                pub_c.publish(image_io.bgr_to_image(bgr, header(s)))
                main = next(iter(topics))
                ok = col.wait_for(lambda c, s=s, m=main: any(
                    stamp_of(x) == s for x in c.messages(m)), timeout=60.0)
                assert ok, proc.output()[-3000:]
                stamps.append(s)
            rt.spin_until(lambda: False, timeout=0.5)
        out = {t: {stamp_of(m): m for m in col.messages(f'{ns}/{node}/{t}')} for t in outputs}
        col.destroy()
    return out


def check_against_2d(msg2: Detection2DArray, msg3: Detection3DArray) -> list[tuple[Any, Any]]:
    """Header, ids in the same order, classes, scores; centre projects into the 2-D box.

    Returns the (2-D, 3-D) detection pairs.
    """
    assert msg3.header == msg2.header and msg3.header.frame_id == 'cam_optical'
    by_id = {d.id: d for d in msg2.detections}
    ids2 = [d.id for d in msg2.detections]
    ids3 = [d.id for d in msg3.detections]
    assert ids3 == [i for i in ids2 if i in set(ids3)]  # a subsequence: same order
    pairs = []
    for d3 in msg3.detections:
        d2 = by_id[d3.id]
        assert d3.header == msg2.header
        h2, h3 = d2.results[0].hypothesis, d3.results[0].hypothesis
        assert (h3.class_id, h3.score) == (h2.class_id, h2.score)
        box = detections.box_xywh(d2)
        assert _inside(_project(d3.results[0].pose.pose.position), box), (d3.id, box)
        assert _inside(_project(d3.bbox.center.position), box), (d3.id, box)
        assert d3.bbox.center.orientation.w == 1.0
        assert min(d3.bbox.size.x, d3.bbox.size.y, d3.bbox.size.z) >= 0.0
        pairs.append((d2, d3))
    return pairs


def _z_range(d3: Any) -> tuple[float, float]:
    c, s = d3.bbox.center.position.z, d3.bbox.size.z
    return c - s / 2.0, c + s / 2.0


def _on(box: tuple[float, float, float, float], obj: tuple[int, int, int, int]) -> bool:
    """Whether a 2-D box lies on ``obj`` (its centre inside ``obj``)."""
    x, y, w, h = box
    return _inside((x + w / 2.0, y + h / 2.0), obj, tol=0.0)


@pytest.mark.timeout(240)
def test_discovery_candidates_3d(ros_env) -> None:
    out = run_node('discovery_node', {'candidates': Detection2DArray,
                                      'candidates_3d': Detection3DArray})
    assert set(out['candidates_3d']) == set(out['candidates']) and out['candidates']
    for s, msg2 in out['candidates'].items():
        pairs = check_against_2d(msg2, out['candidates_3d'][s])
        on_box = [d3 for d2, d3 in pairs if _on(detections.box_xywh(d2), BOX)]
        assert on_box, 'no 3-D candidate on the red box'
        best = on_box[0]  # the best-ranked candidate on the box: the box at 1.2 m
        assert best.results[0].pose.pose.position.z == pytest.approx(BOX_M, abs=1e-3)
        lo, hi = _z_range(best)
        assert lo >= BOX_M - 1e-3 and hi <= BOX_M + 1e-3  # no wall pixel at the box edge
        assert best.bbox.size.x == pytest.approx((BOX[2] - 1) * BOX_M / F, rel=0.15)


@pytest.mark.timeout(240)
def test_saliency_foci_3d_and_gaze(ros_env) -> None:
    out = run_node('saliency_node', {'attention': Detection2DArray, 'foci_3d': Detection3DArray,
                                     'gaze': PointStamped})
    assert out['attention'] and set(out['foci_3d']) == set(out['attention'])
    for s, msg2 in out['attention'].items():
        pairs = check_against_2d(msg2, out['foci_3d'][s])
        assert pairs and pairs[0][0].id == msg2.detections[0].id  # the first focus has depth
        gaze = out['gaze'][s]
        assert gaze.header == msg2.header
        first = pairs[0][1].results[0].pose.pose.position
        assert (gaze.point.x, gaze.point.y, gaze.point.z) == (first.x, first.y, first.z)
        assert _on(detections.box_xywh(pairs[0][0]), BOX)  # the red box is attended first
        assert gaze.point.z == pytest.approx(BOX_M, abs=1e-3)


@pytest.mark.timeout(240)
def test_sdp_rois_3d_depth_range_holds_the_block(ros_env) -> None:
    out = run_node('sdp_node', {'rois': Detection2DArray, 'rois_3d': Detection3DArray})
    assert out['rois'] and set(out['rois_3d']) == set(out['rois'])
    for s, msg2 in out['rois'].items():
        pairs = check_against_2d(msg2, out['rois_3d'][s])
        on_block = [d3 for d2, d3 in pairs if _on(detections.box_xywh(d2), BLOCK)]
        assert on_block, [detections.box_xywh(d) for d in msg2.detections]
        lo, hi = _z_range(on_block[0])
        assert lo <= BLOCK_M <= hi
        assert hi <= WALL_M + 1e-3
