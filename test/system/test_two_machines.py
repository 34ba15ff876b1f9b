"""Two machines (docs/two_machines.md): tools/env.sh picks the DDS profile and discovery range,
the shipped Fast DDS profiles are well-formed and say what the docs say, and Fast DDS loads the
network profile and delivers a 720p-sized message with it (here on localhost discovery)."""
from __future__ import annotations

import os
from pathlib import Path
import subprocess
import sys
import textwrap
import xml.etree.ElementTree as ET

import pytest

from sdp_ros.tools.ros_env import REPO_ROOT

NS = {'f': 'http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles'}
CONFIG = REPO_ROOT / 'config'
NETWORK = CONFIG / 'fastdds_network.xml'
LOCAL = CONFIG / 'fastdds_localhost_shm.xml'


def _env_sh(extra: dict[str, str]) -> tuple[dict[str, str], str]:
    """Variables after ``source tools/env.sh`` in a clean shell with ``extra`` set."""
    env = {'HOME': os.environ.get('HOME', '/tmp'), 'PATH': '/usr/bin:/bin', **extra}
    out = subprocess.run(
        ['bash', '-c', f'source "{REPO_ROOT}/tools/env.sh" && env'], env=env,
        capture_output=True, text=True, check=True, timeout=30)
    values = dict(line.split('=', 1) for line in out.stdout.splitlines() if '=' in line)
    return values, out.stderr


@pytest.mark.parametrize('extra, profile, scope', [
    ({}, LOCAL, 'LOCALHOST'),
    ({'SDP_NETWORK': '0'}, LOCAL, 'LOCALHOST'),
    ({'SDP_NETWORK': '1'}, NETWORK, 'SUBNET'),
    ({'SDP_NETWORK': '1', 'SDP_FASTDDS_PROFILE': str(LOCAL)}, LOCAL, 'SUBNET'),
    ({'SDP_FASTDDS_PROFILE': str(NETWORK)}, NETWORK, 'LOCALHOST'),
])
def test_env_sh_selects_the_profile_and_discovery_range(extra: dict[str, str], profile: Path,
                                                        scope: str) -> None:
    values, err = _env_sh(extra)
    assert values['FASTRTPS_DEFAULT_PROFILES_FILE'] == str(profile)
    assert values['ROS_AUTOMATIC_DISCOVERY_RANGE'] == scope
    assert err == ''


def test_env_sh_keeps_static_peers_and_refuses_a_missing_profile(tmp_path: Path) -> None:
    values, _ = _env_sh({'SDP_NETWORK': '1', 'ROS_STATIC_PEERS': '192.168.1.20;robot.local'})
    assert values['ROS_STATIC_PEERS'] == '192.168.1.20;robot.local'
    values, err = _env_sh({'SDP_NETWORK': '1', 'SDP_FASTDDS_PROFILE': str(tmp_path / 'no.xml')})
    assert values['FASTRTPS_DEFAULT_PROFILES_FILE'] == str(NETWORK)
    assert 'is not a file' in err


def _transports(path: Path) -> tuple[dict[str, ET.Element], ET.Element]:
    root = ET.parse(path).getroot()
    descs = {d.findtext('f:transport_id', namespaces=NS): d
             for d in root.iterfind('f:transport_descriptors/f:transport_descriptor', NS)}
    participant = root.find("f:participant[@is_default_profile='true']", NS)
    assert participant is not None
    return descs, participant


@pytest.mark.parametrize('path', [LOCAL, NETWORK])
def test_profiles_parse_and_use_only_declared_transports(path: Path) -> None:
    descs, participant = _transports(path)
    used = [t.text for t in participant.iterfind('f:rtps/f:userTransports/f:transport_id', NS)]
    assert used and set(used) <= set(descs)
    assert participant.findtext('f:rtps/f:useBuiltinTransports', namespaces=NS) == 'false'


def test_network_profile_is_udp_on_every_interface_with_large_buffers() -> None:
    descs, participant = _transports(NETWORK)
    assert [d.findtext('f:type', namespaces=NS) for d in descs.values()] == ['UDPv4']
    (udp,) = descs.values()
    assert udp.find('f:interfaceWhiteList', NS) is None  # not loopback only
    assert int(udp.findtext('f:maxMessageSize', namespaces=NS)) <= 65500  # one UDP datagram
    for tag in ('sendBufferSize', 'receiveBufferSize'):
        assert int(udp.findtext(f'f:{tag}', namespaces=NS)) >= 1 << 22
    for tag in ('sendSocketBufferSize', 'listenSocketBufferSize'):
        assert int(participant.findtext(f'f:rtps/f:{tag}', namespaces=NS)) >= 1 << 22


_PROBE = textwrap.dedent('''
    import sys, time
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import Image
    ctx_a, ctx_b = rclpy.Context(), rclpy.Context()
    rclpy.init(context=ctx_a)
    rclpy.init(context=ctx_b)
    a = rclpy.create_node('probe_pub', context=ctx_a)
    b = rclpy.create_node('probe_sub', context=ctx_b)
    got = []
    qos = QoSProfile(depth=5, reliability=ReliabilityPolicy.RELIABLE)
    b.create_subscription(Image, 'probe', got.append, qos)
    pub = a.create_publisher(Image, 'probe', qos)
    ex = rclpy.executors.SingleThreadedExecutor(context=ctx_b)
    ex.add_node(b)
    deadline = time.monotonic() + 20
    while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
        ex.spin_once(timeout_sec=0.05)
    msg = Image(height=720, width=1280, encoding='mono8', step=1280, data=bytes(1280 * 720))
    pub.publish(msg)
    while not got and time.monotonic() < deadline:
        ex.spin_once(timeout_sec=0.05)
    print('received', len(got[0].data) if got else 0)
''')


@pytest.mark.ros
@pytest.mark.timeout(60)
def test_fast_dds_loads_the_network_profile_and_delivers_a_large_message(ros_env) -> None:
    env = dict(os.environ, FASTRTPS_DEFAULT_PROFILES_FILE=str(NETWORK),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', RMW_IMPLEMENTATION='rmw_fastrtps_cpp')
    r = subprocess.run([sys.executable, '-c', _PROBE], env=env, capture_output=True, text=True,
                       timeout=50)
    assert r.returncode == 0, r.stderr
    assert 'received 921600' in r.stdout, r.stdout + r.stderr
    log = r.stdout + r.stderr  # Fast DDS logs its XML errors on stdout
    assert 'XMLPARSER' not in log and 'Error' not in log, log
