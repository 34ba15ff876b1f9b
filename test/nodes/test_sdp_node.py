"""sdp_node: parameters, pure helpers, and live node processes fed by replayed bags."""
from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass, fields, replace
from pathlib import Path
import time
from typing import Any

import numpy as np
import pytest
from sensor_msgs.msg import CameraInfo, Image
from std_msgs.msg import Header
from support.harness import (
    FAST_DIAGNOSTICS,
    InputTap,
    NodeDiagnostics,
    get_parameters,
    on_shared_run,
    set_parameters,
    stamp_of,
    stats_from_log,
)
from vision_msgs.msg import Detection2DArray

from sdp_ros.algorithms.camera import Intrinsics
from sdp_ros.algorithms.sdp import rois_to_mask, run_sdp, salient_depth_partitioning
from sdp_ros.algorithms.sdp_config import SdpConfig
from sdp_ros.data import bag_gen, bags, ground_truth
from sdp_ros.messages import camera_info, detections, image_io, topics
from sdp_ros.nodes import sdp_node as sn
from sdp_ros.nodes.rgbd_base import COMMON_PARAMS
from sdp_ros.tools.node_process import NodeProcess
from sdp_ros.tools.replay import replay_bag
from sdp_ros.tools.ros_context import OutputCollector, RosTestContext

REPO = Path(__file__).resolve().parents[2]
NS = '/x'
NODE = f'{NS}/sdp_node'
OUTPUTS = {'rois': Detection2DArray, 'crops/image': Image, 'crops/camera_info': CameraInfo,
           'crops/depth': Image, 'roi_mask': Image}

# GT people the downstream detector must find: close, mostly visible, >= HOG's 128 px.
PERSON_MAX_DISTANCE_M = 13.0
PERSON_MIN_VISIBLE = 0.6
PERSON_MIN_HEIGHT_PX = 128
# Measured with the paper's defaults (margin_px = 0) on the 1280x720 ZED-style bags (first 6
# frames = the bags generated when bags/ is empty; the 16-frame committed bags in brackets):
#   outdoor:  share fully inside one ROI 12/12 (37/37), min area share 1.0 (1.0);
#   corridor: fully inside 1/12 (6/29): arms against a nearby wall/door and the feet at the
#             floor contact have no depth edge, so tight ROIs cut 5-30 % off; but every
#             person overlaps one ROI with >= 0.68 of its box (mean ~0.84 / 0.86).
MIN_FULLY_INSIDE_OUTDOOR = 0.9
MIN_MEAN_AREA_INSIDE_CORRIDOR = 0.75
MIN_AREA_INSIDE_ANY = 0.5
ZED_TEST_FRAMES = 6
# Replay runs at camera rate (rate = 1.0). On a loaded machine the node may drop stale frames
# (newest-wins mailbox, by design), so how many frames come out depends on the load; what does
# not is the accounting: every frame sent is paired, then processed or dropped as stale, and
# the last frame of a replay (never replaced) is always processed. Every frame that comes out
# must be complete. ACCOUNTING_TIMEOUT_S bounds the wait for the node's /diagnostics to show it.
ACCOUNTING_TIMEOUT_S = 15.0


# --------------------------------------------------------------------------- pure parts


def test_param_specs_equal_sdpconfig() -> None:
    specs = {s.name: s for s in (*COMMON_PARAMS, *sn.PARAMS)}
    d = SdpConfig()
    for f in fields(SdpConfig):
        spec = specs[f.name]  # every SdpConfig field is a parameter
        assert spec.check(spec.default) is None and spec.description, f.name
        want = 0 if f.name == 'gamma' else getattr(d, f.name)  # gamma None <-> 0 (auto)
        assert spec.default == want and type(spec.default) is type(want), f.name
    assert sn.make_sdp_config({s.name: s.default for s in sn.PARAMS}) == d
    assert specs['publish_depth_crops'].default is False


def test_make_config_maps_gamma_and_rejects_bad_combinations() -> None:
    values = {s.name: s.default for s in sn.PARAMS}
    assert sn.make_sdp_config(values).gamma is None
    assert sn.make_sdp_config({**values, 'gamma': 3}).gamma == 3
    assert sn.make_sdp_config({**values, 'max_depth_m': 20}).max_depth_m == 20.0
    with pytest.raises(ValueError, match='max_depth_m'):
        sn.make_sdp_config({**values, 'min_depth_m': 25.0})
    with pytest.raises(ValueError, match='rho'):
        sn.make_sdp_config({**values, 'rho': 25})
    specs = {s.name: s for s in sn.PARAMS}
    assert 'rho' in specs['rho'].check(-1)
    assert 'edge_mode' in specs['edge_mode'].check('sobel')
    assert specs['edge_threshold_m'].check(0.0) is not None


