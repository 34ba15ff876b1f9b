"""Input plan of ``sdp-process``: which bag topics feed the node, and frame by frame what.

A node is wired to a bag by its colour, depth (or disparity) and camera-info topics and their
transports; :func:`plan_inputs` chooses them from explicit topic names, a camera preset or the
bag's own layout (:mod:`sdp_ros.data.bag_layouts`), and :meth:`Inputs.ros_args` turns them into
the node's remaps and parameters. :func:`plan_frames` pairs every colour message with the depth
and camera info nearest in stamp (reading headers only), and :func:`stream_frames` then yields
each frame's CDR bytes in order while holding only messages a later frame still needs, so a long
bag is fed without loading it. Pure module (no rclpy).
"""
from __future__ import annotations

from collections import Counter, defaultdict
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
import struct

from sdp_ros.data import bag_layouts, bag_messages, bags
from sdp_ros.data.bag_messages import BagError
from sdp_ros.messages import topics as topic_names

__all__ = ['CAMERAS', 'COLOR_ONLY_NODES', 'FeedFrame', 'Inputs', 'header_stamp',
           'min_period_s', 'plan_frames', 'plan_inputs', 'stream_frames']

#: Camera presets (``--camera``): the bag layouts of :mod:`sdp_ros.data.bag_layouts`.
CAMERAS = tuple(bag_layouts.STYLE_TOPICS)
#: Nodes that take colour only: executable -> their image input (relative topic).
COLOR_ONLY_NODES = {'people_detector': 'image'}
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
    if camera is not None:
        if camera not in bag_layouts.STYLE_TOPICS:
            raise BagError(f'unknown camera {camera!r}; expected one of {CAMERAS}')
        raw = bag_layouts.STYLE_TOPICS[camera]
        for key, topic in raw.items():  # the raw topic when the bag has both (no codec loss)
            for cand in (topic, bag_layouts.compressed_topics(raw).get(key, topic)):
                if cand in bag_topics and key not in layout:
                    layout[key] = cand
        if 'color' not in layout:
            raise BagError(f'the bag has no {camera} colour topic ({raw["color"]}[/compressed])')
    elif color_topic is None:
        _, layout = bag_layouts.detect_layout(bag_topics)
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


def plan_frames(bag: Path, inputs: Inputs) -> list[FeedFrame]:
    """One frame per colour message: with the depth message nearest in stamp and the camera
    info nearest in stamp (first pass over the bag; headers only)."""
    stamps: dict[str, list[int]] = defaultdict(list)
    for topic, _t, _log, data in bags.read_messages(bag, inputs.topics):
        stamp = header_stamp(data)
        if stamp is None:
            raise BagError(f'{bag}: message on {topic} has no readable header')
        stamps[topic].append(stamp)

    def nearest(topic: str | None, stamp: int) -> list[tuple[str, int]]:
        if topic is None or not stamps[topic]:
            return []
        values = stamps[topic]
        i = min(range(len(values)), key=lambda j: (abs(values[j] - stamp), j))
        return [(topic, i)]

    frames = []
    for i, s in enumerate(stamps[inputs.color]):
        depth = nearest(inputs.depth, s)
        frames.append(FeedFrame(s, nearest(inputs.info, s) + depth + [(inputs.color, i)],
                                stamps[depth[0][0]][depth[0][1]] if depth else None))
    return frames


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
