"""Bag replay into a live ROS 2 graph: :func:`replay_bag` and the ``sdp-replay`` CLI.

Publishes the raw CDR bytes stored in the bag (no decode / re-encode) with each message's
original type, on its original topic (or remapped), at the original log-time spacing divided
by ``rate`` (``rate=None``: as fast as the subscribers acknowledge, see ``ack_window``).
Header stamps are the bag's, untouched.

QoS
---
Replay publishers are **RELIABLE, KEEP_LAST(depth=:data:`REPLAY_DEPTH`), VOLATILE**
(:data:`REPLAY_QOS`) so that a reliable subscriber loses nothing and a best-effort
(sensor-data) subscriber still matches. Before publishing, replay waits (up to
``wait_for_subscribers_s``, logging the topics it waits for) until **every node that subscribes a
replayed topic has all its replayed inputs matched** (a node seen in the graph on colour but not
yet matched on depth holds the replay up), at least one image-type topic has a subscriber and
that picture has not changed for ``settle_s`` -- a node that takes colour only (people_detector)
does not hold the replay up for the depth topic it never subscribes; ``wait_nodes`` also waits
for that many subscribing nodes (several launched nodes start at different times). With
``wait_topics`` it waits until every one of those topics has a subscriber.

Topics whose message types are not installed here (``/tf_static`` tf2_msgs/msg/TFMessage in a
driver's bag, say) are skipped with one log line each, unless named in ``topics``. With
``loop`` > 1 the bag's stamps go back at each loop; every node's synchronizer (and
saliency_node's tracker) treats a backward stamp as a new timeline
(:func:`sdp_ros.messages.sync.is_time_reset`), so every pass is processed.
Before returning it calls ``Publisher.wait_for_all_acked``
so the tail of the bag is not lost when the process exits. With ``rate=None`` it additionally
waits for acknowledgement after every ``ack_window`` frames (a frame = all messages sharing a
log time; default ``depth // 2``), which gives back-pressure instead of overwriting
unacknowledged samples.
A subscriber that processes slower than the replay rate can still drop messages from its
*own* queue (its QoS depth); with ``rate=1.0`` a reader lagging more than ``REPLAY_DEPTH``
frames loses the oldest.

For 720p frames over Fast DDS use the repository's profile::

    export FASTRTPS_DEFAULT_PROFILES_FILE=<repo>/config/fastdds_localhost_shm.xml
"""
from __future__ import annotations

import argparse
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
import importlib
import sys
import threading
import time
from typing import Any

import rclpy
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from sdp_ros.data.bag_messages import BagError
from sdp_ros.data.bags import bag_info, read_messages

REPLAY_DEPTH = 30
REPLAY_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=REPLAY_DEPTH,
    reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE,
)
# Default replay publisher QoS (see module docstring).

CLOCK_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                       reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.VOLATILE)

GT_PREFIX = '/ground_truth/'
IMAGE_TYPES = frozenset({'sensor_msgs/msg/Image', 'sensor_msgs/msg/CompressedImage',
                         'stereo_msgs/msg/DisparityImage'})


@dataclass
class ReplayStats:
    """What :func:`replay_bag` did."""

    published: dict[str, int] = field(default_factory=dict)
    clock_published: int = 0
    duration_s: float = 0.0
    subscribers_ready: bool = True
    all_acked: bool = True
    loops: int = 0
    waited_for: list[str] = field(default_factory=list)  # topics watched for subscribers
    subscribed: list[str] = field(default_factory=list)  # those that had one at the start
    skipped: dict[str, str] = field(default_factory=dict)  # topic -> type not installed
    nodes: list[str] = field(default_factory=list)       # subscribing nodes at the start

    @property
    def total(self) -> int:
        return sum(self.published.values())


