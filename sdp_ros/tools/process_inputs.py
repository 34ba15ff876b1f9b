"""Input plan of ``sdp-process``: which bag topics feed the node, and frame by frame what.

A node is wired to a bag by its colour, depth (or disparity) and camera-info topics and their
transports; :func:`plan_inputs` chooses them from explicit topic names, a camera preset or the
bag's own layout (:mod:`sdp_ros.data.bag_layouts`), and :meth:`Inputs.ros_args` turns them into
the node's remaps and parameters. :func:`plan_frames` pairs colour and depth like the nodes' live
synchronizer (each depth used once; colour frames without a partner are reported, not fed) and
adds the camera info nearest in stamp (reading headers only), and :func:`stream_frames` then yields
each frame's CDR bytes in order while holding only messages a later frame still needs, so a long
bag is fed without loading it. :class:`NodeSpec` and :data:`CHAIN_INPUTS` describe a chain
of nodes (a detector behind ``sdp_node``) and :func:`plan_lines` says what was decided. Pure
module (no rclpy).
"""
from __future__ import annotations

from collections import Counter, defaultdict
from collections.abc import Iterator
from dataclasses import dataclass
import os
from pathlib import Path
import shlex
import struct

from sdp_ros.data import bag_layouts, bag_messages, bags
from sdp_ros.data.bag_messages import BagError
from sdp_ros.messages import topics as topic_names
from sdp_ros.messages.sync import ApproximateTimeSynchronizer

__all__ = ['CAMERAS', 'CHAIN_INPUTS', 'COLOR_ONLY_NODES', 'FeedFrame', 'FramePlan', 'Inputs',
           'NodeSpec', 'camera_layout', 'detect_camera', 'header_stamp', 'min_period_s',
           'node_name', 'plan_frames', 'plan_inputs', 'plan_lines', 'stream_frames']

#: Camera presets (``--camera``): the bag layouts of :mod:`sdp_ros.data.bag_layouts` and the
#: drivers' topics of :data:`sdp_ros.messages.topics.CAMERA_PRESETS` (both ZED generations).
CAMERAS = tuple(dict.fromkeys([*bag_layouts.STYLE_TOPICS, *topic_names.CAMERA_PRESETS]))
#: Preset node input -> bag layout key.
_LAYOUT_KEYS = {'color/image': 'color', 'color/camera_info': 'color_info',
                'depth/image': 'depth', 'disparity': 'disparity'}


def camera_layout(camera: str) -> dict[str, str]:
    """Bag layout (``color``, ``color_info``, ``depth`` or ``disparity``) of a camera preset."""
    if camera in bag_layouts.STYLE_TOPICS:
        return bag_layouts.STYLE_TOPICS[camera]
    if camera not in topic_names.CAMERA_PRESETS:
        raise BagError(f'unknown camera {camera!r}; expected one of {CAMERAS}')
    return {_LAYOUT_KEYS[k]: t for k, t in topic_names.CAMERA_PRESETS[camera].absolute().items()}


def detect_camera(bag_topics: dict[str, str]) -> str:
    """The camera preset whose colour topic (raw or ``/compressed``) the bag has."""
    try:
        return bag_layouts.detect_layout(bag_topics)[0]
    except BagError:
        for name in CAMERAS:
            color = camera_layout(name)['color']
            if color in bag_topics or topic_names.transport_topic(color, 'compressed') in \
                    bag_topics:
                return name
        raise
#: Nodes that take colour only: executable -> their image input (relative topic).
COLOR_ONLY_NODES = {'people_detector': 'image'}
#: Inputs a node takes from an earlier node of the chain: executable -> its relative input ->
#: the earlier node's output (relative to that node's private namespace ``~/``).
CHAIN_INPUTS = {'people_detector': {'rois': 'rois', 'crops/image': 'crops/image',
                                    'crops/camera_info': 'crops/camera_info'}}


