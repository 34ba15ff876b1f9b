"""Real-recording layouts through sdp-process and sdp-replay (issue 22): bags written with plain
``rosbags`` calls in the driver layout (colour + camera_info, aligned depth + camera_info,
``/tf_static`` transient-local, an IMU at 200 Hz, the driver's QoS), depth at half the colour
rate with jittered stamps, a chain of nodes into one MCAP, a looped bag through every node."""
from __future__ import annotations

from collections import Counter
from pathlib import Path
import subprocess
import sys
import time

import pytest
from support.driver_bags import DRIVER_TOPICS, IMU_HZ, write_driver_bag
from support.harness import stamp_of, stats_from_log

from sdp_ros.data import bags
from sdp_ros.tools.process_inputs import (
    NodeSpec,
    header_stamp,
    node_name,
    plan_frames,
    plan_inputs,
    plan_lines,
)

RS = DRIVER_TOPICS['realsense']
ZED = DRIVER_TOPICS['zed']


@pytest.fixture(scope='module')
def half_rate_zed(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """20 colour frames at 30 Hz, depth on every second one, stamps jittered by up to 5 ms."""
    return write_driver_bag(tmp_path_factory.mktemp('drv') / 'zed_half', 'zed', n_frames=20,
                            fps=30.0, depth_every=2, jitter_ms=5.0, seed=3)


@pytest.fixture(scope='module')
def realsense_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_driver_bag(tmp_path_factory.mktemp('drv') / 'rs', 'realsense', n_frames=10,
                            fps=15.0)


def _stamps(bag: Path, topic: str) -> list[int]:
    return [header_stamp(d) for _, _, _, d in bags.read_messages(bag, [topic])]


# ------------------------------------------------------------------ the bags themselves


def test_driver_bag_layout_and_qos(realsense_bag: Path) -> None:
    from rosbags.rosbag2 import Reader
    with Reader(realsense_bag) as reader:
        conns = {c.topic: c for c in reader.connections}
        counts = Counter(c.topic for c, _, _ in reader.messages())
    assert set(conns) == {*RS[:5], '/tf_static'}
    tf_qos = conns['/tf_static'].ext.offered_qos_profiles[0]
    assert tf_qos.durability.name == 'TRANSIENT_LOCAL'
    assert conns[RS[0]].ext.offered_qos_profiles[0].reliability.name == 'BEST_EFFORT'
    assert counts[RS[0]] == counts[RS[2]] == 10 and counts['/tf_static'] == 1
    assert counts[RS[4]] == int(9 / 15.0 * IMU_HZ) + 1  # 200 Hz over the 0.6 s span


# ------------------------------------------------------------------ pairing like the nodes


def test_half_rate_depth_pairs_each_depth_once(half_rate_zed: Path) -> None:
    info = bags.bag_info(half_rate_zed)
    inputs = plan_inputs(info.topics)
    assert (inputs.color, inputs.depth, inputs.info) == (ZED[0], ZED[2], ZED[1])
    plan = plan_frames(half_rate_zed, inputs)
    colors, depths = _stamps(half_rate_zed, ZED[0]), _stamps(half_rate_zed, ZED[2])
    assert (plan.color_count, plan.depth_count) == (20, 10)
    assert len(plan.frames) == 10 and plan.unused_depth == 0
    assert [f.depth_stamp for f in plan.frames] == depths  # each depth once, in order
    assert [f.stamp for f in plan.frames] == colors[::2]  # with the colour frame it was taken
    assert plan.unpaired_color == colors[1::2]
    for f in plan.frames:
        assert [t for t, _ in f.parts] == [ZED[1], ZED[2], ZED[0]]  # info, depth, colour


def test_pairing_follows_the_node_slop(half_rate_zed: Path) -> None:
    inputs = plan_inputs(bags.bag_info(half_rate_zed).topics)
    exact = plan_frames(half_rate_zed, inputs, exact_sync=True)
    assert exact.frames == [] and len(exact.unpaired_color) == 20  # jittered: none identical
    tight = plan_frames(half_rate_zed, inputs, slop_s=0.002)
    assert all(abs(f.stamp - f.depth_stamp) <= 2_000_000 for f in tight.frames)
    assert 0 < len(tight.frames) < 10
    assert len(tight.frames) + len(tight.unpaired_color) == 20


def test_sync_settings_from_node_args() -> None:
    from sdp_ros.tools.process import sync_settings
    assert sync_settings([]) == {'slop_s': 0.05, 'queue_size': 10, 'exact_sync': False}
    got = sync_settings(['-p', 'slop_s:=0.01', '-p', 'queue_size:=3', '-p', 'exact_sync:=true',
                         '-r', 'slop_s:=9'])
    assert got == {'slop_s': 0.01, 'queue_size': 3, 'exact_sync': True}


def test_node_spec_and_plan_lines(half_rate_zed: Path) -> None:
    spec = NodeSpec.parse('people_detector -p input_mode:=rois -r __node:=det')
    assert spec.exe == 'people_detector' and spec.args[:2] == ('-p', 'input_mode:=rois')
    assert node_name(spec) == 'det' and node_name(NodeSpec.parse('sdp_node')) == 'sdp_node'
    assert NodeSpec.parse('sdp_ros/sdp_node --ros-args -p a:=1').args == ('-p', 'a:=1')
    inputs = plan_inputs(bags.bag_info(half_rate_zed).topics)
    lines = plan_lines(inputs, plan_frames(half_rate_zed, inputs), [spec],
                       {'det': '/x/det.log'}, 'camera preset zed (detected)')
    text = '\n'.join(lines)
    assert 'camera preset zed (detected)' in text and ZED[0] in text and ZED[2] in text
    assert '20 colour, 10 depth -> 10 frame(s); 10 colour frame(s) without' in text
    assert 'det log (its warnings): /x/det.log' in text


# ------------------------------------------------------------------ live: sdp-process


def _process(args: list[str], timeout: float = 240) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, '-m', 'sdp_ros.tools.process', '--no-progress',
                           *args], capture_output=True, text=True, timeout=timeout)


