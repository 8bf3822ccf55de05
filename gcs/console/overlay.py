"""What the video pane draws over the frame, in image pixels: one place for both painters.

The half-block painter (`video.draw_video`) and the pixel-protocol painter (`pixels.paint`)
draw the same marks at different resolutions; which marks, where, in what colour and with what
label is decided here once, from the session's view. A `Placement` maps image pixels to a
painter's surface (and back, for the mouse).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gcs.console import render
from gcs.console.render import Rgb
from gcs.console.session import SessionView
from pipeline.engine import TargetState
from pipeline.types import Box

Corners = tuple[float, float, float, float]  # x0, y0, x1, y1
LOST_STATES = (TargetState.LOST, TargetState.LEFT_FRAME, TargetState.STALE)


@dataclass(frozen=True)
class Intercept:
    """Where the plan meets a target, and its place in the tour (from 1)."""

    x: float
    y: float
    order: int


@dataclass(frozen=True)
class TargetMark:
    """One target: its box (None when the tracker has no usable one) and planned intercept."""

    target_id: int
    box: Corners | None
    colour: Rgb
    lost: bool  # lost, out of the frame or stale: drawn dashed in the lost colour
    visited: bool  # drawn grey
    intercept: Intercept | None

    @property
    def tag(self) -> str:
        """The id, with "?" when lost and "✓" when visited."""
        return f"{self.target_id}" + ("?" if self.lost else "✓" if self.visited else "")


@dataclass(frozen=True)
class Overlay:
    """Every mark over one frame, in that frame's pixels."""

    marks: tuple[TargetMark, ...]
    path: np.ndarray  # (n, 2): drone -> intercepts in tour order -> home; empty without a plan
    home: tuple[float, float]
    drone: tuple[float, float]
    selection: Corners | None


@dataclass(frozen=True)
class Placement:
    """Where an `iw` x `ih` image sits on a surface: the rectangle (x0, y0, w, h) in its pixels."""

    x0: int
    y0: int
    w: int
    h: int
    iw: int
    ih: int

    def to_surface(self, points: np.ndarray | tuple[float, ...]) -> np.ndarray:
        """Image pixels (..., 2) -> surface pixels."""
        return np.asarray(points, np.float64) * (self.w / self.iw, self.h / self.ih) + (
            self.x0,
            self.y0,
        )

    def to_image(self, x: float, y: float) -> tuple[float, float] | None:
        """Surface pixel -> image pixel, clamped onto the image; None when nothing is shown."""
        if self.w == 0:
            return None
        ix = (x - self.x0) * self.iw / self.w
        iy = (y - self.y0) * self.ih / self.h
        return (min(max(ix, 0.0), self.iw - 1.0), min(max(iy, 0.0), self.ih - 1.0))


def corners(box: Box) -> Corners:
    return (box.x, box.y, box.x + box.w, box.y + box.h)


def overlay(view: SessionView, selection: Box | None = None) -> Overlay:
    """The marks of `view`'s snapshot on its frame (ground points through the inverse georef)."""
    snap, georef = view.snapshot, view.frame.georef
    drone = georef.to_pixel(np.array(snap.telemetry.position))
    home = georef.to_pixel(np.zeros(2))
    planned = sorted(
        (t for t in snap.targets if t.intercept_point is not None and t.order_index is not None),
        key=lambda t: t.order_index or 0,
    )
    stops = [georef.to_pixel(np.array(t.intercept_point)) for t in planned]
    path = np.array([drone, *stops, home]) if stops else np.empty((0, 2))
    marks = []
    for t in snap.targets:
        lost = t.state in LOST_STATES
        visited = t.state is TargetState.VISITED
        colour = render.target_colour(t.target_id)
        if visited or lost:
            colour = render.DIM if visited else render.LOST
        intercept = None
        if t.intercept_point is not None and t.order_index is not None:
            ix, iy = georef.to_pixel(np.array(t.intercept_point))
            intercept = Intercept(float(ix), float(iy), t.order_index + 1)
        box = corners(t.box) if t.box.is_valid() else None
        marks.append(TargetMark(t.target_id, box, colour, lost, visited, intercept))
    return Overlay(
        marks=tuple(marks),
        path=path,
        home=(float(home[0]), float(home[1])),
        drone=(float(drone[0]), float(drone[1])),
        selection=corners(selection) if selection is not None else None,
    )
