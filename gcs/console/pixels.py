"""The pixel painter: the frame at the terminal's pixel resolution with the overlay drawn on it.

For the Kitty and Sixel graphics protocols the video pane hands the terminal a real picture
instead of half-block cells. The marks are the cell painter's (`overlay.Overlay`), drawn with
the same OpenCV primitives, only thicker and with Hershey-font labels where cells had text.
"""

from __future__ import annotations

import cv2
import numpy as np

from gcs.console import render
from gcs.console.overlay import Overlay, Placement
from gcs.console.render import Rgb

SHADOW: Rgb = (0, 0, 0)
FONT = cv2.FONT_HERSHEY_SIMPLEX


def paint(
    image_bgr: np.ndarray, marks: Overlay, width: int, height: int
) -> tuple[np.ndarray, Placement]:
    """An RGB `height` x `width` picture: the letterboxed frame with `marks` over it."""
    out = np.empty((max(0, height), max(0, width), 3), np.uint8)
    out[:] = render.BACKGROUND
    ih, iw = image_bgr.shape[:2]
    place = Placement(*render.letterbox(iw, ih, width, height), iw, ih)
    if place.w == 0:
        return out, place
    out[place.y0 : place.y0 + place.h, place.x0 : place.x0 + place.w] = render.downsample(
        image_bgr, place.w, place.h
    )
    px = place.to_surface
    t = max(1, round(place.w / 400))  # lines ~2 px on a 640-px-wide picture
    font = max(0.35, place.h / 1000)
    if len(marks.path):
        render.polyline(out, px(marks.path), render.PATH, thickness=t)
    for m in marks.marks:
        if m.box is not None:
            x0, y0, x1, y1 = px(np.reshape(m.box, (2, 2))).ravel()
            render.rect(out, (x0, y0, x1, y1), m.colour, dashed=m.lost, thickness=t, dash=4 * t)
            _label(out, x0, y0 - 3 * t, f"{m.target_id}" + ("?" if m.lost else ""), m.colour, font)
            if m.visited:
                _tick(out, x0 + _text_width(m.tag[:-1], font) + 2 * t, y0 - 3 * t, font, m.colour)
        if m.intercept is not None:
            ix, iy = px((m.intercept.x, m.intercept.y))
            render.cross(out, ix, iy, m.colour, r=4 * t, thickness=t)
            _label(out, ix + 5 * t, iy + 4 * t, f"#{m.intercept.order}", render.PATH, font)
    hx, hy = px(marks.home)
    _label(out, hx - 4 * t, hy + 4 * t, "H", render.PATH, font)
    dx, dy = px(marks.drone)
    _diamond(out, dx, dy, 5 * t)
    if marks.selection is not None:
        x0, y0, x1, y1 = px(np.reshape(marks.selection, (2, 2))).ravel()
        render.rect(out, (x0, y0, x1, y1), render.SELECTION, thickness=t)
    return out, place


def _ok(*values: float) -> bool:
    return bool(np.isfinite(values).all()) and max(abs(v) for v in values) < 1e5


def _text_width(text: str, font: float) -> int:
    return cv2.getTextSize(text, FONT, font, 1)[0][0]


def _label(out: np.ndarray, x: float, y: float, text: str, colour: Rgb, font: float) -> None:
    """Text with its baseline at (x, y), outlined in black to read on any terrain."""
    if not _ok(x, y):
        return
    org = (round(x), round(y))
    cv2.putText(out, text, org, FONT, font, SHADOW, 3, cv2.LINE_AA)
    cv2.putText(out, text, org, FONT, font, colour, 1, cv2.LINE_AA)


def _tick(out: np.ndarray, x: float, y: float, font: float, colour: Rgb) -> None:
    """The visited mark after an id (the Hershey font has no ✓)."""
    s = 20 * font
    points = np.array([[x, y - 0.4 * s], [x + 0.3 * s, y], [x + 0.8 * s, y - 0.8 * s]])
    render.polyline(out, points, SHADOW, thickness=3)
    render.polyline(out, points, colour, thickness=1)


def _diamond(out: np.ndarray, x: float, y: float, r: int) -> None:
    """The drone: a filled white diamond with a dark rim."""
    if not _ok(x, y):
        return
    pts = np.round([[x, y - r], [x + r, y], [x, y + r], [x - r, y]]).astype(np.int32)
    cv2.fillPoly(out, [pts], render.DRONE)
    cv2.polylines(out, [pts], True, SHADOW, 1, cv2.LINE_AA)
