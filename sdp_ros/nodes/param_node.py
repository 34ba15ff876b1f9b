"""Base of every sdp_ros node: ParamSpec parameters, validated updates, drops, diagnostics.

:class:`ParamNode` declares its parameters from :attr:`ParamNode.COMMON` + :attr:`ParamNode.PARAMS`
(lists of :class:`ParamSpec`, with descriptors and ranges), checks them at start-up and on every
runtime update (a :meth:`ParamNode.make_config` ``ValueError`` rejects the update with its message
as the reason), counts drops by reason in :attr:`ParamNode.stats` with throttled warnings and
publishes a ``/diagnostics`` status every ``diagnostics_period_s``.

:class:`sdp_ros.nodes.rgbd_base.RgbdNodeBase` (the RGB-D nodes) and
:class:`sdp_ros.nodes.people_detector.PeopleDetectorNode` (colour or crops only) build on it.
"""
from __future__ import annotations

from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass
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

from sdp_ros.messages.sync import ThrottledWarner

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


@dataclass(frozen=True)
class ParamSpec:
    """One ROS parameter: name (with its unit, e.g. ``max_depth_m``), default and limits."""

    name: str
    default: bool | int | float | str
    description: str
    min: float | None = None
    max: float | None = None
    choices: tuple[str, ...] | None = None
    read_only: bool = False

    def descriptor(self) -> ParameterDescriptor:
        ptype = _PTYPE[type(self.default)]
        d = ParameterDescriptor(
            name=self.name, type=ptype, description=self.description, read_only=self.read_only
        )
        if self.choices:
            d.additional_constraints = 'one of: ' + ', '.join(self.choices)
        if ptype == ParameterType.PARAMETER_INTEGER and (self.min is not None):
            d.integer_range = [
                IntegerRange(from_value=int(self.min), to_value=int(self.max), step=1)
            ]
        elif ptype == ParameterType.PARAMETER_DOUBLE and (self.min is not None):
            d.floating_point_range = [
                FloatingPointRange(from_value=float(self.min), to_value=float(self.max), step=0.0)
            ]
        return d

    def check(self, value: Any) -> str | None:
        """Return a reason string if ``value`` is not acceptable, else None."""
        want = type(self.default)
        if want is float and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if not isinstance(value, want) or (want is int and isinstance(value, bool)):
            return f'{self.name}: expected {want.__name__}, got {type(value).__name__}'
        if want in (int, float):
            if not np.isfinite(value):
                return f'{self.name}: must be finite'
            if self.min is not None and value < self.min:
                return f'{self.name}: {value} < minimum {self.min}'
            if self.max is not None and value > self.max:
                return f'{self.name}: {value} > maximum {self.max}'
        if self.choices is not None and value not in self.choices:
            return f'{self.name}: {value!r} not one of {self.choices}'
        return None


#: Parameters every node has.
DIAGNOSTICS_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec('diagnostics_period_s', 1.0, 'period of the /diagnostics status, s', 0.1, 60.0,
              read_only=True),
)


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
    DIAGNOSTIC_DROPS_MESSAGE = '{drops} frames dropped'

    def __init__(self, node_name: str, **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        self._specs = {s.name: s for s in (*self.COMMON, *self.PARAMS)}
        for spec in self._specs.values():
            self.declare_parameter(spec.name, spec.default, spec.descriptor())
        values = {n: self.get_parameter(n).value for n in self._specs}
        for name, value in values.items():
            reason = self._specs[name].check(value)
            if reason:
                raise ValueError(f'invalid parameter {reason}')
        self.config = self.make_config(values)
        self._values = values
        self.add_on_set_parameters_callback(self._on_set_parameters)

        self.stats: Counter[str] = Counter()
        self._warner = ThrottledWarner(period_s=5.0)
        self._drop_kinds: set[str] = set()
        self._diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self._diag_last = (time.monotonic(), 0)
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
        self.on_config_changed(candidate)
        return SetParametersResult(successful=True)

    # ----------------------------------------------------------------- diagnostics
    def input_rate_hz(self, stat: str) -> float:
        """Rate of ``stats[stat]`` since the previous call, per second."""
        now = time.monotonic()
        t_last, n_last = self._diag_last
        n = self.stats[stat]
        self._diag_last = (now, n)
        return (n - n_last) / max(now - t_last, 1e-9)

    def diagnostic_values(self) -> dict[str, str]:
        """Key/values of the node's DiagnosticStatus (default: the stats counters)."""
        return {key: str(self.stats[key]) for key in sorted(self.stats)}

    def diagnostic_drops(self, values: dict[str, str]) -> int:
        """Frames dropped according to ``values`` (any non-zero count makes the status WARN)."""
        return sum(int(v) for k, v in values.items() if k.startswith('dropped'))

    def _publish_diagnostics(self) -> None:
        values = self.diagnostic_values()
        drops = self.diagnostic_drops(values)
        level = DiagnosticStatus.OK if drops == 0 else DiagnosticStatus.WARN
        status = DiagnosticStatus(
            level=level, name=f'{self.get_name()}: {self.DIAGNOSTIC_NAME}',
            message=('ok' if level == DiagnosticStatus.OK
                     else self.DIAGNOSTIC_DROPS_MESSAGE.format(drops=drops)),
            hardware_id=self.get_fully_qualified_name(),
            values=[KeyValue(key=k, value=v) for k, v in values.items()])
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = self.get_clock().now().to_msg()
        self._diag_pub.publish(msg)
