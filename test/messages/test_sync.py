"""Tests of sdp_ros.messages.sync without any ROS graph (as message_filters' own tests do)."""
from __future__ import annotations

import threading
import time
from typing import Any

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest

from sdp_ros.messages.sync import (
    ApproximateTimeSynchronizer,
    LatestSlot,
    LatestValue,
    ThrottledWarner,
)

MS = 1_000_000  # ns
PERIOD = 33 * MS  # ~30 Hz


class Recorder:
    def __init__(self) -> None:
        self.sets: list[tuple[Any, ...]] = []

    def __call__(self, items: tuple[Any, ...]) -> None:
        self.sets.append(items)


def make_sync(n: int = 2, **kw: Any) -> tuple[ApproximateTimeSynchronizer, Recorder]:
    rec = Recorder()
    return ApproximateTimeSynchronizer(n, callback=rec, **kw), rec


def feed(sync: ApproximateTimeSynchronizer, events: list[tuple[int, int, Any]]) -> None:
    for stream, stamp, item in events:
        sync.add(stream, stamp, item)


def conserved(sync: ApproximateTimeSynchronizer) -> bool:
    s = sync.stats
    accounted = (sync.n_streams * s['emitted'] + s['dropped_queue_full'] + s['dropped_unmatched']
                 + s['dropped_out_of_order'] + s['dropped_reset'] + sum(sync.queue_lengths()))
    return accounted == s['received']


def stream_events(n_frames: int, jitter_ms: float, drop_p: float, seed: int,
                  n_streams: int = 2, period: int = PERIOD) -> list[tuple[int, int, Any]]:
    """Frame k on every stream at k * period (+ jitter), items (stream, k), arrival by stamp."""
    rng = np.random.default_rng(seed)
    events = []
    for k in range(n_frames):
        for s in range(n_streams):
            if rng.random() < drop_p:
                continue
            j = 0 if s == 0 else int(rng.uniform(-jitter_ms, jitter_ms) * MS)
            events.append((s, 10**12 + k * period + j, (s, k)))
    events.sort(key=lambda e: e[1])
    return events


def true_pairs(sets: list[tuple[Any, ...]]) -> int:
    return sum(len({k for _, k in items}) == 1 for items in sets)


# ------------------------------------------------------------------ pairing quality


def test_perfect_pairs_all_emitted_immediately() -> None:
    sync, rec = make_sync(slop_s=0.01)
    for k in range(100):
        sync.add(0, k * PERIOD, ('c', k))
        assert len(rec.sets) == k  # colour alone waits
        sync.add(1, k * PERIOD, ('d', k))
        assert rec.sets[-1] == (('c', k), ('d', k))  # emitted without waiting for more
    assert sync.stats['emitted'] == 100
    assert sync.stats['dropped_unmatched'] == sync.stats['dropped_queue_full'] == 0
    assert conserved(sync)


def test_jitter_20ms_with_slop_50ms() -> None:
    # 10 Hz so that +-20 ms jitter never reorders a stream (slop = half the period).
    sync, rec = make_sync(slop_s=0.05)
    feed(sync, stream_events(300, jitter_ms=20, drop_p=0.0, seed=1, period=100 * MS))
    assert len(rec.sets) >= 299  # the last pair may wait for one more message
    assert true_pairs(rec.sets) == len(rec.sets)
    assert conserved(sync)


@pytest.mark.parametrize('seed', [3, 4, 5])
@pytest.mark.parametrize('min_period_s', [0.0, 0.025])
def test_ten_percent_drops_on_either_stream(seed: int, min_period_s: float) -> None:
    # 30 Hz, +-10 ms jitter, slop 30 ms: frame k of one stream is often within the slop of
    # frame k+-1 of the other, so a dropped partner invites a false pair.
    events = stream_events(2000, jitter_ms=10, drop_p=0.1, seed=seed)
    present: dict[int, set[int]] = {}
    for s, _, (_, k) in events:
        present.setdefault(k, set()).add(s)
    available = sum(len(v) == 2 for v in present.values())
    sync, rec = make_sync(slop_s=0.03, min_period_s=min_period_s)
    feed(sync, events)
    assert true_pairs(rec.sets) >= 0.99 * len(rec.sets)
    assert true_pairs(rec.sets) >= 0.98 * available
    assert sync.stats['dropped_unmatched'] > 0  # singles were dropped, not kept forever
    assert conserved(sync)


