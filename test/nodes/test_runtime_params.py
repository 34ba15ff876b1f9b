"""Every node parameter observed at runtime: set through SetParameters, seen in the output.

One node process per node and many rounds (:mod:`support.param_rounds`): each writable
parameter is set at runtime to a value that changes the core's result on a generated frame
(checked here, in this process), one frame is sent, and the node's output must equal the core
run with the new value; the parameters that only the node has (common synchronisation, output
switches, diagnostics) have a node-level check that sees both sides. Table-driven: a writable
parameter without a row or check fails ``coverage_problems``; every read-only parameter must
be refused.
"""
from __future__ import annotations

from dataclasses import replace
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from sensor_msgs.msg import Image
from support.param_rounds import (
    COMMON_RGBD_CHECKS,
    SEC,
    LiveRounds,
    Row,
    check_rgbd_node,
    common_rgbd_problems,
    coverage_problems,
    header,
    read_only_problems,
    run_rows,
    same,
)
from support.param_scenes import discovery_scene, rich_scene, sdp_scene, shifted
from vision_msgs.msg import Detection2DArray

from sdp_ros.algorithms.bd_saliency import compute_saliency
from sdp_ros.algorithms.discovery import discover_objects
from sdp_ros.algorithms.focus_tracking import FocusTracker
from sdp_ros.algorithms.sdp import run_sdp
from sdp_ros.messages import detections, image_io
from sdp_ros.nodes import discovery_node as dn
from sdp_ros.nodes import people_detector as pd
from sdp_ros.nodes import saliency_node as sal
from sdp_ros.nodes import sdp_node as sn
from sdp_ros.nodes.param_node import DIAGNOSTICS_PARAMS
from sdp_ros.nodes.rgbd_base import COMMON_PARAMS
from sdp_ros.tools.ros_context import RosTestContext


def _defaults(specs: Any) -> dict[str, Any]:
    return {s.name: s.default for s in specs}


# ----------------------------------------------------------------------------- sdp_node
SDP_SPECS = (*COMMON_PARAMS, *sn.PARAMS)
#: Started with these (the paper's 128 x 64 px minimum finds nothing on a 640 x 480 frame's
#: small boxes): every row is relative to them.
SDP_START = {'min_height_px': 64, 'min_width_px': 32}
SDP_BASELINE = {**_defaults(SDP_SPECS), **SDP_START}
_SMALL = {'min_height_px': 16, 'min_width_px': 16}
SDP_ROWS = [
    Row('gamma', 1), Row('edge_threshold_m', 0.02), Row('edge_mode', 'log'),
    Row('patch_size', 3, {'eq1_shifted_grid': False}), Row('rho', 10),
    Row('min_height_px', 256), Row('min_width_px', 128), Row('margin_px', 1),
    Row('max_depth_m', 10.0), Row('min_depth_m', 1.8), Row('nan_policy', 'inpaint'),
    Row('far_hole_size', 64), Row('recursive_split', False, _SMALL),
    Row('eq1_shifted_grid', False), Row('roi_mode', 'paper'), Row('border_band_frac', 0.0),
    Row('support_search_px', 32), Row('publish_depth_crops', True),
    Row('debug_overlay_edges', False), Row('side_search_px', 0), Row('margin_px_per_m', 0.0),
]
SDP_OUTPUTS = {'rois': Detection2DArray, 'crops/depth': Image, 'debug/overlay': Image}


def test_sdp_table_covers_every_writable_parameter() -> None:
    assert not coverage_problems(SDP_SPECS, SDP_ROWS, COMMON_RGBD_CHECKS)


def _sdp_expect(depth: np.ndarray, bgr: np.ndarray) -> Any:
    def expect(values: dict[str, Any]) -> dict[str, Any]:
        res = run_sdp(depth, sn.make_sdp_config(values))
        crops = [depth[y:y + h, x:x + w] for x, y, w, h in res.rois] \
            if values['publish_depth_crops'] else []
        return {'rois': res.rois, 'depth_crops': crops,
                'overlay': sn.draw_overlay(bgr, res, bool(values['debug_overlay_edges']))}
    return expect


