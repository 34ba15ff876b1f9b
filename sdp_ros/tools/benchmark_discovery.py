"""Benchmarks of the late-fusion object discovery for ``sdp-benchmark``, and a CPU-time CLI.

Pure module (no rclpy). :func:`register` is called by
:func:`sdp_ros.tools.benchmark._register_known`:

* core ``vocus2``: :func:`sdp_ros.algorithms.vocus2.vocus2_saliency` (cluttered-indoor preset, as
  :class:`~sdp_ros.algorithms.discovery.DiscoveryConfig` uses it) on ``frame.color_bgr``;
* core ``discovery_m4``: :func:`sdp_ros.algorithms.discovery.discover_objects` with the
  defaults (late fusion M4, SVM ranking R3, 50 candidates; frames wider than 640 px are
  processed at 640 px) on the frame's colour + metric depth;
* node ``discovery_node``: end-to-end latency to its ``~/candidates`` (Detection2DArray).

``python -m sdp_ros.tools.benchmark_discovery [--frames DIR ...]`` times the same core calls
with both wall and CPU time (``time.process_time``: the honest figure on a shared machine),
one OpenCV thread, on the synthetic frame at each ``--resolutions`` and on every frame of the
given frames folders (median over the frames of the per-frame median). ``discovery_m4`` runs
with one BLAS thread, as the node does by default (``blas_threads``): NumPy's OpenBLAS
otherwise starts a second thread for the SVM's kernel matrix, which on a loaded 2-core
machine costs more than it saves (docs/results/benchmark.md).

Targets (docs/results/benchmark.md): VOCUS2 <= 10 ms and M4 <= 100 ms median at 640x480 on
one core.
"""
from __future__ import annotations

import argparse
from collections.abc import Callable, Sequence
import json
import os
from pathlib import Path
import statistics
import sys
import time
from typing import Any

from sdp_ros.algorithms.camera import Intrinsics
from sdp_ros.algorithms.discovery import DiscoveryConfig, discover_objects
from sdp_ros.algorithms.discovery_ranking import resolve_svm_model_path
from sdp_ros.algorithms.vocus2 import Vocus2Config, vocus2_saliency

NODE_EXE = 'discovery_node'


def _intrinsics(width: int, height: int) -> Intrinsics:
    """Intrinsics of :func:`sdp_ros.tools.benchmark.synthetic_frame` (the ZED-style camera)."""
    try:
        from sdp_ros.data.synth_zed import camera_for_size
        cam = camera_for_size(width, height)
        return Intrinsics(float(cam.fx), float(cam.fy), float(cam.cx), float(cam.cy),
                          int(width), int(height))
    except ImportError:  # pragma: no cover - the synthetic camera always ships
        f = 0.8 * width  # the node's documented fallback
        return Intrinsics(f, f, (width - 1) / 2.0, (height - 1) / 2.0, int(width), int(height))


def vocus2_factory(width: int, height: int) -> Callable[[Any], Any]:
    """``fn(frame)`` computing the VOCUS2 map of ``frame.color_bgr``."""
    cfg = Vocus2Config.cluttered_indoor()

    def run(frame: Any) -> Any:
        return vocus2_saliency(frame.color_bgr, cfg)

    return run


def _m4_config() -> DiscoveryConfig:
    return DiscoveryConfig(method='M4', ranking='R3',
                           svm_model_path=resolve_svm_model_path('') or None)


def discovery_m4_factory(width: int, height: int) -> Callable[[Any], Any]:
    """``fn(frame)`` running the whole M4 + R3 pipeline on the frame, with one BLAS thread
    as ``discovery_node`` runs it (its ``blas_threads`` default)."""
    import threadpoolctl

    cfg = _m4_config()
    intr = _intrinsics(width, height)
    controller = threadpoolctl.ThreadpoolController()

    def run(frame: Any) -> Any:
        with controller.limit(limits=1, user_api='blas'):
            return discover_objects(frame.color_bgr, frame.depth_m, intr, cfg)

    return run


def register(core: dict[str, Callable[[int, int], Callable[[Any], Any]]],
             nodes: list[Any]) -> None:
    """Add the core benchmarks and the node benchmark (idempotent)."""
    from sdp_ros.tools.benchmark import NodeBench

    core['vocus2'] = vocus2_factory
    core['discovery_m4'] = discovery_m4_factory
    if all(n.exe != NODE_EXE for n in nodes):
        # output topic and type: sdp_ros.tools.frame_outputs.FRAME_OUTPUTS
        nodes.append(NodeBench.for_node(NODE_EXE))


