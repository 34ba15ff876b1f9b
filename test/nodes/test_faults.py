"""Faults: synchronizer under drops + jitter, runtime parameter changes, SIGINT / SIGTERM
shutdown, publishers that disappear and come back, load bursts at 720p, corrupt bags given to
the CLIs, and a short soak.

Live tests run one node process per RGB-D node of :data:`sdp_ros.entry_points.NODES`.
"""
from __future__ import annotations

import json
import os
from pathlib import Path
import shutil
import signal
import subprocess
import sys
import time
from typing import Any

import numpy as np
import pytest
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import DescribeParameters, GetParameters, ListParameters, SetParameters
from rclpy.parameter import parameter_value_to_python
from support.harness import stamp_of
from support.live_node import RGBD_NODES, LiveNode, camera_info, good_color, good_depth, header
from support.scenes import make_tiny_bag

from sdp_ros.data.synth_tiny import tiny_scene
from sdp_ros.messages import image_io
from sdp_ros.messages.sync import ApproximateTimeSynchronizer
from sdp_ros.tools.ros_context import RosTestContext

REPO = Path(__file__).resolve().parents[2]
MS = 1_000_000


# --------------------------------------------------------------------------- synchronizer


def faulty_streams(n_frames: int, period_ns: int, jitter_ms: float, drop_p: float, seed: int,
                   transport_ms: float, both: bool = True) -> list[tuple[int, int, Any]]:
    """Colour and depth frame k stamped k * period with independent +-jitter on both streams
    (``both``) or on depth only (relative jitter), each message dropped with probability
    ``drop_p`` (independently per stream), and arrival order shuffled by a random transport
    delay in [0, transport_ms). Items are ``(stream, k, stamp)``."""
    rng = np.random.default_rng(seed)
    events = []
    for k in range(n_frames):
        for s in (0, 1):
            if rng.random() < drop_p:
                continue
            jitter = int(rng.uniform(-jitter_ms, jitter_ms) * MS) if both or s == 1 else 0
            stamp = 10**12 + k * period_ns + jitter
            arrival = stamp + int(rng.uniform(0, transport_ms) * MS)
            events.append((arrival, s, stamp, (s, k, stamp)))
    events.sort()
    return [(s, stamp, item) for _, s, stamp, item in events]


@pytest.mark.parametrize('seed', [11, 12, 13, 14, 15])
@pytest.mark.parametrize(('rate_hz', 'both'), [(10.0, True), (12.0, True), (15.0, False)])
def test_sync_drops_and_jitter(seed: int, rate_hz: float, both: bool) -> None:
    # 10 % drops per stream, +-20 ms jitter, slop 50 ms, arrival reordered by up to 30 ms of
    # transport delay. At 12 Hz with jitter on both streams a true pair can be 40 ms apart and
    # frame k of one stream 43 ms from frame k+-1 of the other; at 15 Hz the relative jitter
    # puts wrong neighbours 47 ms apart, inside the slop. (15 Hz with +-20 ms on *both* streams
    # -- true pairs up to 40 ms, wrong ones from 27 ms -- is ambiguous for any greedy
    # matcher: docs/results/reliability.md.)
    period = int(round(1e9 / rate_hz))
    events = faulty_streams(3000, period, 20.0, 0.10, seed, transport_ms=30.0, both=both)
    slop_s = 0.05
    sets: list[tuple[Any, ...]] = []
    sync = ApproximateTimeSynchronizer(2, queue_size=10, slop_s=slop_s, callback=sets.append)
    for s, stamp, item in events:
        sync.add(s, stamp, item)
        assert max(sync.queue_lengths()) <= 10
    present: dict[int, int] = {}
    for _, _, (_, k, _) in events:
        present[k] = present.get(k, 0) + 1
    available = sum(v == 2 for v in present.values())
    true = sum(a[1] == b[1] for a, b in sets)
    assert len(sets) > 0.75 * 3000
    assert true >= 0.99 * len(sets), (true, len(sets))
    assert true >= 0.97 * available, (true, available)
    assert all(abs(a[2] - b[2]) <= slop_s * 1e9 for a, b in sets)
    assert sync.stats['dropped_unmatched'] > 0


