"""The people pipeline end to end: camera -> sdp_node -> people_detector (crops) against
camera -> people_detector (full frames), live, in one run.

::

    python -m sdp_ros.tools.people_pipeline --seconds 60 --rounds 2 --json
    sdp-benchmark --people-seconds 60 ...        # the same as a section of the benchmark

This process plays a ZED-style camera (bgra8 + 32FC1 + CameraInfo at ``--rate`` Hz, 15 by
default, the frames of ``--bag`` (default: the bundled ``bags/zed_corridor`` and
``bags/zed_outdoor``, 1280x720 with people ground truth; the same frames generated when the
checkout's bags are not found) in a loop, stamped with the publish
time) and runs each configuration in turn, each in its own namespace and node processes
(``python -m sdp_ros.nodes.<node>``, the code of the checkout, default parameters except
``sdp_node``'s ``margin_px``):

``crops``
    ``sdp_node -p margin_px:=64`` (``--margin-px``, the documented context in front of a
    detector) + ``people_detector input_mode:=crops`` on sdp_node's ``rois``,
    ``crops/image``, ``crops/camera_info``;
``full``
    ``people_detector input_mode:=full`` on the camera's colour image.

``--rounds`` alternates the two (crops, full, full, crops, ...) so that load changes on the
shared machine hit both. Per configuration, after ``--warmup-s``:

* ``detection_rate_hz``: ``~/detections`` messages per second (frames the detector finished;
  the rest were dropped as stale by the one-frame queue), ``boxes_per_s``;
* ``latency_ms``: camera stamp -> ``~/detections`` received here, p50 / p90 / p99;
* ``cpu_share`` of each node process (CPU time / wall time; 1.0 = one core) and their sum;
* ``drops``: the nodes' ``dropped_*`` counters from ``/diagnostics``;
* ``accuracy``: Eq. 4 ACC at IoU 0.5 (Jonker-Volgenant matching, :mod:`sdp_ros.evaluation.
  det_metrics`) of the frames that were processed, against the bag's ground truth with the
  rules of ``sdp-evaluate sdp`` (people within 13 m and at least 50 % visible; predictions
  beyond 13 m by their median depth removed).

``speedup`` = crops ``detection_rate_hz`` / full ``detection_rate_hz`` (goal: >= 1.6 at the
same accuracy). The output topic and type of the detector come from
:data:`sdp_ros.tools.frame_outputs.FRAME_OUTPUTS`; :func:`detection_boxes` reads the boxes.
"""
from __future__ import annotations

import argparse
import contextlib
from dataclasses import dataclass
import json
import os
from pathlib import Path
import sys
import threading
import time
from typing import Any
import uuid

import numpy as np

from sdp_ros.messages import detections
from sdp_ros.tools import launch_support
from sdp_ros.tools.frame_outputs import FRAME_OUTPUTS, message_class

#: ``sdp_node``'s ``margin_px`` in the crops configuration, as the launch files set it: the
#: context the README and docs/nodes/people_detector.md recommend in front of HOG at 1280x720
#: (the crops are all the detector sees; with the default 0 they cut people at the ROI border).
DETECTOR_MARGIN_PX = launch_support.DETECTOR_MARGIN_PX

#: Node processes of each configuration: (executable, --ros-args extras).
CONFIGS: dict[str, list[tuple[str, list[str]]]] = {
    'crops': [('sdp_node', []),  # + margin_px (config_nodes)
              ('people_detector', ['-p', 'input_mode:=crops', '-r', 'rois:=sdp_node/rois',
                                   '-r', 'crops/image:=sdp_node/crops/image',
                                   '-r', 'crops/camera_info:=sdp_node/crops/camera_info'])],
    'full': [('people_detector', ['-p', 'input_mode:=full', '-r', 'image:=color/image'])],
}
MAX_DEPTH_M, MIN_VISIBLE, IOU = 13.0, 0.5, 0.5
DETECTOR = 'people_detector'


def default_bags() -> list[Path]:
    from sdp_ros.tools.ros_env import BAGS_DIR
    return [p for p in (BAGS_DIR / 'zed_corridor', BAGS_DIR / 'zed_outdoor') if p.exists()]


def detection_boxes(msg: Any) -> np.ndarray:
    """``(N, 4)`` int xywh boxes of a vision_msgs/Detection2DArray (people_detector's
    ``~/detections``), rounded to whole pixels."""
    return np.rint(detections.boxes_xywh(msg)).astype(np.int64).reshape(-1, 4)


@dataclass
class PipelineFrame:
    """A camera frame with what the accuracy needs (ground truth, depth)."""

    camera: Any  # latency.CameraFrame
    gt: np.ndarray
    depth_m: np.ndarray


