"""The video pane's graphics protocols: --graphics, the shared overlay, the pixel painter, Pilot."""

from __future__ import annotations

import asyncio
import functools
import io
import math
import sys
from dataclasses import replace

import numpy as np
import pytest

from gcs.cli import build_parser, main
from gcs.console import graphics, pixels, render
from gcs.console.app import ConsoleApp
from gcs.console.feed import SceneFeed
from gcs.console.overlay import Intercept, Overlay, Placement, TargetMark, overlay
from gcs.console.session import MissionSession, SessionView
from gcs.console.vehicles import KinematicLink
from gcs.console.video import VideoPane
from pipeline.engine import MissionEngine, StartMission, TargetState
from pipeline.engine_config import EngineConfig
from pipeline.observe import TruthObserver
from pipeline.types import Box
from replay.scenario import load_scenario
from replay.synthetic import SyntheticScene
from tests.test_console_app import wait_for

SIZE = (120, 40)
GREY = (90, 90, 90)


@functools.cache
def _scene() -> SyntheticScene:
    return SyntheticScene(load_scenario("paper-multi").replace(duration_s=20.0), seed=0)


def flying_session(frames: int = 30) -> MissionSession:
    """paper-multi marked from ground truth, the mission planned and flying: a plan to draw."""
    engine = MissionEngine(EngineConfig(planner="exact", altitude=6.0), observer=TruthObserver())
    session = MissionSession(SceneFeed(_scene()), engine, KinematicLink(), mark_truth=True)
    session.tick()
    session.act(StartMission())
    for _ in range(frames):
        session.tick()
    return session


# -- the option ----------------------------------------------------------------------------------


@pytest.mark.parametrize("command", [["console", "--source", "synthetic:crossing"], ["demo"]])
def test_graphics_option_defaults_to_auto_and_takes_the_four_choices(command, capsys) -> None:
    assert build_parser(command).parse_args(command).graphics == "auto"
    for choice in ("auto", "kitty", "sixel", "cells"):
        argv = [*command, "--graphics", choice]
        assert build_parser(argv).parse_args(argv).graphics == choice
    argv = [*command, "--graphics", "iterm"]
    with pytest.raises(SystemExit):
        build_parser(argv).parse_args(argv)
    assert "invalid choice: 'iterm'" in capsys.readouterr().err


@pytest.fixture
def started_apps(monkeypatch) -> list[ConsoleApp]:
    """The apps `uavgcs console` would run, captured instead of run."""
    apps: list[ConsoleApp] = []

    def run(self: ConsoleApp) -> None:
        apps.append(self)
        self.session.close()

    monkeypatch.setattr(ConsoleApp, "run", run)
    return apps


def test_the_detected_protocol_reaches_the_app(started_apps, monkeypatch) -> None:
    monkeypatch.setattr(graphics, "_detect", lambda: "sixel")
    monkeypatch.setattr(graphics, "_kitty_supported", lambda: False)
    assert main(["console", "--source", "synthetic:crossing", "--graphics", "auto"]) == 0
    monkeypatch.setattr(graphics, "_detect", lambda: pytest.fail("cells must not ask"))
    assert main(["demo", "--vehicle", "kinematic", "--graphics", "cells"]) == 0
    assert [app.graphics for app in started_apps] == ["sixel", "cells"]
    assert started_apps[0].query_one  # a real app, built with the session
    assert started_apps[1]._autostart_s == 3.0


def test_a_forced_protocol_the_terminal_lacks_falls_back_to_cells_with_a_notice(
    started_apps, capsys
) -> None:
    # under pytest stdout is no terminal: textual-image finds neither protocol
    assert main(["console", "--source", "synthetic:crossing", "--graphics", "kitty"]) == 0
    (app,) = started_apps
    assert app.graphics == "cells"
    assert any(
        "--graphics kitty: the terminal does not report Kitty graphics support" in text
        for text in app._notices
    )
    assert "Traceback" not in capsys.readouterr().err


def test_choose_maps_detection_to_a_mode_and_explains_every_fallback(monkeypatch) -> None:
    monkeypatch.setattr(graphics, "_detect", lambda: "sixel")
    monkeypatch.setattr(graphics, "_kitty_supported", lambda: True)
    assert graphics.choose("auto") == graphics.Graphics("kitty")  # wezterm: both, Kitty quicker
    assert graphics.choose("sixel") == graphics.Graphics("sixel")
    assert graphics.choose("kitty") == graphics.Graphics("kitty")
    monkeypatch.setattr(graphics, "_kitty_supported", lambda: False)
    assert graphics.choose("auto") == graphics.Graphics("sixel")
    assert graphics.choose("kitty").mode == "cells"
    monkeypatch.setattr(graphics, "_detect", lambda: "cells")
    assert graphics.choose("auto") == graphics.Graphics("cells")  # silently: nothing asked for
    fallback = graphics.choose("sixel")
    assert fallback.mode == "cells"
    assert "does not report Sixel support" in (fallback.notice or "")

    def no_terminal() -> str:
        raise OSError("stdin is not a terminal")

    monkeypatch.setattr(graphics, "_detect", no_terminal)
    broken = graphics.choose("auto")
    assert broken.mode == "cells"
    assert broken.notice == "--graphics auto: stdin is not a terminal; drawing the video in cells"


