"""saliency_node: pure helpers, parameter file, and live node processes fed by replayed bags."""
from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from sensor_msgs.msg import Image
from std_msgs.msg import Header
from support import harness
from support.harness import FAST_DIAGNOSTICS, stamp_of
from vision_msgs.msg import Detection2DArray

from sdp_ros.algorithms.bd_saliency import BdConfig, BdResult, Focus, compute_saliency
from sdp_ros.algorithms.focus_tracking import TrackerConfig
from sdp_ros.data import bags, ground_truth
from sdp_ros.evaluation.saliency_metrics import evaluate_dataset
from sdp_ros.messages import image_io, topics
from sdp_ros.nodes import saliency_node as sn
from sdp_ros.tools.node_process import NodeProcess
from sdp_ros.tools.ros_context import OutputCollector, RosTestContext

REPO = Path(__file__).resolve().parents[2]
NS = '/x'
NODE = f'{NS}/saliency_node'
# Measured with sdp-evaluate (docs/results/saliency.md) on the committed desk bag (24 x
# 1024x768): tracked first focus on a GT object in 24/24 frames, adaptive F 0.79; on the
# 6 x 256x192 test fallback 6/6 and F 0.70.
MIN_FIRST_FOCUS_ON_GT = 0.75
MIN_F_ADAPTIVE = 0.6
MIN_FIRST_ID_KEPT = 0.8


# --------------------------------------------------------------------------- pure parts


def test_param_defaults_are_config_defaults_and_ranges_accept_them() -> None:
    d, t = BdConfig(), TrackerConfig()
    for spec in sn.PARAMS:
        assert spec.check(spec.default) is None, spec.name
        if spec.name.startswith('track_'):
            if spec.name != 'track_foci':
                assert getattr(t, spec.name[len('track_'):]) == spec.default, spec.name
        elif spec.name != 'variant':
            assert getattr(d, spec.name) == spec.default, spec.name
        assert spec.description
    assert set(sn.CONFIG_FIELDS) | {'use_rs', 'use_bd'} == set(BdConfig.__dataclass_fields__)
    assert set(sn.TRACKER_FIELDS) == set(TrackerConfig.__dataclass_fields__)
    values = {s.name: s.default for s in sn.PARAMS}
    assert sn.make_node_config(values) == sn.NodeConfig(d, t)
    assert sn.make_bd_config({**values, 'variant': 'rs_only'}) == BdConfig.variant('rs_only')
    assert sn.make_node_config({**values, 'track_foci': False}).tracker is None
    paper = {**values, **{k: v for k, v in BdConfig.paper().__dict__.items()
                          if k in sn.CONFIG_FIELDS}}
    assert sn.make_bd_config(paper) == BdConfig.paper()
    with pytest.raises(ValueError, match='phi'):
        sn.make_bd_config({**values, 'phi': 0.0})
    with pytest.raises(ValueError, match='iou_min'):
        sn.make_node_config({**values, 'track_iou_min': 0.0})


def test_paper_params_file_is_the_paper_model() -> None:
    import yaml
    doc = yaml.safe_load((REPO / 'config' / 'saliency_paper.yaml').read_text())
    values = {s.name: s.default for s in sn.PARAMS}
    values.update(doc['/**']['ros__parameters'])
    assert sn.make_bd_config(values) == BdConfig.paper()


def _toy_result() -> tuple[np.ndarray, BdResult]:
    rng = np.random.default_rng(0)
    img = np.full((96, 128, 3), 120, np.uint8) + rng.integers(0, 8, (96, 128, 3), np.uint8)
    img[30:60, 50:85] = (200, 120, 30)  # blue: red pixels come from the drawing
    depth = np.full((96, 128), 3.0, np.float32)
    depth[30:60, 50:85] = 1.0
    return img, compute_saliency(img, depth)


def _att_cols(msg: Detection2DArray) -> dict[str, np.ndarray]:
    """The ``~/attention`` detections as columns: rank (array order), label (= id), score,
    top-left box."""
    dets = msg.detections
    return {
        'rank': np.arange(1, len(dets) + 1),
        'label': np.array([int(d.id) for d in dets], np.int64),
        'score': np.array([d.results[0].hypothesis.score for d in dets]),
        'class_id': [d.results[0].hypothesis.class_id for d in dets],
        'bbox_x': np.array([d.bbox.center.position.x - d.bbox.size_x / 2 for d in dets]),
        'bbox_y': np.array([d.bbox.center.position.y - d.bbox.size_y / 2 for d in dets]),
        'bbox_w': np.array([d.bbox.size_x for d in dets]),
        'bbox_h': np.array([d.bbox.size_y for d in dets]),
    }


