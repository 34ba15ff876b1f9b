"""Pure-Python message synchronisation helpers (message_filters is not installable). No rclpy.

* :class:`ApproximateTimeSynchronizer` pairs messages of ``n`` streams by timestamp, in the
  spirit of message_filters' ApproximateTime policy.
* :class:`LatestValue` holds the newest value of a slow stream (CameraInfo).
* :class:`LatestSlot` is a one-slot mailbox between the subscription callbacks and a worker:
  when the worker is slower than the camera it processes the newest pair and drops stale ones
  instead of building latency.
* :class:`ThrottledWarner` rate-limits repeated warnings per key.

All classes are thread-safe.
"""
from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Hashable, Sequence
import itertools
import threading
import time
from typing import Any

__all__ = ['ApproximateTimeSynchronizer', 'LatestSlot', 'LatestValue', 'ThrottledWarner',
           'is_time_reset']

_STAT_KEYS = ('received', 'emitted', 'dropped_queue_full', 'dropped_unmatched',
              'dropped_out_of_order', 'dropped_reset', 'time_resets')


class ApproximateTimeSynchronizer:
    """Approximate-time synchronizer of ``n_streams`` timestamped streams.

    Algorithm (message_filters' ApproximateTime policy, simplified): every stream keeps a queue
    sorted by stamp (out-of-order arrivals are inserted in place). When every queue is non-empty,
    let the *pivot* be the newest queue head. Starting from the heads, the stream holding the
    oldest message is advanced repeatedly (the classic smallest-range sweep) until the oldest
    message of the current set is at or after the pivot; the set with the smallest spread
    (``max(stamp) - min(stamp)``, earliest on ties) seen on the way is the candidate. If a stream
    runs out of queued messages during the sweep, the decision waits for its next message (so a
    set can be emitted up to one message period late, as in message_filters), unless
    ``min_period_s`` (message_filters' inter-message lower bound) proves that the next message
    cannot give a better set. Then:

    * spread <= slop (== 0 with ``exact_sync``): the set is emitted; on every stream the
      messages older than the emitted one are dropped (``dropped_unmatched``);
    * otherwise the oldest queue head cannot be part of any acceptable set (every other stream's
      messages are newer than it and the heads are already too far apart), so it is dropped
      (``dropped_unmatched``) and the search repeats.

    An emitted set is never farther apart than the slop. A message whose stamp equals the last
    emitted message of its stream is a duplicate (``dropped_out_of_order``); an older one starts
    a new timeline (below). Each queue holds at most ``queue_size`` messages; the oldest is
    dropped beyond that (``dropped_queue_full``).

    Time jumps (one rule for every node): a stamp **older than the last emitted message of its
    own stream** means that time went back (bag loop, ``ros2 bag play --loop``, simulator
    restart, clock jump), whatever the size of the jump, since a stream's messages arrive in
    stamp order; so does a stamp more than ``reset_backwards_s`` older than the newest stamp
    seen on its own stream (time went back before anything was paired). Either clears all
    queues and the time history (queued messages counted as ``dropped_reset``, the event as
    ``time_resets``) and the message starts the new timeline. Detection is per stream so that
    a stream lagging the others never triggers it; when all streams jump (bag loop) the first
    backwards message resets and the other streams' backwards messages join the new timeline,
    so a loop loses only the messages queued at that moment. A message stamped exactly like the
    last emitted one of its stream (a re-published duplicate) is dropped
    (``dropped_out_of_order``), never a reset.

    Parameters
    ----------
    n_streams : int
        Number of streams (>= 1); streams are indexed ``0 .. n_streams - 1``.
    queue_size : int
        Per-stream queue bound (>= 1).
    slop_s : float
        Maximum spread of an emitted set, seconds (>= 0). Settable at run time.
    exact_sync : bool
        Require identical stamps (slop 0).
    callback : callable, optional
        Called as ``callback(items)`` with the tuple of items (stream order) of each emitted
        set, outside the internal lock. Without a callback, sets are kept (newest
        ``queue_size``) for :meth:`drain`.
    reset_backwards_s : float
        Backwards jump below the newest stamp of a stream that resets the synchronizer even
        when nothing of that stream was emitted yet, seconds (> 0). A stamp older than the
        stream's last *emitted* one resets whatever the jump.
    min_period_s : float or sequence of float
        Lower bound on the stamp difference of consecutive messages of a stream (one value for
        all or one per stream), seconds, >= 0. 0 (default) assumes nothing. With e.g. 0.025 for
        a 30 Hz camera, a set whose streams' stamps differ slightly is emitted as soon as it is
        provably best instead of one message later. A stream that violates the bound can only
        make the chosen set sub-optimal, never wider than the slop.

    Attributes
    ----------
    stats : collections.Counter
        ``received``, ``emitted``, ``dropped_queue_full``, ``dropped_unmatched``,
        ``dropped_out_of_order``, ``dropped_reset``, ``time_resets``.
    """

    def __init__(self, n_streams: int, queue_size: int = 10, slop_s: float = 0.1,
                 exact_sync: bool = False,
                 callback: Callable[[tuple[Any, ...]], Any] | None = None,
                 reset_backwards_s: float = 1.0,
                 min_period_s: float | Sequence[float] = 0.0) -> None:
        if isinstance(n_streams, bool) or not isinstance(n_streams, int) or n_streams < 1:
            raise ValueError(f'n_streams must be an int >= 1, got {n_streams!r}')
        if isinstance(queue_size, bool) or not isinstance(queue_size, int) or queue_size < 1:
            raise ValueError(f'queue_size must be an int >= 1, got {queue_size!r}')
        if not reset_backwards_s > 0:
            raise ValueError(f'reset_backwards_s must be > 0, got {reset_backwards_s!r}')
        self.n_streams = n_streams
        self.queue_size = queue_size
        self.exact_sync = bool(exact_sync)
        self.callback = callback
        self.reset_backwards_ns = int(round(reset_backwards_s * 1e9))
        periods = ([float(min_period_s)] * n_streams if isinstance(min_period_s, (int, float))
                   else [float(p) for p in min_period_s])
        if len(periods) != n_streams or not all(0 <= p < float('inf') for p in periods):
            raise ValueError(f'min_period_s must be >= 0 (one or {n_streams} values), got '
                             f'{min_period_s!r}')
        self._min_period_ns = [int(round(p * 1e9)) for p in periods]
        self._slop_ns = 0
        self.slop_s = slop_s
        self.stats: Counter[str] = Counter({k: 0 for k in _STAT_KEYS})
        self._lock = threading.Lock()
        self._seq = itertools.count()
        # Per stream: sorted list of (stamp_ns, seq, item).
        self._queues: list[list[tuple[int, int, Any]]] = [[] for _ in range(n_streams)]
        self._last_emitted: list[int | None] = [None] * n_streams
        self._newest: list[int | None] = [None] * n_streams
        self._ready: list[tuple[Any, ...]] = []

    @property
    def slop_s(self) -> float:
        """Maximum spread of an emitted set, seconds."""
        return self._slop_ns / 1e9

    @slop_s.setter
    def slop_s(self, value: float) -> None:
        value = float(value)
        if not value >= 0 or value == float('inf'):
            raise ValueError(f'slop_s must be finite and >= 0, got {value!r}')
        self._slop_ns = int(round(value * 1e9))

    def queue_lengths(self) -> list[int]:
        """Current number of queued messages per stream."""
        with self._lock:
            return [len(q) for q in self._queues]

    def reset(self) -> None:
        """Drop all queued messages (counted as ``dropped_reset``) and the time history."""
        with self._lock:
            self._reset_locked()

    def drain(self) -> list[tuple[Any, ...]]:
        """Emitted sets not delivered to a callback (oldest first); clears them."""
        with self._lock:
            out, self._ready = self._ready, []
        return out

    def add(self, stream: int, stamp_ns: int, item: Any) -> None:
        """Add ``item`` with timestamp ``stamp_ns`` (integer nanoseconds) to ``stream``."""
        if isinstance(stream, bool) or not isinstance(stream, int) or not (
                0 <= stream < self.n_streams):
            raise ValueError(f'stream must be an int in [0, {self.n_streams}), got {stream!r}')
        stamp_ns = int(stamp_ns)
        with self._lock:
            emitted = self._add_locked(stream, stamp_ns, item)
            callback = self.callback
            if callback is None:
                self._ready.extend(emitted)
                del self._ready[:-self.queue_size]
        if callback is not None:
            for items in emitted:
                callback(items)

    # ------------------------------------------------------------------ internals
    def _reset_locked(self) -> None:
        self.stats['dropped_reset'] += sum(len(q) for q in self._queues)
        for q in self._queues:
            q.clear()
        self._last_emitted = [None] * self.n_streams
        self._newest = [None] * self.n_streams

    def _add_locked(self, stream: int, stamp: int, item: Any) -> list[tuple[Any, ...]]:
        self.stats['received'] += 1
        newest = self._newest[stream]
        if is_time_reset(stamp, self._last_emitted[stream], newest, self.reset_backwards_ns):
            self.stats['time_resets'] += 1
            self._reset_locked()
            newest = None
        if newest is None or stamp > newest:
            self._newest[stream] = stamp
        last = self._last_emitted[stream]
        if last is not None and stamp <= last:
            self.stats['dropped_out_of_order'] += 1
            return []
        queue = self._queues[stream]
        _insort(queue, (stamp, next(self._seq), item))
        if len(queue) > self.queue_size:
            del queue[0]
            self.stats['dropped_queue_full'] += 1
        emitted = []
        while True:
            result = self._try_emit()
            if result is None:
                break
            if result is not _DROPPED:
                emitted.append(result)
        return emitted

    def _try_emit(self) -> Any:
        """One decision: an emitted tuple, ``_DROPPED`` (progress made), or None (wait)."""
        queues = self._queues
        if any(not q for q in queues):
            return None
        slop = 0 if self.exact_sync else self._slop_ns
        heads = [q[0][0] for q in queues]
        pivot = max(heads)
        if pivot - min(heads) > slop:
            # The oldest head cannot be matched: the closest candidates of all other streams
            # are their heads, and those are already too far away.
            oldest = min(range(self.n_streams), key=lambda i: heads[i])
            del queues[oldest][0]
            self.stats['dropped_unmatched'] += 1
            return _DROPPED
        idx = [0] * self.n_streams
        best = list(idx)
        best_spread = pivot - min(heads)
        while True:
            stamps = [queues[i][idx[i]][0] for i in range(self.n_streams)]
            j = min(range(self.n_streams), key=lambda i: stamps[i])
            if stamps[j] >= pivot:
                break  # sweep complete
            if idx[j] + 1 >= len(queues[j]):
                # The next message of stream j is needed to decide, unless the inter-message
                # bound shows it comes at/after the pivot (so the sweep would end with it, all
                # other messages being >= pivot) and cannot give a smaller spread.
                bound = self._min_period_ns[j]
                if bound <= 0:
                    return None
                virtual = stamps[j] + bound
                others = [stamps[i] for i in range(self.n_streams) if i != j]
                if virtual < pivot or (others and min(others) < pivot):
                    return None
                # Best spread over c' >= virtual with the others fixed.
                lower = max(virtual, max(others)) - min(others) if others else 0
                if lower < best_spread:
                    return None
                break
            idx[j] += 1
            stamps[j] = queues[j][idx[j]][0]
            spread = max(stamps) - min(stamps)
            if spread < best_spread:
                best_spread = spread
                best = list(idx)
        items = []
        for i, q in enumerate(queues):
            stamp, _, item = q[best[i]]
            items.append(item)
            self.stats['dropped_unmatched'] += best[i]
            del q[:best[i] + 1]
            self._last_emitted[i] = stamp
        self.stats['emitted'] += 1
        return tuple(items)


