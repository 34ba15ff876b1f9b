"""Tests of the speed tooling: sdp-benchmark, the latency harness and the timing probes.

Benchmarks are not tests: nothing here asserts how fast anything is. The tests check that the
tools measure what they claim (every stage of a frame in causal order, every frame accounted
for, ratios computed against the right reference) and write their reports.
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from support.harness import MAX_DDS_LOST

from sdp_ros.tools import benchmark, frame_outputs, latency, probes

rclpy = pytest.importorskip('rclpy')


def _tiny(width: int = 64, height: int = 48) -> Any:
    from sdp_ros.data.synth_tiny import tiny_scene
    _, gen = tiny_scene(n_frames=1, width=width, height=height)
    return next(iter(gen))


# --------------------------------------------------------------------------- pure parts


def test_time_call_counts_calls_and_stops_at_the_budget() -> None:
    calls = []
    stats = benchmark.time_call(lambda: calls.append(1), repeats=7, warmup=2)
    assert len(calls) == 9 and stats['n'] == 7
    assert 0 <= stats['median_ms'] <= stats['p90_ms']
    calls.clear()
    stats = benchmark.time_call(lambda: calls.append(1), repeats=1000, warmup=0, budget_s=0.0,
                                min_repeats=4)
    assert stats['n'] == 4 == len(calls)  # budget spent at once: the minimum number of calls


def test_node_benches_take_their_output_from_the_one_table() -> None:
    core: dict[str, Any] = {}
    nodes = [benchmark.NodeBench.for_node('passthrough_node')]
    from sdp_ros.tools import benchmark_sdp
    benchmark_sdp.register(core, nodes)
    benchmark_sdp.register(core, nodes)  # idempotent
    assert [n.exe for n in nodes] == ['passthrough_node', 'sdp_node']
    for n in nodes:
        rel, typ = frame_outputs.FRAME_OUTPUTS[n.exe]
        assert n.output_topic == f'/{n.exe}/{rel}' and n.output_type == typ
        assert frame_outputs.message_class(typ).__name__ == typ.split('/')[-1]
    from sdp_ros.tools import soak
    assert set(soak.OUTPUT_TOPICS) == set(frame_outputs.RGBD_NODES)
    assert 'people_detector' not in soak.OUTPUT_TOPICS


def test_message_steps_do_what_their_names_say() -> None:
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import Image
    frame = _tiny()
    steps = benchmark.message_steps(frame)
    assert set(steps) == {'frame_copy', 'msg_deserialize_color', 'msg_deserialize_depth',
                          'msg_bgra_to_bgr', 'msg_depth_to_m', 'msg_build_color',
                          'msg_build_depth', 'msg_serialize_color', 'msg_serialize_depth'}
    np.testing.assert_array_equal(steps['frame_copy'](), frame.depth_m)
    assert steps['msg_deserialize_color']().encoding == 'bgra8'
    np.testing.assert_array_equal(steps['msg_bgra_to_bgr'](), frame.color_bgr)
    np.testing.assert_array_equal(steps['msg_depth_to_m'](), frame.depth_m)
    color = deserialize_message(steps['msg_serialize_color'](), Image)
    assert color == steps['msg_build_color']() and color.encoding == 'bgr8'
    assert deserialize_message(steps['msg_serialize_depth'](), Image).encoding == '32FC1'


def test_bench_cores_ratios_refer_to_the_720p_copy(monkeypatch: pytest.MonkeyPatch) -> None:
    # Small sizes stand in for the real ones; the reference is whatever COPY_RES names.
    monkeypatch.setattr(benchmark, 'RESOLUTIONS', {'64x48': (64, 48), '96x72': (96, 72)})
    monkeypatch.setattr(benchmark, 'COPY_RES', '96x72')
    monkeypatch.setattr(benchmark, 'synthetic_frame', lambda w, h: _tiny(w, h))
    monkeypatch.setattr(benchmark, 'CORE_BENCHES',
                        {'mean_depth': lambda w, h: lambda f: np.nanmean(f.depth_m)})
    res = benchmark.bench_cores(['64x48'], repeats=3, steps=False)
    assert set(res) == {'frame_copy', 'mean_depth'}
    assert set(res['frame_copy']) == {'64x48', '96x72'}  # the reference is always measured
    assert set(res['mean_depth']) == {'64x48'}
    ref = res['frame_copy']['96x72']['median_ms']
    for per_res in res.values():
        for s in per_res.values():
            assert s['ratio_to_copy_720p'] == pytest.approx(s['median_ms'] / ref)
            assert s['n'] == 3


def _fake_report() -> dict[str, Any]:
    def node(ms: float, **kw: Any) -> dict[str, Any]:
        return {'median_ms': ms, 'p90_ms': ms * 1.2, 'p99_ms': ms * 1.5, 'sent': 10,
                'received': 10, 'cpu_ms_per_frame': ms / 2, 'stages_ms': {},
                'breakdown_ms': {'inputs': ms / 3, 'output': 1.0}, **kw}
    nodes = {}
    for res, scale in (('320x240', 1.0), ('1280x720', 4.0)):
        nodes[res] = {'bare_subscriber': node(2 * scale), 'bare_subscriber_raw': node(scale),
                      'passthrough_node': node(4 * scale), 'sdp_node': node(5 * scale)}
        base = nodes[res]['passthrough_node']['median_ms']
        floor = nodes[res]['bare_subscriber']['median_ms']
        for s in nodes[res].values():
            s['ratio_to_passthrough'] = s['median_ms'] / base
            s['ratio_to_floor'] = s['median_ms'] / floor
    nodes['1280x720']['discovery_node'] = {'median_ms': None, 'sent': 10, 'received': 0,
                                           'error': 'node never subscribed'}
    cores = {name: {res: {'median_ms': v, 'p90_ms': v, 'n': 5, 'fps': 1e3 / v,
                          'ratio_to_copy_720p': v / 0.25}
                    for res, v in (('320x240', 0.05 * k), ('1280x720', 0.25 * k))}
             for k, name in enumerate(('frame_copy', 'msg_depth_to_m', 'sdp_core'), start=1)}
    return {'machine': {'cpu': 'test cpu', 'cores': 2, 'load_average': [1.0, 1.0, 1.0]},
            'cores': cores, 'nodes': nodes}


def test_report_table_and_plot(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    report = _fake_report()
    benchmark.print_report(report)
    out = capsys.readouterr().out
    assert 'x copy' in out and 'x floor' in out and 'x pass' in out
    sdp_720 = next(line for line in out.splitlines()
                   if line.strip().startswith('sdp_node') and '1280x720' in line)
    assert '1.25x' in sdp_720 and '2.50x' in sdp_720  # / pass-through, / floor
    assert 'no output (node never subscribed)' in out
    png = benchmark.plot_report(report, tmp_path / 'b.png')
    assert png.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'


def test_cli_cores_only_writes_json_and_plot(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setattr(benchmark, 'RESOLUTIONS', {'64x48': (64, 48), '1280x720': (96, 72)})
    monkeypatch.setattr(benchmark, 'synthetic_frame', lambda w, h: _tiny(w, h))
    assert benchmark.main(['--no-nodes', '--only', 'none', '--resolutions', '64x48',
                           '--repeats', '3', '--quiet', '--out', str(tmp_path)]) == 0
    report = json.loads((tmp_path / 'benchmark.json').read_text())
    assert report['machine']['cores'] >= 1 and len(report['machine']['load_average']) == 3
    assert 'msg_depth_to_m' in report['cores'] and report['nodes'] == {}
    assert (tmp_path / 'benchmark.png').stat().st_size > 0
    assert 'wrote' in capsys.readouterr().out


def test_breakdown_uses_per_frame_differences() -> None:
    ms = 1_000_000
    stamps = [0, 100 * ms]
    stages = {0: {'pair': 5 * ms, 'start': 6 * ms, 'converted': 8 * ms, 'done': 9 * ms,
                  'first_publish': 8 * ms + ms // 2},
              100 * ms: {'pair': 107 * ms, 'start': 108 * ms, 'converted': 110 * ms,
                         'done': 111 * ms, 'first_publish': 110 * ms}}
    received = {0: 10 * ms, 100 * ms: 113 * ms}
    at, parts = latency.breakdown(stages, received, stamps)
    assert at['pair'] == 6.0 and at['received'] == 11.5  # medians since the stamp
    assert parts == {'inputs': 6.0, 'handoff': 1.0, 'convert': 2.0, 'algorithm': 0.25,
                     'output': 2.25, 'process': 1.0}
    # the ratios: to the floor, to the pass-through, and without the algorithm's own time
    per = {'bare_subscriber': {'median_ms': 5.0, 'breakdown_ms': {}},
           'passthrough_node': {'median_ms': 10.0, 'breakdown_ms': {'algorithm': 0.5}},
           'sdp_node': {'median_ms': 15.0, 'breakdown_ms': {'algorithm': 6.0}},
           'broken_node': {'median_ms': None}}
    benchmark.add_ratios(per)
    assert per['sdp_node']['ratio_to_floor'] == 3.0
    assert per['sdp_node']['ratio_to_passthrough'] == 1.5
    assert per['sdp_node']['ratio_to_passthrough_excl_algorithm'] == pytest.approx(0.9)
    assert per['bare_subscriber']['ratio_to_passthrough_excl_algorithm'] is None
    assert per['broken_node']['ratio_to_passthrough'] is None


def test_stage_recorder_and_cdr_stamp() -> None:
    from builtin_interfaces.msg import Time
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import Image
    from std_msgs.msg import Header
    rec = probes.StageRecorder(max_frames=2)
    for stamp in (1, 2, 3):
        rec.mark(stamp, 'color')
    rec.mark(3, 'color')  # the first mark is kept
    rec.mark(3, 'last_publish', keep_first=False)
    snap = rec.snapshot()
    assert sorted(snap) == [2, 3] and set(snap[3]) == {'color', 'last_publish'}
    msg = Image(header=Header(stamp=Time(sec=1_700_000_123, nanosec=456_789)))
    assert probes.cdr_stamp_ns(serialize_message(msg)) == 1_700_000_123_000_456_789


# --------------------------------------------------------------------------- live


def test_floor_and_passthrough_account_for_every_frame(ros_env: dict[str, str]) -> None:
    frame = _tiny(96, 72)
    cam = [latency.camera_frame(frame.color_bgr, frame.depth_m)]
    floor = latency.measure_floor(cam, n_frames=8, rate_hz=20.0, warmup_frames=2)
    assert 'error' not in floor, floor
    # the floor is the bare best-effort transport (no node to count a loss): on a loaded
    # machine it may lose what the node tests allow for, MAX_DDS_LOST per stream
    assert floor['sent'] == 8 and 8 - 2 * MAX_DDS_LOST <= floor['received'] <= 8, floor
    assert floor['stages_ms']['pair'] == floor['median_ms']
    assert floor['stages_ms']['color'] <= floor['stages_ms']['pair']
    assert floor['stages_ms']['camera_published'] <= floor['stages_ms']['pair']
    bench = benchmark.NodeBench.for_node('passthrough_node')
    res = latency.measure_node_latency(bench, cam, n_frames=8, rate_hz=20.0, warmup_frames=2)
    assert 'error' not in res, res
    assert res['sent'] == 8 and res['received'] == 8 and res['exit_code'] == 0
    st = res['stages_ms']
    # every stage was noted, in causal order (medians of per-frame times since the stamp)
    chain = ['pair', 'start', 'converted', 'first_publish', 'received']
    assert all(k in st for k in ('color', 'depth', *chain, 'last_publish', 'done')), st
    assert max(st['color'], st['depth']) <= st['pair']
    assert [st[k] for k in chain] == sorted(st[k] for k in chain)
    assert st['first_publish'] <= st['last_publish'] <= st['done']
    assert set(res['breakdown_ms']) == {'camera', 'inputs', 'handoff', 'convert', 'algorithm',
                                        'output', 'process'}
    assert res['cpu_share'] > 0 and res['cpu_ms_per_frame'] > 0