def test_help_mentions_ros_args_and_chains() -> None:
    out = _process(['--help'], timeout=60).stdout
    assert '--ros-args' in out and '--node sdp_node --node' in out


@pytest.mark.ros
@pytest.mark.timeout(240)
def test_half_rate_depth_bag_through_sdp_process(ros_env, half_rate_zed: Path,
                                                 tmp_path: Path) -> None:
    # A frame waiting for its timeout would make the run exit 1: the timeout is short.
    out = tmp_path / 'o.mcap'
    r = _process(['--bag', str(half_rate_zed), '--node', 'sdp_node', '--out', str(out),
                  '--timeout', '8', '--summary-json', str(tmp_path / 's.json')])
    assert r.returncode == 0, r.stdout + r.stderr
    assert 'camera preset zed (detected)' in r.stdout
    assert '20 colour, 10 depth -> 10 frame(s)' in r.stdout
    assert "frames fed 10, with every node's outputs 10" in r.stdout
    assert 'not fed: 10 colour frame(s) without a depth partner' in r.stdout
    log = tmp_path / 'o.sdp_node.log'
    assert f'sdp_node log: {log}' in r.stdout and log.is_file()
    assert 'out of order' not in log.read_text()
    depth = _stamps(half_rate_zed, ZED[2])
    colors = _stamps(half_rate_zed, ZED[0])
    got = sorted(_stamps(out, '/sdp_node/rois'))
    assert got == colors[::2] and len(depth) == 10


@pytest.mark.ros
@pytest.mark.timeout(300)
@pytest.mark.parametrize('mode', ['rois', 'crops'])
def test_chain_sdp_then_detector_into_one_mcap(ros_env, half_rate_zed: Path, tmp_path: Path,
                                               mode: str) -> None:
    out = tmp_path / 'chain.mcap'
    r = _process(['--bag', str(half_rate_zed), '--node', 'sdp_node', '--node',
                  f'people_detector -p input_mode:={mode}', '--out', str(out), '--timeout', '8'])
    assert r.returncode == 0, r.stdout + r.stderr
    want = _stamps(half_rate_zed, ZED[0])[::2]
    assert sorted(_stamps(out, '/sdp_node/rois')) == want
    assert sorted(_stamps(out, '/people_detector/detections')) == want
    assert (tmp_path / 'chain.people_detector.log').is_file()


@pytest.mark.ros
@pytest.mark.timeout(120)
def test_detector_reading_rois_without_sdp_is_refused(ros_env, half_rate_zed: Path,
                                                      tmp_path: Path) -> None:
    t0 = time.monotonic()
    r = _process(['--bag', str(half_rate_zed), '--node', 'people_detector -p input_mode:=rois',
                  '--out', str(tmp_path / 'o.mcap'), '--timeout', '30'])
    assert r.returncode == 2, r.stdout + r.stderr
    assert 'people_detector reads /rois, which no earlier node publishes' in r.stderr
    assert time.monotonic() - t0 < 60  # refused up front, not 30 s per frame


# ------------------------------------------------------------------ live: sdp-replay


