"""Tests of the bag modules of sdp_ros.data (messages, layouts, writer, reader, ground truth),
the sequence writer and sdp_ros.data.bag_gen."""
from __future__ import annotations

from dataclasses import replace
import hashlib
import json
from pathlib import Path
import subprocess
import sys

import numpy as np
import pytest
from support.scenes import make_tiny_bag, synth_available

from sdp_ros.algorithms.camera import Intrinsics, disparity_to_depth
from sdp_ros.data import (
    bag_gen,
    bag_layouts,
    bag_messages,
    bag_writer,
    bags,
    depth_sensors,
    ground_truth,
    sequence_writer,
)
from sdp_ros.data.synth_common import SynthCamera
from sdp_ros.data.synth_tiny import tiny_scene
from sdp_ros.tools.ros_env import BAGS_DIR, REPO_ROOT

CAM = SynthCamera(30.0, 31.0, 15.5, 11.5, 32, 24, 'cam_optical', 0.12)
T0 = 1_700_000_000_123_456_789


def _sha_tree(path: Path) -> dict[str, str]:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(path.iterdir()) if p.is_file()}


def _msgs(path: Path) -> dict[str, list]:
    out: dict[str, list] = {}
    for topic, msgtype, t, data in bags.read_messages(path):
        out.setdefault(topic, []).append((t, bag_messages.deserialize(data, msgtype)))
    return out


