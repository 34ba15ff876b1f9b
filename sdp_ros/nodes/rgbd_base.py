"""Common base of the sdp_ros RGB-D nodes.

Every algorithm node in sdp_ros is an :class:`RgbdNodeBase`: it declares its parameters from a
list of :class:`ParamSpec` (with descriptors and ranges), subscribes to colour + depth (or a
stereo_msgs/DisparityImage) with sensor-data QoS, pairs them with the approximate-time
synchronizer of :mod:`sdp_ros.messages.sync`, converts each pair **once** with
:mod:`sdp_ros.messages.image_io` and hands the result to :meth:`RgbdNodeBase.process`.

Threading model: subscription callbacks only feed the synchronizer; each synchronized pair goes
into a one-slot mailbox (:class:`sdp_ros.messages.sync.LatestSlot`) that a worker thread drains.
When the node is slower than the camera the newest pair replaces the unprocessed one (counted as
``dropped_stale``) so latency never builds up.

Subscribed topics (relative, remappable):

- ``color/image`` (sensor_msgs/Image), or with ``color_transport:=compressed``
  ``<color/image>/compressed`` (sensor_msgs/CompressedImage, JPEG / PNG)
- ``depth/image`` (sensor_msgs/Image, 32FC1 m / 16UC1 / mono16 mm) when ``depth_mode`` is
  ``'depth'``, or with ``depth_transport:=compressedDepth`` ``<depth/image>/compressedDepth``
  (sensor_msgs/CompressedImage); ``disparity`` (stereo_msgs/DisparityImage) when it is
  ``'disparity'``
- ``color/camera_info`` (sensor_msgs/CameraInfo, optional; the newest one is used)

``<color/image>`` is the base name after remapping (image_transport's naming: the transport
topic is the base topic + ``/compressed``), so ``-r color/image:=/cam/image_raw -p
color_transport:=compressed`` subscribes ``/cam/image_raw/compressed``; a remap of the transport
topic itself (``-r color/image/compressed:=...``) takes precedence.
"""
from __future__ import annotations

from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, replace
import signal
import sys
import threading
import time
from typing import Any

import numpy as np
import rclpy
import rclpy.executors
from rclpy.node import Node
from rclpy.qos import QoSProfile, qos_profile_sensor_data
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import CameraInfo, CompressedImage, Image
from std_msgs.msg import Header
from stereo_msgs.msg import DisparityImage

from sdp_ros.algorithms.camera import Intrinsics
from sdp_ros.messages import camera_info, compressed, image_io, topics
from sdp_ros.messages.stamps import stamp_ns
from sdp_ros.messages.sync import ApproximateTimeSynchronizer, LatestSlot, LatestValue
from sdp_ros.nodes.param_node import DIAGNOSTICS_PARAMS, ParamNode, ParamSpec, window_stats

__all__ = ['COMMON_PARAMS', 'ImageInput', 'ParamSpec', 'RgbdFrame', 'RgbdNodeBase', 'image_input',
           'keep_image_buffers', 'run_node']

#: Parameters every RGB-D node has (synchronisation and input handling).
COMMON_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec('depth_mode', 'depth', "input kind: 'depth' (depth/image) or 'disparity' "
              '(stereo_msgs/DisparityImage on disparity)', choices=('depth', 'disparity'),
              read_only=True),
    ParamSpec('color_transport', 'raw', "colour input: 'raw' (sensor_msgs/Image on "
              "color/image) or 'compressed' (sensor_msgs/CompressedImage, JPEG/PNG, on "
              '<color/image>/compressed; docs/nodes/common.md#input-transports)',
              choices=tuple(compressed.COLOR_TRANSPORTS), read_only=True),
    ParamSpec('depth_transport', 'raw', "depth input (depth_mode 'depth' only): 'raw' "
              "(sensor_msgs/Image on depth/image) or 'compressedDepth' (sensor_msgs/"
              'CompressedImage, PNG or RVL, on <depth/image>/compressedDepth; '
              'docs/nodes/common.md#input-transports)', choices=tuple(compressed.DEPTH_TRANSPORTS),
              read_only=True),
    ParamSpec('queue_size', 10, 'synchronizer queue length per stream, messages', 1, 1000,
              read_only=True),
    ParamSpec('slop_s', 0.05, 'largest stamp difference of a colour/depth pair, s',
              0.0, 10.0),
    ParamSpec('exact_sync', False, 'pair only messages with identical stamps', read_only=True),
    ParamSpec('sync_min_period_s', 0.0, 'lower bound on the stamp step of consecutive colour '
              '(and of depth) messages, s: > 0 lets a colour/depth pair with different stamps '
              'be formed as soon as it is provably the best one instead of one message later '
              "(message_filters' inter-message lower bound; e.g. 0.03 for a 30 Hz camera); "
              '0 assumes nothing', 0.0, 10.0,
              read_only=True),
    ParamSpec('require_same_frame_id', True,
              'drop pairs whose colour and depth header.frame_id differ'),
    *DIAGNOSTICS_PARAMS,
)