@pytest.mark.ros
@pytest.mark.timeout(240)
def test_replay_driver_bag_looped_into_four_nodes(ros_context, realsense_bag: Path,
                                                  tmp_path: Path) -> None:
    """The RealSense-layout bag (with /tf_static, whose type is not installed here, and the
    IMU) replayed twice (--loop 2: the stamps go back 0.6 s, less than the old 1 s reset
    threshold) into four nodes started together, as a launch file does: every node processes
    every frame of both passes."""
    from vision_msgs.msg import Detection2DArray

    from sdp_ros.messages.topics import camera_ros_args
    from sdp_ros.tools.frame_outputs import RGBD_NODES, output_topic
    from sdp_ros.tools.node_process import NodeProcess
    from sdp_ros.tools.ros_context import OutputCollector
    rt = ros_context
    nodes = [n for n in RGBD_NODES if n != 'passthrough_node'] + ['people_detector']
    outputs = {output_topic(n): Detection2DArray for n in nodes}
    col = OutputCollector(rt.node, outputs)
    procs = []
    for n in nodes:
        args = ['-r', f'image:={RS[0]}'] if n == 'people_detector' else \
            camera_ros_args('realsense')
        procs.append(NodeProcess(f'sdp_ros/{n}', args=args, wait=False,
                                 log_path=tmp_path / f'{n}.log'))
    try:
        for p in procs:
            p.start()
        # our collector must have matched every node's output before the first frame, or the
        # first outputs (volatile) are lost to it while the nodes did publish them
        assert col.wait_for_publishers(timeout=60.0, executor=rt.executor)
        r = subprocess.run([sys.executable, '-m', 'sdp_ros.tools.replay', str(realsense_bag),
                            '--loop', '2', '--rate', '0.5', '--wait', '60', '--wait-nodes',
                            str(len(nodes))], capture_output=True, text=True, timeout=150)
        assert r.returncode == 0, r.stdout + r.stderr
        assert 'skipped /tf_static (tf2_msgs/msg/TFMessage: not installed here)' in r.stdout
        assert r.stdout.count('sdp-replay: skipped') == 1  # the IMU is replayed
        want = _stamps(realsense_bag, RS[0]) * 2
        col.wait_for({output_topic('sdp_node'): len(want)}, timeout=30, executor=rt.executor)
        # the slower nodes may still be finishing their last frames: wait until no output
        # arrives for 2 s (at most 30 s), so that every published output is counted
        last, quiet_since, deadline = -1, time.monotonic(), time.monotonic() + 30.0
        while time.monotonic() < deadline and time.monotonic() - quiet_since < 2.0:
            rt.spin_once(0.1)
            if col.count() != last:
                last, quiet_since = col.count(), time.monotonic()
        got = {t: [stamp_of(m) for m in col.messages(t)] for t in outputs}
    finally:
        for p in procs:
            p.stop()
        col.destroy()
    assert got[output_topic('sdp_node')][-1] == want[-1], r.stdout  # the second pass ran
    for n in nodes:
        stats = stats_from_log((tmp_path / f'{n}.log').read_text(), n)
        # every frame of both passes that reached a node was paired and processed by it (or
        # skipped to a newer pair by its one-frame mailbox), none dropped for its stamp; the
        # inputs are best effort, as from a driver, so a loaded machine may lose one frame
        # (a lost colour or a lost depth message leaves one frame unpaired)
        formed = stats['received'] if n == 'people_detector' else stats['pairs']
        assert len(want) - 2 <= formed <= len(want), (n, stats)
        assert stats['processed'] + stats.get('dropped_stale', 0) == formed, (n, stats)
        assert len(got[output_topic(n)]) == stats['processed'], (n, stats)
        assert set(got[output_topic(n)]) <= set(want)
        if n != 'people_detector':
            assert stats['sync_time_resets'] == 1 and stats['sync_dropped_out_of_order'] == 0
            assert 'synchronizer reset' in (tmp_path / f'{n}.log').read_text(), n


# ------------------------------------------------------------------ both ZED generations


def test_both_zed_wrapper_generations_are_detected(tmp_path: Path) -> None:
    from sdp_ros.messages.topics import CAMERA_PRESETS, camera_ros_args
    from sdp_ros.tools.process_inputs import CAMERAS, detect_camera
    assert {'zed', 'zed_legacy'} <= set(CAMERAS)
    for camera in ('zed', 'zed_legacy'):
        bag = write_driver_bag(tmp_path / camera, camera, n_frames=2)
        topics = bags.bag_info(bag).topics
        assert detect_camera(topics) == camera
        color, info, depth = DRIVER_TOPICS[camera][:3]
        for plan in (plan_inputs(topics), plan_inputs(topics, camera=camera)):
            assert (plan.color, plan.info, plan.depth) == (color, info, depth)
        args = camera_ros_args(camera)
        assert f'color/image:={color}' in args and f'depth/image:={depth}' in args
        assert CAMERA_PRESETS[camera].absolute()['color/camera_info'] == info
    with pytest.raises(bags.BagError, match='no zed_legacy colour topic'):
        plan_inputs(bags.bag_info(tmp_path / 'zed').topics, camera='zed_legacy')
