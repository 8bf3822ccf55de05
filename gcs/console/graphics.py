"""How the video reaches the terminal: Kitty graphics, Sixel, or half-block cells.

`--graphics auto` takes what textual-image finds the terminal supports (it asks the terminal when
first imported), but Kitty over Sixel where a terminal has both: Kitty's frames encode in about
half the time (PNG in C against textual-image's Sixel encoder in Python); `kitty` or `sixel` ask for
one protocol and fall back to cells, with a notice, when the terminal does not report it;
`cells` never asks (and never imports textual-image). The asking must happen before the app
starts: once Textual runs, its input thread would swallow the terminal's answer.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from textual_image.widget import SixelImage, TGPImage

CHOICES = ("auto", "kitty", "sixel", "cells")
PIXEL_MODES = ("kitty", "sixel")
NAMES = {"kitty": "Kitty graphics", "sixel": "Sixel"}


@dataclass(frozen=True)
class Graphics:
    """The protocol the video pane uses, and why it is not the one asked for (if it is not)."""

    mode: str  # "kitty", "sixel" or "cells"
    notice: str | None = None


def choose(requested: str) -> Graphics:
    """Resolve `--graphics`; never raises: a terminal that cannot be asked means cells."""
    if requested == "cells":
        return Graphics("cells")
    try:
        detected = _detect()
        if requested in ("auto", "kitty") and detected == "sixel":  # wezterm, Konsole have both
            detected = "kitty" if _kitty_supported() else detected
    except Exception as exc:  # no terminal to ask (stdin not a tty), textual-image missing
        return Graphics("cells", f"--graphics {requested}: {exc}; drawing the video in cells")
    if requested in ("auto", detected):
        return Graphics(detected)
    return Graphics(
        "cells",
        f"--graphics {requested}: the terminal does not report {NAMES[requested]} support; "
        "drawing the video in half-block cells",
    )


def _detect() -> str:
    """textual-image's pick for this terminal, as a mode (it asks the terminal on import)."""
    from textual_image import renderable
    from textual_image.renderable.sixel import Image as SixelRenderable
    from textual_image.renderable.tgp import Image as TGPRenderable

    cell_pixels()  # fill textual-image's cell-size cache while the terminal can still answer
    return {SixelRenderable: "sixel", TGPRenderable: "kitty"}.get(renderable.Image, "cells")


def _kitty_supported() -> bool:
    from textual_image.renderable.tgp import query_terminal_support

    return query_terminal_support()


def cell_pixels() -> tuple[int, int]:
    """The terminal's cell size in pixels (textual-image's, cached; 10 x 20 when unknown)."""
    from textual_image._terminal import get_cell_size

    size = get_cell_size()
    return (size.width, size.height)


def picture_widget(mode: str) -> SixelImage | TGPImage:
    """textual-image's widget for `mode`, sized to fill its container."""
    from textual_image.widget import SixelImage, TGPImage

    widget = {"kitty": TGPImage, "sixel": SixelImage}[mode]()
    widget.styles.width = widget.styles.height = "100%"
    return widget