def test_smallest_spread_set_is_chosen() -> None:
    # d0 is within slop of c0 but d1 is a much better match for c1 and c0 has no better partner.
    sync, rec = make_sync(slop_s=0.05)
    feed(sync, [(0, 0, 'c0'), (1, 30 * MS, 'd1'), (0, 31 * MS, 'c1'), (1, 64 * MS, 'd2'),
                (0, 64 * MS, 'c2')])
    assert rec.sets[0] == ('c1', 'd1')
    assert rec.sets[1] == ('c2', 'd2')
    assert sync.stats['dropped_unmatched'] == 1  # c0


def test_reordering_within_queue() -> None:
    # Stream 1 arrives with neighbouring messages swapped while stream 0 lags by 3 frames, so
    # the late message is still useful when it arrives: it is inserted in stamp order.
    events = stream_events(200, jitter_ms=5, drop_p=0.0, seed=7)
    delayed = [(s, t, it, t + (3 * PERIOD if s == 0 else 0)) for s, t, it in events]
    s1 = [i for i, e in enumerate(delayed) if e[0] == 1]
    for a, b in zip(s1[0::2], s1[1::2], strict=False):
        (sa, ta, ia, _), (sb, tb, ib, _) = delayed[a], delayed[b]
        delayed[a], delayed[b] = (sa, ta, ia, tb), (sb, tb, ib, ta)  # swap arrival times
    delayed.sort(key=lambda e: e[3])
    sync, rec = make_sync(slop_s=0.015)
    feed(sync, [(s, t, it) for s, t, it, _ in delayed])
    assert true_pairs(rec.sets) == len(rec.sets)
    assert len(rec.sets) >= 199
    assert sync.stats['dropped_out_of_order'] == 0
    assert conserved(sync)


def test_duplicate_of_emitted_is_dropped_older_one_starts_a_new_timeline() -> None:
    sync, rec = make_sync(slop_s=0.01)
    feed(sync, [(0, 100 * MS, 'c1'), (1, 100 * MS, 'd1')])
    assert len(rec.sets) == 1
    sync.add(1, 100 * MS, 'd1-dup')  # re-published duplicate: dropped, no reset
    assert sync.stats['dropped_out_of_order'] == 1 and sync.stats['time_resets'] == 0
    assert sync.queue_lengths() == [0, 0]
    sync.add(1, 90 * MS, 'd0')  # 10 ms before the last pair: time went back
    assert sync.stats['time_resets'] == 1 and sync.queue_lengths() == [0, 1]
    sync.add(0, 90 * MS, 'c0')
    assert rec.sets[-1] == ('c0', 'd0')
    assert sync.stats['dropped_out_of_order'] == 1
    assert conserved(sync)


@pytest.mark.parametrize('bag_s', [0.3, 0.9, 1.7])
def test_loop_of_a_short_bag_resets_whatever_the_jump(bag_s: float) -> None:
    # A bag looped by the player: the stamps go back by the bag's length (0.9 s for the
    # saliency_node report, under the old 1 s threshold) and the second pass pairs again.
    sync, rec = make_sync(slop_s=0.01)
    n = int(bag_s * 1e9) // PERIOD
    one = [(s, 10**12 + k * PERIOD, (s, k)) for k in range(n) for s in (0, 1)]
    feed(sync, one + one)
    assert sync.stats['time_resets'] == 1
    assert len(rec.sets) == 2 * n
    assert rec.sets[n:] == rec.sets[:n]
    assert sync.stats['dropped_out_of_order'] == 0
    assert conserved(sync)


def test_depth_lagging_the_colour_does_not_reset() -> None:
    # Per-stream rule: depth arriving later than colour (older stamps than the newest colour)
    # is normal and never resets.
    sync, rec = make_sync(slop_s=0.01)
    events = [(0, 10**12 + k * PERIOD, k) for k in range(10)]
    events += [(1, 10**12 + k * PERIOD, -k) for k in range(10)]
    feed(sync, events)
    assert sync.stats['time_resets'] == 0
    assert len(rec.sets) == 10