@dataclass(frozen=True)
class NodeSpec:
    """One node of the chain: ``'people_detector -p input_mode:=rois'`` -> exe + its args."""

    target: str
    args: tuple[str, ...] = ()

    @classmethod
    def parse(cls, text: str) -> NodeSpec:
        words = shlex.split(text)
        if not words:
            raise ValueError('empty --node')
        args = words[1:]
        if args[:1] == ['--ros-args']:
            args = args[1:]
        return cls(words[0], tuple(args))

    @property
    def exe(self) -> str:
        return Path(self.target).name if os.sep in self.target else self.target.split('/')[-1]


def node_name(spec: NodeSpec) -> str:
    """The node's name: ``__node:=`` among its args, else its executable."""
    for i, a in enumerate(spec.args):
        for word in (a, spec.args[i + 1] if a in ('-r', '--remap') and i + 1 < len(spec.args)
                     else ''):
            if word.startswith('__node:='):
                return word.split(':=', 1)[1]
    return spec.exe


_IMAGE = 'sensor_msgs/msg/Image'
_DISPARITY = 'stereo_msgs/msg/DisparityImage'
_INFO = 'sensor_msgs/msg/CameraInfo'


@dataclass(frozen=True)
class Inputs:
    """The bag topics fed to the node and how the node is wired to them."""

    color: str
    depth: str | None = None
    info: str | None = None
    depth_kind: str = 'depth'           # 'depth' | 'disparity'
    color_transport: str = 'raw'
    depth_transport: str = 'raw'

    @property
    def topics(self) -> list[str]:
        return [t for t in (self.info, self.depth, self.color) if t]

    def ros_args(self, node: str) -> list[str]:
        """``--ros-args`` remaps and parameters wiring ``node`` to these topics."""
        color_base, _ = topic_names.base_topic(self.color)
        if node in COLOR_ONLY_NODES:
            args = ['-r', f'{COLOR_ONLY_NODES[node]}:={color_base}']
            if self.color_transport != 'raw':
                args += ['-p', f'color_transport:={self.color_transport}']
            return args
        args = ['-r', f'color/image:={color_base}']
        if self.info:
            args += ['-r', f'color/camera_info:={self.info}']
        if self.depth is None:
            raise BagError(f'{node} needs depth or disparity; name it with --depth-topic')
        if self.depth_kind == 'disparity':
            args += ['-r', f'disparity:={self.depth}', '-p', 'depth_mode:=disparity']
        else:
            args += ['-r', f'depth/image:={topic_names.base_topic(self.depth)[0]}']
        if self.color_transport != 'raw':
            args += ['-p', f'color_transport:={self.color_transport}']
        if self.depth_transport != 'raw':
            args += ['-p', f'depth_transport:={self.depth_transport}']
        return args


def plan_inputs(bag_topics: dict[str, str], camera: str | None = None,
                color_topic: str | None = None, depth_topic: str | None = None,
                info_topic: str | None = None) -> Inputs:
    """Choose the input topics of a bag (``bag_topics``: topic -> msgtype).

    Explicit topics win over ``camera``, which wins over detection. The camera info defaults to
    ``<colour base topic's namespace>/camera_info`` when the bag has it.
    """
    layout: dict[str, str] = {}
    if camera is None and color_topic is None:
        camera = detect_camera(bag_topics)
    if camera is not None:
        raw = camera_layout(camera)
        for key, topic in raw.items():  # the raw topic when the bag has both (no codec loss)
            for cand in (topic, bag_layouts.compressed_topics(raw).get(key, topic)):
                if cand in bag_topics and key not in layout:
                    layout[key] = cand
        if 'color' not in layout:
            raise BagError(f'the bag has no {camera} colour topic ({raw["color"]}[/compressed])')
    color = color_topic or layout['color']
    depth = depth_topic or layout.get('depth') or layout.get('disparity')
    info = info_topic or layout.get('color_info')
    if info is None:
        guess = topic_names.base_topic(color)[0].rsplit('/', 1)[0] + '/camera_info'
        info = guess if guess in bag_topics else None
    named: list[tuple[str, str | None]] = [('colour', color), ('depth', depth),
                                           ('camera info', info)]
    for what, checked in named:
        if checked is not None and checked not in bag_topics:
            raise BagError(f'{what} topic {checked} is not in the bag (topics: '
                           f'{sorted(bag_topics)})')
    ctype = bag_topics[color]
    if ctype not in (_IMAGE, bag_messages.COMPRESSED):
        raise BagError(f'colour topic {color} is {ctype}, not Image / CompressedImage')
    kind, dtransport = 'depth', 'raw'
    if depth is not None:
        dtype = bag_topics[depth]
        if dtype == _DISPARITY:
            kind = 'disparity'
        elif dtype == bag_messages.COMPRESSED:
            dtransport = 'compressedDepth'
        elif dtype != _IMAGE:
            raise BagError(f'depth topic {depth} is {dtype}, not Image / CompressedImage / '
                           'DisparityImage')
    if info is not None and bag_topics[info] != _INFO:
        raise BagError(f'camera info topic {info} is {bag_topics[info]}, not CameraInfo')
    return Inputs(color, depth, info, kind,
                  'compressed' if ctype == bag_messages.COMPRESSED else 'raw', dtransport)


