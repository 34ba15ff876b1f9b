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

from typing import Any

import numpy as np
import pytest
from sensor_msgs.msg import Image
from support.param_rounds import (
    COMMON_RGBD_CHECKS,
    LiveRounds,
    Row,
    common_rgbd_problems,
    coverage_problems,
    read_only_problems,
    run_rows,
)
from support.param_scenes import sdp_scene
from vision_msgs.msg import Detection2DArray

from sdp_ros.algorithms.sdp import run_sdp
from sdp_ros.messages import image_io
from sdp_ros.nodes import sdp_node as sn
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
    Row('debug_overlay_edges', False),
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
            s = node.send(bgr, depth)
            assert node.wait(s, {'rois': 1, 'debug/overlay': 1}), node.log()[-3000:]
            rois = sn.detection_rois(node.outputs('rois', s)[0])
            n_crops = len(rois) if values['publish_depth_crops'] else 0
            node.wait(s, {'crops/depth': n_crops}, timeout=5.0)
            node.rt.spin_until(lambda: False, timeout=0.05)
            return {'rois': rois,
                    'depth_crops': [image_io.image_to_depth_m(m)
                                    for m in node.outputs('crops/depth', s)],
                    'overlay': image_io.image_to_bgr(node.outputs('debug/overlay', s)[0])}

        problems = run_rows(node, SDP_ROWS, SDP_BASELINE, expect, observe)
        problems += common_rgbd_problems(node, bgr, depth, 'rois')
        problems += read_only_problems(node, SDP_SPECS)
    assert not problems, problems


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
