"""CropAssembler and paste_crops: sdp_node's ROI list, crop images and crop camera infos
grouped into frames by stamp (completeness rule, drops by reason, late messages)."""
from __future__ import annotations

from builtin_interfaces.msg import Time
import numpy as np
from std_msgs.msg import Header
from vision_msgs.msg import Detection2DArray

from sdp_ros.algorithms.camera import Intrinsics
from sdp_ros.messages import camera_info, detections, image_io
from sdp_ros.messages.crops import CropAssembler, CropFrame, paste_crops
from sdp_ros.messages.stamps import stamp_ns

BGR = np.random.default_rng(0).integers(0, 255, (60, 80, 3), dtype=np.uint8)
INTR = Intrinsics(50.0, 50.0, 40.0, 30.0, 80, 60, 'cam')
ROIS = [(0, 0, 20, 30), (30, 10, 40, 50)]


def _msgs(stamp: int, rois: list[tuple[int, int, int, int]], bgr: np.ndarray = BGR
          ) -> tuple[Detection2DArray, list[tuple]]:
    """sdp_node's messages of one frame: ``(ROI list, [(crop image, crop info), ...])``."""
    header = Header(stamp=Time(sec=stamp // 10**9, nanosec=stamp % 10**9), frame_id='cam')
    table = detections.detection_array(
        header, [detections.Item(r, 'roi', 1.0, str(k)) for k, r in enumerate(rois)])
    full_h, full_w = bgr.shape[:2]
    pairs = [(image_io.bgr_to_image(np.ascontiguousarray(bgr[y:y + h, x:x + w]), header),
              camera_info.crop_camera_info(INTR, header, x, y, w, h, full_w, full_h))
             for x, y, w, h in rois]
    return table, pairs


def _feed_all(asm: CropAssembler, stamp: int, rois) -> list[CropFrame]:
    table, pairs = _msgs(stamp, rois)
    done = asm.add_rois(table)
    for img, info in pairs:
        done += asm.add_image(img) + asm.add_info(info)
    return done


def test_stamp_ns_is_exact_integer_nanoseconds() -> None:
    h = Header(stamp=Time(sec=1_700_000_000, nanosec=999_999_999))
    assert stamp_ns(h) == 1_700_000_000_999_999_999


def test_crop_assembler_groups_by_stamp_and_drops_incomplete() -> None:
    now = [0.0]
    asm = CropAssembler(timeout_s=1.0, max_pending=3, clock=lambda: now[0])
    # Frame 1: crops before the ROI list, infos before images.
    table1, msgs = _msgs(1_000, ROIS)
    for _, info in msgs:
        assert asm.add_info(info) == []
    assert asm.add_image(msgs[1][0]) == []
    assert asm.add_image(msgs[0][0]) == []
    done = asm.add_rois(table1)
    assert len(done) == 1
    f = done[0]
    assert isinstance(f, CropFrame) and (f.width, f.height) == (80, 60)
    assert f.rois == ROIS and stamp_ns(f.header) == 1_000 and f.header.frame_id == 'cam'
    canvas = paste_crops(f)
    for x, y, w, h in ROIS:
        np.testing.assert_array_equal(canvas[y:y + h, x:x + w], BGR[y:y + h, x:x + w])
    assert canvas[0:10, 21:29].sum() == 0  # between the crops: black
    # Late duplicate of a finished frame is ignored.
    assert asm.add_image(msgs[0][0]) == [] and asm.stats['late_messages'] == 1
    # Empty ROI list: complete at once.
    z = asm.add_rois(_msgs(2_000, [])[0])
    assert len(z) == 1 and z[0].rois == [] and z[0].crops == []
    assert z[0].camera_info is None and (z[0].width, z[0].height) == (0, 0)
    # Frame 3 incomplete (one crop missing), frame 4 completes -> 3 dropped as superseded.
    table3, m3 = _msgs(3_000, ROIS)
    asm.add_rois(table3)
    asm.add_image(m3[0][0])
    asm.add_info(m3[0][1])
    # An empty ROI list may overtake frame 3's crops (other topic): it completes, 3 stays.
    assert len(asm.add_rois(_msgs(3_500, [])[0])) == 1
    assert asm.pending() == 1
    table4, m4 = _msgs(4_000, ROIS[:1])
    asm.add_rois(table4)
    asm.add_image(m4[0][0])
    assert len(asm.add_info(m4[0][1])) == 1
    assert asm.stats['dropped_incomplete_superseded'] == 1 and asm.pending() == 0
    # Frame 5 never completes -> dropped by the timeout.
    asm.add_rois(_msgs(5_000, ROIS)[0])
    now[0] = 0.5
    assert asm.expire() == 0
    now[0] = 2.0
    assert asm.expire() == 1 and asm.stats['dropped_incomplete_timeout'] == 1
    # Overflow: more than max_pending incomplete frames -> the oldest goes.
    for k in range(5):
        asm.add_rois(_msgs(10_000 + k, ROIS)[0])
    assert asm.pending() == 3 and asm.stats['dropped_incomplete_overflow'] == 2
    # Crops that do not match the ROI boxes -> dropped as a mismatch.
    asm2 = CropAssembler()
    table9, right = _msgs(9_000_000, ROIS[:1])
    wrong = _msgs(9_000_000, ROIS[1:])[1][0]
    asm2.add_rois(table9)
    asm2.add_image(wrong[0])
    asm2.add_info(wrong[1])
    asm2.add_info(right[0][1])
    assert asm2.stats['dropped_mismatch'] == 1 and asm2.pending() == 0
    assert asm.stats['complete'] == 4


def test_complete_only_with_every_image_and_info() -> None:
    asm = CropAssembler()
    table, pairs = _msgs(7_000, ROIS)
    assert asm.add_rois(table) == []
    assert asm.add_image(pairs[0][0]) == [] and asm.add_info(pairs[0][1]) == []
    assert asm.add_image(pairs[1][0]) == []  # second info still missing
    assert asm.pending() == 1 and asm.stats['complete'] == 0
    done = asm.add_info(pairs[1][1])
    assert len(done) == 1 and asm.pending() == 0 and asm.stats['complete'] == 1
    # crops are paired with the infos by size, in the infos' order
    assert [c.shape[:2] for c in done[0].crops] == [(30, 20), (50, 40)]
    assert done[0].camera_info is not None and done[0].camera_info.width == 80


def test_images_pair_with_infos_by_size_whatever_the_arrival_order() -> None:
    asm = CropAssembler()
    table, pairs = _msgs(8_000, ROIS)
    asm.add_info(pairs[1][1])
    asm.add_info(pairs[0][1])
    asm.add_image(pairs[0][0])
    asm.add_image(pairs[1][0])
    (f,) = asm.add_rois(table)
    assert f.rois == [ROIS[1], ROIS[0]]  # the infos' arrival order
    for (x, y, w, h), crop in zip(f.rois, f.crops, strict=True):
        np.testing.assert_array_equal(crop, BGR[y:y + h, x:x + w])
    np.testing.assert_array_equal(paste_crops(f)[10:60, 30:70], BGR[10:60, 30:70])


def test_out_of_order_frames() -> None:
    asm = CropAssembler()
    table1, pairs1 = _msgs(1_000, ROIS[:1])
    asm.add_rois(table1)  # frame 1 waits for its crop
    assert len(_feed_all(asm, 2_000, ROIS[:1])) == 1  # frame 2 completes first
    assert asm.stats['dropped_incomplete_superseded'] == 1 and asm.pending() == 0
    # frame 1's crop arriving now is late, not a new frame
    assert asm.add_image(pairs1[0][0]) == [] and asm.add_info(pairs1[0][1]) == []
    assert asm.stats['late_messages'] == 2 and asm.pending() == 0
    # an older frame's messages arriving after a newer one's first message: both complete
    t5, p5 = _msgs(5_000, ROIS[:1])
    t4, p4 = _msgs(4_000, ROIS[:1])
    asm.add_rois(t5)
    asm.add_rois(t4)
    assert len(asm.add_image(p4[0][0]) + asm.add_info(p4[0][1])) == 1
    assert asm.pending() == 1  # frame 5 is newer: not superseded by 4
    assert len(asm.add_image(p5[0][0]) + asm.add_info(p5[0][1])) == 1
    assert asm.stats['complete'] == 3


def test_overflow_drops_the_oldest_stamp_not_the_first_seen() -> None:
    asm = CropAssembler(max_pending=2)
    for stamp in (3_000, 1_000, 2_000):  # 1_000 is the oldest stamp
        asm.add_rois(_msgs(stamp, ROIS)[0])
    assert asm.pending() == 2 and asm.stats['dropped_incomplete_overflow'] == 1
    assert asm.add_rois(_msgs(1_000, ROIS)[0]) == [] and asm.stats['late_messages'] == 1
    assert asm.pending() == 2


def test_timeout_counts_from_the_first_message_and_follows_timeout_s() -> None:
    now = [10.0]
    asm = CropAssembler(timeout_s=1.0, clock=lambda: now[0])
    table, pairs = _msgs(1_000, ROIS)
    asm.add_image(pairs[0][0])  # first message at t = 10
    now[0] = 10.9
    asm.add_rois(table)
    now[0] = 11.0
    assert asm.expire() == 0  # exactly timeout_s old: kept
    asm.timeout_s = 0.5
    assert asm.expire() == 1 and asm.stats['dropped_incomplete_timeout'] == 1
    assert asm.add_info(pairs[0][1]) == [] and asm.stats['late_messages'] == 1


def test_duplicate_crop_drops_the_frame_as_mismatch() -> None:
    asm = CropAssembler()
    table, pairs = _msgs(1_000, ROIS[:1])
    asm.add_rois(table)
    asm.add_image(pairs[0][0])
    asm.add_image(pairs[0][0])  # the same crop twice
    assert asm.add_info(pairs[0][1]) == []
    assert asm.stats['dropped_mismatch'] == 1 and asm.pending() == 0
    assert asm.stats['complete'] == 0
    # a duplicated camera info instead: the frame waits, then a third info is a mismatch
    table2, pairs2 = _msgs(2_000, ROIS)
    asm.add_rois(table2)
    for img, _ in pairs2:
        asm.add_image(img)
    asm.add_info(pairs2[0][1])
    assert asm.add_info(pairs2[0][1]) == [] and asm.pending() == 1
    asm.add_info(pairs2[1][1])
    assert asm.stats['dropped_mismatch'] == 2 and asm.pending() == 0


def test_unknown_camera_size_is_the_crops_extent() -> None:
    asm = CropAssembler()
    table, pairs = _msgs(1_000, ROIS)
    asm.add_rois(table)
    for img, info in pairs:
        info.width = info.height = 0
        asm.add_image(img)
        done = asm.add_info(info)
    (f,) = done
    assert (f.width, f.height) == (70, 60)
    assert paste_crops(f).shape == (60, 70, 3)


def test_paste_crops_clips_to_the_canvas() -> None:
    crop = np.full((10, 10, 3), 7, np.uint8)
    f = CropFrame(Header(), 12, 8, [(5, 3, 10, 10)], [crop], None)
    canvas = paste_crops(f)
    assert canvas.shape == (8, 12, 3)
    assert (canvas[3:, 5:] == 7).all() and canvas[:3].sum() == 0 and canvas[:, :5].sum() == 0
    assert paste_crops(CropFrame(Header(), 0, 0, [], [], None)).shape == (1, 1, 3)