def test_exact_sync_requires_equal_stamps() -> None:
    sync, rec = make_sync(slop_s=0.1, exact_sync=True)
    feed(sync, [(0, 1000, 'a'), (1, 1001, 'x'), (0, 2000, 'b'), (1, 2000, 'y'),
                (1, 3000, 'z'), (0, 2999, 'c'), (0, 3000, 'd')])
    assert rec.sets == [('b', 'y'), ('d', 'z')]
    assert conserved(sync)


def test_three_streams() -> None:
    events = stream_events(100, jitter_ms=5, drop_p=0.0, seed=11, n_streams=3)
    sync, rec = make_sync(3, slop_s=0.015)
    feed(sync, events)
    assert len(rec.sets) >= 99
    assert all(len({k for _, k in items}) == 1 for items in rec.sets)
    assert all([s for s, _ in items] == [0, 1, 2] for items in rec.sets)


# ------------------------------------------------------------------ memory, time jumps, API


def test_bounded_queues_under_burst() -> None:
    sync, rec = make_sync(queue_size=5, slop_s=0.01)
    for k in range(1000):
        sync.add(0, k * PERIOD, k)
    assert sync.queue_lengths() == [5, 0]
    assert sync.stats['dropped_queue_full'] == 995
    sync.add(1, 999 * PERIOD, 'd')
    assert rec.sets == [(999, 'd')]
    assert conserved(sync)


def test_backwards_time_resets_and_pairing_resumes() -> None:
    sync, rec = make_sync(slop_s=0.01)
    base = 10**12
    loop = [(s, k * PERIOD, (s, k)) for k in range(60) for s in (0, 1)]
    feed(sync, [(s, base + t, it) for s, t, it in loop])
    assert len(rec.sets) == 60
    sync.add(0, base + 60 * PERIOD, 'c-old-timeline')  # queued when the bag loops
    feed(sync, [(s, base - 3 * 10**9 + t, it) for s, t, it in loop])  # stamps jump back 3 s
    assert sync.stats['time_resets'] == 1
    assert sync.stats['dropped_reset'] == 1  # the queued old-timeline message
    assert len(rec.sets) == 120  # pairing resumed on the new timeline
    assert all(items[0] == (0, k) and items[1] == (1, k)
               for k, items in enumerate(rec.sets[60:]))
    assert conserved(sync)


def test_small_backwards_steps_before_any_pair_do_not_reset() -> None:
    sync, _ = make_sync(slop_s=0.01)
    sync.add(0, 2 * 10**9, 'a')
    sync.add(0, 2 * 10**9 - 900 * MS, 'b')  # 0.9 s back, nothing paired yet: kept, no reset
    assert sync.stats['time_resets'] == 0 and sync.queue_lengths() == [2, 0]


def test_slop_can_change_at_run_time_and_validation() -> None:
    sync, rec = make_sync(slop_s=0.001)
    feed(sync, [(0, 0, 'a'), (1, 5 * MS, 'b')])
    assert rec.sets == []
    sync.slop_s = 0.01
    assert sync.slop_s == pytest.approx(0.01)
    feed(sync, [(0, 100 * MS, 'c'), (1, 105 * MS, 'd')])
    assert rec.sets == []  # waits: the next colour message could be closer to d
    sync.add(0, 133 * MS, 'c2')
    assert rec.sets == [('c', 'd')]
    for bad in (-0.1, float('nan'), float('inf')):
        with pytest.raises(ValueError):
            sync.slop_s = bad
    with pytest.raises(ValueError):
        sync.add(2, 0, 'x')
    with pytest.raises(ValueError):
        ApproximateTimeSynchronizer(0)
    with pytest.raises(ValueError):
        ApproximateTimeSynchronizer(2, queue_size=0)


