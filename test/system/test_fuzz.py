"""Property-based fuzzing (hypothesis) of the converters, the synchronizer, the detection and
mask messages and the three core algorithms.

Properties:

* converters (:mod:`sdp_ros.messages.image_io`): any combination of shape, encoding, step,
  endianness and data length either converts to an array of the declared geometry or raises
  :class:`~sdp_ros.messages.image_io.ImageConversionError` -- never another exception, never a hang
  (declared sizes up to 2**32 - 1 are checked by arithmetic, not allocation);
* synchronizer: random stamps / streams / drops / backwards jumps / run-time slop changes never
  give a set wider than the slop in force, queues stay bounded, messages are accounted for;
* detections (:mod:`sdp_ros.messages.detections`): integer boxes survive the centre + size
  encoding exactly; mask atlas + label image (:mod:`sdp_ros.messages.label_images`) give back
  every mask exactly; a corrupted atlas raises only ``ValueError``;
* ``salient_depth_partitioning``, ``compute_saliency``, ``discover_objects`` on small random
  images (8..64 px) with NaN / Inf / zero depth patterns and extreme but valid configs return
  valid outputs; random config values are either accepted or refused with ``ValueError``.

Examples are derandomized (reproducible in CI) and the whole module stays well under 60 s.
"""
from __future__ import annotations

import math
from types import SimpleNamespace
from typing import Any

from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
import numpy as np
import pytest
from sensor_msgs.msg import Image
from std_msgs.msg import Header
from support.encodings import RAW_ENCODINGS

from sdp_ros.messages import detections, image_io, label_images
from sdp_ros.messages.image_io import ImageConversionError
from sdp_ros.messages.sync import ApproximateTimeSynchronizer

pytestmark = pytest.mark.timeout(120)

FUZZ = settings(deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                       HealthCheck.large_base_example])

U32 = 2**32 - 1
# The reference table (not image_io.ENCODINGS) decides which encodings must decode, so an
# encoding dropped from the converter shows up as "refused" where "decoded" was expected.
ENCODING_NAMES = sorted(RAW_ENCODINGS) + ['', 'yuv422', 'BGR8', '32FC3', '64FC1', 'bgr8 ',
                                          '16SC1', 'nv12']
COLOUR_KINDS = ('bgr', 'rgb', 'bgra', 'rgba', 'mono', 'mono16')
DEPTH_KINDS = ('mono16', 'depth_mm', 'depth_m')


def _bpp(encoding: str) -> int:
    base, ch, _ = RAW_ENCODINGS.get(encoding, ('u1', 1, ''))
    return np.dtype(base).itemsize * ch


@st.composite
def image_fields(draw: Any) -> dict[str, Any]:
    """Fields of a plausible-to-hostile sensor_msgs/Image."""
    encoding = draw(st.sampled_from(ENCODING_NAMES))
    if draw(st.integers(0, 9)) == 0:  # occasionally absurd declared sizes
        height = draw(st.sampled_from([U32, 2**31, 10**6, 65536]))
        width = draw(st.sampled_from([U32, 2**31, 10**6, 1]))
    else:
        height, width = draw(st.integers(0, 12)), draw(st.integers(0, 12))
    row = width * _bpp(encoding)
    step = draw(st.one_of(st.just(row), st.integers(0, 3).map(lambda d: row + d),
                          st.integers(1, 3).map(lambda d: max(0, row - d)),
                          st.integers(0, U32)))
    step = min(step, U32)
    need = step * height
    n = draw(st.one_of(st.just(need), st.integers(0, 8).map(lambda d: max(0, need - d)),
                       st.integers(0, 16).map(lambda d: need + d), st.integers(0, 600)))
    n = min(n, 4096)
    data = draw(st.binary(min_size=n, max_size=n))
    return {'height': height, 'width': width, 'encoding': encoding, 'step': step,
            'is_bigendian': draw(st.integers(0, 1)), 'data': data}


def _image(fields: dict[str, Any]) -> Image:
    return Image(**fields)


