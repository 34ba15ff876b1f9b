"""Timing probes that ``sdp-benchmark`` runs as node processes: the floor and per-stage times.

``python -m sdp_ros.tools.probes floor OUT.json [--raw] --ros-args ...``
    The **bare subscriber** (node ``bare_subscriber``): subscribes ``color/image`` and
    ``depth/image`` exactly as :class:`sdp_ros.nodes.rgbd_base.RgbdNodeBase` does (sensor-data
    QoS, the executor loop of :func:`~sdp_ros.nodes.rgbd_base.run_node`), and its callbacks
    only note the wall-clock arrival time per header stamp: no synchronizer, no conversion, no
    publish. The latency of a pair (later arrival - stamp) is the physical floor of delivering
    the camera's two messages into an rclpy process. With ``--raw`` the subscriptions take the
    serialized CDR bytes (rclpy ``raw=True``), skipping the deserialization into Python
    messages; the difference is what deserialization costs.
``python -m sdp_ros.tools.probes stages OUT.json MODULE --ros-args ...``
    Runs the node ``MODULE.main()`` (e.g. ``sdp_ros.nodes.passthrough_node``) with the
    callback path of ``RgbdNodeBase`` wrapped to note, per frame stamp, the wall-clock time of
    each stage in :data:`STAGES`; every node (RGB-D or not) also gets ``first_publish`` /
    ``last_publish`` from its publishers (messages carrying the frame's header stamp: when the
    first publish call started, when the last one returned).

OUT.json (written when the node exits on SIGINT / SIGTERM): ``{"probe": ..., "stages":
{"<stamp_ns>": {"<stage>": <time_ns>, ...}}}``. Times are ``time.time_ns()``, the clock the
benchmark's camera stamps with, so ``time - stamp`` is a latency. The bookkeeping costs a
dictionary update per stage (microseconds).
"""
from __future__ import annotations

import argparse
from collections import OrderedDict
from collections.abc import Callable
import importlib
import json
import pathlib
import struct
import sys
import threading
import time
from typing import Any

#: Stages of an RGB-D node: colour / depth callback entered (after rclpy took and deserialized
#: the message), pair formed, worker took the pair, arrays converted, ``process`` returned.
STAGES = ('color', 'depth', 'pair', 'start', 'converted', 'done')
#: Stages noted for any node from its publishers.
PUBLISH_STAGES = ('first_publish', 'last_publish')
#: Topics whose messages are not per-frame outputs.
_NOT_OUTPUTS = ('/diagnostics', '/rosout', '/parameter_events')


class StageRecorder:
    """Thread-safe ``stamp -> {stage: time_ns}`` store keeping the newest ``max_frames``."""

    def __init__(self, max_frames: int = 100_000) -> None:
        self._lock = threading.Lock()
        self._frames: OrderedDict[int, dict[str, int]] = OrderedDict()
        self._max = int(max_frames)

    def mark(self, stamp: int, stage: str, keep_first: bool = True) -> None:
        """Note ``time.time_ns()`` for ``stage`` of frame ``stamp`` (first one kept unless
        ``keep_first`` is false)."""
        now = time.time_ns()
        with self._lock:
            rec = self._frames.get(stamp)
            if rec is None:
                rec = self._frames[stamp] = {}
                if len(self._frames) > self._max:
                    self._frames.popitem(last=False)
            if keep_first:
                rec.setdefault(stage, now)
            else:
                rec[stage] = now

    def snapshot(self) -> dict[int, dict[str, int]]:
        with self._lock:
            return {k: dict(v) for k, v in self._frames.items()}

    def write(self, path: str | pathlib.Path, probe: str) -> None:
        data = {'probe': probe, 'stages': {str(k): v for k, v in self.snapshot().items()}}
        pathlib.Path(path).write_text(json.dumps(data))


def read_stages(path: str | pathlib.Path) -> dict[int, dict[str, int]]:
    """The ``stages`` of a probe's OUT.json as ``{stamp_ns: {stage: time_ns}}``."""
    data = json.loads(pathlib.Path(path).read_text())
    return {int(k): {s: int(t) for s, t in v.items()} for k, v in data['stages'].items()}


def cdr_stamp_ns(serialized: bytes) -> int:
    """Header stamp of a serialized message whose first field is a ``std_msgs/Header``.

    CDR: a 4-byte encapsulation header (byte 1: 0 = big, 1 = little endian), then
    ``stamp.sec`` (int32) and ``stamp.nanosec`` (uint32).
    """
    fmt = '<iI' if serialized[1] & 1 else '>iI'
    sec, nanosec = struct.unpack_from(fmt, serialized, 4)
    return int(sec) * 1_000_000_000 + int(nanosec)


def _stamp(msg: Any) -> int | None:
    header = getattr(msg, 'header', None)
    if header is None:
        return None
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)


