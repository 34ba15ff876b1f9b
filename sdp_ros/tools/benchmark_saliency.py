"""Benchmarks of the background-distribution saliency for ``sdp-benchmark``.

Pure module (no rclpy). :func:`register` is called by
:func:`sdp_ros.tools.benchmark._register_known`:

* core ``bd_saliency_full``: :func:`sdp_ros.algorithms.bd_saliency.compute_saliency` with the
  default (``'rgbd'``) model on the frame's colour and metric depth;
* core ``bd_saliency_tracked``: the same plus the
  :class:`~sdp_ros.algorithms.focus_tracking.FocusTracker` update, i.e. what ``saliency_node``
  computes per frame;
* core ``bd_saliency_paper``: :meth:`~sdp_ros.algorithms.bd_saliency.BdConfig.paper` (Eqs. 1-8
  only), so that the cost of the departures shows side by side;
* node ``saliency_node``: end-to-end latency to its ``~/attention`` table.
"""
from __future__ import annotations

from collections.abc import Callable
from typing import Any

from sdp_ros.algorithms.bd_saliency import BdConfig, compute_saliency
from sdp_ros.algorithms.focus_tracking import FocusTracker

CORE_NAME = 'bd_saliency_full'
TRACKED_NAME = 'bd_saliency_tracked'
PAPER_NAME = 'bd_saliency_paper'
NODE_EXE = 'saliency_node'


def core_factory(width: int, height: int, cfg: BdConfig | None = None
                 ) -> Callable[[Any], Any]:
    """``fn(frame)`` running the model (default: :class:`BdConfig`) on the frame."""
    config = BdConfig() if cfg is None else cfg

    def run(frame: Any) -> Any:
        return compute_saliency(frame.color_bgr, frame.depth_m, config)

    return run


def paper_factory(width: int, height: int) -> Callable[[Any], Any]:
    """``fn(frame)`` running :meth:`BdConfig.paper`."""
    return core_factory(width, height, BdConfig.paper())


def tracked_factory(width: int, height: int) -> Callable[[Any], Any]:
    """``fn(frame)``: the default model and one tracker update (the node's per-frame work).

    The same frame comes every call, so the tracker associates every focus: the cost of a
    steady stream.
    """
    model = core_factory(width, height)
    tracker = FocusTracker()

    def run(frame: Any) -> Any:
        res = model(frame)
        return tracker.update(frame.color_bgr, res.labels, res.attention)

    return run


def register(core: dict[str, Callable[[int, int], Callable[[Any], Any]]],
             nodes: list[Any]) -> None:
    """Add the core benchmarks and the node benchmark (idempotent)."""
    from sdp_ros.tools.benchmark import NodeBench

    core[CORE_NAME] = core_factory
    core[TRACKED_NAME] = tracked_factory
    core[PAPER_NAME] = paper_factory
    if all(n.exe != NODE_EXE for n in nodes):
        # output_topic is relative to the benchmark's namespace (see sdp_ros.tools.latency)
        nodes.append(NodeBench(NODE_EXE, f'/{NODE_EXE}/attention',
                               'sensor_msgs/msg/PointCloud2'))
