"""saliency_node's ``fg_trust`` parameter, observed at runtime: an in-process node, a runtime
parameter update through the node's own callback, and the published map of a frame whose depth
the trust check rejects (sdp_ros.algorithms.bd_depth.depth_trust)."""
from __future__ import annotations

from collections.abc import Iterator
from contextlib import ExitStack
from typing import Any

import numpy as np
import pytest
from std_msgs.msg import Header

from sdp_ros.algorithms.bd_saliency import BdConfig, compute_saliency
from sdp_ros.messages import image_io
from sdp_ros.nodes import saliency_node as sn
from sdp_ros.nodes.rgbd_base import RgbdFrame

H, W = 120, 160


def untrusted_frame() -> RgbdFrame:
    """A table with a box, whose depth has far, noisy hole fills closer together than the
    opening's disc (no single plateau value): most of the image seems to protrude."""
    rng = np.random.default_rng(3)
    yy = np.mgrid[:H, :W][0]
    depth = (1.0 / (0.4 + 0.004 * yy)).astype(np.float32)
    depth[50:80, 60:95] *= 0.85
    for dy in range(3):  # 3 x 3 px fills every 12 px
        for dx in range(3):
            cell = depth[2 + dy::12, 2 + dx::12]
            cell[...] = 10.0 + rng.uniform(0.0, 0.5, cell.shape)
    img = np.clip(110 + rng.normal(0, 6, (H, W, 3)), 0, 255).astype(np.uint8)
    img[50:80, 60:95] = (60, 90, 170)
    img[5:20, 10:60] = (40, 190, 40)
    header = Header(frame_id='cam')
    return RgbdFrame(header=header, color_bgr=img, depth_m=depth, intrinsics=None,
                     camera_info=None, color_msg=image_io.bgr_to_image(img, header),
                     received_ns=0)


class _Sink:
    def __init__(self) -> None:
        self.msgs: list[Any] = []

    def publish(self, msg: Any) -> None:
        self.msgs.append(msg)


@pytest.fixture
def node() -> Iterator[sn.SaliencyNode]:
    import rclpy
    with ExitStack() as cleanup:  # shut the context down even if the node fails to start
        context = rclpy.Context()
        rclpy.init(context=context)
        cleanup.callback(rclpy.shutdown, context=context)
        n = sn.SaliencyNode(context=context, cli_args=['--ros-args', '-r', '__ns:=/t',
                                                       '-p', 'track_foci:=false'])
        cleanup.callback(n.destroy_node)
        yield n


def _published_map(node: sn.SaliencyNode, frame: RgbdFrame) -> np.ndarray:
    sink = _Sink()
    node._pub_raw = sink  # type: ignore[assignment]
    node.process(frame)
    assert len(sink.msgs) == 1
    return image_io.image_to_array(sink.msgs[0]).astype(np.float32)


def test_fg_trust_runtime_update_changes_the_published_map(node: sn.SaliencyNode) -> None:
    from rclpy.parameter import Parameter

    frame = untrusted_frame()
    colour = compute_saliency(frame.color_bgr, None, BdConfig()).saliency
    assert node.config.model.fg_trust is True  # the default, without a parameter file
    np.testing.assert_allclose(_published_map(node, frame), colour, atol=1e-6)
    res = node.set_parameters([Parameter('fg_trust', Parameter.Type.BOOL, False)])
    assert res[0].successful, res[0].reason
    assert node.config.model.fg_trust is False
    trusting = _published_map(node, frame)
    want = compute_saliency(frame.color_bgr, frame.depth_m, BdConfig(fg_trust=False)).saliency
    np.testing.assert_allclose(trusting, want, atol=1e-6)
    assert np.abs(trusting - colour).max() > 0.1
    bad = node.set_parameters([Parameter('fg_trust', Parameter.Type.STRING, 'yes')])
    assert not bad[0].successful and node.config.model.fg_trust is False
