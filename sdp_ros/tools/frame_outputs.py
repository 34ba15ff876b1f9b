"""The per-frame output every timing tool waits for, one line per node.

Pure module (no rclpy). ``sdp-benchmark``, ``sdp-soak`` and the people-pipeline benchmark
time a node from the input header stamp to the arrival of this output (the first message the
node publishes for a frame, stamped with the frame's header). When a node's outputs change
(message type or topic), this table is the only place the tools need to learn it.
"""
from __future__ import annotations

import importlib
from typing import Any

#: node executable -> (output topic relative to the node, ``~/<topic>``; message type).
FRAME_OUTPUTS: dict[str, tuple[str, str]] = {
    'passthrough_node': ('color', 'sensor_msgs/msg/Image'),
    'sdp_node': ('rois', 'vision_msgs/msg/Detection2DArray'),
    'discovery_node': ('candidates', 'vision_msgs/msg/Detection2DArray'),
    'saliency_node': ('attention', 'vision_msgs/msg/Detection2DArray'),
    'people_detector': ('detections', 'vision_msgs/msg/Detection2DArray'),
}

#: The RGB-D nodes (colour + depth in; the people detector takes an image or crops).
RGBD_NODES: tuple[str, ...] = tuple(n for n in FRAME_OUTPUTS if n != 'people_detector')


def output_topic(node: str, namespace: str = '') -> str:
    """Absolute per-frame output topic of ``node`` (named ``node``) under ``namespace``."""
    return f'{namespace.rstrip("/")}/{node}/{FRAME_OUTPUTS[node][0]}'


def message_class(type_name: str) -> Any:
    """``'pkg/msg/Name'`` -> the rclpy message class (imports ``pkg.msg``)."""
    pkg, sub, name = type_name.split('/')
    return getattr(importlib.import_module(f'{pkg}.{sub}'), name)
