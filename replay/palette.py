"""One colour per target id, the same in the console, the plots, the previews and Foxglove.

Target ids start at 1 everywhere (the tracker's, the ground truth's, truth.csv's), so a target
is the same number and the same colour in every output. Ten colours that stay apart on terrain
and on the dark map; ids beyond ten repeat them (mod 10).
"""

from __future__ import annotations

Rgb = tuple[int, int, int]

PALETTE: tuple[Rgb, ...] = (
    (255, 90, 90),
    (80, 200, 255),
    (120, 255, 120),
    (255, 170, 40),
    (220, 120, 255),
    (255, 255, 90),
    (60, 255, 220),
    (255, 120, 200),
    (170, 200, 60),
    (150, 160, 255),
)


def target_colour(target_id: int) -> Rgb:
    """The target's colour as 0-255 RGB."""
    return PALETTE[target_id % len(PALETTE)]


def target_colour_unit(target_id: int) -> tuple[float, float, float]:
    """The same colour as 0-1 RGB (matplotlib, Foxglove)."""
    r, g, b = target_colour(target_id)
    return (r / 255.0, g / 255.0, b / 255.0)


def target_colour_bgr(target_id: int) -> Rgb:
    """The same colour in OpenCV's channel order (previews drawn on BGR frames)."""
    r, g, b = target_colour(target_id)
    return b, g, r