# --------------------------------------------------------------------------- parameters


def _call(rt: RosTestContext, client: Any, request: Any) -> Any:
    assert client.wait_for_service(timeout_sec=20.0)
    future = client.call_async(request)
    assert rt.spin_until(future.done, timeout=20.0)
    return future.result()


def _pvalue(value: Any) -> ParameterValue:
    if isinstance(value, bool):
        return ParameterValue(type=ParameterType.PARAMETER_BOOL, bool_value=value)
    if isinstance(value, int):
        return ParameterValue(type=ParameterType.PARAMETER_INTEGER, integer_value=value)
    if isinstance(value, float):
        return ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=value)
    return ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=value)


class Params:
    def __init__(self, ln: LiveNode) -> None:
        self.ln = ln
        base = f'{ln.ns}/{ln.node}'
        n = ln.rt.node
        self.set_c = n.create_client(SetParameters, f'{base}/set_parameters')
        self.get_c = n.create_client(GetParameters, f'{base}/get_parameters')
        self.list_c = n.create_client(ListParameters, f'{base}/list_parameters')
        self.desc_c = n.create_client(DescribeParameters, f'{base}/describe_parameters')

    def set(self, name: str, value: Any) -> Any:
        req = SetParameters.Request(parameters=[Parameter(name=name, value=_pvalue(value))])
        return _call(self.ln.rt, self.set_c, req).results[0]

    def get(self, name: str) -> Any:
        res = _call(self.ln.rt, self.get_c, GetParameters.Request(names=[name]))
        return parameter_value_to_python(res.values[0])

    def names(self) -> list[str]:
        return list(_call(self.ln.rt, self.list_c, ListParameters.Request()).result.names)

    def describe(self, names: list[str]) -> list[Any]:
        return list(_call(self.ln.rt, self.desc_c,
                          DescribeParameters.Request(names=names)).descriptors)


def check_runtime_parameters(ln: LiveNode) -> None:
    p = Params(ln)
    names = [n for n in p.names() if not n.startswith('qos_overrides') and n != 'use_sim_time']
    assert {'slop_s', 'require_same_frame_id'} <= set(names)
    # Invalid values: every ranged parameter beyond its range, and a wrong type; each rejected
    # with a reason and the old value kept.
    rejected = 0
    for d in p.describe(names):
        if d.read_only:
            continue
        old = p.get(d.name)
        bad: list[Any] = []
        if d.floating_point_range:
            bad = [float(d.floating_point_range[0].to_value) + 1.0, float('nan'), 'text']
        elif d.integer_range:
            bad = [int(d.integer_range[0].to_value) + 1, 0.5]
        elif d.type == ParameterType.PARAMETER_STRING and d.additional_constraints:
            bad = ['no_such_choice']
        for value in bad:
            res = p.set(d.name, value)
            assert not res.successful, (d.name, value)
            assert res.reason, (d.name, value)
            got = p.get(d.name)
            assert got == old or (got != got and old != old), (d.name, value, got, old)
            rejected += 1
    assert rejected >= 3
    # A value in range that the algorithm config refuses (node-specific).
    refused = {'saliency_node': ('phi', 0.0, 'phi')}
    if ln.node in refused:
        name, value, word = refused[ln.node]
        old = p.get(name)
        res = p.set(name, value)
        assert not res.successful and word in res.reason, res.reason
        assert p.get(name) == old
    # Read-only parameters cannot change.
    res = p.set('queue_size', 3)
    assert not res.successful
    assert p.get('queue_size') == 10

    # Valid updates take effect on the next frame.
    assert p.set('require_same_frame_id', False).successful
    assert p.get('require_same_frame_id') is False
    s = ln.next_stamp()
    ln.publish(good_color(s), good_depth(s, frame_id='another_frame'))
    ln.wait_output(s)  # processed although the frame_ids differ
    assert p.set('require_same_frame_id', True).successful
    before = ln.fresh_counters().get('dropped_frame_id_mismatch', 0)
    s = ln.next_stamp()
    ln.publish(good_color(s), good_depth(s, frame_id='another_frame'))
    ln.wait_counters(lambda c: c.get('dropped_frame_id_mismatch', 0) > before)
    # slop_s: a pair 30 ms apart is matched with slop 50 ms but not with slop 10 ms.
    assert p.set('slop_s', 0.01).successful
    s = ln.next_stamp()
    ln.publish(good_color(s), good_depth(s + 30 * MS))
    s2 = ln.good_pair()
    ln.wait_output(s2)
    assert not ln.outputs(s)
    assert p.set('slop_s', 0.05).successful
    assert p.get('slop_s') == pytest.approx(0.05)
    s = ln.next_stamp()
    ln.publish(good_color(s), good_depth(s + 30 * MS))
    # The pair is emitted once the next colour message shows no better partner is coming
    # (sending the whole next pair at once would replace it in the one-slot mailbox).
    s2 = ln.next_stamp()
    ln.publish(good_color(s2), None)
    ln.wait_output(s)
    ln.publish(None, good_depth(s2))
    ln.wait_output(s2)
    # Node-specific parameters change the very next detection list.
    for sets, expect in NODE_EFFECTS.get(ln.node, []):
        before_rows = _rows(ln.wait_output(ln.good_pair()))
        for name, value in sets:
            assert p.set(name, value).successful, name
            assert p.get(name) == value
        after_rows = _rows(ln.wait_output(ln.good_pair()))
        assert expect(before_rows, after_rows), (ln.node, sets, before_rows, after_rows)


