"""Live: an RGB-D node whose first image comes before the first CameraInfo of a stream that has
one waits for it (bounded, rgbd_base.CAMERA_INFO_WAIT_S) instead of using fallback intrinsics;
without a CameraInfo publisher it does not wait (discovery_node, the node that falls back)."""
from __future__ import annotations

import time

import pytest
from support.live_node import LiveNode, camera_info

pytest.importorskip('rclpy')


def _matched(ln: LiveNode, pubs: list, timeout: float = 30.0) -> None:
    deadline = time.monotonic() + timeout
    while not all(p.get_subscription_count() > 0 for p in pubs):
        assert time.monotonic() < deadline, ln.log()[-2000:]
        ln.rt.spin_once(0.05)
    ln.rt.spin_until(lambda: False, timeout=0.5)


@pytest.mark.ros
@pytest.mark.timeout(180)
@pytest.mark.parametrize('with_info', [True, False])
def test_discovery_node_waits_for_the_first_camera_info(ros_context, with_info: bool) -> None:
    ln = LiveNode(ros_context, 'discovery_node', f'/ciw_{int(with_info)}')
    if not with_info:
        ros_context.node.destroy_publisher(ln.pub_info)
    ln.start()
    try:
        _matched(ln, [ln.pub_color, ln.pub_depth] + ([ln.pub_info] if with_info else []))
        s = ln.good_pair()  # image first, its CameraInfo 0.4 s later
        if with_info:
            ros_context.spin_until(lambda: False, timeout=0.4)
            ln.pub_info.publish(camera_info(s))
        ln.wait_output(s)
        counters = ln.fresh_counters()
        assert counters.get('intrinsics_fallback', 0) == (0 if with_info else 1), counters
        assert ('no CameraInfo' in ln.log()) is not with_info
    finally:
        ln.stop()
