"""``sdp-process``: run a node, or a chain of nodes, over a bag offline, losing nothing.

Each node runs as its own process (resolved like ``ros2 run``, its log next to the output MCAP)
on a private DDS domain (a free ``ROS_DOMAIN_ID``, localhost discovery), so nothing reaches a
live robot graph. :func:`~sdp_ros.tools.process_inputs.plan_frames` first pairs colour and depth
like the nodes' live synchronizer (each depth used once; a colour frame without a partner is
reported as unpaired and never fed). For each pair, in stamp order, :func:`process_bag`
publishes the frame's camera info, depth (or disparity) and colour message -- the bag's CDR
bytes, stamps untouched -- then waits until **every node of the chain** has answered (a message
stamped with the colour stamp on one of its output topics), a node counted a drop in its
``/diagnostics`` (bad input: the frame cannot give outputs), or ``timeout_s``. Only then is the
next frame fed, so a node slower than the camera drops nothing. The first node reads the bag;
a later one (``people_detector`` in ``rois`` or ``crops`` mode behind ``sdp_node``) reads the
earlier nodes' outputs (:data:`CHAIN_INPUTS`) and the bag's colour.

Every message the nodes publish (every output topic they advertise, any message type; not
``/rosout``, ``/parameter_events``, ``/diagnostics``) is written, as received, into one MCAP
file (:mod:`sdp_ros.tools.mcap_recorder`); log and publish time = the message's header stamp (the
input stamp the node copied), or the stamp of the frame being processed for header-less types.
The input topics and transports come from :mod:`sdp_ros.tools.process_inputs`.

Example::

    sdp-process --bag bags/realsense_desk --node sdp_node --out out/sdp_realsense.mcap
    sdp-process --bag B --node sdp_node --node 'people_detector -p input_mode:=rois' --out o.mcap
"""
from __future__ import annotations

import argparse
from collections import Counter
from collections.abc import Callable, Sequence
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
    CHAIN_INPUTS,
    COLOR_ONLY_NODES,
    FeedFrame,
    Inputs,
    NodeSpec,
    detect_camera,
    header_stamp,
    min_period_s,
    node_name,
    plan_frames,
    plan_inputs,
    plan_lines,
    stream_frames,
)

#: Topics of the node that are not recorded.
IGNORED_TOPICS = frozenset({'/rosout', '/parameter_events', '/diagnostics'})


# --------------------------------------------------------------------------- processing