def _rows(msg: Any) -> int:
    return len(msg.detections)


#: node -> [(parameters to set, predicate(rows before, rows after))] on the 64x48 test frame.
NODE_EFFECTS: dict[str, list[tuple[list[tuple[str, Any]], Any]]] = {
    'saliency_node': [([('max_foci', 1)], lambda b, a: b > 1 and a == 1)],
    'discovery_node': [([('work_scale', 1.0), ('felz_scale', 1.0)], lambda b, a: a > b),
                       ([('top_n', 1)], lambda b, a: b > 1 and a == 1)],
    'sdp_node': [([('min_height_px', 1), ('min_width_px', 1), ('gamma', 1)],
                  lambda b, a: a > b)],
}


# --------------------------------------------------------------------------- live faults


def check_reconnect(ln: LiveNode) -> None:
    """The test's publishers disappear and come back; the node picks them up again."""
    ln.destroy_publishers()
    t_end = time.monotonic() + 30
    sub = ln.rt.node.get_publishers_info_by_topic(f'{ln.ns}/color/image')
    while sub and time.monotonic() < t_end:
        ln.rt.spin_once(0.05)
        sub = ln.rt.node.get_publishers_info_by_topic(f'{ln.ns}/color/image')
    ln.rt.spin_until(lambda: False, timeout=1.0)
    ln.make_publishers()
    ln.warm_up(timeout=60.0)
    for _ in range(3):  # and keeps going
        ln.wait_output(ln.good_pair())


