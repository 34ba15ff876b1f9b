"""Bags laid out as the camera drivers record them, written with plain ``rosbags`` calls.

Not the project's bag writer: a bag a user records with ``ros2 bag record`` on a realsense2_camera
or zed_wrapper (either generation) has colour + camera_info, aligned/registered depth +
camera_info, ``/tf_static`` (transient-local), an IMU at 200 Hz, and the driver's QoS in the
metadata. :func:`write_driver_bag` writes one from the toy scene of
:mod:`sdp_ros.data.synth_tiny`; ``depth_every=2`` / ``jitter_ms`` give a ZED with depth on every
second frame and jittered depth stamps.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from sdp_ros.data.synth_tiny import tiny_scene

#: Camera -> (colour, colour info, depth, depth info, imu, colour encoding, depth encoding).
DRIVER_TOPICS: dict[str, tuple[str, str, str, str, str, str, str]] = {
    'realsense': ('/camera/camera/color/image_raw', '/camera/camera/color/camera_info',
                  '/camera/camera/aligned_depth_to_color/image_raw',
                  '/camera/camera/aligned_depth_to_color/camera_info', '/camera/camera/imu',
                  'rgb8', '16UC1'),
    'zed': ('/zed/zed_node/rgb/color/rect/image', '/zed/zed_node/rgb/color/rect/camera_info',
            '/zed/zed_node/depth/depth_registered', '/zed/zed_node/depth/camera_info',
            '/zed/zed_node/imu/data', 'bgra8', '32FC1'),
    'zed_legacy': ('/zed/zed_node/rgb/image_rect_color', '/zed/zed_node/rgb/camera_info',
                   '/zed/zed_node/depth/depth_registered', '/zed/zed_node/depth/camera_info',
                   '/zed/zed_node/imu/data', 'bgra8', '32FC1'),
}
IMU_HZ = 200.0


def _qos(reliable: bool, transient: bool, depth: int) -> Any:
    from rosbags import interfaces as ri
    zero = ri.QosTime(0, 0)
    return ri.Qos(ri.QosHistory.KEEP_LAST, depth,
                  ri.QosReliability.RELIABLE if reliable else ri.QosReliability.BEST_EFFORT,
                  ri.QosDurability.TRANSIENT_LOCAL if transient else ri.QosDurability.VOLATILE,
                  zero, zero, ri.QosLiveliness.AUTOMATIC, zero, False)


def write_driver_bag(path: Path, camera: str = 'realsense', n_frames: int = 10,
                     fps: float = 15.0, depth_every: int = 1, jitter_ms: float = 0.0,
                     width: int = 64, height: int = 48, seed: int = 0,
                     start_ns: int = 1_700_000_000_000_000_000) -> Path:
    """Write a driver-layout MCAP bag at ``path`` (a directory); returns ``path``.

    Colour frame k is stamped ``start_ns + k / fps``; depth is recorded for every
    ``depth_every``-th frame, stamped up to ``jitter_ms`` off the colour stamp (uniform,
    seeded). Each depth has its camera_info; ``/tf_static`` is written once (transient-local)
    and the IMU at 200 Hz over the whole span.
    """
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    t = store.types
    color_t, cinfo_t, depth_t, dinfo_t, imu_t, cenc, denc = DRIVER_TOPICS[camera]
    frame_id = 'camera_color_optical_frame' if camera == 'realsense' else \
        'zed_left_camera_frame_optical'
    rng = np.random.default_rng(seed)
    cam, frames = tiny_scene(n_frames, seed, width, height, fps, start_ns, 'zed', frame_id)
    sensor = _qos(False, False, 10)  # the drivers publish images best-effort
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as bag:
        conns = {
            topic: bag.add_connection(topic, msgtype, typestore=store,
                                      offered_qos_profiles=[qos])
            for topic, msgtype, qos in (
                (color_t, 'sensor_msgs/msg/Image', sensor),
                (cinfo_t, 'sensor_msgs/msg/CameraInfo', _qos(True, False, 10)),
                (depth_t, 'sensor_msgs/msg/Image', sensor),
                (dinfo_t, 'sensor_msgs/msg/CameraInfo', _qos(True, False, 10)),
                ('/tf_static', 'tf2_msgs/msg/TFMessage', _qos(True, True, 1)),
                (imu_t, 'sensor_msgs/msg/Imu', sensor))}

        def stamp(ns: int) -> Any:
            return t['builtin_interfaces/msg/Time'](sec=ns // 10**9, nanosec=ns % 10**9)

        def header(ns: int) -> Any:
            return t['std_msgs/msg/Header'](stamp=stamp(ns), frame_id=frame_id)

        def write(topic: str, ns: int, msg: Any) -> None:
            bag.write(conns[topic], ns, store.serialize_cdr(msg, conns[topic].msgtype))

        def info(ns: int) -> Any:
            k = np.array([cam.fx, 0, cam.cx, 0, cam.fy, cam.cy, 0, 0, 1], np.float64)
            p = np.array([cam.fx, 0, cam.cx, 0, 0, cam.fy, cam.cy, 0, 0, 0, 1, 0], np.float64)
            roi = t['sensor_msgs/msg/RegionOfInterest'](x_offset=0, y_offset=0, height=0,
                                                        width=0, do_rectify=False)
            return t['sensor_msgs/msg/CameraInfo'](
                header=header(ns), height=height, width=width, distortion_model='plumb_bob',
                d=np.zeros(5), k=k, r=np.eye(3).ravel(), p=p, binning_x=0, binning_y=0, roi=roi)

        def image(ns: int, arr: np.ndarray, enc: str) -> Any:
            arr = np.ascontiguousarray(arr)
            step = arr.strides[0]
            return t['sensor_msgs/msg/Image'](
                header=header(ns), height=arr.shape[0], width=arr.shape[1], encoding=enc,
                is_bigendian=0, step=step, data=arr.view(np.uint8).ravel())

        tf = t['geometry_msgs/msg/TransformStamped'](
            header=t['std_msgs/msg/Header'](stamp=stamp(start_ns), frame_id='camera_link'),
            child_frame_id=frame_id,
            transform=t['geometry_msgs/msg/Transform'](
                translation=t['geometry_msgs/msg/Vector3'](x=0.0, y=0.015, z=0.0),
                rotation=t['geometry_msgs/msg/Quaternion'](x=-0.5, y=0.5, z=-0.5, w=0.5)))
        write('/tf_static', start_ns, t['tf2_msgs/msg/TFMessage'](transforms=[tf]))
        events: list[tuple[int, int, str, Any]] = []  # (log time, order, topic, msg)
        last = start_ns
        for k, fr in enumerate(frames):
            s = fr.stamp_ns
            last = s
            bgr = fr.color_bgr
            color = bgr[:, :, ::-1] if cenc == 'rgb8' else np.dstack(
                [bgr, np.full(bgr.shape[:2], 255, np.uint8)])
            events.append((s, 1, color_t, image(s, color, cenc)))
            events.append((s, 0, cinfo_t, info(s)))
            if k % depth_every == 0:
                ds = s + int(round(rng.uniform(-jitter_ms, jitter_ms) * 1e6)) if jitter_ms \
                    else s
                depth = fr.depth_m.astype(np.float32)
                if denc == '16UC1':
                    depth = np.where(np.isfinite(depth), depth * 1000.0, 0).astype(np.uint16)
                events.append((max(ds, s), 3, depth_t, image(ds, depth, denc)))
                events.append((max(ds, s), 2, dinfo_t, info(ds)))
        zero3 = t['geometry_msgs/msg/Vector3'](x=0.0, y=0.0, z=0.0)
        ident = t['geometry_msgs/msg/Quaternion'](x=0.0, y=0.0, z=0.0, w=1.0)
        cov = np.zeros(9)
        for i in range(int((last - start_ns) / 1e9 * IMU_HZ) + 1):
            s = start_ns + int(round(i * 1e9 / IMU_HZ))
            events.append((s, 4, imu_t, t['sensor_msgs/msg/Imu'](
                header=header(s), orientation=ident, orientation_covariance=cov,
                angular_velocity=zero3, angular_velocity_covariance=cov,
                linear_acceleration=t['geometry_msgs/msg/Vector3'](x=0.0, y=9.81, z=0.0),
                linear_acceleration_covariance=cov)))
        for log_ns, _order, topic, msg in sorted(events, key=lambda e: (e[0], e[1])):
            write(topic, log_ns, msg)
    return path
