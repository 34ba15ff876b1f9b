"""Robot-experiment analysis of the saliency evaluation: first focus, order, stability.

The paper's robot experiments (Section 5, Fig. 23) ask where the first focus of the
attention-shift sequence lands and how stable the order is as the robot moves, the light changes
or objects are occluded; this module turns per-frame foci (mapped to ground-truth instances)
into those statistics, per sequence and over the stream (for the per-frame order and the order
of :class:`~sdp_ros.algorithms.focus_tracking.FocusTracker`). Pure: no rclpy.
"""
from __future__ import annotations

from collections import Counter
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from sdp_ros.algorithms.bd_saliency import BdResult
from sdp_ros.evaluation.saliency_metrics import ImageScores, aggregate_scores

__all__ = ['RobotFrame', 'focus_instances', 'kendall_tau', 'robot_analysis',
           'stability_analysis']


def focus_instances(result: BdResult, instances: np.ndarray,
                    salient: np.ndarray) -> list[int]:
    """GT instance of every focus of ``result.attention`` (0 = not on a salient object).

    A focus lies on a salient object when more than half of its region's pixels are salient;
    its instance is then the instance id (>= 1) covering most of its salient pixels.
    """
    out = []
    for f in result.attention:
        x, y, w, h = f.bbox_xywh
        m = result.labels[y:y + h, x:x + w] == f.label
        sal = salient[y:y + h, x:x + w][m]
        if sal.size == 0 or sal.mean() <= 0.5:
            out.append(0)
            continue
        ids = instances[y:y + h, x:x + w][m][sal]
        ids = ids[ids > 0]
        out.append(int(np.bincount(ids).argmax()) if ids.size else 0)
    return out


def kendall_tau(order_a: Sequence[int], order_b: Sequence[int]) -> float | None:
    """Kendall tau-a between two orders over their common items (None if < 2 common)."""
    common = [k for k in order_a if k in set(order_b)]
    n = len(common)
    if n < 2:
        return None
    rb = {k: i for i, k in enumerate(order_b)}
    ra = {k: i for i, k in enumerate(order_a)}
    s = 0
    for i in range(n):
        for j in range(i + 1, n):
            a = ra[common[i]] - ra[common[j]]
            b = rb[common[i]] - rb[common[j]]
            s += 1 if a * b > 0 else -1
    return s / (n * (n - 1) / 2)


def _order(instances_per_focus: Sequence[int]) -> list[int]:
    """Distinct GT instances in order of their first focus (non-object foci skipped)."""
    seen: list[int] = []
    for k in instances_per_focus:
        if k > 0 and k not in seen:
            seen.append(k)
    return seen


@dataclass
class RobotFrame:
    """What the robot analysis keeps of one frame and one BD method."""

    sequence: str
    illumination: str | None
    frame_index: int | None
    foci: list[int]  # GT instance per focus
    n_salient_instances: int
    scores: ImageScores
    tracked_foci: list[int] | None = None  # GT instance per focus, tracked order
    tracked_ids: list[int] | None = None  # focus id per focus, tracked order
    focus_scores: list[float] | None = None  # score per focus, per-frame order


def _mean(values: Iterable[float]) -> float | None:
    v = list(values)
    return float(np.mean(v)) if v else None


def _robot_block(frames: Sequence[RobotFrame]) -> dict[str, Any]:
    first = [f.foci[0] if f.foci else 0 for f in frames]
    same = [a > 0 and a == b for a, b in zip(first[:-1], first[1:], strict=True)]
    taus = [kendall_tau(_order(a.foci), _order(b.foci))
            for a, b in zip(frames[:-1], frames[1:], strict=True)]
    taus_ok = [t for t in taus if t is not None]
    found = [len(set(k for k in f.foci if k > 0)) / f.n_salient_instances
             for f in frames if f.n_salient_instances > 0]
    agg = aggregate_scores([f.scores for f in frames])
    return {
        'frames': len(frames),
        'first_focus_on_object': _mean(k > 0 for k in first),
        'first_focus_same_instance': _mean(same),
        'order_kendall_tau': _mean(taus_ok),
        'order_pairs': len(taus_ok),
        'objects_found': _mean(found),
        'mean_foci': _mean(len(f.foci) for f in frames),
        'f_adaptive': agg['f_adaptive'],
        'mae': agg['mae'],
    }


