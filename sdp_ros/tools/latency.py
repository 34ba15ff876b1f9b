"""Latency of node processes fed by a camera that this process plays.

Used by :mod:`sdp_ros.tools.benchmark`, :mod:`sdp_ros.tools.people_pipeline` and
``sdp-soak --stack``. This process is the camera: :class:`CameraFeed` publishes prepared
colour (bgra8, like the ZED) + depth (32FC1) (+ CameraInfo) messages at a fixed rate, stamping
each with ``time.time_ns()``; :class:`OutputTimes` notes when each output with that stamp
arrives. Node processes share the machine clock, so ``arrival - stamp`` is the end-to-end
latency (camera publish -> DDS -> node -> DDS -> this process).

:func:`measure_node_latency` runs one node (through :mod:`sdp_ros.tools.probes` ``stages``,
which notes where each frame's time goes inside the node) and :func:`measure_floor` the bare
subscriber (the floor: the same two messages delivered into an rclpy process that does
nothing with them). Both report medians over the timed frames and the node process's CPU
time (psutil, user + system).
"""
from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
import contextlib
from dataclasses import dataclass
import os
import statistics
import tempfile
import threading
import time
from typing import Any
import uuid

import numpy as np

from sdp_ros.tools.frame_outputs import message_class

#: Per-frame stage differences reported by :func:`breakdown` (name, from stage, to stage).
BREAKDOWN: tuple[tuple[str, str, str], ...] = (
    ('camera', 'stamp', 'camera_published'),  # this process publishing colour + depth
    ('inputs', 'stamp', 'pair'),            # camera publish + DDS + take/deserialize both
    ('handoff', 'pair', 'start'),           # mailbox -> worker thread
    ('convert', 'start', 'converted'),      # message -> arrays (image_io)
    ('algorithm', 'converted', 'first_publish'),  # up to the first output's publish call
    ('output', 'first_publish', 'received'),  # first output: publish, DDS, deserialize here
    ('process', 'converted', 'done'),       # all of process(): algorithm + every output
)


def percentile(values: Sequence[float], q: float) -> float | None:
    """``q``-th percentile (0..100, nearest rank on the sorted values); None if empty."""
    if not values:
        return None
    s = sorted(values)
    k = min(len(s) - 1, max(0, int(np.ceil(q / 100.0 * len(s))) - 1))
    return float(s[k])


def summarize_ms(values: Sequence[float]) -> dict[str, float | None]:
    """``median_ms``, ``p90_ms``, ``p99_ms`` of latencies in milliseconds."""
    return {'median_ms': statistics.median(values) if values else None,
            'p90_ms': percentile(values, 90), 'p99_ms': percentile(values, 99)}


# --------------------------------------------------------------------------- camera


@dataclass
class CameraFrame:
    """Prepared messages of one camera frame (stamps are set when published)."""

    color: Any
    depth: Any
    info: Any = None


