"""The map pane: a top-down view in ground metres (east right, north up).

Home, the drone and its trail, every target's filtered position with its 2-sigma uncertainty
ellipse, its planned intercept point and place in the order, and the tour drone -> intercepts ->
home. The view zooms to fit everything with a margin and draws a grid at a round spacing.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from textual.geometry import Size
from textual.strip import Strip
from textual.widget import Widget

from gcs.console import render
from gcs.console.render import Canvas
from gcs.console.session import SessionView
from pipeline.engine import TargetState

GRID_STEPS_M = (5, 10, 20, 50, 100, 200, 500, 1000, 2000, 5000)
MIN_SPAN_M = 40.0
GRID: render.Rgb = (34, 40, 48)
TRAIL: render.Rgb = (80, 130, 230)
SIGMAS = 2.0  # the ellipse is the 2-sigma contour: about 86 % of the filter's belief


def grid_step(span_m: float, lines: int = 6) -> int:
    """The smallest round spacing giving at most `lines` grid lines over `span_m`."""
    return next((s for s in GRID_STEPS_M if span_m / s <= lines), GRID_STEPS_M[-1])


def draw_map(view: SessionView, cols: int, rows: int) -> tuple[Canvas, int]:
    """Paint the map; returns the canvas and the grid spacing in metres."""
    canvas = Canvas(cols, rows, (8, 10, 14))
    w, h = canvas.cols, 2 * canvas.rows
    if w < 4 or h < 4:
        return canvas, 0
    snap = view.snapshot
    pts = [(0.0, 0.0), snap.telemetry.position, *view.trail]
    for t in snap.targets:
        pts.append(t.position)
        if t.intercept_point is not None:
            pts.append(t.intercept_point)
    xy = np.array([p for p in pts if all(map(math.isfinite, p))], np.float64)
    lo, hi = xy.min(axis=0), xy.max(axis=0)
    centre = (lo + hi) / 2
    span = np.maximum(hi - lo, MIN_SPAN_M) * 1.15
    scale = min((w - 2) / span[0], (h - 2) / span[1])  # pixels per metre, same on both axes

    def px(p: np.ndarray | tuple[float, float]) -> np.ndarray:
        q = np.asarray(p, np.float64)
        return np.stack(
            [w / 2 + (q[..., 0] - centre[0]) * scale, h / 2 - (q[..., 1] - centre[1]) * scale],
            axis=-1,
        )

    step = grid_step(max(w, h) / scale)
    east_lo, north_lo = centre - np.array([w, h]) / (2 * scale)
    for e in np.arange(math.ceil(east_lo / step) * step, east_lo + w / scale, step):
        canvas.line(px(np.array([[e, north_lo], [e, north_lo + h / scale]])), GRID)
    for n in np.arange(math.ceil(north_lo / step) * step, north_lo + h / scale, step):
        canvas.line(px(np.array([[east_lo, n], [east_lo + w / scale, n]])), GRID)
    if len(view.trail) >= 2:
        canvas.line(px(np.array(view.trail)), TRAIL)
    ordered = sorted(
        (t for t in snap.targets if t.order_index is not None and t.intercept_point is not None),
        key=lambda t: t.order_index or 0,
    )
    if ordered:
        tour = [snap.telemetry.position, *(t.intercept_point for t in ordered), (0.0, 0.0)]
        canvas.line(px(np.array(tour)), render.PATH)
    for t in snap.targets:
        colour = render.DIM if t.state is TargetState.VISITED else render.target_colour(t.target_id)
        x, y = px(t.position)
        if t.state is not TargetState.VISITED:
            _uncertainty(canvas, x, y, np.asarray(t.position_cov), scale, colour)
        canvas.dot(x, y, colour, 1)
        canvas.text(x + 2, y, str(t.target_id), colour)
        if t.intercept_point is not None and t.order_index is not None:
            ix, iy = px(t.intercept_point)
            canvas.cross(ix, iy, colour)
            canvas.text(ix - 2, iy, f"#{t.order_index + 1}", render.PATH)
    hx, hy = px((0.0, 0.0))
    canvas.text(hx, hy, "H", render.PATH)
    dx, dy = px(snap.telemetry.position)
    canvas.text(dx, dy, "◆", render.DRONE)
    return canvas, step


def _uncertainty(
    canvas: Canvas, x: float, y: float, cov: np.ndarray, scale: float, colour: render.Rgb
) -> None:
    """The SIGMAS contour of a 2x2 position covariance (east, north) around (x, y)."""
    if cov.shape != (2, 2) or not np.all(np.isfinite(cov)):
        return
    vals, vecs = np.linalg.eigh(cov)
    major, minor = SIGMAS * np.sqrt(np.maximum(vals[::-1], 0.0)) * scale
    ex, ny = vecs[:, 1]
    angle = math.degrees(math.atan2(-ny, ex))  # image y points south
    r, g, b = colour
    canvas.ellipse(x, y, major, minor, angle, (r // 2, g // 2, b // 2))


class MapPane(Widget):
    """Top-down ground view, redrawn when a new view arrives or the pane resizes."""

    DEFAULT_CSS = "MapPane { border: round $primary; border-title-align: left; }"

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.view: SessionView | None = None
        self._strips: list[Strip] = []
        self._drawn: tuple | None = None

    def show(self, view: SessionView) -> None:
        self.view = view
        self.refresh()

    def render_line(self, y: int) -> Strip:
        size: Size = self.content_size
        key = (self.view.seq if self.view else None, size)
        if key != self._drawn and self.view is not None:
            self._drawn = key
            canvas, step = draw_map(self.view, size.width, size.height)
            self._strips = canvas.strips()
            subtitle = f"grid {step} m" if step else ""
            if self.border_subtitle != subtitle:
                self.border_subtitle = subtitle
        if 0 <= y < len(self._strips):
            return self._strips[y]
        return Strip.blank(size.width)
