"""``sdp-make-bags``: deterministic rosbag2 (MCAP) generator for the synthetic sequences.

The committed bags must be reproducible from code, so this module fixes what goes into each:
scene, seed, start stamp, size, frame count, transport, storage and zstd level. It renders frames
with :mod:`sdp_ros.data.synth_zed` / :mod:`sdp_ros.data.synth_desk` and writes them with
:func:`sdp_ros.data.sequence_writer.write_sequence`. Pure module (no rclpy).

Committed set (``sdp-make-bags --out bags/``, bit-identical on every run: fixed seeds, fixed
stamps, no wall-clock times, deterministic zstd):

===================  ===================================================================
``zed_corridor``     ZED-style, 1280x720 @ 15 Hz, corridor with people, :data:`ZED_FRAMES`
``zed_outdoor``      ZED-style, 1280x720 @ 15 Hz, outdoor with people, :data:`ZED_FRAMES`
``bumblebee_desk``   Bumblebee-style, 1024x768 @ 10 Hz, the ``viewpoint``, ``illumination``
                     and ``occlusion`` desk sequences concatenated (:data:`DESK_FRAMES` each;
                     ``meta['sequence']`` tags every frame)
``realsense_desk``   RealSense-style, 640x480 @ 15 Hz, the desk ``viewpoint`` sequence
                     (:data:`REALSENSE_FRAMES`), recorded with the ``compressed`` (JPEG) and
                     ``compressedDepth`` (PNG 16UC1) transports, sqlite3 storage (``.db3``)
``kinect_corridor``  Kinect-style (OpenNI2, registered depth), 640x480 @ 30 Hz, the corridor
                     with people (:data:`KINECT_FRAMES`), raw rgb8 + 16UC1, MCAP
===================  ===================================================================

The RealSense- and Kinect-style depth is the scene's depth through
:class:`~sdp_ros.data.depth_sensors.DepthSensorModel`
(working range, disparity quantisation of the active stereo / structured-light sensor), in
16UC1 millimetres with 0 = no return.

Other bags on demand (default into ``out/``)::

    sdp-make-bags --scene corridor --frames 300            # out/zed_corridor_300f_1280x720
    sdp-make-bags --scene occlusion --frames 100 --width 512 --height 384
    sdp-make-bags --real-stereo --out /tmp/x               # Middlebury motorcycle + SGBM
    sdp-make-bags --scene realsense --frames 60 --transport raw --storage mcap
    sdp-make-bags --scene kinect --frames 60 --transport compressed --storage sqlite3
"""
from __future__ import annotations

import argparse
from collections.abc import Callable, Iterable, Iterator
from dataclasses import replace
import importlib
from pathlib import Path
import sys
from typing import Any

from sdp_ros.data.bag_layouts import (
    BUMBLEBEE_FRAME_ID,
    KINECT_FRAME_ID,
    REALSENSE_FRAME_ID,
    ZED_FRAME_ID,
)
from sdp_ros.data.bag_messages import BagError
from sdp_ros.data.sequence_writer import STORAGES, TRANSPORTS, write_sequence
from sdp_ros.data.synth_common import SynthCamera, SynthFrame

ZED_FRAMES = 16
DESK_FRAMES = 8
ZED_FPS = 15.0
DESK_FPS = 10.0
DESK_SEQUENCES = ('viewpoint', 'illumination', 'occlusion')
ZED_SCENES = ('corridor', 'outdoor')

# Fixed, distinct start stamps (ns since epoch) so bags never share stamps.
START_NS = {
    'zed_corridor': 1_700_000_000_000_000_000,
    'zed_outdoor': 1_700_000_100_000_000_000,
    'bumblebee_desk': 1_700_000_200_000_000_000,
    'bumblebee_motorcycle': 1_700_000_300_000_000_000,
}
SEEDS = {'zed_corridor': 11, 'zed_outdoor': 12, 'bumblebee_desk': 21, 'realsense_desk': 31,
         'kinect_corridor': 41}