@pytest.mark.ros
@pytest.mark.timeout(180)
def test_sdp_node_every_parameter_at_runtime(ros_env) -> None:
    bgr, depth = sdp_scene()
    expect = _sdp_expect(depth, bgr)
    with RosTestContext('rt_params_sdp') as rt, \
            LiveRounds(rt, 'sdp_node', '/rp_sdp', SDP_OUTPUTS, SDP_START) as node:
        node.warm_up(bgr, depth, 'debug/overlay')

        def observe(values: dict[str, Any]) -> dict[str, Any]:
            s = node.send_wait(bgr, depth, ('rois', 'debug/overlay'))
            rois = sn.detection_rois(node.outputs('rois', s)[0])
            # the depth crops of the frame (none expected: a short look for strays)
            n_crops = len(rois) if values['publish_depth_crops'] else 0
            node.wait(s, {'crops/depth': n_crops}, timeout=5.0)
            node.rt.spin_until(lambda: False, timeout=0.05)
            crops = [image_io.image_to_depth_m(m) for m in node.outputs('crops/depth', s)]
            return {'rois': rois, 'depth_crops': crops, 'overlay': node.bgr('debug/overlay', s)}

        check_rgbd_node(node, SDP_ROWS, SDP_BASELINE, expect, observe, SDP_SPECS, bgr, depth,
                        'rois')


# ----------------------------------------------------------------------- passthrough_node
@pytest.mark.ros
@pytest.mark.timeout(120)
def test_passthrough_node_every_parameter_at_runtime(ros_env) -> None:
    # Its only parameters are the common ones: all node-level checks, and the output is
    # the converted input itself.
    assert not coverage_problems(COMMON_PARAMS, [], COMMON_RGBD_CHECKS)
    bgr, depth = sdp_scene(160, 120)
    with RosTestContext('rt_params_pass') as rt, \
            LiveRounds(rt, 'passthrough_node', '/rp_pass', {'depth': Image}) as node:
        node.warm_up(bgr, depth, 'depth')
        s = node.send(bgr, depth)
        assert node.wait(s, {'depth': 1})
        got = image_io.image_to_depth_m(node.outputs('depth', s)[0])
        np.testing.assert_array_equal(got, depth)
        problems = common_rgbd_problems(node, bgr, depth, 'depth')
        problems += read_only_problems(node, COMMON_PARAMS)
    assert not problems, problems


# ------------------------------------------------------------------------- saliency_node
SAL_SPECS = (*COMMON_PARAMS, *sal.PARAMS)
#: Phase 1 (the model) runs untracked: ids are ranks, each frame stands alone.
SAL_START = {'track_foci': False}
SAL_BASELINE = {**_defaults(SAL_SPECS), **SAL_START}
SAL_MODEL_ROWS = [
    Row('model', 'paper'), Row('variant', 'rs_only'), Row('n_bins', 16), Row('phi', 0.375),
    Row('alpha', 6.0), Row('beta', 3.0), Row('gamma', 5.0), Row('seg_k', 200.0),
    Row('seg_sigma', 1.0), Row('seg_min_size', 80), Row('depth_weight', 100.0),
    Row('depth_sigma', 1.0, {'depth_weight': 1.0}), Row('work_width', 320),
    Row('fg_weight', 0.45), Row('fg_radius_frac', 0.4), Row('fg_tau', 0.03),
    Row('fg_sigma', 2.0), Row('fg_min_valid', 0.5), Row('fg_line_factor', 4.0),
    Row('fg_bd_gate', 1.0), Row('refine_radius_frac', 0.5),
    Row('refine_eps', 0.01, {'refine_radius_frac': 0.1}), Row('min_region_area_frac', 0.006),
    Row('min_saliency', 0.6), Row('max_foci', 20),
]
#: Phase 2 (the tracker): tracked from the first row on, two frames per row.
SAL_TRACKED = {**SAL_BASELINE, 'track_foci': True}
#: ``(row, variant indices of its three frames)`` (:data:`SAL_VARIANTS`, :func:`_track_round`).
SAL_TRACK_ROWS: list[tuple[Row, tuple[int, int, int]]] = [
    (Row('track_foci', False), (0, 0, 1)), (Row('track_width', 159), (0, 0, 0)),
    (Row('track_iou_min', 0.4), (0, 0, 3)), (Row('track_center_dist_max', 0.25), (0, 0, 3)),
    (Row('track_max_misses', 0), (0, 1, 0)), (Row('track_score_smoothing', 0.125), (0, 1, 0)),
    (Row('track_switch_margin', 0.05), (0, 0, 5)),
    (Row('track_switch_frames', 3, {'track_switch_margin': 0.0}), (0, 2, 1)),
    (Row('track_motion', False), (0, 0, 4)), (Row('track_min_response', 1.0), (0, 0, 1)),
    (Row('track_min_matched', 1.0), (0, 0, 1)),
    (Row('track_max_brightness_ratio', 2.5), (0, 0, 3)),
    (Row('track_settle_frames', 1), (0, 3, 4)), (Row('track_max_gap_s', 0.002), (0, 0, 0)),
]
SAL_OUTPUTS = {'attention': Detection2DArray, 'saliency_raw': Image, 'regions': Image}


