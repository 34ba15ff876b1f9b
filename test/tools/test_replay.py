"""Tests of sdp_ros.tools.replay (bag -> live topics), NodeProcess and the ROS test environment."""
from __future__ import annotations

import os
from pathlib import Path
import subprocess
import sys
import threading
import time

import numpy as np
import pytest
from support.harness import NodeDiagnostics
from support.scenes import make_tiny_bag

from sdp_ros.data import bag_layouts, bag_messages, bags
from sdp_ros.data.synth_tiny import tiny_scene
from sdp_ros.tools.node_process import NodeProcess
from sdp_ros.tools.ros_context import OutputCollector, RosTestContext
from sdp_ros.tools.ros_env import INSTALL_PREFIX, REPO_ROOT, resolve_executable

rclpy = pytest.importorskip('rclpy')
from rclpy.qos import qos_profile_sensor_data  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import CameraInfo, Image  # noqa: E402
from stereo_msgs.msg import DisparityImage  # noqa: E402

from sdp_ros.tools.replay import ReplayStats, replay_bag  # noqa: E402

ZT = bag_layouts.ZED_TOPICS
BT = bag_layouts.BUMBLEBEE_TOPICS


def _stamp(msg) -> int:
    return bag_messages.stamp_to_ns(msg.header.stamp)


def _bag_stamps(path: Path, topic: str) -> list[int]:
    return [bag_messages.stamp_to_ns(bag_messages.deserialize(d, t).header.stamp)
            for _, t, _, d in bags.read_messages(path, [topic])]


class _Replayer:
    """Run replay_bag on its own node in a background thread."""

    def __init__(self, rt: RosTestContext, path: Path, **kwargs) -> None:
        self.node = rt.create_node('sdp_test_replayer')
        self.stats: ReplayStats | None = None
        self.error: BaseException | None = None
        self.thread = threading.Thread(target=self._run, args=(path, kwargs), daemon=True)

    def _run(self, path: Path, kwargs: dict) -> None:
        try:
            self.stats = replay_bag(self.node, path, **kwargs)
        except BaseException as exc:  # noqa: BLE001 - re-raised in join()
            self.error = exc

    def __enter__(self) -> _Replayer:
        self.thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self.join()

    def join(self, timeout: float = 30.0) -> ReplayStats:
        self.thread.join(timeout)
        assert not self.thread.is_alive(), 'replay did not finish'
        self.node.destroy_node()
        if self.error is not None:
            raise self.error
        assert self.stats is not None
        return self.stats


