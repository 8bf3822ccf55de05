"""The video pane: the current frame with the mission drawn over it.

The picture is half-block cells (`draw_video`), or with `graphics` "kitty" or "sixel" a real
picture at the terminal's pixel resolution (`pixels.paint`) shown by textual-image's widget; both
draw the marks `overlay.overlay` computes.

Over the picture: each target's box and id (lost ones dashed in orange, visited ones grey), its
planned intercept point with its place in the order, the drone at its ground position mapped
back into the image (the inverse georeference), and the planned path drone -> intercepts -> home.
The operator marks a target by dragging a box with the mouse, or with a keyboard selection box
(m, arrows move, shift+arrows or +/- resize, enter confirms, escape cancels).
"""

from __future__ import annotations

import time
from functools import partial
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np
from PIL import Image as PILImage
from rich.segment import Segment
from rich.style import Style
from textual.app import ComposeResult
from textual.binding import Binding, BindingType
from textual.events import MouseDown, MouseMove, MouseUp
from textual.message import Message
from textual.strip import Strip
from textual.widget import Widget

from gcs.console import graphics, pixels, render
from gcs.console.overlay import Overlay, Placement, overlay
from gcs.console.render import Canvas
from gcs.console.session import SessionView
from pipeline.types import Box

if TYPE_CHECKING:  # textual-image is imported only in pixel mode
    from textual_image.widget import SixelImage, TGPImage

MIN_BOX_PX = 4.0  # a drag smaller than this is a click, not a box
ENCODE_SHARE = 0.5  # pixel mode: at most this share of the UI thread goes to encoding pictures
WAITING = Strip([Segment("  waiting for the first frame...", Style(dim=True))])


def draw_video(
    view: SessionView, cols: int, rows: int, selection: Box | None = None
) -> tuple[Canvas, Placement]:
    """Paint the frame and overlays in half-block cells; returns the canvas and the placement."""
    return paint_cells(view.frame.image, overlay(view, selection), cols, rows)


def paint_cells(
    image_bgr: np.ndarray, marks: Overlay, cols: int, rows: int
) -> tuple[Canvas, Placement]:
    """The cell painter: one canvas pixel per cell column, two per row; labels on whole cells."""
    canvas = Canvas(cols, rows, render.BACKGROUND)
    ih, iw = image_bgr.shape[:2]
    place = Placement(*render.fit(iw, ih, cols, rows), iw, ih)
    if place.w == 0:
        return canvas, place
    canvas.blit(render.downsample(image_bgr, place.w, place.h), place.x0, place.y0)
    px = place.to_surface
    if len(marks.path):
        canvas.line(px(marks.path), render.PATH)
    # home and the drone where they are; then the labels, each kept apart from the others
    hx, hy = px(marks.home)
    canvas.text(hx, hy, "H", render.PATH)
    dx, dy = px(marks.drone)
    canvas.text(dx, dy - 2, "◆", render.DRONE)
    for m in marks.marks:
        if m.box is not None:
            (bx, by), (bx2, by2) = px(np.reshape(m.box, (2, 2)))
            canvas.rect(bx, by, bx2 - bx, by2 - by, m.colour, dashed=m.lost)
            canvas.text(bx, by - 2, m.tag, m.colour, apart=True)
        if m.intercept is not None:
            ix, iy = px((m.intercept.x, m.intercept.y))
            canvas.cross(ix, iy, m.colour)
            canvas.text(ix + 2, iy, f"#{m.intercept.order}", render.PATH, apart=True)
    canvas.dot(dx, dy, render.DRONE, 1)  # over the boxes and crosses
    if marks.selection is not None:
        (ax, ay), (bx, by) = px(np.reshape(marks.selection, (2, 2)))
        canvas.rect(ax, ay, bx - ax, by - ay, render.SELECTION)
    return canvas, place