def _sal_message(res: Any, focus_ids: list[int] | None) -> dict[str, Any]:
    ids = sal.message_ids(len(res.attention), focus_ids)
    return {'attention': [(tuple(f.bbox_xywh), float(f.score), str(i))
                          for f, i in zip(res.attention, ids, strict=True)],
            'saliency': np.clip(res.saliency, 0.0, 1.0),
            'regions': sal.region_image(res.labels, res.attention, ids)}


def _sal_observed(node: LiveRounds, s: int) -> dict[str, Any]:
    assert node.wait(s, {'attention': 1, 'saliency_raw': 1, 'regions': 1}), node.log()[-3000:]
    att = node.outputs('attention', s)[0]
    return {'attention': [(detections.int_box(it.box), it.score, it.id)
                          for it in detections.items_of(att)],
            'saliency': image_io.image_to_array(node.outputs('saliency_raw', s)[0]),
            'regions': image_io.image_to_array(node.outputs('regions', s)[0])}


#: Phase 2's frames, cycled: ``(shift px, brightness factor)`` of the rich scene (motion,
#: a jump, a lighting change).
SAL_VARIANTS = [(0, 1.0), (4, 1.0), (8, 1.0), (8, 1.3), (40, 1.3), (40, 1.0), (2, 1.0)]


def _sal_variant(k: int) -> tuple[np.ndarray, np.ndarray]:
    bgr, depth = rich_scene()
    dx, gain = SAL_VARIANTS[k % len(SAL_VARIANTS)]
    bgr, depth = shifted(bgr, depth, dx)
    return np.clip(bgr.astype(np.float32) * gain, 0, 255).astype(np.uint8), depth


class _TrackMirror:
    """saliency_node's documented tracking, for the expected outputs: one FocusTracker from
    the first tracked frame on, its config replaced by the newest parameters before each
    frame; none while ``track_foci`` is off (the model stays fixed in phase 2)."""

    def __init__(self) -> None:
        self.tracker: FocusTracker | None = None

    def step(self, bgr: np.ndarray, res: Any, stamp: int, values: dict[str, Any]
             ) -> dict[str, Any]:
        cfg = sal.make_tracker_config(values)
        if cfg is None:
            self.tracker = None
            return _sal_message(res, None)
        if self.tracker is None:
            self.tracker = FocusTracker(cfg)
        self.tracker.cfg = cfg
        tracked = self.tracker.update(bgr, res.labels, res.attention, stamp * 1e-9)
        return _sal_message(replace(res, attention=[t.focus for t in tracked]),
                            [t.focus_id for t in tracked])


