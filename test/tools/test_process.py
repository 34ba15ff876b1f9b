"""sdp-process (sdp_ros.tools.process): input planning, every frame processed, MCAP output that
rosbags and the mcap library decode; each RGB-D node gives the same results on a compressed
sqlite3 RealSense-style bag as on its raw MCAP twin, within the codec's loss."""
from __future__ import annotations

from collections import defaultdict
from pathlib import Path
import subprocess
import sys

import numpy as np
import pytest

from sdp_ros.data import bag_gen, bag_layouts, bag_messages, bag_writer, bags
from sdp_ros.data.depth_sensors import KINECT_V1
from sdp_ros.data.sequence_writer import write_sequence
from sdp_ros.data.synth_tiny import tiny_scene
from sdp_ros.messages import detections, image_io
from sdp_ros.tools.process import process_bag
from sdp_ros.tools.process_inputs import Inputs, header_stamp, plan_inputs
from sdp_ros.tools.ros_env import BAGS_DIR, REPO_ROOT

pytest.importorskip('rclpy')

IMG, COMP = 'sensor_msgs/msg/Image', bag_messages.COMPRESSED
INFO, DISP = 'sensor_msgs/msg/CameraInfo', 'stereo_msgs/msg/DisparityImage'


# ------------------------------------------------------------------ input planning


def test_plan_inputs_for_every_layout_and_transport() -> None:
    for style, layout in bag_layouts.STYLE_TOPICS.items():
        for compressed in (False, True):
            if compressed and style in ('zed', 'bumblebee'):
                continue
            lay = bag_layouts.compressed_topics(layout) if compressed else layout
            types = {lay['color']: COMP if compressed else IMG, lay['color_info']: INFO}
            if 'disparity' in lay:
                types[lay['disparity']] = DISP
            else:
                types[lay['depth']] = COMP if compressed else IMG
            for plan in (plan_inputs(types), plan_inputs(types, camera=style)):
                assert plan.color == lay['color'] and plan.info == lay['color_info']
                assert plan.color_transport == ('compressed' if compressed else 'raw')
                if style == 'bumblebee':
                    assert plan.depth_kind == 'disparity' and plan.depth == lay['disparity']
                else:
                    assert plan.depth_transport == ('compressedDepth' if compressed else 'raw')
            args = plan_inputs(types).ros_args('sdp_node')
            assert f'color/image:={layout["color"]}' in args  # the base topic, not /compressed
            if compressed:
                assert 'color_transport:=compressed' in args
                assert 'depth_transport:=compressedDepth' in args


def test_plan_inputs_prefers_raw_topics_when_both_are_recorded() -> None:
    lay = bag_layouts.REALSENSE_TOPICS
    types = {lay['color']: IMG, lay['color'] + '/compressed': COMP, lay['depth']: IMG,
             lay['depth'] + '/compressedDepth': COMP, lay['color_info']: INFO}
    for plan in (plan_inputs(types), plan_inputs(types, camera='realsense')):
        assert (plan.color, plan.depth) == (lay['color'], lay['depth'])
        assert plan.color_transport == plan.depth_transport == 'raw'


def test_plan_inputs_explicit_topics_and_errors() -> None:
    types = {'/my/rgb/image': IMG, '/my/rgb/camera_info': INFO, '/my/depth/image': IMG,
             '/my/depth/image/compressedDepth': COMP}
    plan = plan_inputs(types, color_topic='/my/rgb/image',
                       depth_topic='/my/depth/image/compressedDepth')
    assert plan.info == '/my/rgb/camera_info'  # next to the colour topic
    assert plan.depth_transport == 'compressedDepth'
    assert '-r' in plan.ros_args('saliency_node')
    assert plan.ros_args('people_detector') == ['-r', 'image:=/my/rgb/image']
    with pytest.raises(bag_messages.BagError, match='no known colour topic'):
        plan_inputs(types)
    with pytest.raises(bag_messages.BagError, match='not in the bag'):
        plan_inputs(types, color_topic='/nope')
    with pytest.raises(bag_messages.BagError, match='not Image'):
        plan_inputs(types, color_topic='/my/rgb/camera_info')
    with pytest.raises(bag_messages.BagError, match='no zed colour topic'):
        plan_inputs(types, camera='zed')
    with pytest.raises(bag_messages.BagError, match='needs depth'):
        Inputs('/c').ros_args('sdp_node')
    assert Inputs('/c/compressed', color_transport='compressed').ros_args('people_detector') \
        == ['-r', 'image:=/c', '-p', 'color_transport:=compressed']