_DROPPED = object()


def is_time_reset(stamp_ns: int, last_used_ns: int | None, newest_ns: int | None,
                  reset_backwards_ns: int = 1_000_000_000) -> bool:
    """The time-reset rule shared by the synchronizer and the nodes' per-frame state.

    True when ``stamp_ns`` is older than ``last_used_ns`` (the stream's last used -- paired or
    processed -- stamp; any size of jump: a bag loop, ``ros2 bag play --loop``, a simulator
    restart), or more than ``reset_backwards_ns`` older than ``newest_ns`` (the newest stamp seen
    on the stream, for time going back before anything was used). ``None`` means no such
    stamp yet. An equal stamp (a duplicate) is not a reset.
    """
    if last_used_ns is not None and stamp_ns < last_used_ns:
        return True
    return newest_ns is not None and stamp_ns < newest_ns - reset_backwards_ns


def _insort(queue: list[tuple[int, int, Any]], entry: tuple[int, int, Any]) -> None:
    """Insert keeping ``queue`` sorted by (stamp, arrival order); items are never compared."""
    key = entry[:2]
    lo, hi = 0, len(queue)
    while lo < hi:
        mid = (lo + hi) // 2
        if queue[mid][:2] <= key:
            lo = mid + 1
        else:
            hi = mid
    queue.insert(lo, entry)


