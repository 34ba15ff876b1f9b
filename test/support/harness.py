"""Helpers for tests of live nodes: services, parameters, replays, input taps, accounting.

Built on the shipped :mod:`sdp_ros.tools.ros_context` (private rclpy context, output
collection) and :mod:`sdp_ros.tools.node_process`; what is here only tests need: calling a
node's services and parameters, replaying a bag into a node, keeping the inputs a node
received (:class:`InputTap`), and checking from a node's ``/diagnostics`` counters that every
frame that reached it was processed or dropped under a named reason (:class:`NodeDiagnostics`).
"""
from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
import time
from typing import Any

import numpy as np
import pytest

from sdp_ros.tools.ros_context import OutputCollector, RosTestContext


def stamp_of(msg: Any) -> int:
    """``msg.header.stamp`` in integer nanoseconds."""
    return int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)


def call_service(rt: RosTestContext, srv_type: Any, name: str, request: Any,
                 timeout: float = 10.0) -> Any:
    """Call service ``name`` from ``rt``'s node and return the response (asserts it comes)."""
    cli = rt.node.create_client(srv_type, name)
    try:
        assert cli.wait_for_service(timeout_sec=timeout), f'service {name} not available'
        fut = cli.call_async(request)
        assert rt.spin_until(fut.done, timeout=timeout), f'no response from {name}'
        return fut.result()
    finally:
        rt.node.destroy_client(cli)


def set_parameters(rt: RosTestContext, node_fqn: str, values: dict[str, Any],
                   timeout: float = 10.0) -> list[Any]:
    """Set ``values`` on the running node ``node_fqn`` (one SetParameters call).

    Returns the rcl_interfaces/SetParametersResult of each parameter, in ``values`` order.
    """
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter
    req = SetParameters.Request(
        parameters=[Parameter(k, value=v).to_parameter_msg() for k, v in values.items()])
    return list(call_service(rt, SetParameters, f'{node_fqn}/set_parameters', req,
                             timeout).results)


def get_parameters(rt: RosTestContext, node_fqn: str, names: list[str],
                   timeout: float = 10.0) -> list[Any]:
    """Current values (as Python objects) of parameters ``names`` of the node ``node_fqn``."""
    from rcl_interfaces.srv import GetParameters
    from rclpy.parameter import parameter_value_to_python
    res = call_service(rt, GetParameters, f'{node_fqn}/get_parameters',
                       GetParameters.Request(names=list(names)), timeout)
    return [parameter_value_to_python(v) for v in res.values]


def replay_into_node(rt: RosTestContext, bag: str | Path, outputs: dict[str, Any],
                     in_topics: dict[str, str], rate: float = 1.0,
                     settle_s: float = 0.5) -> tuple[OutputCollector, int]:
    """Subscribe the node's ``outputs`` ({topic: type}), replay ``bag``'s ``in_topics``.

    Waits for the node's publishers (and ``settle_s`` for its graph to see the subscriptions)
    before replaying at ``rate``; asserts the replay found subscribers. Returns the collector
    (still collecting; wait on it for the outputs) and the number of colour frames published.
    """
    from sdp_ros.tools.replay import replay_bag
    col = OutputCollector(rt.node, outputs, spin=rt.spin_once)
    assert col.wait_for_publishers(timeout=10.0, executor=rt.executor)
    time.sleep(settle_s)  # let the node's graph see the (new) subscriptions
    stats = replay_bag(rt.node, bag, rate=rate, topics=list(in_topics.values()))
    assert stats.subscribers_ready
    return col, int(stats.published[in_topics['color/image']])


