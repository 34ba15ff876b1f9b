"""Stable attention over time: foci associated across frames, hysteresis on the order, ids.

Pure module (no rclpy). The attention-shift order of
:func:`sdp_ros.algorithms.bd_saliency.compute_saliency` is computed frame by frame; on a video
stream two objects of similar saliency swap places from one frame to the next, so a robot acting
on "the first focus" would re-target often (measured: ``docs/results/saliency.md``).
:class:`FocusTracker` turns the per-frame orders into a stable one:

1. **Ego-motion.** The global image shift between the previous and the current frame is
   estimated by phase correlation of the grey images at the tracker's width
   (:func:`cv2.phaseCorrelate`, Hanning window); the previous foci's masks are shifted by it,
   so that a panning or turning camera does not break the association.
2. **Association.** Every current focus is matched to at most one track by the intersection
   over union of its region with the track's last (shifted) region, optimally
   (:func:`scipy.optimize.linear_sum_assignment`) among the pairs with IoU >= ``iou_min``;
   what is left is matched by centroid distance (at most ``center_dist_max`` region diameters,
   similar areas), for regions that parallax or a different segmentation moved.
   A matched focus keeps the track's **id**; an unmatched one starts a new track with a new
   id (ids increase and are never reused); a track missed for more than ``max_misses``
   frames is forgotten (until then a focus over its last region takes its id again).
3. **Hysteresis on the order.** Each track's score is smoothed,
   ``s <- (1 - a) s + a score`` (``a`` = ``score_smoothing``). Tracks that were ordered in the
   previous frame keep their relative order unless the lower one's smoothed score exceeds the
   upper one's by more than ``switch_margin``; the first place changes hands only after the
   first track has been passed so in ``switch_frames`` consecutive frames (or at once when it
   is not seen). New tracks enter at the place of their smoothed score.
4. **Scene change.** When the scene really changes (less than ``min_matched`` of the
   previous foci's smoothed score found again, a phase-correlation response below
   ``min_response`` = the frames are not related by a shift, or the mean brightness changing by
   more than a factor ``max_brightness_ratio``), the smoothed scores restart from the current
   ones and for ``settle_frames`` frames (the change frame included) the order is that of the
   smoothed scores, without hysteresis: the tracker re-targets on a few frames of evidence
   instead of holding a stale order or locking onto the first frame after the change.

The tracker's input is what the saliency model returns (full-resolution label image, foci with
their region label), so it runs behind any variant; everything is done at ``width`` pixels.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
import math

import cv2
import numpy as np
from scipy.optimize import linear_sum_assignment

from sdp_ros.algorithms.bd_saliency import Focus
from sdp_ros.algorithms.params import param

__all__ = ['FocusTracker', 'TrackedFocus', 'TrackerConfig', 'TrackerState', 'estimate_shift',
           'shift_mask']


@dataclass(frozen=True)
class TrackerConfig:
    """Parameters of :class:`FocusTracker`.

    Every field is a ROS parameter of ``saliency_node`` (as ``track_<field>``); its
    description (the ``param`` declaration below) is its documentation.
    """

    width: int = param(
        160, "width of the tracker's images (labels subsampled, grey image area-averaged), "
        'pixels', min=16, max=4096)
    iou_min: float = param(
        0.2, 'smallest region IoU (after the shift) associating a focus with a track, (0, 1]',
        min=0.0, max=1.0)
    center_dist_max: float = param(
        1.0, 'then, for what the IoU left unmatched: centroids (after the shift) at most this '
        'many equivalent region diameters apart, areas within a factor 2 (0 = off)',
        min=0.0, max=100.0)
    max_misses: int = param(
        2, 'frames a track survives unseen (a focus over its last region takes its id again)',
        min=0, max=1000)
    score_smoothing: float = param(
        0.5, 'a, weight of the current score in the smoothed score s <- (1 - a) s + a score, '
        '(0, 1] (1 = no smoothing)', min=0.0, max=1.0)
    switch_margin: float = param(
        0.2, 'smoothed-score lead (scores in [0, 1]) a lower focus needs to pass a higher one',
        min=0.0, max=1.0)
    switch_frames: int = param(
        2, 'consecutive frames a challenger must lead the first focus by switch_margin before '
        'it takes the first place', min=1, max=1000)
    motion: bool = param(
        True, 'compensate the global image shift (phase correlation) before associating')
    min_response: float = param(
        0.05, 'phase-correlation peak below which the frames count as unrelated (scene '
        'change), [0, 1]', min=0.0, max=1.0)
    min_matched: float = param(
        0.3, "scene change when less than this share of the previous foci's smoothed score is "
        'matched again, [0, 1]', min=0.0, max=1.0)
    max_brightness_ratio: float = param(
        1.25, 'scene change when the mean grey level changes by more than this factor',
        min=1.0, max=100.0)
    settle_frames: int = param(
        3, 'frames after a scene change (the change frame included) in which the order follows '
        'the restarted smoothed scores without hysteresis', min=1, max=1000)
    max_gap_s: float = param(
        2.0, 'a larger stamp gap, or time going back (a bag restarting), restarts the tracker, '
        's', min=0.001, max=3600.0)

    def __post_init__(self) -> None:
        if self.width < 16:
            raise ValueError(f'width must be >= 16, got {self.width}')
        for name in ('iou_min', 'score_smoothing'):
            v = getattr(self, name)
            if not (math.isfinite(v) and 0.0 < v <= 1.0):
                raise ValueError(f'{name} must be in (0, 1], got {v}')
        for name in ('min_response', 'min_matched'):
            v = getattr(self, name)
            if not (math.isfinite(v) and 0.0 <= v <= 1.0):
                raise ValueError(f'{name} must be in [0, 1], got {v}')
        if not (math.isfinite(self.center_dist_max) and self.center_dist_max >= 0.0):
            raise ValueError(f'center_dist_max must be >= 0, got {self.center_dist_max}')
        if not (math.isfinite(self.switch_margin) and self.switch_margin >= 0.0):
            raise ValueError(f'switch_margin must be >= 0, got {self.switch_margin}')
        if not (math.isfinite(self.max_brightness_ratio) and self.max_brightness_ratio >= 1.0):
            raise ValueError(f'max_brightness_ratio must be >= 1, got {self.max_brightness_ratio}')
        if not (math.isfinite(self.max_gap_s) and self.max_gap_s > 0.0):
            raise ValueError(f'max_gap_s must be > 0, got {self.max_gap_s}')
        for name, lo in (('max_misses', 0), ('switch_frames', 1), ('settle_frames', 1)):
            if getattr(self, name) < lo:
                raise ValueError(f'{name} must be >= {lo}, got {getattr(self, name)}')


@dataclass(frozen=True)
class TrackedFocus:
    """A focus in the tracked attention order.

    Attributes
    ----------
    focus : Focus
        The frame's focus, with ``rank`` set to its place in the tracked order (1 = first).
    focus_id : int
        Stable id (>= 1): the same id in two frames means the same tracked region.
    smoothed_score : float
        The track's smoothed score, [0, 1].
    age : int
        Frames since the track was first seen (0 = new in this frame).
    """

    focus: Focus
    focus_id: int
    smoothed_score: float
    age: int


@dataclass
class _Track:
    track_id: int
    mask: np.ndarray
    score: float
    born: int
    misses: int = 0


@dataclass
class TrackerState:
    """What :meth:`FocusTracker.update` reports about the last frame (for diagnostics)."""

    frame: int = 0
    shift_xy: tuple[float, float] = (0.0, 0.0)
    response: float = 1.0
    matched_share: float = 1.0
    scene_change: bool = False
    reasons: list[str] = field(default_factory=list)


def estimate_shift(prev: np.ndarray, cur: np.ndarray) -> tuple[tuple[float, float], float]:
    """Global translation of ``cur`` relative to ``prev`` and the phase-correlation peak.

    Parameters
    ----------
    prev, cur : (h, w) float32
        Grey images of one size.

    Returns
    -------
    (dx, dy), response
        Content at ``(x, y)`` in ``prev`` is at ``(x + dx, y + dy)`` in ``cur`` (pixels);
        ``response`` in [0, 1] is the normalised correlation peak (near 1 for a pure shift).
    """
    win = cv2.createHanningWindow((prev.shape[1], prev.shape[0]), cv2.CV_32F)
    # Copies: OpenCV multiplies the window into its inputs in place.
    (dx, dy), response = cv2.phaseCorrelate(np.array(prev, np.float32),
                                            np.array(cur, np.float32), win)
    return (float(dx), float(dy)), float(response)


def shift_mask(mask: np.ndarray, dx: int, dy: int) -> np.ndarray:
    """``mask`` moved by (dx, dy) pixels; what leaves the image is lost, what enters is False."""
    h, w = mask.shape
    out = np.zeros_like(mask)
    if abs(dx) >= w or abs(dy) >= h:
        return out
    ys, yd = (slice(0, h - dy), slice(dy, h)) if dy >= 0 else (slice(-dy, h), slice(0, h + dy))
    xs, xd = (slice(0, w - dx), slice(dx, w)) if dx >= 0 else (slice(-dx, w), slice(0, w + dx))
    out[yd, xd] = mask[ys, xs]
    return out


class FocusTracker:
    """Stable attention order and focus ids over a stream (see the module docstring).

    Examples
    --------
    >>> tracker = FocusTracker()
    >>> for bgr, depth in stream:                               # doctest: +SKIP
    ...     res = compute_saliency(bgr, depth)
    ...     for t in tracker.update(bgr, res.labels, res.attention):
    ...         print(t.focus.rank, t.focus_id)
    """

    def __init__(self, cfg: TrackerConfig | None = None) -> None:
        self.cfg = TrackerConfig() if cfg is None else cfg
        self.reset()

    def reset(self) -> None:
        """Forget every track (ids keep increasing)."""
        self._tracks: dict[int, _Track] = {}
        self._order: list[int] = []  # track ids in the last output order
        self._beaten = 0  # consecutive frames the first track has been passed
        self._grey: np.ndarray | None = None
        self._stamp: float | None = None
        self._settle = 0
        self._frame = 0
        self.state = TrackerState()
        if not hasattr(self, '_next_id'):
            self._next_id = 1

    # ------------------------------------------------------------------ helpers
    def _small(self, bgr: np.ndarray, labels: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        h, w = labels.shape
        step = max(1, math.ceil(w / self.cfg.width))
        lab = np.ascontiguousarray(labels[step // 2::step, step // 2::step])
        grey = cv2.cvtColor(np.asarray(bgr), cv2.COLOR_BGR2GRAY)
        grey = cv2.resize(grey, (lab.shape[1], lab.shape[0]),
                          interpolation=cv2.INTER_AREA).astype(np.float32) / 255.0
        return lab, grey

    def _iou(self, lab: np.ndarray, foci: list[Focus], masks: list[np.ndarray]) -> np.ndarray:
        """(tracks, foci) IoU of the (shifted) track masks with the foci's regions."""
        if not masks or not foci:
            return np.zeros((len(masks), len(foci)))
        n_lab = int(lab.max()) + 1
        ids = np.array([f.label for f in foci], np.int64)
        ok = ids < n_lab
        area_lab = np.bincount(lab.ravel(), minlength=n_lab)
        area_f = np.where(ok, area_lab[np.minimum(ids, n_lab - 1)], 0).astype(np.float64)
        out = np.zeros((len(masks), len(foci)))
        for t, m in enumerate(masks):
            inter_lab = np.bincount(lab[m], minlength=n_lab)
            inter = np.where(ok, inter_lab[np.minimum(ids, n_lab - 1)], 0).astype(np.float64)
            union = float(m.sum()) + area_f - inter
            out[t] = np.divide(inter, union, out=np.zeros_like(inter), where=union > 0)
        return out

    def _near(self, lab: np.ndarray, foci: list[Focus], masks: list[np.ndarray],
              track_ids: list[int], match: dict[int, int]) -> dict[int, int]:
        """Second association of the foci and tracks left over by the IoU matching: by
        centroid distance (after the shift) in units of the regions' equivalent diameter, for
        regions of similar size (area ratio <= 2). A part that parallax or a different
        segmentation moved off its last region is still the same object."""
        left_f = [k for k in range(len(foci)) if k not in match]
        used = set(match.values())
        left_t = [i for i, t in enumerate(track_ids) if t not in used and masks[i].any()]
        if not left_f or not left_t:
            return {}
        n_lab = int(lab.max()) + 1
        ys, xs = np.indices(lab.shape)
        flat = lab.ravel()
        area = np.bincount(flat, minlength=n_lab).astype(np.float64)
        cx = np.bincount(flat, weights=xs.ravel(), minlength=n_lab) / np.maximum(area, 1.0)
        cy = np.bincount(flat, weights=ys.ravel(), minlength=n_lab) / np.maximum(area, 1.0)
        cost = np.full((len(left_t), len(left_f)), np.inf)
        for a, i in enumerate(left_t):
            ty, tx = np.nonzero(masks[i])
            at = float(tx.size)
            for b, k in enumerate(left_f):
                lbl = foci[k].label
                if lbl >= n_lab or area[lbl] == 0 or not 0.5 <= area[lbl] / at <= 2.0:
                    continue
                diam = math.sqrt(2.0 * (at + area[lbl]) / math.pi)  # mean equivalent diameter
                d = math.hypot(cx[lbl] - tx.mean(), cy[lbl] - ty.mean()) / diam
                if d <= self.cfg.center_dist_max:
                    cost[a, b] = d
        if not np.isfinite(cost).any():
            return {}
        rows, cols = linear_sum_assignment(np.where(np.isfinite(cost), cost, 1e9))
        return {left_f[c]: track_ids[left_t[r]] for r, c in zip(rows, cols, strict=True)
                if np.isfinite(cost[r, c])}

    # ------------------------------------------------------------------ update
    def update(self, bgr: np.ndarray, labels: np.ndarray, foci: list[Focus],
               stamp_s: float | None = None) -> list[TrackedFocus]:
        """Associate this frame's foci and return them in the tracked order.

        Parameters
        ----------
        bgr : (H, W, 3) uint8
            The frame's colour image (for the ego-motion and brightness).
        labels : (H, W) int
            The frame's region labels (:attr:`BdResult.labels`).
        foci : list of Focus
            The frame's attention order (:attr:`BdResult.attention`).
        stamp_s : float, optional
            Frame time, seconds; a gap > ``max_gap_s`` or going backwards resets the tracker.

        Returns
        -------
        list of TrackedFocus
            Every focus of ``foci`` once, in the tracked order (``focus.rank`` 1, 2, ...).
        """
        cfg = self.cfg
        if stamp_s is not None and self._stamp is not None and (
                stamp_s < self._stamp or stamp_s - self._stamp > cfg.max_gap_s):
            self.reset()
        self._stamp = stamp_s
        lab, grey = self._small(bgr, labels)
        state = TrackerState(frame=self._frame)
        if self._grey is not None and self._grey.shape != grey.shape:
            self.reset()
            state = TrackerState(frame=self._frame)
        dx = dy = 0
        prev_grey = self._grey
        if prev_grey is not None:
            if cfg.motion:
                (sx, sy), state.response = estimate_shift(prev_grey, grey)
                state.shift_xy = (sx, sy)
                dx, dy = int(round(sx)), int(round(sy))
            mean_prev, mean_cur = float(prev_grey.mean()), float(grey.mean())
            ratio = max(mean_prev, 1e-3) / max(mean_cur, 1e-3)
            if max(ratio, 1.0 / ratio) > cfg.max_brightness_ratio:
                state.reasons.append('brightness')
            if cfg.motion and state.response < cfg.min_response:
                state.reasons.append('response')
        self._grey = grey

        track_ids = list(self._tracks)
        masks = [shift_mask(self._tracks[t].mask, dx, dy) for t in track_ids]
        iou = self._iou(lab, foci, masks)
        match: dict[int, int] = {}  # focus index -> track id
        if iou.size:
            rows, cols = linear_sum_assignment(-iou)
            for r_, c_ in zip(rows, cols, strict=True):
                if iou[r_, c_] >= cfg.iou_min:
                    match[int(c_)] = track_ids[int(r_)]
        if cfg.center_dist_max > 0:
            match.update(self._near(lab, foci, masks, track_ids, match))
        prev_visible = [t for t in self._order if t in self._tracks]
        total = sum(self._tracks[t].score for t in prev_visible)
        found = sum(self._tracks[t].score for t in prev_visible if t in match.values())
        state.matched_share = found / total if total > 0 else 1.0
        if prev_visible and state.matched_share < cfg.min_matched:
            state.reasons.append('unmatched')
        state.scene_change = bool(state.reasons) and prev_grey is not None
        if state.scene_change:
            self._settle = cfg.settle_frames
        settling = self._settle > 0

        # Update / create tracks.
        seen: dict[int, int] = {}  # track id -> focus index
        for k, f in enumerate(foci):
            mask = lab == f.label
            tid = match.get(k)
            if tid is None:
                tid = self._next_id
                self._next_id += 1
                self._tracks[tid] = _Track(tid, mask, float(f.score), self._frame)
            else:
                tr = self._tracks[tid]
                a = 1.0 if state.scene_change else cfg.score_smoothing
                tr.score = (1.0 - a) * tr.score + a * float(f.score)
                tr.mask, tr.misses = mask, 0
            seen[tid] = k
        for tid in list(self._tracks):
            if tid not in seen:
                tr = self._tracks[tid]
                tr.misses += 1
                tr.mask = shift_mask(tr.mask, dx, dy)
                if tr.misses > cfg.max_misses:
                    del self._tracks[tid]

        order = self._ordered(list(seen), settling)
        self._order = order
        self._settle = max(0, self._settle - 1)
        self._frame += 1
        self.state = state
        out = []
        for rank, tid in enumerate(order, start=1):
            tr = self._tracks[tid]
            out.append(TrackedFocus(focus=replace(foci[seen[tid]], rank=rank), focus_id=tid,
                                    smoothed_score=float(tr.score),
                                    age=self._frame - 1 - tr.born))
        return out

    def _ordered(self, visible: list[int], settling: bool) -> list[int]:
        """Order of the visible tracks, with hysteresis unless ``settling``."""
        cfg = self.cfg
        score = {t: self._tracks[t].score for t in visible}
        by_score = sorted(visible, key=lambda t: -score[t])
        if settling or not self._order:
            self._beaten = 0
            return by_score
        # Previous order of the tracks still visible, then adjacent swaps only past the margin.
        kept = [t for t in self._order if t in score]
        order = list(kept)
        changed = True
        while changed:
            changed = False
            for i in range(len(order) - 1):
                if score[order[i + 1]] > score[order[i]] + cfg.switch_margin:
                    order[i], order[i + 1] = order[i + 1], order[i]
                    changed = True
        # New tracks enter at the place of their score.
        for t in by_score:
            if t not in kept:
                pos = next((i for i, u in enumerate(order) if score[u] < score[t]), len(order))
                order.insert(pos, t)
        # The first place changes hands only after the first track has been passed in
        # switch_frames consecutive frames (by whichever track: a challenger whose region is
        # segmented differently every frame gets a new track each time, and still counts).
        first_prev = self._order[0] if self._order else None
        if first_prev in score and order and order[0] != first_prev:
            self._beaten += 1
            if self._beaten < cfg.switch_frames:
                order.remove(first_prev)
                order.insert(0, first_prev)
            else:
                self._beaten = 0
        else:
            self._beaten = 0
        return order
