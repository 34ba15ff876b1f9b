"""``sdp-soak``: run one RGB-D node, or the whole stack, for many frames at camera rate.

Starts the node process(es) in an isolated local ROS graph (random ``ROS_DOMAIN_ID`` unless
one is set), publishes ``--frames`` colour (``--encoding``, default bgra8 like the ZED) +
depth (32FC1) + CameraInfo triples at ``--rate`` Hz (reliable QoS; a small looped synthetic
sequence of ``--width`` x ``--height``, or the frames of ``--bag`` in a loop, restamped with
the publish time), and measures per node

* the node process's resident set size (RSS, psutil, incl. children) once a second; the
  growth is the median RSS over the last 20 % of the frames minus the median over the first
  20 % after ``--warmup`` frames (a single sample moves by a few in-flight image buffers);
  the raw samples after warm-up and at the end are reported too;
* the end-to-end latency of every per-frame output (output received - input header stamp;
  both are this host's system clock), as p50 / p90 / p99 / max;
* the achieved output rate, overall, per ``--window-s`` window and over the first and the last
  20 % of the frames after warm-up (``rate_decay`` = last / first), and the CPU share (node
  CPU time / wall time after warm-up; 1.0 = one core);
* the node's drop counters from its last ``/diagnostics`` status (``dropped_*``) and
  ``lost_in_transport`` = frames sent - colour messages the node received.

``--stack`` runs every algorithm node on the one camera stream at the same time, each in its
own process as ``ros2 run`` would: ``sdp_node``, ``people_detector`` on sdp_node's crops
(``input_mode:=crops``), ``saliency_node`` and ``discovery_node`` (``--stack-nodes`` picks).
The summary then has one entry per node under ``nodes`` plus the load average before and
after; ``--nice NODE=N`` runs a node at a lower scheduling priority.

It prints a summary (``--json``: exactly one JSON object on stdout) and exits 1 if a node's RSS
grew by more than ``--max-rss-growth-mb`` (default 10) after warm-up or a node died, 2 on setup
errors (node did not start, unreadable bag, bad arguments).

Examples::

    python -m sdp_ros.tools.soak --node sdp_node --frames 10000 --rate 15 \\
        --width 1280 --height 720 --json
    python -m sdp_ros.tools.soak --stack --frames 9000 --rate 15 --bag bags/zed_corridor

Not a unit test (a 10000-frame soak takes 11 minutes at 15 Hz); ``test/nodes/test_faults.py`` runs
a 150-frame version.
"""
from __future__ import annotations

import argparse
from dataclasses import dataclass, field
import json
import os
from pathlib import Path
import sys
import threading
import time
from typing import Any

import numpy as np

from sdp_ros.tools.frame_outputs import FRAME_OUTPUTS, RGBD_NODES, message_class

#: Per-frame output topic (relative to the node, ``~/...``) and its message type per RGB-D node.
OUTPUT_TOPICS: dict[str, tuple[str, str]] = {n: FRAME_OUTPUTS[n] for n in RGBD_NODES}

#: The nodes of ``--stack``, in start order.
STACK_NODES: tuple[str, ...] = ('sdp_node', 'people_detector', 'saliency_node',
                                'discovery_node')

NAMESPACE = '/sdp_soak'


class SoakError(Exception):
    """Setup failure (exit status 2)."""


@dataclass
class SoakNode:
    """One node process of a soak: executable, ``--ros-args`` extras, per-frame output."""

    exe: str
    params: list[str] = field(default_factory=list)  # NAME:=VALUE
    remaps: list[str] = field(default_factory=list)  # FROM:=TO
    nice: int = 0  # scheduling niceness of the process (> 0: yields the CPU to the others)

    @property
    def output(self) -> tuple[str, str]:
        return FRAME_OUTPUTS[self.exe]


def stack_nodes(names: list[str] | tuple[str, ...] = STACK_NODES,
                params: list[str] | None = None,
                nice: dict[str, int] | None = None) -> list[SoakNode]:
    """The :class:`SoakNode` s of ``--stack`` (people_detector wired to sdp_node's crops;
    ``nice``: niceness per node)."""
    nice = dict(nice or {})
    unknown = set(nice) - set(names)
    if unknown:
        raise SoakError(f'--nice for nodes not in the stack: {sorted(unknown)}')
    out = []
    for name in names:
        if name == 'people_detector':
            if 'sdp_node' not in names:
                raise SoakError('people_detector in the stack needs sdp_node (its crops)')
            out.append(SoakNode(name, ['input_mode:=crops'],
                                [f'{t}:=sdp_node/{t}' for t in ('rois', 'crops/image',
                                                                'crops/camera_info')]))
        elif name in OUTPUT_TOPICS:
            out.append(SoakNode(name, list(params or [])))
        else:
            raise SoakError(f'unknown stack node {name!r}; known: {list(STACK_NODES)}')
        out[-1].nice = int(nice.get(name, 0))
    return out