def header_stamp(data: bytes) -> int | None:
    """Stamp (ns) of a CDR message whose first field is ``std_msgs/Header``; None if unreadable.

    CDR: 4-byte encapsulation header (byte 1: 0 big-, 1 little-endian), then the Header's
    ``int32 sec, uint32 nanosec``.
    """
    if len(data) < 12:
        return None
    order = '<' if data[1] & 1 else '>'
    sec, nsec = struct.unpack_from(order + 'iI', data, 4)
    return sec * 1_000_000_000 + nsec


@dataclass
class FeedFrame:
    """One colour frame to feed: its stamp, the messages to publish and the depth's stamp."""

    stamp: int
    parts: list[tuple[str, int]]  # (topic, index within topic), publish order
    depth_stamp: int | None = None


def min_period_s(frames: list[FeedFrame]) -> float:
    """Smallest stamp step of the fed colour and depth streams, s (inf for one frame)."""
    steps = []
    for seq in ([f.stamp for f in frames], [f.depth_stamp for f in frames
                                             if f.depth_stamp is not None]):
        ordered = sorted(set(seq))
        steps += [b - a for a, b in zip(ordered, ordered[1:], strict=False)]
    return min(steps) / 1e9 if steps else float('inf')


@dataclass
class FramePlan:
    """The frames :func:`plan_frames` chose and what it left out.

    ``frames``: one per colour frame with a depth partner (every colour frame for colour-only
    nodes), in stamp order; ``unpaired_color``: stamps of colour frames without one (never fed,
    never waited for); ``color_count`` / ``depth_count``: messages on those topics.
    """

    frames: list[FeedFrame]
    color_count: int
    depth_count: int
    unpaired_color: list[int]

    @property
    def unused_depth(self) -> int:
        """Depth messages not paired with any colour frame."""
        return self.depth_count - sum(1 for f in self.frames if f.depth_stamp is not None)


#: A stamp beyond any bag: flushes the synchronizer's last, still undecided, pair.
_END_NS = 2**62


