"""Replay each bundled bag into a live pass-through node process and check its outputs."""
from __future__ import annotations

import numpy as np
import pytest
from sensor_msgs.msg import Image
from support.harness import NodeDiagnostics, stamp_of

from sdp_ros.data import bags, ground_truth
from sdp_ros.messages import image_io, topics
from sdp_ros.tools.node_process import NodeProcess
from sdp_ros.tools.replay import replay_bag
from sdp_ros.tools.ros_context import OutputCollector, RosTestContext

BAGS = ['zed_corridor', 'zed_outdoor', 'bumblebee_desk']


@pytest.mark.ros
@pytest.mark.timeout(120)
@pytest.mark.parametrize('name', BAGS)
def test_passthrough_replays_bag(ros_env, bag_dir, name: str) -> None:
    bag = bag_dir(name)
    gt = ground_truth.read_ground_truth(bag)
    truth = {f.stamp_ns: f for f in bags.iter_frames(bag)}
    ns = f'/pt_{name}'
    args = topics.camera_ros_args(gt.style) + ['-r', f'__ns:={ns}',
                                               '-p', 'diagnostics_period_s:=0.2']
    with RosTestContext('pt_probe') as rt:
        out_color, out_depth = f'{ns}/passthrough_node/color', f'{ns}/passthrough_node/depth'
        collector = OutputCollector(rt.node, {out_color: Image, out_depth: Image},
                                    spin=rt.spin_once)
        diag = NodeDiagnostics(rt, f'{ns}/passthrough_node')
        last = max(truth)
        with NodeProcess('sdp_ros/passthrough_node', args=args, namespace=ns,
                         graph_node=rt.node) as proc:
            stats = replay_bag(rt.node, bag, rate=0.5,
                               topics=list(topics.STYLE_TOPICS[gt.style].values()))
            assert stats.subscribers_ready
            # the last frame is never replaced in the one-slot mailbox: it always comes out
            collector.wait_for(lambda c: any(stamp_of(m) == last
                                             for m in c.messages(out_depth)), timeout=20.0)
            counters = diag.wait_accounted(len(truth))
            rt.spin_until(lambda: False, timeout=0.3)
            log = proc.output()
        colors = collector.messages(out_color)
        depths = collector.messages(out_depth)
    # The pass-through subscribes best-effort and processes the newest pair (drops stale
    # ones), so on a loaded 2-core box frames may be dropped -- counted: every frame that
    # reached it was processed or dropped (diag.wait_accounted); each processed frame comes
    # out once, exact.
    assert len(colors) == len(depths) == counters['processed'], (counters, log[-3000:])
    assert last in {stamp_of(m) for m in colors}
    assert len({(m.header.stamp.sec, m.header.stamp.nanosec) for m in colors}) == len(colors)
    for msg in colors:
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        assert stamp in truth
        assert msg.header.frame_id == gt.camera.frame_id
        frame = truth[stamp]
        np.testing.assert_array_equal(image_io.image_to_bgr(msg), frame.color_bgr)
    for msg in depths:
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        got = image_io.image_to_depth_m(msg)
        want = truth[stamp].depth_m
        assert got.shape == want.shape
        np.testing.assert_array_equal(np.isnan(got), np.isnan(want))
        ok = ~np.isnan(want)
        np.testing.assert_allclose(got[ok], want[ok], rtol=1e-5)