def robot_analysis(frames: Sequence[RobotFrame]) -> dict[str, Any]:
    """Robot-experiment statistics of one method.

    On a Bumblebee-style desk bag (frames tagged ``meta['sequence']`` = ``viewpoint``,
    ``illumination``, ``occlusion``; automatically, or with ``--robot`` for any input with
    instance masks), for each BD variant: where the *first focus* of the attention-shift
    sequence lands and how stable the sequence is, per sequence and overall:

    ``first_focus_on_object``
        share of frames whose first focus lies on a GT salient object (more than half of the
        focus region's pixels salient);
    ``first_focus_same_instance``
        share of consecutive frame pairs (within a sequence) whose first foci lie on the same
        GT instance (the focus's instance = the salient instance covering most of it);
    ``order_kendall_tau``
        mean Kendall tau between the GT-instance orders (instances in order of their first
        focus) of consecutive frames, over the instances both orders contain (pairs with at
        least two common instances; ``order_pairs`` of them);
    ``objects_found``
        mean share of the frame's visible salient instances that some focus lies on;
    ``f_adaptive``, ``mae``
        the dataset metrics restricted to the sequence;
    ``bright_dim_same_first_focus`` (illumination sequence)
        share of viewpoints whose bright and dim frames (``frame_index`` i and
        ``i + ceil(n / 2)``) have their first focus on the same GT instance.

    Also ``overall`` (the first-focus statistics pooled over the sequences) and ``stability``
    (:func:`stability_analysis`).
    """
    by_seq: dict[str, list[RobotFrame]] = {}
    for f in frames:
        by_seq.setdefault(f.sequence, []).append(f)
    out: dict[str, Any] = {'sequences': {}}
    pooled_first, pooled_same, pooled_tau = [], [], []
    for seq, fr in by_seq.items():
        block = _robot_block(fr)
        if seq == 'illumination':
            n_bright = sum(f.illumination == 'bright' for f in fr)
            by_idx = {f.frame_index: f for f in fr if f.frame_index is not None}
            pairs = []
            for i in range(n_bright):
                a, b = by_idx.get(i), by_idx.get(i + n_bright)
                if a is None or b is None or a.illumination != 'bright' or \
                        b.illumination != 'dim':
                    continue
                fa = a.foci[0] if a.foci else 0
                fb = b.foci[0] if b.foci else 0
                pairs.append(fa > 0 and fa == fb)
            block['bright_dim_same_first_focus'] = _mean(pairs)
            block['bright_dim_pairs'] = len(pairs)
            for illum in ('bright', 'dim'):
                sub = [f for f in fr if f.illumination == illum]
                if sub:
                    block[illum] = {k: v for k, v in _robot_block(sub).items()
                                    if k in ('frames', 'first_focus_on_object', 'f_adaptive',
                                             'mae', 'objects_found')}
        out['sequences'][seq] = block
        first = [f.foci[0] if f.foci else 0 for f in fr]
        pooled_first += [k > 0 for k in first]
        pooled_same += [a > 0 and a == b for a, b in zip(first[:-1], first[1:], strict=True)]
        pooled_tau += [t for t in (kendall_tau(_order(a.foci), _order(b.foci))
                                   for a, b in zip(fr[:-1], fr[1:], strict=True))
                       if t is not None]
    out['overall'] = {
        'frames': len(frames),
        'first_focus_on_object': _mean(pooled_first),
        'first_focus_same_instance': _mean(pooled_same),
        'order_kendall_tau': _mean(pooled_tau),
        'order_pairs': len(pooled_tau),
    }
    out['stability'] = stability_analysis(frames)
    return out


def _segments(frames: Sequence[RobotFrame]) -> list[tuple[int, int]]:
    """[start, end) of the runs of frames with the same (sequence, illumination)."""
    cuts = [0] + [i for i in range(1, len(frames))
                  if (frames[i].sequence, frames[i].illumination)
                  != (frames[i - 1].sequence, frames[i - 1].illumination)] + [len(frames)]
    return [(a, b) for a, b in zip(cuts[:-1], cuts[1:], strict=True) if b > a]


def _first(instances: Sequence[int] | None) -> int:
    return int(instances[0]) if instances else 0