class LatestValue:
    """Thread-safe holder of the newest value of a stream (e.g. CameraInfo).

    ``set`` can be used directly as a subscription callback.
    """

    def __init__(self) -> None:
        self._lock = threading.Condition()
        self._value: Any = None
        self._count = 0

    def set(self, value: Any) -> None:
        """Replace the held value."""
        with self._lock:
            self._value = value
            self._count += 1
            self._lock.notify_all()

    def wait(self, timeout_s: float) -> Any:
        """The value, waiting up to ``timeout_s`` seconds for a first one (None if none came)."""
        with self._lock:
            self._lock.wait_for(lambda: self._count > 0, timeout_s)
            return self._value

    def get(self) -> Any:
        """The newest value, or None if none was set."""
        with self._lock:
            return self._value

    @property
    def count(self) -> int:
        """Number of values set so far."""
        with self._lock:
            return self._count


class LatestSlot:
    """Thread-safe one-slot mailbox: ``put`` replaces an unconsumed item (``dropped_stale``).

    Attributes
    ----------
    stats : collections.Counter
        ``put``, ``got``, ``dropped_stale``, ``dropped_closed``.
    """

    def __init__(self) -> None:
        self._cond = threading.Condition()
        self._item: Any = None
        self._full = False
        self._closed = False
        self.stats: Counter[str] = Counter(put=0, got=0, dropped_stale=0, dropped_closed=0)

    def put(self, item: Any) -> None:
        """Offer ``item``; replaces (and counts) an item the consumer has not taken yet."""
        with self._cond:
            if self._closed:
                self.stats['dropped_closed'] += 1
                return
            if self._full:
                self.stats['dropped_stale'] += 1
            self._item = item
            self._full = True
            self.stats['put'] += 1
            self._cond.notify()

    def get(self, timeout: float | None = None) -> Any:
        """Take the item, waiting up to ``timeout`` seconds (None: forever).

        Returns None on timeout or once the slot is closed.
        """
        with self._cond:
            if not self._full and not self._closed:
                self._cond.wait_for(lambda: self._full or self._closed, timeout)
            if not self._full or self._closed:
                return None
            item, self._item, self._full = self._item, None, False
            self.stats['got'] += 1
            return item

    def close(self) -> None:
        """Wake all waiters; later ``get`` calls return None and ``put`` calls are ignored."""
        with self._cond:
            self._closed = True
            if self._full:
                self.stats['dropped_closed'] += 1
            self._item, self._full = None, False
            self._cond.notify_all()

    @property
    def closed(self) -> bool:
        """Whether :meth:`close` was called."""
        with self._cond:
            return self._closed