def test_roi_detections_round_trip_including_none() -> None:
    rois = [(0, 10, 64, 128), (101, 0, 201, 301)]
    header = Header(frame_id='f')
    header.stamp.sec = 5
    msg = sn.roi_detections(header, rois)
    assert msg.header.frame_id == 'f' and msg.header.stamp.sec == 5
    assert [d.id for d in msg.detections] == ['0', '1']
    d = msg.detections[1]
    assert d.header == msg.header
    assert (d.bbox.center.position.x, d.bbox.center.position.y) == (201.5, 150.5)
    assert (d.bbox.size_x, d.bbox.size_y, d.bbox.center.theta) == (201.0, 301.0, 0.0)
    assert [(r.hypothesis.class_id, r.hypothesis.score) for r in d.results] == [('roi', 1.0)]
    assert sn.detection_rois(msg) == rois
    assert [it.box for it in detections.items_of(msg)] == rois
    empty = sn.roi_detections(header, [])
    assert empty.detections == [] and sn.detection_rois(empty) == []


def test_overlay_draws_rois_and_tinted_edges() -> None:
    depth = np.full((240, 320), 6.0, np.float32)
    depth[43:223, 103:188] = 2.0  # a 85 x 180 px box in front of a wall
    img = np.full((240, 320, 3), 100, np.uint8)
    dbg = run_sdp(depth, SdpConfig())
    assert len(dbg.rois) == 1 and dbg.filtered.any()
    out = sn.draw_overlay(img, dbg)
    assert out.shape == img.shape and (img == 100).all()  # input untouched
    x, y, w, h = dbg.rois[0]
    green = (out == (0, 255, 0)).all(axis=2)
    assert green[y + h // 2, x - 1:x + 3].any()  # ROI border
    assert green[y + 3:y + h - 3, x + 3:x + w - 3].sum() < 0.05 * w * h  # not filled
    redish = (out[..., 2] > 150) & (out[..., 1] < 80)
    assert redish.any()
    plain = sn.draw_overlay(img, dbg, edges=False)
    assert not ((plain[..., 2] > 150) & (plain[..., 1] < 80)).any()


# --------------------------------------------------------------------------- live node


@pytest.fixture(scope='module')
def zed720(tmp_path_factory: pytest.TempPathFactory) -> Any:
    """ZED bag at the paper's 1280x720: the committed one, else its first frames generated.

    The generated small fallback of ``bag_dir`` is 320x180, where no person is 128 px high.
    """
    root = tmp_path_factory.mktemp('zed720')

    def get(bag_dir: Any, name: str) -> Path:
        bag = bag_dir(name)
        if ground_truth.read_ground_truth(bag).camera.width >= 1280:
            return bag
        return bag_gen.make_zed_bag(root / name, name.split('_', 1)[1],
                                    n_frames=ZED_TEST_FRAMES, progress=False)
    return get


class _Probe:
    """Test-side ROS context: collectors for the node's outputs + its input depth, services."""

    def __init__(self, rt: RosTestContext, style: str) -> None:
        self.rt = rt
        self.style = style
        self.in_topics = topics.STYLE_TOPICS[style]
        self.diag = NodeDiagnostics(rt, NODE)
        self.tap: InputTap | None = None

    def new_process(self) -> None:
        """Forget the diagnostics of a previous node process (same node name)."""
        self.diag.new_process()

    def accounting(self, sent: int) -> dict[str, int]:
        """The node's counters once it has handled the ``sent`` frames (in this process):
        every frame that reached it processed or dropped as stale
        (:func:`support.harness.accounting_problems`)."""
        return self.diag.wait_accounted(sent, timeout=ACCOUNTING_TIMEOUT_S)

    def collect(self, bag: Path, with_overlay: bool, last_stamp: int
                ) -> tuple[OutputCollector, dict[int, np.ndarray], int]:
        """Replay ``bag`` (whose last frame is stamped ``last_stamp``); the node's outputs and
        the input depth decoded like the node does."""
        outs = {f'{NODE}/{t}': cls for t, cls in OUTPUTS.items()}
        if with_overlay:
            outs[f'{NODE}/debug/overlay'] = Image
        node = self.rt.node
        col = OutputCollector(node, outs, spin=self.rt.spin_once)
        if self.tap is not None:
            self.tap.destroy()
        tap = InputTap(self.rt, self.style)
        assert tap.wait_node_subscribed()
        assert col.wait_for_publishers(timeout=10.0, executor=self.rt.executor)
        # The camera's CameraInfo before its first frame, as a live camera keeps publishing
        # it: the replay sends each frame's CameraInfo on its own topic, and on a loaded
        # machine the first one can arrive after the first pair was processed (crops without
        # intrinsics; the node uses the newest CameraInfo it has).
        first = next(bags.iter_frames(bag))
        cam = first.intrinsics
        intr = Intrinsics(cam.fx, cam.fy, cam.cx, cam.cy, cam.width, cam.height,
                          cam.frame_id)
        header = Header(frame_id=cam.frame_id)
        header.stamp.sec, header.stamp.nanosec = divmod(first.stamp_ns, 1_000_000_000)
        info_pub = node.create_publisher(CameraInfo, self.in_topics['color/camera_info'], 5)
        assert self.rt.spin_until(lambda: info_pub.get_subscription_count() >= 1, 10.0)
        time.sleep(0.5)  # let the node's graph see the (new) subscriptions
        info_pub.publish(camera_info.crop_camera_info(intr, header, 0, 0, cam.width, cam.height,
                                                      cam.width, cam.height))
        self.rt.spin_until(lambda: False, timeout=0.2)
        node.destroy_publisher(info_pub)
        stats = replay_bag(node, bag, rate=1.0, topics=list(self.in_topics.values()))
        assert stats.subscribers_ready
        n = stats.published[tap.color_topic]
        # The last frame sent is always processed (nothing newer replaces it in the mailbox):
        # wait for its outputs; earlier frames were processed (or dropped) before it.
        want = [f'{NODE}/rois', f'{NODE}/roi_mask'] + (
            [f'{NODE}/debug/overlay'] if with_overlay else [])
        col.wait_for(lambda c: all(any(stamp_of(m) == last_stamp for m in c.messages(t))
                                   for t in want), timeout=20.0)
        tap.wait(n)
        depth = tap.depth_by_stamp()
        self.tap = tap  # still listening: resend() needs it
        self.rt.spin_until(lambda: False, timeout=0.3)  # stragglers on the crop topics
        col.destroy()  # keeps the messages; a later run's outputs are not mixed in
        return col, depth, n

    def resend(self, stamp: int, new_stamp: int) -> None:
        """Send the received frame ``stamp`` of the last replay again as ``new_stamp``."""
        assert self.tap is not None
        self.tap.resend(stamp, new_stamp)

    def publish(self, bgr: np.ndarray, depth_m: np.ndarray, stamp: int, frame_id: str) -> None:
        """Send one frame of arrays (zed style: bgr8 + 32FC1) to the node."""
        assert self.tap is not None
        sec, nsec = divmod(stamp, 1_000_000_000)
        header = Header(frame_id=frame_id)
        header.stamp.sec, header.stamp.nanosec = sec, nsec
        self.tap.publish(image_io.bgr_to_image(bgr, header),
                         image_io.float32_to_image(depth_m, header))

    def set_params(self, **values: Any) -> Any:
        return set_parameters(self.rt, NODE, values)

    def get_params(self, *names: str) -> list[Any]:
        return get_parameters(self.rt, NODE, list(names))


def _nested_frame() -> tuple[np.ndarray, np.ndarray]:
    """256x192: two boxes side by side above one wide box spanning both (an XY cut needs a
    row sweep, then a column sweep of the top part)."""
    depth = np.full((192, 256), 8.0, np.float32)
    depth[10:80, 20:90] = 2.0
    depth[10:80, 130:200] = 2.5
    depth[110:180, 20:200] = 3.0
    return np.full((192, 256, 3), 90, np.uint8), depth


_NESTED_BGR, _NESTED_DEPTH = _nested_frame()


def _extent_frame() -> tuple[np.ndarray, np.ndarray]:
    """640x480: a person at 3.8 m by a wall at 4 m (sides: weak edges only) holding a box
    at 2 m 24 px inside their sides."""
    depth = np.full((480, 640), 4.0, np.float32)
    depth[40:460, 200:408] = 3.8
    depth[120:360, 224:384] = 2.0
    return np.full((480, 640, 3), 90, np.uint8), depth


_EXTENT_BGR, _EXTENT_DEPTH = _extent_frame()
#: (margin_px_per_m, side_search_px) set at runtime, each followed by the extent frame.
_EXTENT_VALUES = ((0.0, 0), (0.0, 64), (3.0, 0))


def _grouped(col: OutputCollector, topic: str) -> dict[int, list[Any]]:
    out: dict[int, list[Any]] = defaultdict(list)
    for m in col.messages(f'{NODE}/{topic}'):
        out[stamp_of(m)].append(m)
    return out


def _check_outputs(col: OutputCollector, truth: dict[int, bags.BagFrame],
                   depth: dict[int, np.ndarray], cfg: SdpConfig, depth_crops: bool
                   ) -> dict[int, list[tuple[int, int, int, int]]]:
    """Every contract rule, per frame; returns the ROIs by stamp."""
    rois_msgs = {stamp_of(m): m for m in col.messages(f'{NODE}/rois')}
    crops, infos = _grouped(col, 'crops/image'), _grouped(col, 'crops/camera_info')
    dcrops = _grouped(col, 'crops/depth')
    masks = {stamp_of(m): m for m in col.messages(f'{NODE}/roi_mask')}
    assert rois_msgs and set(rois_msgs) <= set(truth)
    assert set(masks) == set(rois_msgs)
    assert set(crops) <= set(rois_msgs) and set(infos) <= set(rois_msgs)
    if not depth_crops:
        assert not dcrops
    out = {}
    for s, msg in rois_msgs.items():
        frame = truth[s]
        cam = frame.intrinsics
        H, W = frame.color_bgr.shape[:2]
        assert msg.header.frame_id == cam.frame_id
        n = len(msg.detections)
        assert [d.id for d in msg.detections] == [str(k) for k in range(n)]
        assert all(d.header == msg.header and d.results[0].hypothesis.class_id == 'roi'
                   for d in msg.detections)
        rois = sn.detection_rois(msg)
        # the completeness rule: N crops with this stamp whose CameraInfo roi == the boxes
        imgs, cis = crops.get(s, []), infos.get(s, [])
        assert len(imgs) == n and len(cis) == n, (s, n, len(imgs), len(cis))
        for k, (x, y, w, h) in enumerate(rois):
            assert 0 <= x and 0 <= y and x + w <= W and y + h <= H
            assert w >= cfg.min_width_px and h >= cfg.min_height_px
            img, ci = imgs[k], cis[k]
            assert img.header.frame_id == ci.header.frame_id == cam.frame_id
            assert img.encoding == 'bgr8' and (img.width, img.height) == (w, h)
            np.testing.assert_array_equal(image_io.image_to_bgr(img),
                                          frame.color_bgr[y:y + h, x:x + w])
            assert (ci.roi.x_offset, ci.roi.y_offset, ci.roi.width, ci.roi.height) == \
                (x, y, w, h)
            assert ci.roi.do_rectify == ((w, h) != (W, H))
            assert (ci.width, ci.height) == (W, H)
            np.testing.assert_allclose(ci.k, [cam.fx, 0, cam.cx, 0, cam.fy, cam.cy, 0, 0, 1])
            if depth_crops:
                got = image_io.image_to_depth_m(dcrops[s][k])
                want = depth[s][y:y + h, x:x + w]
                np.testing.assert_array_equal(got, want)  # NaN == NaN here
        if depth_crops:
            assert len(dcrops.get(s, [])) == n
        for a in range(n):  # pairwise disjoint
            for b in range(a + 1, n):
                xa, ya, wa, ha = rois[a]
                xb, yb, wb, hb = rois[b]
                assert min(xa + wa, xb + wb) <= max(xa, xb) or \
                    min(ya + ha, yb + hb) <= max(ya, yb), (rois[a], rois[b])
        mask = image_io.image_to_array(masks[s])
        assert masks[s].encoding == 'mono8' and mask.shape == (H, W)
        np.testing.assert_array_equal(mask, rois_to_mask(rois, (H, W)))
        # determinism across the ROS boundary: the core on the same decoded depth
        assert rois == salient_depth_partitioning(depth[s], cfg)
        out[s] = rois
    return out


def _area_inside(box: tuple[int, int, int, int], rois: list[tuple[int, int, int, int]]
                 ) -> float:
    """Largest share of ``box``'s area inside a single ROI (1.0 = fully inside one)."""
    x, y, w, h = box
    best = 0.0
    for rx, ry, rw, rh in rois:
        ix = max(0, min(x + w, rx + rw) - max(x, rx))
        iy = max(0, min(y + h, ry + rh) - max(y, ry))
        best = max(best, ix * iy / float(w * h))
    return best


def _people_shares(truth: dict[int, bags.BagFrame],
                   rois: dict[int, list[tuple[int, int, int, int]]]) -> list[float]:
    shares = []
    for s, r in rois.items():
        for o in truth[s].objects:
            if (o.category == 'person' and o.distance_m <= PERSON_MAX_DISTANCE_M
                    and o.visible_fraction >= PERSON_MIN_VISIBLE
                    and o.bbox_xywh[3] >= PERSON_MIN_HEIGHT_PX):
                shares.append(_area_inside(o.bbox_xywh, r))
    return shares


def _stats_from_log(log: str) -> dict[str, int]:
    return stats_from_log(log, 'sdp_node')


@dataclass
class _ZedRun:
    """What the two sdp_node processes of :func:`zed_run` published and answered.

    Process A: paper defaults on the corridor bag without an overlay subscriber; invalid and
    valid runtime updates (``rho = 24``, depth crops on); the outdoor bag with the overlay
    subscribed; ``eq1_shifted_grid`` off on a re-sent frame; ``recursive_split`` on and off on a
    nested frame. Process B: paper defaults on the outdoor bag, overlay subscribed. ``rois_*``:
    the ROIs of every ``rois`` message by stamp (checked in
    :func:`test_zed_outputs_follow_the_contract`).
    """

    truth_c: dict[int, bags.BagFrame]
    truth_o: dict[int, bags.BagFrame]
    n_a1: int
    n_a2: int
    n_b: int
    col_a1: OutputCollector
    col_a2: OutputCollector
    col_b: OutputCollector
    depth_a1: dict[int, np.ndarray]
    depth_a2: dict[int, np.ndarray]
    depth_b: dict[int, np.ndarray]
    bad_cfg: list[Any]
    bad_rho_cfg: list[Any]
    bad_rho_range: list[Any]
    bad_choice: list[Any]
    after_bad: list[Any]
    good: list[Any]
    after_good: list[Any]
    shifted_off: list[Any]
    rois_resent: list[tuple[int, int, int, int]]
    nested: list[list[tuple[int, int, int, int]]]
    extent: list[list[tuple[int, int, int, int]]]
    log_a: str
    log_b: str

    def rois(self, col: OutputCollector) -> dict[int, list[tuple[int, int, int, int]]]:
        return {stamp_of(m): sn.detection_rois(m) for m in col.messages(f'{NODE}/rois')}

    @property
    def rois_a1(self) -> dict[int, list[tuple[int, int, int, int]]]:
        return self.rois(self.col_a1)

    @property
    def rois_a2(self) -> dict[int, list[tuple[int, int, int, int]]]:
        return self.rois(self.col_a2)

    @property
    def rois_b(self) -> dict[int, list[tuple[int, int, int, int]]]:
        return self.rois(self.col_b)

    @property
    def overlays_a2(self) -> list[Any]:
        return self.col_a2.messages(f'{NODE}/debug/overlay')

    @property
    def overlays_b(self) -> list[Any]:
        return self.col_b.messages(f'{NODE}/debug/overlay')

    @property
    def stats_a(self) -> dict[str, int]:
        return _stats_from_log(self.log_a)

    @property
    def stats_b(self) -> dict[str, int]:
        return _stats_from_log(self.log_b)


@pytest.fixture(scope='module')
def zed_run(ros_env, bag_dir, zed720) -> _ZedRun:
    """Run sdp_node over both ZED bags once for the ``test_zed_*`` tests (see :class:`_ZedRun`)."""
    corridor, outdoor = zed720(bag_dir, 'zed_corridor'), zed720(bag_dir, 'zed_outdoor')
    truth_c = {f.stamp_ns: f for f in bags.iter_frames(corridor)}
    truth_o = {f.stamp_ns: f for f in bags.iter_frames(outdoor)}
    assert max(truth_c) < min(truth_o)  # outdoor is 'later': one node can take both
    args = topics.camera_ros_args('zed') + ['-r', f'__ns:={NS}', *FAST_DIAGNOSTICS]
    with RosTestContext('sdp_probe_zed') as rt:
        probe = _Probe(rt, 'zed')
        # A) paper defaults, corridor, nobody subscribes to the overlay; then a runtime
        #    update (rho = 24, depth crops on) and the outdoor bag with the overlay subscribed
        with NodeProcess('sdp_ros/sdp_node', args=args, namespace=NS,
                         graph_node=rt.node) as proc_a:
            col_a1, depth_a1, n_a1 = probe.collect(corridor, with_overlay=False,
                                                 last_stamp=max(truth_c))
            probe.accounting(n_a1)
            bad_cfg = probe.set_params(min_depth_m=25.0)  # >= max_depth_m
            bad_rho_cfg = probe.set_params(rho=25)  # >= patch_size^2
            bad_rho_range = probe.set_params(rho=-1)
            bad_choice = probe.set_params(nan_policy='zero')
            after_bad = probe.get_params('min_depth_m', 'rho', 'nan_policy')
            good = probe.set_params(rho=24, publish_depth_crops=True)
            after_good = probe.get_params('rho', 'publish_depth_crops')
            col_a2, depth_a2, n_a2 = probe.collect(outdoor, with_overlay=True,
                                                 last_stamp=max(truth_o))
            probe.accounting(n_a1 + n_a2)
            # eq1_shifted_grid off, then the last outdoor frame again (later stamp): the ROIs
            # are the core's with it off (on that frame 2 ROIs instead of 3 with rho = 24)
            shifted_off = probe.set_params(eq1_shifted_grid=False)
            col_r = OutputCollector(rt.node, {f'{NODE}/rois': Detection2DArray},
                                    spin=rt.spin_once)
            assert col_r.wait_for_publishers(timeout=10.0, executor=rt.executor)
            resent = max(truth_o) + 1_000_000_000
            probe.resend(max(truth_o), resent)
            assert col_r.wait_for(lambda c: any(stamp_of(m) == resent for m in
                                                c.messages(f'{NODE}/rois')), timeout=20.0)
            rois_resent = sn.detection_rois(col_r.messages(f'{NODE}/rois')[-1])
            # recursive_split: on a frame where one column + one row sweep leave two boxes
            # side by side in one part (3 ROIs recursive, 2 with one pass; defaults but small
            # minimum sizes, so that the 256x192 boxes count)
            assert all(r.successful for r in probe.set_params(
                rho=5, min_height_px=16, min_width_px=16, eq1_shifted_grid=True))
            def rois_of(bgr: np.ndarray, depth: np.ndarray, k: int
                        ) -> list[tuple[int, int, int, int]]:
                # publish a frame k s after the last outdoor one, wait for its ROIs
                stamp = max(truth_o) + k * 1_000_000_000
                probe.publish(bgr, depth, stamp, truth_o[max(truth_o)].intrinsics.frame_id)
                assert col_r.wait_for(lambda c: any(
                    stamp_of(m) == stamp for m in c.messages(f'{NODE}/rois')), timeout=20.0)
                return sn.detection_rois(col_r.messages(f'{NODE}/rois')[-1])

            nested = []
            for k, recursive in enumerate((True, False), start=2):
                assert probe.set_params(recursive_split=recursive)[0].successful
                nested.append(rois_of(_NESTED_BGR, _NESTED_DEPTH, k))
            # margin_px_per_m and side_search_px at runtime, on the extent frame (defaults else)
            assert all(r.successful for r in probe.set_params(
                min_height_px=128, min_width_px=64, recursive_split=True))
            extent = []
            for k, (per_m, side) in enumerate(_EXTENT_VALUES, start=4):
                assert all(r.successful for r in probe.set_params(
                    margin_px_per_m=per_m, side_search_px=side))
                extent.append(rois_of(_EXTENT_BGR, _EXTENT_DEPTH, k))
            probe.accounting(n_a1 + n_a2 + 3 + len(_EXTENT_VALUES))
            col_r.destroy()
        log_a = proc_a.output()
        # B) paper defaults, outdoor, overlay subscribed
        probe.new_process()
        with NodeProcess('sdp_ros/sdp_node', args=args, namespace=NS,
                         graph_node=rt.node) as proc_b:
            col_b, depth_b, n_b = probe.collect(outdoor, with_overlay=True,
                                                 last_stamp=max(truth_o))
            probe.accounting(n_b)
        log_b = proc_b.output()
    return _ZedRun(truth_c, truth_o, n_a1, n_a2, n_b, col_a1, col_a2, col_b, depth_a1,
                   depth_a2, depth_b, bad_cfg, bad_rho_cfg, bad_rho_range, bad_choice,
                   after_bad, good, after_good, shifted_off, rois_resent, nested, extent, log_a,
                   log_b)


#: The ``test_zed_*`` tests share :func:`zed_run` (about 150 s).
_on_zed_run = on_shared_run('sdp_node_zed_run', 150)


@_on_zed_run
def test_zed_outputs_follow_the_contract(zed_run: _ZedRun) -> None:
    r = zed_run
    default, rho24 = SdpConfig(), SdpConfig(rho=24)
    assert _check_outputs(r.col_a1, r.truth_c, r.depth_a1, default,
                          depth_crops=False) == r.rois_a1
    assert _check_outputs(r.col_a2, r.truth_o, r.depth_a2, rho24, depth_crops=True) == r.rois_a2
    assert _check_outputs(r.col_b, r.truth_o, r.depth_b, default, depth_crops=False) == r.rois_b


@_on_zed_run
def test_zed_every_frame_sent_is_processed_or_counted(zed_run: _ZedRun) -> None:
    # At camera rate (15 Hz) the frames come out (all of them unless the machine is loaded:
    # the node then drops stale frames, counted, never a partial frame; probe.accounting
    # checked that every frame was processed or dropped as stale). The last frame of each
    # replay is never replaced, so it is always processed.
    r = zed_run
    stats_a, stats_b = r.stats_a, r.stats_b
    rois_a1, rois_a2, rois_b = r.rois_a1, r.rois_a2, r.rois_b
    assert r.n_a1 == len(r.truth_c) and r.n_a2 == r.n_b == len(r.truth_o)
    assert max(r.truth_c) in rois_a1 and max(r.truth_o) in rois_a2 and max(r.truth_o) in rois_b
    assert stats_a['processed'] == len(rois_a1) + len(rois_a2) + 3 + len(_EXTENT_VALUES)
    assert stats_b['processed'] == len(rois_b)
    assert sum(len(x) for x in rois_b.values()) >= len(rois_b)  # SDP found something
    for stats in (stats_a, stats_b):
        assert stats.get('dropped_processing_error', 0) == 0


@_on_zed_run
def test_zed_invalid_parameter_updates_are_rejected_and_change_nothing(zed_run: _ZedRun
                                                                       ) -> None:
    r = zed_run
    for res, word in ((r.bad_cfg, 'max_depth_m'), (r.bad_rho_cfg, 'rho'),
                      (r.bad_rho_range, 'rho'), (r.bad_choice, 'nan_policy')):
        assert not res[0].successful and word in res[0].reason, (word, res[0].reason)
    assert r.after_bad == [0.3, 5, 'hybrid']


@_on_zed_run
def test_zed_valid_parameter_update_takes_effect_on_the_next_frames(zed_run: _ZedRun) -> None:
    # The valid update takes effect on the next frames (every A2 frame equals the core with
    # rho = 24, in test_zed_outputs_follow_the_contract): rho = 24 keeps only patches with
    # 25/25 edge pixels -> fewer ROIs than the defaults give on the same decoded depth
    # (computed here, so no frame has to survive two lossy runs).
    r = zed_run
    assert all(x.successful for x in r.good), [x.reason for x in r.good]
    assert r.after_good == [24, True]
    rois_a2 = r.rois_a2
    default = SdpConfig()
    default_a2 = {s: salient_depth_partitioning(r.depth_a2[s], default) for s in rois_a2}

    def area(rs: list[tuple[int, int, int, int]]) -> int:
        return sum(w * h for _, _, w, h in rs)
    assert sum(area(x) for x in rois_a2.values()) < 0.5 * sum(area(x) for x in
                                                              default_a2.values())
    assert all(len(rois_a2[s]) <= len(default_a2[s]) or area(rois_a2[s]) < area(default_a2[s])
               for s in rois_a2)


@_on_zed_run
def test_zed_eq1_shifted_grid_switched_off_at_runtime(zed_run: _ZedRun) -> None:
    r = zed_run
    last = max(r.truth_o)
    assert r.shifted_off[0].successful
    want = salient_depth_partitioning(r.depth_a2[last], SdpConfig(rho=24, eq1_shifted_grid=False))
    assert r.rois_resent == want != r.rois_a2[last]


@_on_zed_run
def test_zed_recursive_split_switched_at_runtime(zed_run: _ZedRun) -> None:
    small = SdpConfig(min_height_px=16, min_width_px=16)
    assert zed_run.nested == [
        salient_depth_partitioning(_NESTED_DEPTH, replace(small, recursive_split=rec))
        for rec in (True, False)]
    assert [len(x) for x in zed_run.nested] == [3, 2]


@_on_zed_run
def test_zed_margin_px_per_m_and_side_search_px_switched_at_runtime(zed_run: _ZedRun) -> None:
    want = [salient_depth_partitioning(_EXTENT_DEPTH, SdpConfig(margin_px_per_m=k,
                                                                 side_search_px=s))
            for k, s in _EXTENT_VALUES]
    assert zed_run.extent == want
    (off,), (side,), (grown,) = want
    assert side[0] <= 200 < off[0] and side[0] + side[2] >= 408 > off[0] + off[2]
    assert grown[0] < off[0] and grown[2] > off[2]


@_on_zed_run
def test_zed_overlay_built_only_while_subscribed(zed_run: _ZedRun) -> None:
    # A: only for the second bag; B: for every frame.
    r = zed_run
    rois_a2, rois_b = r.rois_a2, r.rois_b
    assert (len(rois_a2) <= r.stats_a['overlay_published']
            <= len(rois_a2) + 3 + len(_EXTENT_VALUES))
    assert len(rois_a2) == len(r.overlays_a2)
    assert r.stats_b['overlay_published'] == len(rois_b) == len(r.overlays_b)


@_on_zed_run
def test_zed_overlay_draws_the_rois_and_edges_on_the_colour_frame(zed_run: _ZedRun) -> None:
    r = zed_run
    rois_b = r.rois_b
    for m in r.overlays_b:
        s = stamp_of(m)
        assert s in r.truth_o and m.header.frame_id == r.truth_o[s].intrinsics.frame_id
        ov = image_io.image_to_bgr(m)
        assert m.encoding == 'bgr8' and ov.shape == r.truth_o[s].color_bgr.shape
        green = (ov == (0, 255, 0)).all(axis=2)
        tinted = (ov[..., 2] >= 191) & (ov[..., 1] <= 64) & (ov[..., 0] <= 64)  # edges
        for x, y, _w, h in rois_b[s]:
            # left ROI border: green box, or the edge tint drawn over it
            assert (green | tinted)[y:y + h, x:x + 2].mean() > 0.9
        assert green.any() and tinted.any()


@_on_zed_run
def test_zed_people_inside_the_rois(zed_run: _ZedRun) -> None:
    # GT people inside the ROIs (paper defaults; thresholds measured, see the constants).
    r = zed_run
    rois_a1, rois_a2, rois_b = r.rois_a1, r.rois_a2, r.rois_b
    shares_o = _people_shares(r.truth_o, rois_b)
    shares_c = _people_shares(r.truth_c, rois_a1)
    assert len(shares_o) >= len(rois_b) and len(shares_c) >= len(rois_a1)
    print(f'sdp_node zed: frames out {len(rois_a1)}/{r.n_a1} corridor, {len(rois_a2)}/{r.n_a2} '
          f'outdoor rho=24, {len(rois_b)}/{r.n_b} outdoor; people fully inside: outdoor '
          f'{sum(v >= 1.0 for v in shares_o)}/{len(shares_o)}, corridor '
          f'{sum(v >= 1.0 for v in shares_c)}/{len(shares_c)} (mean area share '
          f'{np.mean(shares_c):.3f}, min {min(shares_o + shares_c):.3f})')
    assert np.mean(np.asarray(shares_o) >= 1.0) >= MIN_FULLY_INSIDE_OUTDOOR, shares_o
    assert np.mean(shares_c) >= MIN_MEAN_AREA_INSIDE_CORRIDOR, shares_c
    assert min(shares_o + shares_c) >= MIN_AREA_INSIDE_ANY, (shares_o, shares_c)


@pytest.mark.ros
@pytest.mark.timeout(90)
def test_sdp_node_on_bumblebee_bag(ros_env, bag_dir) -> None:
    bag = bag_dir('bumblebee_desk')
    truth = {f.stamp_ns: f for f in bags.iter_frames(bag)}
    args = topics.camera_ros_args('bumblebee') + ['-r', f'__ns:={NS}', *FAST_DIAGNOSTICS]
    with RosTestContext('sdp_probe_bb') as rt:
        probe = _Probe(rt, 'bumblebee')
        with NodeProcess('sdp_ros/sdp_node', args=args, namespace=NS,
                         graph_node=rt.node) as proc:
            col, depth, n = probe.collect(bag, with_overlay=False, last_stamp=max(truth))
            probe.accounting(n)
        log = proc.output()
        rois = _check_outputs(col, truth, depth, SdpConfig(), depth_crops=False)
    print(f'sdp_node bumblebee: frames out {len(rois)}/{n}, ROIs '
          f'{sum(len(r) for r in rois.values())}')
    assert n == len(truth) and max(truth) in rois, log[-3000:]
    assert all(len(r) >= 1 for r in rois.values())  # the desk objects are salient
    # On this bag: the (salient, >= half visible) objects inside one ROI, and the
    # speckled wall / blind band not in them: >= 30 % of the pixels dropped.
    inside = [any(o.bbox_xywh[0] >= x and o.bbox_xywh[1] >= y
                  and o.bbox_xywh[0] + o.bbox_xywh[2] <= x + w
                  and o.bbox_xywh[1] + o.bbox_xywh[3] <= y + h for x, y, w, h in r)
              for stamp, r in rois.items() for o in truth[stamp].objects
              if o.salient and o.visible_fraction >= 0.5]
    kept = [rois_to_mask(r, depth[stamp].shape).mean() / 255 for stamp, r in rois.items()]
    print(f'sdp_node bumblebee: objects inside {np.mean(inside):.3f}, kept {np.mean(kept):.3f}')
    assert inside and np.mean(inside) >= 0.99 and np.mean(kept) <= 0.70
    stats = _stats_from_log(log)
    assert stats['processed'] == len(rois) and stats.get('overlay_published', 0) == 0
    assert stats.get('dropped_processing_error', 0) == 0
