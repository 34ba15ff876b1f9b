"""Header stamps as integer nanoseconds: the one key by which messages of a frame are paired.

Synchronizers and reassemblers match messages by identical stamps; integer nanoseconds compare
exactly where float seconds would not. Message types only, no rclpy.
"""
from __future__ import annotations

from std_msgs.msg import Header

__all__ = ['stamp_ns']


def stamp_ns(header: Header) -> int:
    """Header stamp in integer nanoseconds."""
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)
