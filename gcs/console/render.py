"""Pictures in a terminal: a pixel canvas drawn as half-block cells in true colour.

Each terminal cell shows two stacked pixels: the upper one as the foreground of "▀", the lower
one as its background, so a cell is (about) square-pixelled. The video and the map both paint
into a `Canvas` (an RGB array two pixel rows per cell row, drawn on with OpenCV) plus text labels
on cells, and turn it into Textual `Strip`s. Colours are quantised to 5 bits a channel, which
lets runs of equal cells merge into one segment and keeps the style cache small.
"""

from __future__ import annotations

import cv2
import numpy as np
from rich.color import Color
from rich.segment import Segment
from rich.style import Style
from textual.strip import Strip

from replay.palette import Rgb, target_colour

__all__ = ["Rgb", "target_colour"]  # the console's colours are every output's (replay.palette)

UPPER_HALF = "▀"
_STYLE_CACHE: dict[tuple[int, int, int], Style] = {}
_CACHE_LIMIT = 65536

LOST: Rgb = (255, 60, 0)
DIM: Rgb = (140, 140, 140)
DRONE: Rgb = (255, 255, 255)
PATH: Rgb = (255, 220, 0)
SELECTION: Rgb = (255, 255, 255)
BACKGROUND: Rgb = (12, 12, 16)  # around the letterboxed video


def _style(fg: int, bg: int, bold: bool = False) -> Style:
    """Cached style for packed 0xRRGGBB colours."""
    key = (fg, bg, bold)
    style = _STYLE_CACHE.get(key)
    if style is None:
        if len(_STYLE_CACHE) >= _CACHE_LIMIT:
            _STYLE_CACHE.clear()
        style = Style(
            color=Color.from_rgb(fg >> 16, (fg >> 8) & 255, fg & 255),
            bgcolor=Color.from_rgb(bg >> 16, (bg >> 8) & 255, bg & 255),
            bold=bold,
        )
        _STYLE_CACHE[key] = style
    return style


def _pack(rgb: np.ndarray) -> np.ndarray:
    q = (rgb.astype(np.uint32) & 0xF8) | 0x04  # 5 bits a channel, centred in its bin
    return (q[..., 0] << 16) | (q[..., 1] << 8) | q[..., 2]


def _pack1(rgb: Rgb) -> int:
    return (rgb[0] << 16) | (rgb[1] << 8) | rgb[2]


def _nearest(row: int, rows: int, reach: int = 2) -> list[int]:
    """`row`, then the rows above and below it out to `reach`, nearest first, on the canvas."""
    out = [row] + [r for d in range(1, reach + 1) for r in (row - d, row + d)]
    return [r for r in out if 0 <= r < rows]


class Canvas:
    """`cols` x `rows` cells = `cols` x 2`rows` RGB pixels, plus text labels on cells."""

    def __init__(self, cols: int, rows: int, background: Rgb = (0, 0, 0)) -> None:
        self.cols, self.rows = max(0, cols), max(0, rows)
        self.pixels = np.empty((2 * self.rows, self.cols, 3), np.uint8)
        self.pixels[:] = background
        self.labels: dict[tuple[int, int], tuple[str, Rgb]] = {}

    # -- painting in pixel coordinates (x right, y down, 2 rows a cell) ------------------------

    def blit(self, image_rgb: np.ndarray, x0: int, y0: int) -> None:
        h, w = image_rgb.shape[:2]
        self.pixels[y0 : y0 + h, x0 : x0 + w] = image_rgb

    def line(self, points: np.ndarray, colour: Rgb, closed: bool = False) -> None:
        polyline(self.pixels, points, colour, closed)

    def rect(
        self, x: float, y: float, w: float, h: float, colour: Rgb, dashed: bool = False
    ) -> None:
        rect(self.pixels, (x, y, x + w, y + h), colour, dashed=dashed)

    def cross(self, x: float, y: float, colour: Rgb, r: int = 2) -> None:
        cross(self.pixels, x, y, colour, r)

    def ellipse(
        self, x: float, y: float, ax: float, ay: float, angle_deg: float, colour: Rgb
    ) -> None:
        if not (np.isfinite([x, y, ax, ay, angle_deg]).all() and max(ax, ay) < 1e4):
            return
        axes = (max(1, round(ax)), max(1, round(ay)))
        cv2.ellipse(self.pixels, (round(x), round(y)), axes, angle_deg, 0, 360, colour, 1)

    def dot(self, x: float, y: float, colour: Rgb, r: int = 1) -> None:
        dot(self.pixels, x, y, colour, r)

    # -- text on cells ---------------------------------------------------------------------------

    def text(self, x: float, y: float, text: str, colour: Rgb, apart: bool = False) -> None:
        """Write `text` starting at the cell holding pixel (x, y), clipped to the canvas.

        `apart`: a label that would touch one already written (ids 2 and 1 side by side read
        "21") goes a row up or down, the nearest free one, or stays if none is."""
        if not np.isfinite([x, y]).all():
            return
        col, row = int(x), int(y) // 2
        if apart:
            row = next((r for r in _nearest(row, self.rows) if self._free(r, col, len(text))), row)
        if not 0 <= row < self.rows:
            return
        for k, ch in enumerate(text):
            if 0 <= col + k < self.cols:
                self.labels[(row, col + k)] = (ch, colour)

    def _free(self, row: int, col: int, width: int) -> bool:
        """No label on `row` from the cell before `col` to the cell after the text."""
        return not any((row, c) in self.labels for c in range(col - 1, col + width + 1))

    # -- output ----------------------------------------------------------------------------------

    def strips(self) -> list[Strip]:
        """One Strip per cell row; runs of identical cells merged into one segment."""
        if self.rows == 0 or self.cols == 0:
            return [Strip.blank(self.cols) for _ in range(self.rows)]
        packed = _pack(self.pixels)
        upper, lower = packed[0::2], packed[1::2]
        out = []
        for row in range(self.rows):
            fg_row, bg_row = upper[row].tolist(), lower[row].tolist()
            segments: list[Segment] = []
            run_key: tuple[int, int] | None = None
            run_len = 0
            for col in range(self.cols):
                label = self.labels.get((row, col))
                if label is not None:
                    if run_key is not None:  # a run is open exactly while it has a key
                        segments.append(Segment(UPPER_HALF * run_len, _style(*run_key)))
                        run_len, run_key = 0, None
                    ch, colour = label
                    bg = (fg_row[col] >> 1 & 0x7F7F7F) + (bg_row[col] >> 1 & 0x7F7F7F)
                    segments.append(Segment(ch, _style(_pack1(colour), _darken(bg), True)))
                    continue
                key = (fg_row[col], bg_row[col])
                if key == run_key:
                    run_len += 1
                else:
                    if run_key is not None:
                        segments.append(Segment(UPPER_HALF * run_len, _style(*run_key)))
                    run_key, run_len = key, 1
            if run_key is not None:
                segments.append(Segment(UPPER_HALF * run_len, _style(*run_key)))
            out.append(Strip(segments, self.cols))
        return out