@dataclass
class FrameResult:
    """What happened to one input frame (``outputs``: per node of the chain)."""

    stamp: int
    fed_s: float
    answered_s: float | None = None   # every node's first output stamped with the frame
    last_output_s: float | None = None
    outputs: Counter[str] = field(default_factory=Counter)
    dropped: bool = False             # a node reported a drop instead of outputs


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
    nodes: list[str] = field(default_factory=list)       # node names, chain order
    node_logs: dict[str, str] = field(default_factory=dict)  # node name -> log file
    unpaired: int = 0        # colour frames without a depth partner (not fed)
    unused_depth: int = 0    # depth messages without a colour partner

    def _complete(self, f: FrameResult) -> bool:
        return all(f.outputs[n] > 0 for n in self.nodes) if self.nodes else sum(
            f.outputs.values()) > 0

    @property
    def frames_in(self) -> int:
        return len(self.frames)

    @property
    def frames_out(self) -> int:
        """Frames with outputs of every node of the chain."""
        return sum(1 for f in self.frames if self._complete(f))

    @property
    def frames_dropped(self) -> int:
        return sum(1 for f in self.frames if f.dropped and not self._complete(f))

    @property
    def frames_timed_out(self) -> int:
        return sum(1 for f in self.frames if not f.dropped and not self._complete(f))

    def frame_times_s(self) -> list[float]:
        """Per answered frame: feed -> last output with its stamp, seconds."""
        return [f.last_output_s - f.fed_s for f in self.frames if f.last_output_s is not None]

    def summary(self) -> dict[str, Any]:
        times = sorted(self.frame_times_s())
        med = times[len(times) // 2] if times else float('nan')
        return {
            'bag': self.bag, 'node': self.node, 'out': self.out,
            'frames_in': self.frames_in, 'frames_out': self.frames_out,
            'frames_unpaired': self.unpaired, 'depth_unused': self.unused_depth,
            'frames_dropped_by_node': self.frames_dropped,
            'frames_timed_out': self.frames_timed_out,
            'messages_out': sum(self.counts.values()), 'topics': dict(sorted(self.counts.items())),
            'time_per_frame_median_s': round(med, 4),
            'wall_per_frame_s': round(self.process_s / max(1, self.frames_in), 4),
            'process_s': round(self.process_s, 2), 'wall_s': round(self.wall_s, 2),
            'node_logs': dict(self.node_logs),
        }


def sync_settings(node_args: list[str]) -> dict[str, Any]:
    """The synchronizer parameters among ``-p name:=value`` node arguments (for pairing the bag
    like the node): ``slop_s``, ``queue_size``, ``exact_sync``; the nodes' defaults otherwise."""
    from sdp_ros.nodes.rgbd_base import COMMON_PARAMS
    out: dict[str, Any] = {spec.name: spec.default for spec in COMMON_PARAMS
                           if spec.name in ('slop_s', 'queue_size', 'exact_sync')}
    for i, a in enumerate(node_args[:-1]):
        if a not in ('-p', '--param'):
            continue
        name, sep, value = node_args[i + 1].partition(':=')
        if not sep or name not in out:
            continue
        if name == 'exact_sync':
            out[name] = value.strip().lower() in ('true', '1', 'yes')
        else:
            out[name] = int(value) if name == 'queue_size' else float(value)
    return out


def _free_domain_id() -> int:
    """A ROS_DOMAIN_ID unlikely to be in use here: 101..232, not the current one."""
    current = os.environ.get('ROS_DOMAIN_ID', '0')
    choices = [d for d in range(101, 233) if str(d) != current]
    return random.SystemRandom().choice(choices)


def _node_target(node: str) -> str:
    """``sdp_node`` -> ``sdp_ros/sdp_node``; ``pkg/exe`` and paths unchanged."""
    return node if '/' in node or os.sep in node else f'sdp_ros/{node}'


def process_bag(bag: str | Path, node: str | Sequence[str], out: str | Path, *,
                inputs: Inputs | None = None, camera: str | None = None,
                node_args: list[str] | None = None, timeout_s: float = 30.0,
                settle_s: float = 0.5, ready_timeout_s: float = 30.0,
                domain_id: int | None = None, progress: bool = True,
                on_frame: Callable[[FrameResult], None] | None = None,
                report: Callable[[str], None] | None = None,
                preset: str = '') -> ProcessResult:
    """Run ``node`` (or a chain of nodes) over every paired frame of ``bag``; record to ``out``.

    Parameters
    ----------
    bag : path
        rosbag2 directory (MCAP or sqlite3 storage) or a single ``.mcap`` / ``.db3`` file.
    node : str or sequence of str
        sdp_ros executable (``sdp_node``), ``package/executable`` or a script path, optionally
        followed by that node's own ``--ros-args`` (``'people_detector -p input_mode:=rois'``).
        A sequence is a chain: the first node reads the bag, each later one also the earlier
        node's outputs (:data:`CHAIN_INPUTS`).
    out : path
        MCAP file to write (replaced); the node logs go next to it (``<out stem>.<node>.log``).
    inputs : Inputs, optional
        Input topics (default: :func:`plan_inputs` with ``camera``).
    node_args : list of str, optional
        Extra ``--ros-args`` for every node (``['-p', 'max_depth_m:=8.0']``).
    timeout_s : float
        Longest wait for a frame's answer before going on (the frame counts as timed out).
    settle_s : float
        After the last frame: wait until no output arrived for this long.
    domain_id : int, optional
        ROS_DOMAIN_ID of the private graph (default: a random one in 101..232).
    report : callable, optional
        Called with each line of the plan (topics, preset, pairing counts, node logs).
    preset : str
        How the topics were chosen, for the plan (``'realsense (detected)'``).
    """
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    from sdp_ros.tools.node_process import NodeProcess
    from sdp_ros.tools.replay import REPLAY_QOS, message_class
    from sdp_ros.tools.ros_env import FASTDDS_PROFILE

    bag, out = Path(bag), Path(out)
    specs = [NodeSpec.parse(n) for n in ([node] if isinstance(node, str) else node)]
    if not specs:
        raise ValueError('no node to run')
    info = bags.bag_info(bag)
    inputs = inputs or plan_inputs(info.topics, camera)
    color_only = all(sp.exe in COLOR_ONLY_NODES for sp in specs)
    if color_only:  # feed (and wait for) what the nodes subscribe: colour only
        inputs = replace(inputs, depth=None, info=None)
    common = list(node_args or [])
    rgbd = next((sp for sp in specs if sp.exe not in COLOR_ONLY_NODES), specs[0])
    plan = plan_frames(bag, inputs, **sync_settings(common + list(rgbd.args)))
    frames = plan.frames
    if not plan.color_count:
        raise BagError(f'{bag}: no messages on the colour topic {inputs.color}')
    names = [node_name(sp) for sp in specs]
    all_args = []
    for k, sp in enumerate(specs):
        args = inputs.ros_args(sp.exe)
        if k > 0:  # inputs from the node before it in the chain
            for rel, up in CHAIN_INPUTS.get(sp.exe, {}).items():
                args += ['-r', f'{rel}:=/{names[k - 1]}/{up}']
        args += common + list(sp.args) + ['-p', 'diagnostics_period_s:=0.2']
        if sp.exe not in COLOR_ONLY_NODES and any(f.depth_stamp not in (None, f.stamp)
                                                  for f in frames):
            # colour and depth stamps differ: tell the synchronizer the fed streams' smallest
            # step, so it pairs each frame at once instead of waiting for the next one (which we
            # only feed after the answer); the last frame would otherwise never be paired
            step = min_period_s(frames)
            if step != float('inf'):
                args += ['-p', f'sync_min_period_s:={0.99 * step:.6f}']
        all_args.append(args)
    logs = {n: str(out.with_name(f'{out.stem}.{n}.log')) for n in names}
    result = ProcessResult(str(bag), ' -> '.join(names), str(out), nodes=names, node_logs=logs,
                           unpaired=len(plan.unpaired_color), unused_depth=plan.unused_depth)
    if report is not None:
        for line in plan_lines(inputs, plan, specs, logs, preset):
            report(line)
    if not frames:
        raise BagError(f'{bag}: no colour frame has a depth partner within the slop')
    domain = _free_domain_id() if domain_id is None else int(domain_id)
    env = {'ROS_DOMAIN_ID': str(domain), 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}
    if FASTDDS_PROFILE.is_file() and 'FASTRTPS_DEFAULT_PROFILES_FILE' not in os.environ:
        env['FASTRTPS_DEFAULT_PROFILES_FILE'] = str(FASTDDS_PROFILE)
    if out.exists():
        out.unlink()
    out.parent.mkdir(parents=True, exist_ok=True)
    recorder = McapRecorder(out)
    context = rclpy.Context()
    saved = {k: os.environ.get(k) for k in env}
    os.environ.update(env)  # our own participant joins the same private graph
    t_start = time.monotonic()
    procs: list[Any] = []
    try:
        rclpy.init(context=context, domain_id=domain)
        rnode = rclpy.create_node('sdp_process', context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(rnode)
        pubs = {t: rnode.create_publisher(message_class(info.topics[t]), t, REPLAY_QOS)
                for t in inputs.topics}
        for sp, args, name in zip(specs, all_args, names, strict=True):
            proc = NodeProcess(_node_target(sp.target), args=args, env=env, graph_node=rnode,
                               ready_timeout=ready_timeout_s, log_path=logs[name],
                               node_name=name)
            procs.append(proc)
            proc.start()
        owner: dict[str, str] = {}
        node_subs: dict[str, set[str]] = {}
        for name in names:
            pub_topics, sub_topics = _wait_for_graph(rnode, name, executor, ready_timeout_s)
            node_subs[name] = sub_topics
            for topic, msgtype in pub_topics.items():
                owner[topic] = name
                owner.setdefault(f'type:{topic}', msgtype)
        _check_chain(names, node_subs, owner, inputs, specs)
        state = _Collector(recorder, frames, names)
        rec_qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                             reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.VOLATILE)
        subs = []
        for topic in sorted(t for t in owner if not t.startswith('type:')):
            msgtype = owner[f'type:{topic}']
            offered = rnode.get_publishers_info_by_topic(topic)
            recorder.add_channel(topic, msgtype, qos_yaml(offered[0].qos_profile)
                                 if offered else '')
            cls = message_class(msgtype)
            has_header = next(iter(cls.get_fields_and_field_types().values()), '') == \
                'std_msgs/Header'
            subs.append(rnode.create_subscription(
                cls, topic, state.callback(topic, owner[topic], has_header), rec_qos, raw=True))
        from diagnostic_msgs.msg import DiagnosticArray
        subs.append(rnode.create_subscription(DiagnosticArray, '/diagnostics',
                                              state.diagnostics(), 10))
        _wait_matched(rnode, executor, pubs, node_subs, subs[:-1], ready_timeout_s)
        bar = _progress(len(frames), f'{specs[-1].exe} {bag.name}', progress)
        for k, (fr, parts) in enumerate(stream_frames(bag, inputs, frames)):
            res = FrameResult(fr.stamp, time.monotonic())
            state.begin(k, res)
            result.frames.append(res)
            for topic, data in parts:
                pubs[topic].publish(data)
            deadline = res.fed_s + timeout_s
            while not state.resolved() and time.monotonic() < deadline:
                executor.spin_once(timeout_sec=0.01)
                for sp, proc in zip(specs, procs, strict=True):
                    if not proc.running():
                        raise BagError(f'{sp.exe} exited (code {proc.proc.poll()}); log '
                                       f'{proc.log_path}:\n{proc.output()[-3000:]}')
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
        outputs = []
        for proc in procs:
            proc.stop()
            outputs.append(proc.output())
        result.node_log = '\n'.join(outputs)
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
    """Subscription callbacks: write outputs, attribute them to frames and nodes, watch drops."""

    def __init__(self, recorder: McapRecorder, frames: list[FeedFrame], nodes: list[str]
                 ) -> None:
        self.recorder = recorder
        self.nodes = nodes
        self.by_stamp: dict[int, FrameResult] = {}
        self.current: FrameResult | None = None
        self.current_stamp = frames[0].stamp
        self.last_rx = time.monotonic()
        self._drops: Counter[str] = Counter()
        self._drops_at_begin: Counter[str] = Counter()

    def begin(self, k: int, res: FrameResult) -> None:
        self.current = res
        self.current_stamp = res.stamp
        self.by_stamp.setdefault(res.stamp, res)
        self._drops_at_begin = Counter(self._drops)

    def resolved(self) -> bool:
        cur = self.current
        if cur is None:
            return True
        if all(cur.outputs[n] > 0 for n in self.nodes):
            return True
        if any(self._drops[n] > self._drops_at_begin[n] for n in self.nodes):
            cur.dropped = True
            return True
        return False

    def callback(self, topic: str, node: str, has_header: bool) -> Callable[[bytes], None]:
        def cb(data: bytes) -> None:
            now = time.monotonic()
            self.last_rx = now
            stamp = header_stamp(data) if has_header else None
            if stamp is None:
                stamp = self.current_stamp
            self.recorder.write(topic, stamp, data)
            res = self.by_stamp.get(stamp)
            if res is not None:
                res.outputs[node] += 1
                if res.answered_s is None and all(res.outputs[n] > 0 for n in self.nodes):
                    res.answered_s = now
                res.last_output_s = now
        return cb

    def diagnostics(self) -> Callable[[Any], None]:
        def cb(msg: Any) -> None:
            for status in msg.status:
                name = status.name.split(':', 1)[0]
                if name not in self.nodes:
                    continue
                total = 0
                for kv in status.values:
                    key = kv.key
                    if key.startswith('dropped_') and key != 'dropped_stale':
                        total += int(kv.value)
                self._drops[name] = max(self._drops[name], total)
        return cb


_GRAPH_TOPICS = IGNORED_TOPICS | {'/clock'}


def _wait_for_graph(rnode: Any, node_name: str, executor: Any, timeout_s: float
                    ) -> tuple[dict[str, str], set[str]]:
    """The node's advertised topics (topic -> type) and subscribed topics, once both lists are
    stable for 0.5 s."""
    deadline = time.monotonic() + timeout_s
    last: tuple[dict[str, str], set[str]] = ({}, set())
    stable_since = time.monotonic()
    while time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
        try:
            pairs = rnode.get_publisher_names_and_types_by_node(node_name, '/')
            sub_pairs = rnode.get_subscriber_names_and_types_by_node(node_name, '/')
        except Exception:  # noqa: BLE001 - node not discovered yet
            continue
        found = ({t: types[0] for t, types in pairs if t not in _GRAPH_TOPICS and types},
                 {t for t, _ in sub_pairs if t not in _GRAPH_TOPICS})
        if found != last:
            last, stable_since = found, time.monotonic()
        elif found[0] and time.monotonic() - stable_since > 0.5:
            return found
    if last[0]:
        return last
    raise BagError(f'{node_name} advertised no output topics within {timeout_s:.0f} s')


def _check_chain(names: list[str], node_subs: dict[str, set[str]], owner: dict[str, str],
                 inputs: Inputs, specs: list[NodeSpec]) -> None:
    """Refuse a chain in which a node reads an earlier node's output nobody publishes (e.g.
    ``people_detector -p input_mode:=rois`` without ``sdp_node`` before it)."""
    for k, (name, sp) in enumerate(zip(names, specs, strict=True)):
        for rel in CHAIN_INPUTS.get(sp.exe, {}):
            wanted = f'/{names[k - 1]}/{CHAIN_INPUTS[sp.exe][rel]}' if k > 0 else f'/{rel}'
            if wanted in node_subs[name] and owner.get(wanted) is None \
                    and wanted not in inputs.topics:
                raise BagError(
                    f'{name} reads {wanted}, which no earlier node publishes and the bag does '
                    f'not feed: put the node producing it first (--node sdp_node --node '
                    f"'{' '.join([sp.exe, *sp.args])}')")


def _wait_matched(rnode: Any, executor: Any, pubs: dict[str, Any],
                  node_subs: dict[str, set[str]], subs: list[Any], timeout_s: float) -> None:
    """Until every node's bag inputs match our publishers and our recorders see the nodes'
    publishers."""
    wanted = sorted({t for topics in node_subs.values() for t in topics if t in pubs
                     and not t.endswith('camera_info')})
    if not wanted:
        raise BagError(f'no node subscribes the bag topics {sorted(pubs)} (wrong '
                       '--color-topic / --depth-topic?)')
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.02)
        if all(pubs[t].get_subscription_count() > 0 for t in wanted) and \
                all(s.get_publisher_count() > 0 for s in subs):
            break
    else:
        missing = [t for t in wanted if pubs[t].get_subscription_count() == 0]
        raise BagError(f'the nodes did not subscribe {missing} within {timeout_s:.0f} s')
    # let the nodes' side finish matching (see replay.settle_s); a node reading an earlier
    # node's reliable outputs must match that node's publishers too, which we cannot observe
    end = time.monotonic() + (0.3 if len(node_subs) == 1 else 1.5)
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=0.02)