def camera_frame(color_bgr: np.ndarray, depth_m: np.ndarray, intrinsics: Any = None,
                 frame_id: str = 'bench_optical_frame',
                 color_encoding: str = 'bgra8') -> CameraFrame:
    """Colour (``bgra8`` like the ZED, or ``bgr8``), 32FC1 depth and, when ``intrinsics``
    (anything with ``fx, fy, cx, cy``) is given, a plumb_bob CameraInfo."""
    from sensor_msgs.msg import CameraInfo
    from std_msgs.msg import Header

    from sdp_ros.messages import image_io
    header = Header(frame_id=frame_id)
    h, w = depth_m.shape
    if color_encoding == 'bgra8':
        color = image_io.array_to_image(np.dstack([color_bgr, np.full((h, w), 255, np.uint8)]),
                                        'bgra8', header)
    else:
        color = image_io.bgr_to_image(color_bgr, header, color_encoding)
    depth = image_io.float32_to_image(np.asarray(depth_m, np.float32), header)
    info = None
    if intrinsics is not None:
        fx, fy, cx, cy = (float(intrinsics.fx), float(intrinsics.fy), float(intrinsics.cx),
                          float(intrinsics.cy))
        info = CameraInfo(header=image_io.copy_header(header), width=w, height=h,
                          distortion_model='plumb_bob', d=[0.0] * 5,
                          k=[fx, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0],
                          r=[1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
                          p=[fx, 0.0, cx, 0.0, 0.0, fy, cy, 0.0, 0.0, 0.0, 1.0, 0.0])
    return CameraFrame(color, depth, info)


class CameraFeed:
    """Publishes :class:`CameraFrame` s on ``<ns>/color/image``, ``<ns>/depth/image`` and
    ``<ns>/color/camera_info`` with wall-clock stamps, at a fixed rate.

    Parameters
    ----------
    node : rclpy Node
    namespace : str
    frames : list of CameraFrame
        Played in a loop.
    qos : QoSProfile, optional
        Default: sensor-data (best effort), as a camera driver.
    """

    def __init__(self, node: Any, namespace: str, frames: Sequence[CameraFrame],
                 qos: Any = None) -> None:
        from rclpy.qos import qos_profile_sensor_data
        from sensor_msgs.msg import CameraInfo, Image
        if not frames:
            raise ValueError('CameraFeed needs at least one frame')
        qos = qos or qos_profile_sensor_data
        ns = namespace.rstrip('/')
        self.frames = list(frames)
        self.color_pub = node.create_publisher(Image, f'{ns}/color/image', qos)
        self.depth_pub = node.create_publisher(Image, f'{ns}/depth/image', qos)
        self.info_pub = node.create_publisher(CameraInfo, f'{ns}/color/camera_info', qos)
        self.sent: dict[int, int] = {}  # stamp -> frame index (in the loop)
        self.publish_ns: dict[int, int] = {}  # stamp -> when the last publish call returned
        self._count = 0

    def wait_for_subscribers(self, timeout_s: float = 20.0, count: int = 1,
                             alive: Callable[[], bool] | None = None,
                             depth: bool = True) -> bool:
        """Until colour (and depth, if ``depth``) have ``count`` subscribers each (False on
        timeout or when ``alive()`` turns false)."""
        deadline = time.monotonic() + timeout_s
        while (self.color_pub.get_subscription_count() < count
               or (depth and self.depth_pub.get_subscription_count() < count)):
            if time.monotonic() > deadline or (alive is not None and not alive()):
                return False
            time.sleep(0.05)
        return True

    def publish_next(self) -> tuple[int, int]:
        """Stamp and publish the next frame (CameraInfo, colour, depth); (stamp, index)."""
        from builtin_interfaces.msg import Time
        k = self._count % len(self.frames)
        self._count += 1
        f = self.frames[k]
        stamp = time.time_ns()
        t = Time(sec=stamp // 1_000_000_000, nanosec=stamp % 1_000_000_000)
        for m in (f.info, f.color, f.depth):
            if m is not None:
                m.header.stamp = t
        if f.info is not None:
            self.info_pub.publish(f.info)
        self.color_pub.publish(f.color)
        self.depth_pub.publish(f.depth)
        self.publish_ns[stamp] = time.time_ns()
        if len(self.publish_ns) > 100_000:
            self.publish_ns.pop(next(iter(self.publish_ns)))
        return stamp, k

    def run(self, n_frames: int, rate_hz: float, warmup_frames: int = 0,
            on_frame: Callable[[int, int, int], None] | None = None,
            keep_going: Callable[[], bool] | None = None,
            skip_late: bool = True) -> list[int]:
        """Publish ``warmup_frames + n_frames`` frames at ``rate_hz``; the stamps of the last
        ``n_frames`` (the timed ones) in order. ``on_frame(i, stamp, index)`` after each;
        stops early when ``keep_going()`` is false. With ``skip_late`` a frame whose time has
        passed by more than a period is skipped (a camera does not send old frames);
        otherwise every frame is sent, late ones at once."""
        period = 1.0 / rate_hz
        t0 = time.monotonic()
        timed: list[int] = []
        for i in range(warmup_frames + n_frames):
            delay = t0 + i * period - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            elif skip_late and delay < -period:
                continue
            stamp, k = self.publish_next()
            if i >= warmup_frames:
                timed.append(stamp)
                self.sent[stamp] = k
            if on_frame is not None:
                on_frame(i, stamp, k)
            if keep_going is not None and not keep_going():
                break
        return timed


class OutputTimes:
    """Arrival time (``time.time_ns()``) of the first message per header stamp, per topic."""

    def __init__(self, node: Any, topics: dict[str, Any], qos: Any = None) -> None:
        from rclpy.qos import QoSProfile
        self.times: dict[str, dict[int, int]] = {t: {} for t in topics}
        self.counts: dict[str, int] = {t: 0 for t in topics}
        self._lock = threading.Lock()
        for topic, cls in topics.items():
            node.create_subscription(cls, topic, self._callback(topic),
                                     qos or QoSProfile(depth=100))

    def _callback(self, topic: str) -> Callable[[Any], None]:
        def cb(msg: Any) -> None:
            now = time.time_ns()
            st = msg.header.stamp
            key = int(st.sec) * 1_000_000_000 + int(st.nanosec)
            with self._lock:
                self.counts[topic] += 1
                self.times[topic].setdefault(key, now)
        return cb

    def get(self, topic: str) -> dict[int, int]:
        with self._lock:
            return dict(self.times[topic])

    def wait_for(self, topic: str, stamps: Sequence[int], timeout_s: float) -> None:
        """Until every stamp in ``stamps`` arrived on ``topic`` or ``timeout_s`` passed."""
        deadline = time.monotonic() + timeout_s
        want = set(stamps)
        while time.monotonic() < deadline:
            with self._lock:
                if want.issubset(self.times[topic]):
                    return
            time.sleep(0.05)


def cpu_seconds(pid: int) -> float:
    """User + system CPU time of process ``pid`` and its children, seconds (0 if gone)."""
    import psutil
    try:
        proc = psutil.Process(pid)
        t = proc.cpu_times()
        total = t.user + t.system
        for child in proc.children(recursive=True):
            with contextlib.suppress(psutil.Error):
                ct = child.cpu_times()
                total += ct.user + ct.system
        return float(total)
    except psutil.Error:
        return 0.0


@contextlib.contextmanager
def ros_probe(name: str = 'sdp_latency_probe') -> Iterator[tuple[Any, Any]]:
    """A private rclpy context with a node and an executor spinning in a thread."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node(name + '_' + uuid.uuid4().hex[:6], context=ctx)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    stop = threading.Event()

    def spin() -> None:
        while not stop.is_set() and ctx.ok():
            with contextlib.suppress(Exception):
                executor.spin_once(timeout_sec=0.05)
    thread = threading.Thread(target=spin, name='latency_probe_spin', daemon=True)
    thread.start()
    try:
        yield node, ctx
    finally:
        stop.set()
        thread.join(timeout=2.0)
        executor.shutdown(timeout_sec=1.0)
        node.destroy_node()
        ctx.try_shutdown()


def node_module(exe: str) -> str:
    """Python module of an installed node executable (:data:`sdp_ros.entry_points.NODES`)."""
    from sdp_ros.entry_points import NODES
    return NODES[exe].split(':')[0]


# --------------------------------------------------------------------------- analysis


def per_frame_ms(stages: dict[int, dict[str, int]], received: dict[int, int],
                 stamps: Sequence[int]) -> dict[str, list[float]]:
    """Per timed frame: every stage's time since the stamp and the :data:`BREAKDOWN`
    differences, in ms (frames missing a stage are left out of that stage's list)."""
    out: dict[str, list[float]] = {}
    for stamp in stamps:
        rec = dict(stages.get(stamp, {}))
        rec['stamp'] = stamp
        if stamp in received:
            rec['received'] = received[stamp]
        for stage, t in rec.items():
            if stage != 'stamp':
                out.setdefault(stage, []).append((t - stamp) / 1e6)
        for name, a, b in BREAKDOWN:
            if a in rec and b in rec:
                out.setdefault(f'{name}', []).append((rec[b] - rec[a]) / 1e6)
    return out


def breakdown(stages: dict[int, dict[str, int]], received: dict[int, int],
              stamps: Sequence[int]) -> tuple[dict[str, float], dict[str, float]]:
    """Medians of :func:`per_frame_ms`: (stage -> ms since stamp, breakdown -> ms)."""
    per = per_frame_ms(stages, received, stamps)
    names = {b[0] for b in BREAKDOWN}
    med = {k: round(statistics.median(v), 3) for k, v in per.items() if v}
    return ({k: v for k, v in med.items() if k not in names},
            {n: med[n] for n, _, _ in BREAKDOWN if n in med})


# --------------------------------------------------------------------------- measurements


def _run_probe_process(cli_args: list[str], node_name: str, ns: str, frames: list[CameraFrame],
                       n_frames: int, rate_hz: float, warmup_frames: int,
                       outputs: dict[str, Any], params: Sequence[tuple[str, str]],
                       settle_s: float) -> dict[str, Any]:
    """Start ``python -m sdp_ros.tools.probes <cli_args>``, play the camera, collect."""
    from sdp_ros.tools.node_process import NodeProcess

    fd, stage_file = tempfile.mkstemp(prefix='sdp_stages_', suffix='.json')
    os.close(fd)
    os.unlink(stage_file)
    ros_args = ['-r', f'__ns:={ns}']
    for name, value in params:
        ros_args += ['-p', f'{name}:={value}']
    result: dict[str, Any] = {'sent': 0, 'received': 0}
    with ros_probe() as (node, _ctx):
        feed = CameraFeed(node, ns, frames)
        times = OutputTimes(node, outputs)
        proc = NodeProcess('sdp_ros.tools.probes', cli_args=[cli_args[0], stage_file,
                                                            *cli_args[1:]],
                           args=ros_args, namespace=ns, node_name=node_name, graph_node=node,
                           ready_timeout=60.0)
        try:
            proc.start()
        except RuntimeError as exc:
            result['error'] = f'{node_name} did not start: {str(exc).splitlines()[0]}'
            return result
        try:
            if not feed.wait_for_subscribers(20.0, alive=proc.running):
                result['error'] = 'node never subscribed'
                return result
            time.sleep(0.5)  # output matching
            pid = proc.proc.pid  # type: ignore[union-attr]
            cpu = {}

            def on_frame(i: int, stamp: int, k: int) -> None:
                if i == warmup_frames:
                    cpu['t0'], cpu['c0'] = time.monotonic(), cpu_seconds(pid)
            stamps = feed.run(n_frames, rate_hz, warmup_frames, on_frame, proc.running)
            for topic in outputs:
                times.wait_for(topic, stamps, settle_s)
            if 't0' in cpu:
                result['cpu_wall_s'] = time.monotonic() - cpu['t0']
                result['cpu_used_s'] = cpu_seconds(pid) - cpu['c0']
        finally:
            result['exit_code'] = proc.stop()
            log = proc.output()
            with contextlib.suppress(OSError):
                os.unlink(proc.log_path)
        result['sent'] = len(stamps)
        result['stamps'] = stamps
        result['camera_publish_ns'] = {st: feed.publish_ns[st] for st in stamps
                                       if st in feed.publish_ns}
        result['received_times'] = {t: times.get(t) for t in outputs}
        result['exit_codes'] = [result['exit_code']]
        if 'Traceback' in log:
            result['error'] = 'traceback in the node log: ' + log[log.index('Traceback'):][:2000]
    try:
        from sdp_ros.tools.probes import read_stages
        result['stage_times'] = read_stages(stage_file)
        os.unlink(stage_file)
    except (OSError, ValueError, KeyError):
        result['stage_times'] = {}
        result.setdefault('error', 'the probe wrote no stage times')
    return result


def _frames_of(frame: Any) -> list[CameraFrame]:
    if isinstance(frame, CameraFrame):
        return [frame]
    if isinstance(frame, list):
        return frame
    return [camera_frame(frame.color_bgr, frame.depth_m)]


def node_run(bench: Any, frame: Any, n_frames: int = 60, rate_hz: float = 10.0,
             warmup_frames: int = 5, settle_s: float = 5.0) -> dict[str, Any]:
    """One run of ``bench.exe`` (stages noted): the raw per-frame record for
    :func:`latency_result` / :func:`combine_runs` (outputs under ``received_times['out']``)."""
    ns = '/bench_' + uuid.uuid4().hex[:8]
    out_topic = ns + bench.output_topic
    raw = _run_probe_process(['stages', node_module(bench.exe)], bench.exe, ns,
                             _frames_of(frame), n_frames, rate_hz, warmup_frames,
                             {out_topic: message_class(bench.output_type)}, bench.params,
                             settle_s)
    raw['received_times'] = {'out': raw.get('received_times', {}).get(out_topic, {})}
    return raw


def floor_run(frame: Any, n_frames: int = 60, rate_hz: float = 10.0, warmup_frames: int = 5,
              raw: bool = False) -> dict[str, Any]:
    """One run of the bare subscriber; a pair counts as delivered (``received_times['out']``)
    when its later message arrived."""
    ns = '/bench_' + uuid.uuid4().hex[:8]
    cli = ['floor', '--raw'] if raw else ['floor']
    res = _run_probe_process(cli, 'bare_subscriber', ns, _frames_of(frame), n_frames, rate_hz,
                             warmup_frames, {}, (), 0.0)
    pairs = {}
    for s, v in res.get('stage_times', {}).items():
        if 'color' in v and 'depth' in v:
            v['pair'] = pairs[s] = max(v['color'], v['depth'])
    res['received_times'] = {'out': pairs}
    return res


def combine_runs(runs: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Pool the frames of several runs of the same probe (e.g. rounds interleaved with other
    nodes so that load changes hit every node alike)."""
    out: dict[str, Any] = {'sent': 0, 'stamps': [], 'received_times': {'out': {}},
                           'stage_times': {}, 'camera_publish_ns': {}, 'exit_codes': []}
    for r in runs:
        out['sent'] += r.get('sent', 0)
        out['stamps'] += r.get('stamps', [])
        out['received_times']['out'].update(r.get('received_times', {}).get('out', {}))
        out['stage_times'].update(r.get('stage_times', {}))
        out['camera_publish_ns'].update(r.get('camera_publish_ns', {}))
        out['exit_codes'] += r.get('exit_codes', [])
        for key in ('cpu_wall_s', 'cpu_used_s'):
            if key in r:
                out[key] = out.get(key, 0.0) + r[key]
        if 'error' in r and 'error' not in out:
            out['error'] = r['error']
    return out


def latency_result(raw: dict[str, Any]) -> dict[str, Any]:
    """Summary of a (combined) raw record: the keys of :func:`measure_node_latency`."""
    stamps = raw.get('stamps', [])
    received = raw.get('received_times', {}).get('out', {})
    lat = [(received[s] - s) / 1e6 for s in stamps if s in received]
    out: dict[str, Any] = {'sent': raw.get('sent', 0), 'received': len(lat)}
    out.update({k: (round(v, 3) if v is not None else None)
                for k, v in summarize_ms(lat).items()})
    wall, used = raw.get('cpu_wall_s'), raw.get('cpu_used_s')
    if wall and used is not None:
        out['cpu_share'] = round(used / wall, 4)
        out['cpu_ms_per_frame'] = round(1e3 * used / max(len(stamps), 1), 3)
    codes = raw.get('exit_codes', [])
    if codes:
        out['exit_code'] = next((c for c in codes if c), codes[0])
    if 'error' in raw:
        out['error'] = raw['error']
    stage_times = {k: dict(v) for k, v in raw.get('stage_times', {}).items()}
    for st, t in raw.get('camera_publish_ns', {}).items():
        stage_times.setdefault(st, {})['camera_published'] = t
    stages, parts = breakdown(stage_times, received, stamps)
    out['stages_ms'] = stages
    out['breakdown_ms'] = parts
    return out


def measure_node_latency(bench: Any, frame: Any, n_frames: int = 60, rate_hz: float = 10.0,
                         warmup_frames: int = 5, timeout_s: float = 60.0) -> dict[str, Any]:
    """Run ``bench.exe`` (with its stages noted), feed it ``frame`` and time its outputs.

    Parameters
    ----------
    bench : sdp_ros.tools.benchmark.NodeBench
        Executable, output topic (relative to the benchmark's namespace), type, parameters.
    frame : SynthFrame, CameraFrame or list of CameraFrame
        What the camera sends (a SynthFrame as bgra8 + 32FC1 without CameraInfo).
    n_frames : int
        Frames timed (after ``warmup_frames`` untimed ones).
    rate_hz : float
        Publishing rate, Hz.
    timeout_s : float
        Longest wait for the last outputs after the last frame (at most 5 s).

    Returns
    -------
    dict
        ``median_ms``, ``p90_ms``, ``p99_ms`` (None if nothing arrived), ``received``,
        ``sent``, ``cpu_share`` (node process CPU time / wall time over the timed frames;
        1.0 = one core), ``cpu_ms_per_frame``, ``stages_ms`` (median time since the stamp
        of each stage of :mod:`sdp_ros.tools.probes`) and ``breakdown_ms`` (medians of the
        per-frame :data:`BREAKDOWN` differences), ``exit_code``, ``error`` when something
        failed.
    """
    return latency_result(node_run(bench, frame, n_frames, rate_hz, warmup_frames,
                                   min(timeout_s, 5.0)))


def measure_floor(frame: Any, n_frames: int = 60, rate_hz: float = 10.0,
                  warmup_frames: int = 5, raw: bool = False) -> dict[str, Any]:
    """The bare subscriber's latency (later of colour / depth arrival - stamp).

    Same keys as :func:`measure_node_latency`; ``stages_ms`` has ``color``, ``depth``,
    ``pair``.
    """
    return latency_result(floor_run(frame, n_frames, rate_hz, warmup_frames, raw))
