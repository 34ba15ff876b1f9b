"""The 3-D topics in a node's recorded MCAP (what ``make demo`` writes), read without sdp_ros.

``sdp-process`` runs each node over the committed RealSense desk bag and records every topic
it advertises; a separate interpreter in which ``import sdp_ros`` fails decodes the MCAP with
the plain ``mcap`` / ``mcap-ros2-support`` readers and checks each 3-D array against the 2-D
one of the same stamp: same ids in the same order, classes and scores, the header, a robust
centre that projects into the 2-D box; ``~/gaze`` is the first focus's centre.
"""
from __future__ import annotations

import json
from pathlib import Path
import subprocess
import sys

import pytest

from sdp_ros.tools.ros_env import REPO_ROOT

CHECKER = r'''
import json, sys
from collections import defaultdict
sys.modules['sdp_ros'] = None  # any import of sdp_ros fails
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

path, node, two_d, three_d, cam = sys.argv[1], sys.argv[2], sys.argv[3], sys.argv[4], \
    json.loads(sys.argv[5])
by = defaultdict(dict)
with open(path, 'rb') as f:
    for _, channel, _, msg in make_reader(f, decoder_factories=[DecoderFactory()]) \
            .iter_decoded_messages():
        h = msg.header.stamp
        by[channel.topic][h.sec * 10**9 + h.nanosec] = msg

def project(p):
    return cam['fx'] * p.x / p.z + cam['cx'], cam['fy'] * p.y / p.z + cam['cy']

t2, t3 = f'/{node}/{two_d}', f'/{node}/{three_d}'
assert by[t3] and set(by[t3]) == set(by[t2]), (sorted(by), len(by[t3]), len(by[t2]))
n3 = gazes = 0
for stamp, m2 in by[t2].items():
    m3 = by[t3][stamp]
    assert m3.header.frame_id == m2.header.frame_id == cam['frame_id']
    ids2 = [d.id for d in m2.detections]
    ids3 = [d.id for d in m3.detections]
    assert ids3 == [i for i in ids2 if i in set(ids3)], (ids2, ids3)
    boxes = {d.id: d for d in m2.detections}
    for d3 in m3.detections:
        d2 = boxes[d3.id]
        assert (d3.results[0].hypothesis.class_id, d3.results[0].hypothesis.score) == \
            (d2.results[0].hypothesis.class_id, d2.results[0].hypothesis.score)
        u, v = project(d3.results[0].pose.pose.position)
        b = d2.bbox
        assert abs(u - b.center.position.x) <= b.size_x / 2 + 1, (d3.id, u, b)
        assert abs(v - b.center.position.y) <= b.size_y / 2 + 1, (d3.id, v, b)
        assert d3.bbox.size.x >= 0 and d3.bbox.size.y >= 0 and d3.bbox.size.z >= 0
        n3 += 1
    gaze = by.get(f'/{node}/gaze', {}).get(stamp)
    if node == 'saliency_node':
        first = m3.detections[0] if m3.detections and m2.detections and \
            m3.detections[0].id == m2.detections[0].id else None
        assert (gaze is None) == (first is None), stamp
        if gaze is not None:
            p = first.results[0].pose.pose.position
            assert (gaze.point.x, gaze.point.y, gaze.point.z) == (p.x, p.y, p.z)
            gazes += 1
print(json.dumps({'frames': len(by[t2]), 'detections_3d': n3, 'gazes': gazes}))
'''


@pytest.mark.ros
@pytest.mark.timeout(300)
@pytest.mark.parametrize('node, two_d, three_d', [
    ('discovery_node', 'candidates', 'candidates_3d'),
    ('saliency_node', 'attention', 'foci_3d'),
    ('sdp_node', 'rois', 'rois_3d'),
])
def test_3d_topics_in_the_recorded_mcap_match_the_2d_ones(ros_env, tmp_path: Path, bag_dir,
                                                          node: str, two_d: str,
                                                          three_d: str) -> None:
    from sdp_ros.data import bags
    bag = bag_dir('realsense_desk')
    cam = bags.read_ground_truth(bag).camera
    out = tmp_path / 'out.mcap'
    proc = subprocess.run(
        [sys.executable, '-m', 'sdp_ros.tools.process', '--bag', str(bag), '--node', node,
         '--out', str(out), '--no-progress'], capture_output=True, text=True, timeout=280,
        cwd=REPO_ROOT)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    cam_json = json.dumps({'fx': cam.fx, 'fy': cam.fy, 'cx': cam.cx, 'cy': cam.cy,
                           'frame_id': cam.frame_id})
    check = subprocess.run([sys.executable, '-c', CHECKER, str(out), node, two_d, three_d,
                            cam_json], capture_output=True, text=True, timeout=120,
                           cwd=tmp_path)
    assert check.returncode == 0, check.stdout + check.stderr
    result = json.loads(check.stdout)
    assert result['frames'] == len(bags.read_ground_truth(bag).stamps)
    assert result['detections_3d'] >= result['frames']  # something with depth every frame
    if node == 'saliency_node':
        assert result['gazes'] >= result['frames'] - 1
