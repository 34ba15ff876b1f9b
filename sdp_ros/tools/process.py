"""``sdp-process``: run a node over a bag offline, losing nothing, and record what it publishes.

The node runs as its own process (resolved like ``ros2 run``) on a private DDS domain (a free
``ROS_DOMAIN_ID``, localhost discovery), so nothing reaches a live robot graph. For each colour
frame of the bag (in log-time order) :func:`process_bag` publishes the frame's camera info,
depth (or disparity) and colour message -- the bag's CDR bytes, stamps untouched -- then waits
until the node has answered: a message stamped with the colour stamp on any of its output topics,
a drop counted in its ``/diagnostics`` (bad input: the frame cannot give outputs), or
``timeout_s``. Only then is the next frame fed, so a node slower than the camera drops nothing
(its one-frame mailbox never holds two frames). After the last frame it waits until the outputs
have been quiet for ``settle_s``.

Every message the node publishes (every output topic it advertises, any message type; not
``/rosout``, ``/parameter_events``, ``/diagnostics``) is written, as received, into one MCAP
file (:mod:`sdp_ros.tools.mcap_recorder`); log and publish time = the message's header stamp (the
input stamp the node copied), or the stamp of the frame being processed for header-less types.
The input topics and transports come from :mod:`sdp_ros.tools.process_inputs`.

Example::

    sdp-process --bag bags/realsense_desk --node sdp_node --out out/sdp_realsense.mcap
"""
from __future__ import annotations

import argparse
from collections.abc import Callable
from dataclasses import dataclass, field, replace
import json
import os
from pathlib import Path
import random
import sys
import time
from typing import Any

from sdp_ros.data import bags
from sdp_ros.data.bag_messages import BagError
from sdp_ros.tools.mcap_recorder import McapRecorder, qos_yaml
from sdp_ros.tools.process_inputs import (
    CAMERAS,
    COLOR_ONLY_NODES,
    FeedFrame,
    Inputs,
    header_stamp,
    min_period_s,
    plan_frames,
    plan_inputs,
    stream_frames,
)

#: Topics of the node that are not recorded.
IGNORED_TOPICS = frozenset({'/rosout', '/parameter_events', '/diagnostics'})


# --------------------------------------------------------------------------- processing


@dataclass
class FrameResult:
    """What happened to one input frame."""

    stamp: int
    fed_s: float
    answered_s: float | None = None   # first output stamped with the frame
    last_output_s: float | None = None
    outputs: int = 0
    dropped: bool = False             # the node reported a drop instead of outputs