def test_attention_detections_and_region_image_round_trip() -> None:
    img, res = _toy_result()
    assert res.attention
    k = len(res.attention)
    for tracked in ([7 + i for i in range(k)], None):
        ids = sn.message_ids(k, tracked)
        assert ids == (tracked if tracked is not None else list(range(1, k + 1)))
        regions = sn.region_image(res.labels, res.attention, ids)
        assert regions.dtype == np.uint16
        msg = sn.attention_detections(Header(frame_id='f'), res.attention, ids)
        cols = _att_cols(msg)
        assert cols['class_id'] == ['salient_region'] * k
        for i, f in enumerate(res.attention):
            assert cols['rank'][i] == f.rank and cols['label'][i] == ids[i]
            assert msg.detections[i].id == str(ids[i])
            # the id is the focus's value in the label image: its exact region mask
            np.testing.assert_array_equal(regions == ids[i], res.labels == f.label)
            assert cols['score'][i] == f.score  # float64: lossless
            assert tuple(int(cols[c][i]) for c in ('bbox_x', 'bbox_y', 'bbox_w', 'bbox_h')) \
                == f.bbox_xywh
        focus_px = np.isin(res.labels, [f.label for f in res.attention])
        assert (regions[~focus_px] == 0).all()


def test_ids_wrap_into_the_label_range() -> None:
    assert sn.message_ids(3, [1, 65535, 65536]) == [1, 65535, 1]
    assert sn.message_ids(2, [131071, 5]) == [1, 5]
    labels = np.arange(70000, dtype=np.int32).reshape(280, 250)
    foci = [Focus(1, 69999, (0.0, 0.0), 1.0, 1, (0, 0, 1, 1)),
            Focus(2, 5, (0.0, 0.0), 0.5, 1, (0, 0, 1, 1))]
    img = sn.region_image(labels, foci, [65535, 3])
    assert img[labels == 69999].tolist() == [65535] and img[labels == 5].tolist() == [3]
    assert (img[(labels != 69999) & (labels != 5)] == 0).all()


def test_overlay_draws_numbered_foci() -> None:
    img, res = _toy_result()
    out = sn.draw_overlay(img, res)
    assert out.shape == img.shape and out.dtype == np.uint8
    f = res.attention[0]
    cx, cy = (int(round(v)) for v in f.centroid_xy)
    patch = out[cy - 8:cy + 9, cx - 8:cx + 9].reshape(-1, 3).astype(int)
    red = (patch[:, 2] > 200) & (patch[:, 0] < 60) & (patch[:, 1] < 60)
    white = (patch > 200).all(axis=1)
    assert red.any() and white.any()  # the red '1' with its white outline
    with_ids = sn.draw_overlay(img, res, [42] * len(res.attention))
    assert (with_ids != out).any()  # the '#42' tags


def test_benchmark_and_demo_registration() -> None:
    from sdp_ros.tools import benchmark_saliency as saliency_bench
    from sdp_ros.tools.benchmark import NodeBench, synthetic_frame
    core: dict[str, Any] = {}
    nodes = [NodeBench('passthrough_node', '/passthrough_node/color', 'sensor_msgs/msg/Image')]
    saliency_bench.register(core, nodes)
    saliency_bench.register(core, nodes)  # idempotent
    assert [n.exe for n in nodes] == ['passthrough_node', 'saliency_node']
    assert (nodes[1].output_topic, nodes[1].output_type) == (
        '/saliency_node/attention', 'vision_msgs/msg/Detection2DArray')
    frame = synthetic_frame(160, 120)
    res = core['bd_saliency_full'](160, 120)(frame)
    assert res.saliency.shape == (120, 160) and res.attention
    paper = core['bd_saliency_paper'](160, 120)(frame)
    assert paper.fg is None and res.fg is not None
    tracked = core['bd_saliency_tracked'](160, 120)
    first, second = tracked(frame), tracked(frame)
    assert [t.focus_id for t in first] == [t.focus_id for t in second] != []
    from sdp_ros.tools.demo import DEMO_NODES
    spec = next(d for d in DEMO_NODES if d.exe == 'saliency_node')
    assert set(spec.styles) == {'zed', 'bumblebee', 'realsense', 'kinect'}
    assert spec.image_outputs == ('saliency', 'debug/overlay')


