"""``make demo``: replay the bundled bags through every sdp_ros node and save what comes out.

For each bag in ``bags/`` and each node in :data:`DEMO_NODES` that accepts the bag's camera
style, the node is started as a process (resolved through the ament index like ``ros2 run``),
its image outputs (debug overlays included: subscribing turns them on) are collected while the
bag is replayed, a few are written as PNG files, and ``summary.json`` / ``summary.md`` record
frames sent, outputs received and per-topic counts.
"""
from __future__ import annotations

import argparse
from dataclasses import dataclass
import json
from pathlib import Path
import sys
import time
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
    #: Per camera style, ``--ros-args`` replacing the RGB-D remaps (for non-RGB-D nodes).
    ros_args: tuple[tuple[str, tuple[str, ...]], ...] = ()


DEMO_NODES: list[DemoNode] = [
    DemoNode('passthrough_node', ('zed', 'bumblebee'), ('color', 'depth')),
    # The detector on full ZED frames (its crops mode needs sdp_node's outputs; see
    # docs/nodes/people_detector.md).
    DemoNode('people_detector', ('zed',), ('debug/overlay',),
             ros_args=(('zed', ('-r', 'image:=/zed/zed_node/rgb/color/rect/image')),)),
    DemoNode('sdp_node', ('zed', 'bumblebee'), ('roi_mask', 'debug/overlay')),
    DemoNode('discovery_node', ('zed', 'bumblebee'), ('saliency', 'debug/overlay')),
    DemoNode('saliency_node', ('zed', 'bumblebee'), ('saliency', 'debug/overlay')),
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


def run_demo(out_dir: Path, bags_dir: Path, rate: float | None, save_every: int) -> dict:
    import cv2
    from sensor_msgs.msg import Image

    from sdp_ros.data import bags
    from sdp_ros.messages import topics
    from sdp_ros.tools.replay import replay_bag
    from sdp_ros.tools.testing import NodeProcess, OutputCollector, RosTestContext

    out_dir.mkdir(parents=True, exist_ok=True)
    summary: dict[str, Any] = {'bags': {}}
    bag_paths = sorted(p.parent for p in bags_dir.glob('*/metadata.yaml'))
    if not bag_paths:
        raise SystemExit(f'no bags in {bags_dir} (run `make bags`)')
    with RosTestContext('sdp_demo') as rt:
        for bag in bag_paths:
            gt = bags.read_ground_truth(bag)
            summary['bags'][bag.name] = {}
            for demo in DEMO_NODES:
                if gt.style not in demo.styles:
                    continue
                ns = f'/demo_{bag.name}'
                custom = dict(demo.ros_args)
                args = list(custom[gt.style]) if gt.style in custom else \
                    topics.camera_ros_args(gt.style)
                args += ['-r', f'__ns:={ns}']
                for k, v in demo.params:
                    args += ['-p', f'{k}:={v}']
                outputs = {f'{ns}/{demo.exe}/{t}': Image for t in demo.image_outputs}
                collector = OutputCollector(rt.node, outputs, spin=rt.spin_once)
                t0 = time.monotonic()
                with NodeProcess('sdp_ros/' + demo.exe, args=args, namespace=ns,
                                 graph_node=rt.node) as proc:
                    wanted = list(topics.STYLE_TOPICS[gt.style].values())
                    if gt.style in custom:  # replay only what the custom remaps subscribe
                        wanted = [a.split(':=', 1)[1] for a in custom[gt.style]
                                  if ':=' in a and a.split(':=', 1)[1] in wanted]
                    stats = replay_bag(rt.node, bag, rate=rate, topics=wanted)
                    rt.spin_until(lambda: False, timeout=2.0)
                    log_tail = proc.output()[-2000:]
                entry: dict[str, Any] = {
                    'frames': len(gt.stamps),
                    'published': dict(stats.published),
                    'seconds': round(time.monotonic() - t0, 2), 'outputs': {}}
                node_dir = out_dir / bag.name / demo.exe
                node_dir.mkdir(parents=True, exist_ok=True)
                for topic in outputs:
                    msgs = collector.messages(topic)
                    short = topic.split(f'/{demo.exe}/', 1)[1].replace('/', '_')
                    entry['outputs'][short] = len(msgs)
                    for i, msg in enumerate(msgs):
                        if i % save_every == 0:
                            cv2.imwrite(str(node_dir / f'{short}_{i:03d}.png'),
                                        image_to_png_array(msg))
                if not any(entry['outputs'].values()):
                    entry['log_tail'] = log_tail
                collector.destroy()
                summary['bags'][bag.name][demo.exe] = entry
                print(f'[demo] {bag.name:18s} {demo.exe:18s} {entry["outputs"]}')
    (out_dir / 'summary.json').write_text(json.dumps(summary, indent=2, sort_keys=True))
    lines = ['# sdp_ros demo summary', '',
             'Outputs received per topic while each bag was replayed at real time; fewer '
             'outputs than frames means the node dropped stale frames (it processes the newest).',
             '', '| bag | frames | node | outputs received |', '|---|---|---|---|']
    for bag_name, per_node in summary['bags'].items():
        for exe, entry in per_node.items():
            outs = ', '.join(f'{k}: {v}' for k, v in entry['outputs'].items())
            lines.append(f"| {bag_name} | {entry['frames']} | {exe} | {outs} |")
    (out_dir / 'summary.md').write_text('\n'.join(lines) + '\n')
    return summary


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='sdp-demo', description=__doc__.split('\n')[0])
    parser.add_argument('--out', type=Path, default=REPO_ROOT / 'out' / 'demo')
    parser.add_argument('--bags', type=Path, default=REPO_ROOT / 'bags')
    parser.add_argument('--rate', type=float, default=1.0,
                        help='replay speed factor (default: real time)')
    parser.add_argument('--save-every', type=int, default=8, help='save every Nth output')
    args = parser.parse_args(argv)
    summary = run_demo(args.out, args.bags, args.rate, args.save_every)
    n = sum(len(v) for v in summary['bags'].values())
    print(f'[demo] {n} node runs; outputs and summary in {args.out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
