"""``sdp-soak``: run one RGB-D node for many frames at camera rate and check it stays healthy.

Starts the node as a subprocess in an isolated local ROS graph (random ``ROS_DOMAIN_ID`` unless
one is set), publishes ``--frames`` colour + depth (32FC1) + CameraInfo triples at ``--rate``
Hz (a small looped synthetic sequence of ``--width`` x ``--height``, or the frames of
``--bag`` in a loop, restamped with the publish time), and measures

* the node process's resident set size (RSS, psutil, incl. children) once a second; the
  growth is the median RSS over the last 20 % of the frames minus the median over the first
  20 % after ``--warmup`` frames (a single sample moves by a few in-flight image buffers);
  the raw samples after warm-up and at the end are reported too;
* the end-to-end latency of every per-frame output (output received - input header stamp;
  both are this host's system clock), as p50 / p90 / p99 / max;
* the node's drop counters from its last ``/diagnostics`` status (``dropped_*``).

It prints a summary (``--json``: exactly one JSON object on stdout) and exits 1 if the RSS grew
by more than ``--max-rss-growth-mb`` (default 10) after warm-up or the node died, 2 on setup
errors (node did not start, unreadable bag, bad arguments).

Example::

    python -m sdp_ros.tools.soak --node sdp_node --frames 10000 --rate 15 \\
        --width 1280 --height 720 --json

Not a unit test (a 10000-frame soak takes 11 minutes at 15 Hz); ``test/nodes/test_faults.py`` runs
a 150-frame version.
"""
from __future__ import annotations

import argparse
from collections.abc import Iterator
import json
import math
from pathlib import Path
import sys
import threading
import time
from typing import Any

import numpy as np

#: Per-frame output topic (relative to the node, ``~/...``) and its message type per node.
OUTPUT_TOPICS: dict[str, tuple[str, str]] = {
    'passthrough_node': ('color', 'sensor_msgs/msg/Image'),
    'sdp_node': ('rois', 'vision_msgs/msg/Detection2DArray'),
    'discovery_node': ('candidates', 'vision_msgs/msg/Detection2DArray'),
    'saliency_node': ('attention', 'vision_msgs/msg/Detection2DArray'),
}

NAMESPACE = '/sdp_soak'


class SoakError(Exception):
    """Setup failure (exit status 2)."""


def percentile(values: list[float], q: float) -> float:
    """``q``-th percentile (0..100, nearest rank on the sorted values); NaN if empty."""
    if not values:
        return float('nan')
    s = sorted(values)
    k = min(len(s) - 1, max(0, int(math.ceil(q / 100.0 * len(s))) - 1))
    return float(s[k])


def _msg_class(msgtype: str) -> Any:
    import importlib
    pkg, sub, name = msgtype.split('/')
    return getattr(importlib.import_module(f'{pkg}.{sub}'), name)


def synthetic_frames(width: int, height: int, n: int = 30,
                     seed: int = 0) -> list[tuple[np.ndarray, np.ndarray, Any]]:
    """``n`` distinct (BGR, depth m, SynthCamera) frames of the tiny moving-boxes scene."""
    from sdp_ros.tools.testing import tiny_scene
    cam, gen = tiny_scene(n_frames=n, seed=seed, width=width, height=height)
    return [(f.color_bgr, f.depth_m, cam) for f in gen if f.depth_m is not None]


def bag_frames(bag: Path, limit: int = 300) -> list[tuple[np.ndarray, np.ndarray, Any]]:
    """Up to ``limit`` frames of a bag as (BGR, depth m, SynthCamera) (raises SoakError)."""
    from sdp_ros.data import bags
    out = []
    try:
        for f in bags.iter_frames(bag):
            if f.depth_m is None:
                continue
            out.append((f.color_bgr, f.depth_m, f.intrinsics))
            if len(out) >= limit:
                break
    except bags.BagError as exc:
        raise SoakError(str(exc)) from None
    if not out:
        raise SoakError(f'{bag}: no frames with depth')
    return out