def message_class(msgtype: str) -> Any:
    """``'sensor_msgs/msg/Image'`` -> the rclpy message class (raises :class:`BagError`)."""
    parts = msgtype.split('/')
    if len(parts) != 3:
        raise BagError(f'bad message type name {msgtype!r}')
    pkg, sub, name = parts
    try:
        return getattr(importlib.import_module(f'{pkg}.{sub}'), name)
    except (ImportError, AttributeError):
        raise BagError(f'message type {msgtype} is not installed in this ROS environment') \
            from None


def _sleep_until(deadline: float, stop: threading.Event | None) -> bool:
    """Sleep until ``time.monotonic() >= deadline``; False if ``stop`` was set."""
    while True:
        remaining = deadline - time.monotonic()
        if stop is not None and stop.is_set():
            return False
        if remaining <= 0:
            return True
        if stop is not None:
            stop.wait(min(remaining, 0.05))
        else:
            time.sleep(min(remaining, 0.05))


def replay_bag(
    node: Node,
    bag_path: Any,
    rate: float | None = 1.0,
    topics: Iterable[str] | None = None,
    remap: Mapping[str, str] | None = None,
    wait_for_subscribers_s: float = 10.0,
    publish_clock: bool = False,
    qos: QoSProfile = REPLAY_QOS,
    loop: int = 1,
    wait_topics: Iterable[str] | None = None,
    ack_timeout_s: float = 10.0,
    stop: threading.Event | None = None,
    ack_window: int | None = None,
    settle_s: float = 0.3,
    wait_nodes: int = 0,
) -> ReplayStats:
    """Publish the messages of ``bag_path`` through ``node``.

    Parameters
    ----------
    node : rclpy.node.Node
        Node that owns the publishers (need not be spinning).
    bag_path : path-like
        rosbag2 directory.
    rate : float or None
        Playback speed factor (2.0 = twice as fast); ``None`` = as fast as the subscribers
        acknowledge (per-frame ``wait_for_all_acked``).
    topics : iterable of str, optional
        Bag topics to replay (default all whose message types are installed -- the others are
        skipped with a log line, see ``stats.skipped`` -- and ``/clock`` from the bag is
        skipped when ``publish_clock``). A named topic of an unknown type raises.
    remap : mapping, optional
        Bag topic -> published topic.
    wait_for_subscribers_s : float
        Wait up to this long for subscribers (see ``wait_topics``); then start anyway (with a
        warning, ``stats.subscribers_ready = False``).
    wait_topics : iterable of str, optional
        Bag topics that must *all* have a subscriber before the replay starts. Default: wait
        on the replayed image-type topics (Image, CompressedImage, DisparityImage) except
        ``/ground_truth/*`` until at least one has a subscriber, every node subscribing any
        replayed topic is matched on all of them, and that has not changed for ``settle_s``
        (``stats.waited_for`` / ``stats.subscribed`` / ``stats.nodes`` say which).
    wait_nodes : int
        Default wait only: also wait for at least this many nodes subscribing replayed
        topics (each matched on all its inputs).
    publish_clock : bool
        Publish ``rosgraph_msgs/Clock`` on ``/clock`` with each new log time.
    qos : QoSProfile
        Publisher QoS; default :data:`REPLAY_QOS`.
    loop : int
        Replay the bag this many times (stamps are *not* shifted between loops).
    ack_timeout_s : float
        Timeout of each ``wait_for_all_acked``.
    settle_s : float
        Extra wait after the subscribers matched: the publisher sees a match before the
        subscriber side has finished matching, and a best-effort reader would otherwise miss
        the first frames.
    ack_window : int, optional
        ``rate=None`` only: publish this many frames back to back, then wait until they are
        acknowledged (default ``depth // 2`` of ``qos``, so a reliable KEEP_LAST writer never
        overwrites unacknowledged samples). Between processes an acknowledgement can take up
        to one Fast DDS heartbeat period (3 s by default), hence windows and not per frame.
    stop : threading.Event, optional
        Set to abort early.

    Raises
    ------
    BagError
        Missing / corrupt / truncated bag, unknown topics or message types.
    """
    if rate is not None and not rate > 0:
        raise ValueError(f'rate must be > 0 or None, got {rate}')
    if loop < 1:
        raise ValueError(f'loop must be >= 1, got {loop}')
    if ack_window is None:
        ack_window = max(1, int(qos.depth) // 2) if qos.history == HistoryPolicy.KEEP_LAST \
            else 1000
    if ack_window < 1:
        raise ValueError(f'ack_window must be >= 1, got {ack_window}')
    info = bag_info(bag_path)
    selected = list(info.topics) if topics is None else list(topics)
    unknown = [t for t in selected if t not in info.topics]
    if unknown:
        raise BagError(f'{bag_path}: no topic(s) {unknown}; bag has {sorted(info.topics)}')
    if publish_clock:
        selected = [t for t in selected if t != '/clock']
    remap = dict(remap or {})
    log = node.get_logger()

    pubs = {}
    skipped: dict[str, str] = {}
    for t in selected:
        try:
            cls = message_class(info.topics[t])
        except BagError:
            if topics is not None:
                raise
            skipped[t] = info.topics[t]
            log.info(f'skipping {t}: {info.topics[t]} is not installed here')
            continue
        pubs[t] = node.create_publisher(cls, remap.get(t, t), qos)
    selected = [t for t in selected if t in pubs]
    if not selected:
        raise BagError(f'{bag_path}: none of the topics has an installed message type')
    clock_pub = None
    if publish_clock:
        clock_cls = message_class('rosgraph_msgs/msg/Clock')
        clock_pub = node.create_publisher(clock_cls, remap.get('/clock', '/clock'), CLOCK_QOS)

    stats = ReplayStats(published={remap.get(t, t): 0 for t in selected}, skipped=skipped)
    require_all = wait_topics is not None
    if wait_topics is None:
        wait_list = [t for t in selected if info.topics[t] in IMAGE_TYPES
                     and not t.startswith(GT_PREFIX)]
        wait_list = wait_list or [t for t in selected if info.topics[t] in IMAGE_TYPES] \
            or selected
    else:
        wait_list = list(wait_topics)
        missing = [t for t in wait_list if t not in pubs]
        if missing:
            raise BagError(f'wait_topics {missing} are not replayed')
    stats.waited_for = [remap.get(t, t) for t in wait_list]
    if wait_for_subscribers_s > 0:
        log.info(f'waiting up to {wait_for_subscribers_s:.1f} s for subscribers on '
                 + ('each of ' if require_all else 'any of ') + f'{stats.waited_for}')
    matched, stats.nodes = _wait_for_subscribers(node, pubs, remap, wait_list, require_all,
                                                 wait_for_subscribers_s, settle_s, stop,
                                                 wait_nodes)
    stats.subscribed = [remap.get(t, t) for t in wait_list if t in matched]
    unmatched = [remap.get(t, t) for t in wait_list if t not in matched]
    if (require_all and unmatched) or not matched:
        stats.subscribers_ready = False
        log.warning(f'no subscriber on {unmatched} after {wait_for_subscribers_s:.1f} s; '
                    'replaying anyway')
    elif wait_for_subscribers_s > 0:
        log.info(f'replaying: subscribers on {stats.subscribed}'
                 + (f', none on {unmatched}' if unmatched else '') + f' (nodes {stats.nodes})')
        if settle_s > 0:
            _sleep_until(time.monotonic() + settle_s, stop)

    ack = Duration(seconds=ack_timeout_s)
    t_start = time.monotonic()
    aborted = False
    frame_pubs: set[str] = set()
    frames_unacked = 0
    for _ in range(loop):
        wall0 = time.monotonic()
        bag0: int | None = None
        last_t: int | None = None
        for topic, _msgtype, t_ns, data in read_messages(bag_path, topics=selected):
            if bag0 is None:
                bag0 = t_ns
            if t_ns != last_t:
                if rate is None and frame_pubs:
                    frames_unacked += 1
                    if frames_unacked >= ack_window:
                        for ft in frame_pubs:
                            pubs[ft].wait_for_all_acked(ack)
                        frame_pubs.clear()
                        frames_unacked = 0
                if rate is not None and not _sleep_until(wall0 + (t_ns - bag0) / 1e9 / rate,
                                                         stop):
                    aborted = True
                    break
                if stop is not None and stop.is_set():
                    aborted = True
                    break
                if clock_pub is not None:
                    clock_pub.publish(_clock(t_ns))
                    stats.clock_published += 1
                last_t = t_ns
            pubs[topic].publish(data)
            stats.published[remap.get(topic, topic)] += 1
            frame_pubs.add(topic)
        stats.loops += 1
        if aborted:
            break
    for pub in list(pubs.values()) + ([clock_pub] if clock_pub is not None else []):
        if not pub.wait_for_all_acked(ack):
            stats.all_acked = False
    if not stats.all_acked:
        log.warning(f'not all messages acknowledged within {ack_timeout_s:.1f} s')
    stats.duration_s = time.monotonic() - t_start
    return stats


def _subscribing_nodes(node: Node, pubs: dict[str, Any], remap: Mapping[str, str]
                       ) -> dict[str, set[str]]:
    """Graph view: subscribing node (``/ns/name``) -> the replayed bag topics it subscribes."""
    out: dict[str, set[str]] = {}
    for t in pubs:
        for ep in node.get_subscriptions_info_by_topic(remap.get(t, t)):
            # an endpoint discovered before its node's name is '_NODE_NAME_UNKNOWN_': kept
            # under that name, which keeps the wait going (see _wait_for_subscribers)
            name = f"{ep.node_namespace.rstrip('/')}/{ep.node_name}"
            out.setdefault(name, set()).add(t)
    return out


_UNKNOWN = '_NODE_NAME_UNKNOWN_'



def _wait_for_subscribers(node: Node, pubs: dict[str, Any], remap: Mapping[str, str],
                          wait_list: list[str], require_all: bool, timeout_s: float,
                          settle_s: float, stop: threading.Event | None, wait_nodes: int = 0
                          ) -> tuple[set[str], list[str]]:
    """Topics of ``wait_list`` with a subscriber once the wait is over, and the subscribing
    nodes (see :func:`replay_bag`).

    ``require_all``: until all have one. Otherwise: until at least one has one, every node seen
    subscribing a replayed topic is matched on all the replayed topics it subscribes (our
    publisher's match count reaches the number of subscriptions in the graph), there are at
    least ``wait_nodes`` such nodes, and all that has been unchanged for ``settle_s``. Gives up
    after ``timeout_s`` or when ``stop`` is set.
    """
    deadline = time.monotonic() + timeout_s
    matched: set[str] = set()
    picture: Any = None
    changed = time.monotonic()
    while True:
        now = time.monotonic()
        current = {t for t in wait_list if pubs[t].get_subscription_count() > 0}
        nodes = _subscribing_nodes(node, pubs, remap)
        wanted: dict[str, int] = {}
        for topics in nodes.values():
            for t in topics:
                wanted[t] = wanted.get(t, 0) + 1
        complete = all(pubs[t].get_subscription_count() >= n for t, n in wanted.items()) \
            and not any(name.endswith(_UNKNOWN) for name in nodes)
        now_picture = (current, sorted(nodes), complete)
        if now_picture != picture:
            picture, changed = now_picture, now
        matched = current
        if require_all and len(matched) == len(set(wait_list)):
            return matched, sorted(nodes)
        if not require_all and matched and complete and len(nodes) >= wait_nodes \
                and now - changed >= settle_s:
            return matched, sorted(nodes)
        if now > deadline or (stop is not None and stop.is_set()):
            return matched, sorted(nodes)
        time.sleep(0.02)


def _clock(t_ns: int) -> Any:
    from builtin_interfaces.msg import Time
    from rosgraph_msgs.msg import Clock
    return Clock(clock=Time(sec=t_ns // 1_000_000_000, nanosec=t_ns % 1_000_000_000))


# --------------------------------------------------------------------------- CLI


def _parse_remap(items: list[str]) -> dict[str, str]:
    out = {}
    for item in items:
        src, sep, dst = item.partition(':=')
        if not sep or not src or not dst:
            raise ValueError(f'--remap expects FROM:=TO, got {item!r}')
        out[src] = dst
    return out


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog='sdp-replay',
                                description='Replay an sdp_ros rosbag2 (MCAP) bag.')
    p.add_argument('bag', help='bag directory')
    g = p.add_mutually_exclusive_group()
    g.add_argument('--rate', type=float, default=1.0, help='speed factor (default 1.0)')
    g.add_argument('--fast', action='store_true',
                   help='as fast as the subscribers acknowledge')
    p.add_argument('--clock', action='store_true', help='publish /clock')
    p.add_argument('--loop', type=int, default=1, metavar='N', help='replay N times')
    p.add_argument('--remap', action='append', default=[], metavar='FROM:=TO')
    p.add_argument('--topics', nargs='+', default=None, help='replay only these topics')
    p.add_argument('--wait', type=float, default=10.0, metavar='S',
                   help='wait up to S seconds for subscribers (default 10)')
    p.add_argument('--wait-topics', nargs='+', default=None, metavar='TOPIC',
                   help='bag topics that must all have a subscriber before the replay starts '
                        '(default: start once the image topics (not /ground_truth/*) that '
                        'have subscribers are known and every subscribing node is matched on all '
                        'its inputs)')
    p.add_argument('--wait-nodes', type=int, default=0, metavar='N',
                   help='also wait until N nodes subscribe replayed topics (e.g. the 4 nodes '
                        'of camera_all.launch.py, which start at different times)')
    return p


def split_ros_args(argv: list[str] | None) -> tuple[list[str], list[str]]:
    """``argv`` (default ``sys.argv[1:]``) -> (the tool's own arguments, ``['--ros-args',
    ...]`` or ``[]``)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if '--ros-args' not in argv:
        return argv, []
    i = argv.index('--ros-args')
    return argv[:i], argv[i:]


def main(argv: list[str] | None = None) -> int:
    argv, ros_args = split_ros_args(argv)
    args = build_parser().parse_args(argv)
    try:
        if args.rate is not None and not args.rate > 0:
            raise ValueError('--rate must be > 0')
        if args.loop < 1:
            raise ValueError('--loop must be >= 1')
        remap = _parse_remap(args.remap)
        info = bag_info(args.bag)  # fail fast, before touching DDS
    except (BagError, ValueError) as exc:
        print(f'sdp-replay: error: {exc}', file=sys.stderr)
        return 2
    rclpy.init(args=['sdp-replay'] + ros_args)
    node = rclpy.create_node('sdp_replay')
    code = 0
    try:
        stats = replay_bag(node, args.bag, rate=None if args.fast else args.rate,
                           topics=args.topics, remap=remap, wait_for_subscribers_s=args.wait,
                           publish_clock=args.clock, loop=args.loop,
                           wait_topics=args.wait_topics, wait_nodes=args.wait_nodes)
        for topic, msgtype in stats.skipped.items():
            print(f'sdp-replay: skipped {topic} ({msgtype}: not installed here)')
        if args.wait > 0:
            print(f'sdp-replay: waited for subscribers on {stats.waited_for}; subscribed: '
                  f'{stats.subscribed}; nodes: {stats.nodes}')
        print(f'sdp-replay: {stats.total} messages on {len(stats.published)} topics '
              f'({info.duration_s:.2f} s of bag) in {stats.duration_s:.2f} s'
              + ('' if stats.all_acked else '; some not acknowledged'))
    except (BagError, ValueError) as exc:
        print(f'sdp-replay: error: {exc}', file=sys.stderr)
        code = 2
    except KeyboardInterrupt:
        code = 130
    finally:
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return code


if __name__ == '__main__':
    sys.exit(main())