@pytest.fixture(scope='module')
def tiny_zed(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return make_tiny_bag(tmp_path_factory.mktemp('rp') / 'tiny_zed', 'zed', n_frames=16)


@pytest.fixture(scope='module')
def tiny_desk(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return make_tiny_bag(tmp_path_factory.mktemp('rp') / 'tiny_desk', 'bumblebee',
                         n_frames=5, fps=10.0)


def test_ros_env_isolates_graph(ros_env: dict[str, str]) -> None:
    assert os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
    assert 1 <= int(os.environ['ROS_DOMAIN_ID']) <= 100
    assert os.environ['FASTRTPS_DEFAULT_PROFILES_FILE'].endswith('fastdds_localhost_shm.xml')
    assert Path(os.environ['FASTRTPS_DEFAULT_PROFILES_FILE']).is_file()
    if INSTALL_PREFIX.is_dir():
        assert str(INSTALL_PREFIX) in os.environ['AMENT_PREFIX_PATH'].split(os.pathsep)


@pytest.mark.timeout(60)
def test_replay_delivers_all_frames_in_order(ros_context: RosTestContext,
                                             tiny_zed: Path) -> None:
    rt = ros_context
    col = OutputCollector(rt.node, {ZT['color']: Image, ZT['depth']: Image,
                                    ZT['color_info']: CameraInfo})
    with _Replayer(rt, tiny_zed, rate=None) as rp:
        assert col.wait_for({ZT['color']: 16, ZT['depth']: 16, ZT['color_info']: 16},
                            timeout=20, executor=rt.executor), col.count()
    stats = rp.join()
    assert stats.subscribers_ready and stats.all_acked
    assert stats.published[ZT['color']] == 16
    rt.spin_until(lambda: False, 0.2)  # nothing extra arrives
    expected = _bag_stamps(tiny_zed, ZT['color'])
    for topic in (ZT['color'], ZT['depth'], ZT['color_info']):
        assert [_stamp(m) for m in col.messages(topic)] == expected
    first = col.messages(ZT['color'])[0]
    assert first.encoding == 'bgra8' and first.header.frame_id == 'tiny_optical'
    _, frames = tiny_scene(1, 0, 64, 48, 15.0, 1_000_000_000, 'zed')
    arr = np.asarray(first.data, dtype=np.uint8).reshape(48, 64, 4)
    np.testing.assert_array_equal(arr[:, :, :3], next(frames).color_bgr)


@pytest.mark.timeout(60)
def test_replay_remap_topics_and_best_effort_subscriber(ros_context: RosTestContext,
                                                        tiny_desk: Path) -> None:
    rt = ros_context
    col = OutputCollector(rt.node, {'/in/color': Image, '/in/disp': DisparityImage},
                          qos=qos_profile_sensor_data)
    with _Replayer(rt, tiny_desk, rate=None, topics=[BT['color'], BT['disparity']],
                   remap={BT['color']: '/in/color', BT['disparity']: '/in/disp'}) as rp:
        assert col.wait_for({'/in/color': 5, '/in/disp': 5}, timeout=20, executor=rt.executor)
    stats = rp.join()
    assert set(stats.published) == {'/in/color', '/in/disp'}
    d = col.messages('/in/disp')[0]
    assert d.t == pytest.approx(0.12) and d.image.encoding == '32FC1'


@pytest.mark.timeout(60)
def test_replay_publishes_clock(ros_context: RosTestContext, tiny_desk: Path) -> None:
    rt = ros_context
    col = OutputCollector(rt.node, {'/clock': Clock, BT['color']: Image})
    with _Replayer(rt, tiny_desk, rate=None, publish_clock=True, topics=[BT['color']]) as rp:
        assert col.wait_for({'/clock': 5, BT['color']: 5}, timeout=20, executor=rt.executor)
    stats = rp.join()
    assert stats.clock_published == 5
    clocks = [bag_messages.stamp_to_ns(m.clock) for m in col.messages('/clock')]
    assert clocks == _bag_stamps(tiny_desk, BT['color'])


@pytest.mark.timeout(60)
def test_replay_rate_scales_timing(ros_context: RosTestContext, tiny_zed: Path) -> None:
    rt = ros_context
    col = OutputCollector(rt.node, {ZT['color']: Image})
    bag_span = bags.bag_info(tiny_zed).duration_s  # 15 frame periods at 15 Hz = 1.0 s
    assert bag_span == pytest.approx(1.0, abs=1e-3)
    with _Replayer(rt, tiny_zed, rate=2.0, topics=[ZT['color']]) as rp:
        assert col.wait_for({ZT['color']: 16}, timeout=20, executor=rt.executor)
    rp.join()
    times = [r.recv_time for r in col.by_topic[ZT['color']]]
    span = times[-1] - times[0]
    assert span == pytest.approx(bag_span / 2.0, rel=0.3), span
    gaps = np.diff(times)
    assert np.median(gaps) == pytest.approx(1 / 15 / 2.0, rel=0.3)


def test_replay_bad_bags_raise(ros_context: RosTestContext, tmp_path: Path,
                               tiny_zed: Path) -> None:
    node = ros_context.create_node('bad_replayer')
    try:
        with pytest.raises(bag_messages.BagError, match='not found'):
            replay_bag(node, tmp_path / 'missing', wait_for_subscribers_s=0)
        bad = make_tiny_bag(tmp_path / 'trunc', n_frames=2)
        data = (bad / 'trunc.mcap').read_bytes()
        (bad / 'trunc.mcap').write_bytes(data[: len(data) - 100])
        with pytest.raises(bag_messages.BagError, match='cannot open'):
            replay_bag(node, bad, wait_for_subscribers_s=0)
        with pytest.raises(bag_messages.BagError, match='no topic'):
            replay_bag(node, tiny_zed, topics=['/nope'], wait_for_subscribers_s=0)
        with pytest.raises(ValueError):
            replay_bag(node, tiny_zed, rate=0.0)
    finally:
        node.destroy_node()


def test_replay_cli_errors_without_traceback(ros_env: dict[str, str], tmp_path: Path) -> None:
    bad = make_tiny_bag(tmp_path / 'trunc', n_frames=2)
    data = (bad / 'trunc.mcap').read_bytes()
    (bad / 'trunc.mcap').write_bytes(data[:200])
    for argv in ([str(bad)], [str(tmp_path / 'missing')], [str(bad), '--remap', 'oops'],
                 [str(tmp_path), '--fast']):
        r = subprocess.run([sys.executable, '-m', 'sdp_ros.tools.replay', *argv],
                           capture_output=True, text=True, timeout=30, cwd=REPO_ROOT)
        assert r.returncode == 2, (argv, r.stderr)
        assert r.stderr.startswith('sdp-replay: error:') and 'Traceback' not in r.stderr


@pytest.mark.timeout(60)
def test_replay_cli_as_node_process(ros_context: RosTestContext, tiny_desk: Path,
                                    tmp_path: Path) -> None:
    """``sdp-replay --fast --loop 2 --clock`` in a subprocess (also exercises NodeProcess)."""
    rt = ros_context
    col = OutputCollector(rt.node, {'/x/color': Image, '/clock': Clock})
    argv = [str(tiny_desk), '--fast', '--loop', '2', '--clock', '--remap',
            f'{BT["color"]}:=/x/color', '--topics', BT['color']]
    with NodeProcess('sdp_ros.tools.replay', cli_args=argv, node_name='sdp_replay',
                     graph_node=rt.node, log_path=tmp_path / 'replay.log') as proc:
        assert col.wait_for({'/x/color': 10, '/clock': 10}, timeout=30, executor=rt.executor)
        deadline = time.monotonic() + 20
        while proc.running() and time.monotonic() < deadline:
            time.sleep(0.05)
    out = proc.output()
    assert proc.returncode == 0, out
    assert 'sdp-replay:' in out
    assert "waited for subscribers on ['/x/color']; subscribed: ['/x/color']" in out, out
    stamps = [_stamp(m) for m in col.messages('/x/color')]
    assert stamps == _bag_stamps(tiny_desk, BT['color']) * 2


@pytest.mark.timeout(60)
def test_replay_starts_once_the_subscribed_topics_are_known(
        ros_context: RosTestContext, tiny_zed: Path) -> None:
    """A colour-only subscriber (people_detector-like) does not hold the replay up for the
    depth topic nobody subscribes; with wait_topics every named topic is waited for."""
    rt = ros_context
    col = OutputCollector(rt.node, {ZT['color']: Image})
    t0 = time.monotonic()
    with _Replayer(rt, tiny_zed, rate=None, wait_for_subscribers_s=15.0) as rp:
        assert col.wait_for({ZT['color']: 16}, timeout=20, executor=rt.executor)
    stats = rp.join()
    assert time.monotonic() - t0 < 10.0  # not the 15 s timeout
    assert stats.subscribers_ready
    assert set(stats.waited_for) == {ZT['color'], ZT['depth']}  # image topics, not GT
    assert stats.subscribed == [ZT['color']]
    with _Replayer(rt, tiny_zed, rate=None, wait_for_subscribers_s=1.0,
                   wait_topics=[ZT['color'], ZT['depth']], topics=[ZT['color'], ZT['depth']]
                   ) as rp:
        pass
    stats = rp.join()
    assert not stats.subscribers_ready and stats.subscribed == [ZT['color']]
    assert stats.published[ZT['color']] == 16  # replayed anyway
    col.destroy()


@pytest.mark.timeout(60)
def test_node_process_lifecycle(ros_context: RosTestContext, tmp_path: Path) -> None:
    script = tmp_path / 'talker.py'
    # SIGINT handled like sdp_ros' run_node (a flag, rclpy's handlers off): with rclpy's
    # default handling the signal can shut the context down while the executor waits, and
    # rclpy then raises one of several exceptions instead of KeyboardInterrupt (seen under load)
    script.write_text(
        'import signal, sys, threading\n'
        'import rclpy\n'
        'from rclpy.signals import SignalHandlerOptions\n'
        'from std_msgs.msg import String\n'
        'rclpy.init(args=sys.argv, signal_handler_options=SignalHandlerOptions.NO)\n'
        'stop = threading.Event()\n'
        'signal.signal(signal.SIGINT, lambda *a: stop.set())\n'
        'n = rclpy.create_node("talker")\n'
        'print("talker up", flush=True)\n'
        'p = n.create_publisher(String, "chatter", 10)\n'
        'n.create_timer(0.05, lambda: p.publish(String(data="hi")))\n'
        'while not stop.is_set():\n'
        '    rclpy.spin_once(n, timeout_sec=0.1)\n'
        'print("talker got SIGINT", flush=True)\n'
        'n.destroy_node()\n'
        'rclpy.shutdown()\n'
    )
    from std_msgs.msg import String
    rt = ros_context
    col = OutputCollector(rt.node, {'/renamed/chatter': String})
    with NodeProcess(str(script), args=['-r', '__node:=my_talker', '-r',
                                        'chatter:=/renamed/chatter'],
                     graph_node=rt.node) as proc:
        assert proc.node_name == 'my_talker' and proc.running()
        assert col.wait_for(3, timeout=10, executor=rt.executor)
    assert proc.returncode is not None
    out = proc.output()
    assert 'talker up' in out and 'talker got SIGINT' in out
    assert col.messages('/renamed/chatter')[0].data == 'hi'
    # a node that dies at start-up: clear error with its log
    dead = tmp_path / 'dead.py'
    dead.write_text('import sys\nprint("boom", file=sys.stderr)\nsys.exit(3)\n')
    with pytest.raises(RuntimeError, match='boom'):
        with NodeProcess(str(dead), node_name='dead', graph_node=rt.node):
            pass


def test_resolve_executable(ros_env: dict[str, str]) -> None:
    with pytest.raises(FileNotFoundError, match='not found'):
        resolve_executable('no_such_package_xyz', 'x')
    if INSTALL_PREFIX.is_dir():
        path = resolve_executable('sdp_ros', 'sdp-replay')
        assert path == INSTALL_PREFIX / 'lib' / 'sdp_ros' / 'sdp-replay'
        with pytest.raises(FileNotFoundError):
            resolve_executable('sdp_ros', 'no_such_exe')


@pytest.mark.timeout(60)
def test_replay_720p_all_frames_arrive(ros_context: RosTestContext,
                                       tmp_path: Path) -> None:
    """ZED-size frames (bgra8 3.7 MB + 32FC1 3.7 MB) at rate 1.0: nothing lost."""
    rt = ros_context
    n = 15
    path = make_tiny_bag(tmp_path / 'hd', 'zed', n_frames=n, width=1280, height=720)
    col = OutputCollector(rt.node, {ZT['color']: Image, ZT['depth']: Image},
                          qos=qos_profile_sensor_data)
    t0 = time.monotonic()
    with _Replayer(rt, path, rate=1.0) as rp:
        col.wait_for({ZT['color']: n, ZT['depth']: n}, timeout=20, executor=rt.executor)
    stats = rp.join()
    rt.spin_until(lambda: False, 0.3)
    got_c, got_d = col.count(ZT['color']), col.count(ZT['depth'])
    print(f'720p replay: sent {stats.published[ZT["color"]]}+{stats.published[ZT["depth"]]}, '
          f'received {got_c}+{got_d} in {time.monotonic() - t0:.2f} s')
    assert (got_c, got_d) == (n, n)
    assert [_stamp(m) for m in col.messages(ZT['color'])] == _bag_stamps(path, ZT['color'])
    assert col.messages(ZT['depth'])[0].height == 720


@pytest.mark.timeout(60)
def test_replay_into_passthrough_node(ros_context: RosTestContext, tiny_zed: Path,
                                      tmp_path: Path) -> None:
    """Harness end to end: NodeProcess(passthrough_node) <- replay; outputs keep the stamps."""
    if not (REPO_ROOT / 'sdp_ros' / 'nodes' / 'passthrough_node.py').is_file():
        pytest.skip('passthrough_node not available')
    rt = ros_context
    # reliable, like the node's output publishers: nothing is lost between node and test
    col = OutputCollector(rt.node, {'/pt/color': Image, '/pt/depth': Image})
    diag = NodeDiagnostics(rt, '/pt')
    remaps = ['-r', '__node:=pt', '-r', f'color/image:={ZT["color"]}', '-r',
              f'depth/image:={ZT["depth"]}', '-r', f'color/camera_info:={ZT["color_info"]}',
              '-r', '~/color:=/pt/color', '-r', '~/depth:=/pt/depth',
              '-p', 'diagnostics_period_s:=0.2']
    expected = _bag_stamps(tiny_zed, ZT['color'])
    with NodeProcess('sdp_ros.nodes.passthrough_node', args=remaps,
                     graph_node=rt.node, log_path=tmp_path / 'pt.log') as proc:
        assert col.wait_for_publishers(timeout=10, executor=rt.executor), proc.output()
        with _Replayer(rt, tiny_zed, rate=1.0, topics=[ZT['color'], ZT['depth'],
                                                       ZT['color_info']]) as rp:
            # the last frame is never replaced in the node's one-slot mailbox: it comes out
            col.wait_for(lambda c: any(_stamp(m) == expected[-1]
                                       for m in c.messages('/pt/depth')),
                         timeout=15, executor=rt.executor)
        rp.join()
        counters = diag.wait_accounted(len(expected))
        rt.spin_until(lambda: False, 0.3)
    got = [_stamp(m) for m in col.messages('/pt/color')]
    # the node runs a latest-frame worker and may skip (count) a frame under load, never
    # reorder: every frame that reached it is processed or dropped as stale, each processed
    # one comes out
    assert counters['processed'] == len(got) and got[-1] == expected[-1], \
        (counters, got, proc.output()[-2000:])
    assert got == sorted(got) and set(got) <= set(expected)
    assert [_stamp(m) for m in col.messages('/pt/depth')] == got
    assert col.messages('/pt/color')[0].encoding == 'bgr8'


class _FakePub:
    def __init__(self) -> None:
        self.count = 0

    def get_subscription_count(self) -> int:
        return self.count


class _FakeGraph:
    """``get_subscriptions_info_by_topic`` of a graph: topic -> [(namespace, node name)]."""

    def __init__(self) -> None:
        self.subs: dict[str, list[tuple[str, str]]] = {}

    def get_subscriptions_info_by_topic(self, topic: str) -> list:
        from types import SimpleNamespace
        return [SimpleNamespace(node_namespace=ns, node_name=n)
                for ns, n in self.subs.get(topic, [])]


def test_wait_holds_until_every_subscribing_node_has_all_its_inputs() -> None:
    """A node seen on colour and depth but matched only on colour holds the replay; a node whose
    name is not discovered yet too; a colour-only node does not wait for depth."""
    from sdp_ros.tools.replay import _wait_for_subscribers
    graph, pubs = _FakeGraph(), {'/c': _FakePub(), '/d': _FakePub()}
    graph.subs = {'/c': [('/', 'sdp_node')], '/d': [('/', 'sdp_node')]}
    pubs['/c'].count = 1  # depth not matched yet
    t0 = time.monotonic()
    matched, nodes = _wait_for_subscribers(graph, pubs, {}, ['/c', '/d'], False, 0.3, 0.05, None)
    assert time.monotonic() - t0 >= 0.3  # waited the whole timeout
    pubs['/d'].count = 1
    matched, nodes = _wait_for_subscribers(graph, pubs, {}, ['/c', '/d'], False, 5.0, 0.05, None)
    assert matched == {'/c', '/d'} and nodes == ['/sdp_node']
    graph.subs['/c'].append(('/', '_NODE_NAME_UNKNOWN_'))  # its match count is still 1
    t0 = time.monotonic()
    _wait_for_subscribers(graph, pubs, {}, ['/c', '/d'], False, 0.3, 0.05, None)
    assert time.monotonic() - t0 >= 0.3
    graph.subs = {'/c': [('/', 'people_detector')]}
    pubs['/d'].count = 0
    t0 = time.monotonic()
    matched, nodes = _wait_for_subscribers(graph, pubs, {}, ['/c', '/d'], False, 5.0, 0.05, None)
    assert matched == {'/c'} and nodes == ['/people_detector'] and time.monotonic() - t0 < 2.0
    t0 = time.monotonic()  # two nodes asked for, one there: waits
    _wait_for_subscribers(graph, pubs, {}, ['/c', '/d'], False, 0.3, 0.05, None, wait_nodes=2)
    assert time.monotonic() - t0 >= 0.3


@pytest.mark.timeout(60)
def test_replay_refuses_a_named_topic_of_an_unknown_type(ros_context: RosTestContext,
                                                         tmp_path: Path) -> None:
    from support.driver_bags import write_driver_bag
    bag = write_driver_bag(tmp_path / 'rs', 'realsense', n_frames=2)
    with pytest.raises(bag_messages.BagError, match='tf2_msgs/msg/TFMessage is not installed'):
        with _Replayer(ros_context, bag, topics=['/tf_static'], wait_for_subscribers_s=0):
            pass
    with _Replayer(ros_context, bag, wait_for_subscribers_s=0, rate=None) as rp:
        pass
    stats = rp.join()
    assert stats.skipped == {'/tf_static': 'tf2_msgs/msg/TFMessage'}
    assert '/tf_static' not in stats.published and stats.published['/camera/camera/imu'] > 0
