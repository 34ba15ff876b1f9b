"""Managed nodes (``--managed``): lifecycle transitions through the standard services, live.

An unconfigured or inactive node takes no input (its input topics have no subscriber, nothing
is published for the frames sent); activation brings outputs back on the first frame after
it; deactivation unsubscribes again; the unmanaged node has no lifecycle services.
"""
from __future__ import annotations

from lifecycle_msgs.msg import State, Transition
from lifecycle_msgs.srv import ChangeState, GetState
import pytest
from support import harness
from support.harness import stamp_of
from support.live_node import LiveNode, camera_info

from sdp_ros.nodes.lifecycle import (
    AUTOSTART_FLAG,
    MANAGED_FLAG,
    managed,
    wants_autostart,
    wants_managed,
)
from sdp_ros.nodes.people_detector import PeopleDetectorNode
from sdp_ros.nodes.sdp_node import SdpNode
from sdp_ros.tools.node_process import NodeProcess
from sdp_ros.tools.ros_context import RosTestContext


def test_flag_is_read_before_ros_args_only() -> None:
    assert wants_managed(['sdp_node', MANAGED_FLAG])
    assert wants_managed([MANAGED_FLAG, '--ros-args', '-p', 'x:=1'])
    assert not wants_managed(['sdp_node', '--ros-args', '-r', f'{MANAGED_FLAG}:=x'])
    assert not wants_managed([])
    assert wants_autostart([MANAGED_FLAG, AUTOSTART_FLAG, '--ros-args'])
    assert not wants_autostart([AUTOSTART_FLAG])  # only with --managed
    assert not wants_autostart([MANAGED_FLAG, '--ros-args', '-r', f'{AUTOSTART_FLAG}:=x'])
    assert managed(SdpNode) is managed(SdpNode) and managed(SdpNode).MANAGED
    assert not SdpNode.MANAGED
    with pytest.raises(TypeError, match='not an RGB-D node'):
        managed(PeopleDetectorNode)


def _state(rt: RosTestContext, fqn: str) -> int:
    res = harness.call_service(rt, GetState, f'{fqn}/get_state', GetState.Request())
    return int(res.current_state.id)


def _change(rt: RosTestContext, fqn: str, transition: int) -> bool:
    req = ChangeState.Request(transition=Transition(id=transition))
    return bool(harness.call_service(rt, ChangeState, f'{fqn}/change_state', req).success)


def _no_output_for(live: LiveNode, n: int = 3) -> bool:
    stamps = [live.good_pair() for _ in range(n)]
    live.rt.spin_until(lambda: False, timeout=1.5)
    return not any(live.outputs(s) for s in stamps)


