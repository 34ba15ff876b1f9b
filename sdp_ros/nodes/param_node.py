"""Base of every sdp_ros node: ParamSpec parameters, validated updates, drops, diagnostics.

:class:`ParamNode` declares its parameters from :attr:`ParamNode.COMMON` + :attr:`ParamNode.PARAMS`
(lists of :class:`ParamSpec`, with descriptors and ranges), checks them at start-up and on every
runtime update (a :meth:`ParamNode.make_config` ``ValueError`` rejects the update with its message
as the reason), counts drops by reason in :attr:`ParamNode.stats` with throttled warnings,
publishes a ``/diagnostics`` status every ``diagnostics_period_s`` over a sliding window of
``diagnostics_window_s`` (:class:`SlidingWindow`: a drop makes the status WARN for one window,
not forever; latency percentiles of the samples in the window), logs its resolved input and
output topics at start-up (:meth:`ParamNode.log_topics`) and its statistics on shutdown.

:class:`sdp_ros.nodes.rgbd_base.RgbdNodeBase` (the RGB-D nodes) and
:class:`sdp_ros.nodes.people_detector.PeopleDetectorNode` (colour or crops only) build on it.
"""
from __future__ import annotations

from collections import Counter, deque
from collections.abc import Sequence
import re
import time
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
import numpy as np
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
    SetParametersResult,
)
from rclpy.node import Node

from sdp_ros.algorithms.params import ParamSpec
from sdp_ros.messages.sync import ThrottledWarner

__all__ = ['DIAGNOSTICS_PARAMS', 'ParamNode', 'ParamSpec', 'SlidingWindow', 'descriptor',
           'window_stats']

#: Numbers in a drop message; removing them gives the message's kind (throttling key).
_NUMBERS = re.compile(r'[0-9]+')
#: At most this many drop-message kinds are throttled separately (bounded memory).
MAX_DROP_KINDS = 64

_PTYPE = {
    bool: ParameterType.PARAMETER_BOOL,
    int: ParameterType.PARAMETER_INTEGER,
    float: ParameterType.PARAMETER_DOUBLE,
    str: ParameterType.PARAMETER_STRING,
}


def descriptor(spec: ParamSpec) -> ParameterDescriptor:
    """The rcl_interfaces ``ParameterDescriptor`` of ``spec`` (type, description, range,
    choices as ``additional_constraints``, read-only)."""
    ptype = _PTYPE[type(spec.default)]
    d = ParameterDescriptor(
        name=spec.name, type=ptype, description=spec.description, read_only=spec.read_only)
    if spec.choices:
        d.additional_constraints = 'one of: ' + ', '.join(spec.choices)
    if ptype == ParameterType.PARAMETER_INTEGER and spec.min is not None:
        d.integer_range = [IntegerRange(from_value=int(spec.min), to_value=int(spec.max), step=1)]
    elif ptype == ParameterType.PARAMETER_DOUBLE and spec.min is not None:
        d.floating_point_range = [
            FloatingPointRange(from_value=float(spec.min), to_value=float(spec.max), step=0.0)]
    return d


#: Parameters every node has.
DIAGNOSTICS_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec('diagnostics_period_s', 1.0, 'period of the /diagnostics status, s', 0.1, 60.0,
              read_only=True),
    ParamSpec('diagnostics_window_s', 10.0, 'the /diagnostics status reports the drops, rates '
              'and latency percentiles of the last this many seconds (a counted drop makes it '
              'WARN for this long), s', 0.1, 3600.0),
)

#: Topics every node has, left out of the start-up topic log.
_HOUSEKEEPING_TOPICS = ('/diagnostics', '/parameter_events', '/rosout')


class SlidingWindow:
    """Time-stamped samples of the last ``window_s`` seconds (at most ``max_samples``).

    Thread-safe enough for one writer and one reader (deque appends / pops are atomic).
    """

    def __init__(self, window_s: float, max_samples: int = 1000) -> None:
        self.window_s = float(window_s)
        self._samples: deque[tuple[float, float]] = deque(maxlen=max_samples)

    def add(self, value: float, now: float | None = None) -> None:
        self._samples.append((time.monotonic() if now is None else now, float(value)))

    def samples(self, now: float | None = None) -> list[tuple[float, float]]:
        """``(time, value)`` of the samples not older than ``now - window_s``, oldest first."""
        cutoff = (time.monotonic() if now is None else now) - self.window_s
        while self._samples and self._samples[0][0] < cutoff:
            self._samples.popleft()
        return [(t, v) for t, v in list(self._samples) if t >= cutoff]

    def values(self, now: float | None = None) -> np.ndarray:
        """The sample values of the window, oldest first."""
        return np.array([v for _, v in self.samples(now)], dtype=np.float64)

    def percentiles(self, qs: Sequence[float], now: float | None = None) -> list[float]:
        """Percentiles ``qs`` (0..100) of the window, linear interpolation; NaN if empty.

        One sorted sample set and one rule for every q, so they are ordered (median <= p90).
        """
        v = self.values(now)
        if v.size == 0:
            return [float('nan')] * len(qs)
        return [float(p) for p in np.percentile(v, list(qs))]


