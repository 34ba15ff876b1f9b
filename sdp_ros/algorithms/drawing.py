"""Outlined text for debug overlays and figures: readable on any background.

The nodes' debug overlays and the evaluation figures label regions with short strings (ranks,
ROI indices, focus ids) drawn on top of arbitrary image content. A label is written twice with
:func:`cv2.putText` at the same origin: first thicker in an outline colour, then in its own
colour, so it stays legible on both dark and bright pixels. One helper keeps every overlay's
labels the same (font, anti-aliasing, draw order). Pure OpenCV, no rclpy.
"""
from __future__ import annotations

import cv2
import numpy as np

__all__ = ['outlined_text']

Colour = tuple[int, int, int]


def outlined_text(img: np.ndarray, text: str, org: tuple[int, int], scale: float,
                  colour: Colour, thickness: int, *, outline: Colour = (0, 0, 0),
                  outline_px: int = 2, font: int = cv2.FONT_HERSHEY_SIMPLEX) -> np.ndarray:
    """Draw ``text`` in ``colour`` over a thicker copy of itself in ``outline``, in place.

    Parameters
    ----------
    img : ndarray, shape (H, W, 3), uint8
        Image drawn on (modified in place).
    text : str
        The label.
    org : (int, int)
        Bottom-left corner of the text, pixels (``cv2.putText``'s origin).
    scale : float
        Font scale (``cv2.putText``'s ``fontScale``).
    colour : (int, int, int)
        Text colour, BGR.
    thickness : int
        Stroke thickness of the text, pixels.
    outline : (int, int, int)
        Outline colour, BGR.
    outline_px : int
        The outline stroke is ``thickness + outline_px`` pixels thick.
    font : int
        OpenCV Hershey font id.

    Returns
    -------
    ndarray
        ``img`` itself.
    """
    cv2.putText(img, text, org, font, scale, outline, thickness + outline_px, cv2.LINE_AA)
    cv2.putText(img, text, org, font, scale, colour, thickness, cv2.LINE_AA)
    return img
