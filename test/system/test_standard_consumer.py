"""A consumer that knows only rclpy and vision_msgs reads sdp_ros' outputs and finds the people
of a bundled bag.

sdp_node and people_detector (``input_mode:=rois``: the colour image + sdp_node's ``~/rois``)
run as installed executables on the committed ``zed_outdoor`` bag (``sdp-replay``, like ``ros2
bag play``). The consumer is a separate Python process whose import path has no sdp_ros at all
(it checks that ``import sdp_ros`` fails): plain rclpy, ``vision_msgs.msg.Detection2DArray``, the
box rule of vision_msgs (centre + size). Its boxes are checked against the bag's ground truth
(``ground_truth.json``, read as JSON). This module imports nothing from sdp_ros either.
"""
from __future__ import annotations

import json
import os
from pathlib import Path
import subprocess
import sys
import time

from ament_index_python.packages import get_package_prefix
import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]
NS = '/cam'
ZED = '/zed/zed_node'
# GT people SDP must cover (test/nodes/test_sdp_node.py criteria): <= 13 m, >= 60 % visible,
# >= 128 px tall. On zed_outdoor every one lies fully inside one ROI (measured 37/37).
MIN_MEAN_SHARE_INSIDE_ONE_ROI = 0.9
# GT people a HOG should find (test/nodes/test_people_detector.py): >= 200 px tall, >= 90 %
# visible, <= 13 m, not touching the border. Full-frame HOG finds 27 of 30 on zed_outdoor.
MIN_PERSON_HIT_RATE = 0.5

CONSUMER = r'''
import json, sys, time
try:
    import sdp_ros  # noqa: F401
    sys.exit('sdp_ros must not be importable by this consumer')
except ModuleNotFoundError:
    pass
import rclpy
from vision_msgs.msg import Detection2DArray

topics, want, timeout = sys.argv[1].split(','), int(sys.argv[2]), float(sys.argv[3])
rclpy.init()
node = rclpy.create_node('plain_consumer')
got = {t: {} for t in topics}

last = [time.monotonic()]

def keep(topic, msg):
    last[0] = time.monotonic()
    stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
    got[topic][stamp] = [
        {'id': d.id, 'class_id': d.results[0].hypothesis.class_id,
         'score': d.results[0].hypothesis.score, 'frame_id': msg.header.frame_id,
         'xywh': [d.bbox.center.position.x - d.bbox.size_x / 2,
                  d.bbox.center.position.y - d.bbox.size_y / 2, d.bbox.size_x, d.bbox.size_y]}
        for d in msg.detections]

for t in topics:
    node.create_subscription(Detection2DArray, t, lambda m, t=t: keep(t, m), 50)
print('ready', flush=True)
end = time.monotonic() + timeout
while time.monotonic() < end and min(len(v) for v in got.values()) < want:
    rclpy.spin_once(node, timeout_sec=0.1)
    if all(got.values()) and time.monotonic() - last[0] > 8.0:
        break  # frames the nodes skipped (newest-frame policy) never come
print(json.dumps(got), flush=True)
'''


def _clean_env() -> dict[str, str]:
    """The environment without this checkout's sdp_ros on the import path."""
    env = dict(os.environ)
    prefix = str(Path(get_package_prefix('sdp_ros')))
    keep = [p for p in env.get('PYTHONPATH', '').split(os.pathsep)
            if p and not p.startswith(prefix) and Path(p).resolve() != REPO]
    env['PYTHONPATH'] = os.pathsep.join(keep)
    return env


def _share_inside(box: list[float], rois: list[list[float]]) -> float:
    """Largest fraction of ``box``'s area inside one of ``rois`` (x, y, w, h)."""
    x, y, w, h = box
    best = 0.0
    for rx, ry, rw, rh in rois:
        iw = max(0.0, min(x + w, rx + rw) - max(x, rx))
        ih = max(0.0, min(y + h, ry + rh) - max(y, ry))
        best = max(best, iw * ih / max(w * h, 1e-9))
    return best


def _iou(a: list[float], b: list[float]) -> float:
    iw = max(0.0, min(a[0] + a[2], b[0] + b[2]) - max(a[0], b[0]))
    ih = max(0.0, min(a[1] + a[3], b[1] + b[3]) - max(a[1], b[1]))
    inter = iw * ih
    return inter / max(a[2] * a[3] + b[2] * b[3] - inter, 1e-9)


