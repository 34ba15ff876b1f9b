"""End-to-end latency of a node process: input header stamp -> output received.

Used by :mod:`sdp_ros.tools.benchmark`. This process plays the camera: it publishes the same
synthetic RGB-D pair at a fixed rate, stamping each with the current ROS time, and records
when the node's output with that stamp arrives. Both processes share the machine clock.
"""
from __future__ import annotations

import statistics
import threading
import time
from typing import Any
import uuid

import numpy as np


def measure_node_latency(bench: Any, frame: Any, n_frames: int = 60, rate_hz: float = 10.0,
                         warmup_frames: int = 5, timeout_s: float = 60.0) -> dict[str, Any]:
    """Run ``bench.exe`` in a subprocess, feed it ``frame`` and time its outputs.

    Parameters
    ----------
    bench : sdp_ros.tools.benchmark.NodeBench
    frame : sdp_ros.data.synth_common.SynthFrame
        Colour and metric depth to send (as bgra8 + 32FC1, like the ZED).
    n_frames : int
        Frames timed (after ``warmup_frames`` untimed ones).
    rate_hz : float
        Publishing rate, Hz.

    Returns
    -------
    dict
        ``median_ms``, ``p90_ms``, ``received``, ``sent`` (None medians if nothing arrived).
    """
    from builtin_interfaces.msg import Time
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import Image
    from std_msgs.msg import Header
    from vision_msgs.msg import Detection2DArray

    from sdp_ros.messages import image_io
    from sdp_ros.tools.testing import NodeProcess

    ns = '/bench_' + uuid.uuid4().hex[:8]
    out_topic = ns + bench.output_topic
    out_type = {'sensor_msgs/msg/Image': Image,
                'vision_msgs/msg/Detection2DArray': Detection2DArray}[bench.output_type]
    ros_args = ['-r', f'__ns:={ns}']
    for name, value in bench.params:
        ros_args += ['-p', f'{name}:={value}']

    if not rclpy.ok():
        rclpy.init()
    node = rclpy.create_node('sdp_latency_probe_' + uuid.uuid4().hex[:6], namespace=ns)
    color_pub = node.create_publisher(Image, f'{ns}/color/image', qos_profile_sensor_data)
    depth_pub = node.create_publisher(Image, f'{ns}/depth/image', qos_profile_sensor_data)
    sent: dict[int, int] = {}
    latencies: list[float] = []
    lock = threading.Lock()

    def on_output(msg: Any) -> None:
        now = time.time_ns()
        key = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        with lock:
            if key in sent:
                latencies.append((now - key) / 1e6)
                del sent[key]

    node.create_subscription(out_type, out_topic, on_output, 10)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    spin = threading.Thread(target=executor.spin, daemon=True)
    spin.start()

    h, w = frame.depth_m.shape
    bgra = np.dstack([frame.color_bgr, np.full((h, w), 255, np.uint8)])
    header = Header(frame_id='bench_optical_frame')
    color_msg = image_io.array_to_image(bgra, 'bgra8', header)
    depth_msg = image_io.float32_to_image(frame.depth_m.astype(np.float32), header)
    result: dict[str, Any] = {'sent': 0, 'received': 0, 'median_ms': None, 'p90_ms': None}
    try:
        with NodeProcess('sdp_ros/' + bench.exe, args=ros_args, namespace=ns,
                         graph_node=node):
            deadline = time.monotonic() + 20.0
            while (color_pub.get_subscription_count() == 0
                   or depth_pub.get_subscription_count() == 0):
                if time.monotonic() > deadline:
                    result['error'] = 'node never subscribed'
                    return result
                time.sleep(0.05)
            period = 1.0 / rate_hz
            t_next = time.monotonic()
            for i in range(warmup_frames + n_frames):
                now_ns = time.time_ns()
                sec, nsec = divmod(now_ns, 1_000_000_000)
                color_msg.header.stamp = Time(sec=sec, nanosec=nsec)
                depth_msg.header.stamp = Time(sec=sec, nanosec=nsec)
                if i >= warmup_frames:
                    with lock:
                        sent[now_ns] = i
                    result['sent'] += 1
                color_pub.publish(color_msg)
                depth_pub.publish(depth_msg)
                t_next += period
                time.sleep(max(0.0, t_next - time.monotonic()))
            end = time.monotonic() + min(timeout_s, 5.0)
            while time.monotonic() < end:
                with lock:
                    if not sent:
                        break
                time.sleep(0.05)
    finally:
        executor.shutdown(timeout_sec=2.0)
        spin.join(timeout=2.0)
        node.destroy_node()
    with lock:
        lat = sorted(latencies)
    result['received'] = len(lat)
    if lat:
        result['median_ms'] = statistics.median(lat)
        result['p90_ms'] = lat[int(0.9 * (len(lat) - 1))]
    return result