def _synthetic_eval_frames(n_per_scene: int = 16) -> list[Any]:
    """What the bundled ZED bags hold, generated (corridor + outdoor, seed 0, 1280x720)."""
    from sdp_ros.data import synth_zed
    from sdp_ros.data.frames import EvalFrame
    out = []
    for scene in ('corridor', 'outdoor'):
        cam, gen = synth_zed.generate(scene, n_frames=n_per_scene, seed=0, width=1280,
                                      height=720)
        for f in gen:
            assert f.depth_m is not None  # ZED frames have metric depth
            out.append(EvalFrame(str(f.stamp_ns), f.color_bgr, f.depth_m,
                                 (cam.fx, cam.fy, cam.cx, cam.cy), None, None,
                                 meta={'objects': f.objects}))
    return out


def load_frames(bags: list[Path]) -> list[PipelineFrame]:
    """The frames of ``bags`` (none: generated ZED frames) as camera messages with their
    evaluation ground truth."""
    from sdp_ros.algorithms.camera import Intrinsics
    from sdp_ros.data.frames import iter_bag_frames
    from sdp_ros.evaluation.sdp_regions import frame_ground_truth
    from sdp_ros.tools.latency import camera_frame
    out = []
    source = [f for bag in bags for f in iter_bag_frames(bag)] if bags else \
        _synthetic_eval_frames()
    for f in source:
        h, w = f.depth_m.shape
        intr = None
        if f.intrinsics is not None:
            fx, fy, cx, cy = f.intrinsics
            intr = Intrinsics(fx, fy, cx, cy, w, h)
        out.append(PipelineFrame(camera_frame(f.color_bgr, f.depth_m, intr, 'zed_optical'),
                                 frame_ground_truth(f, MAX_DEPTH_M, MIN_VISIBLE), f.depth_m))
    if not out:
        raise ValueError(f'no frames in {bags}')
    return out


def frame_accuracy(frames: list[PipelineFrame], results: list[tuple[int, np.ndarray]]
                   ) -> dict[str, Any]:
    """Eq. 4 ACC at IoU 0.5 of ``(frame index, boxes)`` results (ground truth of the bag)."""
    from sdp_ros.evaluation.det_metrics import (
        accuracy,
        box_median_depth,
        filter_by_depth,
        match_frame,
        sum_counts,
    )
    counts = []
    for k, boxes in results:
        f = frames[k]
        z = np.array([box_median_depth(f.depth_m, b) for b in boxes], dtype=np.float64)
        kept, _ = filter_by_depth(boxes, z, MAX_DEPTH_M)
        counts.append(match_frame(np.asarray(kept).reshape(-1, 4), f.gt, IOU))
    c = sum_counts(counts)
    acc = accuracy(c) if counts else float('nan')
    return {'acc': None if acc != acc else round(acc, 4), 'frames': len(counts),
            'tp': c.tp, 'fp': c.fp, 'fn': c.fn, 'tn': c.tn}


def config_nodes(name: str, margin_px: int = DETECTOR_MARGIN_PX
                 ) -> list[tuple[str, list[str]]]:
    """:data:`CONFIGS` ``[name]`` with ``sdp_node``'s ``margin_px`` set to ``margin_px``."""
    return [(exe, ['-p', f'margin_px:={margin_px}', *extra] if exe == 'sdp_node' else extra)
            for exe, extra in CONFIGS[name]]