@pytest.mark.ros
@pytest.mark.timeout(240)
def test_plain_rclpy_consumer_finds_the_bag_people(ros_env: dict[str, str]) -> None:
    bag = REPO / 'bags' / 'zed_outdoor'
    if not (bag / 'ground_truth.json').is_file():
        pytest.skip('committed bag bags/zed_outdoor missing')
    gt = json.loads((bag / 'ground_truth.json').read_text())
    frames = gt['frames']
    cam = gt['camera']
    W, H = cam['width'], cam['height']
    lib = Path(get_package_prefix('sdp_ros')) / 'lib' / 'sdp_ros'
    rois_t, det_t = f'{NS}/sdp_node/rois', f'{NS}/people_detector/detections'
    sdp_cmd = [str(lib / 'sdp_node'), '--ros-args', '-r', f'__ns:={NS}',
               '-r', f'color/image:={ZED}/rgb/color/rect/image',
               '-r', f'color/camera_info:={ZED}/rgb/color/rect/camera_info',
               '-r', f'depth/image:={ZED}/depth/depth_registered']
    pd_cmd = [str(lib / 'people_detector'), '--ros-args', '-r', f'__ns:={NS}',
              '-p', 'input_mode:=rois', '-p', 'queue_size:=100',
              '-r', f'image:={ZED}/rgb/color/rect/image', '-r', f'rois:={rois_t}']
    procs = []
    try:
        for cmd in (sdp_cmd, pd_cmd):
            procs.append(subprocess.Popen(cmd, stdout=subprocess.DEVNULL,
                                          stderr=subprocess.STDOUT))
        consumer = subprocess.Popen(
            [sys.executable, '-c', CONSUMER, f'{rois_t},{det_t}', str(len(frames)), '150'],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=_clean_env(),
            cwd='/')
        assert consumer.stdout is not None and consumer.stderr is not None
        if consumer.stdout.readline().strip() != 'ready':
            consumer.wait(timeout=30)
            pytest.fail(f'consumer did not start: {consumer.stderr.read()[-3000:]}')
        time.sleep(2.0)  # discovery between the consumer and the nodes
        replay = subprocess.run(
            [str(lib / 'sdp-replay'), str(bag), '--rate', '0.5', '--wait', '30',
             '--wait-topics', f'{ZED}/rgb/color/rect/image', f'{ZED}/depth/depth_registered'],
            capture_output=True, text=True, timeout=120)
        assert replay.returncode == 0, replay.stdout + replay.stderr
        out, err = consumer.communicate(timeout=170)
        assert consumer.returncode == 0, err
    finally:
        for p in procs:
            p.terminate()
        for p in procs:
            p.wait(timeout=20)
    got = json.loads(out.strip().splitlines()[-1])
    rois, people = got[rois_t], got[det_t]
    # sdp_node processes the newest frame when loaded; people_detector reads the camera image
    # best-effort and may lose one that sdp_node got (no partner for that ROI list)
    assert len(rois) >= len(frames) // 2, sorted(rois)
    assert set(rois) <= set(frames) and set(people) <= set(rois)
    assert len(people) >= len(rois) // 2, (sorted(people), sorted(rois))
    shares, hits, total = [], 0, 0
    for stamp, dets in rois.items():
        assert all(d['class_id'] == 'roi' and d['frame_id'] == cam['frame_id'] for d in dets)
        assert [d['id'] for d in dets] == [str(k) for k in range(len(dets))]
        roi_boxes = [d['xywh'] for d in dets]
        for x, y, w, h in roi_boxes:
            assert x >= 0 and y >= 0 and x + w <= W and y + h <= H and x == int(x)
        found = [d['xywh'] for d in people.get(stamp, [])]
        assert all(d['class_id'] == 'person' for d in people.get(stamp, []))
        assert np.all(np.diff([d['score'] for d in people.get(stamp, [])]) <= 0)
        for o in frames[stamp]['objects']:
            x, y, w, h = o['bbox_xywh']
            if o['category'] != 'person':
                continue
            if o['distance_m'] <= 13.0 and o['visible_fraction'] >= 0.6 and h >= 128:
                shares.append(_share_inside(o['bbox_xywh'], roi_boxes))
            if (stamp in people and h >= 200 and o['visible_fraction'] >= 0.9
                    and o['distance_m'] <= 13.0 and x > 0 and y > 0 and x + w < W
                    and y + h < H):
                total += 1
                hits += any(_iou(b, o['bbox_xywh']) >= 0.5 for b in found)
    assert shares and float(np.mean(shares)) >= MIN_MEAN_SHARE_INSIDE_ONE_ROI, shares
    assert total and hits / total >= MIN_PERSON_HIT_RATE, (hits, total)
    print(f'people inside one ROI: mean share {np.mean(shares):.2f} over {len(shares)}; '
          f'people found {hits}/{total} over {len(rois)} frames')
