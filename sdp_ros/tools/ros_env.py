"""Environment for an isolated local ROS 2 graph run from this checkout.

The tools that start node processes (soak, latency, benchmarks, the people pipeline, offline
processing) and the test suite need the same setup: localhost-only discovery, a
``ROS_DOMAIN_ID`` of their own (disjoint between pytest-xdist workers, so concurrent runs never
share a DDS graph), the repository's Fast DDS profile, and the colcon install of this checkout
on ``AMENT_PREFIX_PATH`` / ``PYTHONPATH`` as ``source install/setup.bash`` would put it. This
module computes those variables, applies them temporarily, and resolves a package executable
exactly as ``ros2 run`` does. It does not import rclpy.
"""
from __future__ import annotations

from collections.abc import Iterator
import contextlib
import os
from pathlib import Path
import random
import sys

REPO_ROOT = Path(__file__).resolve().parents[2]
FASTDDS_PROFILE = REPO_ROOT / 'config' / 'fastdds_localhost_shm.xml'
INSTALL_PREFIX = REPO_ROOT / 'install' / 'sdp_ros'
BAGS_DIR = REPO_ROOT / 'bags'

#: ``ROS_DOMAIN_ID`` values the tests draw from (Fast DDS's port formula allows up to 232).
TEST_DOMAIN_IDS = range(1, 101)


def worker_domain_ids() -> list[int]:
    """The :data:`TEST_DOMAIN_IDS` of this pytest-xdist worker: disjoint between workers.

    Worker ``gwK`` of ``N`` (``PYTEST_XDIST_WORKER`` / ``PYTEST_XDIST_WORKER_COUNT``) gets the
    ids ``d`` with ``d % N == K``, so two test modules running at the same time in different
    workers never share a DDS graph. Outside xdist: all of them.
    """
    worker = os.environ.get('PYTEST_XDIST_WORKER', '')
    count = int(os.environ.get('PYTEST_XDIST_WORKER_COUNT', '1') or '1')
    if not worker.startswith('gw') or count <= 1:
        return list(TEST_DOMAIN_IDS)
    k = int(worker[2:]) % count
    return [d for d in TEST_DOMAIN_IDS if d % count == k]


def ros_environment(domain_id: int | None = None) -> dict[str, str]:
    """Environment variables for an isolated local ROS 2 graph.

    ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``, ``ROS_DOMAIN_ID`` (random from
    :func:`worker_domain_ids` unless given), ``FASTRTPS_DEFAULT_PROFILES_FILE`` = the repo
    profile, ``AMENT_PREFIX_PATH`` with
    ``<repo>/install/sdp_ros`` prepended when it exists, ``PYTHONPATH`` with the repo root
    (so ``python -m sdp_ros...`` works from the source tree) and the install's
    ``site-packages`` (as sourcing ``install/setup.bash`` would), ``PYTHONUNBUFFERED=1``.
    """
    env: dict[str, str] = {
        'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST',
        'ROS_DOMAIN_ID': str(domain_id if domain_id is not None
                             else random.choice(worker_domain_ids())),
        'PYTHONUNBUFFERED': '1',
    }
    if FASTDDS_PROFILE.is_file():
        env['FASTRTPS_DEFAULT_PROFILES_FILE'] = str(FASTDDS_PROFILE)
    if INSTALL_PREFIX.is_dir():
        paths = [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
        if str(INSTALL_PREFIX) not in paths:
            paths.insert(0, str(INSTALL_PREFIX))
        env['AMENT_PREFIX_PATH'] = os.pathsep.join(paths)
    py = [p for p in os.environ.get('PYTHONPATH', '').split(os.pathsep) if p]
    if str(REPO_ROOT) not in py:
        py.insert(0, str(REPO_ROOT))
    site = install_site_packages()
    if site is not None and str(site) not in py:
        # what `source install/setup.bash` does (hook pythonpath.dsv): the colcon entry-point
        # scripts look up the sdp-ros distribution metadata there. `python -m` still imports
        # the source tree first (cwd), installed scripts the installed copy (as `ros2 run`).
        py.insert(0, str(site))
    env['PYTHONPATH'] = os.pathsep.join(py)
    return env


def install_site_packages() -> Path | None:
    """``<repo>/install/sdp_ros/lib/pythonX.Y/site-packages`` if the colcon install has it."""
    if not INSTALL_PREFIX.is_dir():
        return None
    exact = INSTALL_PREFIX / 'lib' / f'python{sys.version_info[0]}.{sys.version_info[1]}' / \
        'site-packages'
    if exact.is_dir():
        return exact
    found = sorted((INSTALL_PREFIX / 'lib').glob('python3*/site-packages'))
    return found[-1] if found else None


@contextlib.contextmanager
def patched_environ(values: dict[str, str]) -> Iterator[dict[str, str]]:
    """Set ``values`` in ``os.environ`` for the duration of the block, then restore."""
    old = {k: os.environ.get(k) for k in values}
    os.environ.update(values)
    try:
        yield values
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def resolve_executable(package: str, executable: str) -> Path:
    """Path of ``executable`` of ``package`` exactly as ``ros2 run`` finds it.

    ``ament_index_python.get_package_prefix(package) / 'lib' / package / executable``; raises
    ``FileNotFoundError`` if the package is unknown or the file is missing / not executable.
    """
    from ament_index_python.packages import PackageNotFoundError, get_package_prefix
    try:
        prefix = Path(get_package_prefix(package))
    except PackageNotFoundError:
        raise FileNotFoundError(
            f'package {package!r} not found on AMENT_PREFIX_PATH='
            f'{os.environ.get("AMENT_PREFIX_PATH", "")!r} (colcon build + source install?)'
        ) from None
    path = prefix / 'lib' / package / executable
    if not path.is_file():
        raise FileNotFoundError(f'{path} does not exist (no executable {executable!r} in '
                                f'package {package!r})')
    if not os.access(path, os.X_OK):
        raise FileNotFoundError(f'{path} is not executable')
    return path
