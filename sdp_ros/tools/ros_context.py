"""A private rclpy context driven from a script, and collecting what a ROS graph publishes.

:class:`RosTestContext` owns one rclpy context, node and single-threaded executor (so a tool
or a test can spin it without touching the global context); :class:`OutputCollector`
subscribes that node to topics and keeps every message with its receive time, for tools that
measure node outputs and for the tests that check them; :func:`wait_for_node` waits for a
node to appear in the graph. rclpy is imported lazily, when a context is entered.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
import threading
import time
from typing import Any


class RosTestContext:
    """A private rclpy context + node + executor for one test (call from the main thread).

    >>> with RosTestContext('probe') as rt:                   # doctest: +SKIP
    ...     rt.spin_until(lambda: done, timeout=5)
    """

    def __init__(self, node_name: str = 'sdp_test_probe') -> None:
        self.node_name = node_name
        self.context: Any = None
        self.node: Any = None
        self.executor: Any = None

    def __enter__(self) -> RosTestContext:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node(self.node_name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def create_node(self, name: str) -> Any:
        """Another node in the same context (not added to the executor)."""
        import rclpy
        return rclpy.create_node(name, context=self.context)

    def spin_once(self, timeout: float = 0.05) -> None:
        self.executor.spin_once(timeout_sec=timeout)

    def spin_until(self, predicate: Callable[[], bool], timeout: float) -> bool:
        """Spin until ``predicate()`` is true (True) or ``timeout`` seconds passed (False)."""
        deadline = time.monotonic() + timeout
        while not predicate():
            if time.monotonic() > deadline:
                return False
            self.executor.spin_once(timeout_sec=0.02)
        return True

    def close(self) -> None:
        if self.context is None:
            return
        try:
            if self.executor is not None:
                self.executor.shutdown(timeout_sec=1.0)
            if self.node is not None:
                self.node.destroy_node()
        finally:
            if self.context.ok():
                self.context.shutdown()
            self.context = None


def wait_for_node(node: Any, name: str, timeout: float = 20.0, namespace: str | None = None,
                  poll: Callable[[], None] | None = None) -> bool:
    """Wait until a node called ``name`` (optionally in ``namespace``) is in the graph."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        for n, ns in node.get_node_names_and_namespaces():
            if n == name and (namespace is None or ns == namespace):
                return True
        if poll is not None:
            poll()
        time.sleep(0.05)
    return False


@dataclass
class Received:
    """One message received by :class:`OutputCollector`."""

    topic: str
    msg: Any
    recv_time: float  # time.monotonic()


class OutputCollector:
    """Subscribe to ``topics`` and keep every message with its receive time.

    Parameters
    ----------
    node : rclpy Node
        Node to create the subscriptions on; it must be spun (``RosTestContext`` does it in
        :meth:`wait_for`, or pass ``spin`` = a callable doing one spin step).
    topics : dict
        Topic name -> rclpy message class.
    qos : QoSProfile or int, optional
        Default: RELIABLE, KEEP_LAST(1000), VOLATILE. A reliable subscription matches only
        reliable publishers; pass ``rclpy.qos.qos_profile_sensor_data`` for best-effort ones.
    """

    def __init__(self, node: Any, topics: dict[str, Any], qos: Any = None,
                 spin: Callable[[], None] | None = None) -> None:
        from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
        if qos is None:
            qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                             reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.VOLATILE)
        self.node = node
        self.received: list[Received] = []
        self.by_topic: dict[str, list[Received]] = {t: [] for t in topics}
        self._lock = threading.Lock()
        self._spin = spin
        self._subs = [node.create_subscription(cls, topic, self._callback(topic), qos)
                      for topic, cls in topics.items()]

    def _callback(self, topic: str) -> Callable[[Any], None]:
        def cb(msg: Any) -> None:
            rec = Received(topic, msg, time.monotonic())
            with self._lock:
                self.received.append(rec)
                self.by_topic[topic].append(rec)
        return cb

    def messages(self, topic: str) -> list[Any]:
        with self._lock:
            return [r.msg for r in self.by_topic[topic]]

    def count(self, topic: str | None = None) -> int:
        with self._lock:
            return len(self.received) if topic is None else len(self.by_topic[topic])

    def wait_for(self, condition: int | dict[str, int] | Callable[[OutputCollector], bool],
                 timeout: float = 10.0, executor: Any = None) -> bool:
        """Spin until ``condition`` holds; True on success, False on timeout.

        ``condition``: total message count, ``{topic: count}``, or ``predicate(collector)``.
        Spins with ``executor.spin_once`` if given, else the ``spin`` callable from the
        constructor, else ``rclpy.spin_once(node)``.
        """
        pred: Callable[[OutputCollector], bool]
        if isinstance(condition, int):
            n = condition
            pred = lambda c: c.count() >= n  # noqa: E731
        elif isinstance(condition, dict):
            want = dict(condition)
            pred = lambda c: all(c.count(t) >= k for t, k in want.items())  # noqa: E731
        else:
            pred = condition
        deadline = time.monotonic() + timeout
        while not pred(self):
            if time.monotonic() > deadline:
                return False
            if executor is not None:
                executor.spin_once(timeout_sec=0.02)
            elif self._spin is not None:
                self._spin()
            else:
                import rclpy
                rclpy.spin_once(self.node, timeout_sec=0.02)
        return True

    def wait_for_publishers(self, timeout: float = 10.0, executor: Any = None) -> bool:
        """Wait until every subscribed topic has at least one publisher."""
        deadline = time.monotonic() + timeout
        while any(s.get_publisher_count() < 1 for s in self._subs):
            if time.monotonic() > deadline:
                return False
            if executor is not None:
                executor.spin_once(timeout_sec=0.02)
            else:
                time.sleep(0.02)
        return True

    def destroy(self) -> None:
        for s in self._subs:
            self.node.destroy_subscription(s)
        self._subs = []
