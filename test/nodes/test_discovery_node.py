"""discovery_node: parameters, detections / label image / mask atlas, overlay, live runs on the
bags."""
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

from sdp_ros.algorithms.camera import Intrinsics
from sdp_ros.algorithms.discovery import DiscoveryConfig, discover_objects
from sdp_ros.algorithms.discovery_candidates import Candidate
from sdp_ros.data import bags, ground_truth
from sdp_ros.evaluation.discovery_metrics import precision_recall_at
from sdp_ros.messages import detections, image_io, label_images, topics
from sdp_ros.nodes import discovery_node as dn
from sdp_ros.tools.node_process import NodeProcess
from sdp_ros.tools.ros_context import OutputCollector, RosTestContext
from sdp_ros.tools.ros_env import BAGS_DIR, INSTALL_PREFIX

REPO = Path(__file__).resolve().parents[2]
NS = '/d'
NODE = f'{NS}/discovery_node'
# recall@10 (box IoU > 0.5, all GT instances) of the live node (M4 + R3), measured
# (docs/nodes/discovery_node.md): 0.51 on the 6-frame 256x192 desk bag the fixture generates,
# 0.36 on the committed 24-frame 1024x768 bumblebee_desk. Asserted with margin.
MIN_RECALL_AT_10 = {'small': 0.40, 'committed': 0.28}


def _defaults() -> dict[str, Any]:
    return {s.name: s.default for s in dn.PARAMS}


# --------------------------------------------------------------------------- pure parts


def test_param_defaults_are_config_defaults() -> None:
    d = DiscoveryConfig()
    for spec in dn.PARAMS:
        assert spec.check(spec.default) is None, spec.name
        assert spec.description
        if hasattr(d, spec.name) and spec.name not in ('top_n', 'thresholds',
                                                       'svm_model_path'):
            assert getattr(d, spec.name) == spec.default, spec.name
    cfg = dn.make_discovery_config(_defaults())
    path = dn.resolve_svm_model_path('')
    assert Path(path).name == 'discovery_svm.json' and Path(path).is_file()
    # only top_n (mask bandwidth) and the resolved model path differ from the core defaults
    assert cfg == DiscoveryConfig(top_n=dn.DEFAULT_TOP_N, svm_model_path=path)
    assert dn.parse_thresholds('0.6, 0.7') == (0.6, 0.7)


def test_svm_path_prefers_installed_share(ros_env) -> None:
    """A colcon install's share dir is found through the ament index (not sys.prefix)."""
    share = INSTALL_PREFIX / 'share' / 'sdp_ros' / 'config' / 'discovery_svm.json'
    if not share.is_file():
        pytest.skip('no colcon install (tools/setup.sh)')
    assert Path(dn.resolve_svm_model_path('')).resolve() == share.resolve()
    assert dn.resolve_svm_model_path('/x/y.json') == '/x/y.json'


def test_svm_path_without_ament_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv('AMENT_PREFIX_PATH', raising=False)
    path = Path(dn.resolve_svm_model_path(''))
    assert path == REPO / 'config' / 'discovery_svm.json'  # the source tree's


@pytest.mark.parametrize('change, word', [
    ({'thresholds': '0.6,1.5'}, 'thresholds'),
    ({'thresholds': 'a,b'}, 'thresholds'),
    ({'overlap': 0.0}, 'overlap'),
    ({'felz_k': 0.0}, 'felz_k'),
    ({'vocus2_surround_sigma': 1.0}, 'surround_sigma'),
    ({'surface_dist_a_m': 0.0}, 'dist_a_m'),
    ({'svm_model_path': '/nonexistent/model.json'}, 'svm_model_path'),
])
def test_make_config_refuses(change: dict[str, Any], word: str) -> None:
    with pytest.raises(ValueError, match=word):
        dn.make_discovery_config({**_defaults(), **change})


