"""Benchmarks of the background-distribution saliency for ``sdp-benchmark``.

Pure module (no rclpy). :func:`register` is called by
:func:`sdp_ros.tools.benchmark._register_known`:

* core ``bd_saliency_full``: :func:`sdp_ros.algorithms.bd_saliency.compute_saliency` with the
  default (``'rgbd'``) model on the frame's colour and metric depth;
* core ``bd_saliency_tracked``: the same plus the
  :class:`~sdp_ros.algorithms.focus_tracking.FocusTracker` update, i.e. what ``saliency_node``
  computes per frame;
* core ``bd_saliency_paper``: :meth:`~sdp_ros.algorithms.bd_saliency.BdConfig.paper` (Eqs. 1-8
  only), so that the cost of the departures shows side by side;
* node ``saliency_node``: end-to-end latency to its ``~/attention`` (Detection2DArray).

On a shared machine sequential timings drift with the load, so the module also has a
side-by-side mode that interleaves the three cores call by call and reports their medians and
ratios to the paper model (``--frames DIR`` times real frames instead of the synthetic one)::

    OMP_NUM_THREADS=1 taskset -c 1 python -m sdp_ros.tools.benchmark_saliency \
        --resolution 640x480 --repeats 100 [--frames ../shared/data/mosd_dev]
"""
from __future__ import annotations

import argparse
from collections.abc import Callable
import json
import statistics
import sys
import time
from typing import Any

from sdp_ros.algorithms.bd_saliency import BdConfig, compute_saliency
from sdp_ros.algorithms.focus_tracking import FocusTracker

CORE_NAME = 'bd_saliency_full'
TRACKED_NAME = 'bd_saliency_tracked'
PAPER_NAME = 'bd_saliency_paper'
NODE_EXE = 'saliency_node'


def core_factory(width: int, height: int, cfg: BdConfig | None = None
                 ) -> Callable[[Any], Any]:
    """``fn(frame)`` running the model (default: :class:`BdConfig`) on the frame."""
    config = BdConfig() if cfg is None else cfg

    def run(frame: Any) -> Any:
        return compute_saliency(frame.color_bgr, frame.depth_m, config)

    return run


def paper_factory(width: int, height: int) -> Callable[[Any], Any]:
    """``fn(frame)`` running :meth:`BdConfig.paper`."""
    return core_factory(width, height, BdConfig.paper())


def tracked_factory(width: int, height: int) -> Callable[[Any], Any]:
    """``fn(frame)``: the default model and one tracker update (the node's per-frame work).

    The same frame comes every call, so the tracker associates every focus: the cost of a
    steady stream.
    """
    model = core_factory(width, height)
    tracker = FocusTracker()

    def run(frame: Any) -> Any:
        res = model(frame)
        return tracker.update(frame.color_bgr, res.labels, res.attention)

    return run


def register(core: dict[str, Callable[[int, int], Callable[[Any], Any]]],
             nodes: list[Any]) -> None:
    """Add the core benchmarks and the node benchmark (idempotent)."""
    from sdp_ros.tools.benchmark import NodeBench

    core[CORE_NAME] = core_factory
    core[TRACKED_NAME] = tracked_factory
    core[PAPER_NAME] = paper_factory
    if all(n.exe != NODE_EXE for n in nodes):
        # output topic and type: sdp_ros.tools.frame_outputs.FRAME_OUTPUTS
        nodes.append(NodeBench.for_node(NODE_EXE))


def side_by_side(frames: list[Any], width: int, height: int, repeats: int
                 ) -> dict[str, dict[str, float]]:
    """Interleaved timings of the cores: per core the median and p90 (ms) and the ratio of its
    median to ``bd_saliency_paper``'s. Each repeat runs every core once on every frame."""
    cores = {CORE_NAME: core_factory(width, height), TRACKED_NAME: tracked_factory(width, height),
             PAPER_NAME: paper_factory(width, height)}
    for fn in cores.values():  # warm-up
        fn(frames[0])
    times: dict[str, list[float]] = {k: [] for k in cores}
    for _ in range(repeats):
        for frame in frames:
            for name, fn in cores.items():
                t0 = time.perf_counter()
                fn(frame)
                times[name].append((time.perf_counter() - t0) * 1e3)
    paper = statistics.median(times[PAPER_NAME])
    return {k: {'median_ms': statistics.median(v),
                'p90_ms': sorted(v)[int(0.9 * (len(v) - 1))],
                'ratio_to_paper': statistics.median(v) / paper, 'calls': len(v)}
            for k, v in times.items()}


def _frames(folder: str | None, width: int, height: int, limit: int) -> list[Any]:
    import cv2

    from sdp_ros.tools.benchmark import synthetic_frame
    if folder is None:
        return [synthetic_frame(width, height)]
    from types import SimpleNamespace

    from sdp_ros.data.frames import iter_frames_folder
    out = []
    for f in iter_frames_folder(folder, limit):
        size = (width, height)
        out.append(SimpleNamespace(
            color_bgr=cv2.resize(f.color_bgr, size, interpolation=cv2.INTER_AREA),
            depth_m=cv2.resize(f.depth_m, size, interpolation=cv2.INTER_NEAREST)))
    return out


def main(argv: list[str] | None = None) -> int:
    from sdp_ros.tools.benchmark import machine_description
    p = argparse.ArgumentParser(prog='python -m sdp_ros.tools.benchmark_saliency',
                                description='side-by-side timing of the BD saliency cores')
    p.add_argument('--resolution', default='640x480', help='WxH of the frames')
    p.add_argument('--repeats', type=int, default=100, help='rounds over the frames')
    p.add_argument('--frames', default=None, help='frames folder (default: synthetic frame)')
    p.add_argument('--limit', type=int, default=5, help='frames taken from --frames')
    args = p.parse_args(argv)
    w, h = (int(v) for v in args.resolution.lower().split('x'))
    res = side_by_side(_frames(args.frames, w, h, args.limit), w, h, args.repeats)
    print(json.dumps({'machine': machine_description(), 'resolution': args.resolution,
                      'frames': args.frames or 'synthetic', 'cores': res}, indent=2))
    return 0


if __name__ == '__main__':
    sys.exit(main())
