"""Benchmark harness: core-function timings and node end-to-end latency, side by side.

``sdp-benchmark`` times

1. every registered *core* function (pure algorithm calls) on synthetic frames at
   320x240, 640x480 and 1280x720 (median of repeated calls after warm-up), and
2. every registered *node*'s end-to-end latency (input header stamp -> output received in this
   process) when fed synthetic RGB-D frames at a fixed rate, with the trivial
   ``passthrough_node`` run as the baseline in the same run; ratios are node / pass-through.

Results are printed as a table and written as JSON (``--out DIR``). Benchmarks are not tests:
figures depend on the machine, which the JSON names.
"""
from __future__ import annotations

import argparse
from collections.abc import Callable
from dataclasses import dataclass
import json
import os
import pathlib
import platform
import statistics
import sys
import time
from typing import Any

import numpy as np

RESOLUTIONS = {'320x240': (320, 240), '640x480': (640, 480), '1280x720': (1280, 720)}


@dataclass(frozen=True)
class NodeBench:
    """A node to benchmark: executable, its per-frame output topic and message type."""

    exe: str
    output_topic: str
    output_type: str  # 'sensor_msgs/msg/Image' or 'vision_msgs/msg/Detection2DArray'
    params: tuple[tuple[str, str], ...] = ()


#: Nodes timed end to end; the first is the baseline. Later issues register more here.
NODE_BENCHES: list[NodeBench] = [
    NodeBench('passthrough_node', '/passthrough_node/color', 'sensor_msgs/msg/Image'),
]

#: Core functions timed per resolution: name -> factory(width, height) -> callable(frame).
CORE_BENCHES: dict[str, Callable[[int, int], Callable[[Any], Any]]] = {}

#: Reference operations timed right before every core at the same resolution (same factory
#: signature), reported as ``ratio_to_<name>`` = core median / reference median.
REFERENCE_BENCHES: dict[str, Callable[[int, int], Callable[[Any], Any]]] = {}


