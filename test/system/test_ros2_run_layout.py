"""The `ros2 run` layout: every node executable resolves through the ament index and starts."""
from __future__ import annotations

import os

import pytest

from sdp_ros.entry_points import NODES, TOOLS
from sdp_ros.tools.node_process import NodeProcess
from sdp_ros.tools.ros_context import RosTestContext
from sdp_ros.tools.ros_env import resolve_executable


@pytest.mark.parametrize('exe', sorted({**NODES, **TOOLS}))
def test_executable_is_where_ros2_run_looks(ros_env: dict[str, str], exe: str) -> None:
    path = resolve_executable('sdp_ros', exe)
    assert path.parent.name == 'sdp_ros' and path.parent.parent.name == 'lib'
    assert os.access(path, os.X_OK)


@pytest.mark.ros
@pytest.mark.timeout(60)
@pytest.mark.parametrize('exe', sorted(NODES))
def test_node_comes_up(ros_env: dict[str, str], exe: str) -> None:
    with RosTestContext('layout_probe') as rt:
        with NodeProcess(f'sdp_ros/{exe}', graph_node=rt.node) as proc:
            assert proc.running(), proc.output()
            names = rt.node.get_node_names()
            assert exe in names
        # SIGINT shuts it down cleanly (exit code 0, or -2 if rclpy re-raised the signal)
        assert proc.returncode in (0, -2), proc.output()
