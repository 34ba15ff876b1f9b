"""``sdp-benchmark``: core functions, the message path and node latency, side by side in one run.

``sdp-benchmark`` measures, at 320x240, 640x480, 1280x720 and 1920x1080 (ZED HD1080):

1. **core functions** (pure algorithm calls registered by ``benchmark_*.py``) on a synthetic
   ZED-style frame: median of repeated calls after warm-up, and each one's ratio to copying one
   1280x720 float32 depth frame (``frame_copy`` at 1280x720, measured in the same run);
2. the **message path** of an RGB-D node, step by step in this process (``msg_*``: deserialize
   the bgra8 colour and 32FC1 depth messages, convert them to arrays, build and serialize the
   pass-through's two output images), with the same ratio;
3. every registered **node**'s end-to-end latency (camera stamp -> first per-frame output
   received here; :mod:`sdp_ros.tools.latency`) at a fixed rate, next to the **floor** (the
   bare rclpy subscriber of :mod:`sdp_ros.tools.probes`: the same two messages delivered into a
   process that does nothing with them; ``bare_subscriber_raw`` also skips deserialization) and
   the pass-through node, with ratios to both, each node's CPU time per frame and where its
   time goes (camera publish, inputs delivered, hand-off to the worker, conversion, algorithm
   up to the first output, output hop), and the ratio to the pass-through without the
   algorithm's own time;
4. optionally (``--people-seconds``) the people pipeline of :mod:`sdp_ros.tools.people_pipeline`.

It prints tables, writes ``benchmark.json`` and ``benchmark.png`` (time against megapixels for
every core, message step and node, with the pass-through line) to ``--out``. Benchmarks are not
tests: figures depend on the machine, which the JSON names (with the load average).
"""
from __future__ import annotations

import argparse
from collections.abc import Callable
from dataclasses import dataclass
import functools
import json
import os
import pathlib
import platform
import statistics
import sys
import time
from typing import Any

import numpy as np

from sdp_ros.tools.frame_outputs import FRAME_OUTPUTS, output_topic

RESOLUTIONS = {'320x240': (320, 240), '640x480': (640, 480), '1280x720': (1280, 720),
               '1920x1080': (1920, 1080)}
#: The reference every core and message step is compared with.
COPY_NAME, COPY_RES = 'frame_copy', '1280x720'
#: The floor probes (bare subscriber) and the baseline node, always measured first.
FLOOR, FLOOR_RAW, BASELINE = 'bare_subscriber', 'bare_subscriber_raw', 'passthrough_node'


@dataclass(frozen=True)
class NodeBench:
    """A node to benchmark: executable, its per-frame output topic and message type."""

    exe: str
    output_topic: str  # relative to the benchmark's namespace: '/<exe>/<topic>'
    output_type: str  # 'sensor_msgs/msg/Image' or 'vision_msgs/msg/Detection2DArray'
    params: tuple[tuple[str, str], ...] = ()

    @classmethod
    def for_node(cls, exe: str, params: tuple[tuple[str, str], ...] = ()) -> NodeBench:
        """The bench of ``exe`` with its output from :data:`FRAME_OUTPUTS`."""
        return cls(exe, output_topic(exe), FRAME_OUTPUTS[exe][1], params)


#: Nodes timed end to end; the first is the baseline. ``benchmark_*.py`` register more.
NODE_BENCHES: list[NodeBench] = [NodeBench.for_node(BASELINE)]

#: Core functions timed per resolution: name -> factory(width, height) -> callable(frame).
CORE_BENCHES: dict[str, Callable[[int, int], Callable[[Any], Any]]] = {}