def test_missing_model_is_fine_without_r3(tmp_path: Path) -> None:
    bad = tmp_path / 'broken.json'
    bad.write_text('{"not": "a model"}')
    with pytest.raises(ValueError, match='cannot load'):
        dn.make_discovery_config({**_defaults(), 'svm_model_path': str(bad)})
    cfg = dn.make_discovery_config({**_defaults(), 'ranking': 'R1',
                                    'svm_model_path': '/nonexistent/model.json'})
    assert cfg.ranking == 'R1'


def test_fallback_intrinsics() -> None:
    want = Intrinsics(512.0, 512.0, 319.5, 239.5, 640, 480)
    assert dn.fallback_intrinsics(640, 480, 0.8) == want


def _toy() -> tuple[np.ndarray, list[Candidate]]:
    rng = np.random.default_rng(1)
    h, w = 96, 128
    img = np.full((h, w, 3), 110, np.uint8) + rng.integers(0, 10, (h, w, 3), np.uint8)
    depth = np.full((h, w), 1.5, np.float32)
    img[20:50, 15:45] = (30, 40, 210)
    depth[20:50, 15:45] = 1.0
    img[55:85, 70:115] = (200, 140, 20)
    depth[55:85, 70:115] = 1.1
    res = discover_objects(img, depth, (100.0, 100.0, 63.5, 47.5),
                           DiscoveryConfig(top_n=8, ranking='R1'))
    return img, res.candidates


def test_detections_labels_and_mask_atlas_round_trip() -> None:
    img, cands = _toy()
    assert len(cands) >= 2
    h, w = img.shape[:2]
    header = Header(frame_id='cam')
    header.stamp.sec, header.stamp.nanosec = 12, 345
    msg = dn.candidate_detections(header, cands)
    items = detections.items_of(msg)
    assert [it.id for it in items] == [str(c.rank) for c in cands]
    assert [it.class_id for it in items] == [c.source for c in cands]
    assert [it.score for it in items] == [c.score for c in cands]
    assert [it.box for it in items] == [c.bbox_xywh for c in cands]
    # label image: the best-ranked candidate covering a pixel, 0 elsewhere
    labels = dn.candidate_labels(cands, (h, w))
    assert labels.dtype == np.uint16
    covered = np.zeros((h, w), bool)
    for c in cands:
        visible = c.mask & ~covered
        assert (labels[visible] == c.rank).all()
        covered |= c.mask
    assert (labels[~covered] == label_images.NO_LABEL).all()
    # the atlas keeps every mask, overlaps included, and decodes exactly
    atlas = label_images.atlas_to_image(dn.candidate_atlas(cands), header)
    assert atlas.encoding == 'mono8' and atlas.height == sum(c.bbox_xywh[3] for c in cands)
    assert atlas.width == max(c.bbox_xywh[2] for c in cands)
    full = label_images.full_masks(msg, atlas, (h, w))
    for m, c in zip(full, cands, strict=True):
        np.testing.assert_array_equal(m, c.mask)  # lossless
    # no candidates: empty detections, an all-zero label image, a zero-height atlas
    e = dn.candidate_detections(header, [])
    a0 = label_images.atlas_to_image(dn.candidate_atlas([]), header)
    assert e.detections == [] and (a0.height, len(a0.data)) == (0, 0)
    assert label_images.decode_mask_atlas(e, a0) == []
    assert not dn.candidate_labels([], (h, w)).any()
    other = Header(frame_id='cam')
    other.stamp.sec = 13
    with pytest.raises(ValueError, match='different frames'):
        label_images.decode_mask_atlas(msg, label_images.atlas_to_image(
            dn.candidate_atlas(cands), other))


def test_overlay_draws_ranked_contours() -> None:
    img, cands = _toy()
    out = dn.draw_overlay(img, cands, max_candidates=3)
    assert out.shape == img.shape and out.dtype == np.uint8
    assert not np.array_equal(out, img)
    red = (out[..., 2] > 200) & (out[..., 1] < 60) & (out[..., 0] < 60)
    c1 = cands[0].mask
    ring = c1 ^ (np.pad(c1, 1)[2:, 1:-1] & np.pad(c1, 1)[:-2, 1:-1]
                 & np.pad(c1, 1)[1:-1, 2:] & np.pad(c1, 1)[1:-1, :-2])
    assert red[ring].mean() > 0.3  # rank 1 contour in red
    assert np.array_equal(dn.draw_overlay(img, cands, max_candidates=0), img)