# --------------------------------------------------------------------------- live node


class _Probe:
    """A test-side ROS context: collectors for the node's outputs, its input disparity and its
    /diagnostics, and service clients."""

    def __init__(self, rt: RosTestContext) -> None:
        self.rt = rt
        self.main = {f'{NODE}/saliency': Image, f'{NODE}/saliency_raw': Image,
                     f'{NODE}/regions': Image, f'{NODE}/attention': Detection2DArray}
        self.diag = harness.NodeDiagnostics(rt, NODE)

    def collect(self, bag: Path, style: str, with_overlay: bool
                ) -> tuple[OutputCollector, int, dict[int, np.ndarray], dict[str, int]]:
        """Replay ``bag`` into the node: its outputs, the number of frames sent, the input
        depth decoded as the node does (by stamp) and the node's counters once every frame
        that reached it is accounted for (:meth:`harness.NodeDiagnostics.wait_accounted`)."""
        topics_ = dict(self.main)
        if with_overlay:
            topics_[f'{NODE}/debug/overlay'] = Image
        in_topics = topics.STYLE_TOPICS[style]
        tap = harness.InputTap(self.rt, style)
        assert tap.wait_node_subscribed()
        # Slower than the camera so that the node usually keeps up: 5 Hz for small frames,
        # 2.5 Hz for the 1024x768 committed bag (on a loaded machine it drops stale frames, by
        # design: the accounting below holds either way).
        width = ground_truth.read_ground_truth(bag).camera.width
        rate = 0.5 if width <= 640 else 0.25
        col, n = harness.replay_into_node(self.rt, bag, topics_, in_topics, rate=rate)
        last = max(ground_truth.read_ground_truth(bag).stamps)
        # The last frame is never replaced in the node's mailbox: its outputs always come.
        col.wait_for(lambda c: all(any(stamp_of(m) == last for m in c.messages(t))
                                   for t in topics_), timeout=60.0)
        counters = self.diag.wait_accounted(n)
        tap.wait(n)
        tap.destroy()
        depth = tap.depth_by_stamp()
        self.rt.spin_until(lambda: False, timeout=0.3)  # stragglers of other topics
        col.destroy()
        return col, n, depth, counters

    def set_params(self, **values: Any) -> Any:
        return harness.set_parameters(self.rt, NODE, values)

    def get_params(self, *names: str) -> list[Any]:
        return harness.get_parameters(self.rt, NODE, list(names))


def _core_saliency(color: np.ndarray, depth: np.ndarray, cfg: BdConfig) -> BdResult:
    """What the node computes for one frame (before tracking): the core on the same input."""
    res = compute_saliency(color, depth, cfg)
    return replace(res, saliency=np.clip(res.saliency, 0.0, 1.0).astype(np.float32))


def _by_stamp(msgs: list[Any]) -> dict[int, Any]:
    return {stamp_of(m): m for m in msgs}


