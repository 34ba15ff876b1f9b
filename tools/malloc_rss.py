"""RSS, CPU and latency of a node under glibc malloc settings: the measurement behind
``sdp_ros.nodes.rgbd_base.MALLOC_SETTINGS``.

Runs the node (default ``sdp_node``) in a child process once per setting and round (the
settings interleaved): ``default`` (glibc's dynamic mmap threshold, what the nodes did before
``keep_image_buffers``) and ``TRIM_MB`` values (mmap threshold 32 MiB, trim threshold
TRIM_MB MiB). Each run gets ``--frames`` synthetic 1280x720 ZED frames (bgra8 + 32FC1) at
10 Hz from this process; it prints the node's RSS every 20 frames, its CPU time per frame
and the median latency (stamp -> first output). One JSON line per run.

    python tools/malloc_rss.py --settings default 256 64 --rounds 2
"""
import argparse
import json
from pathlib import Path
import sys
import time
import uuid

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # this checkout's sdp_ros

from sdp_ros.tools import benchmark, latency  # noqa: E402
from sdp_ros.tools.frame_outputs import FRAME_OUTPUTS, message_class, output_topic  # noqa: E402
from sdp_ros.tools.node_process import NodeProcess  # noqa: E402
from sdp_ros.tools.ros_env import patched_environ, ros_environment  # noqa: E402
from sdp_ros.tools.soak import _rss_bytes  # noqa: E402


def child(setting: str, module: str) -> None:
    """Run ``module.main()`` with the malloc ``setting`` instead of run_node's own."""
    import ctypes
    import importlib

    from sdp_ros.nodes import rgbd_base
    if setting != 'default':
        mallopt = ctypes.CDLL(None).mallopt
        mallopt.argtypes, mallopt.restype = [ctypes.c_int, ctypes.c_int], ctypes.c_int
        mallopt(-3, 32 << 20)  # M_MMAP_THRESHOLD
        mallopt(-1, int(setting) << 20)  # M_TRIM_THRESHOLD
    rgbd_base.keep_image_buffers = lambda: False  # run_node looks the name up at call time
    sys.argv = [module, *sys.argv[sys.argv.index('--ros-args'):]]
    importlib.import_module(module).main()


def run_once(setting: str, node_exe: str, cam: list, n_frames: int) -> dict:
    """One node process under ``setting``: RSS samples, CPU ms per frame, median latency."""
    ns = '/malloc_' + uuid.uuid4().hex[:6]
    topic = output_topic(node_exe, ns)
    with latency.ros_probe() as (node, _ctx):
        feed = latency.CameraFeed(node, ns, cam)
        times = latency.OutputTimes(node, {topic: message_class(FRAME_OUTPUTS[node_exe][1])})
        proc = NodeProcess(
            __file__, cli_args=['--child', setting, latency.node_module(node_exe)],
            args=['-r', f'__ns:={ns}'], namespace=ns, node_name=node_exe, graph_node=node)
        with proc:
            feed.wait_for_subscribers()
            time.sleep(0.5)
            pid = proc.proc.pid
            c0 = latency.cpu_seconds(pid)
            rss: list[float] = []

            def sample(i: int, stamp: int, k: int) -> None:
                if i % 20 == 0:
                    rss.append(round(_rss_bytes(pid) / 2**20, 1))
            stamps = feed.run(n_frames, 10.0, 10, sample)
            times.wait_for(topic, stamps, 3.0)
            cpu = latency.cpu_seconds(pid) - c0
        got = times.get(topic)
    lat = [(got[s] - s) / 1e6 for s in stamps if s in got]
    return {'setting': setting, 'node': node_exe, 'rss_mb': rss,
            'cpu_ms_per_frame': round(1e3 * cpu / (n_frames + 10), 2),
            'latency_median_ms': latency.summarize_ms(lat)['median_ms'],
            'received': len(lat), 'sent': len(stamps)}


def main() -> None:
    if len(sys.argv) > 1 and sys.argv[1] == '--child':
        child(sys.argv[2], sys.argv[3])
        return
    ap = argparse.ArgumentParser()
    ap.add_argument('--settings', nargs='+', default=['default', '256', '64'])
    ap.add_argument('--node', default='sdp_node', choices=sorted(FRAME_OUTPUTS))
    ap.add_argument('--frames', type=int, default=150)
    ap.add_argument('--rounds', type=int, default=2)
    args = ap.parse_args()
    from sdp_ros.nodes.rgbd_base import keep_image_buffers
    keep_image_buffers()  # the camera side, as in sdp-benchmark
    frame = benchmark.synthetic_frame(1280, 720)
    cam = [latency.camera_frame(frame.color_bgr, frame.depth_m)]
    with patched_environ(ros_environment()):
        for _ in range(args.rounds):
            for setting in args.settings:
                print(json.dumps(run_once(setting, args.node, cam, args.frames)), flush=True)


if __name__ == '__main__':
    main()