# --------------------------------------------------------------------------- floor


def make_bare_subscriber(recorder: StageRecorder, raw: bool = False) -> Callable[[], Any]:
    """Factory of the ``bare_subscriber`` node for :func:`~sdp_ros.nodes.rgbd_base.run_node`."""
    import rclpy
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import Image

    def on(stage: str) -> Callable[[Any], None]:
        if raw:
            return lambda data: recorder.mark(cdr_stamp_ns(data), stage)
        return lambda msg: recorder.mark(_stamp(msg) or 0, stage)

    def factory() -> Any:
        node = rclpy.create_node('bare_subscriber')
        node.create_subscription(Image, 'color/image', on('color'), qos_profile_sensor_data,
                                 raw=raw)
        node.create_subscription(Image, 'depth/image', on('depth'), qos_profile_sensor_data,
                                 raw=raw)
        return node

    return factory


# --------------------------------------------------------------------------- stages


def instrument(recorder: StageRecorder) -> None:
    """Wrap RgbdNodeBase's callback path and rclpy's ``Publisher.publish`` to note stages.

    Call before the node is created (subscriptions bind the methods at construction).
    """
    from rclpy.publisher import Publisher

    from sdp_ros.nodes import rgbd_base
    base = rgbd_base.RgbdNodeBase

    def wrap(cls: Any, name: str, before: Callable[..., None] | None = None,
             after: Callable[..., None] | None = None) -> None:
        orig = cls.__dict__[name]

        def wrapper(self: Any, *args: Any) -> Any:
            if before is not None:
                before(*args)
            out = orig(self, *args)
            if after is not None:
                after(out, *args)
            return out
        wrapper.__wrapped__ = orig  # type: ignore[attr-defined]
        setattr(cls, name, wrapper)

    def mark(stage: str, stamp: int | None) -> None:
        if stamp is not None:
            recorder.mark(stamp, stage)

    wrap(base, '_on_color', before=lambda msg: mark('color', _stamp(msg)))
    wrap(base, '_on_depth', before=lambda msg: mark('depth', _stamp(msg)))
    wrap(base, '_on_pair', before=lambda items: mark('pair', _stamp(items[0])))
    wrap(base, '_convert', before=lambda c, d, r: mark('start', _stamp(c)),
         after=lambda out, c, d, r: mark('converted', _stamp(c)))

    def subclasses(cls: Any) -> list[Any]:
        out = []
        for sub in cls.__subclasses__():
            out += [sub] + subclasses(sub)
        return out
    for cls in subclasses(base):
        if 'process' in cls.__dict__ and not hasattr(cls.__dict__['process'], '__wrapped__'):
            wrap(cls, 'process', after=lambda out, frame: mark('done', _stamp(frame)))

    orig_publish = Publisher.publish

    def publish(self: Any, msg: Any) -> None:
        stamp = None if self.topic_name in _NOT_OUTPUTS else _stamp(msg)
        if stamp is not None:
            recorder.mark(stamp, 'first_publish')  # when the publish call starts
        orig_publish(self, msg)
        if stamp is not None:
            recorder.mark(stamp, 'last_publish', keep_first=False)  # ... and when it returned
    Publisher.publish = publish  # type: ignore[method-assign]


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    ros_tail: list[str] = []
    if '--ros-args' in argv:
        i = argv.index('--ros-args')
        argv, ros_tail = argv[:i], argv[i:]
    parser = argparse.ArgumentParser(prog='python -m sdp_ros.tools.probes',
                                     description=__doc__.split('\n')[0])
    sub = parser.add_subparsers(dest='probe', required=True)
    floor = sub.add_parser('floor', help='bare subscriber (no conversion, no publish)')
    floor.add_argument('out', type=pathlib.Path)
    floor.add_argument('--raw', action='store_true', help='serialized messages (no deserialize)')
    stages = sub.add_parser('stages', help='a node with its stages noted')
    stages.add_argument('out', type=pathlib.Path)
    stages.add_argument('module', help='node module with main(), e.g. sdp_ros.nodes.sdp_node')
    args = parser.parse_args(argv)
    recorder = StageRecorder()
    from sdp_ros.nodes.rgbd_base import run_node
    if args.probe == 'floor':
        name = 'bare_subscriber_raw' if args.raw else 'bare_subscriber'
    else:
        name = args.module
    try:
        if args.probe == 'floor':
            run_node(make_bare_subscriber(recorder, raw=args.raw), [sys.argv[0], *ros_tail])
        else:
            module = importlib.import_module(args.module)
            instrument(recorder)
            sys.argv = [args.module, *ros_tail]
            module.main()
    finally:
        recorder.write(args.out, name)
    return 0


if __name__ == '__main__':
    sys.exit(main())
