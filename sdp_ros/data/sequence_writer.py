"""Writing synthetic sequences as sdp_ros bags, one camera style's topic layout each.

:func:`write_sequence` turns rendered :class:`~sdp_ros.data.synth_common.SynthFrame` objects
into a bag the way each camera's ROS 2 driver would have recorded them: ZED-style bgra8 colour
and 32FC1 depth, Bumblebee-style rgb8 colour and ``stereo_msgs/DisparityImage``, RealSense- and
Kinect-style rgb8 colour and 16UC1 millimetre depth through a
:class:`~sdp_ros.data.depth_sensors.DepthSensorModel`, raw or on the compressed transports, plus
the ground-truth masks and sidecar. The bag is written under a temporary name and renamed on
success, so an interrupted run never leaves a half-written bag under the real name.
Pure module (no rclpy).
"""
from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
import shutil

import numpy as np

from sdp_ros.data.bag_layouts import BUMBLEBEE_TOPICS, STYLE_TOPICS, ZED_TOPICS, compressed_topics
from sdp_ros.data.bag_messages import BagError
from sdp_ros.data.bag_writer import BagWriter
from sdp_ros.data.depth_sensors import KINECT_V1, REALSENSE_D435, DepthSensorModel
from sdp_ros.data.ground_truth import rewrite_topics
from sdp_ros.data.synth_common import SynthCamera, SynthFrame

__all__ = ['DELTA_D', 'JPEG_QUALITY', 'SENSORS', 'STORAGES', 'TRANSPORTS',
           'write_bumblebee_frame', 'write_rgbd16_frame', 'write_sequence', 'write_zed_frame']

DELTA_D = 1.0 / 16
# Sub-pixel disparity step written into ``DisparityImage.delta_d`` (SGBM's 1/16 px).
TRANSPORTS = ('raw', 'compressed')
STORAGES = ('mcap', 'sqlite3')
JPEG_QUALITY = 90
# JPEG quality of generated compressed colour (image_transport's default is 95; 90 keeps the
# committed bags small, mean absolute error on the desk frames about 1.5 grey levels).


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
    depth = _zed_depth_m(camera, frame)
    bag.write_image(ZED_TOPICS['depth'], np.asarray(depth, dtype=np.float32), '32FC1', s, fid)
    bag.write_camera_info(ZED_TOPICS['depth_info'], camera.intrinsics, s)
    _write_truth(bag, camera, frame)


def _zed_depth_m(camera: SynthCamera, frame: SynthFrame) -> np.ndarray:
    """The frame's depth, else the depth of its disparity (``Z = f T / d``)."""
    if frame.depth_m is not None:
        return frame.depth_m
    if frame.disparity_px is None:
        raise ValueError('ZED frame needs depth_m or disparity_px')
    from sdp_ros.algorithms.camera import disparity_to_depth
    return disparity_to_depth(frame.disparity_px, camera.fx, camera.baseline_m)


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
        rewrite_topics(inner, topics)
    if out_path.exists():
        shutil.rmtree(out_path)
    inner.rename(out_path)
    tmp.rmdir()
    return out_path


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