def _array_problem(f: dict[str, Any]) -> str | None:
    """Why ``image_to_array`` must refuse ``f`` (a regex of its message); None: must decode."""
    enc, h, w, step, n = f['encoding'], f['height'], f['width'], f['step'], len(f['data'])
    if enc not in RAW_ENCODINGS:
        return f'unsupported encoding {enc!r}'
    if h == 0 or w == 0:
        return f'image has zero size {w}x{h}'
    if step < w * _bpp(enc):
        return rf'step {step} < width \* \d+ bytes per pixel'
    if n < step * h:
        return f'expected {step * h} bytes of data, got {n}'
    return None


def _reference_array(f: dict[str, Any]) -> np.ndarray:
    """Row by row from the bytes, the slow obvious way."""
    base, ch, _ = RAW_ENCODINGS[f['encoding']]
    dtype = np.dtype(base).newbyteorder('>' if f['is_bigendian'] else '<')
    row = f['width'] * _bpp(f['encoding'])
    rows = [np.frombuffer(f['data'][r * f['step']:r * f['step'] + row], dtype)
            for r in range(f['height'])]
    shape = (f['height'], f['width']) + ((ch,) if ch > 1 else ())
    return np.stack(rows).reshape(shape).astype(dtype.newbyteorder('='))


def _refused(fn: Any, msg: Any, problem: str) -> None:
    with pytest.raises(ImageConversionError, match=problem):
        fn(msg)


@settings(FUZZ, max_examples=400)
@given(fields=image_fields())
def test_converters_decode_valid_images_and_refuse_the_rest_with_the_reason(
        fields: dict[str, Any]) -> None:
    msg = _image(fields)
    h, w, enc = fields['height'], fields['width'], fields['encoding']
    problem = _array_problem(fields)
    kind = RAW_ENCODINGS.get(enc, ('', 0, ''))[2]
    if problem is not None:
        # A depth encoding is refused as colour, a non-depth one as depth, before geometry.
        _refused(image_io.image_to_array, msg, problem)
        _refused(image_io.image_to_bgr, msg,
                 'is depth, not colour' if kind in ('depth_mm', 'depth_m') else problem)
        _refused(image_io.image_to_depth_m, msg,
                 problem if kind in DEPTH_KINDS else 'is not a depth encoding')
        return
    raw = image_io.image_to_array(msg)
    np.testing.assert_array_equal(raw, _reference_array(fields))
    assert raw.dtype.isnative and not raw.flags.writeable
    if kind in COLOUR_KINDS or (kind.startswith('bayer') and h >= 2 and w >= 2):
        bgr = image_io.image_to_bgr(msg)
        assert bgr.shape == (h, w, 3) and bgr.dtype == np.uint8
        assert bgr.flags.c_contiguous and bgr.flags.writeable
    elif kind.startswith('bayer'):
        _refused(image_io.image_to_bgr, msg, 'too small to demosaic')
    else:
        _refused(image_io.image_to_bgr, msg, 'is depth, not colour')
    if kind in DEPTH_KINDS:
        depth = image_io.image_to_depth_m(msg)
        assert depth.shape == (h, w) and depth.dtype == np.float32
        with np.errstate(invalid='ignore'):
            assert not (depth <= 0).any() and not np.isinf(depth).any()
        cap = image_io.image_to_depth_m(msg, max_depth_m=1.5)
        with np.errstate(invalid='ignore'):
            assert not (cap > 1.5).any()
        np.testing.assert_array_equal(np.isnan(cap), np.isnan(depth) | (depth > 1.5))
    else:
        _refused(image_io.image_to_depth_m, msg, 'is not a depth encoding')


@settings(FUZZ, max_examples=250)
@given(fields=image_fields(),
       f=st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.just(500.0)),
       t=st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.just(-0.12)),
       min_d=st.floats(allow_nan=True, allow_infinity=True, width=32),
       cap=st.one_of(st.none(), st.floats(allow_nan=True, allow_infinity=True)))
