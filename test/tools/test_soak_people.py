"""Tests of ``sdp-soak --stack`` and the people-pipeline benchmark (plumbing, not speed)."""
from __future__ import annotations

import json
from pathlib import Path
import subprocess
import sys

import numpy as np
import pytest

from sdp_ros.data.synth_tiny import tiny_scene
from sdp_ros.tools import people_pipeline, soak

pytest.importorskip('rclpy')
REPO = Path(__file__).resolve().parents[2]


def test_output_rates_windows_and_decay() -> None:
    steady = [0.1 * k for k in range(100)]  # 10 Hz for 10 s
    r = soak.output_rates(steady, 0.0, 10.0, window_s=2.0)
    assert r['rate_hz'] == pytest.approx(10.0)
    assert r['rate_windows_hz'] == [pytest.approx(10.0)] * 5
    assert r['rate_decay'] == pytest.approx(1.0)
    slowing = [0.1 * k for k in range(50)] + [5.0 + 0.5 * k for k in range(10)]  # 10 -> 2 Hz
    r = soak.output_rates(slowing, 0.0, 10.0, window_s=5.0)
    assert r['rate_windows_hz'] == [pytest.approx(10.0), pytest.approx(2.0)]
    assert r['rate_first_hz'] == pytest.approx(10.0) and r['rate_last_hz'] == pytest.approx(2.0)
    assert r['rate_decay'] == pytest.approx(0.2)
    assert soak.output_rates([], 0.0, 0.0, 1.0)['rate_hz'] is None


def test_stack_wires_the_detector_to_sdp_crops() -> None:
    nodes = soak.stack_nodes(['sdp_node', 'people_detector', 'saliency_node'], ['slop_s:=0.1'])
    by = {n.exe: n for n in nodes}
    assert by['people_detector'].params == ['input_mode:=crops']
    assert by['people_detector'].remaps == ['rois:=sdp_node/rois',
                                            'crops/image:=sdp_node/crops/image',
                                            'crops/camera_info:=sdp_node/crops/camera_info']
    assert by['saliency_node'].params == ['slop_s:=0.1']  # RGB-D parameters not to the detector
    assert by['people_detector'].output == ('detections', 'vision_msgs/msg/Detection2DArray')
    with pytest.raises(soak.SoakError, match='needs sdp_node'):
        soak.stack_nodes(['people_detector'])
    niced = soak.stack_nodes(['sdp_node', 'discovery_node'],
                             nice=soak.parse_nice(['discovery_node=10']))
    assert [(n.exe, n.nice) for n in niced] == [('sdp_node', 0), ('discovery_node', 10)]
    for bad in (['discovery_node'], ['discovery_node=x'], ['discovery_node=25']):
        with pytest.raises(soak.SoakError, match='NODE=N'):
            soak.parse_nice(bad)
    with pytest.raises(soak.SoakError, match='not in the stack'):
        soak.stack_nodes(['sdp_node'], nice={'saliency_node': 5})


@pytest.mark.timeout(150)
def test_stack_soak_short_run_json(ros_env: dict[str, str]) -> None:
    cmd = [sys.executable, '-m', 'sdp_ros.tools.soak', '--stack', '--stack-nodes', 'sdp_node',
           'people_detector', '--frames', '45', '--rate', '15', '--width', '160', '--height',
           '120', '--warmup', '10', '--window-s', '1', '--json', '--quiet',
           '--max-rss-growth-mb', '50']
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=140, cwd=str(REPO))
    assert res.returncode in (0, 1), res.stderr
    lines = [line for line in res.stdout.splitlines() if line.strip()]
    assert len(lines) == 1, res.stdout
    s = json.loads(lines[0])
    assert s['frames_sent'] == 45 and set(s['nodes']) == {'sdp_node', 'people_detector'}
    assert len(s['load_average_start']) == 3 and len(s['load_average_end']) == 3
    for name, n in s['nodes'].items():
        # A node that falls behind drops stale frames by design (the detector on a loaded CI
        # machine: one run saw 4 outputs in 3 s), so count what it processed or dropped; every
        # output it sent must match a camera frame.
        drops = n.get('drops') or {}
        handled = n['outputs_received'] + int(drops.get('dropped_stale', 0))
        assert n['outputs_received'] >= 1 and handled >= 30, (name, n['outputs_received'],
                                                               drops, n)
        assert n['outputs_matched'] == n['outputs_received'], (name, n)
        lat = n['latency_ms']
        assert 0 < lat['p50'] <= lat['p90'] <= lat['p99'] <= lat['max'], (name, lat)
        assert n['rate_windows_hz'] and n['cpu_share'] is not None, (name, n)
        assert n['exit_code'] == 0 and not n['traceback_in_log'], (name, n)
    sdp = s['nodes']['sdp_node']
    assert 'dropped_stale' in sdp['drops'] and sdp['drops']['lost_in_transport'] >= 0
    assert s['ok'], s['failures']