def run_config(name: str, frames: list[PipelineFrame], seconds: float, rate_hz: float,
               warmup_s: float = 3.0, progress: bool = False,
               margin_px: int = DETECTOR_MARGIN_PX) -> dict[str, Any]:
    """Run one configuration of :data:`CONFIGS` live and summarize it (module docstring)."""
    from diagnostic_msgs.msg import DiagnosticArray

    from sdp_ros.tools.latency import CameraFeed, cpu_seconds, ros_probe, summarize_ms
    from sdp_ros.tools.node_process import NodeProcess
    ns = f'/people_{name}_{uuid.uuid4().hex[:6]}'
    rel, typ = FRAME_OUTPUTS[DETECTOR]
    lock = threading.Lock()
    got: dict[int, tuple[int, np.ndarray]] = {}  # stamp -> (arrival ns, boxes)
    diag: dict[str, dict[str, str]] = {}

    def on_detections(msg: Any) -> None:
        now = time.time_ns()
        st = msg.header.stamp
        with lock:
            got.setdefault(int(st.sec) * 1_000_000_000 + int(st.nanosec),
                           (now, detection_boxes(msg)))

    diag_at: dict[str, float] = {}

    def on_diag(msg: Any) -> None:
        for s in msg.status:
            with lock:
                name = s.name.split(':')[0]
                diag[name] = {kv.key: kv.value for kv in s.values}
                diag_at[name] = time.monotonic()

    n_warm = int(round(warmup_s * rate_hz))
    n_timed = max(1, int(round(seconds * rate_hz)))
    nodes = config_nodes(name, margin_px)
    res: dict[str, Any] = {'config': name, 'nodes': [exe for exe, _ in nodes],
                           'node_args': {exe: extra for exe, extra in nodes}}
    with ros_probe('sdp_people_pipeline') as (node, _ctx):
        feed = CameraFeed(node, ns, [f.camera for f in frames])
        node.create_subscription(message_class(typ), f'{ns}/{DETECTOR}/{rel}', on_detections,
                                 100)
        node.create_subscription(DiagnosticArray, '/diagnostics', on_diag, 50)
        procs: dict[str, Any] = {}
        with contextlib.ExitStack() as stack:
            for exe, extra in nodes:
                proc = NodeProcess(f'sdp_ros.nodes.{exe}', args=['-r', f'__ns:={ns}', *extra],
                                   namespace=ns, node_name=exe, graph_node=node,
                                   ready_timeout=60.0)
                stack.enter_context(proc)
                procs[exe] = proc
            if not feed.wait_for_subscribers(20.0, depth=name == 'crops'):
                res['error'] = 'the pipeline never subscribed to the camera'
                return res
            deadline = time.monotonic() + 10.0  # the detector's subscriptions match too
            while time.monotonic() < deadline and not all(
                    p.running() for p in procs.values()):
                time.sleep(0.05)
            time.sleep(0.5)
            cpu0: dict[str, float] = {}
            t_warm: list[float] = []

            def on_frame(i: int, stamp: int, k: int) -> None:
                if i == n_warm:
                    t_warm.append(time.monotonic())
                    for exe, p in procs.items():
                        cpu0[exe] = cpu_seconds(p.proc.pid)
                if progress and i % int(10 * rate_hz) == 0:
                    with lock:
                        n = len(got)
                    print(f'[people] {name}: frame {i}/{n_warm + n_timed}, {n} detection '
                          f'messages', file=sys.stderr, flush=True)
            stamps = feed.run(n_timed, rate_hz, n_warm, on_frame,
                              lambda: all(p.running() for p in procs.values()))
            wall = time.monotonic() - t_warm[0] if t_warm else float('nan')
            cpu = {exe: round((cpu_seconds(p.proc.pid) - cpu0.get(exe, 0.0)) / wall, 4)
                   for exe, p in procs.items()}
            t_end = time.monotonic()
            time.sleep(0.5)  # the last outputs
            crashed = [exe for exe, p in procs.items() if not p.running()]
            deadline = t_end + 3.0  # a /diagnostics status after the last frame (2 s period)
            while time.monotonic() < deadline:
                with lock:
                    if all(diag_at.get(exe, 0.0) > t_end for exe in procs):
                        break
                time.sleep(0.05)
    with lock:
        outputs = dict(got)
        diags = {k: dict(v) for k, v in diag.items()}
    timed = [s for s in stamps if s in outputs]
    lat = [(outputs[s][0] - s) / 1e6 for s in timed]
    n_boxes = sum(outputs[s][1].shape[0] for s in timed)
    res.update({
        'frames_sent': len(stamps), 'camera_rate_hz': rate_hz, 'seconds': round(wall, 2),
        'detection_messages': len(timed),
        'detection_rate_hz': round(len(timed) / wall, 3) if wall > 0 else None,
        'boxes_per_s': round(n_boxes / wall, 3) if wall > 0 else None,
        'latency_ms': {q: (None if v is None else round(v, 2)) for q, v in
                       zip(('p50', 'p90', 'p99'), summarize_ms(lat).values(), strict=True)},
        'cpu_share': cpu, 'cpu_share_total': round(sum(cpu.values()), 4),
        'drops': {exe: {k: int(v) for k, v in diags.get(exe, {}).items()
                        if k.startswith('dropped_') and v.isdigit() and int(v)}
                  for exe in procs},
        'accuracy': frame_accuracy(frames, [(feed.sent[s], outputs[s][1]) for s in timed]),
        'crashed': crashed,
    })
    return res