# --------------------------------------------------------------------------- live node


class _Probe:
    """Test side: collectors for the node's outputs, its inputs and its /diagnostics."""

    def __init__(self, rt: RosTestContext) -> None:
        self.rt = rt
        self.main = {f'{NODE}/candidates': Detection2DArray, f'{NODE}/candidate_masks': Image,
                     f'{NODE}/labels': Image, f'{NODE}/saliency': Image}
        self.diag = harness.NodeDiagnostics(rt, NODE)
        self.tap: harness.InputTap | None = None

    def collect(self, bag: Path, style: str, with_overlay: bool, rate: float
                ) -> tuple[OutputCollector, int, dict[str, int]]:
        """Replay ``bag``: the outputs (still collecting), the frames sent, and the node's
        counters once every frame that reached it is accounted for. ``self.tap`` keeps the
        inputs the node received."""
        topics_ = dict(self.main)
        if with_overlay:
            topics_[f'{NODE}/debug/overlay'] = Image
        self.tap = harness.InputTap(self.rt, style)
        assert self.tap.wait_node_subscribed()
        col, n = harness.replay_into_node(self.rt, bag, topics_, topics.STYLE_TOPICS[style],
                                          rate=rate)
        # The last frame is never replaced in the node's mailbox: its outputs always come.
        last = max(ground_truth.read_ground_truth(bag).stamps)
        assert self.wait_frame(col, last, timeout=60.0)
        counters = self.diag.wait_accounted(n)
        assert self.tap.wait(n)
        self.rt.spin_until(lambda: False, timeout=0.3)
        return col, n, counters

    def wait_frame(self, col: OutputCollector, stamp: int,
                   timeout: float = 30.0) -> bool:
        """Wait for frame ``stamp`` on each of the main outputs."""
        return col.wait_for(lambda c: all(any(stamp_of(m) == stamp for m in c.messages(t))
                                          for t in self.main), timeout=timeout)

    def set_params(self, **values: Any) -> Any:
        return harness.set_parameters(self.rt, NODE, values)

    def get_params(self, *names: str) -> list[Any]:
        return harness.get_parameters(self.rt, NODE, list(names))


def _check_against_core(col: OutputCollector, tap: harness.InputTap, stamp: int,
                        intrinsics: tuple[float, float, float, float], cfg: DiscoveryConfig,
                        decoded: list[tuple[int, float, np.ndarray]]) -> list[Candidate]:
    """The node's frame ``stamp`` (``~/saliency``, ``~/candidates`` and their masks, decoded
    by :func:`_decode_frames`) equals :func:`discover_objects` on the same decoded input,
    run with the node's one BLAS thread (its ``blas_threads`` default): the SVM's sums then
    add in the same order, so the scores agree to the last bits."""
    import threadpoolctl

    with threadpoolctl.threadpool_limits(limits=1, user_api='blas'):
        res = discover_objects(tap.color_by_stamp()[stamp], tap.depth_by_stamp()[stamp],
                               intrinsics, cfg)
    sal = next(m for m in col.messages(f'{NODE}/saliency') if stamp_of(m) == stamp)
    np.testing.assert_array_equal(image_io.image_to_array(sal),
                                  np.rint(np.clip(res.saliency, 0.0, 1.0) * 255.0)
                                  .astype(np.uint8))
    dets = next(m for m in col.messages(f'{NODE}/candidates') if stamp_of(m) == stamp)
    items = detections.items_of(dets)
    cands = res.candidates
    assert [it.box for it in items] == [c.bbox_xywh for c in cands]
    assert [it.class_id for it in items] == [c.source for c in cands]
    np.testing.assert_allclose([it.score for it in items], [c.score for c in cands],
                               rtol=1e-12)
    assert [r for r, _, _ in decoded] == [c.rank for c in cands]
    for (_, _, mask), c in zip(decoded, cands, strict=True):
        np.testing.assert_array_equal(mask, c.mask)
    return cands