def machine_description() -> dict[str, Any]:
    """What the figures were measured on (CPU, cores, load average at the call)."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in pathlib.Path('/proc/cpuinfo').read_text().splitlines():
            if line.startswith('model name'):
                cpu = line.split(':', 1)[1].strip()
                break
    except OSError:
        pass
    try:
        load = [round(v, 2) for v in os.getloadavg()]
    except OSError:
        load = []
    return {'cpu': cpu, 'cores': os.cpu_count(), 'python': platform.python_version(),
            'platform': platform.platform(), 'load_average': load}


def synthetic_frame(width: int, height: int, seed: int = 0) -> Any:
    """One deterministic RGB-D frame at the given size (ZED-style corridor)."""
    from sdp_ros.data import synth_zed
    _, frames = synth_zed.generate('corridor', n_frames=1, seed=seed, width=width,
                                   height=height)
    return next(iter(frames))


def time_call(fn: Callable[[], Any], repeats: int, warmup: int = 3,
              budget_s: float | None = None, min_repeats: int = 5) -> dict[str, float]:
    """Median / p90 wall time of ``fn`` in milliseconds over ``repeats`` calls (fewer, but at
    least ``min_repeats``, once ``budget_s`` seconds have been spent)."""
    for _ in range(warmup):
        fn()
    times: list[float] = []
    start = time.perf_counter()
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append((time.perf_counter() - t0) * 1e3)
        if budget_s is not None and len(times) >= min_repeats and \
                time.perf_counter() - start > budget_s:
            break
    times.sort()
    return {'median_ms': statistics.median(times), 'p90_ms': times[int(0.9 * (len(times) - 1))],
            'n': len(times)}


# --------------------------------------------------------------------------- message steps


def message_steps(frame: Any) -> dict[str, Callable[[], Any]]:
    """The pass-through's message path on ``frame``, one zero-argument callable per step."""
    from rclpy.serialization import deserialize_message, serialize_message
    from sensor_msgs.msg import Image
    from std_msgs.msg import Header

    from sdp_ros.messages import image_io
    from sdp_ros.tools.latency import camera_frame
    cam = camera_frame(frame.color_bgr, frame.depth_m)
    color_bytes, depth_bytes = serialize_message(cam.color), serialize_message(cam.depth)
    bgr, depth = image_io.image_to_bgr(cam.color), image_io.image_to_depth_m(cam.depth)
    header = Header(frame_id='bench')
    out_color, out_depth = image_io.bgr_to_image(bgr, header), image_io.float32_to_image(
        depth, header)
    src = np.asarray(frame.depth_m, np.float32)
    return {
        COPY_NAME: src.copy,
        'msg_deserialize_color': lambda: deserialize_message(color_bytes, Image),
        'msg_deserialize_depth': lambda: deserialize_message(depth_bytes, Image),
        'msg_bgra_to_bgr': lambda: image_io.image_to_bgr(cam.color),
        'msg_depth_to_m': lambda: image_io.image_to_depth_m(cam.depth),
        'msg_build_color': lambda: image_io.bgr_to_image(bgr, header),
        'msg_build_depth': lambda: image_io.float32_to_image(depth, header),
        'msg_serialize_color': lambda: serialize_message(out_color),
        'msg_serialize_depth': lambda: serialize_message(out_depth),
    }


def _bind(fn: Callable[[Any], Any], frame: Any) -> Callable[[], Any]:
    return lambda: fn(frame)


def bench_cores(resolutions: list[str], repeats: int, budget_s: float | None = None,
                steps: bool = True, progress: bool = False) -> dict[str, dict[str, Any]]:
    """Core functions and message steps per resolution, with ``ratio_to_copy_720p``."""
    results: dict[str, dict[str, Any]] = {}
    res_all = list(resolutions) if COPY_RES in resolutions else [*resolutions, COPY_RES]
    for res in res_all:
        w, h = RESOLUTIONS[res]
        frame = synthetic_frame(w, h)
        calls: dict[str, Callable[[], Any]] = {}
        step_calls = message_steps(frame)
        calls[COPY_NAME] = step_calls.pop(COPY_NAME)
        if res in resolutions:
            if steps:
                calls.update(step_calls)
            for name, factory in CORE_BENCHES.items():
                calls[name] = _bind(factory(w, h), frame)
        for name, call in calls.items():
            if progress:
                print(f'[sdp-benchmark] {name} {res}', file=sys.stderr, flush=True)
            stats: dict[str, Any] = dict(time_call(call, repeats, budget_s=budget_s))
            stats['fps'] = 1e3 / stats['median_ms'] if stats['median_ms'] > 0 else float('inf')
            results.setdefault(name, {})[res] = stats
    ref = results[COPY_NAME][COPY_RES]['median_ms']
    for per_res in results.values():
        for stats in per_res.values():
            stats['ratio_to_copy_720p'] = stats['median_ms'] / ref if ref > 0 else None
    return results


# --------------------------------------------------------------------------- nodes