def _stream_block(firsts: Sequence[int], targets: Sequence[int | None],
                  segments: Sequence[tuple[int, int]]) -> dict[str, Any]:
    same = [firsts[i] > 0 and firsts[i] == firsts[i + 1]
            for a, b in segments for i in range(a, b - 1)]
    changes = []
    for (a, b), target in zip(segments[1:], targets[1:], strict=True):
        latency = None
        if target is not None:
            latency = next((i - a for i in range(a, b) if firsts[i] == target), None)
        changes.append({'frame': a, 'target': target, 'latency': latency})
    lat = [c['latency'] for c in changes]
    return {
        'static_pairs': len(same),
        'static_same_first': _mean(same),
        'first_focus_on_object': _mean(k > 0 for k in firsts),
        'changes': changes,
        'max_latency': (None if not lat or any(v is None for v in lat)
                        else max(v for v in lat if v is not None)),
    }


def _segment_target(frames: Sequence[RobotFrame]) -> int | None:
    """The GT instance the per-frame model finds most salient over a segment: the highest
    mean over its frames of the instance's score (its best focus's score, 0 when no focus is
    on it); without scores, the instance most often first (ties: the one first earliest)."""
    if all(f.focus_scores is not None for f in frames):
        total: Counter[int] = Counter()
        for f in frames:
            best: dict[int, float] = {}
            for k, sc in zip(f.foci, f.focus_scores or [], strict=True):
                if k > 0:
                    best[k] = max(best.get(k, 0.0), float(sc))
            total.update(best)
        return max(total, key=lambda k: total[k]) if total else None
    firsts = [_first(f.foci) for f in frames]
    votes = Counter(k for k in firsts if k > 0)
    return max(votes, key=lambda k: (votes[k], -firsts.index(k))) if votes else None


def stability_analysis(frames: Sequence[RobotFrame]) -> dict[str, Any]:
    """Static-segment stability and re-target latency of the first focus.

    Treats the frames as one stream, as a robot sees them, cut into *static segments* (runs of
    frames with the same sequence and illumination; the camera may move within one), once for
    the per-frame order and once for the order of
    :class:`~sdp_ros.algorithms.focus_tracking.FocusTracker` run over the stream:
    ``static_same_first`` (share of consecutive pairs within segments whose first focus stays
    on the same GT instance), and per *scene change* (segment boundary) the re-target latency:
    frames from the change until the first focus is on the new segment's target, the GT
    instance the per-frame model finds most salient over that segment (the highest mean of its
    best focus's score, 0 in frames where no focus is on it), 0 = at the change frame, None =
    never in the segment. For the tracker also ``id_kept`` (pairs within segments on the same
    GT instance with the same focus id) and ``id_changed`` (consecutive pairs on different GT
    instances with different ids).

    Parameters
    ----------
    frames : sequence of RobotFrame
        The stream in order; ``tracked_foci`` / ``tracked_ids`` set when a tracker ran.

    Returns
    -------
    dict
        ``segments`` (``[start, end)``, sequence, illumination, target), ``per_frame`` and (if
        tracked) ``tracked``: ``static_same_first``, ``static_pairs``,
        ``first_focus_on_object``, ``changes`` (``frame``, ``target``, ``latency``),
        ``max_latency``; ``tracked`` also ``id_kept``, ``id_changed`` (and their pair counts).
    """
    segments = _segments(frames)
    per_frame = [_first(f.foci) for f in frames]
    targets: list[int | None] = []
    for a, b in segments:
        targets.append(_segment_target(frames[a:b]))
    out: dict[str, Any] = {
        'segments': [{'start': a, 'end': b, 'sequence': frames[a].sequence,
                      'illumination': frames[a].illumination, 'target': t}
                     for (a, b), t in zip(segments, targets, strict=True)],
        'per_frame': _stream_block(per_frame, targets, segments),
    }
    if frames and all(f.tracked_foci is not None for f in frames):
        tracked = [_first(f.tracked_foci) for f in frames]
        block = _stream_block(tracked, targets, segments)
        ids = [f.tracked_ids[0] if f.tracked_ids else 0 for f in frames]
        kept = [ids[i] == ids[i + 1] for a, b in segments for i in range(a, b - 1)
                if tracked[i] > 0 and tracked[i] == tracked[i + 1]]
        changed = [ids[i] != ids[i + 1] for i in range(len(frames) - 1)
                   if tracked[i] > 0 and tracked[i + 1] > 0 and tracked[i] != tracked[i + 1]]
        block.update({'id_kept': _mean(kept), 'id_kept_pairs': len(kept),
                      'id_changed': _mean(changed), 'id_changed_pairs': len(changed)})
        out['tracked'] = block
    return out