def _sal_track_expect(mirror: _TrackMirror, frames: list[tuple[np.ndarray, Any, int]],
                      values: dict[str, Any]) -> list[dict[str, Any]]:
    return [mirror.step(bgr, res, stamp, values) for bgr, res, stamp in frames]


def _track_round(row: Row, frames: tuple[int, int, int], prev: set[str]
                 ) -> list[tuple[dict[str, Any], list[int]]]:
    """Phase 2's protocol for one row: ``(update, variant indices of the frames sent after
    it)``. Untracked frame (the tracker is dropped), one tracked frame with the baseline (a
    new tracker), then the row's value on two more frames: the value must reach the running
    tracker."""
    reset = {k: SAL_TRACKED[k] for k in prev}
    return [({**reset, 'track_foci': False}, [frames[0]]), ({'track_foci': True}, [frames[0]]),
            ({**row.context, row.name: row.value}, list(frames[1:]))]


def _track_expected(row: Row, frames: tuple[int, int, int], prev: set[str],
                    results: Any, stamp: int, apply_row: bool = True
                    ) -> tuple[list[tuple[dict[str, Any], list[tuple[int, int]]]],
                               list[dict[str, Any]]]:
    """The rounds of :func:`_track_round` with stamps, and the expected messages (with the
    row's value, or, ``apply_row=False``, as if it were never applied)."""
    mirror, values = _TrackMirror(), dict(SAL_TRACKED)
    plan, want = [], []
    for k, (update, idx) in enumerate(_track_round(row, frames, prev)):
        values.update(update if apply_row or k < 2 else
                      {n: v for n, v in update.items() if n != row.name})
        sent = []
        for i in idx:
            stamp += SEC // 10
            bgr, res = results(i)
            want.append(mirror.step(bgr, res, stamp, values))
            sent.append((i, stamp))
        plan.append((update, sent))
    return plan, want


def test_saliency_table_covers_every_writable_parameter() -> None:
    rows = SAL_MODEL_ROWS + [r for r, _ in SAL_TRACK_ROWS]
    # fg_trust only changes frames whose depth it distrusts (8-bit hole plateaus): observed at
    # runtime on such a frame by test/nodes/test_saliency_node_trust.py
    assert not coverage_problems(SAL_SPECS, rows, (*COMMON_RGBD_CHECKS, 'fg_trust'))


@pytest.mark.ros
@pytest.mark.timeout(300)
def test_saliency_node_every_parameter_at_runtime(ros_env) -> None:
    bgr, depth = rich_scene()

    def expect(values: dict[str, Any]) -> dict[str, Any]:
        return _sal_message(compute_saliency(bgr, depth, sal.make_bd_config(values)), None)

    model = sal.make_bd_config(SAL_TRACKED)
    cache: dict[int, tuple[np.ndarray, Any]] = {}

    def results(i: int) -> tuple[np.ndarray, Any]:
        if i not in cache:
            b, d = _sal_variant(i)
            cache[i] = (b, compute_saliency(b, d, model))
        return cache[i]

    with RosTestContext('rt_params_sal') as rt, \
            LiveRounds(rt, 'saliency_node', '/rp_sal', SAL_OUTPUTS, SAL_START) as node:
        node.warm_up(bgr, depth, 'attention')

        def observe(values: dict[str, Any]) -> dict[str, Any]:
            return _sal_observed(node, node.send(bgr, depth))

        # phase 1: the model, untracked
        problems = run_rows(node, SAL_MODEL_ROWS, SAL_BASELINE, expect, observe)
        problems += common_rgbd_problems(node, bgr, depth, 'attention')
        # phase 2: the tracker, frames from the mirror's plan
        prev: set[str] = set()
        for row, frames in SAL_TRACK_ROWS:
            start = node.stamp
            plan, want = _track_expected(row, frames, prev, results, start)
            _, unapplied = _track_expected(row, frames, prev, results, start, apply_row=False)
            if same(want, unapplied):
                problems.append(f'{row.name}={row.value!r} on frames {frames} does not change '
                                'the tracked output: pick another value or frames')
            got = []
            for update, sent in plan:
                node.set_ok(update)
                for i, stamp in sent:
                    b, d = _sal_variant(i)
                    got.append(_sal_observed(node, node.send(b, d, stamp=stamp)))
            if not same(got, want):
                problems.append(f'{row.name}={row.value!r}: the node output is not the '
                                'tracker run with the new value')
            prev = set(row.context) | {row.name}
        problems += read_only_problems(node, SAL_SPECS)
    assert not problems, problems