START_NS.update({'realsense_desk': 1_700_000_400_000_000_000,
                 'kinect_corridor': 1_700_000_500_000_000_000})
REALSENSE_FRAMES = 8
KINECT_FRAMES = 4
REALSENSE_FPS = 15.0
KINECT_FPS = 30.0

COMMITTED = ('zed_corridor', 'zed_outdoor', 'bumblebee_desk', 'realsense_desk',
             'kinect_corridor')
SENSOR_SCENES = ('realsense', 'kinect')
COMMITTED_LEVEL = 19
# zstd level of the committed bags (size budget); on-demand bags default to 3 (fast).

SceneFn = Callable[..., tuple[SynthCamera, Iterable[SynthFrame]]]


# --------------------------------------------------------------------------- scenes


def _synth(module: str) -> Any:
    try:
        return importlib.import_module(f'sdp_ros.data.{module}')
    except ImportError as exc:
        raise BagError(f'sdp_ros.data.{module} is not available ({exc})') from None


def make_zed_bag(out_path: str | Path, scene: str = 'corridor', n_frames: int = ZED_FRAMES,
                 seed: int | None = None, width: int = 1280, height: int = 720,
                 fps: float = ZED_FPS, start_ns: int | None = None,
                 progress: bool = True, level: int = 3) -> Path:
    """Render ``synth_zed.generate(scene, ...)`` into a ZED-style bag."""
    if scene not in ZED_SCENES:
        raise ValueError(f'ZED scene must be one of {ZED_SCENES}, got {scene!r}')
    key = f'zed_{scene}'
    seed = SEEDS[key] if seed is None else seed
    start_ns = START_NS[key] if start_ns is None else start_ns
    camera, frames = _synth('synth_zed').generate(
        scene=scene, n_frames=n_frames, seed=seed, fps=fps, width=width, height=height,
        start_ns=start_ns)
    camera = replace(camera, frame_id=ZED_FRAME_ID)
    return write_sequence(out_path, 'zed', camera, frames, n_frames=n_frames,
                          source=f'sdp_ros.data.synth_zed scene={scene} seed={seed} fps={fps}',
                          progress=progress, level=level)


def _desk_frames(sequences: Iterable[str], n_frames: int, seed: int, fps: float, width: int,
                 height: int, start_ns: int) -> tuple[SynthCamera, Iterator[SynthFrame]]:
    desk = _synth('synth_desk')
    sequences = list(sequences)
    period = int(round(1e9 / fps))
    cameras = []
    iters = []
    for i, seq in enumerate(sequences):
        cam, frames = desk.generate(sequence=seq, n_frames=n_frames, seed=seed + i, fps=fps,
                                    width=width, height=height,
                                    start_ns=start_ns + i * n_frames * period)
        cameras.append(cam)
        iters.append((seq, frames))
    camera = cameras[0]
    for cam in cameras[1:]:
        if (cam.width, cam.height, cam.fx, cam.fy, cam.cx, cam.cy) != (
                camera.width, camera.height, camera.fx, camera.fy, camera.cx, camera.cy):
            raise BagError('desk sequences disagree on the camera; cannot concatenate')

    def gen() -> Iterator[SynthFrame]:
        for seq, frames in iters:
            for frame in frames:
                frame.meta = dict(frame.meta)
                frame.meta.setdefault('sequence', seq)
                yield frame
    return camera, gen()