def _check_frame_outputs(col: OutputCollector, frame_id: str,
                         size: tuple[int, int], tracked: bool = True
                         ) -> dict[int, dict[str, Any]]:
    """Per stamp: headers copied, sizes/encodings, mono8 == raw, foci == region image."""
    w, h = size
    per = {t: _by_stamp(col.messages(f'{NODE}/{t}'))
           for t in ('saliency', 'saliency_raw', 'regions', 'attention')}
    stamps = set(per['attention'])
    assert stamps, 'no outputs'
    for t in per:
        assert set(per[t]) == stamps, t
    out: dict[int, dict[str, Any]] = {}
    for s in sorted(stamps):
        sal8, raw, reg, att = (per[t][s] for t in ('saliency', 'saliency_raw', 'regions',
                                                    'attention'))
        for m in (sal8, raw, reg, att):
            assert m.header.frame_id == frame_id
        assert (sal8.encoding, raw.encoding, reg.encoding) == ('mono8', '32FC1', 'mono16')
        for m in (sal8, raw, reg):
            assert (m.width, m.height) == (w, h)
        s8 = image_io.image_to_array(sal8)
        sr = image_io.image_to_array(raw)
        labels = image_io.image_to_array(reg)
        assert np.isfinite(sr).all() and sr.min() >= 0.0 and sr.max() <= 1.0
        np.testing.assert_array_equal(s8, np.rint(sr * 255.0).astype(np.uint8))
        cols = _att_cols(att)
        assert att.header.stamp == raw.header.stamp
        assert all(d.header == att.header for d in att.detections)
        k = len(cols['rank'])
        np.testing.assert_array_equal(cols['rank'], np.arange(1, k + 1))
        ids = cols['label']
        assert (ids > 0).all() and len(set(ids.tolist())) == k  # one id per focus
        assert set(np.unique(labels).tolist()) <= {0, *ids.tolist()}
        if not tracked:  # per-frame order: by score, ids = ranks
            assert (np.diff(cols['score']) <= 0).all()
            np.testing.assert_array_equal(ids, np.arange(1, k + 1))
        dev = []
        for i in range(k):
            mask = labels == cols['label'][i]
            ys, xs = np.nonzero(mask)
            assert mask.any()
            assert (xs.min(), ys.min(), xs.max() - xs.min() + 1, ys.max() - ys.min() + 1) == \
                tuple(int(cols[c][i]) for c in ('bbox_x', 'bbox_y', 'bbox_w', 'bbox_h'))
            # the refined map follows image edges (neighbours of the same grey bleed in);
            # on the region it stays near the score
            assert abs(float(np.median(sr[mask])) - cols['score'][i]) < 0.25
            dev.append(np.abs(sr[mask] - cols['score'][i]))
        if dev:
            assert float(np.concatenate(dev).mean()) < 0.1
        out[s] = {'sal': sr, 'labels': labels, 'cols': cols}
    return out


def _stats_from_log(log: str) -> dict[str, int]:
    return harness.stats_from_log(log, 'saliency_node')


@dataclass
class _DeskRun:
    """What the two saliency_node processes of :func:`desk_run` published and answered.

    A: paper defaults, nobody subscribes to the overlay, then invalid runtime updates. B: a
    valid runtime update before the frames arrive, overlay subscribed. ``out_*``: the decoded
    per-frame outputs by stamp (:func:`_check_frame_outputs` checked their contract).
    """

    cam: Any
    truth: dict[int, bags.BagFrame]
    n_a: int
    n_b: int
    out_a: dict[int, dict[str, Any]]
    out_b: dict[int, dict[str, Any]]
    depth_a: dict[int, np.ndarray]
    depth_b: dict[int, np.ndarray]
    counters_a: dict[str, int]
    counters_b: dict[str, int]
    overlays: list[Any]
    bad_range: list[Any]
    bad_cfg: list[Any]
    bad_choice: list[Any]
    bad_type: list[Any]
    after_bad: list[Any]
    good: list[Any]
    after_good: list[Any]
    log_a: str
    log_b: str


@pytest.fixture(scope='module')
def desk_run(ros_env, bag_dir) -> _DeskRun:
    """Run saliency_node over the desk bag twice, once, for the ``test_desk_*`` tests."""
    bag = bag_dir('bumblebee_desk')
    gt = ground_truth.read_ground_truth(bag)
    cam = gt.camera
    truth = {f.stamp_ns: f for f in bags.iter_frames(bag)}
    args = topics.camera_ros_args('bumblebee') + ['-r', f'__ns:={NS}', *FAST_DIAGNOSTICS]
    # The synchronizer refuses stamps older than those it has used, so each replay of the bag
    # gets a fresh node process.
    with RosTestContext('sal_probe') as rt:
        probe = _Probe(rt)
        # A) paper defaults, nobody subscribes to the overlay
        with NodeProcess('sdp_ros/saliency_node', args=args, namespace=NS,
                         graph_node=rt.node) as proc_a:
            col_a, n_a, depth_a, counters_a = probe.collect(bag, 'bumblebee',
                                                            with_overlay=False)
            # invalid runtime updates are rejected with a reason and change nothing
            bad_range = probe.set_params(gamma=-1.0)
            bad_cfg = probe.set_params(phi=0.0)
            bad_choice = probe.set_params(variant='nope')
            bad_type = probe.set_params(max_foci='three')
            after_bad = probe.get_params('gamma', 'phi', 'variant', 'max_foci')
        log_a = proc_a.output()
        out_a = _check_frame_outputs(col_a, cam.frame_id, (cam.width, cam.height))
        col_a.destroy()
        # B) valid runtime update (before the frames arrive), overlay subscribed
        probe.diag.new_process()
        with NodeProcess('sdp_ros/saliency_node', args=args, namespace=NS,
                         graph_node=rt.node) as proc_b:
            good = probe.set_params(max_foci=1, variant='rs_only', track_foci=False)
            after_good = probe.get_params('max_foci', 'variant', 'track_foci')
            col_b, n_b, depth_b, counters_b = probe.collect(bag, 'bumblebee',
                                                            with_overlay=True)
        log_b = proc_b.output()
        out_b = _check_frame_outputs(col_b, cam.frame_id, (cam.width, cam.height),
                                     tracked=False)
        overlays = col_b.messages(f'{NODE}/debug/overlay')
    return _DeskRun(cam, truth, n_a, n_b, out_a, out_b, depth_a, depth_b, counters_a,
                    counters_b, overlays, bad_range, bad_cfg, bad_choice, bad_type, after_bad,
                    good, after_good, log_a, log_b)


