"""SDP partitions reaching an object's whole width: the side outline found with half the edge
threshold (``side_search_px``) and the depth-proportional context (``margin_px_per_m``)."""
from __future__ import annotations

import numpy as np

from sdp_ros.algorithms.sdp import run_sdp
from sdp_ros.algorithms.sdp_config import SdpConfig
from sdp_ros.algorithms.sdp_support import side_extent

H, W = 720, 1280  # gamma 4
BASE = SdpConfig(margin_px_per_m=0.0, side_search_px=0)


def person_by_wall(gap_px: int, z: float = 3.8) -> tuple[np.ndarray, tuple[int, int, int, int]]:
    """A person at ``z`` before a wall at 4 m (3.8 m: a step of 1.3x the edge threshold in 1/Z,
    no edge but a weak one) holding a box at 2 m ``gap_px`` inside each of their sides."""
    d = np.full((H, W), 4.0, np.float32)
    person = (400, 100, 160 + 2 * gap_px, 560)
    x, y, w, h = person
    d[y:y + h, x:x + w] = z
    d[200:500, x + gap_px:x + w - gap_px] = 2.0
    return d, person


def inside(roi: tuple, box: tuple) -> bool:
    """The ROI spans the box's columns (its rows: the held box's, the person's top and bottom
    are no edge either)."""
    return roi[0] <= box[0] and roi[0] + roi[2] >= box[0] + box[2]


def test_side_extent_moves_to_the_outermost_weak_edge_within_reach_and_cell():
    weak = np.zeros((10, 40), np.uint8)
    weak[4, 12] = weak[5, 30] = weak[0, 2] = 1  # row 0 is outside the partition's rows
    assert side_extent(weak, (3, 8, 16, 24), 8, 0, 40) == (12, 31)
    assert side_extent(weak, (3, 8, 16, 24), 3, 0, 40) == (16, 24)  # beyond reach
    assert side_extent(weak, (3, 8, 16, 24), 8, 14, 28) == (16, 24)  # beyond the cell
    assert side_extent(weak, (3, 8, 16, 24), 0, 0, 40) == (16, 24)


def test_weak_side_outline_is_reached_within_side_search_px():
    d, person = person_by_wall(20)
    (roi0,) = run_sdp(d, BASE).rois
    assert not inside(roi0, person)  # the held box only: the person's sides are no edge
    (roi,) = run_sdp(d, SdpConfig(margin_px_per_m=0.0, side_search_px=32)).rois
    assert inside(roi, person) and roi[0] >= person[0] - 8
    assert roi[0] + roi[2] <= person[0] + person[2] + 8
    d, person = person_by_wall(48)  # 48 px away: out of reach at 32, reached at 64
    assert not inside(run_sdp(d, SdpConfig(margin_px_per_m=0.0, side_search_px=32)).rois[0],
                      person)
    assert inside(run_sdp(d, SdpConfig(margin_px_per_m=0.0, side_search_px=64)).rois[0], person)
    # a step below the edge threshold itself (3.85 m: 0.97x in 1/Z) is no weak edge either
    d_low, _ = person_by_wall(20, 3.85)
    assert (run_sdp(d_low, SdpConfig(margin_px_per_m=0.0, side_search_px=32)).rois
            == run_sdp(d_low, BASE).rois)
    # the paper's partitions never move
    paper = SdpConfig.paper()
    assert run_sdp(d, paper).rois == run_sdp(d, SdpConfig.paper(side_search_px=64)).rois


def test_margin_grows_with_the_partitions_depth():
    def grown(z: float, k: float) -> tuple[int, int]:
        d = np.full((H, W), 12.0, np.float32)
        d[200:600, 500:700] = z
        (r0,) = run_sdp(d, BASE).rois
        dbg = run_sdp(d, SdpConfig(margin_px_per_m=k, side_search_px=0))
        (r,) = dbg.rois
        (p0, p1, q0, q1) = dbg.parts_small[0]
        e = dbg.filtered[p0:p1, q0:q1]
        near = [dbg.depth_small[max(i - 1, p0):min(i + 2, p1), max(j - 1, q0):min(j + 2, q1)].min()
                for i, j in zip(*np.nonzero(e), strict=True) for i, j in [(i + p0, j + q0)]]
        return r0[0] - r[0], int(round(k * W / 320 * float(np.median(near))))

    near, want_near = grown(2.0, 1.5)
    far, want_far = grown(6.0, 1.5)
    assert near == want_near and far == want_far and 0 < near < far
    assert grown(6.0, 0.0) == (0, 0)
