"""``make demo``: run every sdp_ros node over the bundled bags with ``sdp-process`` and save what
comes out.

For each bag in ``bags/`` and each node in :data:`DEMO_NODES` that takes the bag's camera, the
node processes every frame offline (:func:`sdp_ros.tools.process.process_bag`: frame by frame,
waiting for the node's outputs, so nothing is dropped however slow the node is); all its
outputs go to ``<out>/<bag>/<node>/outputs.mcap`` (open it in Foxglove), a few of each image
output (debug overlays included) are written as PNG files, and ``summary.json`` /
``summary.md`` record frames in / out, outputs per topic and the time per frame.
"""
from __future__ import annotations

import argparse
from dataclasses import dataclass
import json
from pathlib import Path
import sys
from typing import Any

import numpy as np

REPO_ROOT = Path(__file__).resolve().parents[2]


@dataclass(frozen=True)
class DemoNode:
    """A node the demo runs: executable, camera styles it takes, image outputs to save."""

    exe: str
    styles: tuple[str, ...]
    image_outputs: tuple[str, ...]  # relative to the node, e.g. 'debug/overlay'
    params: tuple[tuple[str, str], ...] = ()


ALL_STYLES = ('zed', 'bumblebee', 'realsense', 'kinect')

DEMO_NODES: list[DemoNode] = [
    DemoNode('passthrough_node', ALL_STYLES, ('color', 'depth')),
    # The detector on full colour frames (its crops mode needs sdp_node's outputs; see
    # docs/nodes/people_detector.md). The desk bags have no people: empty detections.
    DemoNode('people_detector', ALL_STYLES, ('debug/overlay',)),
    DemoNode('sdp_node', ALL_STYLES, ('roi_mask', 'debug/overlay')),
    DemoNode('discovery_node', ALL_STYLES, ('saliency', 'debug/overlay')),
    DemoNode('saliency_node', ALL_STYLES, ('saliency', 'debug/overlay')),
]


def image_to_png_array(msg: Any) -> np.ndarray:
    """A displayable BGR uint8 image for any output Image (depth/float maps colourised)."""
    import cv2

    from sdp_ros.messages import image_io

    enc = msg.encoding
    if enc in ('32FC1', '16UC1'):
        arr = image_io.image_to_depth_m(msg) if enc == '16UC1' else \
            image_io.image_to_array(msg).astype(np.float32)
        finite = np.isfinite(arr)
        out = np.zeros(arr.shape, np.uint8)
        if finite.any():
            lo, hi = np.percentile(arr[finite], [1, 99])
            scale = 255.0 / max(hi - lo, 1e-6)
            out[finite] = np.clip((arr[finite] - lo) * scale, 0, 255).astype(np.uint8)
        col = cv2.applyColorMap(out, cv2.COLORMAP_TURBO)
        col[~finite] = 0
        return col
    return image_io.image_to_bgr(msg)


def run_demo(out_dir: Path, bags_dir: Path, save_every: int, timeout_s: float = 60.0,
             only: tuple[str, ...] = ()) -> dict:
    """Process every bundled bag with every node that takes its camera; see module docstring."""
    import cv2
    from mcap_ros2.reader import read_ros2_messages

    from sdp_ros.data import ground_truth
    from sdp_ros.tools.process import process_bag

    out_dir.mkdir(parents=True, exist_ok=True)
    summary: dict[str, Any] = {'bags': {}}
    bag_paths = sorted(p.parent for p in bags_dir.glob('*/metadata.yaml'))
    if not bag_paths:
        raise SystemExit(f'no bags in {bags_dir} (run `make bags`)')
    for bag in bag_paths:
        gt = ground_truth.read_ground_truth(bag)
        summary['bags'][bag.name] = {}
        for demo in DEMO_NODES:
            if gt.style not in demo.styles or (only and demo.exe not in only):
                continue
            node_dir = out_dir / bag.name / demo.exe
            node_dir.mkdir(parents=True, exist_ok=True)
            args: list[str] = []
            for k, v in demo.params:
                args += ['-p', f'{k}:={v}']
            res = process_bag(bag, demo.exe, node_dir / 'outputs.mcap', node_args=args,
                              timeout_s=timeout_s)
            stats = res.summary()
            wanted = {f'/{demo.exe}/{t}': t.replace('/', '_') for t in demo.image_outputs}
            saved: dict[str, int] = {}
            for m in read_ros2_messages(str(node_dir / 'outputs.mcap'), topics=list(wanted)):
                short = wanted[m.channel.topic]
                i = saved.get(short, 0)
                saved[short] = i + 1
                if i % save_every == 0:
                    cv2.imwrite(str(node_dir / f'{short}_{i:03d}.png'),
                                image_to_png_array(m.ros_msg))
            entry: dict[str, Any] = {
                'frames': stats['frames_in'], 'frames_out': stats['frames_out'],
                'frames_timed_out': stats['frames_timed_out'],
                'time_per_frame_median_ms': round(1e3 * stats['time_per_frame_median_s'], 1),
                'wall_per_frame_ms': round(1e3 * stats['wall_per_frame_s'], 1),
                'outputs': {t.split(f'/{demo.exe}/', 1)[-1]: n
                            for t, n in stats['topics'].items()},
                'mcap': str((node_dir / 'outputs.mcap').relative_to(out_dir))}
            if not stats['frames_out']:
                entry['log_tail'] = res.node_log[-2000:]
            summary['bags'][bag.name][demo.exe] = entry
            print(f"[demo] {bag.name:16s} {demo.exe:17s} frames {entry['frames']:3d} -> "
                  f"{entry['frames_out']:3d}, {entry['time_per_frame_median_ms']:7.1f} ms/frame")
    (out_dir / 'summary.json').write_text(json.dumps(summary, indent=2, sort_keys=True))
    lines = ['# sdp_ros demo summary', '',
             'Every frame of each bundled bag processed offline by sdp-process (the next frame '
             'is fed once the node answered). Time per frame: median from feeding a frame to '
             'its last output; outputs per topic over the whole bag.', '',
             '| bag | frames in | node | frames out | ms / frame | outputs | MCAP |',
             '|---|---|---|---|---|---|---|']
    for bag_name, per_node in summary['bags'].items():
        for exe, entry in per_node.items():
            outs = ', '.join(f'{k}: {v}' for k, v in entry['outputs'].items())
            lines.append(f"| {bag_name} | {entry['frames']} | {exe} | {entry['frames_out']} | "
                         f"{entry['time_per_frame_median_ms']:.0f} | {outs} | {entry['mcap']} |")
    (out_dir / 'summary.md').write_text('\n'.join(lines) + '\n')
    return summary


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='sdp-demo', description=__doc__.split('\n')[0])
    parser.add_argument('--out', type=Path, default=REPO_ROOT / 'out' / 'demo')
    parser.add_argument('--bags', type=Path, default=REPO_ROOT / 'bags')
    parser.add_argument('--save-every', type=int, default=8, help='save every Nth output')
    parser.add_argument('--timeout', type=float, default=60.0,
                        help="longest wait for one frame's outputs, s")
    parser.add_argument('--nodes', nargs='+', default=(), metavar='EXE',
                        help='only these nodes (default: all of DEMO_NODES)')
    args = parser.parse_args(argv)
    summary = run_demo(args.out, args.bags, args.save_every, args.timeout, tuple(args.nodes))
    n = sum(len(v) for v in summary['bags'].values())
    print(f'[demo] {n} node runs; outputs and summary in {args.out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