@dataclass
class ProcessResult:
    """Summary of :func:`process_bag`."""

    bag: str
    node: str
    out: str
    frames: list[FrameResult] = field(default_factory=list)
    counts: dict[str, int] = field(default_factory=dict)
    wall_s: float = 0.0      # node start to end
    process_s: float = 0.0   # first frame fed to the last output
    node_log: str = ''

    @property
    def frames_in(self) -> int:
        return len(self.frames)

    @property
    def frames_out(self) -> int:
        """Frames with at least one output."""
        return sum(1 for f in self.frames if f.outputs > 0)

    @property
    def frames_dropped(self) -> int:
        return sum(1 for f in self.frames if f.dropped and f.outputs == 0)

    @property
    def frames_timed_out(self) -> int:
        return sum(1 for f in self.frames if f.outputs == 0 and not f.dropped)

    def frame_times_s(self) -> list[float]:
        """Per answered frame: feed -> last output with its stamp, seconds."""
        return [f.last_output_s - f.fed_s for f in self.frames if f.last_output_s is not None]

    def summary(self) -> dict[str, Any]:
        times = sorted(self.frame_times_s())
        med = times[len(times) // 2] if times else float('nan')
        return {
            'bag': self.bag, 'node': self.node, 'out': self.out,
            'frames_in': self.frames_in, 'frames_out': self.frames_out,
            'frames_dropped_by_node': self.frames_dropped,
            'frames_timed_out': self.frames_timed_out,
            'messages_out': sum(self.counts.values()), 'topics': dict(sorted(self.counts.items())),
            'time_per_frame_median_s': round(med, 4),
            'wall_per_frame_s': round(self.process_s / max(1, self.frames_in), 4),
            'process_s': round(self.process_s, 2), 'wall_s': round(self.wall_s, 2),
        }


def _free_domain_id() -> int:
    """A ROS_DOMAIN_ID unlikely to be in use here: 101..232, not the current one."""
    current = os.environ.get('ROS_DOMAIN_ID', '0')
    choices = [d for d in range(101, 233) if str(d) != current]
    return random.SystemRandom().choice(choices)


def _node_target(node: str) -> str:
    """``sdp_node`` -> ``sdp_ros/sdp_node``; ``pkg/exe`` and paths unchanged."""
    return node if '/' in node or os.sep in node else f'sdp_ros/{node}'


def process_bag(bag: str | Path, node: str, out: str | Path, *, inputs: Inputs | None = None,
                camera: str | None = None, node_args: list[str] | None = None,
                timeout_s: float = 30.0, settle_s: float = 0.5, ready_timeout_s: float = 30.0,
                domain_id: int | None = None, progress: bool = True,
                on_frame: Callable[[FrameResult], None] | None = None) -> ProcessResult:
    """Run ``node`` over every colour frame of ``bag`` and record its outputs to ``out``.

    Parameters
    ----------
    bag : path
        rosbag2 directory (MCAP or sqlite3 storage) or a single ``.mcap`` / ``.db3`` file.
    node : str
        sdp_ros executable (``sdp_node``), ``package/executable`` or a script path.
    out : path
        MCAP file to write (replaced).
    inputs : Inputs, optional
        Input topics (default: :func:`plan_inputs` with ``camera``).
    node_args : list of str, optional
        Extra ``--ros-args`` for the node (``['-p', 'max_depth_m:=8.0']``).
    timeout_s : float
        Longest wait for a frame's answer before going on (the frame counts as timed out).
    settle_s : float
        After the last frame: wait until no output arrived for this long.
    domain_id : int, optional
        ROS_DOMAIN_ID of the private graph (default: a random one in 101..232).
    """
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    from sdp_ros.tools.node_process import NodeProcess
    from sdp_ros.tools.replay import REPLAY_QOS, message_class
    from sdp_ros.tools.ros_env import FASTDDS_PROFILE

    bag, out = Path(bag), Path(out)
    info = bags.bag_info(bag)
    inputs = inputs or plan_inputs(info.topics, camera)
    exe = Path(node).name if os.sep in node else node.split('/')[-1]
    if exe in COLOR_ONLY_NODES:  # feed (and wait for) what the node subscribes: colour only
        inputs = replace(inputs, depth=None, info=None)
    ros_args = inputs.ros_args(exe) + list(node_args or []) + ['-p', 'diagnostics_period_s:=0.2']
    frames = plan_frames(bag, inputs)
    if not frames:
        raise BagError(f'{bag}: no messages on the colour topic {inputs.color}')
    if exe not in COLOR_ONLY_NODES and any(f.depth_stamp not in (None, f.stamp) for f in frames):
        # colour and depth stamps differ: tell the synchronizer the streams' smallest step, so
        # it pairs each frame at once instead of waiting for the next one (which we only feed
        # after the answer); the last frame would otherwise never be paired
        step = min_period_s(frames)
        if step != float('inf'):
            ros_args += ['-p', f'sync_min_period_s:={0.99 * step:.6f}']
    domain = _free_domain_id() if domain_id is None else int(domain_id)
    env = {'ROS_DOMAIN_ID': str(domain), 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}
    if FASTDDS_PROFILE.is_file() and 'FASTRTPS_DEFAULT_PROFILES_FILE' not in os.environ:
        env['FASTRTPS_DEFAULT_PROFILES_FILE'] = str(FASTDDS_PROFILE)
    result = ProcessResult(str(bag), node, str(out))
    if out.exists():
        out.unlink()
    recorder = McapRecorder(out)
    context = rclpy.Context()
    saved = {k: os.environ.get(k) for k in env}
    os.environ.update(env)  # our own participant joins the same private graph
    t_start = time.monotonic()
    proc: Any = None
    try:
        rclpy.init(context=context, domain_id=domain)
        rnode = rclpy.create_node('sdp_process', context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(rnode)
        pubs = {t: rnode.create_publisher(message_class(info.topics[t]), t, REPLAY_QOS)
                for t in inputs.topics}
        proc = NodeProcess(_node_target(node), args=ros_args, env=env, graph_node=rnode,
                           ready_timeout=ready_timeout_s)
        proc.start()
        node_name = proc.node_name
        out_topics = _wait_for_outputs(rnode, node_name, executor, ready_timeout_s)
        state = _Collector(recorder, frames)
        rec_qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                             reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.VOLATILE)
        subs = []
        for topic, msgtype in sorted(out_topics.items()):
            offered = rnode.get_publishers_info_by_topic(topic)
            recorder.add_channel(topic, msgtype, qos_yaml(offered[0].qos_profile)
                                 if offered else '')
            cls = message_class(msgtype)
            has_header = next(iter(cls.get_fields_and_field_types().values()), '') == \
                'std_msgs/Header'
            subs.append(rnode.create_subscription(cls, topic, state.callback(topic, has_header),
                                                  rec_qos, raw=True))
        from diagnostic_msgs.msg import DiagnosticArray
        subs.append(rnode.create_subscription(DiagnosticArray, '/diagnostics',
                                              state.diagnostics(node_name), 10))
        _wait_matched(rnode, executor, pubs, inputs, subs[:-1], ready_timeout_s)
        bar = _progress(len(frames), f'{exe} {bag.name}', progress)
        for k, (fr, parts) in enumerate(stream_frames(bag, inputs, frames)):
            res = FrameResult(fr.stamp, time.monotonic())
            state.begin(k, res)
            result.frames.append(res)
            for topic, data in parts:
                pubs[topic].publish(data)
            deadline = res.fed_s + timeout_s
            while not state.resolved() and time.monotonic() < deadline:
                executor.spin_once(timeout_sec=0.01)
                if not proc.running():
                    raise BagError(f'{node} exited (code {proc.proc.poll()}); log:\n'
                                   f'{proc.output()[-3000:]}')
            if bar is not None:
                bar.update(1)
            if on_frame is not None:
                on_frame(res)
        if bar is not None:
            bar.close()
        while time.monotonic() - state.last_rx < settle_s:
            executor.spin_once(timeout_sec=0.02)
        result.counts = dict(recorder.counts)
        result.process_s = state.last_rx - result.frames[0].fed_s
    finally:
        result.wall_s = time.monotonic() - t_start
        if proc is not None:
            proc.stop()
            result.node_log = proc.output()
        recorder.close()
        if context.ok():
            context.shutdown()
        for key, old in saved.items():
            if old is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = old
    return result


class _Collector:
    """Subscription callbacks: write outputs, attribute them to frames, watch drops."""

    def __init__(self, recorder: McapRecorder, frames: list[FeedFrame]) -> None:
        self.recorder = recorder
        self.by_stamp: dict[int, FrameResult] = {}
        self.current: FrameResult | None = None
        self.current_stamp = frames[0].stamp
        self.last_rx = time.monotonic()
        self._drops = 0
        self._drops_at_begin = 0

    def begin(self, k: int, res: FrameResult) -> None:
        self.current = res
        self.current_stamp = res.stamp
        self.by_stamp.setdefault(res.stamp, res)
        self._drops_at_begin = self._drops

    def resolved(self) -> bool:
        cur = self.current
        if cur is None:
            return True
        if cur.outputs > 0:
            return True
        if self._drops > self._drops_at_begin:
            cur.dropped = True
            return True
        return False

    def callback(self, topic: str, has_header: bool) -> Callable[[bytes], None]:
        def cb(data: bytes) -> None:
            now = time.monotonic()
            self.last_rx = now
            stamp = header_stamp(data) if has_header else None
            if stamp is None:
                stamp = self.current_stamp
            self.recorder.write(topic, stamp, data)
            res = self.by_stamp.get(stamp)
            if res is not None:
                res.outputs += 1
                if res.answered_s is None:
                    res.answered_s = now
                res.last_output_s = now
        return cb

    def diagnostics(self, node_name: str) -> Callable[[Any], None]:
        def cb(msg: Any) -> None:
            for status in msg.status:
                if not status.name.startswith(f'{node_name}:'):
                    continue
                total = 0
                for kv in status.values:
                    key = kv.key
                    if key.startswith('dropped_') and key != 'dropped_stale':
                        total += int(kv.value)
                self._drops = max(self._drops, total)
        return cb


def _wait_for_outputs(rnode: Any, node_name: str, executor: Any, timeout_s: float
                      ) -> dict[str, str]:
    """The node's advertised topics (topic -> type), once the list is stable for 0.5 s."""
    deadline = time.monotonic() + timeout_s
    last: dict[str, str] = {}
    stable_since = time.monotonic()
    while time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
        found: dict[str, str] = {}
        for ns in ('/', ''):
            try:
                pairs = rnode.get_publisher_names_and_types_by_node(node_name, ns or '/')
            except Exception:  # noqa: BLE001 - node not discovered yet
                continue
            for topic, types in pairs:
                if topic not in IGNORED_TOPICS and types:
                    found[topic] = types[0]
            break
        if found != last:
            last, stable_since = found, time.monotonic()
        elif found and time.monotonic() - stable_since > 0.5:
            return found
    if last:
        return last
    raise BagError(f'{node_name} advertised no output topics within {timeout_s:.0f} s')


def _wait_matched(rnode: Any, executor: Any, pubs: dict[str, Any], inputs: Inputs,
                  subs: list[Any], timeout_s: float) -> None:
    """Until the node subscribes our colour (and depth) and our recorders see its publishers."""
    wanted = [t for t in (inputs.color, inputs.depth) if t]
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.02)
        if all(pubs[t].get_subscription_count() > 0 for t in wanted) and \
                all(s.get_publisher_count() > 0 for s in subs):
            break
    else:
        missing = [t for t in wanted if pubs[t].get_subscription_count() == 0]
        raise BagError(f'the node did not subscribe {missing} within {timeout_s:.0f} s '
                       '(wrong --color-topic / --depth-topic?)')
    end = time.monotonic() + 0.3  # let the node's side finish matching (see replay.settle_s)
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=0.02)