def parse_nice(items: list[str]) -> dict[str, int]:
    """``['discovery_node=10', ...]`` -> ``{'discovery_node': 10}`` (SoakError if malformed)."""
    out = {}
    for item in items:
        name, sep, value = item.partition('=')
        try:
            level = int(value)
        except ValueError:
            level = None
        if not sep or level is None or not 0 <= level <= 19:
            raise SoakError(f'--nice expects NODE=N with 0 <= N <= 19, got {item!r}')
        out[name] = level
    return out


def percentile(values: list[float], q: float) -> float:
    """``q``-th percentile (0..100, nearest rank on the sorted values); NaN if empty."""
    from sdp_ros.tools.latency import percentile as nearest_rank
    v = nearest_rank(values, q)
    return float('nan') if v is None else v


def synthetic_frames(width: int, height: int, n: int = 30,
                     seed: int = 0) -> list[tuple[np.ndarray, np.ndarray, Any]]:
    """``n`` distinct (BGR, depth m, SynthCamera) frames of the tiny moving-boxes scene."""
    from sdp_ros.data.synth_tiny import tiny_scene
    cam, gen = tiny_scene(n_frames=n, seed=seed, width=width, height=height)
    return [(f.color_bgr, f.depth_m, cam) for f in gen if f.depth_m is not None]


def bag_frames(bag: Path, limit: int = 300) -> list[tuple[np.ndarray, np.ndarray, Any]]:
    """Up to ``limit`` frames of a bag as (BGR, depth m, SynthCamera) (raises SoakError)."""
    from sdp_ros.data import bag_messages, bags
    out = []
    try:
        for f in bags.iter_frames(bag):
            if f.depth_m is None:
                continue
            out.append((f.color_bgr, f.depth_m, f.intrinsics))
            if len(out) >= limit:
                break
    except bag_messages.BagError as exc:
        raise SoakError(str(exc)) from None
    if not out:
        raise SoakError(f'{bag}: no frames with depth')
    return out


def _rss_bytes(pid: int) -> int:
    import psutil
    proc = psutil.Process(pid)
    total = proc.memory_info().rss
    for child in proc.children(recursive=True):
        try:
            total += child.memory_info().rss
        except psutil.Error:
            pass
    return int(total)


def rss_growth(samples: list[tuple[int, int]], warmup: int,
               n_frames: int) -> tuple[float | None, float | None, float | None]:
    """RSS growth after warm-up, MB: median of the samples in the last 20 % of the frames minus
    the median of those in the first 20 % after warm-up (single samples fluctuate by a few
    in-flight image buffers). Returns (growth_mb, baseline_bytes, tail_bytes)."""
    after = [(i, v) for i, v in samples if i >= warmup]
    if not after:
        return None, None, None
    span = max(1, n_frames - warmup)
    base = [v for i, v in after if i <= warmup + 0.2 * span] or [after[0][1]]
    tail = [v for i, v in after if i >= n_frames - 0.2 * span] or [after[-1][1]]
    b, t = float(np.median(base)), float(np.median(tail))
    return (t - b) / 2**20, b, t