def _messages(frames: list[tuple[np.ndarray, np.ndarray, Any]],
              frame_id: str) -> list[tuple[Any, Any, Any]]:
    """Pre-built (Image bgr8, Image 32FC1, CameraInfo) per frame; stamps set at publish."""
    from sensor_msgs.msg import CameraInfo
    from std_msgs.msg import Header

    from sdp_ros.messages import image_io
    header = Header(frame_id=frame_id)
    msgs = []
    for bgr, depth, cam in frames:
        h, w = depth.shape
        info = CameraInfo(header=header, width=w, height=h, distortion_model='plumb_bob',
                          d=[0.0] * 5,
                          k=[cam.fx, 0.0, cam.cx, 0.0, cam.fy, cam.cy, 0.0, 0.0, 1.0],
                          r=[1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
                          p=[cam.fx, 0.0, cam.cx, 0.0, 0.0, cam.fy, cam.cy, 0.0, 0.0, 0.0,
                             1.0, 0.0])
        msgs.append((image_io.bgr_to_image(bgr, header),
                     image_io.float32_to_image(np.asarray(depth, np.float32), header), info))
    return msgs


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


def _iter_forever(items: list[Any]) -> Iterator[Any]:
    while True:
        yield from items


def run_soak(node: str, frames: int, rate: float, width: int, height: int,
             bag: Path | None = None, warmup: int | None = None, settle_s: float = 10.0,
             max_rss_growth_mb: float = 10.0, params: list[str] | None = None,
             ready_timeout: float = 60.0, progress: bool = False) -> dict[str, Any]:
    """Run the soak and return the summary dict (see module docstring).

    Raises
    ------
    SoakError
        Unknown node, node process did not come up, unreadable bag.
    """
    if node not in OUTPUT_TOPICS:
        raise SoakError(f'unknown node {node!r}; known: {sorted(OUTPUT_TOPICS)}')
    if frames < 1 or not rate > 0 or width < 1 or height < 1:
        raise SoakError('--frames, --rate, --width and --height must be positive')
    if warmup is None:
        warmup = min(frames // 2, max(100, frames // 5))
    warmup = max(1, min(warmup, frames))
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import CameraInfo, Image

    from sdp_ros.tools import testing

    source = bag_frames(bag) if bag is not None else synthetic_frames(width, height)
    frame_id = 'soak_optical'
    msgs = _messages(source, frame_id)
    out_rel, out_type = OUTPUT_TOPICS[node]
    out_topic = f'{NAMESPACE}/{node}/{out_rel}'
    target = f'sdp_ros/{node}'
    try:
        testing.resolve_executable('sdp_ros', node)
    except (FileNotFoundError, ImportError):
        target = f'sdp_ros.nodes.{node}'  # source tree without a colcon install
    ros_args = ['-r', f'__ns:={NAMESPACE}']
    for p in params or []:
        ros_args += ['-p', p]
    summary: dict[str, Any] = {'node': node, 'frames': frames, 'rate_hz': rate,
                               'width': int(msgs[0][0].width), 'height': int(msgs[0][0].height),
                               'source': str(bag) if bag is not None else 'synthetic',
                               'warmup_frames': warmup}
    pub_qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=5,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
    with testing.RosTestContext('sdp_soak_driver') as rt:
        collector = testing.OutputCollector(rt.node, {'/diagnostics': DiagnosticArray})
        # Only (stamp, receive time) of the outputs are kept: a 10000-frame soak of the
        # pass-through would otherwise hold 27 GB of 720p images.
        received: list[tuple[int, float]] = []

        def on_output(msg: Any) -> None:
            st = msg.header.stamp
            received.append((int(st.sec) * 1_000_000_000 + int(st.nanosec), time.monotonic()))
        out_qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                             reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.VOLATILE)
        rt.node.create_subscription(_msg_class(out_type), out_topic, on_output, out_qos)
        pub_c = rt.node.create_publisher(Image, f'{NAMESPACE}/color/image', pub_qos)
        pub_d = rt.node.create_publisher(Image, f'{NAMESPACE}/depth/image', pub_qos)
        pub_i = rt.node.create_publisher(CameraInfo, f'{NAMESPACE}/color/camera_info', pub_qos)
        try:
            proc = testing.NodeProcess(target, args=ros_args, namespace=NAMESPACE,
                                       node_name=node, graph_node=rt.node,
                                       ready_timeout=ready_timeout)
            proc.start()
        except (RuntimeError, FileNotFoundError) as exc:
            raise SoakError(f'{node} did not start: {str(exc).splitlines()[0]}') from None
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
        sent: dict[int, float] = {}
        rss_samples: list[tuple[int, int]] = []
        rss_warm = None
        died = False
        try:
            deadline = time.monotonic() + 20.0
            while (pub_c.get_subscription_count() < 1 or pub_d.get_subscription_count() < 1) \
                    and time.monotonic() < deadline:
                time.sleep(0.05)
            time.sleep(0.5)  # let the reverse (output) matching settle too
            period = 1.0 / rate
            t0 = time.monotonic()
            source_iter = _iter_forever(msgs)
            last_sample = 0.0
            for i in range(frames):
                target_t = t0 + i * period
                delay = target_t - time.monotonic()
                if delay > 0:
                    time.sleep(delay)
                color, depth, info = next(source_iter)
                stamp = time.time_ns()
                for m in (color, depth, info):
                    m.header.stamp.sec = stamp // 1_000_000_000
                    m.header.stamp.nanosec = stamp % 1_000_000_000
                pub_i.publish(info)
                pub_d.publish(depth)
                pub_c.publish(color)
                sent[stamp] = time.monotonic()
                if not proc.running():
                    died = True
                    break
                if i + 1 == warmup:
                    rss_warm = _rss_bytes(proc.proc.pid)  # type: ignore[union-attr]
                    rss_samples.append((i + 1, rss_warm))
                now = time.monotonic()
                if now - last_sample > 1.0:
                    last_sample = now
                    rss_samples.append((i + 1, _rss_bytes(proc.proc.pid)))  # type: ignore
                    if progress and len(rss_samples) % 10 == 0:
                        print(f'[soak] {node}: {i + 1}/{frames} frames, '
                              f'{len(received)} outputs, '
                              f'rss {rss_samples[-1][1] / 2**20:.1f} MB', file=sys.stderr)
            send_s = time.monotonic() - t0
            # Wait for the tail: outputs stop arriving (or settle_s passes).
            end = time.monotonic() + settle_s
            last_n, last_change = -1, time.monotonic()
            while time.monotonic() < end and not died:
                n = len(received)
                if n != last_n:
                    last_n, last_change = n, time.monotonic()
                elif time.monotonic() - last_change > 2.0:
                    break
                time.sleep(0.1)
            # Two more /diagnostics periods so the last status includes the tail's counts.
            n_diag = collector.count('/diagnostics')
            end = time.monotonic() + 5.0
            while collector.count('/diagnostics') < n_diag + 2 and time.monotonic() < end:
                time.sleep(0.05)
            if proc.running():
                rss_end = _rss_bytes(proc.proc.pid)  # type: ignore[union-attr]
                rss_samples.append((len(sent), rss_end))
            else:
                died = True
                rss_end = None
        finally:
            log = proc.output()
            code = proc.stop()
            stop.set()
            spinner.join(timeout=2.0)
        diags = collector.messages('/diagnostics')
    latencies = []
    seen = set()
    for stamp, recv_time in received:  # the spinner has stopped
        if stamp in sent and stamp not in seen:
            seen.add(stamp)
            latencies.append((recv_time - sent[stamp]) * 1000.0)
    diag_values: dict[str, str] = {}
    for m in diags:
        for s in m.status:
            if s.name.startswith(f'{node}:'):
                diag_values = {kv.key: kv.value for kv in s.values}
    drops = {k: int(v) for k, v in diag_values.items() if 'dropped' in k}
    growth, rss_base, rss_tail = rss_growth(rss_samples, warmup, len(sent))
    if rss_warm is None or rss_end is None:
        growth = None
    failures = []
    if died:
        failures.append(f'node exited early (code {code})')
    if growth is not None and growth > max_rss_growth_mb:
        failures.append(f'RSS grew {growth:.1f} MB after warm-up (> {max_rss_growth_mb} MB)')
    if rss_warm is None and not died:
        failures.append('no warm-up RSS sample')
    summary.update({
        'frames_sent': len(sent),
        'send_duration_s': round(send_s, 2),
        'achieved_rate_hz': round(len(sent) / max(send_s, 1e-9), 2),
        'outputs_received': len(received),
        'outputs_matched': len(latencies),
        'rss_warmup_mb': None if rss_warm is None else round(rss_warm / 2**20, 2),
        'rss_end_mb': None if rss_end is None else round(rss_end / 2**20, 2),
        'rss_max_mb': round(max(v for _, v in rss_samples) / 2**20, 2) if rss_samples else None,
        'rss_baseline_mb': None if rss_base is None else round(rss_base / 2**20, 2),
        'rss_tail_mb': None if rss_tail is None else round(rss_tail / 2**20, 2),
        'rss_growth_mb': None if growth is None else round(growth, 2),
        'rss_samples_mb': [(i, round(v / 2**20, 2)) for i, v in rss_samples],
        'latency_ms': {'p50': round(percentile(latencies, 50), 2),
                       'p90': round(percentile(latencies, 90), 2),
                       'p99': round(percentile(latencies, 99), 2),
                       'max': round(max(latencies), 2) if latencies else float('nan')},
        'drops': drops,
        'diagnostics': diag_values,
        'exit_code': code,
        'traceback_in_log': 'Traceback' in log,
        'max_rss_growth_mb': max_rss_growth_mb,
        'ok': not failures,
        'failures': failures,
    })
    return summary


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog='sdp-soak', description=__doc__.split('\n')[0])
    p.add_argument('--node', required=True, choices=sorted(OUTPUT_TOPICS))
    p.add_argument('--frames', type=int, default=10000, help='frames to send (default 10000)')
    p.add_argument('--rate', type=float, default=15.0, help='camera rate, Hz (default 15)')
    p.add_argument('--width', type=int, default=1280)
    p.add_argument('--height', type=int, default=720)
    p.add_argument('--bag', type=Path, default=None,
                   help='loop the frames of this bag instead of the synthetic scene')
    p.add_argument('--warmup', type=int, default=None,
                   help='warm-up frames before the RSS baseline (default max(100, frames / 5), '
                        'at most frames / 2)')
    p.add_argument('--settle', type=float, default=10.0,
                   help='max seconds to wait for the last outputs (default 10)')
    p.add_argument('--max-rss-growth-mb', type=float, default=10.0)
    p.add_argument('-p', '--param', action='append', default=[], metavar='NAME:=VALUE',
                   help='node parameter (repeatable)')
    p.add_argument('--json', action='store_true', help='print exactly one JSON object')
    p.add_argument('--quiet', action='store_true', help='no progress on stderr')
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    from sdp_ros.tools import testing
    env = testing.ros_environment()
    import os
    if os.environ.get('ROS_DOMAIN_ID'):
        env['ROS_DOMAIN_ID'] = os.environ['ROS_DOMAIN_ID']
    try:
        with testing.patched_environ(env):
            summary = run_soak(args.node, args.frames, args.rate, args.width, args.height,
                               bag=args.bag, warmup=args.warmup, settle_s=args.settle,
                               max_rss_growth_mb=args.max_rss_growth_mb, params=args.param,
                               progress=not args.quiet)
    except SoakError as exc:
        print(f'sdp-soak: error: {exc}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    if args.json:
        print(json.dumps(summary))
    else:
        lat = summary['latency_ms']
        print(f"sdp-soak {summary['node']}: {summary['frames_sent']} frames "
              f"{summary['width']}x{summary['height']} at {summary['achieved_rate_hz']} Hz, "
              f"{summary['outputs_received']} outputs; RSS {summary['rss_warmup_mb']} -> "
              f"{summary['rss_end_mb']} MB ({summary['rss_growth_mb']} MB); latency p50 "
              f"{lat['p50']} p90 {lat['p90']} p99 {lat['p99']} ms; drops {summary['drops']}"
              + ('' if summary['ok'] else f"; FAILED: {'; '.join(summary['failures'])}"))
    return 0 if summary['ok'] else 1


if __name__ == '__main__':
    sys.exit(main())
