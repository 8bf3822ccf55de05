"""The console's pictures: half-block canvas, fitting, the video overlay and the map."""

from __future__ import annotations

import numpy as np
import pytest

from gcs.console import render
from gcs.console.mapview import grid_step
from gcs.console.render import Canvas


def _cells(strip) -> list[tuple[str, tuple[int, int, int], tuple[int, int, int]]]:
    out = []
    for seg in strip:
        fg, bg = seg.style.color.triplet, seg.style.bgcolor.triplet
        out += [(ch, tuple(fg), tuple(bg)) for ch in seg.text]
    return out


def test_half_blocks_put_the_upper_pixel_in_front_and_the_lower_behind() -> None:
    canvas = Canvas(2, 1)
    canvas.pixels[0, 0] = (255, 0, 0)
    canvas.pixels[1, 0] = (0, 0, 255)
    canvas.pixels[:, 1] = (0, 255, 0)
    (strip,) = canvas.strips()
    cells = _cells(strip)
    assert [c[0] for c in cells] == ["▀", "▀"]
    # 5-bit quantisation keeps each channel within 4 of the original
    assert cells[0][1] == (252, 4, 4)
    assert cells[0][2] == (4, 4, 252)
    assert cells[1][1] == cells[1][2] == (4, 252, 4)


def test_equal_cells_merge_into_one_segment_and_labels_cut_the_run() -> None:
    canvas = Canvas(10, 2, background=(10, 20, 30))
    strips = canvas.strips()
    assert [len(list(s)) for s in strips] == [1, 1]
    assert all(s.cell_length == 10 for s in strips)
    canvas.text(8, 2, "42", (255, 255, 0))  # pixel row 2 is cell row 1
    strips = canvas.strips()
    texts = "".join(seg.text for seg in strips[1])
    assert texts == "▀" * 8 + "42"
    assert strips[1].cell_length == 10
    assert strips[0].cell_length == 10
    assert "".join(s.text for s in strips[0]) == "▀" * 10


def test_labels_off_the_canvas_are_clipped_not_wrapped() -> None:
    canvas = Canvas(4, 2)
    canvas.text(2, 0, "abcdef", (255, 255, 255))
    canvas.text(0, 99, "x", (255, 255, 255))
    canvas.text(float("nan"), 0, "x", (255, 255, 255))
    assert sorted(canvas.labels) == [(0, 2), (0, 3)]
    assert all(s.cell_length == 4 for s in canvas.strips())


def test_labels_that_would_touch_go_a_row_apart() -> None:
    """Ids 2 and 1 side by side would read "21"; the second moves to the nearest free row."""
    canvas = Canvas(20, 5)
    canvas.text(10, 4, "2", (255, 0, 0), apart=True)
    canvas.text(11, 4, "1", (0, 255, 0), apart=True)
    canvas.text(9, 4, "#3", (0, 0, 255), apart=True)
    rows: dict[int, str] = {}
    for (row, col), (ch, _) in sorted(canvas.labels.items()):
        rows[row] = rows.get(row, "") + f"{col}:{ch} "
    assert rows[2] == "10:2 "  # first come keeps its place
    assert {rows[1], rows[3]} == {"11:1 ", "9:# 10:3 "}  # the others a row up and down
    full = Canvas(3, 1)  # nowhere else to go: the label stays where it was asked
    full.text(0, 0, "a", (1, 1, 1), apart=True)
    full.text(1, 0, "b", (1, 1, 1), apart=True)
    assert full.labels[(0, 1)][0] == "b"


def test_drawing_far_off_the_canvas_is_ignored() -> None:
    canvas = Canvas(8, 4)
    canvas.line(np.array([[-1e9, 0], [1e9, 5]]), (255, 0, 0))
    canvas.dot(float("inf"), 3, (255, 0, 0))
    canvas.ellipse(4, 4, 1e9, 2, 0, (255, 0, 0))
    assert not canvas.pixels.any()


@pytest.mark.parametrize(
    ("src", "cells", "expected"),
    [
        ((640, 480), (70, 28), (0, 2, 70, 52)),  # wide pane: full width, letterbox top/bottom
        ((640, 480), (100, 20), (23, 0, 53, 40)),  # tall image in a wide pane: pillarbox
        ((640, 480), (0, 10), (0, 0, 0, 0)),
    ],
)
def test_fit_keeps_the_aspect_with_square_half_block_pixels(src, cells, expected) -> None:
    x0, y0, w, h = render.fit(*src, *cells)
    assert (x0, y0, w, h) == expected
    if w:
        assert abs(w / h - src[0] / src[1]) < 0.05
        assert h % 2 == 0
        assert y0 % 2 == 0


def test_grid_step_is_round_and_gives_a_handful_of_lines() -> None:
    assert grid_step(30) == 5
    assert grid_step(250) == 50
    assert grid_step(5999) == 1000
    for span in (12.0, 77.0, 420.0, 3100.0):
        assert 1 <= span / grid_step(span) <= 6


def test_downsample_is_rgb_and_sized() -> None:
    bgr = np.zeros((480, 640, 3), np.uint8)
    bgr[..., 0] = 200  # blue in BGR
    small = render.downsample(bgr, 64, 48)
    assert small.shape == (48, 64, 3)
    assert tuple(small[10, 10]) == (0, 0, 200)
