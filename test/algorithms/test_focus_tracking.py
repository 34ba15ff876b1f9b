"""Tests of sdp_ros.algorithms.focus_tracking (stable attention order and focus ids)."""
from __future__ import annotations

import cv2
import numpy as np
import pytest

from sdp_ros.algorithms.bd_saliency import Focus
from sdp_ros.algorithms.focus_tracking import (
    FocusTracker,
    TrackerConfig,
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