# --------------------------------------------------------------------------- people pipeline


def test_detection_boxes_of_the_people_detections() -> None:
    from std_msgs.msg import Header

    from sdp_ros.nodes.people_detector import person_detections
    msg = person_detections(Header(), np.array([[10, 20, 30, 60], [1, 2, 3, 4]]),
                            np.array([1.5, 0.2]))
    np.testing.assert_array_equal(people_pipeline.detection_boxes(msg),
                                  [[10, 20, 30, 60], [1, 2, 3, 4]])
    empty = person_detections(Header(), np.zeros((0, 4)), np.zeros(0))
    assert people_pipeline.detection_boxes(empty).shape == (0, 4)


def _pipeline_frames(n: int = 3) -> list[people_pipeline.PipelineFrame]:
    from sdp_ros.algorithms.camera import Intrinsics
    from sdp_ros.tools.latency import camera_frame
    cam, gen = tiny_scene(n_frames=n, width=160, height=120)
    out = []
    for f in gen:
        intr = Intrinsics(cam.fx, cam.fy, cam.cx, cam.cy, 160, 120)
        gt = np.array([o.bbox_xywh for o in f.objects if o.category == 'person']).reshape(-1, 4)
        out.append(people_pipeline.PipelineFrame(camera_frame(f.color_bgr, f.depth_m, intr),
                                                 gt, f.depth_m))
    return out


def test_frame_accuracy_counts_eq4() -> None:
    frames = _pipeline_frames(2)
    gt0 = frames[0].gt
    assert gt0.shape[0] == 1
    perfect = people_pipeline.frame_accuracy(frames, [(0, gt0), (1, frames[1].gt)])
    assert perfect['acc'] == 1.0 and perfect['tp'] == 2 and perfect['frames'] == 2
    missed = people_pipeline.frame_accuracy(frames, [(0, np.zeros((0, 4), int))])
    assert missed['acc'] == 0.0 and missed['fn'] == 1
    far = frames[0].depth_m.copy()
    frames[0].depth_m[:] = 50.0  # beyond 13 m: the prediction is removed, not a false positive
    wrong = people_pipeline.frame_accuracy(frames, [(0, np.array([[0, 0, 8, 8]]))])
    assert wrong['fp'] == 0 and wrong['fn'] == 1
    frames[0].depth_m[:] = far


@pytest.mark.timeout(150)
def test_people_pipeline_runs_both_configurations(ros_env: dict[str, str]) -> None:
    result = people_pipeline.run(seconds=2.0, rate_hz=10.0, rounds=1, warmup_s=0.5,
                                 frames=_pipeline_frames())
    assert [r['config'] for r in result['runs']] == ['crops', 'full']
    for r in result['runs']:
        assert 'error' not in r, r
        assert r['frames_sent'] == 20 and r['detection_messages'] >= 10, r
        assert set(r['cpu_share']) == set(r['nodes']) and not r['crashed'], r
        assert r['latency_ms']['p50'] > 0 and r['accuracy']['frames'] == r['detection_messages']
    assert result['runs'][0]['nodes'] == ['sdp_node', 'people_detector']
    assert result['speedup'] == pytest.approx(result['totals']['crops']['detection_rate_hz']
                                              / result['totals']['full']['detection_rate_hz'],
                                              rel=1e-2)


def test_crops_configuration_runs_sdp_node_with_the_documented_detector_margin() -> None:
    crops = dict(people_pipeline.config_nodes('crops'))
    assert crops['sdp_node'] == ['-p', f'margin_px:={people_pipeline.DETECTOR_MARGIN_PX}']
    assert people_pipeline.DETECTOR_MARGIN_PX == 64  # README / people_detector.md advice
    assert dict(people_pipeline.config_nodes('crops', 0))['sdp_node'] == ['-p', 'margin_px:=0']
    assert people_pipeline.config_nodes('full', 0) == people_pipeline.CONFIGS['full']