def make_desk_bag(out_path: str | Path, sequences: Iterable[str] = DESK_SEQUENCES,
                  n_frames: int = DESK_FRAMES, seed: int | None = None, width: int = 1024,
                  height: int = 768, fps: float = DESK_FPS, start_ns: int | None = None,
                  progress: bool = True, level: int = 3) -> Path:
    """Render the desk ``sequences`` (``n_frames`` each, concatenated) as a Bumblebee bag."""
    sequences = tuple(sequences)
    for seq in sequences:
        if seq not in DESK_SEQUENCES:
            raise ValueError(f'desk sequence must be one of {DESK_SEQUENCES}, got {seq!r}')
    seed = SEEDS['bumblebee_desk'] if seed is None else seed
    start_ns = START_NS['bumblebee_desk'] if start_ns is None else start_ns
    camera, frames = _desk_frames(sequences, n_frames, seed, fps, width, height, start_ns)
    camera = replace(camera, frame_id=BUMBLEBEE_FRAME_ID)
    return write_sequence(out_path, 'bumblebee', camera, frames,
                          n_frames=n_frames * len(sequences),
                          source=f'sdp_ros.data.synth_desk sequences={",".join(sequences)} '
                                 f'seed={seed} fps={fps}', progress=progress, level=level)


def make_realsense_bag(out_path: str | Path, n_frames: int = REALSENSE_FRAMES,
                       seed: int | None = None, width: int = 640, height: int = 480,
                       fps: float = REALSENSE_FPS, start_ns: int | None = None,
                       transport: str = 'compressed', storage: str = 'sqlite3',
                       progress: bool = True, level: int = 3,
                       frames: list[SynthFrame] | None = None) -> Path:
    """The desk ``viewpoint`` sequence as a RealSense-style bag (:data:`REALSENSE_D435` depth).

    ``frames`` (from :func:`realsense_frames`) skips rendering, e.g. to write the same frames
    with both transports.
    """
    camera, rendered = realsense_frames(n_frames, seed, width, height, fps, start_ns)
    seed = SEEDS['realsense_desk'] if seed is None else seed
    return write_sequence(out_path, 'realsense', camera, frames if frames is not None else
                          rendered, n_frames=n_frames, transport=transport, storage=storage,
                          source=f'sdp_ros.data.synth_desk sequence=viewpoint seed={seed} '
                                 f'fps={fps} sensor=REALSENSE_D435', progress=progress,
                          level=level)


def realsense_frames(n_frames: int = REALSENSE_FRAMES, seed: int | None = None,
                     width: int = 640, height: int = 480, fps: float = REALSENSE_FPS,
                     start_ns: int | None = None) -> tuple[SynthCamera, Iterator[SynthFrame]]:
    """Camera (frame ``camera_color_optical_frame``) and frames of :func:`make_realsense_bag`."""
    seed = SEEDS['realsense_desk'] if seed is None else seed
    start_ns = START_NS['realsense_desk'] if start_ns is None else start_ns
    camera, frames = _desk_frames(('viewpoint',), n_frames, seed, fps, width, height, start_ns)
    return replace(camera, frame_id=REALSENSE_FRAME_ID), frames


def make_kinect_bag(out_path: str | Path, scene: str = 'corridor', n_frames: int = KINECT_FRAMES,
                    seed: int | None = None, width: int = 640, height: int = 480,
                    fps: float = KINECT_FPS, start_ns: int | None = None,
                    transport: str = 'raw', storage: str = 'mcap', progress: bool = True,
                    level: int = 3) -> Path:
    """A ZED scene (``synth_zed``) as a Kinect-style bag (:data:`KINECT_V1` depth)."""
    if scene not in ZED_SCENES:
        raise ValueError(f'Kinect scene must be one of {ZED_SCENES}, got {scene!r}')
    seed = SEEDS['kinect_corridor'] if seed is None else seed
    start_ns = START_NS['kinect_corridor'] if start_ns is None else start_ns
    camera, frames = _synth('synth_zed').generate(
        scene=scene, n_frames=n_frames, seed=seed, fps=fps, width=width, height=height,
        start_ns=start_ns)
    camera = replace(camera, frame_id=KINECT_FRAME_ID)
    return write_sequence(out_path, 'kinect', camera, frames, n_frames=n_frames,
                          transport=transport, storage=storage,
                          source=f'sdp_ros.data.synth_zed scene={scene} seed={seed} fps={fps} '
                                 'sensor=KINECT_V1', progress=progress, level=level)