def check_load_burst(ln: LiveNode) -> None:
    """10 frames at 720p back to back: the node drops the stale ones (dropped_stale) instead of
    queueing them, so the last frame's latency stays near one processing time."""
    _, gen = tiny_scene(n_frames=1, width=1280, height=720)
    f = next(gen)

    def pair(stamp: int) -> tuple[Any, Any]:
        return (image_io.bgr_to_image(f.color_bgr, header(stamp)),
                image_io.float32_to_image(f.depth_m, header(stamp)))
    ln.send_info(camera_info(ln.stamp, fx=0.9 * 1280, fy=0.9 * 1280, width=1280, height=720))
    out_records = ln.collector.by_topic[ln.out_topic]

    def latency(stamp: int, t_pub: float) -> float:
        ln.wait_output(stamp, timeout=60.0)
        rec = next(r for r in out_records if stamp_of(r.msg) == stamp)
        return rec.recv_time - t_pub
    singles = []
    for _ in range(3):
        s = ln.next_stamp()
        c, d = pair(s)
        ln.publish(c, d)
        singles.append(latency(s, time.monotonic()))
    for attempt in range(2):
        c0 = ln.fresh_counters()
        msgs = []
        for _ in range(10):
            s = ln.next_stamp()
            msgs.append((s, *pair(s)))
        t_pub = 0.0
        for _, c, d in msgs:
            ln.publish(c, d)
            t_pub = time.monotonic()
        # The last frame is never replaced in the mailbox, so it comes out -- unless
        # best-effort DDS lost it before the node (10 x 2.7 MB back to back on a loaded
        # machine), which the node's counters show; then the burst is sent once more.
        if ln.collector.wait_for(lambda c, s=msgs[-1][0]: bool(ln.outputs(s)), timeout=30.0):
            break
        c = ln.fresh_counters()
        assert attempt == 0 and (c['received_color'] - c0['received_color'] < 10
                                 or c['received_depth'] - c0['received_depth'] < 10), (c0, c)
    last = latency(msgs[-1][0], t_pub)
    c1 = ln.fresh_counters()
    pairs = c1['pairs'] - c0['pairs']
    processed = c1['processed'] - c0['processed']
    stale = c1['dropped_stale'] - c0['dropped_stale']
    assert processed + stale == pairs, (c0, c1)  # nothing queued or lost unaccounted
    assert processed >= 1
    one = max(singles)
    if min(singles) > 0.1:  # clearly slower than the burst: it must have dropped frames
        assert stale >= 1, (singles, c0, c1)
    # Queueing all 10 would cost ~10 processing times; the one-slot mailbox at most ~2.
    assert last <= 3.0 * one + 0.5, (last, singles)


#: A node must exit this soon after SIGINT / SIGTERM: ros2 launch's default ``sigterm_timeout``,
#: after which it escalates (SIGTERM, then SIGKILL). By design a node exits within the 2 s it
#: gives its worker to finish the frame in hand (``RgbdNodeBase.destroy_node``) plus teardown,
#: which on a loaded 2-core machine can take more than 2 s for a 720p frame of the slowest node
#: (docs/results/reliability.md). A hang, or a join without timeout on a stuck worker, fails.
SHUTDOWN_BOUND_S = 5.0


def signal_and_check(ln: LiveNode, sig: int,
                     forbidden: tuple[str, ...] = ('Traceback',)) -> None:
    """Send ``sig`` to the node; it must exit cleanly within :data:`SHUTDOWN_BOUND_S` with none
    of ``forbidden`` in its log."""
    try:
        proc = ln.proc.proc  # type: ignore[union-attr]
        assert proc is not None
        t0 = time.monotonic()
        proc.send_signal(sig)
        code = proc.wait(timeout=10.0)
        took = time.monotonic() - t0
    finally:
        ln.stop()
    log = ln.log()
    assert took < SHUTDOWN_BOUND_S, (took, log[-2000:])
    assert code in (0, -sig, 128 + sig), (code, log[-6000:])
    for bad in forbidden:
        assert bad not in log, log[-3000:]


@pytest.mark.timeout(300)
@pytest.mark.parametrize('node', RGBD_NODES)
def test_live_faults_then_sigint(ros_env, node: str) -> None:
    ns = f'/faults_{os.getpid()}'
    with RosTestContext(f'faults_probe_{node}') as rt:
        ln = LiveNode(rt, node, ns).start()
        try:
            ln.warm_up()
            check_runtime_parameters(ln)
            check_reconnect(ln)
            check_load_burst(ln)
            assert ln.proc is not None and ln.proc.running()
            # SIGINT while frames are arriving.
            for _ in range(3):
                ln.good_pair()
        except BaseException:
            ln.stop()
            raise
        signal_and_check(ln, signal.SIGINT)


@pytest.mark.timeout(120)
@pytest.mark.parametrize('node', RGBD_NODES)
def test_sigterm_shuts_down_cleanly(ros_env, node: str) -> None:
    ns = f'/term_{os.getpid()}'
    with RosTestContext(f'term_probe_{node}') as rt:
        ln = LiveNode(rt, node, ns).start()
        try:
            ln.warm_up()
            ln.good_pair()
        except BaseException:
            ln.stop()
            raise
        signal_and_check(ln, signal.SIGTERM)