def _decode_frames(col: OutputCollector, frame_id: str, size: tuple[int, int]
                   ) -> dict[int, list[tuple[int, float, np.ndarray]]]:
    """Per stamp: headers copied, one message per topic, masks lossless and == detections,
    label image == the masks in rank order. Returns ``[(rank, score, mask), ...]``."""
    w, h = size
    names = ('candidates', 'candidate_masks', 'labels', 'saliency')
    per = {t: {stamp_of(m): m for m in col.messages(f'{NODE}/{t}')} for t in names}
    stamps = set(per['candidates'])
    assert stamps, 'no outputs'
    for t in per:
        assert set(per[t]) == stamps, t
        assert len(col.messages(f'{NODE}/{t}')) == len(stamps), t  # one per frame
    out = {}
    for s in sorted(stamps):
        dets, atlas, lab, sal = (per[t][s] for t in names)
        for m in (dets, atlas, lab, sal):
            assert m.header.frame_id == frame_id
        assert (sal.encoding, sal.width, sal.height) == ('mono8', w, h)
        assert (lab.encoding, lab.width, lab.height) == ('mono16', w, h)
        items = detections.items_of(dets)
        n = len(items)
        assert [it.id for it in items] == [str(r) for r in range(1, n + 1)]
        assert all(d.header == dets.header for d in dets.detections)
        assert (np.diff([it.score for it in items]) <= 0).all()
        assert {it.class_id for it in items} <= {'M1', 'M2', 'M3'}
        masks = label_images.full_masks(dets, atlas, (h, w))
        assert len(masks) == n
        if n:
            assert set(np.unique(image_io.image_to_array(atlas)).tolist()) <= {0, 255}
        labels = image_io.image_to_array(lab)
        covered = np.zeros((h, w), bool)
        for it, mask in zip(items, masks, strict=True):
            ys, xs = np.nonzero(mask)
            assert (xs.min(), ys.min(), xs.max() - xs.min() + 1, ys.max() - ys.min() + 1) == \
                it.box
            assert (labels[mask & ~covered] == int(it.id)).all()
            covered |= mask
        assert (labels[~covered] == 0).all()
        out[s] = [(int(it.id), it.score, m) for it, m in zip(items, masks, strict=True)]
    return out


def _stats_from_log(log: str) -> dict[str, int]:
    return harness.stats_from_log(log, 'discovery_node')


def _replay_rate(bag: Path) -> float:
    """Slower than the node on a loaded machine: ~0.45 s per small frame, ~1.3 s per
    committed (1024x768 / 1280x720) frame."""
    gt = ground_truth.read_ground_truth(bag)
    fps = 1e9 / np.median(np.diff(gt.stamps)) if len(gt.stamps) > 1 else 10.0
    period = 0.45 if gt.camera.width <= 640 else 1.3
    return float(1.0 / (fps * period))


#: Runtime updates of the bumblebee test, each observed on the last frame re-sent after it:
#: (parameters, what the DiscoveryConfig of the core becomes).
UPDATES: list[tuple[dict[str, Any], dict[str, Any]]] = [
    ({'ranking': 'R1', 'svm_model_path': '/nonexistent/svm.json', 'top_n': 7},
     {'ranking': 'R1', 'top_n': 7}),
    ({'fusion': 'pool', 'dedup_iou': 0.5}, {'fusion': 'pool', 'dedup_iou': 0.5}),
    ({'fusion': 'nms', 'nms_iou': 0.2}, {'fusion': 'nms', 'nms_iou': 0.2}),
    ({'fusion': 'lead', 'fusion_lead': 'M1'}, {'fusion': 'lead', 'fusion_lead': 'M1'}),
]


