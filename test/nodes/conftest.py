"""Fixtures of the node tests (besides ``test/conftest.py``).

* ``zed_frame`` (module): the first frame of the 1280 x 720 ZED corridor bag (people at least
  HOG's 128 px tall): the committed bag, else that frame generated.
"""
from __future__ import annotations

from typing import Any

import pytest


@pytest.fixture(scope='module')
def zed_frame(bag_dir: Any, tmp_path_factory: pytest.TempPathFactory) -> Any:
    from sdp_ros.data import bag_gen, bags
    bag = bag_dir('zed_corridor')
    if bags.read_ground_truth(bag).camera.width < 1280:
        bag = bag_gen.make_zed_bag(tmp_path_factory.mktemp('zed') / 'zed_corridor',
                                   'corridor', n_frames=1, progress=False)
    return next(bags.iter_frames(bag))