def bench_nodes(resolutions: list[str], n_frames: int, rate_hz: float, floor: bool = True,
                progress: bool = False, rounds: int = 2) -> dict[str, Any]:
    """Floor probes, pass-through and every node of NODE_BENCHES, per resolution.

    Each resolution runs ``rounds`` rounds of every probe and node, the order reversed every
    other round, ``n_frames / rounds`` timed frames each; the frames are pooled per node, so
    a load change on the shared machine hits all of them alike.
    """
    from sdp_ros.tools.latency import (
        camera_frame,
        combine_runs,
        floor_run,
        latency_result,
        node_run,
    )

    results: dict[str, Any] = {}
    rounds = max(1, int(rounds))
    per_round = max(1, int(round(n_frames / rounds)))
    for res in resolutions:
        w, h = RESOLUTIONS[res]
        frame = synthetic_frame(w, h)
        cam = [camera_frame(frame.color_bgr, frame.depth_m)]
        jobs: list[tuple[str, Callable[[], dict[str, Any]]]] = []
        if floor:
            jobs += [(FLOOR, functools.partial(floor_run, cam, per_round, rate_hz)),
                     (FLOOR_RAW, functools.partial(floor_run, cam, per_round, rate_hz,
                                                   raw=True))]
        jobs += [(nb.exe, functools.partial(node_run, nb, cam, per_round, rate_hz))
                 for nb in NODE_BENCHES]
        runs: dict[str, list[dict[str, Any]]] = {name: [] for name, _ in jobs}
        for r in range(rounds):
            for name, job in (jobs if r % 2 == 0 else jobs[::-1]):
                if progress:
                    print(f'[sdp-benchmark] {name} {res} (round {r + 1}/{rounds})',
                          file=sys.stderr, flush=True)
                runs[name].append(job())
        per_node = {name: latency_result(combine_runs(rs)) for name, rs in runs.items()}
        add_ratios(per_node, NODE_BENCHES[0].exe)
        results[res] = per_node
    return results


def add_ratios(per_node: dict[str, Any], baseline: str = BASELINE) -> None:
    """``ratio_to_floor``, ``ratio_to_passthrough`` and ``ratio_to_passthrough_excl_algorithm``
    (the node's latency without its ``algorithm`` time, i.e. the stage from converted arrays to
    its first output's publish call, over the pass-through's whole latency: what the node's
    plumbing costs next to the pass-through's) for every entry of ``per_node``."""
    floor_ms = per_node.get(FLOOR, {}).get('median_ms')
    base_ms = per_node.get(baseline, {}).get('median_ms')
    for exe, stats in per_node.items():
        med = stats.get('median_ms')
        stats['ratio_to_floor'] = (med / floor_ms) if (med and floor_ms) else None
        stats['ratio_to_passthrough'] = (med / base_ms) if (med and base_ms) else None
        alg = stats.get('breakdown_ms', {}).get('algorithm')
        stats['ratio_to_passthrough_excl_algorithm'] = (
            (med - alg) / base_ms if (med and base_ms and alg is not None
                                      and not exe.startswith(FLOOR)) else None)


# --------------------------------------------------------------------------- report


def _fmt(v: float | None, spec: str = '7.2f', none: str = '-') -> str:
    return format(v, spec) if v is not None else none.rjust(len(format(0.0, spec)))


