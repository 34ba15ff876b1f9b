"""Bad-input matrix through live RGB-D node processes.

For every RGB-D node in :data:`sdp_ros.entry_points.NODES` one node process (depth mode) and
one in disparity mode receive a sequence of malformed or unusual frames built here with the
rclpy message classes. After each case a good pair is sent and its output must arrive, so a
bad frame never stops the node. For each case the test checks:

* the frame is dropped and counted under the expected ``dropped_<reason>`` (or
  ``sync_<...>``) counter of the node's ``/diagnostics`` status -- or processed, where the input
  is valid (padded rows, all-NaN depth, holes in the disparity...), with a valid output that
  equals the output of the equivalent plain frame where there is one;
* a warning naming the problem is in the node's log (once per kind of problem: the node
  throttles repeats of the same problem for 5 s, so a second case of an already reported kind
  only has to be counted);
* the good frame after it is processed (its output, with its stamp, arrives).
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
import math
import os
import time
from typing import Any

import numpy as np
import psutil
import pytest
from sensor_msgs.msg import Image
from support.harness import stamp_of
from support.live_node import (
    BASELINE,
    FX,
    GOOD_BGR,
    GOOD_DEPTH,
    GOOD_DISP,
    PERIOD,
    RGBD_NODES,
    SEC,
    H,
    LiveNode,
    W,
    camera_info,
    disparity_msg,
    good_color,
    good_depth,
    header,
)
from vision_msgs.msg import Detection2DArray

from sdp_ros.messages import image_io
from sdp_ros.tools.ros_context import OutputCollector, RosTestContext

pytestmark = [pytest.mark.ros]


def raw_image(stamp: int, height: int, width: int, encoding: str, data: bytes,
              step: int | None = None, frame_id: str = 'cam_optical',
              big: bool = False) -> Image:
    """An Image with exactly the given (possibly inconsistent) fields."""
    if step is None:
        spec = image_io.ENCODINGS.get(encoding, ('u1', 1))
        step = width * np.dtype(spec[0]).itemsize * spec[1]
    return Image(header=header(stamp, frame_id), height=height, width=width, encoding=encoding,
                 is_bigendian=int(big), step=step, data=bytes(data))


def padded(arr: np.ndarray, pad: int) -> bytes:
    """Rows of ``arr`` as bytes with ``pad`` junk bytes after each row."""
    rows = arr.reshape(arr.shape[0], -1).view(np.uint8).reshape(arr.shape[0], -1)
    junk = np.full((arr.shape[0], pad), 0xAB, np.uint8)
    return np.hstack([rows, junk]).tobytes()


# --------------------------------------------------------------------------- outputs


def decode_output(msg: Any) -> Any:
    """Per-frame output -> comparable content (BGR array, or detection columns)."""
    if isinstance(msg, Detection2DArray):
        dets = msg.detections
        cols: dict[str, np.ndarray] = {
            'id': np.array([d.id for d in dets], dtype=str),
            'class_id': np.array([d.results[0].hypothesis.class_id for d in dets], dtype=str),
            'score': np.array([d.results[0].hypothesis.score for d in dets], np.float64)}
        for name in ('center.position.x', 'center.position.y', 'center.theta', 'size_x',
                     'size_y'):
            vals = []
            for d in dets:
                v: Any = d.bbox
                for part in name.split('.'):
                    v = getattr(v, part)
                vals.append(float(v))
            cols[name] = np.array(vals, np.float64)
        return cols
    return image_io.image_to_bgr(msg)


def assert_valid_output(msg: Any, stamp: int) -> None:
    """Header copied from the input (also into every detection); detections have one result,
    finite scores and boxes inside the image; an image is the input size."""
    assert stamp_of(msg) == stamp
    assert msg.header.frame_id == 'cam_optical'
    if isinstance(msg, Detection2DArray):
        for d in msg.detections:
            assert d.header == msg.header and len(d.results) == 1 and d.id
        cols = decode_output(msg)
        for name, col in cols.items():
            if col.dtype.kind == 'f':
                assert np.isfinite(col).all(), name
        x0 = cols['center.position.x'] - cols['size_x'] / 2
        y0 = cols['center.position.y'] - cols['size_y'] / 2
        assert (x0 >= 0).all() and (y0 >= 0).all()
        assert (x0 + cols['size_x'] <= W).all() and (y0 + cols['size_y'] <= H).all()
    else:
        assert (msg.height, msg.width) == (H, W)


def assert_same_output(got: Any, want: Any) -> None:
    if isinstance(want, dict):
        assert set(got) == set(want)
        for k in want:
            if want[k].dtype.kind == 'U':
                np.testing.assert_array_equal(got[k], want[k], err_msg=k)
            else:
                np.testing.assert_allclose(got[k], want[k], rtol=1e-5, atol=1e-6,
                                           equal_nan=True, err_msg=k)
    else:
        np.testing.assert_array_equal(got, want)


# --------------------------------------------------------------------------- the matrix


@dataclass
class Case:
    """One bad (or unusual) input.

    ``build(stamp) -> (color, depth, info)``; ``counter``: diagnostics key expected to grow by
    ``count`` (None: the frame is valid and must be processed); ``log``: text expected in the
    node's warning; ``kind``: cases of one kind share a throttled warning (default: ``log``);
    ``same_as_good``: the processed output must equal the good frame's; ``same_as``: builds an
    equivalent input (sent next) whose output the processed output must equal; ``check``:
    extra check of a processed output.
    """

    name: str
    build: Callable[[int], tuple[Any, Any, Any]]
    counter: str | None
    log: str | None = None
    count: int = 1
    kind: str | None = None
    same_as_good: bool = False
    same_as: Callable[[int], tuple[Any, Any, Any]] | None = None
    check: Callable[[Any], None] | None = None
    before: Callable[[LiveNode], None] | None = None
    after: Callable[[LiveNode], None] | None = None
    stamp_offset: int = 0  # added to the case's stamp (timestamps going backwards)
    processed: bool | None = None  # default: processed iff no counter

    @property
    def must_process(self) -> bool:
        return self.counter is None if self.processed is None else self.processed


def _depth_cases() -> list[Case]:
    c_rows = GOOD_BGR.tobytes()
    d_rows = GOOD_DEPTH.tobytes()
    col, dep = good_color, good_depth
    mm = np.where(np.isfinite(GOOD_DEPTH), np.rint(GOOD_DEPTH * 1000), 0).astype(np.uint16)

    def passthrough_nan(msg: Any) -> None:
        if isinstance(msg, Image):
            assert msg.encoding == 'bgr8'
    return [
        Case('unknown colour encoding',
             lambda s: (raw_image(s, H, W, 'yuv422_weird', c_rows, step=W * 3), dep(s), None),
             'dropped_bad_input', "unsupported encoding 'yuv422_weird'"),
        Case('unknown depth encoding',
             lambda s: (col(s), raw_image(s, H, W, 'depth_furlongs', d_rows, step=W * 4), None),
             'dropped_bad_input', "encoding 'depth_furlongs' is not a depth encoding"),
        Case('colour encoding on the depth topic',
             lambda s: (col(s), raw_image(s, H, W, 'bgr8', c_rows), None),
             'dropped_bad_input', "encoding 'bgr8' is not a depth encoding"),
        Case('depth encoding on the colour topic',
             lambda s: (raw_image(s, H, W, '32FC1', d_rows), dep(s), None),
             'dropped_bad_input', "encoding '32FC1' is depth, not colour"),
        Case('truncated colour data',
             lambda s: (raw_image(s, H, W, 'bgr8', c_rows[:len(c_rows) // 2]), dep(s), None),
             'dropped_bad_input', f'expected {W * 3 * H} bytes of data, got {W * 3 * H // 2}',
             kind='bgr8 data length'),
        Case('truncated depth data',
             lambda s: (col(s), raw_image(s, H, W, '32FC1', d_rows[:-1]), None),
             'dropped_bad_input', f'expected {W * 4 * H} bytes of data, got {W * 4 * H - 1}',
             kind='32FC1 data length'),
        Case('colour step smaller than a row',
             lambda s: (raw_image(s, H, W, 'bgr8', c_rows, step=W * 3 - 1), dep(s), None),
             'dropped_bad_input', f'step {W * 3 - 1} < width * 3 bytes per pixel',
             kind='bgr8 step'),
        Case('depth step smaller than a row',
             lambda s: (col(s), raw_image(s, H, W, '32FC1', d_rows, step=W), None),
             'dropped_bad_input', f'step {W} < width * 4 bytes per pixel', kind='32FC1 step'),
        Case('padded colour and depth rows',
             lambda s: (raw_image(s, H, W, 'bgr8', padded(GOOD_BGR, 13), step=W * 3 + 13),
                        raw_image(s, H, W, '32FC1', padded(GOOD_DEPTH, 8), step=W * 4 + 8),
                        None),
             None, same_as_good=True),
        Case('unaligned depth rows (step not a multiple of 4)',
             lambda s: (col(s), raw_image(s, H, W, '32FC1', padded(GOOD_DEPTH, 3),
                                          step=W * 4 + 3), None),
             None, same_as_good=True),
        Case('trailing bytes after the last row',
             lambda s: (raw_image(s, H, W, 'bgr8', c_rows + b'\0' * 100), dep(s), None),
             None, same_as_good=True),
        Case('big-endian mono16 depth in millimetres',
             lambda s: (col(s), raw_image(s, H, W, 'mono16', mm.astype('>u2').tobytes(),
                                          big=True), None),
             None, same_as_good=True),
        Case('declared colour size far larger than the data',
             lambda s: (raw_image(s, 1_000_000, 1_000_000, 'bgr8', b'0123456789',
                                  step=3_000_000), dep(s), None),
             'dropped_bad_input', 'expected 3000000000000 bytes of data, got 10',
             kind='bgr8 data length'),
        Case('declared depth size far larger than the data',
             lambda s: (col(s), raw_image(s, 2**31, 2**31, '32FC1', b'\0' * 16,
                                          step=2**33), None),
             'dropped_bad_input', 'bytes of data, got 16', kind='32FC1 data length'),
        Case('zero-size colour image',
             lambda s: (raw_image(s, 0, 0, 'bgr8', b''), dep(s), None),
             'dropped_bad_input', "'bgr8' image has zero size 0x0"),
        Case('zero-size depth image',
             lambda s: (col(s), raw_image(s, 0, W, '32FC1', b''), None),
             'dropped_bad_input', f"'32FC1' image has zero size {W}x0"),
        Case('colour and depth of different sizes',
             lambda s: (col(s), image_io.float32_to_image(GOOD_DEPTH[::2, ::2].copy(),
                                                          header(s)), None),
             'dropped_size_mismatch', f'colour {W}x{H} vs depth {W // 2}x{H // 2}'),
        Case('colour and depth with different frame_ids',
             lambda s: (col(s), good_depth(s, frame_id='some_other_frame'), None),
             'dropped_frame_id_mismatch', "depth frame_id 'some_other_frame'"),
        Case('all-NaN depth',
             lambda s: (col(s), image_io.float32_to_image(
                 np.full((H, W), np.nan, np.float32), header(s)), None),
             None, check=passthrough_nan),
        Case('all-zero depth (16UC1)',
             lambda s: (col(s), raw_image(s, H, W, '16UC1', b'\0' * (W * H * 2)), None),
             None),
        Case('Inf and negative values in 32FC1 depth',
             lambda s: (col(s), image_io.float32_to_image(
                 np.where(np.arange(W * H).reshape(H, W) % 3 == 0, np.inf,
                          np.where(np.arange(W * H).reshape(H, W) % 3 == 1, -1.0, GOOD_DEPTH)
                          ).astype(np.float32), header(s)), None),
             None),
        Case('CameraInfo with zero focal length',
             lambda s: (col(s), dep(s), None), 'dropped_bad_input',
             'intrinsics: fx must be finite and > 0, got 0.0',
             before=lambda ln: ln.send_info(camera_info(ln.stamp, fx=0.0, fy=0.0)),
             after=lambda ln: ln.send_info(camera_info(ln.stamp))),
        Case('timestamps going backwards (0.5 s: any backward jump is a new timeline)',
             lambda s: (col(s), dep(s), None), 'sync_time_resets', 'time jumped back',
             stamp_offset=-5 * PERIOD + 50_000_000, processed=True),  # between used stamps
        Case('clock jump back by 20 s (synchronizer reset, new timeline processed)',
             lambda s: (col(s), dep(s), None), 'sync_time_resets', 'time jumped back',
             stamp_offset=-20 * SEC, processed=True),
        Case('clock jump forward by 1000 s',
             lambda s: (col(s), dep(s), None), None, stamp_offset=1000 * SEC),
    ]


def _disparity_cases() -> list[Case]:
    holes = GOOD_DISP.copy()
    holes[:, :W // 4] = 0.0
    holes[:, W // 4:W // 2] = -3.0
    nan_inf = GOOD_DISP.copy()
    nan_inf[::2, :] = np.nan
    nan_inf[1::4, :] = np.inf
    holes_nan = np.where(holes > 0, holes, np.nan).astype(np.float32)
    col = good_color
    return [
        # Zero and negative disparities are holes: the node's output equals that of the same
        # frame with NaN there (the converted depth values: the passthrough test below).
        Case('zero and negative disparities',
             lambda s: (col(s), disparity_msg(s, holes), None), None,
             same_as=lambda s: (col(s), disparity_msg(s, holes_nan), None)),
        Case('NaN and Inf disparities',
             lambda s: (col(s), disparity_msg(s, nan_inf), None), None),
        Case('all-zero disparity',
             lambda s: (col(s), disparity_msg(s, np.zeros((H, W), np.float32)), None), None),
        Case('disparity with zero focal length',
             lambda s: (col(s), disparity_msg(s, f=0.0), None), 'dropped_bad_input',
             'focal length f must be > 0, got 0.0'),
        Case('disparity with zero baseline',
             lambda s: (col(s), disparity_msg(s, t=0.0), None), 'dropped_bad_input',
             'baseline T must be non-zero, got 0.0'),
        Case('disparity with NaN focal length',
             lambda s: (col(s), disparity_msg(s, f=math.nan), None), 'dropped_bad_input',
             'focal length f must be > 0, got nan'),
        Case('16UC1 disparity image',
             lambda s: (col(s), disparity_msg(s, image=raw_image(
                 s, H, W, '16UC1', b'\0' * (W * H * 2))), None), 'dropped_bad_input',
             "disparity image encoding must be 32FC1, got '16UC1'"),
        Case('truncated disparity data',
             lambda s: (col(s), disparity_msg(s, image=raw_image(
                 s, H, W, '32FC1', GOOD_DISP.tobytes()[:100])), None), 'dropped_bad_input',
             f'expected {W * H * 4} bytes of data, got 100'),
        Case('padded disparity rows',
             lambda s: (col(s), disparity_msg(s, image=raw_image(
                 s, H, W, '32FC1', padded(GOOD_DISP, 12), step=W * 4 + 12)), None),
             None, same_as_good=True),
    ]


DEPTH_CASES = _depth_cases()
DISPARITY_CASES = _disparity_cases()


def run_matrix(ln: LiveNode, cases: list[Case], reference: Any) -> list[str]:
    """Send every case followed by a good pair; returns the failures (empty = all good)."""
    failures: list[str] = []
    seen_kinds: set[str] = set()
    before = ln.fresh_counters()
    for case in cases:
        if case.before is not None:
            case.before(ln)
        s = ln.next_stamp() + case.stamp_offset
        if not -SEC < case.stamp_offset < 0:
            ln.stamp = s  # the timeline continues from the case's stamp
        color, depth, info = case.build(s)
        ln.publish(color, depth, info)
        if case.counter is not None:
            want = before.get(case.counter, 0) + case.count
            try:
                ln.wait_counters(lambda c, k=case.counter, w=want: c.get(k, 0) >= w)
            except AssertionError as exc:
                failures.append(f'{case.name}: not counted under {case.counter}: {exc}')
            kind = case.kind or case.log
            if case.log is not None and kind not in seen_kinds:
                if not ln.wait_log(case.log):
                    failures.append(f'{case.name}: no warning containing {case.log!r}')
            if kind is not None:
                seen_kinds.add(kind)
        if case.must_process:
            out = ln.wait_output(s)
            try:
                assert_valid_output(out, s)
                if case.same_as_good:
                    assert_same_output(decode_output(out), reference)
                if case.check is not None:
                    case.check(out)
                if case.same_as is not None:
                    s_eq = ln.next_stamp()
                    ln.publish(*case.same_as(s_eq))
                    assert_same_output(decode_output(out), decode_output(ln.wait_output(s_eq)))
            except AssertionError as exc:
                failures.append(f'{case.name}: output not valid: {exc}')
        if case.after is not None:
            case.after(ln)
        # The next good frame is processed.
        g = ln.good_pair()
        out = ln.wait_output(g)
        assert_valid_output(out, g)
        if not case.must_process and ln.outputs(s):
            failures.append(f'{case.name}: dropped frame produced an output')
        after = ln.fresh_counters()
        if after.get('dropped_processing_error', 0) != before.get('dropped_processing_error', 0):
            failures.append(f'{case.name}: processing error (exception in the node)')
        before = after
    return failures


@pytest.mark.timeout(300)
@pytest.mark.parametrize('node', RGBD_NODES)
def test_bad_input_matrix(ros_env, node: str) -> None:
    assert len(DEPTH_CASES) + len(DISPARITY_CASES) >= 25
    ns = f'/bad_{os.getpid()}'
    with RosTestContext(f'bad_probe_{node}') as rt:
        ln = LiveNode(rt, node, ns).start()
        try:
            reference = decode_output(ln.warm_up())
            rss0 = psutil.Process(ln.proc.proc.pid).memory_info().rss  # type: ignore
            failures = run_matrix(ln, DEPTH_CASES, reference)
            rss1 = psutil.Process(ln.proc.proc.pid).memory_info().rss  # type: ignore
            # Declared sizes of terabytes were rejected without allocating them.
            assert rss1 - rss0 < 200 * 2**20
            # Burst: 10 frames back to back, then the usual good frame.
            c0 = ln.fresh_counters()
            stamps = [ln.good_pair() for _ in range(10)]
            ln.wait_output(stamps[-1])
            c1 = ln.fresh_counters()
            formed = c1['pairs'] - c0['pairs']
            handled = (c1['processed'] - c0['processed']) + \
                (c1['dropped_stale'] - c0['dropped_stale'])
            assert formed == handled, (c0, c1)  # every pair processed or dropped as stale
            # A flood of one problem is counted per frame but warned about once per 5 s.
            # (Paced at 20 ms: the node's best-effort depth-5 subscription may lose messages of
            # a faster burst; every pair that formed must be counted.)
            text = "unsupported encoding 'flood_enc'"
            for _ in range(20):
                s = ln.next_stamp()
                ln.publish(raw_image(s, H, W, 'flood_enc', GOOD_BGR.tobytes(), step=W * 3),
                           good_depth(s))
                ln.rt.spin_once(0.02)
            ln.wait_output(ln.good_pair())
            c2 = ln.fresh_counters()
            flood_pairs = c2['pairs'] - c1['pairs'] - 1
            assert flood_pairs >= 10, (c1, c2)
            # Each flood pair is refused at conversion, or replaced unconverted by a newer pair
            # when the node is slow (dropped_stale: happens on a loaded machine).
            refused = c2['dropped_bad_input'] - c1.get('dropped_bad_input', 0)
            stale = c2.get('dropped_stale', 0) - c1.get('dropped_stale', 0)
            assert refused + stale == flood_pairs and refused >= 1, (c1, c2)
            assert 1 <= ln.log().count(text) <= 2, ln.log()[-3000:]
            assert ln.proc is not None and ln.proc.running()
            log = ln.log()
        finally:
            code = ln.stop()
        assert 'Traceback' not in log, log
        assert code in (0, -2, 130), (code, log[-3000:])
        assert not failures, '\n'.join(failures) + '\n--- node log tail ---\n' + log[-4000:]
        # Disparity input (Bumblebee-style) in a second process.
        ln = LiveNode(rt, node, ns + '_disp', mode='disparity').start()
        try:
            reference = decode_output(ln.warm_up())
            failures = run_matrix(ln, DISPARITY_CASES, reference)
            log = ln.log()
        finally:
            ln.stop()
        assert 'Traceback' not in log, log
        assert not failures, '\n'.join(failures) + '\n--- node log tail ---\n' + log[-4000:]


@pytest.mark.timeout(120)
def test_passthrough_values_for_processed_bad_inputs(ros_env) -> None:
    """Where the input is valid but unusual, the converted arrays are exactly right."""
    if 'passthrough_node' not in RGBD_NODES:
        pytest.skip('no passthrough_node')
    ns = f'/bad_values_{os.getpid()}'
    with RosTestContext('bad_values_probe') as rt:
        ln = LiveNode(rt, 'passthrough_node', ns)
        depth_topic = f'{ns}/passthrough_node/depth'
        depths = OutputCollector(rt.node, {depth_topic: Image}, spin=rt.spin_once)
        ln.start()
        try:
            ln.warm_up()

            def depth_of(stamp: int) -> np.ndarray:
                assert depths.wait_for(lambda c: any(stamp_of(m) == stamp for m in
                                                     c.messages(depth_topic)), timeout=30)
                msg = next(m for m in depths.messages(depth_topic) if stamp_of(m) == stamp)
                return image_io.image_to_depth_m(msg)
            # Inf / negative / zero -> NaN; everything else kept.
            grid = np.arange(W * H).reshape(H, W) % 3
            weird = np.where(grid == 0, np.inf, np.where(grid == 1, -1.0, GOOD_DEPTH))
            s = ln.next_stamp()
            ln.publish(good_color(s), image_io.float32_to_image(weird.astype(np.float32),
                                                                header(s)))
            got = depth_of(s)
            assert np.isnan(got[grid != 2]).all()
            ok = (grid == 2) & np.isfinite(GOOD_DEPTH)
            np.testing.assert_array_equal(got[ok], GOOD_DEPTH[ok])
            # Big-endian millimetres.
            mm = np.where(np.isfinite(GOOD_DEPTH), np.rint(GOOD_DEPTH * 1000), 0).astype('>u2')
            s = ln.next_stamp()
            ln.publish(good_color(s), raw_image(s, H, W, '16UC1', mm.tobytes(), big=True))
            got = depth_of(s)
            np.testing.assert_array_equal(np.isnan(got), ~np.isfinite(GOOD_DEPTH))
            np.testing.assert_allclose(got[np.isfinite(GOOD_DEPTH)],
                                       GOOD_DEPTH[np.isfinite(GOOD_DEPTH)], rtol=1e-6)
            # Unaligned padded float rows.
            s = ln.next_stamp()
            ln.publish(good_color(s), raw_image(s, H, W, '32FC1', padded(GOOD_DEPTH, 3),
                                                step=W * 4 + 3))
            np.testing.assert_array_equal(depth_of(s), GOOD_DEPTH)
        finally:
            ln.stop()
        # Disparity holes (0, negative, NaN, Inf) are NaN depth; the rest is f * |T| / d.
        ln = LiveNode(rt, 'passthrough_node', ns + '_disp', mode='disparity')
        depth_topic = f'{ns}_disp/passthrough_node/depth'
        depths = OutputCollector(rt.node, {depth_topic: Image}, spin=rt.spin_once)
        ln.start()
        try:
            ln.warm_up()
            disp = GOOD_DISP.copy()
            disp[:, :W // 4] = 0.0
            disp[:, W // 4:W // 2] = -3.0
            disp[::4, W // 2:] = np.nan
            disp[1::4, W // 2:] = np.inf
            s = ln.next_stamp()
            ln.publish(good_color(s), disparity_msg(s, disp))
            got = depth_of(s)
            holes = ~(np.isfinite(disp) & (disp > 0))
            assert holes.sum() > W * H // 2 and (~holes).sum() > 10
            assert np.isnan(got[holes]).all()
            np.testing.assert_allclose(got[~holes], FX * BASELINE / disp[~holes], rtol=1e-6)
        finally:
            ln.stop()


@pytest.mark.timeout(120)
def test_exact_sync_pairs_only_identical_stamps(ros_env) -> None:
    """``exact_sync: true`` in a live node: colour and depth 1 ms apart (well inside the default
    50 ms slop, so paired without it) are never paired -- both dropped as unmatched once the
    next identically stamped pair is formed -- and that pair is processed."""
    node = 'passthrough_node' if 'passthrough_node' in RGBD_NODES else RGBD_NODES[0]
    with RosTestContext('exact_probe') as rt:
        ln = LiveNode(rt, node, f'/exact_{os.getpid()}', extra_params=['exact_sync:=true'])
        ln.start()
        try:
            ln.warm_up()
            c0 = ln.fresh_counters()
            s = ln.next_stamp()
            ln.publish(good_color(s), good_depth(s + 1_000_000))
            s2 = ln.good_pair()
            ln.wait_output(s2)
            c1 = ln.fresh_counters()
            outputs = [stamp_of(m) for m in ln.collector.messages(ln.out_topic)]
        finally:
            ln.stop()
    assert s not in outputs and s + 1_000_000 not in outputs
    grew = {k: c1.get(k, 0) - c0.get(k, 0) for k in
            ('received_color', 'received_depth', 'pairs', 'processed', 'sync_dropped_unmatched')}
    assert grew == {'received_color': 2, 'received_depth': 2, 'pairs': 1, 'processed': 1,
                    'sync_dropped_unmatched': 2}, (c0, c1)


@pytest.mark.timeout(120)
def test_diagnostics_rate_and_latency_match_the_input(ros_env) -> None:
    """The ``/diagnostics`` values, not only their keys: ``input_rate_hz`` equals the rate the
    test sends frames at (~10 Hz for 3 s, 1 s window), and ``latency_median_ms`` (pair formed ->
    outputs published, inside the node) lies within the publish -> receive times the test
    measures for the same frames."""
    node = 'passthrough_node' if 'passthrough_node' in RGBD_NODES else RGBD_NODES[0]
    fq = f'/diag_{os.getpid()}/{node}'
    with RosTestContext('diag_probe') as rt:
        ln = LiveNode(rt, node, f'/diag_{os.getpid()}',
                      extra_params=['diagnostics_window_s:=1.0'])
        ln.start()
        try:
            ln.warm_up()
            sent: dict[int, float] = {}
            t0 = time.monotonic()
            while time.monotonic() - t0 < 3.0:
                s = ln.good_pair()
                sent[s] = time.monotonic()
                rt.spin_until(lambda: False, timeout=0.1)  # ~10 Hz, collecting meanwhile
            t_end = time.monotonic()
            ln.wait_output(s)
        finally:
            ln.stop()
    rate = (len(sent) - 1) / (max(sent.values()) - min(sent.values()))
    out_at = {stamp_of(r.msg): r.recv_time for r in ln.collector.by_topic[ln.out_topic]}
    e2e_ms = [1e3 * (out_at[s] - t) for s, t in sent.items() if s in out_at]
    # statuses whose 1 s window lies inside the stream (and after the warm-up frames)
    inside = [{kv.key: kv.value for kv in st.values}
              for r in ln.collector.by_topic['/diagnostics'] if t0 + 1.3 <= r.recv_time <= t_end
              for st in r.msg.status if st.hardware_id == fq]
    assert len(inside) >= 5, len(inside)
    rates = [float(v['input_rate_hz']) for v in inside]
    assert abs(float(np.median(rates)) - rate) <= 0.25 * rate, (rates, rate)
    latencies = [float(v['latency_median_ms']) for v in inside]
    assert len(e2e_ms) >= 0.8 * len(sent)
    assert all(0.0 < v <= max(e2e_ms) for v in latencies), (latencies, sorted(e2e_ms))