@dataclass
class RgbdFrame:
    """One synchronized, converted RGB-D pair handed to :meth:`RgbdNodeBase.process`.

    Attributes
    ----------
    header : std_msgs/Header
        The colour image's header; every output copies it (never restamped).
    color_bgr : ndarray, shape (H, W, 3), uint8
    depth_m : ndarray, shape (H, W), float32, metres, NaN invalid
    intrinsics : Intrinsics or None
        From the newest colour CameraInfo, or from the DisparityImage's focal length.
    camera_info : sensor_msgs/CameraInfo or None
    color_msg : sensor_msgs/Image or sensor_msgs/CompressedImage
    received_ns : int
        Monotonic time at which the pair was formed (for latency statistics).
    """

    header: Header
    color_bgr: np.ndarray
    depth_m: np.ndarray
    intrinsics: Intrinsics | None
    camera_info: CameraInfo | None
    color_msg: Image | CompressedImage
    received_ns: int


@dataclass(frozen=True)
class ImageInput:
    """One image input of a node: message type, topic to subscribe, decoder to arrays."""

    msg_type: Any
    topic: str
    decode: Callable[[Any], np.ndarray]


def image_input(node: Node, base: str, transport: str, kind: str = 'color') -> ImageInput:
    """The subscription for the relative ``base`` topic on ``transport`` (image_transport).

    ``kind`` is ``'color'`` (raw / compressed -> BGR) or ``'depth'`` (raw / compressedDepth ->
    metres). The transport topic is the remapped ``base`` + ``/compressed`` or
    ``/compressedDepth``, unless the transport topic itself is remapped.
    """
    if kind == 'color':
        decoders = {'raw': image_io.image_to_bgr, 'compressed': compressed.compressed_to_bgr}
    else:
        decoders = {'raw': image_io.image_to_depth_m,
                    'compressedDepth': compressed.compressed_depth_to_depth_m}
    if transport not in decoders:
        raise ValueError(f'{kind} transport must be one of {sorted(decoders)}, got {transport!r}')
    if transport == 'raw':
        return ImageInput(Image, base, decoders['raw'])
    name = topics.transport_topic(base, transport)
    if node.resolve_topic_name(name) == node.resolve_topic_name(name, only_expand=True):
        name = topics.transport_topic(node.resolve_topic_name(base), transport)
    return ImageInput(CompressedImage, name, decoders[transport])