@dataclass
class _DeskRun:
    """What the discovery_node process of :func:`desk_run` published and answered: the desk
    bag replayed with paper defaults, invalid runtime updates, then each of :data:`UPDATES`
    observed on the last frame re-sent after it. ``out``: decoded candidates by stamp."""

    bag: Path
    cam: Any
    truth: dict[int, bags.BagFrame]
    intr: tuple[float, float, float, float]
    last: int
    col: OutputCollector
    tap: harness.InputTap
    n: int
    counters: dict[str, int]
    log: str
    out: dict[int, list[tuple[int, float, np.ndarray]]]
    bad_range: list[Any]
    bad_cfg: list[Any]
    bad_choice: list[Any]
    bad_model: list[Any]
    bad_pair: list[Any]
    after_bad: list[Any]
    updates: list[tuple[list[Any], list[Any], int]]

    @property
    def replayed(self) -> dict[int, list[tuple[int, float, np.ndarray]]]:
        return {s: v for s, v in self.out.items() if s in self.truth}


@pytest.fixture(scope='module')
def desk_run(ros_env, bag_dir) -> _DeskRun:
    """Run discovery_node over the desk bag once for the ``test_desk_*`` tests."""
    bag = bag_dir('bumblebee_desk')
    cam = ground_truth.read_ground_truth(bag).camera
    truth = {f.stamp_ns: f for f in bags.iter_frames(bag)}
    intr = (cam.fx, cam.fy, cam.cx, cam.cy)  # what the bag's CameraInfo says
    args = topics.camera_ros_args('bumblebee') + ['-r', f'__ns:={NS}', *FAST_DIAGNOSTICS]
    last = max(truth)
    with RosTestContext('disc_probe') as rt:
        probe = _Probe(rt)
        with NodeProcess('sdp_ros/discovery_node', args=args, namespace=NS,
                         graph_node=rt.node) as proc:
            col, n, counters = probe.collect(bag, 'bumblebee', with_overlay=False,
                                             rate=_replay_rate(bag))
            tap = probe.tap
            assert tap is not None
            bad_range = probe.set_params(top_n=0)
            bad_cfg = probe.set_params(overlap=0.0)
            bad_choice = probe.set_params(method='M9')
            bad_model = probe.set_params(svm_model_path='/nonexistent/svm.json')
            bad_pair = probe.set_params(vocus2_center_sigma=9.0)  # > surround 6
            after_bad = probe.get_params('top_n', 'overlap', 'method', 'svm_model_path',
                                         'vocus2_center_sigma')
            # each valid update, then the last frame again (later stamp): the output changes
            # as documented, and equals the core with the new configuration
            updates = []
            for k, (values, _) in enumerate(UPDATES, start=1):
                res = probe.set_params(**values)
                got = probe.get_params(*values)
                stamp = last + k * 1_000_000_000
                tap.resend(last, stamp)
                assert probe.wait_frame(col, stamp), (k, values)
                updates.append((res, got, stamp))
        log = proc.output()
        tap.destroy()  # keeps what it received
        out = _decode_frames(col, cam.frame_id, (cam.width, cam.height))
        col.destroy()  # keeps the messages
    return _DeskRun(bag, cam, truth, intr, last, col, tap, n, counters, log, out, bad_range,
                    bad_cfg, bad_choice, bad_model, bad_pair, after_bad, updates)


#: The ``test_desk_*`` tests share :func:`desk_run`.
_on_desk_run = harness.on_shared_run('discovery_node_desk_run', 150)


@_on_desk_run
def test_desk_every_frame_sent_is_processed_or_counted(desk_run: _DeskRun) -> None:
    r = desk_run
    replayed = r.replayed
    assert r.n == len(r.truth) and r.last in replayed
    # every frame that reached the node was processed or dropped as stale (probe.collect)
    assert r.counters['processed'] == len(replayed)
    stats = _stats_from_log(r.log)
    assert stats['processed'] == len(r.out) == len(replayed) + len(UPDATES)
    assert stats.get('overlay_published', 0) == 0
    assert stats.get('dropped_processing_error', 0) == 0
    assert stats.get('intrinsics_fallback', 0) == 0  # CameraInfo used


@_on_desk_run
def test_desk_candidate_lists_hold_at_most_top_n(desk_run: _DeskRun) -> None:
    replayed = desk_run.replayed
    assert all(len(c) <= dn.DEFAULT_TOP_N for c in replayed.values())
    assert any(len(c) >= 10 for c in replayed.values())