def make_real_stereo_bag(out_path: str | Path, n_frames: int = 5, fps: float = DESK_FPS,
                         start_ns: int | None = None, progress: bool = True,
                         level: int = 3) -> Path:
    """Middlebury *motorcycle* pair (skimage) + OpenCV SGBM disparity as a Bumblebee bag."""
    start_ns = START_NS['bumblebee_motorcycle'] if start_ns is None else start_ns
    res = _synth('synth_desk.motorcycle').motorcycle(n_frames=n_frames, fps=fps, start_ns=start_ns)
    camera, frames = res if isinstance(res, tuple) else (None, res)
    frames = iter(frames)
    if camera is None:  # pragma: no cover - defensive: derive a camera from the first frame
        first = next(frames)
        h, w = first.color_bgr.shape[:2]
        camera = SynthCamera(float(w), float(w), w / 2, h / 2, w, h, BUMBLEBEE_FRAME_ID)
        frames = _chain(first, frames)
    camera = replace(camera, frame_id=BUMBLEBEE_FRAME_ID)
    return write_sequence(out_path, 'bumblebee', camera, frames, n_frames=n_frames,
                          source='skimage.data.stereo_motorcycle + OpenCV SGBM',
                          progress=progress, level=level)


def _chain(first: SynthFrame, rest: Iterator[SynthFrame]) -> Iterator[SynthFrame]:
    yield first
    yield from rest


def make_committed(out_dir: str | Path, names: Iterable[str] = COMMITTED,
                   progress: bool = True) -> list[Path]:
    """(Re)generate the committed bag set into ``out_dir``."""
    out_dir = Path(out_dir)
    paths = []
    for name in names:
        if name == 'zed_corridor':
            paths.append(make_zed_bag(out_dir / name, 'corridor', progress=progress,
                                      level=COMMITTED_LEVEL))
        elif name == 'zed_outdoor':
            paths.append(make_zed_bag(out_dir / name, 'outdoor', progress=progress,
                                      level=COMMITTED_LEVEL))
        elif name == 'bumblebee_desk':
            paths.append(make_desk_bag(out_dir / name, progress=progress,
                                       level=COMMITTED_LEVEL))
        elif name == 'realsense_desk':
            paths.append(make_realsense_bag(out_dir / name, progress=progress))
        elif name == 'kinect_corridor':
            paths.append(make_kinect_bag(out_dir / name, progress=progress,
                                         level=COMMITTED_LEVEL))
        else:
            raise ValueError(f'unknown committed bag {name!r}; choose from {COMMITTED}')
    return paths


# --------------------------------------------------------------------------- CLI


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog='sdp-make-bags',
        description='Generate the deterministic synthetic rosbag2 (MCAP) bags. Without '
                    '--scene/--real-stereo: regenerate the committed set '
                    f'({", ".join(COMMITTED)}) bit-identically.')
    p.add_argument('--out', type=Path, default=None,
                   help="output directory (default: 'bags' for the committed set, else 'out')")
    p.add_argument('--only', nargs='+', choices=COMMITTED, default=None,
                   help='committed set: generate only these bags')
    p.add_argument('--scene', choices=ZED_SCENES + DESK_SEQUENCES + ('desk',) + SENSOR_SCENES,
                   default=None,
                   help="one bag of this scene: ZED 'corridor'/'outdoor', desk sequence, "
                        "'desk' (all three sequences), 'realsense' (desk viewpoint sequence, "
                        "RealSense topics) or 'kinect' (corridor, OpenNI2 topics)")
    p.add_argument('--transport', choices=TRANSPORTS, default=None,
                   help="realsense/kinect: 'raw' Image topics or 'compressed' (JPEG colour on "
                        ".../compressed, PNG depth on .../compressedDepth); default: "
                        "compressed for realsense, raw for kinect")
    p.add_argument('--storage', choices=STORAGES, default=None,
                   help='realsense/kinect: rosbag2 storage (default: sqlite3 for realsense, '
                        'mcap for kinect)')
    p.add_argument('--real-stereo', action='store_true',
                   help='Middlebury motorcycle pair + SGBM as a DisparityImage bag')
    p.add_argument('--frames', type=int, default=None, help='frames (per desk sequence)')
    p.add_argument('--width', type=int, default=None)
    p.add_argument('--height', type=int, default=None)
    p.add_argument('--fps', type=float, default=None)
    p.add_argument('--seed', type=int, default=None)
    p.add_argument('--name', default=None, help='bag directory name (single-bag modes)')
    p.add_argument('--level', type=int, default=3,
                   help='zstd level for --scene/--real-stereo bags (default 3; committed '
                        f'set: {COMMITTED_LEVEL})')
    p.add_argument('--no-progress', action='store_true')
    return p


