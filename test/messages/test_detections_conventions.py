"""vision_msgs boxes as other producers write them: float centres and sizes.

The module rule (:mod:`sdp_ros.messages.detections`): a box's pixel-edge coordinates are
``x = center.x - size_x / 2`` .. ``x + size_x``; a float box becomes the integer box whose
edges are the nearest pixel edges. Checked edge by edge on both sides of the rounding point,
and round-tripped through messages; rotated or negative boxes are refused.
"""
from __future__ import annotations

import numpy as np
import pytest
from std_msgs.msg import Header
from vision_msgs.msg import BoundingBox2D, Detection2D, Detection2DArray

from sdp_ros.messages import detections


def det(cx: float, cy: float, w: float, h: float, theta: float = 0.0) -> Detection2D:
    b = BoundingBox2D(size_x=w, size_y=h)
    b.center.position.x, b.center.position.y, b.center.theta = cx, cy, theta
    return Detection2D(bbox=b, id='0')


@pytest.mark.parametrize('box, want', [
    ((10.4, 20.0, 30.0, 40.0), (10, 20, 30, 40)),  # left edge down
    ((10.6, 20.0, 30.0, 40.0), (11, 20, 30, 40)),  # left edge up (the right edge stays)
    ((10.0, 20.4, 30.0, 40.0), (10, 20, 30, 40)),  # top
    ((10.0, 20.6, 30.0, 40.0), (10, 21, 30, 40)),
    ((10.0, 20.0, 30.4, 40.0), (10, 20, 30, 40)),  # right edge
    ((10.0, 20.0, 30.6, 40.0), (10, 20, 31, 40)),
    ((10.0, 20.0, 30.0, 40.4), (10, 20, 30, 40)),  # bottom edge
    ((10.0, 20.0, 30.0, 40.6), (10, 20, 30, 41)),
    ((10.3, 20.3, 30.3, 40.3), (10, 20, 31, 41)),  # edges 40.6, 60.6: the size is not rounded
    ((-2.7, -0.2, 5.0, 3.0), (-3, 0, 5, 3)),  # negative coordinates
])
def test_int_box_rounds_each_edge(box: tuple[float, ...], want: tuple[int, ...]) -> None:
    assert detections.int_box(box) == want
    x, y, w, h = box
    d = det(x + w / 2, y + h / 2, w, h)  # as a producer writes it: centre + size
    got = detections.box_xywh(d)
    assert got == pytest.approx(box, abs=1e-9)
    assert detections.int_box(got) == want


def test_integer_boxes_round_trip_exactly() -> None:
    items = [detections.Item((3, 4, 5, 6), 'roi', 1.0, '0'),
             detections.Item((0, 0, 1, 1), 'roi', 0.5, '1')]
    msg = detections.detection_array(None, items)
    assert [detections.int_box(detections.box_xywh(d)) for d in msg.detections] == \
        [(3, 4, 5, 6), (0, 0, 1, 1)]
    assert [(d.bbox.center.position.x, d.bbox.center.position.y) for d in msg.detections] == \
        [(5.5, 7.0), (0.5, 0.5)]
    assert detections.boxes_xywh(msg).tolist() == [[3, 4, 5, 6], [0, 0, 1, 1]]
    assert [it.id for it in detections.items_of(msg)] == ['0', '1']


def test_rotated_negative_and_empty_boxes() -> None:
    with pytest.raises(detections.DetectionError, match='rotated'):
        detections.box_xywh(det(5, 5, 2, 2, theta=0.1))
    with pytest.raises(detections.DetectionError, match='negative'):
        detections.box_xywh(det(5, 5, -1, 2))
    with pytest.raises(detections.DetectionError):
        detections.detection(None, (0, 0, -1, 2), 'x', 1.0, '0')
    assert detections.box_xywh(det(5, 5, 0, 0)) == (5, 5, 0, 0)
    with pytest.raises(detections.DetectionError, match='no results'):
        detections.items_of(Detection2DArray(detections=[det(1, 1, 1, 1)]))


def test_items_round_trip_with_header_class_score_and_empty_sides() -> None:
    head = Header(frame_id='cam')
    head.stamp.sec, head.stamp.nanosec = 3, 7
    items = [detections.Item((1.5, 2.0, 0.0, 4.0), 'person', 0.25, '7'),
             detections.Item((0.0, 0.0, 3.0, 0.0), 'roi', -1.5, 'a')]
    msg = detections.detection_array(head, items)
    assert msg.header == head and msg.header is not head
    assert all(d.header == head and d.header is not head for d in msg.detections)
    assert detections.items_of(msg) == items  # zero width / height are boxes too
    assert [d.results[0].hypothesis.class_id for d in msg.detections] == ['person', 'roi']
    boxes = detections.boxes_xywh(msg)
    assert boxes.dtype == np.float64 and boxes.tolist() == [[1.5, 2, 0, 4], [0, 0, 3, 0]]
    assert detections.boxes_xywh(Detection2DArray()).shape == (0, 4)
    with pytest.raises(detections.DetectionError, match='>= 0'):
        detections.detection(None, (0, 0, 1, -0.5), 'x', 1.0, '0')