# ------------------------------------------------------------------------ discovery_node
DISC_SPECS = (*COMMON_PARAMS, *dn.PARAMS)
DISC_BASELINE = _defaults(DISC_SPECS)
_M2 = {'method': 'M2'}
#: The node never gets a CameraInfo here: its intrinsics are the fallback ones, so
#: ``fallback_focal_factor`` shapes the 3-D segmentation.
DISC_ROWS = [
    Row('method', 'M1'), Row('ranking', 'R1'), Row('top_n', 1), Row('thresholds', '0.5'),
    Row('overlap', 0.6), Row('felz_k', 1e6), Row('felz_sigma', 1.0), Row('felz_min_size', 1),
    Row('felz_scale', 0.5), Row('work_scale', 0.5), Row('work_width', 16),
    Row('fusion', 'pool'), Row('nms_iou', 0.1, {'ranking': 'R1'}),
    Row('min_score', 0.0, {'top_n': 5}), Row('dedup_iou', 0.5, {'fusion': 'pool'}),
    Row('segment_candidates', False, {'method': 'M3'}), Row('min_seed_saliency', 0.6),
    Row('max_seeds', 1),
    Row('min_candidate_frac', 0.1002), Row('vocus2_center_sigma', 4.0),
    Row('vocus2_surround_sigma', 12.0), Row('surface_max_angle_deg', 5.0, _M2),
    Row('surface_dist_a_m', 0.05, _M2), Row('surface_dist_b_per_m', 0.05, _M2),
    Row('fallback_focal_factor', 2.0, _M2), Row('overlay_max_candidates', 1),
    Row('fusion_lead', 'M1'),
]
#: ``svm_model_path``: a row made in the test (a model file in tmp); ``blas_threads``: checked
#: on a node in this process (the thread pools of another process are not observable).
DISC_NODE_CHECKS = (*COMMON_RGBD_CHECKS, 'svm_model_path', 'blas_threads')
DISC_OUTPUTS = {'candidates': Detection2DArray, 'debug/overlay': Image}


def test_discovery_table_covers_every_writable_parameter() -> None:
    assert not coverage_problems(DISC_SPECS, DISC_ROWS, DISC_NODE_CHECKS)


def _other_svm_model(tmp: Path) -> str:
    """A valid R3 model other than the shipped one (decision function negated)."""
    src = dn.resolve_svm_model_path('')
    model = json.loads(Path(src).read_text())
    model['dual_coef'] = [-v for v in model['dual_coef']]
    model['intercept'] = -model['intercept']
    out = tmp / 'other_svm.json'
    out.write_text(json.dumps(model))
    return str(out)


def _disc_expect(bgr: np.ndarray, depth: np.ndarray) -> Any:
    h, w = depth.shape

    def expect(values: dict[str, Any]) -> dict[str, Any]:
        intr = dn.fallback_intrinsics(w, h, float(values['fallback_focal_factor']))
        cands = discover_objects(bgr, depth, intr, dn.make_discovery_config(values)).candidates
        return {'candidates': [(tuple(c.bbox_xywh), c.source, float(c.score), str(c.rank))
                               for c in cands],
                'overlay': dn.draw_overlay(bgr, cands, int(values['overlay_max_candidates']))}
    return expect


