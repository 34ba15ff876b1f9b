"""``sdp-make-bags``: deterministic rosbag2 (MCAP) generator for the synthetic sequences.

Pure module (no rclpy). Renders frames with :mod:`sdp_ros.data.synth_zed` /
:mod:`sdp_ros.data.synth_desk` and writes them with :mod:`sdp_ros.data.bags` (topic layout and
ground-truth format documented there).

Committed set (``sdp-make-bags --out bags/``, bit-identical on every run: fixed seeds, fixed
stamps, no wall-clock times, deterministic zstd):

=================  =====================================================================
``zed_corridor``   ZED-style, 1280x720 @ 15 Hz, corridor with people, :data:`ZED_FRAMES`
``zed_outdoor``    ZED-style, 1280x720 @ 15 Hz, outdoor with people, :data:`ZED_FRAMES`
``bumblebee_desk`` Bumblebee-style, 1024x768 @ 10 Hz, the ``viewpoint``, ``illumination`` and
                   ``occlusion`` desk sequences concatenated (:data:`DESK_FRAMES` each;
                   ``meta['sequence']`` tags every frame)
=================  =====================================================================

Other bags on demand (default into ``out/``)::

    sdp-make-bags --scene corridor --frames 300            # out/zed_corridor_300f_1280x720
    sdp-make-bags --scene occlusion --frames 100 --width 512 --height 384
    sdp-make-bags --real-stereo --out /tmp/x               # Middlebury motorcycle + SGBM
"""
from __future__ import annotations

import argparse
from collections.abc import Callable, Iterable, Iterator
from dataclasses import replace
import importlib
from pathlib import Path
import shutil
import sys
from typing import Any

import numpy as np

from sdp_ros.data.bags import (
    BUMBLEBEE_FRAME_ID,
    BUMBLEBEE_TOPICS,
    ZED_FRAME_ID,
    ZED_TOPICS,
    BagError,
    BagWriter,
)
from sdp_ros.data.synth_common import SynthCamera, SynthFrame

ZED_FRAMES = 16
DESK_FRAMES = 8
ZED_FPS = 15.0
DESK_FPS = 10.0
DESK_SEQUENCES = ('viewpoint', 'illumination', 'occlusion')
ZED_SCENES = ('corridor', 'outdoor')
DELTA_D = 1.0 / 16
# Sub-pixel disparity step written into ``DisparityImage.delta_d`` (SGBM's 1/16 px).

# Fixed, distinct start stamps (ns since epoch) so bags never share stamps.
START_NS = {
    'zed_corridor': 1_700_000_000_000_000_000,
    'zed_outdoor': 1_700_000_100_000_000_000,
    'bumblebee_desk': 1_700_000_200_000_000_000,
    'bumblebee_motorcycle': 1_700_000_300_000_000_000,
}
SEEDS = {'zed_corridor': 11, 'zed_outdoor': 12, 'bumblebee_desk': 21}

COMMITTED = ('zed_corridor', 'zed_outdoor', 'bumblebee_desk')
COMMITTED_LEVEL = 19
# zstd level of the committed bags (size budget); on-demand bags default to 3 (fast).

SceneFn = Callable[..., tuple[SynthCamera, Iterable[SynthFrame]]]


# --------------------------------------------------------------------------- frame writers


def _valid_window(disp: np.ndarray, min_disparity: float) -> tuple[int, int, int, int]:
    valid = np.isfinite(disp) & (disp > min_disparity)
    if not valid.any():
        return 0, 0, 0, 0
    ys = np.flatnonzero(valid.any(axis=1))
    xs = np.flatnonzero(valid.any(axis=0))
    return int(xs[0]), int(ys[0]), int(xs[-1] - xs[0] + 1), int(ys[-1] - ys[0] + 1)


def write_zed_frame(bag: BagWriter, camera: SynthCamera, frame: SynthFrame) -> None:
    """Write one frame with the ZED topic layout (colour bgra8, depth 32FC1 m, GT masks)."""
    s, fid = frame.stamp_ns, camera.frame_id
    bgr = frame.color_bgr
    bgra = np.empty(bgr.shape[:2] + (4,), dtype=np.uint8)
    bgra[:, :, :3] = bgr
    bgra[:, :, 3] = 255
    bag.write_image(ZED_TOPICS['color'], bgra, 'bgra8', s, fid)
    bag.write_camera_info(ZED_TOPICS['color_info'], camera, s)
    depth = frame.depth_m
    if depth is None:
        if frame.disparity_px is None:
            raise ValueError('ZED frame needs depth_m or disparity_px')
        from sdp_ros.data.bags import disparity_to_depth
        depth = disparity_to_depth(frame.disparity_px, camera.fx, camera.baseline_m)
    bag.write_image(ZED_TOPICS['depth'], np.asarray(depth, dtype=np.float32), '32FC1', s, fid)
    bag.write_camera_info(ZED_TOPICS['depth_info'], camera, s)
    _write_truth(bag, camera, frame)


