"""``sdp-make-bags``: deterministic rosbag2 (MCAP) generator for the synthetic sequences.

Pure module (no rclpy). Renders frames with :mod:`sdp_ros.data.synth_zed` /
:mod:`sdp_ros.data.synth_desk` and writes them with :mod:`sdp_ros.data.bags` (topic layout and
ground-truth format documented there).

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

The RealSense- and Kinect-style depth is the scene's depth through :class:`DepthSensorModel`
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
from dataclasses import dataclass, replace
import importlib
from pathlib import Path
import shutil
import sys
from typing import Any

import numpy as np

from sdp_ros.data.bag_layouts import (
    BUMBLEBEE_FRAME_ID,
    BUMBLEBEE_TOPICS,
    KINECT_FRAME_ID,
    REALSENSE_FRAME_ID,
    STYLE_TOPICS,
    ZED_FRAME_ID,
    ZED_TOPICS,
    compressed_topics,
)
from sdp_ros.data.bag_messages import BagError
from sdp_ros.data.bag_writer import BagWriter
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
SEEDS = {'zed_corridor': 11, 'zed_outdoor': 12, 'bumblebee_desk': 21, 'realsense_desk': 31,
         'kinect_corridor': 41}
START_NS.update({'realsense_desk': 1_700_000_400_000_000_000,
                 'kinect_corridor': 1_700_000_500_000_000_000})
REALSENSE_FRAMES = 8
KINECT_FRAMES = 4
REALSENSE_FPS = 15.0
KINECT_FPS = 30.0
TRANSPORTS = ('raw', 'compressed')
STORAGES = ('mcap', 'sqlite3')
JPEG_QUALITY = 90
# JPEG quality of generated compressed colour (image_transport's default is 95; 90 keeps the
# committed bags small, mean absolute error on the desk frames about 1.5 grey levels).

COMMITTED = ('zed_corridor', 'zed_outdoor', 'bumblebee_desk', 'realsense_desk',
             'kinect_corridor')
SENSOR_SCENES = ('realsense', 'kinect')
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
    bag.write_camera_info(ZED_TOPICS['color_info'], camera.intrinsics, s)
    depth = frame.depth_m
    if depth is None:
        if frame.disparity_px is None:
            raise ValueError('ZED frame needs depth_m or disparity_px')
        from sdp_ros.algorithms.camera import disparity_to_depth
        depth = disparity_to_depth(frame.disparity_px, camera.fx, camera.baseline_m)
    bag.write_image(ZED_TOPICS['depth'], np.asarray(depth, dtype=np.float32), '32FC1', s, fid)
    bag.write_camera_info(ZED_TOPICS['depth_info'], camera.intrinsics, s)
    _write_truth(bag, camera, frame)


def write_bumblebee_frame(bag: BagWriter, camera: SynthCamera, frame: SynthFrame,
                          min_disparity: float = 0.0) -> None:
    """Write one frame with the Bumblebee layout (rgb8 + DisparityImage 32FC1 + GT masks)."""
    s, fid = frame.stamp_ns, camera.frame_id
    rgb = np.ascontiguousarray(frame.color_bgr[:, :, ::-1])
    bag.write_image(BUMBLEBEE_TOPICS['color'], rgb, 'rgb8', s, fid)
    bag.write_camera_info(BUMBLEBEE_TOPICS['color_info'], camera.intrinsics, s)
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
    bag.write_disparity(BUMBLEBEE_TOPICS['disparity'], disp, camera.intrinsics,
                        camera.baseline_m, s, min_disparity=min_disparity, delta_d=DELTA_D,
                        valid_window=_valid_window(disp, min_disparity))
    _write_truth(bag, camera, frame)


@dataclass(frozen=True)
class DepthSensorModel:
    """Depth of an active RGB-D camera registered to its colour image, as 16UC1 millimetres.

    The sensor triangulates ``d = fb / z`` (pixels) and reports it in steps of
    ``disparity_step_px``, so the depth step grows as ``z^2 * step / fb``; outside
    ``[min_range_m, max_range_m]`` (and where the scene has no depth) it reports 0.

    Attributes
    ----------
    min_range_m, max_range_m : float
        Working range, metres.
    fb_px_m : float
        Focal length (pixels) times baseline (metres) of the depth measurement.
    disparity_step_px : float
        Disparity quantisation step, pixels.
    """

    min_range_m: float
    max_range_m: float
    fb_px_m: float
    disparity_step_px: float

    def __post_init__(self) -> None:
        if not 0 < self.min_range_m < self.max_range_m:
            raise ValueError('need 0 < min_range_m < max_range_m')
        if not (self.fb_px_m > 0 and self.disparity_step_px > 0):
            raise ValueError('fb_px_m and disparity_step_px must be > 0')

    def to_mm(self, depth_m: np.ndarray) -> np.ndarray:
        """``(H, W)`` metres (NaN invalid) -> ``(H, W) uint16`` millimetres, 0 invalid."""
        z = np.asarray(depth_m, dtype=np.float64)
        with np.errstate(invalid='ignore', divide='ignore'):
            valid = np.isfinite(z) & (z >= self.min_range_m) & (z <= self.max_range_m)
            d = np.where(valid, self.fb_px_m / np.where(valid, z, 1.0), 0.0)
            d = np.round(d / self.disparity_step_px) * self.disparity_step_px
            zq = np.where(valid & (d > 0), self.fb_px_m / np.where(d > 0, d, 1.0), 0.0)
        return np.clip(np.round(zq * 1000.0), 0, 65535).astype(np.uint16)


#: Intel RealSense D435 depth aligned to colour: ~0.28-10 m, 50 mm baseline, colour
#: f = 615 px at 640x480, 1/32 px sub-pixel disparity.
REALSENSE_D435 = DepthSensorModel(0.28, 10.0, 615.0 * 0.050, 1.0 / 32)
#: Kinect v1 (PrimeSense) registered depth: 0.5-4.5 m, 75 mm baseline, f = 580 px, disparity
#: in 1/8 px steps.
KINECT_V1 = DepthSensorModel(0.5, 4.5, 580.0 * 0.075, 1.0 / 8)


def write_rgbd16_frame(bag: BagWriter, camera: SynthCamera, frame: SynthFrame, style: str,
                       sensor: DepthSensorModel, transport: str = 'raw',
                       jpeg_quality: int = JPEG_QUALITY) -> None:
    """Write one frame with a RealSense / Kinect layout (rgb8 colour, 16UC1 mm depth, GT).

    ``transport='compressed'``: colour on ``<colour>/compressed`` (JPEG of ``rgb8``, as
    compressed_image_transport writes it) and depth on ``<depth>/compressedDepth`` (PNG).
    Depth comes from ``frame.depth_m`` or, for stereo scenes, from ``frame.disparity_px``
    (with its holes), through ``sensor``.
    """
    layout = STYLE_TOPICS[style]
    s, fid = frame.stamp_ns, camera.frame_id
    if frame.disparity_px is not None:
        from sdp_ros.algorithms.camera import disparity_to_depth
        depth = disparity_to_depth(frame.disparity_px, camera.fx, camera.baseline_m)
    elif frame.depth_m is not None:
        depth = frame.depth_m
    else:
        raise ValueError(f'{style} frame needs depth_m or disparity_px')
    mm = sensor.to_mm(depth)
    if transport == 'raw':
        rgb = np.ascontiguousarray(frame.color_bgr[:, :, ::-1])
        bag.write_image(layout['color'], rgb, 'rgb8', s, fid)
    else:
        bag.write_compressed_image(compressed_topics(layout)['color'], frame.color_bgr, s, fid,
                                   'jpeg', source_encoding='rgb8', jpeg_quality=jpeg_quality)
    bag.write_camera_info(layout['color_info'], camera.intrinsics, s)
    if transport == 'raw':
        bag.write_image(layout['depth'], mm, '16UC1', s, fid)
    else:
        bag.write_compressed_depth(compressed_topics(layout)['depth'], mm, '16UC1', s, fid)
    bag.write_camera_info(layout['depth_info'], camera.intrinsics, s)
    _write_truth(bag, camera, frame, compressed=transport != 'raw')


def _write_truth(bag: BagWriter, camera: SynthCamera, frame: SynthFrame,
                 compressed: bool = False) -> None:
    """Ground-truth masks (raw Image, or lossless PNG ``<topic>/compressed``) + the sidecar."""
    s, fid = frame.stamp_ns, camera.frame_id
    masks: list[tuple[str, np.ndarray, str]] = []
    if frame.instance_mask is not None:
        masks.append((ZED_TOPICS['instance_mask'],
                      np.asarray(frame.instance_mask, dtype=np.uint16), 'mono16'))
    if frame.salient_mask is not None:
        sal = np.where(np.asarray(frame.salient_mask, dtype=bool), 255, 0).astype(np.uint8)
        masks.append((BUMBLEBEE_TOPICS['salient_mask'], sal, 'mono8'))
    for topic, arr, enc in masks:
        if compressed:
            bag.write_compressed_mono(f'{topic}/compressed', arr, enc, s, fid)
        else:
            bag.write_image(topic, arr, enc, s, fid)
    bag.add_frame_truth(s, frame.objects, frame.meta)


SENSORS = {'realsense': REALSENSE_D435, 'kinect': KINECT_V1}


def write_sequence(
    out_path: str | Path, style: str, camera: SynthCamera, frames: Iterable[SynthFrame], *,
    name: str | None = None, source: str = '', n_frames: int | None = None,
    compression: str = 'zstd', level: int = 3, progress: bool = True,
    transport: str = 'raw', storage: str = 'mcap',
) -> Path:
    """Write ``frames`` as a ``style`` bag (``'zed'``, ``'bumblebee'``, ``'realsense'``,
    ``'kinect'``) at ``out_path``.

    ``transport='compressed'`` (RealSense / Kinect styles) records colour and depth with the
    compressed transports; ``storage='sqlite3'`` writes a ``.db3`` bag (uncompressed storage).
    Writes into ``<out_path>.partial`` and renames on success, replacing an existing bag
    (a directory with ``metadata.yaml``) at ``out_path``; refuses to replace anything else.
    """
    out_path = Path(out_path)
    if style not in STYLE_TOPICS:
        raise ValueError(f'style must be one of {sorted(STYLE_TOPICS)}, got {style!r}')
    if transport not in TRANSPORTS or storage not in STORAGES:
        raise ValueError(f'transport must be one of {TRANSPORTS}, storage one of {STORAGES}')
    if transport != 'raw' and style not in SENSORS:
        raise ValueError(f'compressed transports are written for {sorted(SENSORS)} bags only')
    if out_path.exists() and not (out_path / 'metadata.yaml').is_file():
        raise BagError(f'{out_path} exists and is not a bag; not replacing it')
    tmp = out_path.with_name(out_path.name + '.partial')
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.parent.mkdir(parents=True, exist_ok=True)
    topics = dict(STYLE_TOPICS[style])
    if style == 'zed':
        topics.pop('salient_mask', None)
    if transport == 'compressed':
        topics = compressed_topics(topics)
    write: Callable[[BagWriter, SynthCamera, SynthFrame], None]
    if style in SENSORS:
        sensor = SENSORS[style]

        def write(bag: BagWriter, camera: SynthCamera, frame: SynthFrame) -> None:
            write_rgbd16_frame(bag, camera, frame, style, sensor, transport)
    else:
        write = write_zed_frame if style == 'zed' else write_bumblebee_frame
    # The temporary directory name must not leak into the bag: rosbags names the storage
    # file after the directory, so write into tmp/<name> and move that.
    inner = tmp / out_path.name
    tmp.mkdir()
    has_salient = False
    if storage == 'sqlite3':
        compression = 'none'
    with BagWriter(inner, compression=compression, level=level, storage=storage) as bag:
        bag.set_ground_truth(name=name or out_path.name, style=style,
                             camera=camera.intrinsics, baseline_m=camera.baseline_m,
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

    from sdp_ros.data.ground_truth import GT_FILENAME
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