def run(bags: list[Path] | None = None, seconds: float = 60.0, rate_hz: float = 15.0,
        rounds: int = 1, warmup_s: float = 3.0, progress: bool = False,
        frames: list[PipelineFrame] | None = None,
        margin_px: int = DETECTOR_MARGIN_PX) -> dict[str, Any]:
    """Both configurations, ``rounds`` times alternated; per-configuration totals and the
    speedup of crops over full frames (module docstring). ``frames`` replaces the bags."""
    from sdp_ros.nodes.rgbd_base import keep_image_buffers
    keep_image_buffers()  # the camera side allocates like a node
    if frames is None:
        bags = bags or default_bags()
        frames = load_frames(bags)
    bags = bags or []
    order = []
    for r in range(rounds):
        order += ['crops', 'full'] if r % 2 == 0 else ['full', 'crops']
    runs = []
    for name in order:
        if progress:
            print(f'[people] {name} ({len(frames)} frames looped at {rate_hz} Hz, '
                  f'{seconds} s)', file=sys.stderr, flush=True)
        runs.append(run_config(name, frames, seconds, rate_hz, warmup_s, progress, margin_px))
    totals = {}
    for name in CONFIGS:
        mine = [r for r in runs if r['config'] == name and 'error' not in r]
        if not mine:
            continue
        secs = sum(r['seconds'] for r in mine)
        totals[name] = {
            'detection_rate_hz': round(sum(r['detection_messages'] for r in mine) / secs, 3),
            'latency_p50_ms': [r['latency_ms']['p50'] for r in mine],
            'cpu_share_total': [r['cpu_share_total'] for r in mine],
            'acc': [r['accuracy']['acc'] for r in mine],
        }
    speedup = None
    if 'crops' in totals and 'full' in totals and totals['full']['detection_rate_hz']:
        speedup = round(totals['crops']['detection_rate_hz']
                        / totals['full']['detection_rate_hz'], 3)
    h, w = frames[0].depth_m.shape
    return {'bags': [str(b) for b in bags], 'frames_looped': len(frames), 'width': w,
            'height': h, 'rate_hz': rate_hz, 'seconds_per_run': seconds, 'rounds': rounds,
            'margin_px': margin_px,
            'runs': runs, 'totals': totals, 'speedup': speedup, 'speedup_goal': 1.6,
            'load_average': list(os.getloadavg())}


def print_summary(result: dict[str, Any]) -> None:
    print(f"people pipeline ({result['width']}x{result['height']} at {result['rate_hz']} Hz, "
          f"{result['frames_looped']} frames of {', '.join(Path(b).name for b in result['bags'])}"
          f" looped; {result['seconds_per_run']} s per run; crops with sdp_node margin_px "
          f"{result['margin_px']}):")
    print(f"  {'config':6s} {'det/s':>6s} {'boxes/s':>7s} {'p50':>7s} {'p90':>7s} {'p99':>7s} "
          f"{'ACC@.5':>6s}  cpu share per node (1.0 = one core); drops")
    for r in result['runs']:
        if 'error' in r:
            print(f"  {r['config']:6s} error: {r['error']}")
            continue
        lat, acc = r['latency_ms'], r['accuracy']['acc']
        cpu = ', '.join(f'{k} {v:.2f}' for k, v in r['cpu_share'].items())
        print(f"  {r['config']:6s} {r['detection_rate_hz']:6.2f} {r['boxes_per_s']:7.2f} "
              f"{lat['p50'] or 0:7.1f} {lat['p90'] or 0:7.1f} {lat['p99'] or 0:7.1f} "
              f"{'-' if acc is None else format(acc, '.3f'):>6s}  {cpu} (sum "
              f"{r['cpu_share_total']:.2f}); {r['drops']}"
              + (f" CRASHED {r['crashed']}" if r['crashed'] else ''))
    print(f"  speedup (crops / full detections per second): {result['speedup']} "
          f"(goal >= {result['speedup_goal']})")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='python -m sdp_ros.tools.people_pipeline',
                                     description=__doc__.split('\n')[0])
    parser.add_argument('--bag', type=Path, nargs='+', default=None,
                        help='ZED-style bags with ground truth (default: the bundled ZED bags)')
    parser.add_argument('--seconds', type=float, default=60.0, help='timed seconds per run')
    parser.add_argument('--rate', type=float, default=15.0, help='camera rate, Hz')
    parser.add_argument('--rounds', type=int, default=2, help='crops/full alternations')
    parser.add_argument('--warmup-s', type=float, default=3.0)
    parser.add_argument('--margin-px', type=int, default=DETECTOR_MARGIN_PX,
                        help=f"sdp_node's margin_px in the crops configuration (default "
                             f'{DETECTOR_MARGIN_PX})')
    parser.add_argument('--json', action='store_true', help='print exactly one JSON object')
    parser.add_argument('--out', type=Path, default=None, help='write people_pipeline.json here')
    args = parser.parse_args(argv)
    from sdp_ros.tools.ros_env import patched_environ, ros_environment
    env = ros_environment()
    if os.environ.get('ROS_DOMAIN_ID'):
        env['ROS_DOMAIN_ID'] = os.environ['ROS_DOMAIN_ID']
    with patched_environ(env):
        result = run(args.bag, args.seconds, args.rate, args.rounds, args.warmup_s,
                     progress=not args.json, margin_px=args.margin_px)
    if args.out:
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / 'people_pipeline.json').write_text(json.dumps(result, indent=2))
    if args.json:
        print(json.dumps(result))
    else:
        print_summary(result)
    return 0


if __name__ == '__main__':
    sys.exit(main())