def test_min_period_emits_without_waiting_for_next_message() -> None:
    sync, rec = make_sync(slop_s=0.02, min_period_s=0.025)
    feed(sync, [(0, 100 * MS, 'c'), (1, 105 * MS, 'd')])
    assert rec.sets == [('c', 'd')]  # next colour >= 125 ms cannot beat a 5 ms spread
    # But if the bound allows a better partner, it still waits.
    sync2, rec2 = make_sync(slop_s=0.02, min_period_s=0.002)
    feed(sync2, [(0, 100 * MS, 'c'), (1, 105 * MS, 'd')])
    assert rec2.sets == []
    sync2.add(0, 104 * MS, 'c-better')
    assert rec2.sets == [('c-better', 'd')]
    with pytest.raises(ValueError):
        ApproximateTimeSynchronizer(2, min_period_s=[0.1])
    with pytest.raises(ValueError):
        ApproximateTimeSynchronizer(2, min_period_s=-1.0)


def test_without_callback_sets_are_drained() -> None:
    sync = ApproximateTimeSynchronizer(2, slop_s=0.01)
    feed(sync, [(0, 0, 'a'), (1, 0, 'b'), (0, PERIOD, 'c'), (1, PERIOD, 'd')])
    assert sync.drain() == [('a', 'b'), ('c', 'd')]
    assert sync.drain() == []


def test_unorderable_items_are_fine() -> None:
    sync, rec = make_sync(slop_s=0.01)
    a, b = object(), {'x': 1}
    feed(sync, [(0, 5, a), (0, 5, b), (1, 5, 'd')])  # equal stamps never compare items
    assert rec.sets == [(a, 'd')]


@settings(max_examples=200, deadline=None, derandomize=True, database=None)
@given(
    n=st.integers(1, 3),
    slop_ms=st.integers(0, 60),
    queue_size=st.integers(1, 6),
    exact=st.booleans(),
    min_period_ms=st.sampled_from([0, 5, 30]),
    events=st.lists(st.tuples(st.integers(0, 2), st.integers(0, 3000)), max_size=80),
)
def test_property_never_farther_than_slop(n: int, slop_ms: int, queue_size: int, exact: bool,
                                          min_period_ms: int,
                                          events: list[tuple[int, int]]) -> None:
    sync, rec = make_sync(n, slop_s=slop_ms / 1000, queue_size=queue_size, exact_sync=exact,
                          min_period_s=min_period_ms / 1000)
    for i, (s, t_ms) in enumerate(events):
        if s < n:
            sync.add(s, t_ms * MS, (s, t_ms * MS, i))
        assert max(sync.queue_lengths()) <= queue_size
    limit = 0 if exact else slop_ms * MS
    seen = set()
    last = [-1] * n
    resets = sync.stats['time_resets']
    for items in rec.sets:
        stamps = [t for _, t, _ in items]
        assert [s for s, _, _ in items] == list(range(n))
        assert max(stamps) - min(stamps) <= limit
        for s, t, i in items:
            assert i not in seen  # every message emitted at most once
            seen.add(i)
            if not resets:
                assert t > last[s]  # per stream, sets come out in time order
                last[s] = t
    assert conserved(sync)


# ------------------------------------------------------------------ LatestValue / LatestSlot