class InputTap:
    """Subscriptions beside a node's to the colour and depth (or disparity) inputs of a
    ``style`` camera: what the node received, decoded as the node decodes it, by stamp (to run
    the core on the same input), and re-sent with later stamps (to observe a runtime parameter
    change on frames the node has seen before: its synchronizer refuses older stamps)."""

    def __init__(self, rt: RosTestContext, style: str) -> None:
        from sensor_msgs.msg import Image
        from stereo_msgs.msg import DisparityImage

        from sdp_ros.messages import topics
        self.rt = rt
        in_topics = topics.STYLE_TOPICS[style]
        self.color_topic = in_topics['color/image']
        self.disparity = 'depth/image' not in in_topics
        self.topic = in_topics['disparity'] if self.disparity else in_topics['depth/image']
        self.depth_type = DisparityImage if self.disparity else Image
        self.collector = OutputCollector(
            rt.node, {self.color_topic: Image, self.topic: self.depth_type}, spin=rt.spin_once)
        self._pubs: tuple[Any, Any] | None = None

    def wait_node_subscribed(self, timeout: float = 10.0) -> bool:
        """Wait until the node subscribes both inputs (this tap must not stand in for it)."""
        node = self.rt.node
        return self.rt.spin_until(lambda: node.count_subscribers(self.color_topic) >= 2
                                  and node.count_subscribers(self.topic) >= 2, timeout)

    def wait(self, n: int, timeout: float = 5.0) -> bool:
        """Wait until ``n`` frames (both inputs) were received here."""
        return self.collector.wait_for({self.color_topic: n, self.topic: n}, timeout=timeout)

    def depth_by_stamp(self) -> dict[int, np.ndarray]:
        """``{stamp: depth (m, NaN invalid)}`` of the depth messages received so far."""
        from sdp_ros.messages import image_io
        conv = image_io.disparity_to_depth_m if self.disparity else image_io.image_to_depth_m
        return {stamp_of(m): conv(m) for m in self.collector.messages(self.topic)}

    def color_by_stamp(self) -> dict[int, np.ndarray]:
        """``{stamp: BGR image}`` of the colour messages received so far."""
        from sdp_ros.messages import image_io
        return {stamp_of(m): image_io.image_to_bgr(m)
                for m in self.collector.messages(self.color_topic)}

    def resend(self, stamp: int, new_stamp: int, timeout: float = 5.0) -> None:
        """Publish the received frame ``stamp`` again (both inputs), stamped ``new_stamp``;
        returns once this tap has received the copies too (so the ``*_by_stamp`` maps have
        them)."""
        import copy
        sec, nsec = divmod(int(new_stamp), 1_000_000_000)
        msgs = []
        for topic in (self.color_topic, self.topic):
            msg = copy.deepcopy(next(m for m in self.collector.messages(topic)
                                     if stamp_of(m) == stamp))
            for h in [msg.header] + ([msg.image.header] if hasattr(msg, 'image') else []):
                h.stamp.sec, h.stamp.nanosec = sec, nsec
            msgs.append(msg)
        self.publish(msgs[0], msgs[1], timeout)

    def publish(self, color: Any, depth: Any, timeout: float = 5.0) -> None:
        """Publish a colour and a depth (or disparity) message of one stamp to the node's
        inputs; returns once this tap has received both."""
        from rclpy.qos import QoSProfile
        if self._pubs is None:
            from sensor_msgs.msg import Image
            node, qos = self.rt.node, QoSProfile(depth=5)  # reliable: matches every reader
            pubs = (node.create_publisher(Image, self.color_topic, qos),
                    node.create_publisher(self.depth_type, self.topic, qos))
            self.rt.spin_until(lambda: all(p.get_subscription_count() >= 2 for p in pubs),
                               timeout=10.0)
            self.rt.spin_until(lambda: False, timeout=0.5)  # the node's side of the match
            self._pubs = pubs
        stamp = stamp_of(color)
        self._pubs[0].publish(color)
        self._pubs[1].publish(depth)
        assert self.collector.wait_for(
            lambda c: all(any(stamp_of(m) == stamp for m in c.messages(t))
                          for t in (self.color_topic, self.topic)), timeout=timeout)

    def destroy(self) -> None:
        """Stop listening (keeps what was received)."""
        self.collector.destroy()


def stats_from_log(log: str, node_name: str) -> dict[str, int]:
    """The last ``<node_name> stats: key=value ...`` line a node logged on shutdown."""
    import re
    m = re.findall(rf'{re.escape(node_name)} stats: (.*)', log)
    assert m, log[-3000:]
    return {k: int(v) for k, v in (kv.split('=') for kv in m[-1].split())}


# --------------------------------------------------------------------------- frame accounting

#: Frames best-effort DDS may lose per input stream before a node on a loaded machine. They never
#: reach the node, so it cannot count them; everything that does reach it is counted.
MAX_DDS_LOST = 1
#: An RGB-D node's counters (:class:`sdp_ros.nodes.rgbd_base.RgbdNodeBase`) for a synchronized
#: pair that was not processed: replaced in the one-slot mailbox by a newer pair, refused while
#: converting, or failed in ``process()``.
PAIR_DROPS = ('dropped_stale', 'dropped_frame_id_mismatch', 'dropped_bad_input',
              'dropped_size_mismatch', 'dropped_processing_error')


def pairs_handled(counters: dict[str, int]) -> int:
    """``processed`` + every :data:`PAIR_DROPS` counter: the pairs the node is done with."""
    return counters.get('processed', 0) + sum(counters.get(k, 0) for k in PAIR_DROPS)


