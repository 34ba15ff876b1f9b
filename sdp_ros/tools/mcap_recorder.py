"""MCAP recording of ``sdp-process``: any ROS 2 message type, as received, into one file.

The node's outputs are recorded without knowing their types in advance, so :class:`McapRecorder`
writes CDR bytes under the ROS 2 MCAP profile with zstd chunks, each channel's schema the type's
full ``ros2msg`` definition (what Foxglove, the mcap ROS 2 decoder and rosbags decode from) and
its metadata the publisher's offered QoS in rosbag2's YAML (:func:`qos_yaml`), so rosbags
(``Reader('out.mcap')``) and the mcap library read it back. Thread-safe: the executor's
callbacks write while the main thread registers channels.
"""
from __future__ import annotations

from collections import Counter
from pathlib import Path
import threading
from typing import Any

from sdp_ros.data import bag_messages

__all__ = ['McapRecorder', 'qos_yaml']


def qos_yaml(qos: Any) -> str:
    """rosbag2 (metadata v9) YAML of one offered QoS profile (an rclpy QoSProfile)."""
    import yaml

    def dur(d: Any) -> dict[str, int]:
        ns = int(d.nanoseconds)
        return {'sec': ns // 1_000_000_000, 'nsec': ns % 1_000_000_000}

    def name(policy: Any) -> str:
        return str(policy.name).lower()

    profile = {
        'history': name(qos.history), 'depth': int(qos.depth),
        'reliability': name(qos.reliability), 'durability': name(qos.durability),
        'deadline': dur(qos.deadline), 'lifespan': dur(qos.lifespan),
        'liveliness': name(qos.liveliness),
        'liveliness_lease_duration': dur(qos.liveliness_lease_duration),
        'avoid_ros_namespace_conventions': bool(qos.avoid_ros_namespace_conventions),
    }
    return str(yaml.safe_dump([profile], sort_keys=True))


class McapRecorder:
    """Write CDR messages of any ROS 2 type into an MCAP file (ROS 2 profile, zstd)."""

    def __init__(self, path: Path) -> None:
        from mcap.writer import CompressionType, Writer
        self.path = path
        path.parent.mkdir(parents=True, exist_ok=True)
        self._file = path.open('wb')
        self._writer = Writer(self._file, compression=CompressionType.ZSTD)
        self._writer.start(profile='ros2', library='sdp_ros sdp-process')
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._seq: Counter[str] = Counter()
        self.counts: Counter[str] = Counter()
        self._lock = threading.Lock()

    def add_channel(self, topic: str, msgtype: str, offered_qos: str = '') -> None:
        with self._lock:
            if topic in self._channels:
                return
            if msgtype not in self._schemas:
                text = bag_messages.message_definition(msgtype)
                self._schemas[msgtype] = self._writer.register_schema(
                    name=msgtype, encoding='ros2msg', data=text.encode('utf-8'))
            self._channels[topic] = self._writer.register_channel(
                topic=topic, message_encoding='cdr', schema_id=self._schemas[msgtype],
                metadata={'offered_qos_profiles': offered_qos})

    def write(self, topic: str, log_time: int, data: bytes) -> None:
        with self._lock:
            self._writer.add_message(self._channels[topic], log_time=log_time, data=data,
                                     publish_time=log_time, sequence=self._seq[topic])
            self._seq[topic] += 1
            self.counts[topic] += 1

    def close(self) -> None:
        with self._lock:
            if self._file.closed:
                return
            self._writer.finish()
            self._file.close()