def output_rates(recv_times: list[float], t_warm: float, t_end: float,
                 window_s: float) -> dict[str, Any]:
    """Output rates (Hz) from receive times (monotonic s) after warm-up (``t_warm``) until
    ``t_end``: overall, per ``window_s`` window, over the first and the last 20 %, and
    ``rate_decay`` = last / first (None when undefined)."""
    span = t_end - t_warm
    times = [t for t in recv_times if t_warm <= t <= t_end]
    if span <= 0:
        return {'rate_hz': None, 'rate_windows_hz': [], 'rate_first_hz': None,
                'rate_last_hz': None, 'rate_decay': None}
    windows = []
    n_win = max(1, int(span // window_s))
    for k in range(n_win):
        a, b = t_warm + k * window_s, t_warm + (k + 1) * window_s
        windows.append(round(sum(a <= t < b for t in times) / window_s, 3))
    fifth = 0.2 * span
    first = sum(t < t_warm + fifth for t in times) / fifth
    last = sum(t >= t_end - fifth for t in times) / fifth
    return {'rate_hz': round(len(times) / span, 3), 'rate_windows_hz': windows,
            'rate_first_hz': round(first, 3), 'rate_last_hz': round(last, 3),
            'rate_decay': round(last / first, 3) if first > 0 else None}


class _Proc:
    """Bookkeeping of one node process during a soak."""

    def __init__(self, spec: SoakNode, proc: Any) -> None:
        self.spec = spec
        self.proc = proc
        self.pid = int(proc.proc.pid)
        self.received: list[tuple[int, float]] = []  # (stamp, monotonic receive time)
        self.rss: list[tuple[int, int]] = []
        self.rss_warm: int | None = None
        self.rss_end: int | None = None
        self.cpu_warm: tuple[float, float] | None = None  # (monotonic, cpu s)
        self.cpu_share: float | None = None
        self.died = False
        self.code: int | None = None
        self.log = ''

    def on_output(self, msg: Any) -> None:
        st = msg.header.stamp
        self.received.append((int(st.sec) * 1_000_000_000 + int(st.nanosec), time.monotonic()))


def _camera(source: list[tuple[np.ndarray, np.ndarray, Any]], encoding: str) -> list[Any]:
    from sdp_ros.tools.latency import camera_frame
    return [camera_frame(bgr, depth, cam, 'soak_optical', encoding) for bgr, depth, cam in source]


def run_stack(specs: list[SoakNode], frames: int, rate: float, width: int, height: int,
              bag: Path | None = None, warmup: int | None = None, settle_s: float = 10.0,
              max_rss_growth_mb: float = 10.0, ready_timeout: float = 60.0,
              progress: bool = False, window_s: float = 60.0,
              encoding: str = 'bgra8') -> dict[str, Any]:
    """Soak every node of ``specs`` at once on one camera stream; the summary dict.

    Raises
    ------
    SoakError
        Unknown node, a node process did not come up, unreadable bag, bad arguments.
    """
    if not specs:
        raise SoakError('no nodes to soak')
    for s in specs:
        if s.exe not in FRAME_OUTPUTS:
            raise SoakError(f'unknown node {s.exe!r}; known: {sorted(FRAME_OUTPUTS)}')
    if frames < 1 or not rate > 0 or width < 1 or height < 1 or window_s <= 0:
        raise SoakError('--frames, --rate, --width, --height and --window-s must be positive')
    if warmup is None:
        warmup = min(frames // 2, max(100, frames // 5))
    warmup = max(1, min(warmup, frames))
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    from sdp_ros.nodes.rgbd_base import keep_image_buffers
    from sdp_ros.tools.latency import CameraFeed, cpu_seconds
    from sdp_ros.tools.node_process import NodeProcess
    from sdp_ros.tools.ros_context import OutputCollector, RosTestContext
    from sdp_ros.tools.ros_env import resolve_executable

    keep_image_buffers()  # the camera side allocates like a node (docs/results/benchmark.md)
    source = bag_frames(bag) if bag is not None else synthetic_frames(width, height)
    cams = _camera(source, encoding)
    h, w = source[0][1].shape
    summary: dict[str, Any] = {'frames': frames, 'rate_hz': rate, 'width': int(w),
                               'height': int(h), 'encoding': encoding,
                               'source': str(bag) if bag is not None else 'synthetic',
                               'warmup_frames': warmup, 'load_average_start': _loadavg()}
    qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=5,
                     reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.VOLATILE)
    out_qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
    procs: list[_Proc] = []
    with RosTestContext('sdp_soak_driver') as rt:
        collector = OutputCollector(rt.node, {'/diagnostics': DiagnosticArray})
        feed = CameraFeed(rt.node, NAMESPACE, cams, qos)
        stop = threading.Event()

        def spin() -> None:
            while not stop.is_set():
                try:
                    rt.executor.spin_once(timeout_sec=0.05)
                except Exception:  # noqa: BLE001 - context shut down at exit
                    if stop.is_set():
                        return
                    raise
        spinner = threading.Thread(target=spin, name='soak_spin', daemon=True)
        spinner.start()
        try:
            for spec in specs:
                target = f'sdp_ros/{spec.exe}'
                try:
                    resolve_executable('sdp_ros', spec.exe)
                except (FileNotFoundError, ImportError):
                    target = f'sdp_ros.nodes.{spec.exe}'  # source tree without a colcon install
                ros_args = ['-r', f'__ns:={NAMESPACE}']
                for remap in spec.remaps:
                    ros_args += ['-r', remap]
                for param in spec.params:
                    ros_args += ['-p', param]
                try:
                    proc = NodeProcess(target, args=ros_args, namespace=NAMESPACE,
                                       node_name=spec.exe, graph_node=rt.node,
                                       ready_timeout=ready_timeout)
                    proc.start()
                except (RuntimeError, FileNotFoundError) as exc:
                    raise SoakError(f'{spec.exe} did not start: {str(exc).splitlines()[0]}'
                                    ) from None
                p = _Proc(spec, proc)
                procs.append(p)
                if spec.nice:
                    import psutil
                    psutil.Process(p.pid).nice(spec.nice)
                rel, typ = spec.output
                rt.node.create_subscription(message_class(typ), f'{NAMESPACE}/{spec.exe}/{rel}',
                                            p.on_output, out_qos)
            n_rgbd = sum(s.exe != 'people_detector' for s in specs)
            feed.wait_for_subscribers(20.0, count=n_rgbd)
            time.sleep(0.5)  # let the reverse (output) matching settle too
            sent: dict[int, float] = {}
            clock: dict[str, Any] = {'warm': None, 'last_sample': 0.0, 'samples': 0}

            def on_frame(i: int, stamp: int, k: int) -> None:
                sent[stamp] = time.monotonic()
                now = time.monotonic()
                sample = now - clock['last_sample'] > 1.0
                for p in procs:
                    if p.died:
                        continue
                    if not p.proc.running():
                        p.died = True
                        continue
                    if i + 1 == warmup:
                        p.rss_warm = _rss_bytes(p.pid)
                        p.rss.append((i + 1, p.rss_warm))
                        p.cpu_warm = (now, cpu_seconds(p.pid))
                    elif sample:
                        p.rss.append((i + 1, _rss_bytes(p.pid)))
                if i + 1 == warmup:
                    clock['warm'] = now
                if sample:
                    clock['last_sample'] = now
                    clock['samples'] += 1
                    if progress and clock['samples'] % 10 == 0:
                        outs = ' '.join(f'{p.spec.exe}={len(p.received)}' for p in procs)
                        print(f'[soak] {i + 1}/{frames} frames, outputs {outs}, '
                              f'load {_loadavg()}', file=sys.stderr, flush=True)

            t0 = time.monotonic()
            feed.run(frames, rate, on_frame=on_frame,
                     keep_going=lambda: not all(p.died for p in procs), skip_late=False)
            t_send_end = time.monotonic()
            send_s = t_send_end - t0
            # Wait for the tail: outputs stop arriving (or settle_s passes).
            end = time.monotonic() + settle_s
            last_n, last_change = -1, time.monotonic()
            while time.monotonic() < end:
                n = sum(len(p.received) for p in procs)
                if n != last_n:
                    last_n, last_change = n, time.monotonic()
                elif time.monotonic() - last_change > 2.0:
                    break
                time.sleep(0.1)
            # Two more /diagnostics periods so the last status includes the tail's counts.
            n_diag = collector.count('/diagnostics')
            end = time.monotonic() + 5.0
            while collector.count('/diagnostics') < n_diag + 2 * len(procs) and \
                    time.monotonic() < end:
                time.sleep(0.05)
            for p in procs:
                if p.proc.running():
                    p.rss_end = _rss_bytes(p.pid)
                    p.rss.append((len(sent), p.rss_end))
                    if p.cpu_warm is not None:
                        wall = t_send_end - p.cpu_warm[0]
                        p.cpu_share = round((cpu_seconds(p.pid) - p.cpu_warm[1]) / wall, 4) \
                            if wall > 0 else None
                else:
                    p.died = True
        finally:
            for p in procs:
                p.log = p.proc.output()
                p.code = p.proc.stop()
            stop.set()
            spinner.join(timeout=2.0)
        diags = collector.messages('/diagnostics')
    summary['nice'] = {s.exe: s.nice for s in specs if s.nice}
    summary.update({'frames_sent': len(sent), 'send_duration_s': round(send_s, 2),
                    'achieved_rate_hz': round(len(sent) / max(send_s, 1e-9), 2),
                    'load_average_end': _loadavg(), 'max_rss_growth_mb': max_rss_growth_mb})
    nodes = {}
    failures = []
    t_warm = clock['warm'] if clock['warm'] is not None else t0
    for p in procs:
        node_sum = _node_summary(p, sent, diags, warmup, t_warm, t_send_end, window_s,
                                 max_rss_growth_mb)
        nodes[p.spec.exe] = node_sum
        failures += [f'{p.spec.exe}: {f}' for f in node_sum['failures']]
    summary['nodes'] = nodes
    summary['ok'] = not failures
    summary['failures'] = failures
    return summary


def _loadavg() -> list[float]:
    try:
        return [round(v, 2) for v in os.getloadavg()]
    except OSError:
        return []


def _node_summary(p: _Proc, sent: dict[int, float], diags: list[Any], warmup: int,
                  t_warm: float, t_end: float, window_s: float,
                  max_rss_growth_mb: float) -> dict[str, Any]:
    latencies = []
    seen = set()
    for stamp, recv_time in p.received:
        if stamp in sent and stamp not in seen:
            seen.add(stamp)
            latencies.append((recv_time - sent[stamp]) * 1000.0)
    diag_values: dict[str, str] = {}
    for m in diags:
        for s in m.status:
            if s.name.startswith(f'{p.spec.exe}:'):
                diag_values = {kv.key: kv.value for kv in s.values}
    drops = {k: int(v) for k, v in diag_values.items() if 'dropped' in k}
    if 'received_color' in diag_values:
        drops['lost_in_transport'] = max(0, len(sent) - int(diag_values['received_color']))
    growth, rss_base, rss_tail = rss_growth(p.rss, warmup, len(sent))
    if p.rss_warm is None or p.rss_end is None:
        growth = None
    failures = []
    if p.died:
        failures.append(f'node exited early (code {p.code})')
    if growth is not None and growth > max_rss_growth_mb:
        failures.append(f'RSS grew {growth:.1f} MB after warm-up (> {max_rss_growth_mb} MB)')
    if p.rss_warm is None and not p.died:
        failures.append('no warm-up RSS sample')
    out: dict[str, Any] = {
        'outputs_received': len(p.received),
        'outputs_matched': len(latencies),
        **output_rates([t for _, t in p.received], t_warm, t_end, window_s),
        'cpu_share': p.cpu_share,
        'rss_warmup_mb': None if p.rss_warm is None else round(p.rss_warm / 2**20, 2),
        'rss_end_mb': None if p.rss_end is None else round(p.rss_end / 2**20, 2),
        'rss_max_mb': round(max(v for _, v in p.rss) / 2**20, 2) if p.rss else None,
        'rss_baseline_mb': None if rss_base is None else round(rss_base / 2**20, 2),
        'rss_tail_mb': None if rss_tail is None else round(rss_tail / 2**20, 2),
        'rss_growth_mb': None if growth is None else round(growth, 2),
        'rss_samples_mb': [(i, round(v / 2**20, 2)) for i, v in p.rss],
        'latency_ms': {'p50': round(percentile(latencies, 50), 2),
                       'p90': round(percentile(latencies, 90), 2),
                       'p99': round(percentile(latencies, 99), 2),
                       'max': round(max(latencies), 2) if latencies else float('nan')},
        'drops': drops,
        'diagnostics': diag_values,
        'exit_code': p.code,
        'traceback_in_log': 'Traceback' in p.log,
        'ok': not failures,
        'failures': failures,
    }
    return out


def run_soak(node: str, frames: int, rate: float, width: int, height: int,
             bag: Path | None = None, warmup: int | None = None, settle_s: float = 10.0,
             max_rss_growth_mb: float = 10.0, params: list[str] | None = None,
             ready_timeout: float = 60.0, progress: bool = False,
             encoding: str = 'bgra8') -> dict[str, Any]:
    """Soak one RGB-D node; the summary dict (the node's entry of :func:`run_stack`, flat).

    Raises
    ------
    SoakError
        Unknown node, node process did not come up, unreadable bag.
    """
    if node not in OUTPUT_TOPICS:
        raise SoakError(f'unknown node {node!r}; known: {sorted(OUTPUT_TOPICS)}')
    stack = run_stack([SoakNode(node, list(params or []))], frames, rate, width, height, bag,
                      warmup, settle_s, max_rss_growth_mb, ready_timeout, progress,
                      encoding=encoding)
    per_node = stack.pop('nodes')[node]
    stack.pop('failures'), stack.pop('ok')
    return {'node': node, **stack, **per_node}


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog='sdp-soak', description=__doc__.split('\n')[0])
    which = p.add_mutually_exclusive_group(required=True)
    which.add_argument('--node', choices=sorted(OUTPUT_TOPICS))
    which.add_argument('--stack', action='store_true',
                       help=f'all of --stack-nodes at once (default {" ".join(STACK_NODES)})')
    p.add_argument('--stack-nodes', nargs='+', default=list(STACK_NODES),
                   choices=list(STACK_NODES))
    p.add_argument('--nice', action='append', default=[], metavar='NODE=N',
                   help='--stack: run NODE at niceness N (0-19; e.g. discovery_node=10 lets '
                        'sdp_node and the detector have the CPU first; repeatable)')
    p.add_argument('--frames', type=int, default=10000, help='frames to send (default 10000)')
    p.add_argument('--rate', type=float, default=15.0, help='camera rate, Hz (default 15)')
    p.add_argument('--width', type=int, default=1280)
    p.add_argument('--height', type=int, default=720)
    p.add_argument('--encoding', choices=('bgra8', 'bgr8'), default='bgra8',
                   help='colour encoding sent (default bgra8, as the ZED)')
    p.add_argument('--bag', type=Path, default=None,
                   help='loop the frames of this bag instead of the synthetic scene')
    p.add_argument('--warmup', type=int, default=None,
                   help='warm-up frames before the RSS baseline (default max(100, frames / 5), '
                        'at most frames / 2)')
    p.add_argument('--settle', type=float, default=10.0,
                   help='max seconds to wait for the last outputs (default 10)')
    p.add_argument('--window-s', type=float, default=60.0,
                   help='window of the output-rate series, seconds (default 60)')
    p.add_argument('--max-rss-growth-mb', type=float, default=10.0)
    p.add_argument('-p', '--param', action='append', default=[], metavar='NAME:=VALUE',
                   help='node parameter (repeatable; --stack: given to every RGB-D node)')
    p.add_argument('--json', action='store_true', help='print exactly one JSON object')
    p.add_argument('--quiet', action='store_true', help='no progress on stderr')
    return p


def _line(name: str, s: dict[str, Any]) -> str:
    lat = s['latency_ms']
    return (f"{name}: {s['outputs_received']} outputs ({s.get('rate_hz')} Hz, first/last 20 % "
            f"{s.get('rate_first_hz')}/{s.get('rate_last_hz')} Hz), CPU {s.get('cpu_share')}; "
            f"RSS {s['rss_warmup_mb']} -> {s['rss_end_mb']} MB ({s['rss_growth_mb']} MB); "
            f"latency p50 {lat['p50']} p90 {lat['p90']} p99 {lat['p99']} ms; "
            f"drops {s['drops']}" + ('' if s['ok'] else f"; FAILED: {'; '.join(s['failures'])}"))


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    from sdp_ros.tools.ros_env import patched_environ, ros_environment
    env = ros_environment()
    if os.environ.get('ROS_DOMAIN_ID'):
        env['ROS_DOMAIN_ID'] = os.environ['ROS_DOMAIN_ID']
    try:
        with patched_environ(env):
            common = dict(bag=args.bag, warmup=args.warmup, settle_s=args.settle,
                          max_rss_growth_mb=args.max_rss_growth_mb, progress=not args.quiet,
                          encoding=args.encoding)
            if args.stack:
                summary = run_stack(stack_nodes(args.stack_nodes, args.param,
                                                parse_nice(args.nice)), args.frames,
                                    args.rate, args.width, args.height, window_s=args.window_s,
                                    **common)  # type: ignore[arg-type]
            else:
                summary = run_soak(args.node, args.frames, args.rate, args.width, args.height,
                                   params=args.param, **common)  # type: ignore[arg-type]
    except SoakError as exc:
        print(f'sdp-soak: error: {exc}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    if args.json:
        print(json.dumps(summary))
    else:
        head = (f"sdp-soak: {summary['frames_sent']} frames {summary['width']}x"
                f"{summary['height']} at {summary['achieved_rate_hz']} Hz, load average "
                f"{summary['load_average_start']} -> {summary['load_average_end']}")
        if args.stack:
            print(head)
            for name, s in summary['nodes'].items():
                print('  ' + _line(name, s))
        else:
            print(head + '; ' + _line(summary['node'], summary))
    return 0 if summary['ok'] else 1


if __name__ == '__main__':
    sys.exit(main())
