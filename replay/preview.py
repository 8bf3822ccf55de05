"""A frame with its ground truth drawn on it: the README's picture and a quick visual check."""

from __future__ import annotations

import cv2
import numpy as np

from pipeline.types import Frame


def draw_truth(frame: Frame) -> np.ndarray:
    """A copy of the frame with every ground-truth box, its id and its velocity drawn."""
    img = frame.image.copy()
    for t in frame.truth or ():
        b = t.box
        p0 = (round(b.x), round(b.y))
        p1 = (round(b.x + b.w), round(b.y + b.h))
        cv2.rectangle(img, p0, p1, (0, 0, 255), 1, cv2.LINE_AA)
        cx, cy = b.center
        tip = (round(cx + t.velocity_px[0]), round(cy + t.velocity_px[1]))  # one second ahead
        cv2.arrowedLine(img, (round(cx), round(cy)), tip, (0, 255, 255), 1, cv2.LINE_AA, 0, 0.25)
        cv2.putText(img, str(t.target_id), (p0[0], p0[1] - 3), cv2.FONT_HERSHEY_SIMPLEX, 0.4,
                    (255, 255, 255), 1, cv2.LINE_AA)  # fmt: skip
    home = frame.georef.to_pixel(np.zeros(2))
    cv2.drawMarker(img, (round(home[0]), round(home[1])), (255, 255, 255), cv2.MARKER_TRIANGLE_UP,
                   14, 2)  # fmt: skip
    return img
