"""outlined_text: the two putText strokes (outline, then text) every overlay label uses."""
from __future__ import annotations

import cv2
import numpy as np

from sdp_ros.algorithms.drawing import outlined_text


def _canvas() -> np.ndarray:
    return np.full((60, 120, 3), 100, np.uint8)


def test_outlined_text_is_outline_stroke_then_text_stroke() -> None:
    want = _canvas()
    cv2.putText(want, '12', (10, 40), cv2.FONT_HERSHEY_SIMPLEX, 1.0, (255, 255, 255), 5,
                cv2.LINE_AA)
    cv2.putText(want, '12', (10, 40), cv2.FONT_HERSHEY_SIMPLEX, 1.0, (0, 0, 255), 2,
                cv2.LINE_AA)
    got = _canvas()
    assert outlined_text(got, '12', (10, 40), 1.0, (0, 0, 255), 2, outline=(255, 255, 255),
                         outline_px=3) is got
    np.testing.assert_array_equal(got, want)


def test_default_outline_is_black_and_two_px_thicker() -> None:
    want = _canvas()
    cv2.putText(want, '#7', (5, 30), cv2.FONT_HERSHEY_PLAIN, 0.6, (0, 0, 0), 3, cv2.LINE_AA)
    cv2.putText(want, '#7', (5, 30), cv2.FONT_HERSHEY_PLAIN, 0.6, (0, 220, 255), 1,
                cv2.LINE_AA)
    got = outlined_text(_canvas(), '#7', (5, 30), 0.6, (0, 220, 255), 1,
                        font=cv2.FONT_HERSHEY_PLAIN)
    np.testing.assert_array_equal(got, want)


def test_text_colour_inside_and_outline_around_it() -> None:
    img = outlined_text(_canvas(), '8', (30, 45), 1.2, (0, 255, 0), 2, outline_px=4)
    green = (img == (0, 255, 0)).all(axis=2)
    black = (img == (0, 0, 0)).all(axis=2)
    assert green.sum() > 20 and black.sum() > 20
    # the outline surrounds the text: no text pixel touches the untouched background
    grown = cv2.dilate(green.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
    assert not (grown & (img == 100).all(axis=2)).any()