@pytest.mark.timeout(120)
@pytest.mark.parametrize('node', RGBD_NODES)
def test_sigint_while_processing_is_quiet(ros_env, node: str) -> None:
    """SIGINT while the worker is inside ``process()`` (a 720p frame): the worker must not
    report the publishes that fail because the context is gone as processing errors."""
    ns = f'/busy_{os.getpid()}'
    _, gen = tiny_scene(n_frames=1, width=1280, height=720)
    f = next(gen)
    with RosTestContext(f'busy_probe_{node}') as rt:
        ln = LiveNode(rt, node, ns).start()
        try:
            ln.warm_up()
            ln.send_info(camera_info(ln.stamp, fx=0.9 * 1280, fy=0.9 * 1280, width=1280,
                                     height=720))
            c0 = ln.fresh_counters()
            s = ln.next_stamp()
            ln.publish(image_io.bgr_to_image(f.color_bgr, header(s)),
                       image_io.float32_to_image(f.depth_m, header(s)))
            ln.wait_counters(lambda c: c.get('pairs', 0) > c0['pairs'], timeout=30)
        except BaseException:
            ln.stop()
            raise
        signal_and_check(ln, signal.SIGINT, ('Traceback', 'processing failed',
                                             'context is invalid', 'dropped_processing'))


@pytest.mark.timeout(120)
def test_sigint_during_input_stream_exits_cleanly(ros_env) -> None:
    """SIGINT while messages keep arriving (200 messages/s): the executor may be taking a
    message when the signal handler shuts the context down; the node must still exit with 0
    and no traceback. (The race is in run_node, shared by every node, so the pass-through is
    used, three times.)"""
    node = 'passthrough_node' if 'passthrough_node' in RGBD_NODES else RGBD_NODES[0]
    failures = []
    with RosTestContext('stream_probe') as rt:
        for trial in range(3):
            ln = LiveNode(rt, node, f'/stream_{os.getpid()}_{trial}').start()
            try:
                ln.warm_up()
                proc = ln.proc.proc  # type: ignore[union-attr]
                assert proc is not None
                t_sig = time.monotonic() + 0.3 + 0.07 * trial
                sent = False
                code = None
                t_end = time.monotonic() + 10.0
                while time.monotonic() < t_end:
                    ln.good_pair()
                    ln.rt.spin_once(0.005)
                    if not sent and time.monotonic() >= t_sig:
                        proc.send_signal(signal.SIGINT)
                        sent = True
                    if sent and proc.poll() is not None:
                        code = proc.returncode
                        break
            finally:
                ln.stop()
            log = ln.log()
            if code != 0 or 'Traceback' in log:
                failures.append(f'trial {trial}: exit {code}\n{log[-2500:]}')
    assert not failures, '\n'.join(failures)


# --------------------------------------------------------------------------- corrupt bags