@_on_desk_run
def test_desk_gt_objects_among_the_top_10(desk_run: _DeskRun) -> None:
    # GT objects among the top 10 (box IoU > 0.5, as the paper)
    r = desk_run
    committed = (BAGS_DIR / 'bumblebee_desk') == r.bag
    replayed = r.replayed
    stamps = sorted(replayed)
    gts = [[r.truth[s].instance_mask == k for k in np.unique(r.truth[s].instance_mask)
            if k > 0] for s in stamps]
    recall10 = precision_recall_at([[m for _, _, m in r.out[s]] for s in stamps], gts,
                                   ks=(10,))[10][1]
    print(f'recall@10 {recall10:.3f} over {len(replayed)} of {len(r.truth)} frames')
    assert recall10 >= MIN_RECALL_AT_10['committed' if committed else 'small'], recall10


@_on_desk_run
def test_desk_invalid_parameter_updates_are_rejected_and_change_nothing(desk_run: _DeskRun
                                                                        ) -> None:
    r = desk_run
    for res, word in ((r.bad_range, 'top_n'), (r.bad_cfg, 'overlap'), (r.bad_choice, 'method'),
                      (r.bad_model, 'svm_model_path'), (r.bad_pair, 'sigma')):
        assert not res[0].successful and word in res[0].reason, (word, res[0].reason)
    assert r.after_bad == [dn.DEFAULT_TOP_N, 0.3, 'M4', '', 2.0]


@_on_desk_run
def test_desk_valid_updates_take_effect_and_outputs_equal_the_core(desk_run: _DeskRun) -> None:
    # content = the core on the same decoded input: the last replayed frame (defaults) and
    # each re-sent one (after its update). Valid updates accepted and observed: R1 + top_n 7
    # -> at most 7 candidates in another order than the defaults' R3; fusion 'pool' /
    # nms_iou 0.2 -> other lists than the update before them; fusion 'lead' keeps the lead
    # source's candidates before the other's (default M2, then fusion_lead M1)
    r = desk_run
    cfg = dn.make_discovery_config(_defaults())
    default_last = _check_against_core(r.col, r.tap, r.last, r.intr, cfg, r.out[r.last])
    per_update = []
    for (res, got, stamp), (values, cfg_change) in zip(r.updates, UPDATES, strict=True):
        cfg = replace(cfg, **cfg_change)
        assert all(x.successful for x in res), (values, [x.reason for x in res])
        assert got == list(values.values())
        per_update.append(_check_against_core(r.col, r.tap, stamp, r.intr, cfg, r.out[stamp]))
    r1, pool, nms, lead_m1 = per_update
    assert len(default_last) > 7 and len(r1) == 7

    def lead_first(cands: list[Candidate], lead: str) -> bool:
        src = [c.source for c in cands]
        return src[0] == lead and src == sorted(src, key=lambda s: s != lead)

    assert lead_first(default_last, 'M2') and lead_first(lead_m1, 'M1')
    assert [c.bbox_xywh for c in r1] != [c.bbox_xywh for c in default_last[:7]]
    assert [c.bbox_xywh for c in pool] != [c.bbox_xywh for c in r1]
    assert [c.bbox_xywh for c in nms] != [c.bbox_xywh for c in pool]
    assert [c.bbox_xywh for c in lead_m1] != [c.bbox_xywh for c in nms]