def run(args: argparse.Namespace) -> list[Path]:
    progress = not args.no_progress
    if args.frames is not None and args.frames < 1:
        raise ValueError('--frames must be >= 1')
    if args.real_stereo:
        out = args.out or Path('out')
        return [make_real_stereo_bag(out / (args.name or 'bumblebee_motorcycle'),
                                     n_frames=args.frames or 5, fps=args.fps or DESK_FPS,
                                     progress=progress, level=args.level)]
    if args.scene is None:
        if any(v is not None for v in (args.frames, args.width, args.height, args.seed,
                                       args.fps, args.name, args.transport,
                                       args.storage)) or args.level != 3:
            raise ValueError('--frames/--width/--height/--fps/--seed/--name/--level need --scene '
                             '(the committed set has fixed parameters)')
        return make_committed(args.out or Path('bags'), args.only or COMMITTED, progress)
    out = args.out or Path('out')
    if (args.transport or args.storage) and args.scene not in SENSOR_SCENES:
        raise ValueError('--transport/--storage apply to --scene realsense/kinect only')
    if args.scene in SENSOR_SCENES:
        w, h = args.width or 640, args.height or 480
        if args.scene == 'realsense':
            n, transport = args.frames or REALSENSE_FRAMES, args.transport or 'compressed'
            storage = args.storage or 'sqlite3'
            name = args.name or f'realsense_desk_{n}f_{w}x{h}_{transport}'
            return [make_realsense_bag(out / name, n, args.seed, w, h, args.fps or REALSENSE_FPS,
                                       transport=transport, storage=storage, progress=progress,
                                       level=args.level)]
        n, transport = args.frames or KINECT_FRAMES, args.transport or 'raw'
        name = args.name or f'kinect_corridor_{n}f_{w}x{h}_{transport}'
        return [make_kinect_bag(out / name, 'corridor', n, args.seed, w, h,
                                args.fps or KINECT_FPS, transport=transport,
                                storage=args.storage or 'mcap', progress=progress,
                                level=args.level)]
    if args.scene in ZED_SCENES:
        n = args.frames or ZED_FRAMES
        w, h = args.width or 1280, args.height or 720
        name = args.name or f'zed_{args.scene}_{n}f_{w}x{h}'
        return [make_zed_bag(out / name, args.scene, n, args.seed, w, h,
                             args.fps or ZED_FPS, progress=progress, level=args.level)]
    seqs = DESK_SEQUENCES if args.scene == 'desk' else (args.scene,)
    n = args.frames or DESK_FRAMES
    w, h = args.width or 1024, args.height or 768
    name = args.name or f'bumblebee_{args.scene}_{n}f_{w}x{h}'
    return [make_desk_bag(out / name, seqs, n, args.seed, w, h, args.fps or DESK_FPS,
                          progress=progress, level=args.level)]


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        paths = run(args)
    except (BagError, ValueError, OSError) as exc:
        print(f'sdp-make-bags: error: {exc}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    for p in paths:
        size = sum(f.stat().st_size for f in p.iterdir())
        print(f'{p}  {size / 1e6:.1f} MB')
    return 0


if __name__ == '__main__':
    sys.exit(main())