def machine_description() -> dict[str, Any]:
    """What the figures were measured on."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in pathlib.Path('/proc/cpuinfo').read_text().splitlines():
            if line.startswith('model name'):
                cpu = line.split(':', 1)[1].strip()
                break
    except OSError:
        pass
    return {'cpu': cpu, 'cores': os.cpu_count(), 'python': platform.python_version(),
            'platform': platform.platform()}


def synthetic_frame(width: int, height: int, seed: int = 0) -> Any:
    """One deterministic RGB-D frame at the given size (ZED-style scene if available)."""
    try:
        from sdp_ros.data import synth_zed
        _, frames = synth_zed.generate('corridor', n_frames=1, seed=seed, width=width,
                                       height=height)
        return next(iter(frames))
    except ImportError:  # pragma: no cover - synth module always ships
        rng = np.random.default_rng(seed)
        from sdp_ros.data.synth_common import SynthFrame
        color = rng.integers(0, 255, (height, width, 3), dtype=np.uint8)
        depth = rng.uniform(1.0, 10.0, (height, width)).astype(np.float32)
        return SynthFrame(0, color, depth, None, np.zeros((height, width), np.uint16))


def time_call(fn: Callable[[], Any], repeats: int, warmup: int = 3) -> dict[str, float]:
    """Median / p90 wall time of ``fn`` in milliseconds."""
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append((time.perf_counter() - t0) * 1e3)
    times.sort()
    return {'median_ms': statistics.median(times), 'p90_ms': times[int(0.9 * (len(times) - 1))],
            'n': len(times)}


def bench_cores(resolutions: list[str], repeats: int) -> dict[str, dict[str, Any]]:
    results: dict[str, dict[str, Any]] = {}
    for name, factory in CORE_BENCHES.items():
        results[name] = {}
        for res in resolutions:
            w, h = RESOLUTIONS[res]
            frame = synthetic_frame(w, h)
            fn = factory(w, h)

            def call(fn: Callable[[Any], Any] = fn, frame: Any = frame) -> Any:
                return fn(frame)
            refs = {}
            for ref, ref_factory in REFERENCE_BENCHES.items():
                ref_fn = ref_factory(w, h)

                def ref_call(f: Callable[[Any], Any] = ref_fn, fr: Any = frame) -> Any:
                    return f(fr)
                refs[ref] = time_call(ref_call, repeats)['median_ms']
            stats: dict[str, Any] = dict(time_call(call, repeats))
            stats['fps'] = 1e3 / stats['median_ms'] if stats['median_ms'] > 0 else float('inf')
            for ref, med in refs.items():
                stats[f'{ref}_median_ms'] = med
                stats[f'ratio_to_{ref}'] = stats['median_ms'] / med if med > 0 else None
            results[name][res] = stats
    return results


def bench_nodes(resolutions: list[str], n_frames: int, rate_hz: float) -> dict[str, Any]:
    """End-to-end latency of each node in NODE_BENCHES, pass-through first."""
    from sdp_ros.tools.latency import measure_node_latency

    results: dict[str, Any] = {}
    for res in resolutions:
        w, h = RESOLUTIONS[res]
        frame = synthetic_frame(w, h)
        per_node = {}
        for nb in NODE_BENCHES:
            per_node[nb.exe] = measure_node_latency(nb, frame, n_frames=n_frames,
                                                    rate_hz=rate_hz)
        base = per_node[NODE_BENCHES[0].exe].get('median_ms')
        for stats in per_node.values():
            med = stats.get('median_ms')
            stats['ratio_to_passthrough'] = (med / base) if (med and base) else None
        results[res] = per_node
    import rclpy
    if rclpy.ok():
        rclpy.shutdown()  # joins DDS threads; avoids 'terminate called' at interpreter exit
    return results


def _print_table(report: dict[str, Any]) -> None:
    print(f"machine: {report['machine']['cpu']} ({report['machine']['cores']} cores)")
    if report['cores']:
        print('\ncore functions (median ms, fps):')
        for name, per_res in report['cores'].items():
            for res, s in per_res.items():
                refs = ''.join(f"  {s[f'ratio_to_{r}']:5.2f}x {r} ({s[f'{r}_median_ms']:.3f} ms)"
                               for r in REFERENCE_BENCHES if s.get(f'ratio_to_{r}') is not None)
                print(f"  {name:28s} {res:>9s}  {s['median_ms']:9.3f} ms  {s['fps']:9.1f} fps"
                      f"{refs}")
    if report['nodes']:
        print('\nnode end-to-end latency (stamp -> output received):')
        for res, per_node in report['nodes'].items():
            for exe, s in per_node.items():
                if s.get('median_ms') is None:
                    print(f'  {exe:28s} {res:>9s}  no output ({s.get("error", "")})')
                    continue
                ratio = s.get('ratio_to_passthrough')
                rtxt = f'{ratio:5.2f}x' if ratio is not None else '   - '
                print(f"  {exe:28s} {res:>9s}  median {s['median_ms']:8.2f} ms  "
                      f"p90 {s['p90_ms']:8.2f} ms  recv {s['received']}/{s['sent']}  {rtxt}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='sdp-benchmark', description=__doc__.split('\n')[0])
    parser.add_argument('--resolutions', nargs='+', default=list(RESOLUTIONS),
                        choices=list(RESOLUTIONS))
    parser.add_argument('--repeats', type=int, default=200, help='core calls per resolution')
    parser.add_argument('--frames', type=int, default=60, help='frames sent to each node')
    parser.add_argument('--rate', type=float, default=10.0, help='frame rate sent to nodes, Hz')
    parser.add_argument('--no-nodes', action='store_true', help='only time core functions')
    parser.add_argument('--no-cores', action='store_true', help='only time nodes')
    parser.add_argument('--only', nargs='*', default=None,
                        help='restrict to these core names / node executables')
    parser.add_argument('--out', type=pathlib.Path, default=None, help='write benchmark.json here')
    args = parser.parse_args(argv)
    _register_known()
    if args.only:
        keep = set(args.only)
        for name in list(CORE_BENCHES):
            if name not in keep:
                del CORE_BENCHES[name]
        NODE_BENCHES[:] = [NODE_BENCHES[0]] + [n for n in NODE_BENCHES[1:] if n.exe in keep]
    report: dict[str, Any] = {'machine': machine_description(), 'cores': {}, 'nodes': {}}
    if not args.no_cores:
        report['cores'] = bench_cores(args.resolutions, args.repeats)
    if not args.no_nodes:
        report['nodes'] = bench_nodes(args.resolutions, args.frames, args.rate)
    _print_table(report)
    if args.out:
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / 'benchmark.json').write_text(json.dumps(report, indent=2))
        print(f'\nwrote {args.out / "benchmark.json"}')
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
        references = getattr(m, 'references', None)
        if references is not None:
            REFERENCE_BENCHES.update(references())


if __name__ == '__main__':
    sys.exit(main())