def test_header_stamp_from_cdr() -> None:
    msg = bag_messages.image_msg(np.zeros((2, 3), np.uint8), 'mono8', 1_234_000_000_567, 'f')
    data = bytes(bag_messages.TYPESTORE.serialize_cdr(msg, IMG))
    assert header_stamp(data) == 1_234_000_000_567
    assert header_stamp(b'\0\1') is None


# ------------------------------------------------------------------ output checks


def read_both(path: Path) -> dict[str, list[tuple[int, object]]]:
    """Decode ``path`` with the mcap library's ROS 2 decoder and with rosbags; they must agree.

    Returns topic -> [(log_time, mcap-decoded message)].
    """
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    by_mcap: dict[str, list[tuple[int, object]]] = defaultdict(list)
    with path.open('rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == 'ros2'
        for schema, channel, message, ros_msg in reader.iter_decoded_messages():
            assert schema.encoding == 'ros2msg' and channel.message_encoding == 'cdr'
            assert 'offered_qos_profiles' in channel.metadata
            by_mcap[channel.topic].append((message.log_time, ros_msg))
    store = get_typestore(Stores.EMPTY)
    by_rosbags: dict[str, list[tuple[int, object]]] = defaultdict(list)
    with Reader(path) as r:
        for c in r.connections:
            store.register(get_types_from_msg(c.msgdef.data, c.msgtype))
        for c, t, data in r.messages():
            by_rosbags[c.topic].append((t, store.deserialize_cdr(data, c.msgtype)))
    assert sorted(by_mcap) == sorted(by_rosbags) and by_mcap
    for topic in by_mcap:
        a, b = by_mcap[topic], sorted(by_rosbags[topic], key=lambda x: x[0])
        assert len(a) == len(b), topic
        assert sorted(t for t, _ in a) == [t for t, _ in b], topic
        for (_, ma), (_, mb) in zip(sorted(a, key=lambda x: x[0]), b, strict=True):
            if hasattr(ma, 'header'):
                assert ma.header.stamp.sec == mb.header.stamp.sec
                assert ma.header.stamp.nanosec == mb.header.stamp.nanosec
            if hasattr(ma, 'data'):
                assert bytes(ma.data) == bytes(mb.data)
    return dict(by_mcap)


def _stamp(msg: object) -> int:
    return int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)


def _color_stamps(bag: Path, topic: str) -> list[int]:
    return [header_stamp(d) for _, _, _, d in bags.read_messages(bag, [topic])]


@pytest.mark.ros
@pytest.mark.timeout(180)
@pytest.mark.parametrize('bag_name, node, every_frame_topic', [
    ('realsense_desk', 'sdp_node', '/sdp_node/rois'),
    ('kinect_corridor', 'people_detector', '/people_detector/detections'),
])
def test_cli_processes_every_frame_of_a_bundled_bag(ros_env, tmp_path: Path, bag_dir,
                                                    bag_name: str, node: str,
                                                    every_frame_topic: str) -> None:
    bag = BAGS_DIR / bag_name
    if not (bag / 'metadata.yaml').is_file():
        pytest.skip(f'bags/{bag_name} not generated (sdp-make-bags --out bags)')
    out = tmp_path / 'out.mcap'
    proc = subprocess.run(
        [sys.executable, '-m', 'sdp_ros.tools.process', '--bag', str(bag), '--node', node,
         '--out', str(out), '--no-progress', '--summary-json', str(tmp_path / 's.json')],
        capture_output=True, text=True, timeout=170, cwd=REPO_ROOT)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    _, layout = bag_layouts.detect_layout(bags.bag_info(bag).topics)
    stamps = _color_stamps(bag, layout['color'])
    assert f"frames fed {len(stamps)}, with every node's outputs {len(stamps)}" in proc.stdout, \
        proc.stdout
    decoded = read_both(out)
    per_frame = decoded[every_frame_topic]
    assert sorted(_stamp(m) for _, m in per_frame) == stamps  # one per frame, input stamps
    for topic, msgs in decoded.items():
        for log_time, m in msgs:
            if hasattr(m, 'header'):
                assert log_time == _stamp(m) and log_time in stamps, topic