def window_stats(window: SlidingWindow, prefix: str, now: float | None = None
                 ) -> dict[str, str]:
    """``{prefix}_median_ms``, ``{prefix}_p90_ms`` and ``{prefix}_samples`` of a window."""
    median, p90 = window.percentiles((50.0, 90.0), now)
    return {f'{prefix}_median_ms': f'{median:.2f}', f'{prefix}_p90_ms': f'{p90:.2f}',
            f'{prefix}_samples': str(window.values(now).size)}


class ParamNode(Node):
    """Node with ParamSpec parameters, validated runtime updates, drop counters, diagnostics.

    Subclasses set :attr:`PARAMS` (and :attr:`COMMON` for a family of nodes), override
    :meth:`make_config` (raise ValueError to reject values), :meth:`on_config_changed` and
    :meth:`diagnostic_values` as needed.
    """

    #: Parameters shared by a family of nodes (declared first).
    COMMON: Sequence[ParamSpec] = DIAGNOSTICS_PARAMS
    #: The node's own parameters.
    PARAMS: Sequence[ParamSpec] = ()
    #: Name suffix of the node's DiagnosticStatus (``'<node>: <DIAGNOSTIC_NAME>'``).
    DIAGNOSTIC_NAME = 'processing'
    #: Status message when something was dropped (``{drops}`` = the count).
    DIAGNOSTIC_DROPS_MESSAGE = '{drops} frames dropped in the last {window} s'

    def __init__(self, node_name: str, **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        self._specs = {s.name: s for s in (*self.COMMON, *self.PARAMS)}
        for spec in self._specs.values():
            self.declare_parameter(spec.name, spec.default, descriptor(spec))
        values = {n: self.get_parameter(n).value for n in self._specs}
        for name, value in values.items():
            reason = self._specs[name].check(value)
            if reason:
                raise ValueError(f'invalid parameter {reason}')
        self.config = self.make_config(values)
        self._values = values
        self.add_on_set_parameters_callback(self._on_set_parameters)

        self._started = time.monotonic()
        self.stats: Counter[str] = Counter()
        self._warner = ThrottledWarner(period_s=5.0)
        self._drop_kinds: set[str] = set()
        self._diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        window_s = float(values['diagnostics_window_s'])
        #: Per-frame latency (ms) samples of the diagnostics window (subclasses add to it).
        self.latency = SlidingWindow(window_s)
        self._rate_counts: dict[str, SlidingWindow] = {}
        # (time, total drops) at every diagnostics tick: drops in the window = newest - oldest
        self._drop_history: deque[tuple[float, int]] = deque()
        self.create_timer(float(values['diagnostics_period_s']), self._publish_diagnostics)

    @property
    def values(self) -> dict[str, Any]:
        """The current parameter values (replaced as a whole on each accepted update)."""
        return self._values

    # ----------------------------------------------------------------- subclass API
    def make_config(self, values: dict[str, Any]) -> Any:
        """Build the algorithm config from parameter values; raise ValueError to reject."""
        return values

    def on_config_changed(self, values: dict[str, Any]) -> None:
        """Hook called after a successful parameter update (``values`` = the new values)."""

    def warn_throttled(self, key: str, message: str) -> None:
        """Log a warning at most every 5 s per ``key`` (counts suppressed repeats)."""
        self._warner.warn(key, message, self.get_logger().warning)

    def drop(self, reason: str, message: str) -> None:
        """Count a dropped frame under ``reason`` and warn (throttled)."""
        self.stats[f'dropped_{reason}'] += 1
        # Throttle per kind of problem (the message without its numbers), so that a second,
        # different problem with the same reason is still reported; at most MAX_DROP_KINDS.
        kind = _NUMBERS.sub('#', message)
        if kind not in self._drop_kinds:
            if len(self._drop_kinds) < MAX_DROP_KINDS:
                self._drop_kinds.add(kind)
            else:
                kind = ''
        self.warn_throttled(f'{reason}:{kind}', f'dropping frame: {message}')

    def processing_failed(self, exc: Exception) -> None:
        """Count a frame whose processing raised ``exc`` and warn (throttled)."""
        self.stats['dropped_processing_error'] += 1
        self.warn_throttled('processing_error', f'processing failed: {type(exc).__name__}: {exc}')

    # ----------------------------------------------------------------- parameters
    def _on_set_parameters(self, params: list[Any]) -> SetParametersResult:
        candidate = dict(self._values)
        for p in params:
            spec = self._specs.get(p.name)
            if spec is None:
                continue
            if spec.read_only:  # rclpy rejects these before calling us; kept as a safeguard
                return SetParametersResult(successful=False, reason=f'{p.name} is read-only')
            reason = spec.check(p.value)
            if reason:
                return SetParametersResult(successful=False, reason=reason)
            candidate[p.name] = p.value
        try:
            config = self.make_config(candidate)
        except ValueError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        self._values = candidate
        self.config = config  # taken by the next frame
        window_s = float(candidate['diagnostics_window_s'])
        for window in (self.latency, *self._rate_counts.values()):
            window.window_s = window_s
        self.on_config_changed(candidate)
        return SetParametersResult(successful=True)

    # ----------------------------------------------------------------- topics, shutdown
    def topic_names(self) -> tuple[list[str], list[str]]:
        """Resolved names of the node's subscriptions and publishers (sorted, without
        ``/diagnostics``, ``/parameter_events`` and ``/rosout``)."""
        subs = sorted({s.topic_name for s in self.subscriptions} - set(_HOUSEKEEPING_TOPICS))
        pubs = sorted({p.topic_name for p in self.publishers} - set(_HOUSEKEEPING_TOPICS))
        return subs, pubs

    def log_topics(self) -> None:
        """Log the resolved input and output topics (after remapping and namespacing)."""
        subs, pubs = self.topic_names()
        self.get_logger().info(f'inputs: {", ".join(subs) or "none"}; '
                               f'outputs: {", ".join(pubs) or "none"}')

    def shutdown_stats(self) -> str:
        """``key=value ...`` of the node's counters, logged on shutdown."""
        counts = {k: v for k, v in self.diagnostic_counts().items() if not k.startswith('_')}
        return ' '.join(f'{k}={v}' for k, v in sorted(counts.items()))

    def destroy_node(self) -> None:
        """Log ``<node> stats: key=value ...`` (subclasses stop their workers first)."""
        logger, name = self.get_logger(), self.get_name()
        stats = self.shutdown_stats()
        super().destroy_node()
        logger.info(f'{name} stats: {stats}')

    # ----------------------------------------------------------------- diagnostics
    def input_rate_hz(self, stat: str, now: float | None = None) -> float:
        """Rate of ``stats[stat]`` over the diagnostics window, per second.

        The count is sampled at every call (diagnostics tick); the rate is the increase between
        the oldest and the newest sample of the window divided by their time difference.
        """
        now = time.monotonic() if now is None else now
        window = self._rate_counts.get(stat)
        if window is None:  # counting began with the node
            window = self._rate_counts[stat] = SlidingWindow(self.latency.window_s, 100000)
            window.add(0, self._started)
        window.add(self.stats[stat], now)
        samples = window.samples(now)
        if len(samples) < 2:
            return 0.0
        (t0, n0), (t1, n1) = samples[0], samples[-1]
        return (n1 - n0) / max(t1 - t0, 1e-9)

    def diagnostic_counts(self) -> dict[str, int]:
        """Cumulative counters reported in ``/diagnostics`` and on shutdown (default: stats)."""
        return dict(self.stats)

    def diagnostic_values(self) -> dict[str, str]:
        """Key/values of the node's DiagnosticStatus besides the counters (default: none)."""
        return {}

    def diagnostic_drops(self, counts: dict[str, int]) -> int:
        """Frames dropped so far according to the cumulative ``counts``."""
        return sum(int(v) for k, v in counts.items() if k.startswith('dropped'))

    def drops_in_window(self, total: int, now: float | None = None) -> int:
        """Drops in the last ``diagnostics_window_s``, given the cumulative ``total`` now.

        The first call counts everything dropped since start-up (the window began then).
        """
        now = time.monotonic() if now is None else now
        history = self._drop_history
        if not history:  # counting began with the node
            history.append((self._started, 0))
        history.append((now, int(total)))
        cutoff = now - self.latency.window_s
        while len(history) > 1 and history[1][0] <= cutoff:
            history.popleft()
        return int(total) - history[0][1]

    def diagnostic_status(self, now: float | None = None) -> DiagnosticStatus:
        """The node's status: OK, or WARN while frames were dropped within the window.

        Values: :meth:`diagnostic_values`, ``window_s``, ``dropped_in_window`` and the
        cumulative counters of :meth:`diagnostic_counts`.
        """
        values = self.diagnostic_values()
        counts = self.diagnostic_counts()
        recent = self.drops_in_window(self.diagnostic_drops(counts), now)
        values['window_s'] = f'{self.latency.window_s:g}'
        values['dropped_in_window'] = str(recent)
        for key in sorted(counts):
            if not key.startswith('_'):
                values[key] = str(counts[key])
        level = DiagnosticStatus.OK if recent == 0 else DiagnosticStatus.WARN
        return DiagnosticStatus(
            level=level, name=f'{self.get_name()}: {self.DIAGNOSTIC_NAME}',
            message=('ok' if level == DiagnosticStatus.OK
                     else self.DIAGNOSTIC_DROPS_MESSAGE.format(
                         drops=recent, window=f'{self.latency.window_s:g}')),
            hardware_id=self.get_fully_qualified_name(),
            values=[KeyValue(key=k, value=v) for k, v in values.items()])

    def _publish_diagnostics(self) -> None:
        status = self.diagnostic_status()
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = self.get_clock().now().to_msg()
        self._diag_pub.publish(msg)