@pytest.mark.timeout(60)
def test_round_trip_every_message_type(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    bgra = rng.integers(0, 256, (24, 32, 4), dtype=np.uint8)
    rgb = rng.integers(0, 256, (24, 32, 3), dtype=np.uint8)
    depth = rng.uniform(0.3, 9.0, (24, 32)).astype(np.float32)
    depth[3, 4] = np.nan
    mono16 = rng.integers(0, 65535, (24, 32), dtype=np.uint16)
    mono8 = rng.integers(0, 256, (24, 32), dtype=np.uint8)
    disp = rng.uniform(1.0, 40.0, (24, 32)).astype(np.float32)
    disp[0, :5] = 0.0
    with bag_writer.BagWriter(tmp_path / 'b') as w:
        w.write_image('/bgra', bgra, 'bgra8', T0, 'f1')
        w.write_image('/rgb', rgb, 'rgb8', T0, 'f1')
        w.write_image('/depth', depth, '32FC1', T0 + 1, 'f2')
        w.write_image('/m16', mono16, 'mono16', T0 + 2, 'f3')
        w.write_image('/m8', mono8, 'mono8', T0 + 2, 'f3')
        w.write_camera_info('/info', CAM.intrinsics, T0 + 3)
        w.write_disparity('/disp', disp, CAM.intrinsics, CAM.baseline_m, T0 + 4,
                          min_disparity=0.5, max_disparity=64.0, delta_d=1 / 16,
                          valid_window=(1, 2, 30, 20))
        w.write_clock(T0 + 5)
    m = _msgs(tmp_path / 'b')
    assert sorted(m) == sorted(['/bgra', '/rgb', '/depth', '/m16', '/m8', '/info', '/disp',
                                '/clock'])
    t, img = m['/bgra'][0]
    assert t == T0 and bag_messages.stamp_to_ns(img.header.stamp) == T0
    assert img.header.frame_id == 'f1'
    assert img.encoding == 'bgra8' and img.step == 32 * 4
    np.testing.assert_array_equal(bag_messages.image_to_array(img), bgra)
    np.testing.assert_array_equal(bag_messages.color_to_bgr(img), bgra[:, :, :3])
    np.testing.assert_array_equal(bag_messages.color_to_bgr(m['/rgb'][0][1]), rgb[:, :, ::-1])
    # NaN equal
    np.testing.assert_array_equal(bag_messages.image_to_array(m['/depth'][0][1]), depth)
    np.testing.assert_array_equal(bag_messages.image_to_array(m['/m16'][0][1]), mono16)
    np.testing.assert_array_equal(bag_messages.image_to_array(m['/m8'][0][1]), mono8)
    info = m['/info'][0][1]
    assert (info.width, info.height) == (32, 24) and info.header.frame_id == 'cam_optical'
    np.testing.assert_allclose(info.k, [30.0, 0, 15.5, 0, 31.0, 11.5, 0, 0, 1])
    assert info.p[0] == 30.0 and info.p[5] == 31.0 and info.p[10] == 1.0
    d = m['/disp'][0][1]
    # DisparityImage fields are float32
    assert (d.f, d.min_disparity, d.max_disparity, d.delta_d) == (30.0, 0.5, 64.0, 1 / 16)
    assert d.t == pytest.approx(0.12, rel=1e-6)
    assert (d.valid_window.x_offset, d.valid_window.y_offset, d.valid_window.width,
            d.valid_window.height) == (1, 2, 30, 20)
    assert d.image.encoding == '32FC1'
    np.testing.assert_array_equal(bag_messages.image_to_array(d.image), disp)
    assert bag_messages.stamp_to_ns(m['/clock'][0][1].clock) == T0 + 5
    info2 = bags.bag_info(tmp_path / 'b')
    assert info2.message_count == 8 and info2.start_ns == T0
    assert info2.topics['/disp'] == 'stereo_msgs/msg/DisparityImage'
    # storage is MCAP with zstd chunks, rosbag2 version 9
    meta = (tmp_path / 'b' / 'metadata.yaml').read_text()
    assert 'storage_identifier: mcap' in meta and 'version: 9' in meta
    mcap = (tmp_path / 'b' / 'b.mcap').read_bytes()
    assert mcap.startswith(b'\x89MCAP0\r\n') and b'zstd' in mcap


def test_image_msg_validation() -> None:
    with pytest.raises(ValueError, match='dtype'):
        bag_messages.image_msg(np.zeros((2, 2), np.float64), '32FC1', 0, 'f')
    with pytest.raises(ValueError, match='channel'):
        bag_messages.image_msg(np.zeros((2, 2, 3), np.uint8), 'bgra8', 0, 'f')
    with pytest.raises(ValueError, match='encoding'):
        bag_messages.image_msg(np.zeros((2, 2), np.uint8), 'yuv422', 0, 'f')


def test_disparity_read_from_a_bag_like_live() -> None:
    """The bag reader converts a DisparityImage with the live rule (message definition)."""
    d = np.array([[0.0, -1.0, np.nan, np.inf], [0.4, 0.5, 8.4, 84.0]], np.float32)
    z = disparity_to_depth(d, 700.0, -0.12, min_disparity=0.5)
    assert np.isnan(z[0]).all() and np.isnan(z[1, 0])  # holes and d < min_disparity
    np.testing.assert_allclose(z[1, 1:], [168.0, 10.0, 1.0], rtol=1e-6)  # d == min is valid


def test_ground_truth_sidecar_round_trip(tmp_path: Path) -> None:
    path = make_tiny_bag(tmp_path / 'tiny_desk', style='bumblebee', n_frames=3)
    gt = ground_truth.read_ground_truth(path)
    raw = json.loads((path / ground_truth.GT_FILENAME).read_text())
    assert raw['format'] == ground_truth.GT_FORMAT and gt.style == 'bumblebee'
    assert gt.topics['salient_mask'] == bag_layouts.GT_SALIENT_TOPIC
    cam, frames = tiny_scene(3, 0, 64, 48, 15.0, 1_000_000_000, 'bumblebee')
    assert gt.camera.fx == cam.fx and gt.camera.width == 64
    expected = list(frames)
    assert gt.stamps == [f.stamp_ns for f in expected]
    for f in expected:
        ft = gt.frames[f.stamp_ns]
        assert [o.to_json() for o in ft.objects] == [o.to_json() for o in f.objects]
        assert ft.meta == f.meta
    # iter_frames joins bag messages and sidecar, converts disparity to depth
    got = list(bags.iter_frames(path))
    assert [g.stamp_ns for g in got] == [f.stamp_ns for f in expected]
    for g, f in zip(got, expected, strict=True):
        np.testing.assert_array_equal(g.color_bgr, f.color_bgr)
        np.testing.assert_array_equal(g.instance_mask, f.instance_mask)
        np.testing.assert_array_equal(g.salient_mask, f.salient_mask)
        np.testing.assert_array_equal(g.disparity_px, f.disparity_px)
        valid = f.disparity_px > 0
        np.testing.assert_allclose(g.depth_m[valid], cam.fx * 0.12 / f.disparity_px[valid],
                                   rtol=1e-6)
        assert np.isnan(g.depth_m[~valid]).all()
        assert g.intrinsics.fx == cam.fx and g.baseline_m == 0.12
        assert [o.instance_id for o in g.objects] == [o.instance_id for o in f.objects]


def test_zed_style_iter_frames(tmp_path: Path) -> None:
    path = make_tiny_bag(tmp_path / 'tiny_zed', style='zed', n_frames=2)
    info = bags.bag_info(path)
    assert info.topics[bag_layouts.ZED_TOPICS['color']] == 'sensor_msgs/msg/Image'
    assert bag_layouts.GT_SALIENT_TOPIC not in info.topics
    assert 'salient_mask' not in ground_truth.read_ground_truth(path).topics
    _, frames = tiny_scene(2, 0, 64, 48, 15.0, 1_000_000_000, 'zed')
    for g, f in zip(bags.iter_frames(path), frames, strict=True):
        np.testing.assert_array_equal(g.color_bgr, f.color_bgr)
        np.testing.assert_array_equal(g.depth_m, f.depth_m)
        assert g.salient_mask is None and g.disparity_px is None
    m = _msgs(path)
    img = m[bag_layouts.ZED_TOPICS['color']][0][1]
    assert img.encoding == 'bgra8' and img.header.frame_id == 'tiny_optical'
    assert bag_messages.image_to_array(img)[:, :, 3].min() == 255
    assert m[bag_layouts.ZED_TOPICS['depth']][0][1].encoding == '32FC1'
    assert m[bag_layouts.GT_INSTANCE_TOPIC][0][1].encoding == 'mono16'
    # every topic of a frame carries the same header stamp
    for topic in (bag_layouts.ZED_TOPICS['depth_info'], bag_layouts.GT_INSTANCE_TOPIC):
        assert [bag_messages.stamp_to_ns(x.header.stamp) for _, x in m[topic]] == \
            [bag_messages.stamp_to_ns(x.header.stamp)
             for _, x in m[bag_layouts.ZED_TOPICS['color']]]


def test_regeneration_is_bit_identical(tmp_path: Path) -> None:
    a = make_tiny_bag(tmp_path / 'x' / 'same', style='bumblebee', n_frames=3)
    b = make_tiny_bag(tmp_path / 'y' / 'same', style='bumblebee', n_frames=3)
    ha, hb = _sha_tree(a), _sha_tree(b)
    assert sorted(ha) == ['ground_truth.json', 'metadata.yaml', 'same.mcap']
    assert ha == hb
    # replacing an existing bag works and stays identical; the .partial dir is cleaned up
    make_tiny_bag(a, style='bumblebee', n_frames=3)
    assert _sha_tree(a) == ha and not (tmp_path / 'x' / 'same.partial').exists()
    # different content -> different bytes (the hash check can fail)
    c = make_tiny_bag(tmp_path / 'z' / 'same', style='bumblebee', n_frames=3, seed=1)
    assert _sha_tree(c)['same.mcap'] != ha['same.mcap']


def test_write_sequence_refuses_non_bag(tmp_path: Path) -> None:
    (tmp_path / 'precious').mkdir()
    (tmp_path / 'precious' / 'file.txt').write_text('keep')
    with pytest.raises(bag_messages.BagError, match='not a bag'):
        make_tiny_bag(tmp_path / 'precious')
    assert (tmp_path / 'precious' / 'file.txt').read_text() == 'keep'


@pytest.mark.parametrize('damage', ['truncate', 'empty', 'no_metadata', 'missing', 'garbage'])
def test_bad_bags_raise_bag_error(tmp_path: Path, damage: str) -> None:
    path = make_tiny_bag(tmp_path / 'bad', n_frames=2)
    mcap = path / 'bad.mcap'
    if damage == 'truncate':
        data = mcap.read_bytes()
        mcap.write_bytes(data[: len(data) // 2])
    elif damage == 'empty':
        mcap.write_bytes(b'')
    elif damage == 'no_metadata':
        (path / 'metadata.yaml').unlink()
    elif damage == 'missing':
        path = tmp_path / 'nope'
    else:
        mcap.write_bytes(b'\x89MCAP0\r\n' + bytes(range(256)) * 10)
    with pytest.raises(bag_messages.BagError):
        list(bags.iter_frames(path))
    with pytest.raises(bag_messages.BagError):
        bags.bag_info(path)


def test_malformed_ground_truth(tmp_path: Path) -> None:
    path = make_tiny_bag(tmp_path / 'g', n_frames=1)
    (path / ground_truth.GT_FILENAME).write_text('{"format": "sdp_ros.ground_truth/1"}')
    with pytest.raises(bag_messages.BagError, match='malformed'):
        ground_truth.read_ground_truth(path)
    (path / ground_truth.GT_FILENAME).unlink()
    with pytest.raises(bag_messages.BagError, match='no ground_truth'):
        ground_truth.read_ground_truth(path)
    assert [f.objects for f in bags.iter_frames(path)] == [[]]  # still iterable without GT


def test_synth_camera_is_intrinsics_plus_baseline() -> None:
    intr = CAM.intrinsics
    assert isinstance(CAM, Intrinsics) and type(intr) is Intrinsics
    assert (intr.fx, intr.fy, intr.cx, intr.cy) == (30.0, 31.0, 15.5, 11.5)
    assert (intr.width, intr.height, intr.frame_id) == (32, 24, 'cam_optical')
    with pytest.raises(ValueError, match='fy'):
        SynthCamera(30.0, 0.0, 15.5, 11.5, 32, 24, 'cam_optical')
    with pytest.raises(ValueError, match='baseline_m'):
        SynthCamera(30.0, 31.0, 15.5, 11.5, 32, 24, 'cam_optical', 0.0)


def test_reader_cameras_are_intrinsics(tmp_path: Path) -> None:
    """The reader's camera comes from camera_info (not the sidecar) and a K of zeros is a
    BagError, not a camera with f = 0."""
    path = make_tiny_bag(tmp_path / 'c', n_frames=1)
    gt = ground_truth.read_ground_truth(path)
    frame = next(bags.iter_frames(path))
    assert isinstance(gt.camera, Intrinsics) and isinstance(frame.intrinsics, Intrinsics)
    assert frame.intrinsics == gt.camera and frame.baseline_m == gt.baseline_m == 0.12
    info = bag_messages.camera_info_msg(replace(CAM.intrinsics, fx=7.0), T0, 'other')
    layout = bag_layouts.ZED_TOPICS
    color = np.zeros((24, 32, 4), np.uint8)
    with bag_writer.BagWriter(tmp_path / 'k') as w:
        w.write(layout['color_info'], T0, info)
        w.write_image(layout['color'], color, 'bgra8', T0, 'other')
        zero_k = bag_messages.camera_info_msg(CAM.intrinsics, T0 + 1, 'other')
        zero_k.k[:] = 0.0
        w.write(layout['color_info'], T0 + 1, zero_k)
        w.write_image(layout['color'], color, 'bgra8', T0 + 1, 'other')
    frames = bags.iter_frames(tmp_path / 'k')
    first = next(frames)
    assert (first.intrinsics.fx, first.intrinsics.frame_id) == (7.0, 'other')
    with pytest.raises(bag_messages.BagError, match='fx must be'):
        next(frames)


def test_make_bags_cli_errors_without_traceback(tmp_path: Path) -> None:
    (tmp_path / 'precious').mkdir()
    (tmp_path / 'precious' / 'f').write_text('x')
    r = subprocess.run([sys.executable, '-m', 'sdp_ros.data.bag_gen', '--scene', 'corridor',
                        '--frames', '1', '--out', str(tmp_path), '--name', 'precious'],
                       capture_output=True, text=True, timeout=60, cwd=REPO_ROOT)
    assert r.returncode == 2 and 'not a bag' in r.stderr and 'Traceback' not in r.stderr
    r = subprocess.run([sys.executable, '-m', 'sdp_ros.data.bag_gen', '--frames', '3'],
                       capture_output=True, text=True, timeout=60, cwd=REPO_ROOT)
    assert r.returncode == 2 and '--scene' in r.stderr and 'Traceback' not in r.stderr


@pytest.mark.timeout(60)
@pytest.mark.skipif(not synth_available('synth_zed'), reason='synth_zed not landed')
def test_make_bags_cli_small_zed(tmp_path: Path) -> None:
    r = subprocess.run([sys.executable, '-m', 'sdp_ros.data.bag_gen', '--scene', 'outdoor',
                        '--frames', '2', '--width', '160', '--height', '96', '--out',
                        str(tmp_path), '--no-progress'],
                       capture_output=True, text=True, timeout=60, cwd=REPO_ROOT)
    assert r.returncode == 0, r.stderr
    path = tmp_path / 'zed_outdoor_2f_160x96'
    frames = list(bags.iter_frames(path))
    assert len(frames) == 2 and frames[0].color_bgr.shape == (96, 160, 3)
    assert frames[0].intrinsics.frame_id == bag_layouts.ZED_FRAME_ID
    assert frames[1].stamp_ns - frames[0].stamp_ns == round(1e9 / 15)
    assert any(o.category == 'person' for f in frames for o in f.objects)
    assert frames[0].instance_mask.dtype == np.uint16
    assert np.isnan(frames[0].depth_m).any() and np.nanmin(frames[0].depth_m) > 0


COMMITTED_BUDGET_BYTES = 40_000_000  # 40 MB (decimal, the stricter reading)


def test_committed_bags_size_budget_and_validity() -> None:
    present = [bag_gen.COMMITTED[i] for i in range(len(bag_gen.COMMITTED))
               if (BAGS_DIR / bag_gen.COMMITTED[i] / 'metadata.yaml').is_file()]
    if not present:
        pytest.skip('committed bags not generated yet (sdp-make-bags --out bags/)')
    total = sum(f.stat().st_size for f in BAGS_DIR.rglob('*') if f.is_file())
    assert total <= COMMITTED_BUDGET_BYTES, f'bags/ holds {total / 1e6:.1f} MB > 40 MB'
    for name in present:
        path = BAGS_DIR / name
        info = bags.bag_info(path)
        gt = ground_truth.read_ground_truth(path)
        color = gt.topics['color']
        assert info.counts[color] == len(gt.frames) > 0
        assert info.counts[gt.topics['instance_mask']] == len(gt.frames)


def test_committed_desk_bag_has_all_sequences() -> None:
    path = BAGS_DIR / 'bumblebee_desk'
    if not (path / 'metadata.yaml').is_file():
        pytest.skip('bags/bumblebee_desk not generated yet')
    gt = ground_truth.read_ground_truth(path)
    seqs = [gt.frames[s].meta.get('sequence') for s in gt.stamps]
    assert set(seqs) == set(bag_gen.DESK_SEQUENCES)
    assert gt.topics['salient_mask'] == bag_layouts.GT_SALIENT_TOPIC
    assert bags.bag_info(path).counts[bag_layouts.GT_SALIENT_TOPIC] == len(gt.frames)


def test_real_stereo_bag(real_stereo_bag: Path) -> None:
    frames = list(bags.iter_frames(real_stereo_bag))
    assert frames
    f = frames[0]
    assert f.disparity_px is not None and f.depth_m is not None
    valid = np.isfinite(f.depth_m)
    assert 0.2 < valid.mean() <= 1.0  # SGBM leaves holes, but most pixels are matched
    np.testing.assert_allclose(f.depth_m[valid] * f.disparity_px[valid],
                               f.intrinsics.fx * f.baseline_m, rtol=1e-5)
    msg = next(bag_messages.deserialize(d, t)
               for top, t, _, d in bags.read_messages(real_stereo_bag)
               if top == bag_layouts.BUMBLEBEE_TOPICS['disparity'])
    assert msg.delta_d == pytest.approx(1 / 16) and msg.t > 0 and msg.f > 0
    assert msg.max_disparity > msg.min_disparity


@pytest.mark.timeout(60)
@pytest.mark.skipif(not (synth_available('synth_zed')
                         and synth_available('synth_desk')),
                    reason='synthetic generators not landed')
def test_synth_bags_bit_identical(tmp_path: Path) -> None:
    """The real generators + committed zstd level reproduce byte for byte (small sizes)."""
    hashes = []
    for run in ('a', 'b'):
        z = bag_gen.make_zed_bag(tmp_path / run / 'z', 'corridor', n_frames=2, width=160,
                                 height=96, progress=False, level=bag_gen.COMMITTED_LEVEL)
        d = bag_gen.make_desk_bag(tmp_path / run / 'd', n_frames=1, width=128, height=96,
                                  progress=False, level=bag_gen.COMMITTED_LEVEL)
        hashes.append((_sha_tree(z), _sha_tree(d)))
    assert hashes[0] == hashes[1]
    gt = ground_truth.read_ground_truth(tmp_path / 'a' / 'd')
    assert [gt.frames[s].meta['sequence'] for s in gt.stamps] == list(bag_gen.DESK_SEQUENCES)


@pytest.mark.timeout(60)
@pytest.mark.parametrize('name', bag_gen.COMMITTED)
def test_committed_bag_matches_generator(name: str) -> None:
    """First frame of each committed bag == what the generator renders now (stale-bag check:
    if this fails after a synth_* change, run ``sdp-make-bags --out bags/``)."""
    path = BAGS_DIR / name
    if not (path / 'metadata.yaml').is_file():
        pytest.skip(f'bags/{name} not generated yet')
    max_diff, mean_diff = 1, 0.0
    if name.startswith('zed_'):
        from sdp_ros.data import synth_zed
        scene = name.split('_', 1)[1]
        _, frames = synth_zed.generate(scene=scene, n_frames=bag_gen.ZED_FRAMES,
                                       seed=bag_gen.SEEDS[name], fps=bag_gen.ZED_FPS,
                                       start_ns=bag_gen.START_NS[name])
    elif name == 'kinect_corridor':
        from sdp_ros.data import synth_zed
        _, frames = synth_zed.generate(scene='corridor', n_frames=bag_gen.KINECT_FRAMES,
                                       seed=bag_gen.SEEDS[name], fps=bag_gen.KINECT_FPS,
                                       width=640, height=480, start_ns=bag_gen.START_NS[name])
    elif name == 'realsense_desk':
        _, frames = bag_gen.realsense_frames()
        max_diff, mean_diff = 255, 3.0  # JPEG colour: compare the mean error only
    else:
        from sdp_ros.data import synth_desk
        _, frames = synth_desk.generate(sequence=bag_gen.DESK_SEQUENCES[0],
                                        n_frames=bag_gen.DESK_FRAMES, seed=bag_gen.SEEDS[name],
                                        fps=bag_gen.DESK_FPS, start_ns=bag_gen.START_NS[name])
    want = next(iter(frames))
    got = next(bags.iter_frames(path))
    assert got.stamp_ns == want.stamp_ns
    # Colour may differ by one grey level on a few pixels between CPUs: OpenCV and numpy pick
    # SIMD kernels per CPU (seen: 21 of 2.4 M values, AMD EPYC vs the Intel machine that wrote
    # the bag). A stale bag differs far more than that.
    diff = np.abs(got.color_bgr.astype(np.int16) - want.color_bgr.astype(np.int16))
    if mean_diff:
        assert diff.mean() < mean_diff, f'colour differs by {diff.mean():.2f} on average'
    else:
        assert diff.max() <= max_diff and np.count_nonzero(diff) <= 1e-4 * diff.size, \
            f'{np.count_nonzero(diff)} colour values differ, max {diff.max()}: regenerate the bags'
    np.testing.assert_array_equal(got.instance_mask, want.instance_mask)
    # Float fields agree to rounding (1e-15 m between CPUs), everything else exactly.
    assert [o.to_json() for o in got.objects] == [
        {k: pytest.approx(v, rel=1e-9) if isinstance(v, float) else v
         for k, v in o.to_json().items()} for o in want.objects]


# ------------------------------------------------------------------ RealSense / Kinect styles


def _tiny_frames(style: str = 'zed', n: int = 3):
    return tiny_scene(n, 0, 64, 48, 15.0, T0, style)


@pytest.mark.timeout(60)
@pytest.mark.parametrize('style', ['realsense', 'kinect'])
def test_rgbd16_styles_raw_and_compressed_agree(tmp_path: Path, style: str) -> None:
    cam, frames = _tiny_frames()
    frames = list(frames)
    raw = sequence_writer.write_sequence(tmp_path / 'raw', style, cam, frames, progress=False)
    comp = sequence_writer.write_sequence(tmp_path / 'comp', style, cam, frames, progress=False,
                                          transport='compressed', storage='sqlite3')
    assert (comp / 'comp.db3').is_file() and (raw / 'raw.mcap').is_file()
    layout = bag_layouts.STYLE_TOPICS[style]
    raw_topics = bags.bag_info(raw).topics
    comp_topics = bags.bag_info(comp).topics
    assert raw_topics[layout['color']] == 'sensor_msgs/msg/Image'
    assert comp_topics[layout['color'] + '/compressed'] == bag_messages.COMPRESSED
    assert comp_topics[layout['depth'] + '/compressedDepth'] == bag_messages.COMPRESSED
    comp_gt = ground_truth.read_ground_truth(comp)
    assert comp_gt.topics['depth'] == layout['depth'] + '/compressedDepth'
    msgs = _msgs(raw)
    color = msgs[layout['color']][0][1]
    depth = msgs[layout['depth']][0][1]
    assert color.encoding == 'rgb8' and depth.encoding == '16UC1'
    assert color.header.frame_id == depth.header.frame_id == cam.frame_id
    fmt = {t: m[0][1].format for t, m in _msgs(comp).items() if t.endswith('compressed')
           or t.endswith('compressedDepth')}
    assert fmt[layout['color'] + '/compressed'] == 'rgb8; jpeg compressed bgr8'
    assert fmt[layout['depth'] + '/compressedDepth'] == '16UC1; compressedDepth png'
    for a, b in zip(bags.iter_frames(raw), bags.iter_frames(comp), strict=True):
        assert a.stamp_ns == b.stamp_ns
        np.testing.assert_array_equal(np.isnan(a.depth_m), np.isnan(b.depth_m))
        np.testing.assert_array_equal(np.nan_to_num(a.depth_m), np.nan_to_num(b.depth_m))
        # JPEG q90 on tiny_scene's per-pixel noise texture (+-6 grey levels): ~4.5 on average
        assert np.abs(a.color_bgr.astype(int) - b.color_bgr).mean() < 6.0
        np.testing.assert_array_equal(a.instance_mask, b.instance_mask)


def test_depth_sensor_models() -> None:
    z = np.array([[0.2, 0.5, 1.0, 2.0, 4.4, 4.6, np.nan]], np.float32)
    mm = depth_sensors.KINECT_V1.to_mm(z)
    assert mm.dtype == np.uint16
    assert mm[0, 0] == 0 and mm[0, 5] == 0 and mm[0, 6] == 0  # outside 0.5-4.5 m, no depth
    # disparity quantised in 1/8 px: the depth step at z is z^2 / (8 f b)
    for i in (1, 2, 3, 4):
        step = float(z[0, i]) ** 2 / (8 * 580.0 * 0.075)
        assert abs(mm[0, i] / 1000.0 - z[0, i]) <= step / 2 + 1e-3
    assert depth_sensors.REALSENSE_D435.to_mm(np.array([[0.3, 9.0, 11.0]]))[0, 2] == 0
    with pytest.raises(ValueError):
        depth_sensors.DepthSensorModel(2.0, 1.0, 10.0, 0.1)


_QOS_KEYS = {'history', 'depth', 'reliability', 'durability', 'deadline', 'lifespan',
             'liveliness', 'liveliness_lease_duration', 'avoid_ros_namespace_conventions'}


def _check_jazzy_metadata(path: Path) -> None:
    """metadata.yaml has every field rosbag2 Jazzy's reader decodes (rosbag2_storage yaml.hpp,
    version 9), with the types it converts them to."""
    import yaml
    doc = yaml.safe_load((path / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert doc['version'] == 9
    assert doc['storage_identifier'] in ('mcap', 'sqlite3')
    assert isinstance(doc['duration']['nanoseconds'], int)
    assert isinstance(doc['starting_time']['nanoseconds_since_epoch'], int)
    assert isinstance(doc['compression_format'], str) and isinstance(doc['compression_mode'], str)
    assert isinstance(doc['ros_distro'], str)
    assert doc['custom_data'] in (None, {}) or isinstance(doc['custom_data'], dict)
    for rel in doc['relative_file_paths']:
        assert (path / rel).is_file(), rel
    assert sum(f['message_count'] for f in doc['files']) == doc['message_count']
    for f in doc['files']:
        assert isinstance(f['starting_time']['nanoseconds_since_epoch'], int)
        assert isinstance(f['duration']['nanoseconds'], int)
    total = 0
    for t in doc['topics_with_message_count']:
        meta = t['topic_metadata']
        total += t['message_count']
        assert meta['serialization_format'] == 'cdr'
        assert meta['type'].count('/') == 2 and meta['name'].startswith('/')
        assert meta['type_description_hash'].startswith('RIHS01_')
        profiles = meta['offered_qos_profiles']
        assert isinstance(profiles, list) and len(profiles) == 1, meta['name']
        for q in profiles:  # v9: enums as rmw's strings, durations as sec / nsec
            assert set(q) == _QOS_KEYS
            assert q['history'] == 'keep_last' and q['depth'] >= 1
            assert q['reliability'] in ('reliable', 'best_effort')
            assert q['durability'] in ('volatile', 'transient_local')
            assert q['liveliness'] == 'automatic'
            for key in ('deadline', 'lifespan', 'liveliness_lease_duration'):
                assert set(q[key]) == {'sec', 'nsec'}
    assert total == doc['message_count']
    if doc['storage_identifier'] == 'sqlite3':  # the .db3 schema of Jazzy's sqlite3 plugin
        import sqlite3
        con = sqlite3.connect(path / doc['relative_file_paths'][0])
        try:
            assert con.execute('select schema_version from schema').fetchone()[0] >= 4
            cols = {t: [r[1] for r in con.execute(f'pragma table_info({t})')]
                    for t in ('topics', 'messages', 'message_definitions')}
            assert cols['topics'] == ['id', 'name', 'type', 'serialization_format',
                                      'offered_qos_profiles', 'type_description_hash']
            assert cols['messages'] == ['id', 'topic_id', 'timestamp', 'data']
            assert {'topic_type', 'encoding', 'encoded_message_definition'} <= \
                set(cols['message_definitions'])
            for (qos,) in con.execute('select offered_qos_profiles from topics'):
                assert set(yaml.safe_load(qos)[0]) == _QOS_KEYS
            types = {t for (t,) in con.execute('select type from topics')}
            defs = {t for (t,) in con.execute('select topic_type from message_definitions')}
            assert types <= defs
        finally:
            con.close()


@pytest.mark.timeout(60)
def test_metadata_is_what_rosbag2_jazzy_reads(tmp_path: Path) -> None:
    cam, frames = _tiny_frames()
    frames = list(frames)
    for storage in ('mcap', 'sqlite3'):
        transport = 'compressed' if storage == 'sqlite3' else 'raw'
        path = sequence_writer.write_sequence(tmp_path / storage, 'realsense', cam, frames,
                                              progress=False, transport=transport,
                                              storage=storage)
        _check_jazzy_metadata(path)
    for name in bag_gen.COMMITTED:
        if (BAGS_DIR / name / 'metadata.yaml').is_file():
            _check_jazzy_metadata(BAGS_DIR / name)


@pytest.mark.timeout(60)
def test_mcap_bags_decode_with_the_mcap_library(tmp_path: Path) -> None:
    """The mcap library's own reader and its ROS 2 decoder (mcap-ros2-support) read our MCAP
    bags, and agree with rosbags on the decoded messages."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    cam, frames = _tiny_frames()
    paths = [sequence_writer.write_sequence(tmp_path / 'rs', 'realsense', cam, list(frames),
                                            progress=False)]
    paths += [BAGS_DIR / n for n in ('kinect_corridor', 'zed_corridor')
              if (BAGS_DIR / n / 'metadata.yaml').is_file()]
    for path in paths:
        mcap_file = next(path.glob('*.mcap'))
        with mcap_file.open('rb') as f:
            reader = make_reader(f, decoder_factories=[DecoderFactory()])
            summary = reader.get_summary()
            assert summary is not None and reader.get_header().profile == 'ros2'
            for schema in summary.schemas.values():
                assert schema.encoding == 'ros2msg' and schema.name.count('/') == 2
            for channel in summary.channels.values():
                assert channel.message_encoding == 'cdr'
                assert 'offered_qos_profiles' in channel.metadata
            decoded = {}
            n = 0
            for _schema, channel, message, ros_msg in reader.iter_decoded_messages():
                n += 1
                decoded.setdefault(channel.topic, (message.log_time, ros_msg))
        assert n == bags.bag_info(path).message_count
        style, layout = bag_layouts.detect_layout(bags.bag_info(path).topics)
        log_time, color = decoded[layout['color']]
        first = next(m for m in _msgs(path)[layout['color']])
        assert log_time == first[0]
        assert color.header.stamp.sec == first[1].header.stamp.sec
        assert color.encoding == first[1].encoding and color.height == first[1].height
        assert bytes(color.data) == bytes(first[1].data)


@pytest.mark.timeout(60)
def test_sqlite3_compressed_bags_are_bit_identical(tmp_path: Path) -> None:
    """``make bags`` stays reproducible with the sqlite3 storage and the image codecs."""
    cam, frames = _tiny_frames()
    frames = list(frames)
    hashes = [_sha_tree(sequence_writer.write_sequence(tmp_path / run / 'rs', 'realsense', cam,
                                                       frames, progress=False,
                                                       transport='compressed', storage='sqlite3'))
              for run in ('a', 'b')]
    assert hashes[0] == hashes[1] and 'rs.db3' in hashes[0]


def test_a_single_storage_file_reads_like_its_bag(tmp_path: Path) -> None:
    path = make_tiny_bag(tmp_path / 'b', n_frames=2)
    whole, alone = bags.bag_info(path), bags.bag_info(path / 'b.mcap')
    assert whole.topics == alone.topics and whole.counts == alone.counts
    (path / 'metadata.yaml').unlink()
    with pytest.raises(bag_messages.BagError, match='pass .*b.mcap'):
        bags.bag_info(path)
    with pytest.raises(bag_messages.BagError, match='is a file'):
        bags.bag_info(path / 'ground_truth.json')
