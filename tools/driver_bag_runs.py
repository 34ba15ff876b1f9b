"""Driver-layout bags through sdp-process and sdp-replay: the measurements of
docs/results/real_recordings.md (issue 22).

``process``: a ZED-layout bag with depth on every second frame (20 colour, 10 depth, stamps
jittered by up to 5 ms) and a clean 10-frame one, both 160x120, each through every node with
``sdp-process``; prints per node and bag the exit code, frames fed / answered / unpaired / timed
out and the wall time. ``replay``: a RealSense-layout bag (20 frames, ``/tf_static``, IMU at
200 Hz) replayed with ``sdp-replay`` (arguments after ``replay`` go to it) into sdp_node,
discovery_node, saliency_node and people_detector started together, as a launch file starts
them; prints each node's counters. The bags are written with plain ``rosbags`` calls
(test/support/driver_bags.py) into ``out/measure/``.

Usage::

    python tools/driver_bag_runs.py process
    python tools/driver_bag_runs.py replay --wait-nodes 4 --rate 0.5
"""
from __future__ import annotations

import json
import os
from pathlib import Path
import random
import re
import shutil
import subprocess
import sys
import time

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / 'test'))
OUT = ROOT / 'out' / 'measure'
NODES = ('sdp_node', 'discovery_node', 'saliency_node', 'passthrough_node', 'people_detector')


def _bag(name: str, camera: str, **kw: object) -> Path:
    from support.driver_bags import write_driver_bag
    path = OUT / name
    shutil.rmtree(path, ignore_errors=True)
    OUT.mkdir(parents=True, exist_ok=True)
    return write_driver_bag(path, camera, width=160, height=120, **kw)  # type: ignore[arg-type]


def run_process() -> None:
    bags = {'zed_half': _bag('zed_half', 'zed', n_frames=20, fps=30.0, depth_every=2,
                             jitter_ms=5.0, seed=3),
            'zed_clean10': _bag('zed_clean10', 'zed', n_frames=10, fps=15.0)}
    print('| node | bag | exit | fed | answered | unpaired | timed out | wall s |')
    print('|---|---|---|---|---|---|---|---|')
    for node in NODES:
        for name, bag in bags.items():
            js = OUT / f'{name}.{node}.json'
            t0 = time.monotonic()
            r = subprocess.run([sys.executable, '-m', 'sdp_ros.tools.process', '--bag', str(bag),
                                '--node', node, '--out', str(OUT / f'{name}.{node}.mcap'),
                                '--no-progress', '--summary-json', str(js)],
                               capture_output=True, text=True)
            wall = time.monotonic() - t0
            s = json.loads(js.read_text()) if js.is_file() else {}
            print(f"| {node} | {name} | {r.returncode} | {s.get('frames_in')} | "
                  f"{s.get('frames_out')} | {s.get('frames_unpaired')} | "
                  f"{s.get('frames_timed_out')} | {wall:.1f} |")


def run_replay(replay_args: list[str]) -> None:
    from sdp_ros.messages.topics import camera_ros_args
    from sdp_ros.tools.node_process import NodeProcess
    os.environ.setdefault('ROS_DOMAIN_ID', str(random.SystemRandom().randint(150, 200)))
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    bag = _bag('rs20', 'realsense', n_frames=20, fps=15.0)
    nodes = ('sdp_node', 'discovery_node', 'saliency_node', 'people_detector')
    procs = []
    for n in nodes:
        args = ['-r', 'image:=/camera/camera/color/image_raw'] if n == 'people_detector' \
            else camera_ros_args('realsense')
        procs.append(NodeProcess(f'sdp_ros/{n}', args=args, wait=False,
                                 log_path=OUT / f'rs20.{n}.log'))
    for p in procs:
        p.start()
    try:
        r = subprocess.run([sys.executable, '-m', 'sdp_ros.tools.replay', str(bag),
                            *replay_args], capture_output=True, text=True)
        time.sleep(2.0)
    finally:
        for p in procs:
            p.stop()
    print(r.stdout.strip())
    keys = ('received_color', 'received_depth', 'pairs', 'processed', 'dropped_stale')
    print('| node | ' + ' | '.join(keys) + ' |')
    print('|---|' + '---|' * len(keys))
    for n in nodes:
        found = re.findall(rf'{n} stats: (.*)', (OUT / f'rs20.{n}.log').read_text())
        st = dict(kv.split('=') for kv in found[-1].split()) if found else {}
        print(f'| {n} | ' + ' | '.join(st.get(k, '-') for k in keys) + ' |')


def main(argv: list[str]) -> int:
    if argv[:1] == ['process']:
        run_process()
    elif argv[:1] == ['replay']:
        run_replay(argv[1:])
    else:
        print(__doc__)
        return 2
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv[1:]))