def test_disparity_conversion_only_raises_image_conversion_error(
        fields: dict[str, Any], f: float, t: float, min_d: float, cap: float | None) -> None:
    msg = SimpleNamespace(header=Header(), image=_image(fields), f=f, t=t,
                          min_disparity=min_d)
    try:
        depth = image_io.disparity_to_depth_m(msg, max_depth_m=cap)
    except ImageConversionError:
        return
    assert depth.shape == (fields['height'], fields['width']) and depth.dtype == np.float32
    with np.errstate(invalid='ignore'):
        assert not (depth <= 0).any()


@settings(FUZZ, max_examples=150)
@given(height=st.one_of(st.integers(-5, 20), st.floats(0, 5), st.none(), st.text(max_size=2)),
       width=st.one_of(st.integers(-5, 20), st.booleans(), st.floats(0, 5)),
       step=st.one_of(st.integers(-100, 100), st.none()),
       data=st.one_of(st.binary(max_size=200), st.lists(st.integers(0, 255), max_size=50),
                      st.none(), st.integers(), st.text(max_size=5),
                      hnp.arrays(st.sampled_from([np.uint8, np.float32, np.int16]),
                                 st.integers(0, 40))),
       encoding=st.sampled_from(ENCODING_NAMES))
def test_converters_on_duck_typed_garbage(height: Any, width: Any, step: Any, data: Any,
                                          encoding: str) -> None:
    """Hand-built / foreign message objects (e.g. rosbags) with wrong field types."""
    msg = SimpleNamespace(height=height, width=width, step=step, data=data, encoding=encoding,
                          is_bigendian=0)
    for fn in (image_io.image_to_array, image_io.image_to_bgr, image_io.image_to_depth_m):
        try:
            fn(msg)
        except ImageConversionError:
            pass


@settings(FUZZ, max_examples=60)
@given(h=st.integers(1, 6), w=st.integers(1, 6), pad=st.integers(0, 5),
       encoding=st.sampled_from(['16UC1', 'mono16', '32FC1']), big=st.booleans(),
       seed=st.integers(0, 2**16))
def test_padded_and_byte_swapped_depth_decodes_exactly(h: int, w: int, pad: int,
                                                       encoding: str, big: bool,
                                                       seed: int) -> None:
    rng = np.random.default_rng(seed)
    if encoding == '32FC1':
        values = rng.uniform(0.1, 30, (h, w)).astype(np.float32)
        want = values
        dtype = np.dtype('>f4' if big else '<f4')
    else:
        values = rng.integers(1, 65535, (h, w)).astype(np.uint16)
        want = values.astype(np.float32) * np.float32(0.001)
        dtype = np.dtype('>u2' if big else '<u2')
    rows = values.astype(dtype).view(np.uint8).reshape(h, -1)
    data = np.hstack([rows, np.full((h, pad), 0x7F, np.uint8)]).tobytes()
    msg = Image(height=h, width=w, encoding=encoding, is_bigendian=int(big),
                step=w * dtype.itemsize + pad, data=data)
    np.testing.assert_array_equal(image_io.image_to_depth_m(msg), want)


# --------------------------------------------------------------------------- synchronizer


@settings(FUZZ, max_examples=200)
@given(events=st.lists(st.one_of(
    st.tuples(st.just('msg'), st.integers(0, 1), st.integers(-3000, 3000)),
    st.tuples(st.just('slop'), st.integers(0, 80), st.just(0)),
    st.tuples(st.just('jump'), st.integers(0, 1), st.integers(-30000, -1500))),
    max_size=120),
    queue_size=st.integers(1, 8), min_period_ms=st.sampled_from([0, 10, 33]))