@pytest.mark.ros
@pytest.mark.timeout(300)
def test_discovery_node_every_parameter_at_runtime(ros_env, tmp_path: Path) -> None:
    bgr, depth = discovery_scene()
    expect = _disc_expect(bgr, depth)
    rows = DISC_ROWS + [Row('svm_model_path', _other_svm_model(tmp_path))]
    with RosTestContext('rt_params_disc') as rt, \
            LiveRounds(rt, 'discovery_node', '/rp_disc', DISC_OUTPUTS) as node:
        node.warm_up(bgr, depth, 'candidates')

        def observe(values: dict[str, Any]) -> dict[str, Any]:
            s = node.send_wait(bgr, depth, ('candidates', 'debug/overlay'))
            items = detections.items_of(node.outputs('candidates', s)[0])
            cands = [(detections.int_box(it.box), it.class_id, it.score, it.id) for it in items]
            return {'candidates': cands, 'overlay': node.bgr('debug/overlay', s)}

        check_rgbd_node(node, rows, DISC_BASELINE, expect, observe, DISC_SPECS, bgr, depth,
                        'candidates')


@pytest.mark.ros
@pytest.mark.timeout(60)
def test_discovery_node_blas_threads_reach_the_blas_pools(ros_env) -> None:
    import rclpy
    from rclpy.parameter import Parameter
    import threadpoolctl

    def blas_threads() -> set[int]:
        return {int(p['num_threads']) for p in threadpoolctl.threadpool_info()
                if p['user_api'] == 'blas'}

    if not blas_threads():
        pytest.skip('numpy without a BLAS thread pool')
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    try:
        node = dn.DiscoveryNode(context=ctx)
        try:
            assert blas_threads() == {1}  # the default, applied at start
            for n in (2, 1):
                assert node.set_parameters([Parameter('blas_threads', value=n)])[0].successful
                assert blas_threads() == {n}
        finally:
            node.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)
        dn.set_blas_threads(0)


# ----------------------------------------------------------------------- people_detector
PD_SPECS = (*DIAGNOSTICS_PARAMS, *pd.PARAMS)
PD_BASELINE = dict(pd.DEFAULTS)
_HAAR = {'detector': 'haar', 'haar_min_neighbors': 0}  # the cascade finds something then
PD_ROWS = [
    Row('detector', 'haar'), Row('hog_win_stride_px', 16),
    Row('hog_padding_px', 64, {'hog_aligned_crops': True, 'hog_group_threshold': 0}),
    Row('hog_scale', 1.155), Row('hog_hit_threshold', 0.5), Row('hog_aligned_crops', True),
    Row('hog_group_threshold', 10), Row('haar_scale_factor', 1.2, _HAAR),
    Row('haar_min_neighbors', 0, {'detector': 'haar'}), Row('haar_min_width_px', 64, _HAAR),
    Row('haar_min_height_px', 128, _HAAR), Row('haar_equalize_hist', True, _HAAR),
    Row('nms_iou', 1.0, {'hog_group_threshold': 0}), Row('min_score', 2.5),
    Row('box_mode', 'window'),
]
#: ``crops_timeout_s`` acts in crops mode only: a second process
#: (:func:`test_people_detector_crops_timeout_at_runtime`).
# the metric height check needs registered depth: its parameters are observed at runtime with
# depth, disparity and compressedDepth inputs by test/nodes/test_people_height.py
PD_NODE_CHECKS = ('diagnostics_window_s', 'crops_timeout_s', 'min_person_height_m',
                  'max_person_height_m', 'depth_slop_s')
PD_ROIS_INPUTS = {'image': (Image, True), 'rois': (Detection2DArray, True)}


def test_people_detector_table_covers_every_writable_parameter() -> None:
    assert not coverage_problems(PD_SPECS, PD_ROWS, PD_NODE_CHECKS)


def roi_list(stamp: int, rois: list[tuple[float, float, float, float]]) -> Detection2DArray:
    """A ROI list as a producer writes it (any box floats: top-left x, y, size w, h)."""
    return detections.detection_array(header(stamp), [
        detections.Item(tuple(float(v) for v in r), 'roi', 1.0, str(k))
        for k, r in enumerate(rois)])


