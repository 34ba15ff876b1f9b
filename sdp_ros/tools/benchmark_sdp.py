"""Benchmarks of Salient Depth Partitioning for ``sdp-benchmark``.

Pure module (no rclpy). :func:`register` is called by
:func:`sdp_ros.tools.benchmark._register_known`:

* core ``sdp_core``: :func:`sdp_ros.algorithms.sdp.salient_depth_partitioning` with the default
  configuration (``SdpConfig()``, gamma = 4 at 1280x720) on the frame's metric depth, and
  ``sdp_core_paper`` with
  :meth:`SdpConfig.paper <sdp_ros.algorithms.sdp_config.SdpConfig.paper>` (the paper's literal
  algorithm);
  (the harness prints each core's ``ratio_to_copy_720p``, the ratio to one copy of a 720p
  float32 depth frame measured in the same run: the SDP core should cost <= 2 copies);
* node ``sdp_node``: end-to-end latency (input stamp -> received) of its ``~/rois``
  (Detection2DArray), the first message the node publishes for a frame.
"""
from __future__ import annotations

from collections.abc import Callable
from typing import Any

from sdp_ros.algorithms.sdp import salient_depth_partitioning
from sdp_ros.algorithms.sdp_config import SdpConfig

CORE_NAME = 'sdp_core'
PAPER_CORE_NAME = 'sdp_core_paper'
NODE_EXE = 'sdp_node'


def core_factory(width: int, height: int, cfg: SdpConfig | None = None
                 ) -> Callable[[Any], Any]:
    """``fn(frame)`` running SDP (default config) on ``frame.depth_m``."""
    config = cfg if cfg is not None else SdpConfig()

    def run(frame: Any) -> Any:
        return salient_depth_partitioning(frame.depth_m, config)

    return run


def paper_core_factory(width: int, height: int) -> Callable[[Any], Any]:
    """``fn(frame)`` running the paper's literal SDP (:meth:`SdpConfig.paper`)."""
    return core_factory(width, height, SdpConfig.paper())



def register(core: dict[str, Callable[[int, int], Callable[[Any], Any]]],
             nodes: list[Any]) -> None:
    """Add the core benchmark and the node benchmark (idempotent)."""
    from sdp_ros.tools.benchmark import NodeBench

    core[CORE_NAME] = core_factory
    core[PAPER_CORE_NAME] = paper_core_factory
    if all(n.exe != NODE_EXE for n in nodes):
        # output topic and type: sdp_ros.tools.frame_outputs.FRAME_OUTPUTS
        nodes.append(NodeBench.for_node(NODE_EXE))
