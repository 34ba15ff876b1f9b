"""Pass-through node: the benchmark baseline and the smallest example of an RgbdNodeBase.

It subscribes exactly like the algorithm nodes (synchronizer, conversion to arrays) and
republishes the converted colour and depth with the input header, so the difference between an
algorithm node's end-to-end latency and this node's is the cost of the algorithm.

Published topics: ``~/color`` (sensor_msgs/Image bgr8), ``~/depth`` (sensor_msgs/Image 32FC1 m),
each only while someone subscribes to it (building and serializing a 720p image nobody reads
cost about 1 ms of CPU per frame).
"""
from __future__ import annotations

from sensor_msgs.msg import Image

from sdp_ros.messages import image_io
from sdp_ros.nodes.rgbd_base import RgbdFrame, RgbdNodeBase, run_node


class PassthroughNode(RgbdNodeBase):
    """Republish the synchronized, converted RGB-D pair."""

    def __init__(self) -> None:
        super().__init__('passthrough_node')
        self._pub_color = self.output_publisher(Image, '~/color')
        self._pub_depth = self.output_publisher(Image, '~/depth')

    def process(self, frame: RgbdFrame) -> None:
        if self.wanted(self._pub_color):
            self._pub_color.publish(image_io.bgr_to_image(frame.color_bgr, frame.header))
        if self.wanted(self._pub_depth):
            self._pub_depth.publish(image_io.float32_to_image(frame.depth_m, frame.header))


def main(args: list[str] | None = None) -> None:
    run_node(PassthroughNode, args)


if __name__ == '__main__':
    main()