def test_sync_with_slop_changes_and_jumps(events: list[tuple[str, int, int]], queue_size: int,
                                          min_period_ms: int) -> None:
    ms = 1_000_000
    sets: list[tuple[Any, ...]] = []
    limit = {'slop': 30 * ms}

    def cb(items: tuple[Any, ...]) -> None:
        stamps = [t for _, t, _ in items]
        assert max(stamps) - min(stamps) <= limit['slop']  # the slop in force when emitted
        sets.append(items)
    sync = ApproximateTimeSynchronizer(2, queue_size=queue_size, slop_s=0.03, callback=cb,
                                       min_period_s=min_period_ms / 1000)
    t = 10**6
    for i, (kind, a, b) in enumerate(events):
        if kind == 'slop':
            sync.slop_s = a / 1000
            limit['slop'] = a * ms
            continue
        if kind == 'jump':
            t += b
        else:
            t = max(0, t + b // 10)
        stream = a
        sync.add(stream, t * ms, (stream, t * ms, i))
        assert max(sync.queue_lengths()) <= queue_size
    ids = [i for items in sets for _, _, i in items]
    assert len(ids) == len(set(ids))
    s = sync.stats
    accounted = (2 * s['emitted'] + s['dropped_queue_full'] + s['dropped_unmatched']
                 + s['dropped_out_of_order'] + s['dropped_reset'] + sum(sync.queue_lengths()))
    assert accounted == s['received']


# --------------------------------------------------------------------------- detections


def _stamped(sec: int, nanosec: int, frame_id: str) -> Header:
    h = Header(frame_id=frame_id)
    h.stamp.sec, h.stamp.nanosec = sec, nanosec
    return h


_BOX = st.tuples(st.integers(-2**20, 2**20), st.integers(-2**20, 2**20),
                 st.integers(0, 2**20), st.integers(0, 2**20))


@settings(FUZZ, max_examples=200)
@given(boxes=st.lists(_BOX, max_size=20),
       scores=st.lists(st.floats(allow_nan=False, allow_infinity=False, width=64),
                       min_size=20, max_size=20),
       class_id=st.text(st.characters(codec='ascii', exclude_characters='\0'), max_size=12),
       sec=st.integers(0, 2**31 - 1), nanosec=st.integers(0, 10**9 - 1),
       frame_id=st.text(st.characters(codec='ascii', exclude_characters='\0'), max_size=20))
def test_detections_round_trip(boxes: list[tuple[int, int, int, int]], scores: list[float],
                               class_id: str, sec: int, nanosec: int, frame_id: str) -> None:
    items = [detections.Item(b, class_id, sc, str(k))
             for k, (b, sc) in enumerate(zip(boxes, scores, strict=False))]
    msg = detections.detection_array(_stamped(sec, nanosec, frame_id), items)
    assert msg.header.stamp.sec == sec and msg.header.stamp.nanosec == nanosec
    assert msg.header.frame_id == frame_id
    assert all(d.header == msg.header for d in msg.detections)
    back = detections.items_of(msg)
    assert back == items  # integer boxes exact through centre + size
    assert [detections.int_box(it.box) for it in back] == boxes


@st.composite
def masks_and_boxes(draw: Any) -> tuple[tuple[int, int], list[np.ndarray], list[Any]]:
    h, w = draw(st.integers(1, 24)), draw(st.integers(1, 24))
    n = draw(st.integers(0, 6))
    seed = draw(st.integers(0, 2**16))
    rng = np.random.default_rng(seed)
    masks, boxes = [], []
    for _ in range(n):
        m = rng.random((h, w)) < draw(st.sampled_from([0.05, 0.3, 0.9]))
        if not m.any():
            m[rng.integers(h), rng.integers(w)] = True
        ys, xs = np.nonzero(m)
        masks.append(m)
        boxes.append((int(xs.min()), int(ys.min()), int(xs.max() - xs.min() + 1),
                      int(ys.max() - ys.min() + 1)))
    return (h, w), masks, boxes


@settings(FUZZ, max_examples=150)
@given(data=masks_and_boxes())
def test_mask_atlas_and_label_image_give_back_every_mask(data: Any) -> None:
    shape, masks, boxes = data
    header = _stamped(3, 4, 'cam')
    msg = detections.detection_array(header, [
        detections.Item(b, 'M1', 1.0, str(k + 1)) for k, b in enumerate(boxes)])
    atlas = label_images.atlas_to_image(label_images.mask_atlas(masks, boxes), header)
    assert atlas.height == sum(b[3] for b in boxes)
    back = label_images.full_masks(msg, atlas, shape)
    assert len(back) == len(masks)
    for got, want in zip(back, masks, strict=True):
        np.testing.assert_array_equal(got, want)
    labels = label_images.label_image(masks, list(range(1, len(masks) + 1)), shape)
    covered = np.zeros(shape, bool)
    for k, m in enumerate(masks):
        assert (labels[m & ~covered] == k + 1).all()
        covered |= m
    assert (labels[~covered] == label_images.NO_LABEL).all()


@settings(FUZZ, max_examples=200)
@given(data=masks_and_boxes(), height=st.integers(0, 80), width=st.integers(0, 40),
       step=st.integers(0, 60), cut=st.integers(0, 100),
       encoding=st.sampled_from(['mono8', 'mono16', 'bgr8', '8UC1', 'nope']),
       restamp=st.booleans())
def test_decode_of_corrupted_atlas_only_raises_value_error(
        data: Any, height: int, width: int, step: int, cut: int, encoding: str,
        restamp: bool) -> None:
    shape, masks, boxes = data
    header = _stamped(3, 4, 'cam')
    msg = detections.detection_array(header, [
        detections.Item(b, 'M1', 1.0, str(k + 1)) for k, b in enumerate(boxes)])
    good = label_images.atlas_to_image(label_images.mask_atlas(masks, boxes), header)
    bad = Image(header=_stamped(3, 5 if restamp else 4, 'cam'), height=height, width=width,
                encoding=encoding, is_bigendian=0, step=step,
                data=bytes(good.data)[:max(0, len(good.data) - cut)])
    try:
        out = label_images.decode_mask_atlas(msg, bad)
    except ValueError:
        return
    assert [b for b, _ in out] == boxes
    assert all(m.shape == (b[3], b[2]) for b, m in out)


# --------------------------------------------------------------------------- core algorithms


@st.composite
def rgbd_frame(draw: Any, min_side: int = 8, max_side: int = 64) -> tuple[np.ndarray, np.ndarray]:
    """Small blocky colour image + depth with NaN / Inf / zero / negative patterns."""
    h, w = draw(st.integers(min_side, max_side)), draw(st.integers(min_side, max_side))
    seed = draw(st.integers(0, 2**16))
    rng = np.random.default_rng(seed)
    bh, bw = draw(st.integers(1, 6)), draw(st.integers(1, 6))
    blocks = rng.integers(0, 256, (bh, bw, 3), dtype=np.uint8)
    bgr = np.ascontiguousarray(
        np.repeat(np.repeat(blocks, -(-h // bh), 0), -(-w // bw), 1)[:h, :w])
    noise = draw(st.sampled_from([0, 4, 40]))
    if noise:
        bgr = np.clip(bgr.astype(np.int16) + rng.integers(-noise, noise + 1, bgr.shape), 0,
                      255).astype(np.uint8)
    dblocks = rng.uniform(0.2, 25.0, (bh, bw)).astype(np.float32)
    depth = np.ascontiguousarray(np.repeat(np.repeat(dblocks, -(-h // bh), 0), -(-w // bw),
                                           1)[:h, :w])
    pattern = draw(st.sampled_from(['none', 'all_nan', 'random_nan', 'rows', 'zeros', 'inf',
                                    'negative', 'constant', 'tiny', 'huge']))
    if pattern == 'all_nan':
        depth[:] = np.nan
    elif pattern == 'random_nan':
        depth[rng.random((h, w)) < draw(st.floats(0.05, 0.95))] = np.nan
    elif pattern == 'rows':
        depth[::2] = np.nan
    elif pattern == 'zeros':
        depth[rng.random((h, w)) < 0.5] = 0.0
    elif pattern == 'inf':
        depth[rng.random((h, w)) < 0.3] = np.inf
        depth[rng.random((h, w)) < 0.1] = -np.inf
    elif pattern == 'negative':
        depth[rng.random((h, w)) < 0.3] = -1.0
    elif pattern == 'constant':
        depth[:] = 2.0
    elif pattern == 'tiny':
        depth *= np.float32(1e-3)
    elif pattern == 'huge':
        depth *= np.float32(1e4)
    return bgr, depth


def _rect_ok(r: Any, h: int, w: int) -> bool:
    x, y, rw, rh = (int(v) for v in r)
    return 0 <= x and 0 <= y and rw >= 1 and rh >= 1 and x + rw <= w and y + rh <= h


@st.composite
def sdp_config_kwargs(draw: Any) -> dict[str, Any]:
    patch = draw(st.integers(1, 7))
    min_d = draw(st.sampled_from([1e-3, 0.3, 5.0]))
    return {
        'gamma': draw(st.sampled_from([None, 1, 2, 3, 8, 64])),
        'edge_threshold_m': draw(st.sampled_from([1e-6, 0.01, 0.5, 1e3])),
        'edge_mode': draw(st.sampled_from(['inverse', 'log', 'metric'])),
        'patch_size': patch,
        'rho': draw(st.integers(0, patch * patch - 1)),
        'min_height_px': draw(st.sampled_from([1, 4, 128, 10**6])),
        'min_width_px': draw(st.sampled_from([1, 4, 64, 10**6])),
        'margin_px': draw(st.sampled_from([0, 1, 50])),
        'min_depth_m': min_d,
        'max_depth_m': min_d + draw(st.sampled_from([1e-3, 20.0, 1e6])),
        'nan_policy': draw(st.sampled_from(['hybrid', 'inpaint', 'far'])),
        'far_hole_size': draw(st.sampled_from([1, 5, 100])),
        'recursive_split': draw(st.booleans()),
        'eq1_shifted_grid': draw(st.booleans()),
    }


@settings(FUZZ, max_examples=60)
@given(frame=rgbd_frame(), kw=sdp_config_kwargs())
def test_salient_depth_partitioning_fuzz(frame: tuple[np.ndarray, np.ndarray],
                                         kw: dict[str, Any]) -> None:
    from sdp_ros.algorithms.sdp import salient_depth_partitioning
    from sdp_ros.algorithms.sdp_config import SdpConfig
    _, depth = frame
    h, w = depth.shape
    rois = salient_depth_partitioning(depth.copy(), SdpConfig(**kw))
    assert all(_rect_ok(r, h, w) for r in rois), rois
    for i, a in enumerate(rois):  # non-overlapping
        for b in rois[i + 1:]:
            ox = min(a[0] + a[2], b[0] + b[2]) - max(a[0], b[0])
            oy = min(a[1] + a[3], b[1] + b[3]) - max(a[1], b[1])
            assert ox <= 0 or oy <= 0, (a, b)
    assert all(r[2] >= min(kw['min_width_px'], w) or r[2] >= kw['min_width_px'] for r in rois)


@settings(FUZZ, max_examples=40)
@given(frame=rgbd_frame(max_side=40),
       kw=st.fixed_dictionaries({
           'n_bins': st.sampled_from([2, 8, 64]),
           'phi': st.sampled_from([1e-6, 0.75, 1.0]),
           'alpha': st.sampled_from([0.0, 3.0, 100.0]),
           'beta': st.sampled_from([0.0, 1.5, 100.0]),
           'gamma': st.sampled_from([0.0, 2.5, 100.0]),
           'seg_k': st.sampled_from([1e-3, 150.0, 1e5]),
           'seg_sigma': st.sampled_from([0.0, 0.5, 20.0]),
           'seg_min_size': st.sampled_from([1, 20, 10**6]),
           'depth_weight': st.sampled_from([0.0, 1.0, 100.0]),
           'depth_sigma': st.sampled_from([0.0, 50.0]),
           'work_width': st.sampled_from([16, 160, 8192]),
           'min_region_area_frac': st.sampled_from([0.0, 0.003, 0.999]),
           'min_saliency': st.sampled_from([0.0, 0.3, 1.0]),
           'max_foci': st.sampled_from([0, 1, 1000]),
       }),
       variant=st.sampled_from(['full', 'rs_only', 'bd_only']), with_depth=st.booleans())
def test_compute_saliency_fuzz(frame: tuple[np.ndarray, np.ndarray], kw: dict[str, Any],
                               variant: str, with_depth: bool) -> None:
    from sdp_ros.algorithms.bd_saliency import BdConfig, compute_saliency
    bgr, depth = frame
    h, w = depth.shape
    cfg = BdConfig.variant(variant, **kw)
    res = compute_saliency(bgr, depth if with_depth else None, cfg)
    assert res.saliency.shape == (h, w) and np.isfinite(res.saliency).all()
    assert res.saliency.min() >= 0.0 and res.saliency.max() <= 1.0
    assert res.labels.shape == (h, w)
    assert len(res.attention) <= cfg.max_foci
    for rank, f in enumerate(res.attention, 1):
        assert f.rank == rank and 0.0 <= f.score <= 1.0
        assert _rect_ok(f.bbox_xywh, h, w)
        assert math.isfinite(f.centroid_xy[0]) and math.isfinite(f.centroid_xy[1])


@settings(FUZZ, max_examples=20)
@given(frame=rgbd_frame(min_side=8, max_side=64),
       method=st.sampled_from(['M1', 'M2', 'M3', 'M4']),
       ranking=st.sampled_from(['R1', 'R2', 'R3']),
       kw=st.fixed_dictionaries({
           'top_n': st.sampled_from([1, 50, 10**6]),
           'overlap': st.sampled_from([1e-6, 0.3, 1.0]),
           'felz_scale': st.sampled_from([1e-3, 0.25, 1.0]),
           'work_scale': st.sampled_from([1e-3, 0.25, 1.0]),
           'min_seed_saliency': st.sampled_from([0.0, 0.05, 0.999]),
           'max_seeds': st.sampled_from([1, 150]),
           'min_candidate_frac': st.sampled_from([0.0, 2e-4, 0.999]),
       }),
       f=st.sampled_from([1e-3, 50.0, 1e6]))
def test_discover_objects_fuzz(frame: tuple[np.ndarray, np.ndarray], method: str,
                               ranking: str, kw: dict[str, Any], f: float) -> None:
    from sdp_ros.algorithms.discovery import DiscoveryConfig, discover_objects
    bgr, depth = frame
    h, w = depth.shape
    cfg = DiscoveryConfig(method=method, ranking=ranking, **kw)
    res = discover_objects(bgr, depth, (f, f, (w - 1) / 2, (h - 1) / 2), cfg)
    assert res.saliency.shape == (h, w) and np.isfinite(res.saliency).all()
    assert len(res.candidates) <= cfg.top_n
    for rank, c in enumerate(res.candidates, 1):
        assert c.rank == rank
        assert c.mask.shape == (h, w) and c.mask.any()
        assert _rect_ok(c.bbox_xywh, h, w)
        assert math.isfinite(c.score)


def _field_values(cls: type) -> dict[str, Any]:
    """Type-correct but possibly invalid values (out of range, NaN, Inf, unknown choices)."""
    out: dict[str, Any] = {}
    floats = st.one_of(st.sampled_from([0.0, -0.0, -1.0, 1e-9, 0.5, 1.0, 1.5, 1e9, math.nan,
                                        math.inf, -math.inf]),
                       st.floats(-1e3, 1e3))
    for name in cls.__dataclass_fields__:  # type: ignore[attr-defined]
        default = getattr(cls(), name)
        if isinstance(default, bool):
            out[name] = st.booleans()
        elif isinstance(default, int) or name == 'gamma' and cls.__name__ == 'SdpConfig':
            out[name] = st.one_of(st.integers(-3, 70), st.sampled_from([10**6, 2**31]))
        elif isinstance(default, float):
            out[name] = floats
        elif isinstance(default, str):
            out[name] = st.sampled_from([default, '', 'M9', 'R7', 'bogus', 'far', 'log',
                                         'inpaint', 'M2', 'R1'])
        elif isinstance(default, tuple):
            out[name] = st.lists(floats, max_size=3).map(tuple)
    return out


def _tiny_frame() -> tuple[np.ndarray, np.ndarray]:
    bgr = np.zeros((16, 16, 3), np.uint8)
    bgr[4:12, 4:12] = (30, 200, 90)
    depth = np.full((16, 16), 3.0, np.float32)
    depth[4:12, 4:12] = 1.0
    depth[0, :] = np.nan
    return bgr, depth


def _config_test(cls: type, run: Any, max_examples: int) -> Any:
    fields = _field_values(cls)

    @settings(FUZZ, max_examples=max_examples)
    @given(values=st.fixed_dictionaries({}, optional=fields))
    def check(values: dict[str, Any]) -> None:
        assume(values)
        try:
            cfg = cls(**values)
        except ValueError:
            return  # refused: the documented behaviour
        run(cfg)  # accepted: must then work
    return check


def _run_sdp(cfg: Any) -> None:
    from sdp_ros.algorithms.sdp import salient_depth_partitioning
    _, depth = _tiny_frame()
    rois = salient_depth_partitioning(depth, cfg)
    assert all(_rect_ok(r, 16, 16) for r in rois)


def _run_bd(cfg: Any) -> None:
    from sdp_ros.algorithms.bd_saliency import compute_saliency
    bgr, depth = _tiny_frame()
    res = compute_saliency(bgr, depth, cfg)
    assert np.isfinite(res.saliency).all(), cfg
    assert all(math.isfinite(f.score) for f in res.attention), cfg


def _run_discovery(cfg: Any) -> None:
    from sdp_ros.algorithms.discovery import discover_objects
    bgr, depth = _tiny_frame()
    res = discover_objects(bgr, depth, (20.0, 20.0, 7.5, 7.5), cfg)
    assert np.isfinite(res.saliency).all(), cfg
    assert all(math.isfinite(c.score) for c in res.candidates), cfg


def test_sdp_config_refused_with_value_error_or_works() -> None:
    from sdp_ros.algorithms.sdp_config import SdpConfig
    _config_test(SdpConfig, _run_sdp, 150)()


def test_bd_config_refused_with_value_error_or_works() -> None:
    from sdp_ros.algorithms.bd_saliency import BdConfig
    _config_test(BdConfig, _run_bd, 150)()


def test_discovery_config_refused_with_value_error_or_works() -> None:
    from sdp_ros.algorithms.discovery import DiscoveryConfig
    _config_test(DiscoveryConfig, _run_discovery, 60)()


def _peak_mb(fn: Any) -> float:
    import tracemalloc
    tracemalloc.start()
    try:
        fn()
        return tracemalloc.get_traced_memory()[1] / 2**20
    finally:
        tracemalloc.stop()


def test_color_distance_matrix_memory_is_bounded() -> None:
    """Eq. 2 over all region pairs must not build a (K, K, 3) array of all delegated colours:
    a textured 160x120 working image has K ~ 11000 (3 GB, 40 s per frame)."""
    from sdp_ros.algorithms.bd_saliency import ColorDelegation, color_distance_matrix
    rng = np.random.default_rng(0)
    k, r = 4000, 100
    region = np.sort(rng.integers(0, r, k))
    deleg = ColorDelegation(region=region, color=rng.random((k, 3)), freq=rng.random(k) / 40,
                            bin=rng.integers(0, 512, k))
    out: dict[str, np.ndarray] = {}
    peak = _peak_mb(lambda: out.setdefault('dc', color_distance_matrix(deleg, r)))
    dc = out['dc']
    # Spot-check Eq. 2 for one pair against the definition.
    i, j = int(region[0]), int(region[-1])
    ci, cj = deleg.color[region == i], deleg.color[region == j]
    fi, fj = deleg.freq[region == i], deleg.freq[region == j]
    want = (fi[:, None] * fj[None, :]
            * np.linalg.norm(ci[:, None, :] - cj[None, :, :], axis=2)).sum()
    assert dc[i, j] == pytest.approx(want, rel=1e-9)
    assert peak < 200, f'{peak:.0f} MB for {k} delegated colours'