# -- drawing primitives on any RGB array: the cell canvas and the pixel picture share them -------


def polyline(
    pixels: np.ndarray, points: np.ndarray, colour: Rgb, closed: bool = False, thickness: int = 1
) -> None:
    """A polyline, skipped when a point is absurdly far off (a ground point behind the camera)."""
    pts = np.round(np.asarray(points, np.float64)).astype(np.int32).reshape(-1, 1, 2)
    if len(pts) >= 2 and np.all(np.abs(pts) < 1e5):
        cv2.polylines(pixels, [pts], closed, colour, thickness, cv2.LINE_8)


def rect(
    pixels: np.ndarray,
    corners: tuple[float, float, float, float],
    colour: Rgb,
    *,
    dashed: bool = False,
    thickness: int = 1,
    dash: float = 2.0,
) -> None:
    """The box (x0, y0, x1, y1); dashed: every other stretch of about `dash` pixels."""
    x0, y0, x1, y1 = corners
    if not dashed:
        polyline(
            pixels, np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]]), colour, True, thickness
        )
        return
    ring = [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]
    for (ax, ay), (bx, by) in zip(ring, ring[1:] + ring[:1], strict=True):
        n = max(2, int(max(abs(bx - ax), abs(by - ay)) / dash))
        for k in range(0, n, 2):
            t0, t1 = k / n, min(1.0, (k + 1) / n)
            seg = np.array([[ax + (bx - ax) * t0, ay + (by - ay) * t0]])
            seg = np.vstack([seg, [[ax + (bx - ax) * t1, ay + (by - ay) * t1]]])
            polyline(pixels, seg, colour, thickness=thickness)


def cross(
    pixels: np.ndarray, x: float, y: float, colour: Rgb, r: int = 2, thickness: int = 1
) -> None:
    polyline(pixels, np.array([[x - r, y], [x + r, y]]), colour, thickness=thickness)
    polyline(pixels, np.array([[x, y - r], [x, y + r]]), colour, thickness=thickness)


def dot(pixels: np.ndarray, x: float, y: float, colour: Rgb, r: int = 1) -> None:
    if np.isfinite([x, y]).all() and abs(x) < 1e5 and abs(y) < 1e5:
        cv2.circle(pixels, (round(x), round(y)), r, colour, -1)


def _darken(rgb: int) -> int:
    """Half as bright: labels stay readable on any terrain."""
    return rgb >> 1 & 0x7F7F7F


def letterbox(src_w: int, src_h: int, width: int, height: int) -> tuple[int, int, int, int]:
    """Largest centred (x0, y0, w, h) rectangle with the source's aspect inside width x height."""
    if src_w <= 0 or src_h <= 0 or width <= 0 or height <= 0:
        return (0, 0, 0, 0)
    scale = min(width / src_w, height / src_h)
    w, h = max(1, int(src_w * scale)), max(1, int(src_h * scale))
    return ((width - w) // 2, (height - h) // 2, w, h)


def fit(src_w: int, src_h: int, cols: int, rows: int) -> tuple[int, int, int, int]:
    """`letterbox` into cols x 2*rows half-block pixels, on whole cells (even rows and height)."""
    x0, _, w, h = letterbox(src_w, src_h, cols, 2 * rows)
    if w == 0:
        return (0, 0, 0, 0)
    h -= h % 2 if h > 1 else 0
    return (x0, (2 * rows - h) // 2 // 2 * 2, w, h)


def downsample(image_bgr: np.ndarray, w: int, h: int) -> np.ndarray:
    """Area-averaged RGB thumbnail (INTER_AREA keeps small targets visible as a blended dot)."""
    small = cv2.resize(image_bgr, (w, h), interpolation=cv2.INTER_AREA)
    return cv2.cvtColor(small, cv2.COLOR_BGR2RGB)
