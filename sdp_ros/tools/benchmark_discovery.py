"""Benchmarks of the late-fusion object discovery for ``sdp-benchmark``.

Pure module (no rclpy). :func:`register` is called by
:func:`sdp_ros.tools.benchmark._register_known`:

* core ``vocus2``: :func:`sdp_ros.algorithms.vocus2.vocus2_saliency` (cluttered-indoor preset, as
  :class:`~sdp_ros.algorithms.discovery.DiscoveryConfig` uses it) on ``frame.color_bgr``;
* core ``discovery_m4``: :func:`sdp_ros.algorithms.discovery.discover_objects` with late
  fusion M4 and the SVM ranking R3 (paper defaults, 50 candidates) on the frame's colour +
  metric depth;
* node ``discovery_node``: end-to-end latency to its ``~/candidates`` (Detection2DArray).

Targets (docs/results/benchmark.md): VOCUS2 <= 10 ms and M4 <= 100 ms median at 640x480 on
one core.
"""
from __future__ import annotations

from collections.abc import Callable
from typing import Any

from sdp_ros.algorithms.discovery import DiscoveryConfig, discover_objects
from sdp_ros.algorithms.discovery_ranking import resolve_svm_model_path
from sdp_ros.algorithms.vocus2 import Vocus2Config, vocus2_saliency

NODE_EXE = 'discovery_node'


def _intrinsics(width: int, height: int) -> tuple[float, float, float, float]:
    """Intrinsics of :func:`sdp_ros.tools.benchmark.synthetic_frame` (the ZED-style camera)."""
    try:
        from sdp_ros.data.synth_zed import camera_for_size
        cam = camera_for_size(width, height)
        return (float(cam.fx), float(cam.fy), float(cam.cx), float(cam.cy))
    except ImportError:  # pragma: no cover - the synthetic camera always ships
        f = 0.8 * width  # the node's documented fallback
        return (f, f, (width - 1) / 2.0, (height - 1) / 2.0)


def vocus2_factory(width: int, height: int) -> Callable[[Any], Any]:
    """``fn(frame)`` computing the VOCUS2 map of ``frame.color_bgr``."""
    cfg = Vocus2Config.cluttered_indoor()

    def run(frame: Any) -> Any:
        return vocus2_saliency(frame.color_bgr, cfg)

    return run


def discovery_m4_factory(width: int, height: int) -> Callable[[Any], Any]:
    """``fn(frame)`` running the whole M4 + R3 pipeline on the frame."""
    cfg = DiscoveryConfig(method='M4', ranking='R3',
                          svm_model_path=resolve_svm_model_path('') or None)
    intr = _intrinsics(width, height)

    def run(frame: Any) -> Any:
        return discover_objects(frame.color_bgr, frame.depth_m, intr, cfg)

    return run


def register(core: dict[str, Callable[[int, int], Callable[[Any], Any]]],
             nodes: list[Any]) -> None:
    """Add the core benchmarks and the node benchmark (idempotent)."""
    from sdp_ros.tools.benchmark import NodeBench

    core['vocus2'] = vocus2_factory
    core['discovery_m4'] = discovery_m4_factory
    if all(n.exe != NODE_EXE for n in nodes):
        # output topic and type: sdp_ros.tools.frame_outputs.FRAME_OUTPUTS
        nodes.append(NodeBench.for_node(NODE_EXE))