#: The ``test_desk_*`` tests share :func:`desk_run`.
_on_desk_run = harness.on_shared_run('saliency_node_desk_run', 300)


@_on_desk_run
def test_desk_every_frame_sent_is_processed_or_counted(desk_run: _DeskRun) -> None:
    # Output stamps are the bag's. Every frame that reached the node was processed or dropped
    # as stale (probe.collect checked the counters), the last one always processed, and each
    # processed frame gave one message per output.
    r = desk_run
    assert r.n_a == r.n_b == len(r.truth)
    assert set(r.out_a) <= set(r.truth) and set(r.out_b) <= set(r.truth)
    assert max(r.truth) in r.out_a and max(r.truth) in r.out_b
    assert r.counters_a['processed'] == len(r.out_a)
    assert r.counters_b['processed'] == len(r.out_b)


@_on_desk_run
def test_desk_outputs_equal_the_core_on_the_same_input(desk_run: _DeskRun) -> None:
    # Content: the outputs equal the core on the same decoded input (A: paper defaults,
    # tracked -- the map and the number of foci; B: rs_only, max_foci 1, untracked -- the map
    # and the region image, ids = ranks). On the first two and the last frame of each run
    # (the core costs ~0.3 s a frame at 1024x768; every frame would add ~20 s of CPU).
    r = desk_run
    out_a, out_b, truth = r.out_a, r.out_b, r.truth
    cfg_a = sn.make_bd_config({s.name: s.default for s in sn.PARAMS})
    cfg_b = sn.make_bd_config({**{s.name: s.default for s in sn.PARAMS}, 'max_foci': 1,
                               'variant': 'rs_only'})
    for s in sorted(out_a)[:2] + [max(out_a)]:
        o = out_a[s]
        core = _core_saliency(truth[s].color_bgr, r.depth_a[s], cfg_a)
        np.testing.assert_allclose(o['sal'], core.saliency, rtol=0, atol=1e-6)
        assert len(o['cols']['rank']) == len(core.attention)
    changed = 0
    for s in sorted(out_b)[:2] + [max(out_b)]:
        o = out_b[s]
        core = _core_saliency(truth[s].color_bgr, r.depth_b[s], cfg_b)
        np.testing.assert_allclose(o['sal'], core.saliency, rtol=0, atol=1e-6)
        ids = sn.message_ids(len(core.attention), None)
        np.testing.assert_array_equal(o['labels'],
                                      sn.region_image(core.labels, core.attention, ids))
        # the update changed the map: the defaults give another one on the same input
        changed += not np.allclose(core.saliency, _core_saliency(
            truth[s].color_bgr, r.depth_b[s], cfg_a).saliency)
    assert changed >= 1


@_on_desk_run
def test_desk_first_focus_on_a_salient_object_and_map_scores_well(desk_run: _DeskRun) -> None:
    # First focus on a GT salient object; the map scores well against the salient masks.
    out_a, truth = desk_run.out_a, desk_run.truth
    on_gt = []
    for s, o in out_a.items():
        cols = o['cols']
        if len(cols['rank']) == 0:
            on_gt.append(False)
            continue
        mask = o['labels'] == cols['label'][0]
        on_gt.append(truth[s].salient_mask[mask].mean() > 0.5)
    assert np.mean(on_gt) >= MIN_FIRST_FOCUS_ON_GT, on_gt
    ev = evaluate_dataset((o['sal'], truth[s].salient_mask) for s, o in out_a.items())
    assert ev['f_adaptive'] >= MIN_F_ADAPTIVE, ev['f_adaptive']
    assert any(len(o['cols']['rank']) > 1 for o in out_a.values())


