"""Benchmarks of the background-distribution saliency for ``sdp-benchmark``.

Pure module (no rclpy). :func:`register` is called by
:func:`sdp_ros.tools.benchmark._register_known`:

* core ``bd_saliency_full``: :func:`sdp_ros.algorithms.bd_saliency.compute_saliency` with the
  paper's parameters (full model, Eq. 8) on the frame's colour and metric depth;
* node ``saliency_node``: end-to-end latency to its ``~/attention`` table.
"""
from __future__ import annotations

from collections.abc import Callable
from typing import Any

from sdp_ros.algorithms.bd_saliency import BdConfig, compute_saliency

CORE_NAME = 'bd_saliency_full'
NODE_EXE = 'saliency_node'


def core_factory(width: int, height: int) -> Callable[[Any], Any]:
    """``fn(frame)`` running the full model on ``frame.color_bgr`` / ``frame.depth_m``."""
    cfg = BdConfig.variant('full')

    def run(frame: Any) -> Any:
        return compute_saliency(frame.color_bgr, frame.depth_m, cfg)

    return run


def register(core: dict[str, Callable[[int, int], Callable[[Any], Any]]],
             nodes: list[Any]) -> None:
    """Add the core benchmark and the node benchmark (idempotent)."""
    from sdp_ros.tools.benchmark import NodeBench

    core[CORE_NAME] = core_factory
    if all(n.exe != NODE_EXE for n in nodes):
        # output topic and type: sdp_ros.tools.frame_outputs.FRAME_OUTPUTS
        nodes.append(NodeBench.for_node(NODE_EXE))