class VideoPane(Widget, can_focus=True):
    """The frame with overlays; posts `Marked(box)` when the operator confirms a selection."""

    DEFAULT_CSS = """
    VideoPane { border: round $primary; border-title-align: left; }
    VideoPane:focus { border: round $accent; }
    """
    BINDINGS: ClassVar[list[BindingType]] = [
        # while a selection is open the footer shows one hint per key group (check_action hides
        # them otherwise): arrows move, shift+arrows resize, +/- scale, enter, escape
        Binding("left", "nudge(-1, 0)", "move", show=False),
        Binding("right", "nudge(1, 0)", "move", show=False),
        Binding("up", "nudge(0, -1)", "move", key_display="arrows"),
        Binding("down", "nudge(0, 1)", "move", show=False),
        Binding("shift+left", "grow(-1, 0)", "narrower", show=False),
        Binding("shift+right", "grow(1, 0)", "resize", key_display="shift+arrows"),
        Binding("shift+up", "grow(0, -1)", "shorter", show=False),
        Binding("shift+down", "grow(0, 1)", "taller", show=False),
        Binding("plus,equals_sign", "scale(1.2)", "scale", key_display="+/-"),
        Binding("minus", "scale(0.8)", "smaller", show=False),
        Binding("enter", "confirm", "confirm box"),
        Binding("escape", "cancel", "cancel box"),
    ]

    class Marked(Message):
        """The operator confirmed a box (image pixels) on the current frame."""

        def __init__(self, box: Box) -> None:
            super().__init__()
            self.box = box

    def __init__(self, graphics: str = "cells", max_hz: float = 15.0, **kwargs: Any) -> None:
        """`graphics`: "cells", "kitty" or "sixel"; `max_hz`: pictures a second at most."""
        super().__init__(**kwargs)
        self.graphics = graphics
        self.view: SessionView | None = None
        self._selection: Box | None = None
        self.placement = Placement(0, 0, 0, 0, 1, 1)
        self._strips: list[Strip] = []
        self._drawn: tuple | None = None
        self._drag_from: tuple[float, float] | None = None
        self._min_interval = 1.0 / max_hz
        self._cell_px = (1, 2)  # surface pixels a cell; the terminal's cell size in pixel mode
        self._picture: SixelImage | TGPImage | None = None
        self._pending = False  # pixel mode: a picture is scheduled or being shown
        self._ready_at = 0.0

    def compose(self) -> ComposeResult:
        if self.graphics in graphics.PIXEL_MODES:
            self._picture = graphics.picture_widget(self.graphics)
            self._picture.display = False  # until the first frame
            self._cell_px = graphics.cell_pixels()
            yield self._picture

    @property
    def selection(self) -> Box | None:
        """The keyboard or mouse selection box (image pixels), while one is open."""
        return self._selection

    @selection.setter
    def selection(self, box: Box | None) -> None:
        opened = (box is None) != (self._selection is None)
        self._selection = box
        if opened:
            self.refresh_bindings()  # the footer's selection hints come and go with it

    # -- drawing ---------------------------------------------------------------------------------

    def show(self, view: SessionView) -> None:
        self.view = view
        self._changed()

    def _changed(self) -> None:
        """Something on the picture moved: redraw (cells) or schedule a new picture (pixels)."""
        self.refresh()
        if self._picture is None or self._pending:
            return
        self._pending = True
        wait = self._ready_at - time.monotonic()
        if wait > 0:
            self.set_timer(wait, self._send_picture)
        else:
            self.call_later(self._send_picture)

    def on_resize(self) -> None:
        self._changed()

    def _key(self) -> tuple:
        return (self.view.seq if self.view else None, self.content_size, self.selection)

    def _send_picture(self) -> None:
        """Paint the picture and hand it to textual-image, which encodes it on the next refresh."""
        key, size = self._key(), self.content_size
        if self.view is None or self._picture is None or key == self._drawn or not size.area:
            self._pending = False
            return
        self._drawn = key
        rgb, self.placement = pixels.paint(
            self.view.frame.image,
            self._overlay(),
            size.width * self._cell_px[0],
            size.height * self._cell_px[1],
        )
        self._picture.image = PILImage.fromarray(rgb)
        self._picture.display = True
        self.set_timer(self._min_interval, partial(self._paced, time.monotonic()))

    def _paced(self, sent: float) -> None:
        """Allow the next picture, later if this one held the UI thread up.

        textual-image encodes on the UI thread (Sixel ~0.1 s a 640x480 picture), so this timer
        fires late by about the time spent encoding beyond the interval; the next picture waits
        for that long over `ENCODE_SHARE`, which leaves the operator's keys most of the thread.
        """
        now = time.monotonic()
        late = max(0.0, now - sent - self._min_interval)
        self._ready_at = now + late / ENCODE_SHARE
        self._pending = False
        if self._key() != self._drawn:
            self._changed()

    def _overlay(self) -> Overlay:
        assert self.view is not None
        return overlay(self.view, self.selection)

    def render_line(self, y: int) -> Strip:
        size = self.content_size
        if self.view is None:
            return WAITING if y == 0 else Strip.blank(size.width)
        if self._picture is not None:
            return Strip.blank(size.width)  # the picture widget covers the content
        key = self._key()
        if key != self._drawn:
            self._drawn = key
            canvas, self.placement = paint_cells(
                self.view.frame.image, self._overlay(), size.width, size.height
            )
            self._strips = canvas.strips()
        if 0 <= y < len(self._strips):
            return self._strips[y]
        return Strip.blank(size.width)

    # -- cells <-> image pixels --------------------------------------------------------------------

    def image_point(self, col: float, row: float) -> tuple[float, float] | None:
        """The image pixel under the middle of content cell (col, row), clamped onto the picture;
        None before the first picture."""
        if self.view is None:
            return None
        cw, ch = self._cell_px
        return self.placement.to_image((col + 0.5) * cw, (row + 0.5) * ch)

    # -- keyboard selection ----------------------------------------------------------------------

    def begin_selection(self) -> None:
        """A selection box in the middle of the picture, sized for a typical target."""
        if self.view is None:
            return
        ih, iw = self.view.frame.image.shape[:2]
        side = max(8.0, 0.06 * iw)
        self.selection = Box.from_center(iw / 2, ih / 2, side, side)
        self.focus()
        self._changed()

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
        self._changed()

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
            self._changed()

    def action_cancel(self) -> None:
        self.selection = None
        self._changed()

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
            self._changed()

    def _event_point(self, event: MouseDown | MouseMove | MouseUp) -> tuple[float, float] | None:
        """Relative to this pane's content, whichever widget (the picture) the mouse is over."""
        content = self.content_region
        return self.image_point(event.screen_x - content.x, event.screen_y - content.y)

    def _drag_to(self, point: tuple[float, float]) -> None:
        assert self._drag_from is not None  # called mid-drag only
        (ax, ay), (bx, by) = self._drag_from, point
        self.selection = Box(min(ax, bx), min(ay, by), abs(bx - ax), abs(by - ay))
        self._changed()
