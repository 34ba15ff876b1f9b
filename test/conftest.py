"""Shared pytest fixtures for sdp_ros (on :mod:`sdp_ros.tools.ros_env` and ``test/support``).

* ``ros_env`` (module): isolated local ROS 2 environment in ``os.environ`` -- localhost
  discovery, a random ``ROS_DOMAIN_ID`` per test module (drawn from this pytest-xdist worker's
  own ids, :func:`sdp_ros.tools.ros_env.worker_domain_ids`), the repo Fast DDS profile, the
  colcon install on ``AMENT_PREFIX_PATH`` if present. Returns the dict of variables set.
* ``_session_ros_env`` (session, autouse): such a ``ROS_DOMAIN_ID`` (and localhost discovery)
  for the whole session, so that a test starting ROS without ``ros_env`` never shares domain
  0 with another worker.
* ``ros_context``: a :class:`sdp_ros.tools.ros_context.RosTestContext` (private rclpy
  context, node ``ros_context.node``, executor) for one test; depends on ``ros_env``.
* ``bag_dir`` (session, so module-scoped fixtures can use it): ``bag_dir('zed_corridor')`` ->
  committed bag path, or a small generated one (tmp) when the committed bag is missing.
* ``real_stereo_bag`` (session): the Middlebury motorcycle DisparityImage bag, generated into
  a tmp dir. Skips only when the stereo generator or scikit-image's copy of the pair is
  unavailable; an error while building the bag fails the test.
"""
from __future__ import annotations

from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
from support.scenes import make_tiny_bag, synth_available

from sdp_ros.tools.ros_context import RosTestContext
from sdp_ros.tools.ros_env import BAGS_DIR, patched_environ, ros_environment


@pytest.fixture(scope='session', autouse=True)
def _session_ros_env() -> Iterator[None]:
    values = ros_environment()
    keys = ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE')
    with patched_environ({k: values[k] for k in keys}):
        yield


@pytest.fixture(scope='module')
def ros_env() -> Iterator[dict[str, str]]:
    values = ros_environment()
    with patched_environ(values):
        yield values


@pytest.fixture
def ros_context(ros_env: dict[str, str]) -> Iterator[RosTestContext]:
    with RosTestContext() as rt:
        yield rt


_SMALL = {
    # name -> (style, generator kwargs) used when the committed bag is missing
    'zed_corridor': ('zed', 'corridor'),
    'zed_outdoor': ('zed', 'outdoor'),
    'bumblebee_desk': ('bumblebee', 'desk'),
}


def _generate_small(name: str, root: Path) -> Path:
    from sdp_ros.data import bag_gen
    out = root / name
    if out.is_dir():
        return out
    if name not in _SMALL:
        raise KeyError(f'unknown bag {name!r}; known: {sorted(_SMALL)}')
    style, scene = _SMALL[name]
    if style == 'zed' and synth_available('synth_zed'):
        return bag_gen.make_zed_bag(out, scene, n_frames=4, width=320, height=180,
                                    progress=False)
    if style == 'bumblebee' and synth_available('synth_desk'):
        return bag_gen.make_desk_bag(out, n_frames=2, width=256, height=192, progress=False)
    return make_tiny_bag(out, style=style, n_frames=4, width=64, height=48)


@pytest.fixture(scope='session')
def _small_bag_root(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp('small_bags')


@pytest.fixture(scope='session')
def bag_dir(_small_bag_root: Path) -> Callable[[str], Path]:
    def get(name: str) -> Path:
        committed = BAGS_DIR / name
        if (committed / 'metadata.yaml').is_file():
            return committed
        return _generate_small(name, _small_bag_root)
    return get


@pytest.fixture(scope='session')
def real_stereo_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    if not synth_available('synth_desk.motorcycle'):
        pytest.skip('sdp_ros.data.synth_desk.motorcycle (real stereo) not available')
    # The one expected reason to skip: scikit-image cannot provide the Middlebury pair (not
    # bundled, and pooch missing or offline). Anything going wrong after that is a failure.
    from skimage import data as skimage_data
    try:
        skimage_data.stereo_motorcycle()
    except (ModuleNotFoundError, ConnectionError) as exc:
        pytest.skip(f'scikit-image cannot provide the Middlebury motorcycle pair: {exc}')
    from sdp_ros.data import bag_gen
    out = tmp_path_factory.mktemp('real_stereo') / 'bumblebee_motorcycle'
    return bag_gen.make_real_stereo_bag(out, n_frames=3, progress=False)