class ThrottledWarner:
    """Emit a warning at most once per ``period_s`` per key, counting suppressed repeats.

    Parameters
    ----------
    period_s : float
        Minimum time between two warnings of the same key, seconds (>= 0).
    clock : callable
        Monotonic clock in seconds (injectable for tests).
    """

    def __init__(self, period_s: float = 5.0,
                 clock: Callable[[], float] = time.monotonic) -> None:
        if not period_s >= 0:
            raise ValueError(f'period_s must be >= 0, got {period_s!r}')
        self.period_s = float(period_s)
        self._clock = clock
        self._lock = threading.Lock()
        self._last: dict[Hashable, float] = {}
        self._pending: Counter[Hashable] = Counter()
        self.suppressed: Counter[Hashable] = Counter()

    def warn(self, key: Hashable, msg: str, log_fn: Callable[[str], Any]) -> bool:
        """Call ``log_fn(msg)`` unless ``key`` warned less than ``period_s`` ago.

        The emitted message mentions how many repeats were suppressed since the last one.
        Returns True if it was emitted.
        """
        with self._lock:
            now = self._clock()
            last = self._last.get(key)
            if last is not None and now - last < self.period_s:
                self._pending[key] += 1
                self.suppressed[key] += 1
                return False
            self._last[key] = now
            pending = self._pending.pop(key, 0)
        if pending:
            msg = f'{msg} ({pending} similar suppressed)'
        log_fn(msg)
        return True