def accounting_problems(counters: dict[str, int], sent: int,
                        max_lost: int = MAX_DDS_LOST) -> list[str]:
    """What is wrong with an RGB-D node's counters after ``sent`` colour + depth frames.

    Exact for what reached the node: every frame received on both inputs is paired (a bag
    replay sends both streams of every frame), and every pair is processed or dropped under
    one of :data:`PAIR_DROPS` -- ``processed + dropped_stale (+ the other drops) == pairs``.
    Best-effort DDS may lose up to ``max_lost`` frames per input before the node (outside the
    node); those can only remove pairs. Empty list: all accounted for.
    """
    problems = []
    got = (counters.get('received_color', 0), counters.get('received_depth', 0))
    lost = [sent - g for g in got]
    if not all(0 <= n <= max_lost for n in lost):
        problems.append(f'received colour/depth {got} of {sent} sent (at most {max_lost} lost)')
    pairs = counters.get('pairs', 0)
    if not sent - sum(lost) <= pairs <= sent - max(lost):
        problems.append(f'{pairs} pairs from {got} received frames')
    if pairs_handled(counters) != pairs:
        problems.append(f'processed + drops = {pairs_handled(counters)} != {pairs} pairs')
    return problems


#: Node arguments for a /diagnostics status every 0.25 s (the default is 1 s):
#: :meth:`NodeDiagnostics.wait_accounted` waits for two statuses made after it is called.
FAST_DIAGNOSTICS = ['-p', 'diagnostics_period_s:=0.25']


class NodeDiagnostics:
    """The ``/diagnostics`` statuses of one node (``hardware_id`` = its fully qualified name).

    Subscribes on ``rt``'s node when created; keep it for the whole test (several node
    processes of the same name: call :meth:`new_process` between them).
    """

    def __init__(self, rt: RosTestContext, node_fqn: str) -> None:
        from diagnostic_msgs.msg import DiagnosticArray
        self.rt = rt
        self.node_fqn = node_fqn
        self.collector = OutputCollector(rt.node, {'/diagnostics': DiagnosticArray},
                                         spin=rt.spin_once)
        self._mark = 0

    def new_process(self) -> None:
        """Forget the statuses of a previous node process (same node name)."""
        self._mark = self.collector.count()

    def statuses(self, since: float | None = None) -> list[tuple[float, dict[str, str]]]:
        """``(stamp, {key: value})`` of this process's statuses, oldest first; ``stamp`` is
        the header stamp (the node's wall clock when it made the status, s). ``since``: only
        those made at or after this ``time.time()``."""
        out = []
        for rec in self.collector.by_topic['/diagnostics'][self._mark:]:
            made = rec.msg.header.stamp.sec + rec.msg.header.stamp.nanosec * 1e-9
            if since is not None and made < since:
                continue
            for st in rec.msg.status:
                if st.hardware_id == self.node_fqn:
                    out.append((made, {kv.key: kv.value for kv in st.values}))
        return out

    def counters(self, back: int = 1, since: float | None = None) -> dict[str, int]:
        """The integer values of the newest status (``back=2``: the one before; {} if none)."""
        st = self.statuses(since)
        if len(st) < back:
            return {}
        return {k: int(v) for k, v in st[-back][1].items() if v.lstrip('-').isdigit()}

    def wait_accounted(self, sent: int, timeout: float = 15.0,
                       max_lost: int = MAX_DDS_LOST) -> dict[str, int]:
        """Wait until the counters account for ``sent`` frames (:func:`accounting_problems`,
        asserted), in two consecutive statuses the node made after this call (a status made
        earlier, or delivered late by a starved executor, may predate the last frame), then
        return them. Call it once the outputs of the last frame have arrived."""
        keys = ('received_color', 'received_depth', 'pairs', 'processed', *PAIR_DROPS)
        t0 = time.time()

        def settled(_: Any) -> bool:
            c, before = self.counters(since=t0), self.counters(2, since=t0)
            return bool(before) and not accounting_problems(c, sent, max_lost) and \
                all(c.get(k, 0) == before.get(k, 0) for k in keys)
        self.collector.wait_for(settled, timeout=timeout)
        c = self.counters(since=t0)
        problems = accounting_problems(c, sent, max_lost)
        assert not problems, (problems, sent, c)
        return c

    def destroy(self) -> None:
        self.collector.destroy()


def on_shared_run(group: str, timeout_s: float) -> Callable[[Any], Any]:
    """Marks for the tests that share one long module-scoped live run (fixture).

    ``ros``, ``timeout(timeout_s)`` (the first test to use the fixture pays for the run) and
    ``xdist_group(group)``: with pytest-xdist and ``--dist loadgroup`` (``pytest.ini``) all of
    them go to one worker, so the run happens once.
    """
    def mark(test: Any) -> Any:
        for m in (pytest.mark.ros, pytest.mark.timeout(timeout_s),
                  pytest.mark.xdist_group(group)):
            test = m(test)
        return test
    return mark