# -- the shared geometry -------------------------------------------------------------------------


def test_overlay_geometry_is_in_image_pixels_in_tour_order() -> None:
    session = flying_session()
    view = session.latest()
    session.close()
    snap, georef = view.snapshot, view.frame.georef
    planned = sorted(
        (t for t in snap.targets if t.order_index is not None), key=lambda t: t.order_index
    )
    assert len(planned) >= 2
    # one target lost, one visited: the states the overlay draws differently
    lost, visited = snap.targets[0].target_id, snap.targets[1].target_id
    states = {lost: TargetState.LOST, visited: TargetState.VISITED}
    targets = tuple(replace(t, state=states.get(t.target_id, t.state)) for t in snap.targets)
    view = replace(view, snapshot=replace(snap, targets=targets))
    selection = Box(10, 20, 30, 40)
    marks = overlay(view, selection)

    drone = georef.to_pixel(np.array(snap.telemetry.position))
    np.testing.assert_allclose(marks.path[0], drone)
    np.testing.assert_allclose(marks.path[-1], georef.to_pixel(np.zeros(2)))
    np.testing.assert_allclose(marks.path[0], marks.drone)
    np.testing.assert_allclose(marks.path[-1], marks.home)
    stops = [georef.to_pixel(np.array(t.intercept_point)) for t in planned]
    np.testing.assert_allclose(marks.path[1:-1], stops)
    by_id = {m.target_id: m for m in marks.marks}
    assert list(by_id) == [t.target_id for t in snap.targets]
    for t in planned:
        m = by_id[t.target_id]
        assert m.intercept is not None
        assert m.intercept.order == t.order_index + 1
    for t in targets:
        m = by_id[t.target_id]
        assert m.box == (t.box.x, t.box.y, t.box.x + t.box.w, t.box.y + t.box.h)
        if t.target_id == lost:
            assert (m.colour, m.lost, m.tag) == (render.LOST, True, f"{lost}?")
        elif t.target_id == visited:
            assert (m.colour, m.visited, m.tag) == (render.DIM, True, f"{visited}✓")
        else:
            assert (m.colour, m.lost, m.visited) == (
                render.target_colour(t.target_id),
                False,
                False,
            )
            assert m.tag == str(t.target_id)
    assert marks.selection == (10, 20, 40, 60)


def test_placement_maps_image_pixels_to_the_surface_and_back_clamped() -> None:
    place = Placement(x0=80, y0=10, w=320, h=240, iw=640, ih=480)
    np.testing.assert_allclose(place.to_surface([[0, 0], [640, 480]]), [[80, 10], [400, 250]])
    assert place.to_image(240, 130) == (320.0, 240.0)
    assert place.to_image(0, 0) == (0.0, 0.0)
    assert place.to_image(1e6, 1e6) == (639.0, 479.0)
    assert Placement(0, 0, 0, 0, 640, 480).to_image(5, 5) is None


# -- the pixel painter ---------------------------------------------------------------------------


def _marks() -> Overlay:
    tracked = TargetMark(3, (100, 100, 200, 180), render.target_colour(3), False, False, None)
    lost = TargetMark(4, (300, 200, 420, 300), render.LOST, True, False, Intercept(500, 400, 1))
    return Overlay(
        marks=(tracked, lost),
        path=np.array([[50.0, 440.0], [500.0, 400.0], [600.0, 440.0]]),
        home=(600.0, 440.0),
        drone=(50.0, 440.0),
        selection=(20, 20, 60, 60),
    )


def test_pixel_painter_draws_each_mark_in_its_colour_where_the_geometry_says() -> None:
    frame = np.full((480, 640, 3), GREY, np.uint8)  # grey in BGR is grey in RGB
    out, place = pixels.paint(frame, _marks(), 800, 480)  # pillarboxed: 80 px each side
    assert place == Placement(80, 0, 640, 480, 640, 480)
    assert (out[:, :80] == render.BACKGROUND).all()
    assert (out[:, 720:] == render.BACKGROUND).all()

    def at(x: float, y: float) -> tuple[int, ...]:
        return tuple(int(v) for v in out[round(y), round(x) + 80])

    colour = render.target_colour(3)
    assert all(at(x, 100) == colour for x in range(105, 196))  # top edge, solid
    assert all(at(100, y) == colour for y in range(105, 176))  # left edge, solid
    assert at(150, 140) == GREY  # inside the box: the picture
    lost_edge = [at(x, 300) for x in range(300, 421)]  # the lost box's bottom edge
    on = [p == render.LOST for p in lost_edge]
    dashes = sum(a and not b for a, b in zip(on, [False, *on[:-1]], strict=True))
    assert dashes >= 8  # dashed: a dash every 16 px along 120 px
    assert 0.3 < sum(on) / len(on) < 0.85
    assert set(lost_edge) <= {render.LOST, GREY}
    assert at(500, 400) == render.LOST  # the intercept cross in the target's colour
    assert at(50, 440) == render.DRONE  # the drone diamond
    assert at(275, 420) == render.PATH  # midway along drone -> intercept
    assert at(40, 20) == render.SELECTION  # top edge of the selection box