@pytest.mark.ros
@pytest.mark.timeout(180)
def test_managed_sdp_node_through_the_lifecycle_services(ros_env) -> None:
    with RosTestContext('lifecycle_probe') as rt:
        live = LiveNode(rt, 'sdp_node', '/lc')
        fqn = '/lc/sdp_node'
        live.proc = NodeProcess('sdp_ros/sdp_node', cli_args=[MANAGED_FLAG],
                                args=['-r', '__ns:=/lc', '-p', 'diagnostics_period_s:=0.1'],
                                namespace='/lc', node_name='sdp_node', graph_node=rt.node,
                                ready_timeout=60.0)
        with live.proc:
            assert _state(rt, fqn) == State.PRIMARY_STATE_UNCONFIGURED
            assert live.collector.wait_for_publishers(timeout=30.0, executor=rt.executor)
            assert live.pub_color.get_subscription_count() == 0  # no input taken
            assert _no_output_for(live)
            # parameters are live before configure (set here, seen after activation)
            assert harness.set_parameters(rt, fqn, {'min_height_px': 16})[0].successful
            assert _change(rt, fqn, Transition.TRANSITION_CONFIGURE)
            assert _state(rt, fqn) == State.PRIMARY_STATE_INACTIVE
            assert live.pub_color.get_subscription_count() == 0
            assert _no_output_for(live)
            assert _change(rt, fqn, Transition.TRANSITION_ACTIVATE)
            assert _state(rt, fqn) == State.PRIMARY_STATE_ACTIVE
            assert rt.spin_until(lambda: live.pub_color.get_subscription_count() == 1
                                 and live.pub_depth.get_subscription_count() == 1,
                                 timeout=10.0)
            live.send_info(camera_info(live.stamp))
            first = live.good_pair()  # the first frame after activation gives outputs
            out = live.wait_output(first, timeout=30.0)
            assert stamp_of(out) == first
            assert harness.get_parameters(rt, fqn, ['min_height_px']) == [16]
            assert live.counters().get('lifecycle_activate', 0) == 1 or \
                live.wait_counters(lambda c: c.get('lifecycle_activate', 0) == 1)
            assert _change(rt, fqn, Transition.TRANSITION_DEACTIVATE)
            assert _state(rt, fqn) == State.PRIMARY_STATE_INACTIVE
            assert rt.spin_until(lambda: live.pub_color.get_subscription_count() == 0,
                                 timeout=10.0)
            received = live.fresh_counters().get('received_color', 0)
            assert _no_output_for(live)
            assert live.fresh_counters().get('received_color', 0) == received
            assert _change(rt, fqn, Transition.TRANSITION_ACTIVATE)
            again = live.good_pair()
            assert stamp_of(live.wait_output(again, timeout=30.0)) == again
            assert _change(rt, fqn, Transition.TRANSITION_DEACTIVATE)
            assert _change(rt, fqn, Transition.TRANSITION_CLEANUP)
            assert _state(rt, fqn) == State.PRIMARY_STATE_UNCONFIGURED
            assert _change(rt, fqn, Transition.TRANSITION_UNCONFIGURED_SHUTDOWN)
            assert _state(rt, fqn) == State.PRIMARY_STATE_FINALIZED
            assert live.pub_color.get_subscription_count() == 0
        live.destroy_publishers()
        live.collector.destroy()


@pytest.mark.ros
@pytest.mark.timeout(120)
def test_unmanaged_node_has_no_lifecycle_services(ros_env) -> None:
    with RosTestContext('lifecycle_probe2') as rt:
        with NodeProcess('sdp_ros/sdp_node', args=['-r', '__ns:=/um'], namespace='/um',
                         node_name='sdp_node', graph_node=rt.node, ready_timeout=60.0):
            rt.spin_until(lambda: False, timeout=1.0)
            names = [n for n, _ in rt.node.get_service_names_and_types()]
            assert '/um/sdp_node/set_parameters' in names
            assert '/um/sdp_node/change_state' not in names


@pytest.mark.ros
@pytest.mark.timeout(120)
def test_managed_node_with_autostart_is_active_at_once_and_can_be_deactivated(ros_env) -> None:
    with RosTestContext('lifecycle_autostart') as rt:
        live = LiveNode(rt, 'sdp_node', '/lca')
        fqn = '/lca/sdp_node'
        live.proc = NodeProcess('sdp_ros/sdp_node', cli_args=[MANAGED_FLAG, AUTOSTART_FLAG],
                                args=['-r', '__ns:=/lca', '-p', 'diagnostics_period_s:=0.1'],
                                namespace='/lca', node_name='sdp_node', graph_node=rt.node,
                                ready_timeout=60.0)
        with live.proc:
            assert _state(rt, fqn) == State.PRIMARY_STATE_ACTIVE  # no service call needed
            assert rt.spin_until(lambda: live.pub_color.get_subscription_count() == 1,
                                 timeout=10.0)
            live.send_info(camera_info(live.stamp))
            first = live.good_pair()
            assert stamp_of(live.wait_output(first, timeout=30.0)) == first
            assert _change(rt, fqn, Transition.TRANSITION_DEACTIVATE)
            assert rt.spin_until(lambda: live.pub_color.get_subscription_count() == 0,
                                 timeout=10.0)
        live.destroy_publishers()
        live.collector.destroy()
