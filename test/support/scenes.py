"""Small bags of the tiny synthetic scene, and which synthetic scene generators exist.

Tests that need a bag on disk but not a particular scene write :mod:`sdp_ros.data.synth_tiny`
frames with the bag generator; tests of the rendered scenes skip when a generator is absent.
"""
from __future__ import annotations

from pathlib import Path

from sdp_ros.data.synth_tiny import tiny_scene


def make_tiny_bag(path: str | Path, style: str = 'zed', n_frames: int = 4, width: int = 64,
                  height: int = 48, seed: int = 0, fps: float = 15.0,
                  start_ns: int = 1_000_000_000) -> Path:
    """Write :func:`tiny_scene` as a ``style`` bag at ``path`` (see
    :mod:`sdp_ros.data.sequence_writer`)."""
    from sdp_ros.data.sequence_writer import write_sequence
    cam, frames = tiny_scene(n_frames, seed, width, height, fps, start_ns, style)
    return write_sequence(path, style, cam, frames, n_frames=n_frames, source='tiny_scene',
                          progress=False)


def synth_available(module: str) -> bool:
    """True if ``sdp_ros.data.<module>`` can be imported (module or package)."""
    import importlib.util

    return importlib.util.find_spec(f'sdp_ros.data.{module}') is not None