def print_report(report: dict[str, Any]) -> None:
    m = report['machine']
    print(f"machine: {m['cpu']} ({m['cores']} cores), load average {m.get('load_average')}")
    cores = report.get('cores') or {}
    if cores:
        ref = cores[COPY_NAME][COPY_RES]['median_ms']
        print(f'\ncore functions and message steps (median ms; x copy = / {COPY_NAME} '
              f'{COPY_RES} = {ref:.3f} ms):')
        for name, per_res in cores.items():
            for res, s in per_res.items():
                print(f"  {name:24s} {res:>9s} {s['median_ms']:10.3f} ms {s['fps']:9.1f} fps "
                      f"{s['ratio_to_copy_720p']:8.2f}x copy  (n={s['n']})")
    nodes = report.get('nodes') or {}
    if nodes:
        print('\nnode end-to-end latency (camera stamp -> first output received; floor = bare '
              'subscriber, pair delivered):')
        print('  x pass-alg: (latency - algorithm) / pass-through latency; cpu/fr: node CPU ms '
              'per frame; then medians of the per-frame stages (ms)')
        print(f"  {'node':22s} {'res':>9s} {'median':>8s} {'p90':>8s} {'recv':>7s} "
              f"{'x floor':>7s} {'x pass':>7s} {'x p-alg':>7s} {'cpu/fr':>7s} | {'camera':>7s} "
              f"{'inputs':>7s} {'handoff':>7s} {'convert':>7s} {'algor.':>7s} {'output':>7s}")
        for res, per_node in nodes.items():
            for exe, s in per_node.items():
                if s.get('median_ms') is None:
                    print(f"  {exe:22s} {res:>9s}  no output ({s.get('error', '')[:200]})")
                    continue
                b = s.get('breakdown_ms', {})
                print(f"  {exe:22s} {res:>9s} {s['median_ms']:8.2f} {s['p90_ms']:8.2f} "
                      f"{s['received']:3d}/{s['sent']:<3d} "
                      f"{_fmt(s.get('ratio_to_floor'), '6.2f')}x"
                      f" {_fmt(s.get('ratio_to_passthrough'), '6.2f')}x "
                      f"{_fmt(s.get('ratio_to_passthrough_excl_algorithm'), '6.2f')}x "
                      f"{_fmt(s.get('cpu_ms_per_frame'), '7.1f')} | "
                      + ' '.join(_fmt(b.get(k), '7.2f') for k in
                                 ('camera', 'inputs', 'handoff', 'convert', 'algorithm',
                                  'output')))
    people = report.get('people')
    if people:
        from sdp_ros.tools.people_pipeline import print_summary
        print()
        print_summary(people)


def _megapixels(res: str) -> float:
    w, h = RESOLUTIONS[res]
    return w * h / 1e6


