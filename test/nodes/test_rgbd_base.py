"""RgbdNodeBase behaviour through a live pass-through process: diagnostics, parameters."""
from __future__ import annotations

from diagnostic_msgs.msg import DiagnosticArray
import pytest
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import GetParameters, SetParameters

from sdp_ros.nodes.param_node import descriptor
from sdp_ros.nodes.rgbd_base import COMMON_PARAMS, ParamSpec
from sdp_ros.tools.node_process import NodeProcess
from sdp_ros.tools.ros_context import OutputCollector, RosTestContext

pytestmark = [pytest.mark.ros, pytest.mark.timeout(90)]


def _call(rt: RosTestContext, client, request):
    assert client.wait_for_service(timeout_sec=10.0)
    future = client.call_async(request)
    assert rt.spin_until(future.done, timeout=10.0)
    return future.result()


def test_param_spec_checks() -> None:
    spec = ParamSpec('slop_s', 0.05, 'x', 0.0, 10.0)
    assert spec.check(0.2) is None
    assert spec.check(1) is None  # int accepted for a double
    assert 'maximum' in spec.check(11.0)
    assert 'expected float' in spec.check('a')
    assert 'finite' in spec.check(float('nan'))
    choice = ParamSpec('depth_mode', 'depth', 'x', choices=('depth', 'disparity'))
    assert choice.check('disparity') is None and choice.check('lidar') is not None
    d = descriptor(spec)
    assert d.floating_point_range[0].to_value == 10.0
    assert {p.name for p in COMMON_PARAMS} >= {'queue_size', 'slop_s', 'exact_sync'}


def test_runtime_parameters_and_diagnostics(ros_env) -> None:
    ns = '/base_probe'
    with RosTestContext('base_probe') as rt:
        diags = OutputCollector(rt.node, {'/diagnostics': DiagnosticArray},
                                spin=rt.spin_once)
        with NodeProcess('sdp_ros/passthrough_node', args=['-r', f'__ns:={ns}'],
                         namespace=ns, graph_node=rt.node):
            setp = rt.node.create_client(SetParameters, f'{ns}/passthrough_node/set_parameters')
            getp = rt.node.create_client(GetParameters, f'{ns}/passthrough_node/get_parameters')

            def set_double(name: str, value: float):
                req = SetParameters.Request(parameters=[Parameter(
                    name=name, value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE,
                                                    double_value=value))])
                return _call(rt, setp, req).results[0]

            bad = set_double('slop_s', 50.0)
            assert not bad.successful
            ok = set_double('slop_s', 0.02)
            assert ok.successful, ok.reason
            got = _call(rt, getp, GetParameters.Request(names=['slop_s'])).values[0]
            assert got.double_value == pytest.approx(0.02)
            # read-only parameters cannot change at run time
            req = SetParameters.Request(parameters=[Parameter(
                name='queue_size', value=ParameterValue(
                    type=ParameterType.PARAMETER_INTEGER, integer_value=3))])
            assert not _call(rt, setp, req).results[0].successful

            def has_status(c: OutputCollector) -> bool:
                return any(s.name.startswith('passthrough_node')
                           for m in c.messages('/diagnostics') for s in m.status)
            assert diags.wait_for(has_status, timeout=10.0)
        status = next(s for m in diags.messages('/diagnostics') for s in m.status
                      if s.name.startswith('passthrough_node'))
        keys = {kv.key for kv in status.values}
        assert {'input_rate_hz', 'latency_median_ms', 'dropped_stale'} <= keys


def test_transport_topics_follow_the_remapped_base(ros_env) -> None:
    """image_transport naming: the remapped base + /compressed[Depth], unless the transport
    topic itself is remapped; disparity input has no compressed transport."""
    ns = '/transport_probe'
    args = ['-r', f'__ns:={ns}', '-p', 'color_transport:=compressed',
            '-p', 'depth_transport:=compressedDepth', '-r', 'color/image:=/cam/rgb/image_raw',
            '-r', 'depth/image:=/cam/depth/image_raw', '-r', 'depth/image/compressedDepth:=/z']
    with RosTestContext('transport_probe') as rt:
        with NodeProcess('sdp_ros/passthrough_node', args=args, namespace=ns,
                         graph_node=rt.node):
            subs: dict[str, list[str]] = {}
            for _ in range(100):
                subs = dict(rt.node.get_subscriber_names_and_types_by_node(
                    'passthrough_node', ns))
                if '/z' in subs:
                    break
                rt.spin_once(0.05)
        assert subs.get('/cam/rgb/image_raw/compressed') == ['sensor_msgs/msg/CompressedImage']
        assert subs.get('/z') == ['sensor_msgs/msg/CompressedImage']
        assert '/cam/rgb/image_raw' not in subs and '/cam/depth/image_raw' not in subs
        bad = NodeProcess('sdp_ros/passthrough_node', wait=False, args=[
            '-r', '__ns:=/transport_bad', '-p', 'depth_mode:=disparity',
            '-p', 'depth_transport:=compressedDepth'])
        bad.start()
        assert bad.proc is not None
        bad.proc.wait(timeout=30)
        code = bad.stop()
        assert code != 0 and "depth_transport must be 'raw'" in bad.output()
