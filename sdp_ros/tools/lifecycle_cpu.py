"""CPU of a managed RGB-D node per lifecycle state while frames arrive (issue 24's measure).

Starts ``<node> --managed`` on a private DDS domain, publishes colour + depth + CameraInfo of
the tiny synthetic scene at ``--rate`` Hz and ``--width`` x ``--height``, and measures the node
process's CPU time (user + system, psutil) over ``--seconds`` in each state: unconfigured,
inactive (configured), active, and inactive again after deactivation; then how many frames
after the activation request the first output came (frames are sent continuously).

    python -m sdp_ros.tools.lifecycle_cpu --node saliency_node --seconds 10

Prints one JSON object. For measurements, not tests (no timing asserts anywhere).
"""
from __future__ import annotations

import argparse
from collections.abc import Sequence
import json
import sys
import time
from typing import Any


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='python -m sdp_ros.tools.lifecycle_cpu',
                                     description=__doc__.split('\n')[0])
    parser.add_argument('--node', default='saliency_node')
    parser.add_argument('--seconds', type=float, default=10.0)
    parser.add_argument('--rate', type=float, default=15.0)
    parser.add_argument('--width', type=int, default=640)
    parser.add_argument('--height', type=int, default=480)
    args = parser.parse_args(argv)

    from lifecycle_msgs.msg import Transition
    from lifecycle_msgs.srv import ChangeState
    import psutil
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import CameraInfo, Image

    from sdp_ros.data.synth_tiny import tiny_scene
    from sdp_ros.messages import image_io
    from sdp_ros.nodes.lifecycle import MANAGED_FLAG
    from sdp_ros.tools.frame_outputs import FRAME_OUTPUTS
    from sdp_ros.tools.node_process import NodeProcess
    from sdp_ros.tools.ros_context import OutputCollector, RosTestContext
    from sdp_ros.tools.ros_env import patched_environ, ros_environment

    w, h = args.width, args.height
    _, frames = tiny_scene(n_frames=1, width=w, height=h)
    f = next(frames)
    depth = f.depth_m
    assert depth is not None
    ns = '/lifecycle_cpu'
    fqn = f'{ns}/{args.node}'
    out_topic = f'{fqn}/{FRAME_OUTPUTS[args.node][0]}'
    result: dict[str, Any] = {'node': args.node, 'size': f'{w}x{h}', 'rate_hz': args.rate,
                              'seconds': args.seconds}
    with patched_environ(ros_environment()), RosTestContext('lifecycle_cpu') as rt:
        qos = QoSProfile(depth=5, reliability=ReliabilityPolicy.RELIABLE)
        pub_c = rt.node.create_publisher(Image, f'{ns}/color/image', qos)
        pub_d = rt.node.create_publisher(Image, f'{ns}/depth/image', qos)
        pub_i = rt.node.create_publisher(CameraInfo, f'{ns}/color/camera_info', qos)
        from vision_msgs.msg import Detection2DArray
        col = OutputCollector(rt.node, {out_topic: Detection2DArray}, spin=rt.spin_once)
        stamp = [10_000_000_000]

        def send() -> int:
            stamp[0] += int(1e9 / args.rate)
            hd = image_io.bgr_to_image(f.color_bgr, None).header
            hd.stamp.sec, hd.stamp.nanosec = divmod(stamp[0], 1_000_000_000)
            hd.frame_id = 'cam_optical'
            info = CameraInfo(header=hd, width=w, height=h,
                              k=[0.9 * w, 0.0, (w - 1) / 2, 0.0, 0.9 * w, (h - 1) / 2, 0, 0, 1])
            pub_i.publish(info)
            pub_d.publish(image_io.float32_to_image(depth, hd))
            pub_c.publish(image_io.bgr_to_image(f.color_bgr, hd))
            return stamp[0]

        def change(t: int) -> None:
            cli = rt.node.create_client(ChangeState, f'{fqn}/change_state')
            assert cli.wait_for_service(timeout_sec=10.0)
            fut = cli.call_async(ChangeState.Request(transition=Transition(id=t)))
            assert rt.spin_until(fut.done, timeout=10.0) and fut.result().success
            rt.node.destroy_client(cli)

        def measure(name: str, proc: Any) -> None:
            cpu0, t0 = sum(proc.cpu_times()[:2]), time.monotonic()
            while time.monotonic() - t0 < args.seconds:
                send()
                rt.spin_until(lambda: False, timeout=1.0 / args.rate)
            cpu = sum(proc.cpu_times()[:2]) - cpu0
            result[f'cpu_percent_{name}'] = round(100.0 * cpu / (time.monotonic() - t0), 2)

        with NodeProcess(f'sdp_ros/{args.node}', cli_args=[MANAGED_FLAG],
                         args=['-r', f'__ns:={ns}'], namespace=ns, node_name=args.node,
                         graph_node=rt.node, ready_timeout=60.0) as node:
            assert node.proc is not None
            proc = psutil.Process(node.proc.pid)
            measure('unconfigured', proc)
            change(Transition.TRANSITION_CONFIGURE)
            measure('inactive', proc)
            change(Transition.TRANSITION_ACTIVATE)
            sent = []
            deadline = time.monotonic() + 60.0
            while time.monotonic() < deadline:
                sent.append(send())
                if rt.spin_until(lambda: bool(col.messages(out_topic)), timeout=1.0 / args.rate):
                    break
            rt.spin_until(lambda: bool(col.messages(out_topic)), timeout=30.0)
            first = min(int(m.header.stamp.sec) * 1_000_000_000 + m.header.stamp.nanosec
                        for m in col.messages(out_topic))
            result['first_output_frame_after_activate'] = sent.index(first) + 1 \
                if first in sent else None
            measure('active', proc)
            change(Transition.TRANSITION_DEACTIVATE)
            rt.spin_until(lambda: False, timeout=1.0)
            measure('deactivated', proc)
        col.destroy()
    print(json.dumps(result))
    return 0


if __name__ == '__main__':
    sys.exit(main())