def plot_report(report: dict[str, Any], path: str | pathlib.Path) -> pathlib.Path:
    """Time against megapixels: cores, message steps, nodes (pass-through line in each)."""
    from sdp_ros.evaluation.common import pyplot, save_figure
    plt = pyplot()
    cores = report.get('cores') or {}
    nodes = report.get('nodes') or {}
    fig, axes = plt.subplots(1, 3, figsize=(16, 5.2))
    for ax in axes:
        ax.set_prop_cycle(color=plt.get_cmap('tab10').colors[:7] + plt.get_cmap('Dark2').colors)
    passthrough = [(_megapixels(r), per[BASELINE]['median_ms']) for r, per in nodes.items()
                   if per.get(BASELINE, {}).get('median_ms')]

    def line(ax: Any, pts: list[tuple[float, float]], label: str, **kw: Any) -> None:
        if pts:
            xs, ys = zip(*sorted(pts), strict=True)
            ax.plot(xs, ys, marker='o', label=label, **kw)

    groups = [('core functions', [n for n in cores if not n.startswith('msg_')]),
              ('message path steps (in process)',
               [COPY_NAME] + [n for n in cores if n.startswith('msg_')])]
    for ax, (title, names) in zip(axes[:2], groups, strict=True):
        for name in names:
            if name not in cores:
                continue
            pts = [(_megapixels(r), s['median_ms']) for r, s in cores[name].items()]
            line(ax, pts, name, **({'linestyle': ':', 'color': 'grey'} if name == COPY_NAME
                                   else {}))
        line(ax, passthrough, 'passthrough_node (end to end)', color='black', linewidth=2.5)
        ax.set_title(title)
    ax = axes[2]
    node_names: list[str] = []
    for per in nodes.values():
        node_names += [n for n in per if n not in node_names]
    for name in node_names:
        pts = [(_megapixels(r), per[name]['median_ms']) for r, per in nodes.items()
               if per.get(name, {}).get('median_ms')]
        style: dict[str, Any] = {}
        if name == BASELINE:
            style = {'color': 'black', 'linewidth': 2.5}
        elif name.startswith(FLOOR):
            style = {'color': 'grey', 'linestyle': '--' if name == FLOOR else ':'}
        line(ax, pts, name, **style)
    ax.set_title('nodes: camera stamp -> first output received')
    for ax in axes:
        ax.set_xlabel('megapixels')
        ax.set_ylabel('median time, ms (log)')
        ax.set_yscale('log')
        ax.grid(True, which='both', alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)
    m = report['machine']
    return save_figure(fig, path, f"sdp-benchmark on {m['cpu']} ({m['cores']} cores), load "
                                  f"average {m.get('load_average')}", dpi=90)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog='sdp-benchmark', description=__doc__.split('\n')[0])
    parser.add_argument('--resolutions', nargs='+', default=list(RESOLUTIONS),
                        choices=list(RESOLUTIONS))
    parser.add_argument('--repeats', type=int, default=200, help='core calls per resolution')
    parser.add_argument('--core-budget-s', type=float, default=10.0,
                        help='stop timing a core after this many seconds (at least 5 calls)')
    parser.add_argument('--frames', type=int, default=100,
                        help='timed frames sent to each node (split over --node-rounds)')
    parser.add_argument('--node-rounds', type=int, default=2,
                        help='interleaved rounds of the node runs (order reversed every other '
                             'round; frames pooled)')
    parser.add_argument('--rate', type=float, default=10.0, help='frame rate sent to nodes, Hz')
    parser.add_argument('--no-nodes', action='store_true', help='only time core functions')
    parser.add_argument('--no-cores', action='store_true', help='only time nodes')
    parser.add_argument('--no-steps', action='store_true', help='skip the message path steps')
    parser.add_argument('--no-floor', action='store_true', help='skip the bare subscribers')
    parser.add_argument('--only', nargs='*', default=None,
                        help='restrict to these core names / node executables (the frame copy, '
                             'floor and pass-through are always measured)')
    parser.add_argument('--people-seconds', type=float, default=0.0,
                        help='also run the people pipeline for this long per configuration '
                             '(sdp_ros.tools.people_pipeline; 0 = skip)')
    parser.add_argument('--out', type=pathlib.Path, default=None,
                        help='write benchmark.json and benchmark.png here')
    parser.add_argument('--quiet', action='store_true', help='no progress on stderr')
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    _register_known()
    if args.only:
        keep = set(args.only)
        for name in list(CORE_BENCHES):
            if name not in keep:
                del CORE_BENCHES[name]
        NODE_BENCHES[:] = [NODE_BENCHES[0]] + [n for n in NODE_BENCHES[1:] if n.exe in keep]
    from sdp_ros.nodes.rgbd_base import keep_image_buffers
    from sdp_ros.tools.ros_env import patched_environ, ros_environment
    keep_image_buffers()  # the camera and the receiver here allocate like a node
    env = ros_environment()
    if os.environ.get('ROS_DOMAIN_ID'):
        env['ROS_DOMAIN_ID'] = os.environ['ROS_DOMAIN_ID']
    progress = not args.quiet
    report: dict[str, Any] = {'machine': machine_description(), 'cores': {}, 'nodes': {},
                              'settings': {'repeats': args.repeats, 'frames': args.frames,
                                           'node_rounds': args.node_rounds,
                                           'rate_hz': args.rate,
                                           'resolutions': args.resolutions}}
    with patched_environ(env):
        if not args.no_cores:
            report['cores'] = bench_cores(args.resolutions, args.repeats, args.core_budget_s,
                                          steps=not args.no_steps, progress=progress)
        if not args.no_nodes:
            report['nodes'] = bench_nodes(args.resolutions, args.frames, args.rate,
                                          floor=not args.no_floor, progress=progress,
                                          rounds=args.node_rounds)
        if args.people_seconds > 0:
            from sdp_ros.tools import people_pipeline
            report['people'] = people_pipeline.run(seconds=args.people_seconds,
                                                   progress=progress)
    report['machine']['load_average_end'] = machine_description()['load_average']
    print_report(report)
    if args.out:
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / 'benchmark.json').write_text(json.dumps(report, indent=2))
        print(f'\nwrote {args.out / "benchmark.json"}')
        if report['cores'] or report['nodes']:
            print(f'wrote {plot_report(report, args.out / "benchmark.png")}')
    return 0


def _register_known() -> None:
    """Register the benchmarks of every algorithm module that is installed."""
    import importlib

    for mod in ('sdp_ros.tools.benchmark_sdp', 'sdp_ros.tools.benchmark_discovery',
                'sdp_ros.tools.benchmark_saliency'):
        try:
            m = importlib.import_module(mod)
        except ImportError:
            continue
        m.register(CORE_BENCHES, NODE_BENCHES)


if __name__ == '__main__':
    sys.exit(main())