def _progress(total: int, desc: str, enabled: bool) -> Any:
    if not enabled:
        return None
    from tqdm import tqdm
    return tqdm(total=total, desc=desc, unit='frame', disable=None)


# --------------------------------------------------------------------------- CLI


def format_summary(s: dict[str, Any]) -> str:
    lines = [f"sdp-process: {s['node']} on {s['bag']} -> {s['out']}",
             f"  frames in {s['frames_in']}, frames out {s['frames_out']} "
             f"(dropped by the node {s['frames_dropped_by_node']}, timed out "
             f"{s['frames_timed_out']}), {s['messages_out']} messages",
             f"  time per frame: median {s['time_per_frame_median_s'] * 1e3:.0f} ms feed -> "
             f"last output; {s['wall_per_frame_s'] * 1e3:.0f} ms per frame over the run "
             f"({s['process_s']:.1f} s; {s['wall_s']:.1f} s with the node's start)"]
    for topic, n in s['topics'].items():
        lines.append(f'  {topic}: {n}')
    return '\n'.join(lines)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog='sdp-process',
        description='Run an sdp_ros node over a bag offline (every frame, waiting for the '
                    "node's outputs) and record its outputs, with the input stamps, to MCAP.")
    p.add_argument('--bag', required=True,
                   help='rosbag2 directory (MCAP or sqlite3 storage) or a single .mcap / .db3 '
                        'file (e.g. recorded by Foxglove, without metadata.yaml)')
    p.add_argument('--node', required=True,
                   help='sdp_ros executable (sdp_node, discovery_node, saliency_node, '
                        'passthrough_node, people_detector) or package/executable')
    p.add_argument('--out', required=True, type=Path, help='MCAP file to write')
    p.add_argument('--camera', choices=CAMERAS, default=None,
                   help='input topics of this camera (default: detected from the bag)')
    p.add_argument('--color-topic', default=None,
                   help='colour topic (sensor_msgs/Image, or CompressedImage .../compressed)')
    p.add_argument('--depth-topic', default=None,
                   help='depth topic (Image, CompressedImage .../compressedDepth, or '
                        'stereo_msgs/DisparityImage)')
    p.add_argument('--info-topic', default=None, help='colour camera_info topic')
    p.add_argument('--timeout', type=float, default=30.0, metavar='S',
                   help="longest wait for a frame's outputs, s (default 30)")
    p.add_argument('--summary-json', type=Path, default=None, help='also write the summary')
    p.add_argument('--no-progress', action='store_true')
    return p


def main(argv: list[str] | None = None) -> int:
    from sdp_ros.tools.replay import split_ros_args
    argv, ros_args = split_ros_args(argv)
    node_args = ros_args[1:]  # without the '--ros-args' marker (process_bag adds its own)
    args = build_parser().parse_args(argv)
    try:
        info = bags.bag_info(args.bag)
        explicit = args.color_topic is not None
        inputs = plan_inputs(info.topics, None if explicit else args.camera, args.color_topic,
                             args.depth_topic, args.info_topic)
        res = process_bag(args.bag, args.node, args.out, inputs=inputs, node_args=node_args,
                          timeout_s=args.timeout, progress=not args.no_progress)
    except (BagError, FileNotFoundError, RuntimeError, ValueError) as exc:
        print(f'sdp-process: error: {exc}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    summary = res.summary()
    print(format_summary(summary))
    if args.summary_json is not None:
        args.summary_json.write_text(json.dumps(summary, indent=2, sort_keys=True) + '\n')
    if res.frames_timed_out:
        print(f'sdp-process: {res.frames_timed_out} frame(s) got no output within '
              f'{args.timeout:.0f} s', file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
