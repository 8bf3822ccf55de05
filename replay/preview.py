"""A frame with its ground truth drawn on it: the README's picture and a quick visual check."""

from __future__ import annotations

import cv2
import numpy as np

from pipeline.types import Frame
from replay.palette import target_colour_bgr


def draw_truth(frame: Frame) -> np.ndarray:
    """A copy of the frame with every ground-truth box (in its target's console colour), its id
    (on a dark tag, as the console labels them) and its velocity one second ahead (white arrow)
    drawn; the triangle is home."""
    img = frame.image.copy()
    for t in frame.truth or ():
        b = t.box
        p0 = (round(b.x), round(b.y))
        p1 = (round(b.x + b.w), round(b.y + b.h))
        cv2.rectangle(img, p0, p1, target_colour_bgr(t.target_id), 1, cv2.LINE_AA)
        cx, cy = b.center
        tip = (round(cx + t.velocity_px[0]), round(cy + t.velocity_px[1]))  # one second ahead
        cv2.arrowedLine(img, (round(cx), round(cy)), tip, (255, 255, 255), 1, cv2.LINE_AA, 0, 0.25)
        _tag(img, str(t.target_id), p0, target_colour_bgr(t.target_id))
    home = frame.georef.to_pixel(np.zeros(2))
    cv2.drawMarker(img, (round(home[0]), round(home[1])), (255, 255, 255), cv2.MARKER_TRIANGLE_UP,
                   14, 2)  # fmt: skip
    return img


def _tag(img: np.ndarray, text: str, corner: tuple[int, int], colour: tuple[int, int, int]) -> None:
    """`text` in `colour` on a dark box just above `corner` (a box's top-left)."""
    font, scale = cv2.FONT_HERSHEY_SIMPLEX, 0.45
    (w, h), base = cv2.getTextSize(text, font, scale, 1)
    x, y = corner[0], max(h + base + 1, corner[1] - 2)
    cv2.rectangle(img, (x - 1, y - h - base), (x + w + 1, y + 1), (20, 20, 20), -1)
    cv2.putText(img, text, (x, y - base + 1), font, scale, colour, 1, cv2.LINE_AA)
