"""Tests of sdp_ros.algorithms.focus_tracking (stable attention order and focus ids)."""
from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from sdp_ros.algorithms.bd_saliency import Focus
from sdp_ros.algorithms.focus_tracking import (
    FocusTracker,
    TrackerConfig,
    TrackerState,
    estimate_shift,
    shift_mask,
)

H, W = 120, 160
# Three objects (label, top-left y, x, size); label 0 is the background.
OBJECTS = ((1, 20, 20, 30), (2, 60, 90, 30), (3, 25, 110, 20))


def texture(seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    noise = cv2.GaussianBlur(rng.random((H + 40, W + 40)).astype(np.float32), (0, 0), 2.0)
    return noise


def frame(scores: dict[int, float], dx: int = 0, dy: int = 0, gain: float = 1.0,
          seed: int = 0) -> tuple[np.ndarray, np.ndarray, list[Focus]]:
    """Textured image + label image with the objects moved by (dx, dy); foci by score."""
    tex = texture(seed)[20 - dy:20 - dy + H, 20 - dx:20 - dx + W]
    labels = np.zeros((H, W), np.int32)
    for lbl, y, x, s in OBJECTS:
        labels[max(0, y + dy):y + dy + s, max(0, x + dx):x + dx + s] = lbl
    grey = np.clip(tex * 255 * gain, 0, 255).astype(np.uint8)
    bgr = np.dstack([grey] * 3)
    foci = []
    for lbl, sc in sorted(scores.items(), key=lambda kv: -kv[1]):
        ys, xs = np.nonzero(labels == lbl)
        foci.append(Focus(len(foci) + 1, lbl, (float(xs.mean()), float(ys.mean())), sc,
                          int(xs.size), (int(xs.min()), int(ys.min()),
                                         int(xs.max() - xs.min() + 1),
                                         int(ys.max() - ys.min() + 1))))
    return bgr, labels, foci


def first(tracked: list) -> tuple[int, int]:
    return tracked[0].focus.label, tracked[0].focus_id


# ------------------------------------------------------------------------------- pieces


@pytest.mark.parametrize('kw', [
    {'width': 8}, {'iou_min': 0.0}, {'iou_min': 1.5}, {'score_smoothing': 0.0},
    {'center_dist_max': -1.0},
    {'switch_margin': -0.1}, {'switch_frames': 0}, {'max_misses': -1}, {'min_response': 2.0},
    {'max_brightness_ratio': 0.5}, {'settle_frames': 0}, {'max_gap_s': 0.0},
])
def test_config_validation(kw: dict[str, object]) -> None:
    with pytest.raises(ValueError):
        TrackerConfig(**kw)  # type: ignore[arg-type]


def test_estimate_shift_sign_and_size() -> None:
    a = texture(1)[20:20 + H, 20:20 + W]
    b = texture(1)[20 - 4:20 - 4 + H, 20 - 6:20 - 6 + W]  # content moved by (+6, +4)
    (dx, dy), response = estimate_shift(a, b)
    assert (dx, dy) == pytest.approx((6.0, 4.0), abs=0.3)
    assert response > 0.3
    _, unrelated = estimate_shift(a, texture(2)[20:20 + H, 20:20 + W])
    assert unrelated < 0.2


def test_shift_mask() -> None:
    m = np.zeros((5, 6), bool)
    m[1, 1] = m[4, 5] = True
    assert np.argwhere(shift_mask(m, 2, 1)).tolist() == [[2, 3]]  # (4, 5) leaves the image
    assert np.argwhere(shift_mask(m, -1, -1)).tolist() == [[0, 0], [3, 4]]
    assert not shift_mask(m, 6, 0).any()


# ------------------------------------------------------------------------------- behaviour


def test_static_scene_keeps_first_focus_and_ids() -> None:
    """Two objects whose scores swap every frame by less than the margin: no re-targeting."""
    tr = FocusTracker()
    per_frame, tracked = [], []
    ids = set()
    for i in range(10):
        a, b = (0.9, 0.85) if i % 2 == 0 else (0.85, 0.9)
        bgr, labels, foci = frame({1: a, 2: b, 3: 0.4})
        out = tr.update(bgr, labels, foci)
        per_frame.append(foci[0].label)
        tracked.append(first(out))
        ids |= {t.focus_id for t in out}
        assert [t.focus.rank for t in out] == [1, 2, 3]
        assert sorted(t.focus.label for t in out) == [1, 2, 3]
    assert len(set(per_frame)) == 2  # the per-frame order flips
    assert len(set(tracked)) == 1 and tracked[0][0] == 1  # the tracked one does not
    assert ids == {1, 2, 3}  # one id per object for the whole stream
    assert not tr.state.scene_change


def test_moving_camera_keeps_ids_with_motion_compensation() -> None:
    """The camera pans 8 px per frame: ids persist with ego-motion, break without it."""
    def run(motion: bool) -> set[int]:
        tr = FocusTracker(TrackerConfig(motion=motion, iou_min=0.5, center_dist_max=0.0))
        ids = set()
        for i in range(6):
            bgr, labels, foci = frame({1: 0.9, 2: 0.6, 3: 0.5}, dx=-8 * i + 16)
            ids |= {t.focus_id for t in tr.update(bgr, labels, foci)}
        return ids
    assert run(True) == {1, 2, 3}
    assert len(run(False)) > 3


def test_centroid_association_keeps_ids_of_objects_moving_on_their_own() -> None:
    """Object 1 moves 24 px per frame, the rest (and the image) stand still: no global shift
    explains it and its regions overlap by IoU 0.11 only; the centroid association (0.7
    diameters) keeps its id."""
    def run(center: float) -> int:
        tr = FocusTracker(TrackerConfig(center_dist_max=center))
        ids = set()
        for i in range(4):
            bgr, labels, foci = frame({2: 0.6, 3: 0.5})
            labels[labels == 1] = 0
            labels[20:50, 10 + 24 * i:40 + 24 * i] = 1
            ys, xs = np.nonzero(labels == 1)
            foci.insert(0, Focus(1, 1, (float(xs.mean()), float(ys.mean())), 0.9, int(xs.size),
                                 (int(xs.min()), 20, 30, 30)))
            ids |= {t.focus_id for t in tr.update(bgr, labels, foci) if t.focus.label == 1}
        return len(ids)
    assert run(1.0) == 1
    assert run(0.5) > 1


def test_challenger_takes_first_place_after_switch_frames() -> None:
    cfg = TrackerConfig(switch_margin=0.1, switch_frames=2, score_smoothing=1.0)
    tr = FocusTracker(cfg)
    seq = [{1: 0.9, 2: 0.5}, {1: 0.6, 2: 0.95}, {1: 0.6, 2: 0.95}, {1: 0.6, 2: 0.95}]
    firsts = [first(tr.update(*frame(s)))[0] for s in seq]
    assert firsts == [1, 1, 2, 2]  # one frame of lead is not enough, two are


def test_lost_first_focus_is_replaced_at_once_and_returns_with_its_id() -> None:
    tr = FocusTracker(TrackerConfig(max_misses=2))
    out0 = tr.update(*frame({1: 0.9, 2: 0.6}))
    id1 = first(out0)[1]
    out1 = tr.update(*frame({2: 0.6}))  # object 1 not among the foci
    assert first(out1)[0] == 2
    out2 = tr.update(*frame({1: 0.9, 2: 0.6}))
    assert {t.focus.label: t.focus_id for t in out2}[1] == id1  # same id again
    for _ in range(3):
        tr.update(*frame({2: 0.6}))
    out3 = tr.update(*frame({1: 0.9, 2: 0.6}))
    assert {t.focus.label: t.focus_id for t in out3}[1] > id1  # forgotten: a new id


def test_scene_change_retargets_at_once() -> None:
    cfg = TrackerConfig(switch_margin=0.3, switch_frames=3, settle_frames=1)
    tr = FocusTracker(cfg)
    for _ in range(3):
        tr.update(*frame({1: 0.9, 2: 0.7}))
    # Same geometry, other light: the brightness changes by 2x and object 2 wins by 0.2,
    # less than the margin; without the scene change the order would be held.
    out = tr.update(*frame({1: 0.7, 2: 0.9}, gain=0.5))
    assert tr.state.scene_change and 'brightness' in tr.state.reasons
    assert first(out)[0] == 2
    # Settled again: the order is held against a lead below the margin.
    out = tr.update(*frame({1: 0.85, 2: 0.7}, gain=0.5))
    assert not tr.state.scene_change and first(out)[0] == 2
    # Unrelated content (another texture, objects elsewhere): a scene change too.
    tr2 = FocusTracker(cfg)
    tr2.update(*frame({1: 0.9, 2: 0.7}))
    tr2.update(*frame({1: 0.7, 2: 0.9}, dx=15, dy=-15, seed=5))
    assert tr2.state.scene_change


def test_after_a_scene_change_the_order_settles_on_the_evidence() -> None:
    """After the change the scores restart; for settle_frames frames the order follows the
    smoothed scores without hysteresis, then it is held again."""
    cfg = TrackerConfig(switch_margin=0.3, switch_frames=3, settle_frames=3,
                        score_smoothing=0.5)
    tr = FocusTracker(cfg)
    for _ in range(3):
        tr.update(*frame({1: 0.9, 2: 0.5}))
    # the change frame happens to favour object 1, the next two frames object 2 clearly
    firsts = [first(tr.update(*frame(s, gain=0.5)))[0] for s in
              ({1: 0.9, 2: 0.8}, {1: 0.6, 2: 0.95}, {1: 0.6, 2: 0.95})]
    assert firsts == [1, 2, 2]  # re-targeted within the settle window
    # settled: object 1 leading by less than the margin does not take the first place back
    assert first(tr.update(*frame({1: 0.9, 2: 0.75}, gain=0.5)))[0] == 2


def test_ids_never_reused_and_time_jumps_reset() -> None:
    tr = FocusTracker()
    a = tr.update(*frame({1: 0.9, 2: 0.6}), stamp_s=10.0)
    b = tr.update(*frame({1: 0.9, 2: 0.6}), stamp_s=9.0)  # time went back: restart
    assert {t.focus_id for t in a}.isdisjoint(t.focus_id for t in b)
    c = tr.update(*frame({1: 0.9, 2: 0.6}), stamp_s=9.1)
    assert [t.focus_id for t in c] == [t.focus_id for t in b]
    d = tr.update(*frame({1: 0.9, 2: 0.6}), stamp_s=20.0)  # gap > max_gap_s
    assert max(t.focus_id for t in c) < min(t.focus_id for t in d)
    tr.reset()
    e = tr.update(*frame({1: 0.9}))
    assert e[0].focus_id > max(t.focus_id for t in d) and e[0].age == 0


def test_empty_and_changing_sizes() -> None:
    tr = FocusTracker()
    bgr, labels, _ = frame({})
    assert tr.update(bgr, labels, []) == []
    out = tr.update(*frame({1: 0.9}))
    assert len(out) == 1
    small = cv2.resize(bgr, (80, 60))
    lab = np.zeros((60, 80), np.int32)
    lab[10:30, 10:30] = 4
    f = Focus(1, 4, (20.0, 20.0), 0.8, 400, (10, 10, 20, 20))
    out = tr.update(small, lab, [f])  # another image size: restart, no crash
    assert [t.focus.label for t in out] == [4]


# ------------------------------------------------------------------------------- boundaries


@pytest.mark.parametrize('kw', [
    {'width': 16}, {'iou_min': 1.0}, {'score_smoothing': 1.0}, {'min_response': 0.0},
    {'min_response': 1.0}, {'min_matched': 0.0}, {'min_matched': 1.0},
    {'center_dist_max': 0.0}, {'switch_margin': 0.0}, {'max_brightness_ratio': 1.0},
    {'max_gap_s': 0.5}, {'max_misses': 0}, {'switch_frames': 1}, {'settle_frames': 1},
])
def test_config_accepts_its_boundary_values(kw: dict[str, object]) -> None:
    cfg = TrackerConfig(**kw)  # type: ignore[arg-type]
    assert all(getattr(cfg, k) == v for k, v in kw.items())


@pytest.mark.parametrize('kw, message', [
    ({'width': 15}, r'width must be >= 16, got 15'),
    ({'iou_min': 0.0}, r'iou_min must be in \(0, 1\], got 0.0'),
    ({'score_smoothing': 1.5}, r'score_smoothing must be in \(0, 1\], got 1.5'),
    ({'min_response': -0.1}, r'min_response must be in \[0, 1\], got -0.1'),
    ({'min_matched': 1.1}, r'min_matched must be in \[0, 1\], got 1.1'),
    ({'center_dist_max': -0.1}, r'center_dist_max must be >= 0, got -0.1'),
    ({'switch_margin': -0.1}, r'switch_margin must be >= 0, got -0.1'),
    ({'max_brightness_ratio': 0.99}, r'max_brightness_ratio must be >= 1, got 0.99'),
    ({'max_gap_s': 0.0}, r'max_gap_s must be > 0, got 0.0'),
    ({'max_misses': -1}, r'max_misses must be >= 0, got -1'),
    ({'switch_frames': 0}, r'switch_frames must be >= 1, got 0'),
    ({'settle_frames': 0}, r'settle_frames must be >= 1, got 0'),
])
def test_config_errors_name_the_parameter_and_value(kw: dict[str, object], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        TrackerConfig(**kw)  # type: ignore[arg-type]


def test_estimate_shift_takes_float64_and_uint8_grey() -> None:
    a = texture(1)[20:20 + H, 20:20 + W]
    b = texture(1)[20 - 4:20 - 4 + H, 20 - 6:20 - 6 + W]
    want = estimate_shift(a.astype(np.float32), b.astype(np.float32))
    assert estimate_shift(a.astype(np.float64), b.astype(np.float64)) == want
    a8, b8 = (np.clip(x * 255, 0, 255).astype(np.uint8) for x in (a, b))
    assert estimate_shift(a8, b8) == estimate_shift(a8.astype(np.float32),
                                                    b8.astype(np.float32))


def test_shift_mask_by_more_than_the_image_is_empty() -> None:
    m = np.ones((5, 6), bool)
    for dx, dy in ((7, 0), (-7, 0), (0, 6), (0, -6), (6, 0), (0, 5), (-6, 1)):
        assert not shift_mask(m, dx, dy).any(), (dx, dy)
    assert shift_mask(m, 5, 4).sum() == 1 and shift_mask(m, -5, -4)[0, 0]


def test_tracker_images_subsample_labels_and_area_average_grey() -> None:
    # 640 px wide at width 160: every 4th label from the centre of each 4 x 4 cell; the grey
    # image area-averaged to the same size, in [0, 1].
    rng = np.random.default_rng(0)
    labels = rng.integers(0, 50, (480, 640)).astype(np.int32)
    bgr = rng.integers(0, 256, (480, 640, 3)).astype(np.uint8)
    lab, grey = FocusTracker()._small(bgr, labels)
    np.testing.assert_array_equal(lab, labels[2::4, 2::4])
    want = cv2.resize(cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY), (160, 120),
                      interpolation=cv2.INTER_AREA).astype(np.float32) / 255.0
    assert grey.dtype == np.float32
    np.testing.assert_array_equal(grey, want)


def _focus(label: int, score: float = 0.5) -> Focus:
    return Focus(1, label, (0.0, 0.0), score, 1, (0, 0, 1, 1))


def test_iou_of_track_masks_with_the_foci_regions() -> None:
    lab = np.array([[0, 1, 1], [0, 0, 2]])
    foci = [_focus(1), _focus(2), _focus(3)]  # label 3 is not in the (subsampled) labels
    masks = [lab == 1, lab == 2, np.zeros_like(lab, bool)]
    got = FocusTracker()._iou(lab, foci, masks)
    np.testing.assert_array_equal(got, [[1, 0, 0], [0, 1, 0], [0, 0, 0]])
    assert FocusTracker()._iou(lab, [], masks).shape == (3, 0)
    assert FocusTracker()._iou(lab, foci, []).shape == (0, 3)


def _square(lab: np.ndarray, label: int, y: int, x: int, hh: int, ww: int) -> np.ndarray:
    lab[y:y + hh, x:x + ww] = label
    m = np.zeros(lab.shape, bool)
    m[y:y + hh, x:x + ww] = True
    return m


def _near(lab: np.ndarray, foci: list[Focus], masks: list[np.ndarray],
          match: dict[int, int] | None = None, **kw: float) -> dict[int, int]:
    tr = FocusTracker(TrackerConfig(**kw))  # type: ignore[arg-type]
    return tr._near(lab, foci, masks, [10 + i for i in range(len(masks))], match or {})


def test_centroid_association_size_ratio_and_distance_boundaries() -> None:
    # One-pixel regions one pixel apart: d = 1 / sqrt(2 * 2 / pi) = 0.89 diameters.
    lab = np.zeros((20, 30), np.int64)
    track = np.zeros(lab.shape, bool)
    track[5, 5] = True
    lab[5, 6] = 1
    assert _near(lab, [_focus(1)], [track]) == {0: 10}
    assert _near(lab, [_focus(2)], [track]) == {}  # a label not in the image: skipped
    # Area ratio 2 and 0.5 are similar sizes, 2.01 and 0.49 are not (track: 100 px).
    for area, ok in ((200, True), (50, True), (201, False), (49, False)):
        lab = np.zeros((40, 60), np.int64)
        track = np.zeros(lab.shape, bool)
        track[10:20, 10:20] = True
        lab.ravel()[np.flatnonzero(track.ravel())[:min(area, 100)]] = 1
        extra = area - 100
        if extra > 0:
            lab[20:20 + extra // 10, 10:20] = 1
            lab[30, 10:10 + extra % 10] = 1
        assert int((lab == 1).sum()) == area
        got = _near(lab, [_focus(1)], [track], center_dist_max=5.0)
        assert got == ({0: 10} if ok else {}), area
    # A focus of the wrong size does not stop the search for this track.
    lab = np.zeros((40, 60), np.int64)
    track = _square(np.zeros_like(lab), 1, 10, 10, 10, 10)
    _square(lab, 1, 10, 30, 2, 2)   # 4 px
    _square(lab, 2, 12, 12, 10, 10)  # 100 px, 2 px off
    assert _near(lab, [_focus(1), _focus(2)], [track]) == {1: 10}


def test_centroid_association_distance_at_just_below_and_above_its_limit() -> None:
    lab = np.zeros((60, 60), np.int64)
    track = _square(np.zeros_like(lab), 1, 10, 10, 10, 10)
    _square(lab, 1, 17, 10, 10, 10)  # moved 7 px down (no x offset)
    ty, tx = np.nonzero(track)
    ys, xs = np.nonzero(lab == 1)
    d = math.hypot(xs.sum() / xs.size - tx.mean(), ys.sum() / ys.size - ty.mean()) / \
        math.sqrt(2.0 * (tx.size + xs.size) / math.pi)
    assert 0.5 < d < 1.0
    assert _near(lab, [_focus(1)], [track], center_dist_max=d) == {0: 10}
    assert _near(lab, [_focus(1)], [track], center_dist_max=math.nextafter(d, 0.0)) == {}
    assert _near(lab, [_focus(1)], [track], center_dist_max=0.9 * d) == {}


def test_centroid_association_is_optimal_and_skips_tracks_already_matched() -> None:
    # Tracks A (x = 10) and B (x = 30), foci F0 (x = 28) and F1 (x = 12): the optimal pairs
    # are A-F1 and B-F0, not the input order.
    lab = np.zeros((30, 50), np.int64)
    a = _square(np.zeros_like(lab), 1, 10, 10, 5, 5)
    b = _square(np.zeros_like(lab), 1, 10, 30, 5, 5)
    _square(lab, 1, 10, 28, 5, 5)
    _square(lab, 2, 10, 12, 5, 5)
    assert _near(lab, [_focus(1), _focus(2)], [a, b], center_dist_max=5.0) == {0: 11, 1: 10}
    # A track the IoU step already matched (to focus 0) is not matched again.
    assert _near(lab, [_focus(1), _focus(2)], [a], {0: 10}, center_dist_max=5.0) == {}


def test_stamps_equal_or_exactly_max_gap_apart_do_not_reset() -> None:
    tr = FocusTracker(TrackerConfig(max_gap_s=2.0))
    ids = [{t.focus_id for t in tr.update(*frame({1: 0.9, 2: 0.6}), stamp_s=s)}
           for s in (10.0, 10.0, 12.0, 14.000001)]
    assert ids[0] == ids[1] == ids[2] and ids[3].isdisjoint(ids[2])


def test_state_reports_frame_index_and_shift() -> None:
    tr = FocusTracker()
    assert tr.state == TrackerState()
    tr.update(*frame({1: 0.9, 2: 0.6}))
    assert tr.state.frame == 0 and tr.state.shift_xy == (0.0, 0.0)
    tr.update(*frame({1: 0.9, 2: 0.6}, dx=6, dy=-3))
    assert tr.state.frame == 1
    assert tr.state.shift_xy == pytest.approx((6.0, -3.0), abs=0.3)
    small = cv2.resize(frame({})[0], (80, 60))
    tr.update(small, np.zeros((60, 80), np.int32), [])  # another size: a new start
    assert tr.state.frame == 0


def test_brighter_frame_is_a_scene_change_too() -> None:
    tr = FocusTracker()
    tr.update(*frame({1: 0.9, 2: 0.6}, gain=0.6))
    tr.update(*frame({1: 0.9, 2: 0.6}, gain=1.2))
    assert tr.state.scene_change and tr.state.reasons == ['brightness']


def test_brightness_and_response_thresholds_at_their_values() -> None:
    a, b = frame({1: 0.9, 2: 0.6}), frame({1: 0.9, 2: 0.6}, dx=5, gain=0.8)
    probe = FocusTracker()
    ga, gb = probe._small(a[0], a[1])[1], probe._small(b[0], b[1])[1]
    ratio = max(float(ga.mean()), 1e-3) / max(float(gb.mean()), 1e-3)
    ratio = max(ratio, 1.0 / ratio)
    assert 1.1 < ratio < 1.4

    def reasons(second: tuple = b, **kw: float) -> list[str]:
        tr = FocusTracker(TrackerConfig(**kw))  # type: ignore[arg-type]
        tr.update(*a)
        tr.update(*second)
        return tr.state.reasons
    assert reasons(max_brightness_ratio=ratio, min_response=0.0) == []
    assert reasons(max_brightness_ratio=math.nextafter(ratio, 1.0),
                   min_response=0.0) == ['brightness']
    # A weakly related frame (other texture, same objects): response well inside (0, 1).
    c = frame({1: 0.9, 2: 0.6}, seed=3)
    tr = FocusTracker()
    tr.update(*a)
    tr.update(*c)
    resp = tr.state.response
    assert 0.0 < resp < 0.5
    assert reasons(c, max_brightness_ratio=2.0, min_response=resp) == []
    assert reasons(c, max_brightness_ratio=2.0,
                   min_response=math.nextafter(resp, 1.0)) == ['response']


def test_matched_share_and_its_threshold() -> None:
    def run(min_matched: float) -> TrackerState:
        tr = FocusTracker(TrackerConfig(min_matched=min_matched))
        tr.update(*frame({1: 0.6, 2: 0.2}))
        tr.update(*frame({1: 0.6, 3: 0.5}))  # object 2 (a quarter of the score) is gone
        return tr.state
    share = run(0.3).matched_share
    assert share == pytest.approx(0.6 / 0.8)
    assert run(share).reasons == []
    st = run(math.nextafter(share, 1.0))
    assert st.reasons == ['unmatched'] and st.scene_change
    # Nothing was seen before (or only zero scores): nothing is missing, share 1.
    tr = FocusTracker()
    tr.update(*frame({1: 0.0}))
    tr.update(*frame({}))
    assert tr.state.matched_share == 1.0 and tr.state.reasons == []


def test_without_motion_a_static_scene_matches_with_iou_exactly_one() -> None:
    tr = FocusTracker(TrackerConfig(motion=False, iou_min=1.0, center_dist_max=0.0))
    ids = [{t.focus_id for t in tr.update(*frame({1: 0.9, 2: 0.6, 3: 0.5}))}
           for _ in range(3)]
    assert ids == [{1, 2, 3}] * 3


def test_centroid_association_off_at_zero_distance() -> None:
    # Object 1 turns from a 10 x 10 square into a 4 x 26 bar around the same centroid: IoU
    # 0.24 (< iou_min), distance 0 diameters. center_dist_max = 0 means no second association.
    def ids(center: float) -> int:
        tr = FocusTracker(TrackerConfig(iou_min=0.5, center_dist_max=center))
        out = set()
        for shape in ((40, 50, 40, 50), (43, 47, 32, 58)):
            bgr, labels, _ = frame({})
            y0, y1, x0, x1 = shape
            labels[:] = 0
            labels[y0:y1, x0:x1] = 1
            out |= {t.focus_id for t in tr.update(bgr, labels, [_focus(1, 0.9)])}
        return len(out)
    assert ids(0.0) == 2
    assert ids(0.5) == 1


def test_smoothed_scores_ages_and_restart_after_a_scene_change() -> None:
    tr = FocusTracker(TrackerConfig(score_smoothing=0.5))
    seq = [({1: 0.8}, 1.0), ({1: 0.4, 2: 0.5}, 1.0), ({1: 0.2, 2: 0.5}, 1.0),
           ({1: 0.9, 2: 0.1}, 0.5)]  # the last one: another light, a scene change
    got = []
    for scores, gain in seq:
        out = tr.update(*frame(scores, gain=gain))
        got.append({t.focus.label: (t.smoothed_score, t.age) for t in out})
    assert got[0] == {1: (pytest.approx(0.8), 0)}
    assert got[1] == {1: (pytest.approx(0.6), 1), 2: (pytest.approx(0.5), 0)}
    assert got[2] == {1: (pytest.approx(0.4), 2), 2: (pytest.approx(0.5), 1)}
    assert tr.state.scene_change
    assert got[3] == {1: (pytest.approx(0.9), 3), 2: (pytest.approx(0.1), 2)}


def test_a_track_missed_exactly_max_misses_frames_keeps_its_id() -> None:
    tr = FocusTracker(TrackerConfig(max_misses=2))

    def id1(scores: dict[int, float]) -> int | None:
        return {t.focus.label: t.focus_id for t in tr.update(*frame(scores))}.get(1)
    first_id = id1({1: 0.9, 2: 0.6})
    id1({2: 0.6})  # missed once, then seen again: the miss count restarts
    assert id1({1: 0.9, 2: 0.6}) == first_id
    id1({2: 0.6})
    id1({2: 0.6})  # missed max_misses = 2 frames
    assert id1({1: 0.9, 2: 0.6}) == first_id
    for _ in range(3):  # missed 3 frames: forgotten
        id1({2: 0.6})
    new_id = id1({1: 0.9, 2: 0.6})
    assert new_id is not None and first_id is not None and new_id > first_id


def test_settle_window_is_settle_frames_long() -> None:
    # After the change (another light) the order follows the scores for settle_frames = 2
    # frames, the change frame included; then a lead below the margin is held again.
    cfg = TrackerConfig(switch_margin=0.3, switch_frames=1, settle_frames=2,
                        score_smoothing=1.0)
    tr = FocusTracker(cfg)
    tr.update(*frame({1: 0.9, 2: 0.5}))
    seq = [{1: 0.8, 2: 0.9}, {1: 0.9, 2: 0.8}, {1: 0.8, 2: 0.9}, {1: 0.9, 2: 0.8}]
    firsts = [first(tr.update(*frame(s, gain=0.5)))[0] for s in seq]
    assert firsts == [2, 1, 1, 1]


def test_order_swaps_past_the_margin_over_several_passes_and_not_at_it() -> None:
    cfg = TrackerConfig(switch_margin=0.2, switch_frames=1, score_smoothing=1.0)
    tr = FocusTracker(cfg)
    tr.update(*frame({1: 0.9, 2: 0.5, 3: 0.4}))
    out = tr.update(*frame({1: 0.3, 2: 0.35, 3: 0.9}))  # 3 passes 2, then 1
    assert [t.focus.label for t in out] == [3, 1, 2]
    # A lead of exactly the margin (0.75 = 0.5 + 0.25, exact in binary) is not enough.
    for lead, want in ((0.75, [1, 2]), (math.nextafter(0.75, 1.0), [2, 1])):
        tr = FocusTracker(TrackerConfig(switch_margin=0.25, switch_frames=1,
                                        score_smoothing=1.0))
        tr.update(*frame({1: 0.75, 2: 0.5}))
        out = tr.update(*frame({1: 0.5, 2: lead}))
        assert [t.focus.label for t in out] == want, lead


def test_new_track_with_a_tied_score_enters_after_the_equal_ones() -> None:
    tr = FocusTracker(TrackerConfig(switch_frames=1, score_smoothing=1.0))
    tr.update(*frame({1: 0.5, 2: 0.3}))
    out = tr.update(*frame({1: 0.5, 2: 0.3, 3: 0.5}))
    assert [t.focus.label for t in out] == [1, 3, 2]


def test_first_place_needs_consecutive_frames_and_counts_again_after_a_switch() -> None:
    tr = FocusTracker(TrackerConfig(switch_margin=0.1, switch_frames=2, score_smoothing=1.0))
    lead1, lead2 = {1: 0.9, 2: 0.5}, {1: 0.6, 2: 0.95}
    seq = [lead1, lead2, lead1, lead2, lead2, lead1, lead1]
    firsts = [first(tr.update(*frame(s)))[0] for s in seq]
    # an interrupted lead does not count; after the switch the old first needs 2 frames too
    assert firsts == [1, 1, 1, 1, 2, 2, 1]
