"""The video pane: the current frame in half-block cells with the mission drawn over it.

Over the picture: each target's box and id (lost ones dashed in orange, visited ones grey), its
planned intercept point with its place in the order, the drone at its ground position mapped
back into the image (the inverse georeference), and the planned path drone -> intercepts -> home.
The operator marks a target by dragging a box with the mouse, or with a keyboard selection box
(m, arrows move, shift+arrows or +/- resize, enter confirms, escape cancels).
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np
from rich.segment import Segment
from rich.style import Style
from textual.binding import Binding, BindingType
from textual.events import MouseDown, MouseMove, MouseUp
from textual.geometry import Size
from textual.message import Message
from textual.strip import Strip
from textual.widget import Widget

from gcs.console import render
from gcs.console.render import Canvas
from gcs.console.session import SessionView
from pipeline.engine import TargetState
from pipeline.types import Box

MIN_BOX_PX = 4.0  # a drag smaller than this is a click, not a box


def draw_video(
    view: SessionView, cols: int, rows: int, selection: Box | None = None
) -> tuple[Canvas, tuple[int, int, int, int]]:
    """Paint the frame and overlays; returns the canvas and where the image sits in it (pixels)."""
    canvas = Canvas(cols, rows, (12, 12, 16))
    image = view.frame.image
    ih, iw = image.shape[:2]
    x0, y0, w, h = render.fit(iw, ih, cols, rows)
    if w == 0:
        return canvas, (x0, y0, w, h)
    canvas.blit(render.downsample(image, w, h), x0, y0)
    sx, sy = w / iw, h / ih

    def px(points: np.ndarray) -> np.ndarray:
        return np.asarray(points, np.float64) * (sx, sy) + (x0, y0)

    snap, georef = view.snapshot, view.frame.georef
    drone = georef.to_pixel(np.array(snap.telemetry.position))
    home = georef.to_pixel(np.zeros(2))
    plan_points = [
        georef.to_pixel(np.array(t.intercept_point))
        for t in sorted(snap.targets, key=lambda t: t.order_index or 0)
        if t.intercept_point is not None and t.order_index is not None
    ]
    if plan_points:
        canvas.line(px(np.array([drone, *plan_points, home])), render.PATH)
    for t in snap.targets:
        b = t.box
        colour = render.target_colour(t.target_id)
        lost = t.state in (TargetState.LOST, TargetState.LEFT_FRAME, TargetState.STALE)
        if t.state is TargetState.VISITED:
            colour = render.DIM
        elif lost:
            colour = render.LOST
        (bx, by), (bx2, by2) = px(np.array([[b.x, b.y], [b.x + b.w, b.y + b.h]]))
        if b.is_valid():
            canvas.rect(bx, by, bx2 - bx, by2 - by, colour, dashed=lost)
            tag = f"{t.target_id}" + (
                "?" if lost else "✓" if t.state is TargetState.VISITED else ""
            )
            canvas.text(bx, by - 2, tag, colour)
        if t.intercept_point is not None and t.order_index is not None:
            ix, iy = px(georef.to_pixel(np.array(t.intercept_point)))
            canvas.cross(ix, iy, colour)
            canvas.text(ix + 2, iy, f"{t.order_index + 1}", render.PATH)
    hx, hy = px(home)
    canvas.text(hx, hy, "H", render.PATH)
    dx, dy = px(drone)
    canvas.dot(dx, dy, render.DRONE, 1)
    canvas.text(dx, dy - 2, "◆", render.DRONE)
    if selection is not None:
        (ax, ay), (bx, by) = px(
            np.array(
                [[selection.x, selection.y], [selection.x + selection.w, selection.y + selection.h]]
            )
        )
        canvas.rect(ax, ay, bx - ax, by - ay, render.SELECTION)
    return canvas, (x0, y0, w, h)


class VideoPane(Widget, can_focus=True):
    """The frame with overlays; posts `Marked(box)` when the operator confirms a selection."""

    DEFAULT_CSS = """
    VideoPane { border: round $primary; border-title-align: left; }
    VideoPane:focus { border: round $accent; }
    """
    BINDINGS: ClassVar[list[BindingType]] = [
        Binding("left", "nudge(-1, 0)", "move", show=False),
        Binding("right", "nudge(1, 0)", "move", show=False),
        Binding("up", "nudge(0, -1)", "move", show=False),
        Binding("down", "nudge(0, 1)", "move", show=False),
        Binding("shift+left", "grow(-1, 0)", "narrower", show=False),
        Binding("shift+right", "grow(1, 0)", "wider", show=False),
        Binding("shift+up", "grow(0, -1)", "shorter", show=False),
        Binding("shift+down", "grow(0, 1)", "taller", show=False),
        Binding("plus,equals_sign", "scale(1.2)", "bigger", show=False),
        Binding("minus", "scale(0.8)", "smaller", show=False),
        Binding("enter", "confirm", "confirm box"),
        Binding("escape", "cancel", "cancel box"),
    ]

    class Marked(Message):
        """The operator confirmed a box (image pixels) on the current frame."""

        def __init__(self, box: Box) -> None:
            super().__init__()
            self.box = box

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        self.view: SessionView | None = None
        self.selection: Box | None = None
        self._strips: list[Strip] = []
        self._layout = (0, 0, 0, 0)
        self._drawn: tuple | None = None
        self._drag_from: tuple[float, float] | None = None

    # -- drawing ---------------------------------------------------------------------------------

    def show(self, view: SessionView) -> None:
        self.view = view
        self.refresh()

    def _redraw(self, size: Size) -> None:
        key = (self.view.seq if self.view else None, size, self.selection)
        if key == self._drawn:
            return
        self._drawn = key
        if self.view is None:
            self._strips = [Strip([Segment("  waiting for the first frame...", Style(dim=True))])]
            return
        canvas, self._layout = draw_video(self.view, size.width, size.height, self.selection)
        self._strips = canvas.strips()

    def render_line(self, y: int) -> Strip:
        size = self.content_size
        self._redraw(size)
        if 0 <= y < len(self._strips):
            return self._strips[y]
        return Strip.blank(size.width)

    # -- cells <-> image pixels --------------------------------------------------------------------

    def image_point(self, col: float, row: float) -> tuple[float, float] | None:
        """The image pixel under content cell (col, row), or None off the picture or before one."""
        if self.view is None:
            return None
        x0, y0, w, h = self._layout
        ih, iw = self.view.frame.image.shape[:2]
        if w == 0:
            return None
        x = (col + 0.5 - x0) * iw / w
        y = (2 * row + 1 - y0) * ih / h
        return (min(max(x, 0.0), iw - 1.0), min(max(y, 0.0), ih - 1.0))

    # -- keyboard selection ----------------------------------------------------------------------

    def begin_selection(self) -> None:
        """A selection box in the middle of the picture, sized for a typical target."""
        if self.view is None:
            return
        ih, iw = self.view.frame.image.shape[:2]
        side = max(8.0, 0.06 * iw)
        self.selection = Box.from_center(iw / 2, ih / 2, side, side)
        self.focus()
        self.refresh()

    def check_action(self, action: str, parameters: tuple[object, ...]) -> bool | None:
        if action in ("nudge", "grow", "scale", "confirm", "cancel"):
            return self.selection is not None
        return True

    def _step_px(self) -> float:
        return max(2.0, self.view.frame.image.shape[1] / 80) if self.view else 2.0

    def _set(self, box: Box) -> None:
        if self.view is None:
            return
        ih, iw = self.view.frame.image.shape[:2]
        w, h = min(max(box.w, MIN_BOX_PX), iw), min(max(box.h, MIN_BOX_PX), ih)
        x, y = min(max(box.x, 0.0), iw - w), min(max(box.y, 0.0), ih - h)
        self.selection = Box(x, y, w, h)
        self.refresh()

    def action_nudge(self, dx: int, dy: int) -> None:
        if self.selection is not None:
            s, step = self.selection, self._step_px()
            self._set(Box(s.x + dx * step, s.y + dy * step, s.w, s.h))

    def action_grow(self, dw: int, dh: int) -> None:
        if self.selection is not None:
            s, step = self.selection, self._step_px()
            cx, cy = s.center
            self._set(Box.from_center(cx, cy, s.w + dw * step, s.h + dh * step))

    def action_scale(self, factor: float) -> None:
        if self.selection is not None:
            s = self.selection
            self._set(Box.from_center(*s.center, s.w * factor, s.h * factor))

    def action_confirm(self) -> None:
        if self.selection is not None:
            box, self.selection = self.selection, None
            self.post_message(self.Marked(box))
            self.refresh()

    def action_cancel(self) -> None:
        self.selection = None
        self.refresh()

    # -- mouse drag ------------------------------------------------------------------------------

    def on_mouse_down(self, event: MouseDown) -> None:
        point = self._event_point(event)
        if point is None or event.button != 1:
            return
        self._drag_from = point
        self.capture_mouse()
        self.focus()

    def on_mouse_move(self, event: MouseMove) -> None:
        if self._drag_from is None:
            return
        point = self._event_point(event)
        if point is not None:
            self._drag_to(point)

    def on_mouse_up(self, event: MouseUp) -> None:
        if self._drag_from is None:
            return
        point = self._event_point(event)
        self.release_mouse()
        if point is not None:
            self._drag_to(point)
        self._drag_from = None
        s = self.selection
        if s is not None and s.w >= MIN_BOX_PX and s.h >= MIN_BOX_PX:
            self.action_confirm()
        else:
            self.selection = None
            self.refresh()

    def _event_point(self, event: MouseDown | MouseMove | MouseUp) -> tuple[float, float] | None:
        return self.image_point(event.x - self.gutter.left, event.y - self.gutter.top)

    def _drag_to(self, point: tuple[float, float]) -> None:
        (ax, ay), (bx, by) = self._drag_from, point  # type: ignore[misc]
        self.selection = Box(min(ax, bx), min(ay, by), abs(bx - ax), abs(by - ay))
        self.refresh()