@pytest.mark.ros
@pytest.mark.timeout(110)
def test_discovery_node_on_zed_bag_overlay_update_fallback(ros_env, bag_dir) -> None:
    """ZED bag without CameraInfo (fallback intrinsics), overlay subscribed, runtime update."""
    bag = bag_dir('zed_corridor')
    cam = ground_truth.read_ground_truth(bag).camera
    truth = {f.stamp_ns for f in bags.iter_frames(bag)}
    # the camera's topics except its CameraInfo (the first matching remap rule wins)
    args = ['-r', 'color/camera_info:=/no_camera_info', '-r', f'__ns:={NS}', *FAST_DIAGNOSTICS]
    args += topics.camera_ros_args('zed')
    with RosTestContext('disc_probe_zed') as rt:
        probe = _Probe(rt)
        with NodeProcess('sdp_ros/discovery_node', args=args, namespace=NS,
                         graph_node=rt.node) as proc:
            good = probe.set_params(method='M1', top_n=5)
            col, n, counters = probe.collect(bag, 'zed', with_overlay=True,
                                             rate=_replay_rate(bag))
        log = proc.output()
        assert probe.tap is not None
        probe.tap.destroy()
        out = _decode_frames(col, cam.frame_id, (cam.width, cam.height))
        # content = the core with the update and the fallback intrinsics, on the same input
        cfg = dn.make_discovery_config({**_defaults(), 'method': 'M1', 'top_n': 5})
        intr = dn.fallback_intrinsics(cam.width, cam.height, _defaults()['fallback_focal_factor'])
        _check_against_core(col, probe.tap, max(truth), intr, cfg, out[max(truth)])
        dets_ = {stamp_of(m): detections.items_of(m)
                 for m in col.messages(f'{NODE}/candidates')}
        overlays = col.messages(f'{NODE}/debug/overlay')
    assert all(r.successful for r in good), [r.reason for r in good]
    assert set(out) <= truth and n == len(truth) and max(truth) in out
    # every frame that reached the node was processed or dropped as stale (probe.collect)
    assert counters['processed'] == len(out), log[-3000:]
    stats = _stats_from_log(log)
    assert stats['processed'] == len(out) == stats['overlay_published'] == len(overlays)
    assert stats['intrinsics_fallback'] == len(out)
    assert 'no CameraInfo' in log
    assert stats.get('dropped_processing_error', 0) == 0
    for items in dets_.values():  # the update took effect: <= 5 candidates, all from M1
        assert len(items) <= 5 and {it.class_id for it in items} <= {'M1'}
    assert any(items for items in dets_.values())
    for m in overlays:
        assert stamp_of(m) in out and m.header.frame_id == cam.frame_id
        assert m.encoding == 'bgr8' and (m.width, m.height) == (cam.width, cam.height)
        ov = image_io.image_to_bgr(m).astype(int)
        assert ((ov[..., 2] > 200) & (ov[..., 1] < 60) & (ov[..., 0] < 60)).any()


def test_labels_painted_at_working_resolution_equal_the_full_resolution_masks() -> None:
    """1280x720 is processed at 640x360: the label image painted from the working masks and
    up-sampled once is the image the up-sampled masks paint (pixel for pixel)."""
    h, w = 720, 1280
    img = np.full((h, w, 3), 90, np.uint8)
    depth = np.full((h, w), 1.6, np.float32)
    for (y0, y1, x0, x1, col, z) in ((100, 300, 150, 420, (200, 40, 30), 1.0),
                                     (250, 520, 600, 900, (30, 200, 60), 1.2),
                                     (400, 650, 300, 520, (20, 60, 210), 1.1)):
        img[y0:y1, x0:x1] = col
        depth[y0:y1, x0:x1] = z
    res = discover_objects(img, depth, (900.0, 900.0, 639.5, 359.5),
                           DiscoveryConfig(top_n=20, ranking='R1'))
    cands = res.candidates
    assert len(cands) >= 3 and all(c.work_mask is not None for c in cands)
    fast = dn.candidate_labels(cands, (h, w))
    slow = label_images.label_image([c.mask for c in cands], [c.rank for c in cands], (h, w))
    np.testing.assert_array_equal(fast, slow)
    assert len(np.unique(fast)) > 2


def test_blas_threads_limits_and_restores_the_blas_pools() -> None:
    import threadpoolctl

    def blas_threads() -> list[int]:
        return [p['num_threads'] for p in threadpoolctl.threadpool_info()
                if p['user_api'] == 'blas']

    before = blas_threads()
    if not before:
        pytest.skip('numpy has no BLAS thread pool threadpoolctl can see')
    try:
        dn.set_blas_threads(1)
        assert blas_threads() == [1] * len(before)
        dn.set_blas_threads(0)
        assert blas_threads() == before
    finally:
        dn.set_blas_threads(0)
