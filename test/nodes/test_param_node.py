"""ParamNode diagnostics: a sliding window, percentiles that are ordered, a drop that WARNs for
one window and not forever, topic names, shutdown statistics."""
from __future__ import annotations

from collections.abc import Iterator
from typing import Any

from diagnostic_msgs.msg import DiagnosticStatus
from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest
from std_msgs.msg import String

from sdp_ros.nodes.param_node import ParamNode, SlidingWindow, window_stats


def test_window_keeps_only_recent_samples() -> None:
    w = SlidingWindow(10.0)
    for t, v in ((0.0, 5.0), (4.0, 1.0), (9.0, 2.0)):
        w.add(v, now=t)
    assert w.values(now=9.0).tolist() == [5.0, 1.0, 2.0]
    assert w.values(now=12.0).tolist() == [1.0, 2.0]  # 0.0 is older than 12 - 10
    assert w.values(now=30.0).size == 0
    assert all(np.isnan(w.percentiles((50.0, 90.0), now=30.0)))
    w.add(3.0, now=30.0)
    assert window_stats(w, 'latency', now=30.0) == {
        'latency_median_ms': '3.00', 'latency_p90_ms': '3.00', 'latency_samples': '1'}


def test_median_is_not_above_p90_where_the_old_index_rule_was() -> None:
    # the old rule: median = sorted[n // 2], p90 = sorted[int(0.9 * (n - 1))]: for [1, 2] the
    # median was 2 and p90 1
    w = SlidingWindow(60.0)
    w.add(1.0, now=0.0)
    w.add(2.0, now=0.0)
    median, p90 = w.percentiles((50.0, 90.0), now=0.0)
    assert median == pytest.approx(1.5) and p90 == pytest.approx(1.9)


@settings(deadline=None, derandomize=True, database=None, max_examples=200)
@given(st.lists(st.floats(0.0, 1e4, allow_nan=False), min_size=1, max_size=60))
def test_percentiles_are_ordered(values: list[float]) -> None:
    w = SlidingWindow(60.0)
    for v in values:
        w.add(v, now=0.0)
    p50, p90, p99 = w.percentiles((50.0, 90.0, 99.0), now=0.0)
    assert min(values) <= p50 <= p90 <= p99 <= max(values)


class _Probe(ParamNode):
    DIAGNOSTIC_NAME = 'probe'

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('probe_node', **kwargs)
        self.create_subscription(String, 'in_topic', lambda m: None, 1)
        self.create_publisher(String, '~/out_topic', 1)


@pytest.fixture
def probe() -> Iterator[_Probe]:
    import rclpy
    context = rclpy.Context()
    rclpy.init(context=context)
    node = _Probe(context=context, cli_args=['--ros-args', '-r', '__ns:=/p', '-r',
                                             'in_topic:=/cam/image',
                                             '-p', 'diagnostics_window_s:=10.0'])
    try:
        yield node
    finally:
        node.destroy_node()
        rclpy.shutdown(context=context)


def test_one_dropped_frame_warns_for_one_window_only(probe: _Probe) -> None:
    t0 = probe._started
    status = probe.diagnostic_status(now=t0 + 1.0)
    assert status.level == DiagnosticStatus.OK and status.message == 'ok'
    probe.drop('bad_input', 'a broken frame')
    status = probe.diagnostic_status(now=t0 + 2.0)
    values = {kv.key: kv.value for kv in status.values}
    assert status.level == DiagnosticStatus.WARN
    assert status.message == '1 frames dropped in the last 10 s'
    assert values['dropped_in_window'] == '1' and values['dropped_bad_input'] == '1'
    assert values['window_s'] == '10'
    for t in range(3, 12):  # still inside the window
        assert probe.diagnostic_status(now=t0 + t).level == DiagnosticStatus.WARN
    status = probe.diagnostic_status(now=t0 + 12.5)  # the drop is older than 10 s
    values = {kv.key: kv.value for kv in status.values}
    assert status.level == DiagnosticStatus.OK, status.message
    assert values['dropped_in_window'] == '0' and values['dropped_bad_input'] == '1'
    probe.drop('bad_input', 'another one')
    assert probe.diagnostic_status(now=t0 + 13.0).level == DiagnosticStatus.WARN


def test_input_rate_is_over_the_window(probe: _Probe) -> None:
    t0 = probe._started
    probe.stats['received'] = 10
    assert probe.input_rate_hz('received', now=t0 + 2.0) == pytest.approx(5.0)
    probe.stats['received'] = 30
    assert probe.input_rate_hz('received', now=t0 + 4.0) == pytest.approx(7.5)
    probe.stats['received'] = 30  # the camera stopped: the rate falls to 0 within the window
    assert probe.input_rate_hz('received', now=t0 + 20.0) == pytest.approx(0.0)


def test_topic_names_and_shutdown_stats(probe: _Probe) -> None:
    subs, pubs = probe.topic_names()
    assert subs == ['/cam/image'] and pubs == ['/p/probe_node/out_topic']
    probe.stats['processed'] = 3
    probe.stats['_internal'] = 9
    assert probe.shutdown_stats() == 'processed=3'