# ------------------------------------------------------------------ compressed == raw


@pytest.fixture(scope='module')
def realsense_twins(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """The same frames as a raw MCAP and a compressed sqlite3 RealSense-style bag."""
    root = tmp_path_factory.mktemp('rs')
    cam, frames = bag_gen.realsense_frames(3, width=320, height=240)
    frames = list(frames)
    raw = write_sequence(root / 'raw', 'realsense', cam, frames, progress=False)
    comp = write_sequence(root / 'comp', 'realsense', cam, frames, progress=False,
                          transport='compressed', storage='sqlite3')
    assert (comp / 'comp.db3').is_file()
    return raw, comp


def _images(decoded: dict, topic: str) -> dict[int, list[np.ndarray]]:
    out: dict[int, list[np.ndarray]] = defaultdict(list)
    for _, m in decoded.get(topic, []):
        out[_stamp(m)].append(np.asarray(image_io.image_to_array(m), dtype=np.float64))
    return out


def _assert_images_close(a: dict, b: dict, topic: str, tol: float) -> None:
    """Same stamps and counts; mean |difference| <= tol * the value range."""
    assert a.get(topic), f'{topic}: no output'
    ia, ib = _images(a, topic), _images(b, topic)
    assert sorted(ia) == sorted(ib) and ia, topic
    worst = 0.0
    for stamp in ia:
        assert len(ia[stamp]) == len(ib[stamp]), topic
        for x, y in zip(ia[stamp], ib[stamp], strict=True):
            assert x.shape == y.shape, topic
            both = np.isfinite(x) & np.isfinite(y)
            assert both.mean() > 0.99 * np.isfinite(x).mean(), topic
            span = max(float(np.ptp(x[both])), 1e-9) if both.any() else 1.0
            err = float(np.abs(x[both] - y[both]).mean()) / span
            worst = max(worst, err)
            assert err <= tol, f'{topic}: mean difference {err:.4f} of the range > {tol}'
    print(f'{topic}: largest mean difference {worst:.4f} of the range (tolerance {tol})')


def _same_bytes(a: dict, b: dict, topic: str, field: str = 'data') -> None:
    assert a.get(topic), f'{topic}: no output'
    assert [bytes(getattr(m, field)) for _, m in a[topic]] == \
        [bytes(getattr(m, field)) for _, m in b[topic]], topic


@pytest.mark.ros
@pytest.mark.timeout(240)
@pytest.mark.parametrize('node', ['passthrough_node', 'sdp_node', 'saliency_node',
                                  'discovery_node'])
def test_compressed_db3_gives_the_raw_results(ros_env, tmp_path: Path, realsense_twins,
                                              node: str) -> None:
    raw_bag, comp_bag = realsense_twins
    # both runs at once (two sdp-process processes, each on its own private DDS domain)
    procs = {name: subprocess.Popen(
        [sys.executable, '-m', 'sdp_ros.tools.process', '--bag', str(bag), '--node', node,
         '--out', str(tmp_path / f'{name}.mcap'), '--no-progress', '--timeout', '60'],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=REPO_ROOT)
        for name, bag in (('raw', raw_bag), ('comp', comp_bag))}
    results = {}
    for name, proc in procs.items():
        out, _ = proc.communicate(timeout=200)
        assert proc.returncode == 0, out
        assert "frames fed 3, with every node's outputs 3" in out, out
        results[name] = read_both(tmp_path / f'{name}.mcap')
    raw, comp = results['raw'], results['comp']
    assert sorted(raw) == sorted(comp)
    for topic in raw:  # every output topic answers the same frames
        assert sorted({_stamp(m) for _, m in raw[topic]}) == \
            sorted({_stamp(m) for _, m in comp[topic]}), topic
    p = f'/{node}'
    # Depth is lossless (16UC1 PNG), colour is JPEG q90 (mean error 0.0095 of the range, about
    # 2.4 grey levels, measured on these frames).
    if node == 'passthrough_node':
        # identical depth values; NaN bit patterns may differ (the raw 16UC1 path makes NaN
        # by 0 / 0, the PNG decoder writes numpy's NaN)
        assert raw[f'{p}/depth'] and len(raw[f'{p}/depth']) == len(comp[f'{p}/depth'])
        for (_, a), (_, b) in zip(raw[f'{p}/depth'], comp[f'{p}/depth'], strict=True):
            np.testing.assert_array_equal(image_io.image_to_array(a), image_io.image_to_array(b))
        _assert_images_close(raw, comp, f'{p}/color', 0.02)
    elif node == 'sdp_node':  # partitions from depth only: identical ROIs, masks, crop info
        _same_bytes(raw, comp, f'{p}/roi_mask')
        assert raw[f'{p}/rois'] and [detections.items_of(m) for _, m in raw[f'{p}/rois']] == \
            [detections.items_of(m) for _, m in comp[f'{p}/rois']]
        rois = [[(m.roi.x_offset, m.roi.y_offset, m.roi.width, m.roi.height)
                 for _, m in sorted(res[f'{p}/crops/camera_info'], key=lambda x: x[0])]
                for res in (raw, comp)]
        assert rois[0] == rois[1] and rois[0], rois
        _assert_images_close(raw, comp, f'{p}/crops/image', 0.02)
    elif node == 'saliency_node':
        # measured 0.028 / 0.027 of the range (JPEG colour error 0.0095): colour contrast
        # saliency amplifies the codec's loss about three times
        _assert_images_close(raw, comp, f'{p}/saliency', 0.06)
        _assert_images_close(raw, comp, f'{p}/saliency_raw', 0.06)
    else:  # measured 0.004
        _assert_images_close(raw, comp, f'{p}/saliency', 0.03)


# ------------------------------------------------------------------ pacing edge cases


def _kinect_bag(path: Path, depth_offset_ns: int = 0, corrupt: int | None = None) -> Path:
    """A tiny Kinect-style bag; depth stamped ``depth_offset_ns`` after colour; frame
    ``corrupt``'s colour is a truncated JPEG (compressed colour then)."""
    cam, frames = tiny_scene(4, 0, 64, 48, 30.0, 1_000_000_000, 'zed')
    layout = bag_layouts.KINECT_TOPICS
    with bag_writer.BagWriter(path) as bag:
        for k, fr in enumerate(frames):
            s, fid = fr.stamp_ns, cam.frame_id
            if corrupt is None:
                bag.write_image(layout['color'], np.ascontiguousarray(fr.color_bgr[:, :, ::-1]),
                                'rgb8', s, fid)
            else:
                msg = bag_messages.compressed_image_msg(fr.color_bgr, s, fid, 'jpeg')
                if k == corrupt:
                    msg = type(msg)(header=msg.header, format=msg.format, data=msg.data[:-100])
                bag.write(layout['color'] + '/compressed', s, msg)
            bag.write_camera_info(layout['color_info'], cam.intrinsics, s)
            mm = KINECT_V1.to_mm(fr.depth_m)
            bag.write_image(layout['depth'], mm, '16UC1', s + depth_offset_ns, fid)
    return path


@pytest.mark.ros
@pytest.mark.timeout(120)
def test_colour_and_depth_with_different_stamps_are_all_processed(ros_env,
                                                                  tmp_path: Path) -> None:
    bag = _kinect_bag(tmp_path / 'offset', depth_offset_ns=5_000_000)
    res = process_bag(bag, 'passthrough_node', tmp_path / 'o.mcap', progress=False,
                      timeout_s=8.0)
    assert res.frames_in == res.frames_out == 4 and res.frames_timed_out == 0, res.summary()
    stamps = _color_stamps(bag, bag_layouts.KINECT_TOPICS['color'])
    out = read_both(tmp_path / 'o.mcap')
    assert sorted(_stamp(m) for _, m in out['/passthrough_node/depth']) == stamps


@pytest.mark.ros
@pytest.mark.timeout(120)
def test_corrupt_compressed_frame_is_dropped_with_the_typed_warning(ros_env,
                                                                    tmp_path: Path) -> None:
    bag = _kinect_bag(tmp_path / 'bad', corrupt=1)
    res = process_bag(bag, 'passthrough_node', tmp_path / 'o.mcap', progress=False,
                      timeout_s=20.0)
    assert res.frames_in == 4 and res.frames_out == 3, res.summary()
    assert res.frames_dropped == 1 and res.frames_timed_out == 0, res.summary()
    assert not res.frames[1].outputs and res.frames[1].dropped
    assert 'dropping frame: compressed image' in res.node_log
    assert 'truncated JPEG (no end-of-image marker)' in res.node_log