def test_latest_value() -> None:
    v = LatestValue()
    assert v.get() is None and v.count == 0
    v.set('info1')
    v.set('info2')
    assert v.get() == 'info2' and v.count == 2
    def writer(i: int) -> None:
        for _ in range(100):
            v.set(i)

    threads = [threading.Thread(target=writer, args=(i,)) for i in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert v.count == 402 and v.get() in range(4)


def test_latest_slot_replaces_stale_item() -> None:
    slot = LatestSlot()
    slot.put(1)
    slot.put(2)
    assert slot.stats['dropped_stale'] == 1
    assert slot.get(timeout=0.1) == 2
    t0 = time.monotonic()
    assert slot.get(timeout=0.05) is None
    assert 0.04 <= time.monotonic() - t0 < 1.0
    slot.put(3)
    assert slot.get(timeout=0) == 3


def test_latest_slot_close_wakes_waiter_and_ignores_puts() -> None:
    slot = LatestSlot()
    result: list[Any] = []
    waiter = threading.Thread(target=lambda: result.append(slot.get(timeout=10)))
    waiter.start()
    time.sleep(0.05)
    t0 = time.monotonic()
    slot.close()
    waiter.join(timeout=2)
    assert not waiter.is_alive() and result == [None]
    assert time.monotonic() - t0 < 1.0
    slot.put('late')
    assert slot.get(timeout=0) is None and slot.closed
    assert slot.stats['dropped_closed'] == 1


def test_latest_slot_slow_consumer_processes_newest() -> None:
    slot = LatestSlot()
    got: list[int] = []

    def consumer() -> None:
        while True:
            item = slot.get(timeout=1.0)
            if item is None:
                return
            got.append(item)
            time.sleep(0.01)  # slower than the producer

    th = threading.Thread(target=consumer)
    th.start()
    for i in range(200):
        slot.put(i)
        time.sleep(0.001)
    time.sleep(0.05)
    slot.close()
    th.join(timeout=3)
    assert got == sorted(got) and got[-1] == 199  # newest processed, no backlog
    assert len(got) < 100
    assert slot.stats['dropped_stale'] + len(got) == 200


# ------------------------------------------------------------------ ThrottledWarner


def test_throttled_warner() -> None:
    now = [100.0]
    warner = ThrottledWarner(period_s=5.0, clock=lambda: now[0])
    logged: list[str] = []
    assert warner.warn('frame_id', 'mismatch', logged.append)
    for _ in range(3):
        now[0] += 1.0
        assert not warner.warn('frame_id', 'mismatch', logged.append)
    assert warner.warn('size', 'size differs', logged.append)  # other keys independent
    now[0] += 2.5  # 5.5 s after the first warning
    assert warner.warn('frame_id', 'mismatch', logged.append)
    assert logged == ['mismatch', 'size differs', 'mismatch (3 similar suppressed)']
    assert warner.suppressed['frame_id'] == 3
    with pytest.raises(ValueError):
        ThrottledWarner(period_s=-1)


# ------------------------------------------------------------------ exact boundaries
# Each threshold at, just below and just above its value (integer nanoseconds, so "just" is
# 1 ns). Written against mutations that survived the tests above (tools/mutation.py sync).

SLOP_NS = 10 * MS


@pytest.mark.parametrize('offset_ns, emitted', [(-1, True), (0, True), (1, False)])
def test_slop_boundary_pair_exactly_slop_apart_is_emitted(offset_ns: int,
                                                          emitted: bool) -> None:
    # Spread == slop (> 0) is accepted ("spread <= slop"); 1 ns more is not. A `>=` instead
    # of `>` in the slop comparison drops the pair exactly slop apart.
    sync, rec = make_sync(slop_s=SLOP_NS / 1e9)
    assert sync.slop_s == 0.01
    d = SLOP_NS + offset_ns
    feed(sync, [(0, 0, 'c0'), (1, d, 'd0')])
    sync.add(0, PERIOD, 'c1')  # the next colour is farther: c0 is the best partner of d0
    assert rec.sets == ([('c0', 'd0')] if emitted else [])
    assert sync.stats['dropped_unmatched'] == (0 if emitted else 2)
    # Set at run time, the slop has the same boundary.
    sync2, rec2 = make_sync(slop_s=0.5)
    sync2.slop_s = 0.01
    feed(sync2, [(0, 0, 'c0'), (1, d, 'd0'), (0, PERIOD, 'c1')])
    assert rec2.sets == rec.sets
    assert conserved(sync) and conserved(sync2)


def test_slop_boundary_with_three_streams() -> None:
    sync, rec = make_sync(3, slop_s=0.01)
    nxt = [(0, PERIOD, 'a1'), (1, PERIOD, 'b1')]  # later messages end the sweep
    feed(sync, [(0, 0, 'a'), (1, 4 * MS, 'b'), (2, SLOP_NS, 'c'), *nxt])
    assert rec.sets == [('a', 'b', 'c')]
    sync, rec = make_sync(3, slop_s=0.01)
    feed(sync, [(0, 0, 'a'), (1, 4 * MS, 'b'), (2, SLOP_NS + 1, 'c'), *nxt])
    assert rec.sets == []


@pytest.mark.parametrize('offset_ns, emitted', [(0, True), (1, False)])
def test_exact_sync_boundary(offset_ns: int, emitted: bool) -> None:
    sync, rec = make_sync(slop_s=1.0, exact_sync=True)
    feed(sync, [(0, 5 * MS, 'c'), (1, 5 * MS + offset_ns, 'd'), (0, 5 * MS + PERIOD, 'c1')])
    assert rec.sets == ([('c', 'd')] if emitted else [])


def test_zero_slop_behaves_like_exact_sync() -> None:
    sync, rec = make_sync(slop_s=0.0)
    feed(sync, [(0, 100, 'a'), (1, 101, 'x'), (0, 200, 'b'), (1, 200, 'y')])
    assert rec.sets == [('b', 'y')]


@pytest.mark.parametrize('back_ns, reset', [(10**9 - 1, False), (10**9, False),
                                            (10**9 + 1, True)])
def test_reset_boundary_default_one_second(back_ns: int, reset: bool) -> None:
    # Reset when a stamp is *more than* reset_backwards_s (default 1 s) older than the newest
    # stamp seen on its stream.
    sync, _ = make_sync(slop_s=0.01)
    assert sync.reset_backwards_ns == 10**9
    t = 5 * 10**9
    sync.add(0, t, 'a')
    sync.add(0, t - back_ns, 'b')
    assert sync.stats['time_resets'] == int(reset)
    assert sync.queue_lengths() == ([1, 0] if reset else [2, 0])
    assert sync.stats['dropped_reset'] == int(reset)


def test_reset_boundary_custom_and_counts_every_reset() -> None:
    sync, rec = make_sync(slop_s=0.01, reset_backwards_s=0.25)
    sync.add(1, 10**9, 'x')
    sync.add(1, 10**9 - 250 * MS, 'y')  # exactly 0.25 s back: no reset
    assert sync.stats['time_resets'] == 0
    sync.add(1, 10**9 - 250 * MS - 1, 'z')  # 1 ns more: reset
    sync.add(1, 10, 'w')  # and again
    assert sync.stats['time_resets'] == 2 and sync.stats['dropped_reset'] == 3
    sync.add(0, 10, 'c')
    assert rec.sets == [('c', 'w')]


def test_out_of_order_boundary_equal_stamp_dropped_next_ns_kept() -> None:
    sync, rec = make_sync(slop_s=0.0)
    feed(sync, [(0, 1000, 'c'), (1, 1000, 'd')])
    sync.add(0, 1000, 'c-same')
    assert sync.stats['dropped_out_of_order'] == 1
    sync.add(0, 1001, 'c-next')
    sync.add(1, 1001, 'd-next')
    assert sync.stats['dropped_out_of_order'] == 1
    assert rec.sets == [('c', 'd'), ('c-next', 'd-next')]


@pytest.mark.parametrize('queue_size', [1, 3])
def test_queue_size_boundary_drops_the_oldest(queue_size: int) -> None:
    sync, rec = make_sync(queue_size=queue_size, slop_s=0.0)
    for k in range(queue_size):
        sync.add(0, (k + 1) * MS, k)
    assert sync.queue_lengths() == [queue_size, 0]
    assert sync.stats['dropped_queue_full'] == 0
    sync.add(0, (queue_size + 1) * MS, queue_size)
    assert sync.queue_lengths() == [queue_size, 0]
    assert sync.stats['dropped_queue_full'] == 1
    # The oldest (stamp 1 ms) went: the one at 2 ms can still be paired.
    sync.add(1, 2 * MS, 'd')
    assert rec.sets == [(1, 'd')]
    assert conserved(sync)


def test_ties_in_spread_choose_the_earliest_set() -> None:
    # c0 and c1 are both 10 ms from d: the earlier set wins ("earliest on ties").
    sync, rec = make_sync(slop_s=0.02)
    feed(sync, [(1, 10 * MS, 'd'), (0, 0, 'c0'), (0, 20 * MS, 'c1')])
    assert rec.sets == [('c0', 'd')]


def test_sweep_advances_a_stream_several_times() -> None:
    # Three colour messages before the depth one: the sweep steps through all of them and
    # takes the closest (20 ms), dropping the two older ones.
    sync, rec = make_sync(slop_s=0.03)
    feed(sync, [(0, 0, 'c0'), (0, 10 * MS, 'c1'), (0, 20 * MS, 'c2'), (1, 25 * MS, 'd')])
    assert rec.sets == []  # the next colour message could be closer still
    sync.add(0, 40 * MS, 'c3')
    assert rec.sets == [('c2', 'd')]
    assert sync.stats['dropped_unmatched'] == 2 and sync.queue_lengths() == [1, 0]
    assert conserved(sync)


def test_drop_and_emit_in_the_same_add() -> None:
    # The depth message first makes the synchronizer drop the too-old colour message, then
    # the set with the next colour message is emitted at once (not at the next add).
    sync, rec = make_sync(slop_s=0.01)
    feed(sync, [(0, 0, 'c-old'), (0, 100 * MS, 'c')])
    sync.add(1, 100 * MS, 'd')
    assert rec.sets == [('c', 'd')]
    assert sync.stats['dropped_unmatched'] == 1


@pytest.mark.parametrize('delta_ns, emitted', [(1_500_000_000, True), (1_500_000_001, False)])
def test_min_period_rule_boundary(delta_ns: int, emitted: bool) -> None:
    # Colour at c, depth at c + delta, inter-message bound P: the next colour message is at
    # >= c + P, so at best P - delta from the depth message; the pair is provably best (and
    # emitted at once) iff P - delta >= delta, i.e. P >= 2 * delta. P = 3 s: 1.5 s emits,
    # 1.5 s + 1 ns waits.
    sync, rec = make_sync(slop_s=2.0, min_period_s=3.0)
    feed(sync, [(0, 10**9, 'c'), (1, 10**9 + delta_ns, 'd')])
    assert rec.sets == ([('c', 'd')] if emitted else [])


def test_min_period_waits_while_another_stream_is_below_the_pivot() -> None:
    # Three streams: stream 0 is out of messages, but stream 1 is still below the newest head
    # (the pivot), so the decision waits even though stream 0's next message (>= 120 ms)
    # cannot give a smaller spread.
    sync, rec = make_sync(3, slop_s=0.05, min_period_s=0.03)
    feed(sync, [(1, 95 * MS, 'b'), (2, 100 * MS, 'c'), (0, 90 * MS, 'a')])
    assert rec.sets == []
    sync.add(0, 125 * MS, 'a1')  # stream 1 (95 ms) is out of messages, its bound decides
    assert rec.sets == [('a', 'b', 'c')]


def test_min_period_zero_values_and_per_stream_bounds() -> None:
    ok = ApproximateTimeSynchronizer(2, min_period_s=[0.0, 0.5])
    assert ok._min_period_ns == [0, 500_000_000]
    for bad in (float('inf'), -1e-12, [0.1, float('inf')], [0.1, float('nan')]):
        with pytest.raises(ValueError, match=r'min_period_s must be >= 0 \(one or 2 values\)'):
            ApproximateTimeSynchronizer(2, min_period_s=bad)


def test_defaults_and_stats_keys() -> None:
    sync = ApproximateTimeSynchronizer(2)
    assert (sync.queue_size, sync.slop_s, sync.exact_sync) == (10, 0.1, False)
    assert sync.reset_backwards_ns == 10**9 and sync._min_period_ns == [0, 0]
    assert dict(sync.stats) == {k: 0 for k in (
        'received', 'emitted', 'dropped_queue_full', 'dropped_unmatched',
        'dropped_out_of_order', 'dropped_reset', 'time_resets')}


def test_constructor_and_add_validation_messages() -> None:
    for bad in (0, True, 1.0, '2'):
        with pytest.raises(ValueError, match='n_streams must be an int >= 1'):
            ApproximateTimeSynchronizer(bad)  # type: ignore[arg-type]
    for bad in (0, True, 2.0):
        with pytest.raises(ValueError, match='queue_size must be an int >= 1'):
            ApproximateTimeSynchronizer(2, queue_size=bad)  # type: ignore[arg-type]
    for bad in (0.0, -1.0, float('nan')):
        with pytest.raises(ValueError, match='reset_backwards_s must be > 0'):
            ApproximateTimeSynchronizer(2, reset_backwards_s=bad)
    ApproximateTimeSynchronizer(1, queue_size=1, reset_backwards_s=1e-9)  # smallest valid
    sync = ApproximateTimeSynchronizer(2)
    for bad in (2, -1, True, 1.0):
        with pytest.raises(ValueError, match=r'stream must be an int in \[0, 2\)'):
            sync.add(bad, 0, 'x')  # type: ignore[arg-type]
    for bad in (-1e-12, float('nan'), float('inf')):
        with pytest.raises(ValueError, match='slop_s must be finite and >= 0'):
            sync.slop_s = bad
    sync.slop_s = 0.0
    assert sync.slop_s == 0.0


def test_latest_slot_counters_exactly() -> None:
    slot = LatestSlot()
    assert dict(slot.stats) == {'put': 0, 'got': 0, 'dropped_stale': 0, 'dropped_closed': 0}
    assert slot.closed is False
    assert slot.get(timeout=0) is None
    assert slot.stats['got'] == 0  # a timeout takes nothing
    for i in range(3):
        slot.put(i)
    assert slot.get(timeout=0) == 2 and slot.get(timeout=0) is None
    slot.put(3)
    assert slot.get(timeout=0) == 3
    slot.put(4)
    slot.close()  # the unconsumed 4 is dropped on close
    slot.put(5)
    slot.put(6)
    assert slot.get(timeout=0) is None and slot.get() is None  # closed: no wait
    assert slot.closed is True
    assert dict(slot.stats) == {'put': 5, 'got': 2, 'dropped_stale': 2, 'dropped_closed': 3}


def test_latest_slot_get_waits_for_a_put() -> None:
    slot = LatestSlot()
    threading.Timer(0.05, slot.put, args=('late',)).start()
    assert slot.get(timeout=5.0) == 'late'
    assert slot.stats['got'] == 1


@pytest.mark.parametrize('elapsed, emitted', [(4.999, False), (5.0, True), (5.001, True)])
def test_throttled_warner_boundary_default_period(elapsed: float, emitted: bool) -> None:
    now = [1000.0]
    warner = ThrottledWarner(clock=lambda: now[0])  # default 5 s
    assert warner.period_s == 5.0
    logged: list[str] = []
    warner.warn('k', 'm', logged.append)
    now[0] += elapsed
    assert warner.warn('k', 'm', logged.append) is emitted
    assert logged == (['m', 'm'] if emitted else ['m'])


def test_throttled_warner_zero_and_short_periods() -> None:
    now = [0.0]
    zero = ThrottledWarner(period_s=0.0, clock=lambda: now[0])
    logged: list[str] = []
    assert zero.warn('k', 'a', logged.append) and zero.warn('k', 'b', logged.append)
    assert logged == ['a', 'b'] and not zero.suppressed
    half = ThrottledWarner(period_s=0.5, clock=lambda: now[0])
    assert half.warn('k', 'a', logged.append)
    assert not half.warn('k', 'a', logged.append)
    now[0] = 0.5
    assert half.warn('k', 'a', logged.append)
    assert logged[-1] == 'a (1 similar suppressed)'
    with pytest.raises(ValueError, match='period_s must be >= 0'):
        ThrottledWarner(period_s=-1e-9)


def test_min_period_of_one_nanosecond_still_decides() -> None:
    # Three streams, stream 0 out of messages 1 ns below the pivot, bound 1 ns: its next
    # message is at >= the pivot, stream 2 has already moved 30 ms past it, so no later set
    # can beat the 5 ms spread of the heads: emitted at once (the bound is used even when it
    # is only 1 ns, and a next message exactly at the pivot counts as "at/after the pivot").
    p = 100 * MS
    sync, rec = make_sync(3, slop_s=0.05, min_period_s=1e-9)
    feed(sync, [(2, p - 5 * MS, 'c'), (2, p + 30 * MS, 'c1'), (1, p, 'b')])
    assert rec.sets == []
    sync.add(0, p - 1, 'a')
    assert rec.sets == [('a', 'b', 'c')]


def test_latest_slot_close_twice_counts_once() -> None:
    slot = LatestSlot()
    slot.put('x')
    slot.close()
    slot.close()
    assert slot.stats['dropped_closed'] == 1 and slot.get(timeout=0) is None


def test_latest_value_wait_for_the_first_value() -> None:
    v = LatestValue()
    t0 = time.monotonic()
    assert v.wait(0.05) is None and time.monotonic() - t0 >= 0.04  # bounded
    threading.Timer(0.05, v.set, args=('info',)).start()
    assert v.wait(5.0) == 'info'
    v.set('newer')
    assert v.wait(0.0) == 'newer'  # a value is there: no wait