def _pd_send(node: LiveRounds, bgr: np.ndarray, rois: list[Any]) -> list[tuple[Any, float]]:
    node.stamp += SEC // 10
    s = node.stamp
    node.pubs['rois'].publish(roi_list(s, rois))
    node.pubs['image'].publish(image_io.bgr_to_image(bgr, header(s)))
    assert node.wait(s, {'detections': 1}, timeout=30.0), node.log()[-3000:]
    return [(detections.int_box(it.box), it.score)
            for it in detections.items_of(node.outputs('detections', s)[0])]


def _pd_expected(values: dict[str, Any], bgr: np.ndarray, rois: list[Any]
                 ) -> list[tuple[Any, float]]:
    boxes, scores = pd.detect_frame(pd.make_config(values), bgr, rois)
    return [(tuple(int(v) for v in b), float(sc)) for b, sc in zip(boxes, scores, strict=True)]


@pytest.mark.ros
@pytest.mark.timeout(300)
def test_people_detector_every_parameter_at_runtime(ros_env, zed_frame) -> None:
    from sdp_ros.algorithms.sdp import salient_depth_partitioning
    from sdp_ros.algorithms.sdp_config import SdpConfig
    bgr = zed_frame.color_bgr
    # fixed ROI geometry (the row values below were chosen to change the detections in it)
    rois = salient_depth_partitioning(zed_frame.depth_m, SdpConfig(
        margin_px=64, side_search_px=0, margin_px_per_m=0.0))
    assert rois
    with RosTestContext('rt_params_pd') as rt, \
            LiveRounds(rt, 'people_detector', '/rp_pd', {'detections': Detection2DArray},
                       {'input_mode': 'rois'}, inputs=PD_ROIS_INPUTS) as node:
        _pd_send(node, bgr, rois)  # warm-up
        problems = run_rows(node, PD_ROWS, PD_BASELINE,
                            lambda v: _pd_expected(v, bgr, rois),
                            lambda v: _pd_send(node, bgr, rois))
        for window in (2.5, 10.0):
            node.set_ok({'diagnostics_window_s': window})
            st = node.wait_status(lambda v, w=window: v.get('window_s') == f'{w:g}')
            if st.get('window_s') != f'{window:g}':
                problems.append(f'diagnostics_window_s={window}: window_s {st.get("window_s")}')
        problems += read_only_problems(node, PD_SPECS)
    assert not problems, problems


@pytest.mark.ros
@pytest.mark.timeout(90)
def test_people_detector_crops_timeout_at_runtime(ros_env) -> None:
    # A ROI list whose crop never comes: pending for the (new) timeout, then dropped as
    # dropped_incomplete_timeout; seen on both sides (a long timeout keeps it pending past the
    # default 1 s, then a short one drops it within 1.5 s).
    inputs = {'rois': (Detection2DArray, True), 'crops/image': (Image, True)}
    with RosTestContext('rt_params_pd_crops') as rt, \
            LiveRounds(rt, 'people_detector', '/rp_pdc', {'detections': Detection2DArray},
                       {'input_mode': 'crops'}, inputs=inputs) as node:
        def incomplete(timeout_s: float) -> None:
            node.set_ok({'crops_timeout_s': timeout_s})
            node.stamp += SEC // 10
            node.pubs['rois'].publish(roi_list(node.stamp, [(0, 0, 64, 128)]))

        incomplete(30.0)
        st = node.wait_status(lambda v: v.get('pending_frames') == '1')
        assert st.get('pending_frames') == '1', st
        rt.spin_until(lambda: False, timeout=2.0)  # twice the default timeout
        st = node.wait_status(lambda v: 'dropped_incomplete_timeout' in v)
        assert st.get('dropped_incomplete_timeout', '0') == '0', st
        assert st.get('pending_frames') == '1', st
        node.set_ok({'crops_timeout_s': 0.3})  # now 2 s old: dropped at once
        st = node.wait_status(lambda v: v.get('dropped_incomplete_timeout') == '1', 1.5)
        assert st.get('dropped_incomplete_timeout') == '1', st
        assert st.get('pending_frames') == '0', st
