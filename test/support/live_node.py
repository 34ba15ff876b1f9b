"""A live RGB-D node process wired to a test's own publishers, and the tiny frames it is fed.

:class:`LiveNode` starts one RGB-D node of :data:`RGBD_NODES` (depth or disparity mode) in a
namespace of its own, publishes colour, depth / disparity and CameraInfo to it, and reads its
per-frame output, its ``/diagnostics`` counters and its log. The message builders make valid
64x48 frames of the tiny synthetic scene (:func:`good_color`, :func:`good_depth`,
:func:`disparity_msg`) that malformed variants are derived from. Used by the bad-input matrix
and the fault tests.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
import time
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
import numpy as np
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import CameraInfo, Image
from std_msgs.msg import Header
from stereo_msgs.msg import DisparityImage
from vision_msgs.msg import Detection2DArray

from sdp_ros import entry_points
from sdp_ros.data.synth_tiny import tiny_scene
from sdp_ros.messages import image_io
from sdp_ros.tools.node_process import NodeProcess
from sdp_ros.tools.ros_context import OutputCollector, RosTestContext
from sdp_ros.tools.soak import OUTPUT_TOPICS
from support.harness import stamp_of

#: RGB-D nodes present at collection time (people_detector is not an RGB-D node).
RGBD_NODES = [n for n in entry_points.NODES if n != 'people_detector' and n in OUTPUT_TOPICS]

W, H = 64, 48
FX = 0.9 * W
BASELINE = 0.12
SEC = 1_000_000_000
PERIOD = 100_000_000  # stamps 100 ms apart (10 Hz camera)


def header(stamp: int, frame_id: str = 'cam_optical') -> Header:
    h = Header(frame_id=frame_id)
    h.stamp.sec, h.stamp.nanosec = stamp // SEC, stamp % SEC
    return h


def camera_info(stamp: int, fx: float = FX, fy: float = FX, width: int = W,
                height: int = H) -> CameraInfo:
    cx, cy = (width - 1) / 2, (height - 1) / 2
    return CameraInfo(header=header(stamp), width=width, height=height,
                      distortion_model='plumb_bob', d=[0.0] * 5,
                      k=[fx, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0],
                      r=[1.0, 0, 0, 0, 1.0, 0, 0, 0, 1.0],
                      p=[fx, 0.0, cx, 0.0, 0.0, fy, cy, 0.0, 0.0, 0.0, 1.0, 0.0])


def good_scene() -> tuple[np.ndarray, np.ndarray]:
    _, frames = tiny_scene(n_frames=1, width=W, height=H)
    f = next(frames)
    return f.color_bgr, f.depth_m


GOOD_BGR, GOOD_DEPTH = good_scene()
GOOD_DISP = np.where(np.isfinite(GOOD_DEPTH), FX * BASELINE / GOOD_DEPTH, 0.0).astype(np.float32)


def good_color(stamp: int, frame_id: str = 'cam_optical') -> Image:
    return image_io.bgr_to_image(GOOD_BGR, header(stamp, frame_id))


def good_depth(stamp: int, frame_id: str = 'cam_optical') -> Image:
    return image_io.float32_to_image(GOOD_DEPTH, header(stamp, frame_id))


def disparity_msg(stamp: int, disp: np.ndarray | None = None, f: float = FX,
                  t: float = BASELINE, image: Image | None = None) -> DisparityImage:
    d = GOOD_DISP if disp is None else disp
    img = image if image is not None else image_io.float32_to_image(d, header(stamp))
    return DisparityImage(header=header(stamp), image=img, f=float(f), t=float(t),
                          min_disparity=0.0, max_disparity=float(np.nanmax(GOOD_DISP)) + 1,
                          delta_d=0.125)


@dataclass
class LiveNode:
    """One node process wired to this test's publishers, with diagnostics and log access."""

    rt: RosTestContext
    node: str
    ns: str
    mode: str = 'depth'
    extra_params: list[str] = field(default_factory=list)
    proc: NodeProcess | None = None
    stamp: int = 1000 * SEC

    def __post_init__(self) -> None:
        rel, _ = OUTPUT_TOPICS[self.node]
        self.out_topic = f'{self.ns}/{self.node}/{rel}'
        out_cls = Image if OUTPUT_TOPICS[self.node][1].endswith('Image') else Detection2DArray
        self.collector = OutputCollector(
            self.rt.node, {self.out_topic: out_cls, '/diagnostics': DiagnosticArray},
            spin=self.rt.spin_once)
        self.make_publishers()

    def make_publishers(self) -> None:
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=50,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
        n = self.rt.node
        self.pub_color = n.create_publisher(Image, f'{self.ns}/color/image', qos)
        self.pub_info = n.create_publisher(CameraInfo, f'{self.ns}/color/camera_info', qos)
        if self.mode == 'disparity':
            self.pub_depth = n.create_publisher(DisparityImage, f'{self.ns}/disparity', qos)
        else:
            self.pub_depth = n.create_publisher(Image, f'{self.ns}/depth/image', qos)

    def destroy_publishers(self) -> None:
        for p in (self.pub_color, self.pub_info, self.pub_depth):
            self.rt.node.destroy_publisher(p)

    def start(self) -> LiveNode:
        args = ['-r', f'__ns:={self.ns}', '-p', 'diagnostics_period_s:=0.1',
                *[a for p in self.extra_params for a in ('-p', p)]]
        if self.mode == 'disparity':
            args += ['-p', 'depth_mode:=disparity']
        self.proc = NodeProcess(f'sdp_ros/{self.node}', args=args, namespace=self.ns,
                                node_name=self.node, graph_node=self.rt.node,
                                ready_timeout=60.0)
        self.proc.start()
        return self

    def stop(self) -> int | None:
        return self.proc.stop() if self.proc is not None else None

    def log(self) -> str:
        return self.proc.output() if self.proc is not None else ''

    # ------------------------------------------------------------------ sending
    def next_stamp(self) -> int:
        self.stamp += PERIOD
        return self.stamp

    def publish(self, color: Image | None, depth: Any | None,
                info: CameraInfo | None = None) -> None:
        if info is not None:
            self.pub_info.publish(info)
        if depth is not None:
            self.pub_depth.publish(depth)
        if color is not None:
            self.pub_color.publish(color)

    def good_pair(self, stamp: int | None = None) -> int:
        s = self.next_stamp() if stamp is None else stamp
        depth = disparity_msg(s) if self.mode == 'disparity' else good_depth(s)
        self.publish(good_color(s), depth)
        return s

    def send_info(self, info: CameraInfo) -> None:
        """Publish a CameraInfo and wait until the node has surely received it."""
        self.pub_info.publish(info)
        self.rt.spin_until(lambda: False, timeout=0.5)

    # ------------------------------------------------------------------ observing
    def outputs(self, stamp: int) -> list[Any]:
        return [m for m in self.collector.messages(self.out_topic) if stamp_of(m) == stamp]

    def wait_output(self, stamp: int, timeout: float = 30.0) -> Any:
        ok = self.collector.wait_for(lambda c: bool(self.outputs(stamp)), timeout=timeout)
        assert ok, f'no {self.out_topic} output for stamp {stamp}; log tail:\n' \
            f'{self.log()[-3000:]}'
        return self.outputs(stamp)[0]

    def counters(self) -> dict[str, int]:
        """Counters of the node's newest /diagnostics status (missing keys are 0 when read)."""
        fq = f'{self.ns}/{self.node}'
        for m in reversed(self.collector.messages('/diagnostics')):
            for s in m.status:
                if s.hardware_id == fq:
                    return {kv.key: int(kv.value) for kv in s.values
                            if kv.value.lstrip('-').isdigit()}
        return {}

    def wait_counters(self, pred: Callable[[dict[str, int]], bool],
                      timeout: float = 20.0) -> dict[str, int]:
        ok = self.collector.wait_for(lambda c: pred(self.counters()), timeout=timeout)
        assert ok, f'diagnostics never satisfied the condition; last {self.counters()}'
        return self.counters()

    def fresh_counters(self) -> dict[str, int]:
        """Counters from a status published after everything sent so far was handled."""
        n = self.collector.count('/diagnostics')
        assert self.collector.wait_for(lambda c: c.count('/diagnostics') >= n + 2, timeout=20)
        return self.counters()

    def wait_log(self, text: str, timeout: float = 10.0) -> bool:
        deadline = time.monotonic() + timeout
        while text not in self.log():
            if time.monotonic() > deadline:
                return False
            self.rt.spin_once(0.05)
        return True

    def warm_up(self, timeout: float = 60.0) -> Any:
        """Send good pairs until one comes out (DDS matching, first-frame costs)."""
        assert self.collector.wait_for_publishers(timeout=30.0, executor=self.rt.executor)
        deadline = time.monotonic() + timeout
        self.send_info(camera_info(self.stamp))
        while True:
            s = self.good_pair()
            if self.collector.wait_for(lambda c, s=s: bool(self.outputs(s)), timeout=3.0):
                return self.outputs(s)[0]
            assert time.monotonic() < deadline, f'node never produced output:\n{self.log()}'