def _progress(total: int, desc: str, enabled: bool) -> Any:
    if not enabled:
        return None
    from tqdm import tqdm
    return tqdm(total=total, desc=desc, unit='frame', disable=None)


# --------------------------------------------------------------------------- CLI


def format_summary(s: dict[str, Any]) -> str:
    med = s['time_per_frame_median_s']
    lines = [f"sdp-process: {s['node']} on {s['bag']} -> {s['out']}",
             f"  frames fed {s['frames_in']}, with every node's outputs {s['frames_out']} "
             f"(dropped by a node {s['frames_dropped_by_node']}, timed out "
             f"{s['frames_timed_out']}; not fed: {s['frames_unpaired']} colour frame(s) without "
             f"a depth partner), {s['messages_out']} messages",
             '  latency: median ' + (f'{med * 1e3:.0f} ms' if med == med else '- (no output)')
             + ' from feeding a frame to its last output',
             f"  throughput: {s['wall_per_frame_s'] * 1e3:.0f} ms per frame over the run "
             f"({s['process_s']:.1f} s; {s['wall_s']:.1f} s with the nodes' start); can be less "
             "than the latency: the next frame is fed at every node's first output, so a frame's "
             'remaining outputs overlap the next frame']
    for topic, n in s['topics'].items():
        lines.append(f'  {topic}: {n}')
    for name, path in s.get('node_logs', {}).items():
        lines.append(f'  {name} log: {path}')
    return '\n'.join(lines)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog='sdp-process',
        usage='%(prog)s --bag BAG --node NODE [--node NODE ...] --out OUT [options] '
              '[--ros-args ARGS]',
        description='Run an sdp_ros node, or a chain of nodes, over a bag offline (every '
                    "paired frame, waiting for the nodes' outputs) and record their outputs, "
                    'with the input stamps, to one MCAP.',
        epilog='Anything after --ros-args goes to every node (e.g. --ros-args -p '
               'max_depth_m:=8.0 -p slop_s:=0.02); the pairing of the bag uses the same '
               "slop_s / queue_size / exact_sync. One node's own arguments go with it: --node "
               "'people_detector -p input_mode:=rois'. Chain: --node sdp_node --node "
               "'people_detector -p input_mode:=crops' (the detector reads sdp_node's rois / "
               'crops).')
    p.add_argument('--bag', required=True,
                   help='rosbag2 directory (MCAP or sqlite3 storage) or a single .mcap / .db3 '
                        'file (e.g. recorded by Foxglove, without metadata.yaml)')
    p.add_argument('--node', required=True, action='append',
                   help='sdp_ros executable (sdp_node, discovery_node, saliency_node, '
                        'passthrough_node, people_detector) or package/executable, optionally '
                        "with its own arguments ('people_detector -p input_mode:=rois'); "
                        "repeat for a chain (later nodes read the earlier one's outputs)")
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


def _preset(bag_topics: dict[str, str], camera: str | None, explicit: bool) -> str:
    if explicit:
        return 'the given topics'
    if camera is not None:
        return f'camera preset {camera}'
    try:
        return f'camera preset {detect_camera(bag_topics)} (detected)'
    except BagError:
        return ''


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
                          timeout_s=args.timeout, progress=not args.no_progress,
                          report=print, preset=_preset(info.topics, args.camera, explicit))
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
              f'{args.timeout:.0f} s (node logs: {", ".join(res.node_logs.values())})',
              file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