def write_bumblebee_frame(bag: BagWriter, camera: SynthCamera, frame: SynthFrame,
                          min_disparity: float = 0.0) -> None:
    """Write one frame with the Bumblebee layout (rgb8 + DisparityImage 32FC1 + GT masks)."""
    s, fid = frame.stamp_ns, camera.frame_id
    rgb = np.ascontiguousarray(frame.color_bgr[:, :, ::-1])
    bag.write_image(BUMBLEBEE_TOPICS['color'], rgb, 'rgb8', s, fid)
    bag.write_camera_info(BUMBLEBEE_TOPICS['color_info'], camera, s)
    disp = frame.disparity_px
    if disp is None:
        if frame.depth_m is None:
            raise ValueError('Bumblebee frame needs disparity_px or depth_m')
        z = np.asarray(frame.depth_m, dtype=np.float32)
        with np.errstate(divide='ignore', invalid='ignore'):
            disp = np.where(np.isfinite(z) & (z > 0), camera.fx * camera.baseline_m / z, 0.0)
    disp = np.asarray(disp, dtype=np.float32)
    disp = np.where(np.isfinite(disp) & (disp > min_disparity), disp, np.float32(0.0))
    disp = disp.astype(np.float32)
    bag.write_disparity(BUMBLEBEE_TOPICS['disparity'], disp, camera, s,
                        min_disparity=min_disparity, delta_d=DELTA_D,
                        valid_window=_valid_window(disp, min_disparity))
    _write_truth(bag, camera, frame)


def _write_truth(bag: BagWriter, camera: SynthCamera, frame: SynthFrame) -> None:
    s, fid = frame.stamp_ns, camera.frame_id
    if frame.instance_mask is not None:
        bag.write_image(ZED_TOPICS['instance_mask'],
                        np.asarray(frame.instance_mask, dtype=np.uint16), 'mono16', s, fid)
    if frame.salient_mask is not None:
        sal = np.where(np.asarray(frame.salient_mask, dtype=bool), 255, 0).astype(np.uint8)
        bag.write_image(BUMBLEBEE_TOPICS['salient_mask'], sal, 'mono8', s, fid)
    bag.add_frame_truth(s, frame.objects, frame.meta)


def write_sequence(
    out_path: str | Path, style: str, camera: SynthCamera, frames: Iterable[SynthFrame], *,
    name: str | None = None, source: str = '', n_frames: int | None = None,
    compression: str = 'zstd', level: int = 3, progress: bool = True,
) -> Path:
    """Write ``frames`` as a ``style`` (``'zed'`` | ``'bumblebee'``) bag at ``out_path``.

    Writes into ``<out_path>.partial`` and renames on success, replacing an existing bag
    (a directory with ``metadata.yaml``) at ``out_path``; refuses to replace anything else.
    """
    out_path = Path(out_path)
    if style not in ('zed', 'bumblebee'):
        raise ValueError(f"style must be 'zed' or 'bumblebee', got {style!r}")
    if out_path.exists() and not (out_path / 'metadata.yaml').is_file():
        raise BagError(f'{out_path} exists and is not a bag; not replacing it')
    tmp = out_path.with_name(out_path.name + '.partial')
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.parent.mkdir(parents=True, exist_ok=True)
    topics = dict(ZED_TOPICS if style == 'zed' else BUMBLEBEE_TOPICS)
    write = write_zed_frame if style == 'zed' else write_bumblebee_frame
    # The temporary directory name must not leak into the bag: rosbags names the storage
    # file after the directory, so write into tmp/<name> and move that.
    inner = tmp / out_path.name
    tmp.mkdir()
    has_salient = False
    with BagWriter(inner, compression=compression, level=level) as bag:
        bag.set_ground_truth(name=name or out_path.name, style=style, camera=camera,
                             topics=topics, source=source)
        for frame in _progress(frames, n_frames, out_path.name, progress):
            write(bag, camera, frame)
            has_salient = has_salient or frame.salient_mask is not None
    if not has_salient:
        topics.pop('salient_mask', None)
        _rewrite_gt_topics(inner, topics)
    if out_path.exists():
        shutil.rmtree(out_path)
    inner.rename(out_path)
    tmp.rmdir()
    return out_path


def _rewrite_gt_topics(bag_path: Path, topics: dict[str, str]) -> None:
    import json

    from sdp_ros.data.bags import GT_FILENAME
    p = bag_path / GT_FILENAME
    d = json.loads(p.read_text(encoding='utf-8'))
    d['topics'] = topics
    p.write_text(json.dumps(d, sort_keys=True, indent=1, allow_nan=False) + '\n',
                 encoding='utf-8')


def _progress(frames: Iterable[SynthFrame], total: int | None, desc: str,
              enabled: bool) -> Iterator[SynthFrame]:
    if not enabled:
        yield from frames
        return
    try:
        from tqdm import tqdm
    except ImportError:  # pragma: no cover
        yield from frames
        return
    yield from tqdm(frames, total=total, desc=desc, unit='frame', disable=None)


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
        camera = SynthCamera(w, h, float(w), float(w), w / 2, h / 2, BUMBLEBEE_FRAME_ID)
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
    p.add_argument('--scene', choices=ZED_SCENES + DESK_SEQUENCES + ('desk',), default=None,
                   help="one bag of this scene: ZED 'corridor'/'outdoor', desk sequence, or "
                        "'desk' (all three sequences)")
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
                                       args.fps, args.name)) or args.level != 3:
            raise ValueError('--frames/--width/--height/--fps/--seed/--name/--level need --scene '
                             '(the committed set has fixed parameters)')
        return make_committed(args.out or Path('bags'), args.only or COMMITTED, progress)
    out = args.out or Path('out')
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
