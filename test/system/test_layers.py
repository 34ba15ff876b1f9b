"""tools/check_layers.py: the package's imports point down the layers, with no cycles.

The checker runs on the real tree (must pass) and on throwaway copies with one planted bad
import each (must fail, naming the offending file), so it cannot pass vacuously.
"""
from __future__ import annotations

from pathlib import Path
import shutil
import subprocess
import sys

import pytest

from sdp_ros.tools.ros_env import REPO_ROOT

CHECKER = REPO_ROOT / 'tools' / 'check_layers.py'


def run_checker(root: Path, *extra: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, str(CHECKER), '--root', str(root), *extra],
                          capture_output=True, text=True, timeout=120)


@pytest.fixture
def tree(tmp_path: Path) -> Path:
    """A copy of sdp_ros/ (sources only) to plant bad imports in."""
    dst = tmp_path / 'sdp_ros'
    shutil.copytree(REPO_ROOT / 'sdp_ros', dst,
                    ignore=shutil.ignore_patterns('__pycache__', '*.pyc'))
    return dst


def plant(path: Path, line: str, in_function: bool = False) -> None:
    text = path.read_text()
    if in_function:
        line = f'\n\ndef _planted():\n    {line}\n'
    else:
        line = f'\n{line}  # noqa\n'
    path.write_text(text + line)


def test_real_tree_passes() -> None:
    r = run_checker(REPO_ROOT / 'sdp_ros')
    assert r.returncode == 0, r.stderr
    assert 'layers ok' in r.stdout


def test_clean_copy_passes(tree: Path) -> None:
    r = run_checker(tree, '--no-runtime')
    assert r.returncode == 0, r.stderr


@pytest.mark.parametrize('target, line, in_function, expect', [
    # a node importing the evaluation (the runtime must not depend on evaluation code)
    ('nodes/sdp_node.py', 'from sdp_ros.evaluation import sdp as _x', False,
     'nodes module sdp_ros.nodes.sdp_node imports sdp_ros.evaluation.sdp'),
    # the same as a lazy import inside a function still counts
    ('nodes/discovery_node.py', 'from sdp_ros.tools.demo import DemoNode', True,
     'imports sdp_ros.tools.demo of the higher layer tools'),
    # an algorithm importing a message module
    ('algorithms/sdp.py', 'from sdp_ros.messages import image_io', False,
     'of the higher layer messages'),
    # an algorithm importing rclpy or a message package
    ('algorithms/vocus2.py', 'import rclpy', False, 'algorithms module sdp_ros.algorithms.vocus2'
     ' imports rclpy'),
    ('algorithms/bd_saliency.py', 'from sensor_msgs.msg import Image', True,
     'imports sensor_msgs.msg'),
    # the message layer importing rclpy
    ('messages/sync.py', 'import rclpy.node', False, 'message types only, no rclpy'),
    # data importing the evaluation
    ('data/bags.py', 'from sdp_ros.evaluation.common import write_json', False,
     'of the higher layer evaluation'),
    # the packaging module importing the package
    ('entry_points.py', 'from sdp_ros.nodes import sdp_node', False,
     'top-level module sdp_ros.entry_points imports'),
])
def test_planted_bad_import_fails(tree: Path, target: str, line: str, in_function: bool,
                                  expect: str) -> None:
    plant(tree / target, line, in_function)
    r = run_checker(tree, '--no-runtime')
    assert r.returncode == 1
    assert expect in r.stderr, r.stderr
    assert f'sdp_ros/{target}:' in r.stderr  # names the file and line


def test_cycle_within_a_layer_fails(tree: Path) -> None:
    # vocus2 <- discovery already; vocus2 -> discovery closes a circle inside algorithms
    plant(tree / 'algorithms' / 'vocus2.py', 'from sdp_ros.algorithms import discovery', True)
    r = run_checker(tree, '--no-runtime')
    assert r.returncode == 1
    assert 'import cycle:' in r.stderr
    assert 'sdp_ros.algorithms.discovery' in r.stderr and 'sdp_ros.algorithms.vocus2' in r.stderr


def test_relative_imports_are_resolved(tree: Path) -> None:
    plant(tree / 'nodes' / 'sdp_node.py', 'from ..evaluation import sdp as _x', True)
    r = run_checker(tree, '--no-runtime')
    assert r.returncode == 1 and 'sdp_ros.evaluation.sdp' in r.stderr, r.stderr


def test_runtime_check_catches_a_transitive_ros_import(tree: Path) -> None:
    # numpy is allowed statically; a module that loads rclpy through importlib is not
    plant(tree / 'algorithms' / 'sdp.py', "__import__('importlib').import_module('rclpy')")
    r = run_checker(tree)
    assert r.returncode == 1
    assert 'importing the algorithms layer loads rclpy' in r.stderr, r.stderr