def time_cpu(fn: Callable[[], Any], repeats: int, warmup: int = 2) -> dict[str, float]:
    """Median wall and CPU (``time.process_time``) milliseconds of ``fn``."""
    for _ in range(warmup):
        fn()
    wall, cpu = [], []
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        wall.append((time.perf_counter() - t0) * 1e3)
        cpu.append((time.process_time() - c0) * 1e3)
    return {'wall_ms_median': statistics.median(wall), 'cpu_ms_median': statistics.median(cpu),
            'cpu_ms_min': min(cpu), 'n': repeats}


def main(argv: Sequence[str] | None = None) -> int:
    import cv2

    from sdp_ros.data.frames import iter_frames_folder
    from sdp_ros.tools.benchmark import RESOLUTIONS, machine_description, synthetic_frame

    ap = argparse.ArgumentParser(prog='python -m sdp_ros.tools.benchmark_discovery',
                                 description='Wall and CPU time of VOCUS2 and the M4 pipeline.')
    ap.add_argument('--resolutions', nargs='*', default=['640x480', '1280x720'],
                    choices=list(RESOLUTIONS))
    ap.add_argument('--frames', nargs='*', type=Path, default=[],
                    help='frames folders timed frame by frame (e.g. .../mosd_clutter_dev)')
    ap.add_argument('--repeats', type=int, default=15, help='calls per frame (default 15)')
    ap.add_argument('--frame-repeats', type=int, default=3,
                    help='calls per frames-folder frame (default 3)')
    ap.add_argument('--out', type=Path, default=None, help='write benchmark_discovery.json')
    ap.add_argument('--blas-threads', type=int, default=1,
                    help="BLAS threads (default 1, as discovery_node's blas_threads; 0 = the "
                         'library default)')
    args = ap.parse_args(argv)
    cv2.setNumThreads(1)
    if args.blas_threads > 0:
        import threadpoolctl
        threadpoolctl.threadpool_limits(limits=args.blas_threads, user_api='blas')
    cfg = _m4_config()
    vcfg = Vocus2Config.cluttered_indoor()
    report: dict[str, Any] = {
        'machine': machine_description(), 'load_average': list(os.getloadavg()),
        'openblas_num_threads': os.environ.get('OPENBLAS_NUM_THREADS', '(default)'),
        'blas_threads': args.blas_threads or '(library default)',
        'synthetic': {}, 'frames': {}}
    def m4(bgr: Any, depth: Any, intr: Any) -> Callable[[], Any]:
        return lambda: discover_objects(bgr, depth, intr, cfg)

    def sal(bgr: Any) -> Callable[[], Any]:
        return lambda: vocus2_saliency(bgr, vcfg)

    for res in args.resolutions:
        w, h = RESOLUTIONS[res]
        frame = synthetic_frame(w, h)
        report['synthetic'][res] = {
            'vocus2': time_cpu(sal(frame.color_bgr), args.repeats),
            'discovery_m4': time_cpu(m4(frame.color_bgr, frame.depth_m, _intrinsics(w, h)),
                                     args.repeats)}
    for d in args.frames:
        per: list[dict[str, float]] = []
        for fr in iter_frames_folder(d):
            if fr.intrinsics is None:
                continue
            per.append(time_cpu(m4(fr.color_bgr, fr.depth_m, fr.intrinsics),
                                args.frame_repeats, warmup=1))
        if per:
            report['frames'][d.name] = {
                'frames': len(per),
                'discovery_m4_wall_ms_median': statistics.median(p['wall_ms_median']
                                                                 for p in per),
                'discovery_m4_cpu_ms_median': statistics.median(p['cpu_ms_median'] for p in per),
                'discovery_m4_cpu_ms_max': max(p['cpu_ms_median'] for p in per)}
    m = report['machine']
    print(f"machine: {m['cpu']} ({m['cores']} cores), load average "
          f"{' '.join(f'{v:.1f}' for v in report['load_average'])}, BLAS threads "
          f"{report['blas_threads']}, one OpenCV thread")
    for res, d in report['synthetic'].items():
        for name, s in d.items():
            print(f"  {name:14s} synthetic {res:>9s}  wall {s['wall_ms_median']:7.1f} ms  "
                  f"CPU {s['cpu_ms_median']:7.1f} ms (min {s['cpu_ms_min']:.1f})")
    for name, s in report['frames'].items():
        print(f"  discovery_m4   {name}: {s['frames']} frames, median wall "
              f"{s['discovery_m4_wall_ms_median']:.1f} ms, CPU "
              f"{s['discovery_m4_cpu_ms_median']:.1f} ms (slowest frame "
              f"{s['discovery_m4_cpu_ms_max']:.1f} ms)")
    if args.out:
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / 'benchmark_discovery.json').write_text(json.dumps(report, indent=2))
        print(f"wrote {args.out / 'benchmark_discovery.json'}", file=sys.stderr)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