@_on_desk_run
def test_desk_first_focus_keeps_its_id_with_a_static_camera(desk_run: _DeskRun) -> None:
    # Stable attention: with the static camera of the occlusion sequence the first focus keeps
    # its id (measured: 7 of 7 consecutive pairs); ids are never reused for another object.
    out_a, truth = desk_run.out_a, desk_run.truth
    occl = sorted(s for s in out_a if (truth[s].meta or {}).get('sequence') == 'occlusion')
    first_ids = [int(out_a[s]['cols']['label'][0]) for s in occl if
                 len(out_a[s]['cols']['rank'])]
    kept = [a == b for a, b in zip(first_ids[:-1], first_ids[1:], strict=True)]
    assert kept and np.mean(kept) >= MIN_FIRST_ID_KEPT, first_ids


@_on_desk_run
def test_desk_overlay_built_only_while_subscribed(desk_run: _DeskRun) -> None:
    # Overlay: built only while subscribed (A: none), with the colour header, numbered foci.
    r = desk_run
    stats_a, stats_b = _stats_from_log(r.log_a), _stats_from_log(r.log_b)
    assert stats_a['processed'] == len(r.out_a) and stats_a.get('overlay_published', 0) == 0
    assert stats_b['processed'] == len(r.out_b) == stats_b['overlay_published'] == \
        len(r.overlays)
    for stats in (stats_a, stats_b):
        assert stats.get('dropped_processing_error', 0) == 0
    for m in r.overlays:
        assert stamp_of(m) in r.truth and m.header.frame_id == r.cam.frame_id
        assert m.encoding == 'bgr8' and (m.width, m.height) == (r.cam.width, r.cam.height)
        ov = image_io.image_to_bgr(m).astype(int)
        assert ((ov[..., 2] > 200) & (ov[..., 1] < 60) & (ov[..., 0] < 60)).any()


@_on_desk_run
def test_desk_invalid_parameter_updates_are_rejected_and_change_nothing(desk_run: _DeskRun
                                                                        ) -> None:
    r = desk_run
    for res, word in ((r.bad_range, 'gamma'), (r.bad_cfg, 'phi'), (r.bad_choice, 'variant')):
        assert not res[0].successful and word in res[0].reason, (word, res[0].reason)
    assert not r.bad_type[0].successful
    assert r.after_bad == [2.5, 0.75, 'full', 10]


@_on_desk_run
def test_desk_valid_parameter_update_takes_effect(desk_run: _DeskRun) -> None:
    r = desk_run
    assert all(x.successful for x in r.good), [x.reason for x in r.good]
    assert r.after_good == [1, 'rs_only', False]
    assert all(len(o['cols']['rank']) <= 1 for o in r.out_b.values())


@pytest.mark.ros
@pytest.mark.timeout(180)
def test_saliency_node_on_real_stereo_bag(ros_env, real_stereo_bag) -> None:
    bag = real_stereo_bag
    gt = ground_truth.read_ground_truth(bag)
    truth = {f.stamp_ns: f for f in bags.iter_frames(bag)}
    args = topics.camera_ros_args('bumblebee') + ['-r', f'__ns:={NS}', *FAST_DIAGNOSTICS]
    with RosTestContext('sal_probe_real') as rt:
        probe = _Probe(rt)
        with NodeProcess('sdp_ros/saliency_node', args=args, namespace=NS,
                         graph_node=rt.node) as proc:
            col, n, _, counters = probe.collect(bag, 'bumblebee', with_overlay=True)
            log = proc.output()
        frame = next(iter(truth.values()))
        h, w = frame.color_bgr.shape[:2]
        out = _check_frame_outputs(col, gt.camera.frame_id, (w, h))
        overlays = col.messages(f'{NODE}/debug/overlay')
    assert n == len(truth) and set(out) <= set(truth)
    assert max(truth) in out and counters['processed'] == len(out), log[-3000:]
    assert len(overlays) == len(out)
    for o in out.values():
        sal = o['sal']
        # not degenerate: a real spread of values, a salient part that is neither empty nor all
        assert sal.std() > 0.05 and len(np.unique(sal)) > 5
        assert 0.01 < (sal > 0.5).mean() < 0.6
        assert len(o['cols']['rank']) >= 1
        assert len(np.unique(o['labels'])) == len(o['cols']['rank']) + 1  # the foci + 0
