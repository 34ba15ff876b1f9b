"""people_detector's metric height check live: depth/image + color/camera_info, runtime limits."""
from __future__ import annotations

import numpy as np
import pytest
from rclpy.qos import QoSProfile
from sensor_msgs.msg import CameraInfo, CompressedImage, Image
from support.harness import set_parameters, stamp_of
from vision_msgs.msg import Detection2DArray

from sdp_ros.data import bags
from sdp_ros.messages import camera_info, compressed, detections, image_io
from sdp_ros.nodes.people_detector import DEFAULTS, check_heights, detect_frame, make_config
from sdp_ros.tools.node_process import NodeProcess
from sdp_ros.tools.ros_context import OutputCollector, RosTestContext


def _header(stamp_ns: int, frame_id: str):
    from builtin_interfaces.msg import Time
    from std_msgs.msg import Header
    return Header(stamp=Time(sec=stamp_ns // 10**9, nanosec=stamp_ns % 10**9),
                  frame_id=frame_id)


def _boxes(msg: Detection2DArray) -> np.ndarray:
    return np.array([detections.int_box(it.box) for it in detections.items_of(msg)],
                    dtype=np.int64).reshape(-1, 4)


def test_check_heights_judges_the_person_inside_a_window() -> None:
    """box_mode 'window': the person box (not the larger window) is measured."""
    cfg = make_config({**DEFAULTS, 'box_mode': 'window'})
    window = np.array([[100, 20, 64, 128]], np.int32)  # person box: 96 px high
    depth = np.full((200, 300), 10.0, np.float32)      # 96 px x 10 m / 500 px = 1.92 m
    kept, _ = check_heights(cfg, window, np.ones(1), depth, 500.0)
    np.testing.assert_array_equal(kept, window)        # the window (128 px) would be 2.56 m
    kept, _ = check_heights(cfg, window, np.ones(1), depth * 1.4, 500.0)  # 2.69 m
    assert kept.shape == (0, 4)


def _depth_message(kind: str, depth: np.ndarray, header, fx: float):
    """The depth of one frame as the ``kind`` input carries it, and the topic suffix."""
    if kind == 'disparity':  # Z = f T / d with f = fx (rectified: fx = fy on the bag)
        from stereo_msgs.msg import DisparityImage
        t = 0.12
        disp = (fx * t / depth).astype(np.float32)
        return DisparityImage(header=header, image=image_io.float32_to_image(disp, header),
                              f=float(fx), t=t, min_disparity=0.0,
                              max_disparity=float(disp.max()) + 1.0, delta_d=1.0 / 16), ''
    if kind == 'compressedDepth':
        mm = np.round(depth * 1000.0).astype(np.uint16)  # 16UC1: no 32FC1 range limit
        return compressed.depth_to_compressed_depth(mm, header, '16UC1'), '/compressedDepth'
    return image_io.float32_to_image(depth, header), ''


def _decoded(kind: str, depth: np.ndarray, header, fx: float) -> np.ndarray:
    msg = _depth_message(kind, depth, header, fx)[0]
    if kind == 'disparity':
        return image_io.disparity_to_depth_m(msg)
    return compressed.compressed_depth_to_depth_m(msg)


#: depth input -> (people_detector arguments, message type)
DEPTH_INPUTS = {
    'depth': ([], Image),
    'disparity': (['-p', 'depth_mode:=disparity'], None),
    'compressedDepth': (['-p', 'depth_transport:=compressedDepth'], CompressedImage),
}


@pytest.mark.ros
@pytest.mark.timeout(150)
@pytest.mark.parametrize('kind', sorted(DEPTH_INPUTS))
def test_full_mode_rejects_implausible_heights_with_depth(ros_env, bag_dir, kind) -> None:
    frame = next(iter(bags.iter_frames(bag_dir('zed_corridor'))))
    cam = frame.intrinsics
    det_cfg = make_config(DEFAULTS)
    want_b, _ = detect_frame(make_config({**DEFAULTS, 'min_person_height_m': 0.0,
                                          'max_person_height_m': 0.0}), frame.color_bgr)
    if want_b.shape[0] == 0:
        pytest.skip('HOG finds nobody on this generated frame')
    h_px = float(want_b[:, 3].max())

    def depth_for(height_m: float) -> np.ndarray:
        """Uniform depth at which the tallest box is ``height_m`` tall (others scale)."""
        return np.full(frame.depth_m.shape, height_m * cam.fy / h_px, np.float32)

    ns = '/pd_height'
    extra, depth_type = DEPTH_INPUTS[kind]
    if depth_type is None:
        from stereo_msgs.msg import DisparityImage as depth_type
    depth_topic = 'disparity' if kind == 'disparity' else 'depth/image'
    args = ['-r', f'__ns:={ns}', '-p', 'queue_size:=100', '-r', f'image:={ns}/in/image',
            '-r', f'{depth_topic}:={ns}/in/depth', '-r', f'color/camera_info:={ns}/in/info',
            *extra]
    suffix = '/compressedDepth' if kind == 'compressedDepth' else ''
    out = f'{ns}/people_detector/detections'
    node_path = f'{ns}/people_detector'
    info = camera_info.crop_camera_info(cam, _header(0, cam.frame_id), 0, 0, cam.width,
                                        cam.height, cam.width, cam.height)
    # (stamp s, depth height of the tallest box or None = no depth, parameter set first,
    # depth stamp offset ns)
    off = 20_000_000  # 20 ms: within the default depth_slop_s (0.05 s)
    steps = [(1, 1.6, None, 0), (2, 0.3, None, 0), (3, None, None, 0), (4, 4.0, None, 0),
             (5, 0.3, ('min_person_height_m', 0.0), 0), (6, 4.0, ('max_person_height_m', 0.0), 0),
             (7, 0.3, ('min_person_height_m', 0.8), off), (8, 0.3, ('depth_slop_s', 0.01), off)]
    expected = {}
    values = dict(DEFAULTS)
    with RosTestContext('pd_height_probe') as rt:
        col = OutputCollector(rt.node, {out: Detection2DArray}, spin=rt.spin_once)
        pub_i = rt.node.create_publisher(Image, f'{ns}/in/image', QoSProfile(depth=10))
        pub_d = rt.node.create_publisher(depth_type, f'{ns}/in/depth{suffix}',
                                         QoSProfile(depth=10))
        pub_c = rt.node.create_publisher(CameraInfo, f'{ns}/in/info', QoSProfile(depth=10))
        with NodeProcess('sdp_ros/people_detector', args=args, namespace=ns,
                         graph_node=rt.node) as proc:
            assert rt.spin_until(lambda: all(p.get_subscription_count() > 0
                                             for p in (pub_i, pub_d, pub_c)), 20.0)
            pub_c.publish(info)
            rt.spin_once(0.2)
            for k, height, update, offset in steps:
                if update is not None:
                    res = set_parameters(rt, node_path, {update[0]: update[1]})[0]
                    assert res.successful, res.reason
                    values[update[0]] = update[1]
                stamp = 10**9 * k
                header = _header(stamp, cam.frame_id)
                boxes, scores = detect_frame(det_cfg, frame.color_bgr)
                if height is not None and offset and values['depth_slop_s'] < offset / 1e9:
                    # too far from the frame's stamp: unchecked
                    pub_d.publish(_depth_message(kind, depth_for(height),
                                                 _header(stamp + offset, cam.frame_id),
                                                 cam.fx)[0])
                    rt.spin_once(0.2)
                elif height is not None:
                    depth = depth_for(height)
                    pub_d.publish(_depth_message(kind, depth, _header(stamp + offset,
                                                                      cam.frame_id), cam.fx)[0])
                    if kind != 'depth':  # as the node decodes it (disparity, PNG rounding)
                        depth = _decoded(kind, depth, header, cam.fx)
                    rt.spin_once(0.2)
                    boxes, _ = check_heights(make_config(values), boxes, scores, depth, cam.fy)
                expected[stamp] = boxes
                pub_i.publish(image_io.bgr_to_image(frame.color_bgr, header))
                assert col.wait_for(lambda c, s=stamp: any(stamp_of(m) == s
                                                           for m in c.messages(out)), 60.0), \
                    proc.output()
        msgs = {stamp_of(m): m for m in col.messages(out)}
    got = {s: _boxes(msgs[s]) for s in expected}
    for s, want in expected.items():
        np.testing.assert_array_equal(got[s], want, err_msg=str(s))
    n = want_b.shape[0]
    # the check is observed: plausible depth keeps, too short / too tall rejects the tallest,
    # no depth keeps all, each limit at 0 (runtime update) lets its rejects through
    assert got[10**9].shape[0] == n
    assert got[2 * 10**9].shape[0] < n and got[4 * 10**9].shape[0] < n
    assert got[3 * 10**9].shape[0] == n
    assert got[5 * 10**9].shape[0] == n and got[6 * 10**9].shape[0] == n
    # depth 20 ms off: used within depth_slop_s 0.05 (rejects), not within 0.01 (kept)
    assert got[7 * 10**9].shape[0] < n and got[8 * 10**9].shape[0] == n
