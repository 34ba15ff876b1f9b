"""Topic layouts of sdp_ros bags: which topic carries what, per camera style and transport.

Each sensor style (``zed``, ``bumblebee``, ``realsense``, ``kinect``) is recorded on the topics
its ROS 2 driver publishes, so a bag replays into a node with the driver's remappings
(:mod:`sdp_ros.messages.topics`). A layout maps bag keys (``color``, ``color_info``,
``depth``, ``depth_info``, ``disparity``, ``instance_mask``, ``salient_mask``) to topics; the
writer, the reader, the generators and ``sdp-process`` share these tables, and
:func:`detect_layout` recognises a bag's style from its topics, raw or on image_transport's
``compressed`` / ``compressedDepth`` transports. Pure module (no rclpy).
"""
from __future__ import annotations

from sdp_ros.data.bag_messages import BagError
from sdp_ros.messages import topics

__all__ = [
    'BUMBLEBEE_FRAME_ID', 'BUMBLEBEE_TOPICS', 'GT_INSTANCE_TOPIC', 'GT_SALIENT_TOPIC',
    'KINECT_FRAME_ID', 'KINECT_TOPICS', 'REALSENSE_FRAME_ID', 'REALSENSE_TOPICS',
    'STYLE_TOPICS', 'ZED_FRAME_ID', 'ZED_TOPICS', 'compressed_topics', 'detect_layout',
]

#: Ground-truth masks: ``mono16`` instance ids (0 = background) and ``mono8`` salient mask
#: (255 = salient), each with the header of the colour frame it annotates.
GT_INSTANCE_TOPIC = '/ground_truth/instance_mask'
GT_SALIENT_TOPIC = '/ground_truth/salient_mask'

ZED_FRAME_ID = 'zed_left_camera_frame_optical'
ZED_TOPICS: dict[str, str] = {
    'color': '/zed/zed_node/rgb/color/rect/image',
    'color_info': '/zed/zed_node/rgb/color/rect/camera_info',
    'depth': '/zed/zed_node/depth/depth_registered',
    'depth_info': '/zed/zed_node/depth/camera_info',
    'instance_mask': GT_INSTANCE_TOPIC,
}
BUMBLEBEE_FRAME_ID = 'camera_left_optical_frame'
BUMBLEBEE_TOPICS: dict[str, str] = {
    'color': '/camera/left/image_rect_color',
    'color_info': '/camera/left/camera_info',
    'disparity': '/camera/disparity',
    'instance_mask': GT_INSTANCE_TOPIC,
    'salient_mask': GT_SALIENT_TOPIC,
}


def _from_node_names(names: dict[str, str], depth_info: str) -> dict[str, str]:
    """Bag keys of a camera layout from its node-relative remap table (messages.topics)."""
    return {'color': names['color/image'], 'color_info': names['color/camera_info'],
            'depth': names['depth/image'], 'depth_info': depth_info,
            'instance_mask': GT_INSTANCE_TOPIC, 'salient_mask': GT_SALIENT_TOPIC}


REALSENSE_FRAME_ID = 'camera_color_optical_frame'
REALSENSE_TOPICS = _from_node_names(topics.REALSENSE_TOPICS,
                                    '/camera/camera/aligned_depth_to_color/camera_info')
KINECT_FRAME_ID = 'camera_rgb_optical_frame'
KINECT_TOPICS = _from_node_names(topics.KINECT_TOPICS, '/camera/depth_registered/camera_info')
#: Topic layout (bag keys -> topics, raw transports) of each sensor style.
STYLE_TOPICS: dict[str, dict[str, str]] = {
    'zed': ZED_TOPICS, 'bumblebee': BUMBLEBEE_TOPICS, 'realsense': REALSENSE_TOPICS,
    'kinect': KINECT_TOPICS,
}


def compressed_topics(layout: dict[str, str]) -> dict[str, str]:
    """The layout with colour on ``<color>/compressed`` and depth on
    ``<depth>/compressedDepth`` (image_transport's names)."""
    out = dict(layout)
    out['color'] = topics.transport_topic(layout['color'], 'compressed')
    for key in ('instance_mask', 'salient_mask'):  # ground truth: lossless PNG
        if key in layout:
            out[key] = topics.transport_topic(layout[key], 'compressed')
    if 'depth' in layout:
        out['depth'] = topics.transport_topic(layout['depth'], 'compressedDepth')
    return out


def detect_layout(bag_topics: dict[str, str]) -> tuple[str, dict[str, str]]:
    """``(style, {key: topic})`` of a bag with one of the known camera layouts.

    ``bag_topics`` is topic -> msgtype (:attr:`BagInfo.topics`). Colour and depth may be on
    their raw topics or on image_transport's ``/compressed`` / ``/compressedDepth`` ones.
    Raises :class:`BagError` when no known colour topic is found.
    """
    for style, layout in STYLE_TOPICS.items():
        for candidate in (layout, compressed_topics(layout)):
            if candidate['color'] in bag_topics:
                found = {k: v for k, v in candidate.items() if v in bag_topics}
                # colour and depth transports are independent: take what the bag has
                for key in ('depth',):
                    if key in layout and key not in found:
                        for t in (layout[key], compressed_topics(layout)[key]):
                            if t in bag_topics:
                                found[key] = t
                return style, found
    raise BagError(f'no known colour topic in bag (topics: {sorted(bag_topics)})')