def test_pixel_painter_survives_points_far_off_the_picture() -> None:
    far = replace(_marks(), drone=(1e9, -1e9), home=(math.nan, 0.0))
    out, _ = pixels.paint(np.zeros((48, 64, 3), np.uint8), far, 64, 48)
    assert out.shape == (48, 64, 3)
    out, place = pixels.paint(np.zeros((48, 64, 3), np.uint8), far, 0, 0)
    assert out.shape == (0, 0, 3)
    assert place.w == 0


# -- the app in pixel mode -----------------------------------------------------------------------


def pixel_app(mode: str) -> ConsoleApp:
    return ConsoleApp(flying_session(frames=5), autorun=False, graphics=mode)


async def _picture_shown(pilot, video: VideoPane) -> None:
    for _ in range(100):
        await pilot.pause(0.05)
        pilot.app.poll()
        if video._picture is not None and video._picture.image is not None:
            return
    pytest.fail("no picture reached the textual-image widget")


@pytest.mark.parametrize("mode", ["sixel", "kitty"])
def test_pixel_mode_mounts_textual_image_and_renders_the_frame(mode, monkeypatch) -> None:
    from textual.geometry import Region
    from textual_image.widget import SixelImage, TGPImage

    terminal = io.StringIO()  # textual-image writes Kitty graphics straight to the terminal
    monkeypatch.setattr(sys, "__stdout__", terminal)
    app = pixel_app(mode)

    async def run() -> None:
        async with app.run_test(size=SIZE) as pilot:
            video = app.query_one(VideoPane)
            await _picture_shown(pilot, video)
            placed = lambda: video._picture.region == video.content_region  # noqa: E731
            await wait_for(pilot, placed, 5, "the picture laid out over the pane")
            picture = video._picture
            assert isinstance(picture, {"sixel": SixelImage, "kitty": TGPImage}[mode])
            assert video.border_title == f"video ({mode})"
            assert picture.region == video.content_region
            cw, ch = graphics.cell_pixels()
            size = video.content_size
            assert picture.image.size == (size.width * cw, size.height * ch)
            # real pixels: the frame fills the picture along its limiting side
            full = (video.placement.w, video.placement.h)
            assert full[0] == picture.image.size[0] or full[1] == picture.image.size[1]
            if mode == "sixel":
                (impl,) = picture.children
                lines = impl.render_lines(Region(0, 0, size.width, size.height))
                assert any(seg.text.startswith("\x1bP") for seg in lines[-1])  # a DCS: sixels

    asyncio.run(run())
    app.session.close()
    if mode == "kitty":
        sent = terminal.getvalue()
        assert "\x1b_G" in sent  # image data
        assert "a=p" in sent  # and its placement
    else:
        assert terminal.getvalue() == ""  # Sixel goes through Textual's output


def test_pixel_mode_mouse_drag_marks_the_box_under_it() -> None:
    app = pixel_app("sixel")

    async def run() -> None:
        async with app.run_test(size=SIZE) as pilot:
            video = app.query_one(VideoPane)
            await _picture_shown(pilot, video)
            truth = next(t.box for t in app.view.frame.truth if t.in_frame)
            before = len(app.view.snapshot.targets)
            place, (cw, ch) = video.placement, graphics.cell_pixels()

            def cell(x: float, y: float, up: bool) -> tuple[int, int]:
                sx, sy = place.to_surface((x, y))
                rnd = math.ceil if up else math.floor
                return (rnd(sx / cw) + video.gutter.left, rnd(sy / ch) + video.gutter.top)

            start, end = (
                cell(truth.x, truth.y, False),
                cell(truth.x + truth.w, truth.y + truth.h, True),
            )
            await pilot.mouse_down(video, offset=start)
            await pilot.hover(video, offset=end)
            await pilot.mouse_up(video, offset=end)
            await pilot.pause()
            app.session.tick()
            app.poll()
            added = app.view.snapshot.targets[before:]
            assert len(added) == 1
            assert added[0].box.iou(truth) > 0.3, (added[0].box, truth)

    asyncio.run(run())
    app.session.close()


def test_views_keep_the_half_block_path_in_cells_mode() -> None:
    app = ConsoleApp(flying_session(frames=1), autorun=False, graphics="cells")

    async def run() -> None:
        async with app.run_test(size=SIZE) as pilot:
            await pilot.pause()
            app.poll()
            await pilot.pause()
            video = app.query_one(VideoPane)
            assert video._picture is None
            assert not video.children
            assert video.border_title == "video"
            assert isinstance(app.view, SessionView)
            assert video.render_line(video.content_size.height // 2).text.count("▀") > 10

    asyncio.run(run())
    app.session.close()