def _damaged_bags(root: Path) -> dict[str, Path]:
    good = make_tiny_bag(root / 'good', style='zed', n_frames=6)
    mcap = next(good.glob('*.mcap'))
    out: dict[str, Path] = {}

    def copy(name: str) -> tuple[Path, Path]:
        dst = root / name
        shutil.copytree(good, dst)
        return dst, dst / mcap.name
    b, m = copy('truncated_half')
    data = m.read_bytes()
    m.write_bytes(data[:len(data) // 2])
    out['truncated_half'] = b
    b, m = copy('truncated_tail')
    m.write_bytes(data[:-40])
    out['truncated_tail'] = b
    b, m = copy('garbage_middle')
    blob = bytearray(data)
    mid = len(blob) // 2
    blob[mid - 2000:mid + 2000] = os.urandom(4000)
    m.write_bytes(bytes(blob))
    out['garbage_middle'] = b
    b, m = copy('not_mcap')
    m.write_bytes(b'this is not an mcap file\n' * 50)
    out['not_mcap'] = b
    b, m = copy('missing_storage')
    m.unlink()
    out['missing_storage'] = b
    b, _ = copy('bad_metadata')
    (b / 'metadata.yaml').write_text('rosbag2_bagfile_information: [unterminated\n')
    out['bad_metadata'] = b
    b, _ = copy('empty_metadata')
    (b / 'metadata.yaml').write_text('')
    out['empty_metadata'] = b
    out['no_such_dir'] = root / 'does_not_exist'
    return out


@pytest.fixture(scope='module')
def damaged_bags(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    return _damaged_bags(tmp_path_factory.mktemp('damaged'))


def _one_line_error(res: subprocess.CompletedProcess[str], prog: str) -> None:
    # ROS log lines of normal operation (e.g. sdp-replay's "no subscriber" warning) are fine.
    err = [line for line in res.stderr.splitlines()
           if line.strip() and not line.startswith(('[INFO]', '[WARN]'))]
    assert res.returncode != 0, (res.returncode, res.stdout, res.stderr)
    assert 'Traceback' not in res.stderr + res.stdout, res.stderr
    assert len(err) == 1, res.stderr
    assert err[0].startswith(f'{prog}: error: '), err


@pytest.mark.timeout(240)
def test_corrupt_bags_give_one_line_errors(ros_env, damaged_bags: dict[str, Path]) -> None:
    env = dict(os.environ)
    failures = []
    for name, bag in damaged_bags.items():
        for prog, cmd in (
                ('sdp-replay', [sys.executable, '-m', 'sdp_ros.tools.replay', str(bag), '--wait',
                                '0', '--fast']),
                ('sdp-evaluate', [sys.executable, '-m', 'sdp_ros.evaluation.cli', 'saliency',
                                  '--bag', str(bag), '--methods', 'full'])):
            res = subprocess.run(cmd, capture_output=True, text=True, timeout=100, env=env,
                                 cwd=str(REPO))
            try:
                _one_line_error(res, prog)
            except AssertionError as exc:
                failures.append(f'{prog} {name}: rc={res.returncode} {exc}\n'
                                f'stderr: {res.stderr[-1500:]}')
    assert not failures, '\n\n'.join(failures)


# --------------------------------------------------------------------------- soak (short)


@pytest.mark.timeout(180)
def test_soak_short_run_json(ros_env) -> None:
    node = 'passthrough_node' if 'passthrough_node' in RGBD_NODES else RGBD_NODES[0]
    cmd = [sys.executable, '-m', 'sdp_ros.tools.soak', '--node', node, '--frames', '150', '--rate',
           '15', '--width', '320', '--height', '240', '--json', '--quiet',
           '--max-rss-growth-mb', '50']
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=170, cwd=str(REPO))
    assert res.returncode in (0, 1), res.stderr
    lines = [line for line in res.stdout.splitlines() if line.strip()]
    assert len(lines) == 1, res.stdout
    s = json.loads(lines[0])
    assert s['node'] == node and s['frames_sent'] == 150
    assert (s['width'], s['height']) == (320, 240)
    assert s['outputs_received'] >= 120, s
    assert s['outputs_matched'] == s['outputs_received']
    lat = s['latency_ms']
    assert 0 < lat['p50'] <= lat['p90'] <= lat['p99'] <= lat['max'] < 5000
    assert s['rss_warmup_mb'] > 20 and s['rss_end_mb'] > 20
    assert isinstance(s['rss_growth_mb'], float)
    assert 'dropped_stale' in s['drops']
    assert all(isinstance(v, int) and v >= 0 for v in s['drops'].values())
    assert s['exit_code'] == 0 and not s['traceback_in_log']
    assert s['ok'] is (res.returncode == 0)
    assert s['ok'], s['failures']


def test_soak_rss_growth_uses_medians() -> None:
    from sdp_ros.tools.soak import percentile, rss_growth
    mb = 2**20
    flat = [(i, 100 * mb + (i % 3) * 10 * mb) for i in range(0, 1000, 10)]
    growth, _, _ = rss_growth(flat, warmup=100, n_frames=1000)
    assert abs(growth) < 10.5  # fluctuation, not growth
    leak = [(i, 100 * mb + i * 50 * 1024) for i in range(0, 1000, 10)]  # 50 kB / frame
    growth, base, tail = rss_growth(leak, warmup=100, n_frames=1000)
    assert growth > 30 and tail > base
    assert percentile([3.0, 1.0, 2.0], 50) == 2.0 and percentile([], 50) != percentile([], 50)
    assert percentile(list(map(float, range(1, 101))), 99) == 99.0