def plan_frames(bag: Path, inputs: Inputs, slop_s: float = 0.05, queue_size: int = 10,
                exact_sync: bool = False) -> FramePlan:
    """Pair colour and depth exactly as the node's live synchronizer would (first pass over the
    bag; headers only) and give each pair the camera info nearest in stamp.

    The colour and depth stamps go, in log-time order, through the nodes'
    :class:`~sdp_ros.messages.sync.ApproximateTimeSynchronizer` with the node's ``slop_s``,
    ``queue_size`` and ``exact_sync``, so each depth message is used at most once and a colour
    frame without a partner (depth at half the colour rate) is reported in
    :attr:`FramePlan.unpaired_color` instead of being fed (the node would drop it and nothing
    would answer). With ``inputs.depth`` None every colour frame is a frame.
    """
    stamps: dict[str, list[int]] = defaultdict(list)
    order: list[tuple[str, int]] = []  # (topic, index) in log order
    for topic, _t, _log, data in bags.read_messages(bag, inputs.topics):
        stamp = header_stamp(data)
        if stamp is None:
            raise BagError(f'{bag}: message on {topic} has no readable header')
        order.append((topic, len(stamps[topic])))
        stamps[topic].append(stamp)
    colors = stamps[inputs.color]

    def nearest_info(stamp: int) -> list[tuple[str, int]]:
        if inputs.info is None or not stamps[inputs.info]:
            return []
        values = stamps[inputs.info]
        i = min(range(len(values)), key=lambda j: (abs(values[j] - stamp), j))
        return [(inputs.info, i)]

    if inputs.depth is None:
        frames = [FeedFrame(s, nearest_info(s) + [(inputs.color, i)])
                  for i, s in enumerate(colors)]
        return FramePlan(frames, len(colors), 0, [])
    pairs: list[tuple[int, int]] = []
    sync = ApproximateTimeSynchronizer(2, queue_size=queue_size, slop_s=slop_s,
                                       exact_sync=exact_sync,
                                       callback=lambda items: pairs.append(items))
    streams = {inputs.color: 0, inputs.depth: 1}
    for topic, i in order:
        if topic in streams:
            sync.add(streams[topic], stamps[topic][i], i)
    sync.add(0, _END_NS, -1)
    sync.add(1, _END_NS, -1)
    depths = stamps[inputs.depth]
    frames = []
    for ci, di in pairs:
        if ci < 0:
            continue
        s = colors[ci]
        frames.append(FeedFrame(s, nearest_info(s) + [(inputs.depth, di), (inputs.color, ci)],
                                depths[di]))
    frames.sort(key=lambda f: f.stamp)
    used = {f.stamp for f in frames}
    return FramePlan(frames, len(colors), len(depths), [s for s in colors if s not in used])


def stream_frames(bag: Path, inputs: Inputs, frames: list[FeedFrame]
                   ) -> Iterator[tuple[FeedFrame, list[tuple[str, bytes]]]]:
    """Second pass: yield each frame with the CDR bytes of its parts, in frame order, keeping
    only messages still needed by a later frame."""
    needed: dict[tuple[str, int], int] = Counter()
    for fr in frames:
        for part in fr.parts:
            needed[part] += 1
    loaded: dict[tuple[str, int], bytes] = {}
    index: Counter[str] = Counter()
    k = 0
    messages = bags.read_messages(bag, inputs.topics)
    while k < len(frames):
        while not all(p in loaded for p in frames[k].parts):
            try:
                topic, _t, _log, data = next(messages)
            except StopIteration:
                raise BagError(f'{bag}: messages of frame {k} missing') from None
            key = (topic, index[topic])
            index[topic] += 1
            if needed.get(key):
                loaded[key] = data
        fr = frames[k]
        yield fr, [(t, loaded[(t, i)]) for t, i in fr.parts]
        for part in fr.parts:
            needed[part] -= 1
            if needed[part] == 0:
                loaded.pop(part, None)
        k += 1


def plan_lines(inputs: Inputs, plan: FramePlan, specs: list[NodeSpec], logs: dict[str, str],
               preset: str = '') -> list[str]:
    """What ``sdp-process`` decided: topics, preset, pairing counts, nodes, node logs."""
    depth = inputs.depth or '-'
    if inputs.depth:
        depth += f' ({inputs.depth_kind}, {inputs.depth_transport})'
    lines = [f'sdp-process: topics{" from " + preset if preset else ""}: colour '
             f'{inputs.color} ({inputs.color_transport}), depth {depth}, camera info '
             f'{inputs.info or "-"}']
    if inputs.depth:
        lines.append(f'sdp-process: pairing like the nodes: {plan.color_count} colour, '
                     f'{plan.depth_count} depth -> {len(plan.frames)} frame(s); '
                     f'{len(plan.unpaired_color)} colour frame(s) without a depth partner and '
                     f'{plan.unused_depth} depth message(s) without a colour partner are not '
                     'fed')
    else:
        lines.append(f'sdp-process: {plan.color_count} colour frame(s), colour only')
    chain = ' -> '.join(' '.join([sp.exe, *sp.args]) for sp in specs)
    lines.append(f'sdp-process: nodes: {chain}')
    for name, path in logs.items():
        lines.append(f'sdp-process: {name} log (its warnings): {path}')
    return lines