class RgbdNodeBase(ParamNode):
    """Base node: parameters, RGB-D subscriptions, synchronisation, a worker thread.

    Subclasses set :attr:`PARAMS` and implement :meth:`make_config` and :meth:`process`.
    Parameters, validated updates, drop counters and ``/diagnostics`` come from
    :class:`sdp_ros.nodes.param_node.ParamNode`.
    """

    COMMON = COMMON_PARAMS
    DIAGNOSTIC_NAME = 'rgbd processing'
    #: Managed (lifecycle) variant: inputs are subscribed on activation only
    #: (:mod:`sdp_ros.nodes.lifecycle`).
    MANAGED = False

    def __init__(self, node_name: str, **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        values = self.values
        self._camera_info = LatestValue()
        self._slot = LatestSlot()
        self._sync = ApproximateTimeSynchronizer(
            2,
            queue_size=int(values['queue_size']),
            slop_s=float(values['slop_s']),
            exact_sync=bool(values['exact_sync']),
            callback=self._on_pair,
            min_period_s=float(values['sync_min_period_s']),
        )
        self._sync_lock = threading.Lock()
        if values['depth_mode'] == 'disparity' and values['depth_transport'] != 'raw':
            raise ValueError("depth_transport must be 'raw' with depth_mode 'disparity' "
                             '(stereo_msgs/DisparityImage has no compressed transport)')
        color = image_input(self, 'color/image', values['color_transport'], 'color')
        self._decode_color = color.decode
        inputs = [(color.msg_type, color.topic, self._on_color)]
        if values['depth_mode'] == 'disparity':
            self._decode_depth: Callable[[Any], np.ndarray] = image_io.disparity_to_depth_m
            inputs.append((DisparityImage, 'disparity', self._on_depth))
        else:
            depth = image_input(self, 'depth/image', values['depth_transport'], 'depth')
            self._decode_depth = depth.decode
            inputs.append((depth.msg_type, depth.topic, self._on_depth))
        inputs.append((CameraInfo, 'color/camera_info', self._camera_info.set))
        # count_publishers expands the relative name like the subscription does
        self._camera_info_topic = 'color/camera_info'
        self._inputs, self._input_subs = inputs, []
        if not self.MANAGED:
            self.subscribe_inputs()

        self._running = True
        self._worker = threading.Thread(target=self._work, name=f'{node_name}_worker',
                                        daemon=True)
        self._worker.start()

    def subscribe_inputs(self) -> None:
        """Subscribe the colour, depth / disparity and CameraInfo inputs (sensor-data QoS)."""
        if not self._input_subs:
            self._input_subs = [self.create_subscription(t, topic, cb, qos_profile_sensor_data)
                                for t, topic, cb in self._inputs]

    def unsubscribe_inputs(self) -> None:
        """Destroy the input subscriptions: no message is taken until :meth:`subscribe_inputs`."""
        for sub in self._input_subs:
            self.destroy_subscription(sub)
        self._input_subs = []

    # ----------------------------------------------------------------- subclass API
    def process(self, frame: RgbdFrame) -> None:
        """Process one frame (called on the worker thread)."""
        raise NotImplementedError

    def output_publisher(self, msg_type: Any, topic: str, depth: int = 5) -> Any:
        """A publisher for an output topic (sensor-data-like, keep-last ``depth``, reliable).

        Reliable so that a consumer collecting all crops/masks of a frame gets all of them;
        best-effort subscribers (sensor-data QoS) still match.
        """
        return self.create_publisher(msg_type, topic, QoSProfile(depth=depth))

    @staticmethod
    def wanted(publisher: Any) -> bool:
        """True if someone subscribes (debug outputs are built only then)."""
        return publisher.get_subscription_count() > 0

    # ----------------------------------------------------------------- parameters
    def on_config_changed(self, values: dict[str, Any]) -> None:
        with self._sync_lock:
            self._sync.slop_s = float(values['slop_s'])

    # ----------------------------------------------------------------- inputs
    def _on_color(self, msg: Image | CompressedImage) -> None:
        self.stats['received_color'] += 1
        self._add(0, msg)

    def _on_depth(self, msg: Any) -> None:
        self.stats['received_depth'] += 1
        self._add(1, msg)

    def _add(self, stream: int, msg: Any) -> None:
        """Feed the synchronizer; warn (throttled) about late messages and time jumps."""
        stamp = stamp_ns(msg.header)
        with self._sync_lock:
            stats = self._sync.stats
            late, resets = stats['dropped_out_of_order'], stats['time_resets']
            self._sync.add(stream, stamp, msg)
            late, resets = stats['dropped_out_of_order'] - late, stats['time_resets'] - resets
        name = 'colour' if stream == 0 else 'depth'
        if resets:
            self.warn_throttled('time_reset', f'time jumped back ({name} stamp '
                                f'{stamp / 1e9:.3f} s is older than the last paired one): '
                                'synchronizer reset (bag loop, simulator restart, clock jump)')
        if late:
            self.warn_throttled(f'out_of_order_{name}', f'dropping {name} message stamped '
                                f'{stamp / 1e9:.3f} s: out of order (same stamp as the last '
                                f'paired {name} message: a duplicate?)')

    def _on_pair(self, items: tuple[Any, ...]) -> None:
        self.stats['pairs'] += 1
        self._slot.put((items[0], items[1], time.monotonic_ns()))

    def _convert(self, color_msg: Any, depth_msg: Any, received_ns: int) -> RgbdFrame | None:
        values = self.values
        depth_header = depth_msg.header
        if values['require_same_frame_id'] and color_msg.header.frame_id != depth_header.frame_id:
            self.drop('frame_id_mismatch', f'colour frame_id {color_msg.header.frame_id!r} != '
                      f'depth frame_id {depth_header.frame_id!r}')
            return None
        info = self._camera_info.get()
        try:
            color = self._decode_color(color_msg)
            depth = self._decode_depth(depth_msg)
            intrinsics = None
            if info is not None:
                intrinsics = camera_info.camera_info_to_intrinsics(info)
            elif isinstance(depth_msg, DisparityImage):
                h, w = depth.shape
                f = float(depth_msg.f)
                intrinsics = Intrinsics(f, f, (w - 1) / 2.0, (h - 1) / 2.0, w, h,
                                        depth_header.frame_id)
        except ValueError as exc:  # ImageConversionError, or Intrinsics refusing f
            self.drop('bad_input', str(exc))
            return None
        if color.shape[:2] != depth.shape:
            self.drop('size_mismatch', f'colour {color.shape[1]}x{color.shape[0]} vs depth '
                      f'{depth.shape[1]}x{depth.shape[0]}')
            return None
        if intrinsics is not None and (intrinsics.width, intrinsics.height) not in (
                (0, 0), (color.shape[1], color.shape[0])):
            intrinsics = intrinsics.scaled(color.shape[1] / intrinsics.width,
                                           color.shape[0] / intrinsics.height)
        return RgbdFrame(color_msg.header, color, depth, intrinsics, info, color_msg, received_ns)

    def wait_camera_info(self, frame: RgbdFrame) -> RgbdFrame:
        """``frame`` with the intrinsics of the first CameraInfo when the frame came before it.

        A driver or bag that publishes ``color/camera_info`` may deliver the first image first;
        when a CameraInfo publisher exists and none has arrived, wait up to
        :data:`CAMERA_INFO_WAIT_S` (worker thread) instead of using fallback intrinsics.
        """
        if frame.intrinsics is not None or self._camera_info.count or not \
                self.count_publishers(self._camera_info_topic):
            return frame
        info = self._camera_info.wait(CAMERA_INFO_WAIT_S)
        if info is None:
            return frame
        try:
            intrinsics = _fit(camera_info.camera_info_to_intrinsics(info), frame.color_bgr.shape)
        except ValueError:
            return frame
        return replace(frame, intrinsics=intrinsics, camera_info=info)

    # ----------------------------------------------------------------- diagnostics
    def diagnostic_values(self) -> dict[str, str]:
        """Input rate and pair-formed -> published latency over the diagnostics window."""
        return {'input_rate_hz': f'{self.input_rate_hz("received_color"):.2f}',
                **window_stats(self.latency, 'latency')}

    def diagnostic_counts(self) -> dict[str, int]:
        """The stats counters, ``dropped_stale`` and the synchronizer's drops."""
        counts = Counter(self.stats)
        counts['dropped_stale'] = self._slot.stats.get('dropped_stale', 0)
        for key, val in self._sync.stats.items():
            if key.startswith('dropped_') or key == 'time_resets':
                counts[f'sync_{key}'] = val
        return dict(counts)

    def diagnostic_drops(self, counts: dict[str, int]) -> int:
        return sum(int(v) for k, v in counts.items()
                   if 'dropped' in k and k != 'sync_dropped_unmatched')

    # ----------------------------------------------------------------- worker
    def _work(self) -> None:
        while self._running:
            item = self._slot.get(timeout=0.1)
            if item is None:
                continue
            color_msg, depth_msg, received_ns = item
            try:
                frame = self._convert(color_msg, depth_msg, received_ns)
                if frame is None:
                    continue
                self.process(frame)
                self.stats['processed'] += 1
                self.latency.add((time.monotonic_ns() - received_ns) / 1e6)
            except Exception as exc:  # a bad frame must never kill the node
                if not self._running or not self.context.ok():
                    return  # shutting down (SIGINT / SIGTERM shut the context down first)
                self.processing_failed(exc)

    def destroy_node(self) -> None:
        self._running = False
        self._slot.close()
        if self._worker.is_alive() and threading.current_thread() is not self._worker:
            self._worker.join(timeout=2.0)
        super().destroy_node()


#: Longest wait for a first CameraInfo that is being published (:meth:`RgbdNodeBase.
#: wait_camera_info`), s.
CAMERA_INFO_WAIT_S = 1.0


def _fit(intrinsics: Intrinsics | None, shape: tuple[int, ...]) -> Intrinsics | None:
    """``intrinsics`` scaled to an image of ``shape`` (H, W, ...) when their size differs."""
    if intrinsics is not None and (intrinsics.width, intrinsics.height) not in (
            (0, 0), (shape[1], shape[0])):
        intrinsics = intrinsics.scaled(shape[1] / intrinsics.width, shape[0] / intrinsics.height)
    return intrinsics


#: glibc ``mallopt`` settings of :func:`keep_image_buffers` (option -> value in bytes).
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3
MALLOC_SETTINGS = {_M_MMAP_THRESHOLD: 32 << 20, _M_TRIM_THRESHOLD: 64 << 20}


def keep_image_buffers() -> bool:
    """Let glibc reuse freed image-sized buffers instead of mapping fresh pages for each.

    Every frame allocates several multi-megabyte buffers (the two messages rclpy takes, the
    converted arrays, the output messages). glibc serves requests above its mmap threshold
    (dynamic, at most the size of the largest freed block) with fresh ``mmap`` pages and
    returns them on ``free``, so each frame page-faults every byte of every buffer again; on
    the project's VM that made taking one 720p message cost ~10 ms instead of ~1 ms
    (docs/results/benchmark.md). This raises the mmap threshold to 32 MiB (glibc's
    maximum; a 1920x1080 bgra8 or 32FC1 image is 8.3 MB) and the trim threshold to 64 MiB
    (more than a 1080p frame's buffers), so freed buffers stay in the heap and the next frame
    reuses them; the resident set then settles at the peak working set instead of breathing
    per frame (sdp_node at 720p: 164 MB flat instead of 152-158 MB; 256 MiB kept 166-171 MB
    for the same CPU time). No-op (False) where the C library has no ``mallopt`` (not glibc).
    """
    if not sys.platform.startswith('linux'):
        return False
    import ctypes
    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes, mallopt.restype = [ctypes.c_int, ctypes.c_int], ctypes.c_int
    return all(mallopt(opt, value) == 1 for opt, value in MALLOC_SETTINGS.items())


def run_node(factory: Callable[[], Node], args: list[str] | None = None) -> None:
    """``main()`` body shared by all nodes: init, spin, clean shutdown on SIGINT/SIGTERM.

    First :func:`keep_image_buffers` (the allocator reuses freed image buffers). With
    ``--managed`` before ``--ros-args`` the node class runs as its lifecycle variant
    (:mod:`sdp_ros.nodes.lifecycle`).

    SIGINT and SIGTERM only set a flag (rclpy's own handlers are off); the executor spins in
    0.1 s slices and stops at the flag, then the node is destroyed (its worker joined) and the
    context shut down. Shutting the context down while the executor is still taking a message
    (rclpy's default signal handling) made rclpy raise from ``take_message`` now and then and
    the process exit 1.
    """
    keep_image_buffers()
    from sdp_ros.nodes.lifecycle import wants_autostart, wants_managed
    argv = list(sys.argv if args is None else args)
    autostart = wants_autostart(argv)
    if wants_managed(argv):
        from sdp_ros.nodes.lifecycle import managed
        factory = managed(factory)  # type: ignore[arg-type]
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    stop = threading.Event()

    def on_signal(signum: int, frame: Any) -> None:
        stop.set()

    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, on_signal)
    executor = rclpy.executors.SingleThreadedExecutor()
    node = None
    try:
        node = factory()
        if autostart:  # configure, then activate, through the node's own state machine
            node.trigger_configure()  # type: ignore[attr-defined]
            node.trigger_activate()  # type: ignore[attr-defined]
        log_topics = getattr(node, 'log_topics', None)
        if log_topics is not None:
            log_topics()
        executor.add_node(node)
        while not stop.is_set() and rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    finally:
        if node is not None:
            executor.remove_node(node)
            node.destroy_node()
        executor.shutdown(timeout_sec=1.0)
        rclpy.try_shutdown()
