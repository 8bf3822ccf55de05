"""What the operator reads: the header's mission state, the plan in words, refusals, small screens.

Pilot tests drive the real app; snapshots lock the screens at 80x24 and 120x40.
"""

from __future__ import annotations

import asyncio
import dataclasses
import threading

import pytest
from textual.widgets import Footer

from gcs.console.app import ConsoleApp
from gcs.console.feed import SceneFeed
from gcs.console.panels import PlanPane, StatusLine, replan_words
from gcs.console.status import MissionStatus, mission_status
from gcs.console.vehicles import KinematicLink
from pipeline.engine import MissionState, ReturnHome, StartMission
from pipeline.snapshot import Replan
from tests.test_console_app import Notes, _settle, make_session, scene, wait_for

SMALL, LARGE = (80, 24), (120, 40)


class _SlowTakeOffLink(KinematicLink):
    """The in-process drone as a live link whose take-off lasts until the test releases it."""

    live = True
    fixed_speed = 1.0

    def __init__(self) -> None:
        super().__init__()
        self.release = threading.Event()

    def status(self) -> str:
        return "connected"

    def take_off(self, altitude: float) -> None:
        self.release.wait(30.0)
        super().take_off(altitude)


def _taking_off_session():
    link = _SlowTakeOffLink()
    session = make_session("paper-multi", link=link, truth=True, playing=True, mark_truth=True)
    session.ops.connected_once = True
    session.tick()
    session.act(StartMission())  # not in the air: the console takes off first (busy)
    session.tick()
    return session, link


def _header(app: ConsoleApp) -> str:
    return str(app.query_one(StatusLine).render())


def test_the_header_says_taking_off_while_the_drone_climbs_then_the_engines_state() -> None:
    session, link = _taking_off_session()
    try:
        view = session.latest()
        assert view.busy == "take-off"
        assert view.snapshot.mission is MissionState.IDLE  # the engine waits for the climb
        status = mission_status(view)
        assert status.label == "TAKING OFF"
        assert "climbing" in status.detail
    finally:
        link.release.set()
    for _ in range(200):
        session.tick()
        if session.latest().snapshot.mission is MissionState.ACTIVE:
            break
    assert mission_status(session.latest()).label == "ACTIVE"


def test_idle_in_the_air_says_so() -> None:
    """A drone that took off but has no mission (t, or a start that did not follow) is IDLE in
    the air, not plain IDLE as on the ground."""
    session = make_session("paper-multi", truth=True, playing=True, mark_truth=True)
    session.tick()
    view = session.latest()
    assert mission_status(view) == MissionStatus("IDLE", "cyan", "")
    flying = dataclasses.replace(view.snapshot.telemetry, in_air=True, altitude=12.0)
    view = dataclasses.replace(view, snapshot=dataclasses.replace(view.snapshot, telemetry=flying))
    assert mission_status(view).detail == "in the air, 12.0 m: s starts"


def _ended_early_session():
    """paper-multi flown until the first visit, then sent home and landed: an early end."""
    session = make_session("paper-multi", truth=True, playing=True, mark_truth=True)
    session.tick()
    session.act(StartMission())
    for _ in range(3000):
        session.tick()
        if session.latest().snapshot.visited:
            break
    session.act(ReturnHome())
    for _ in range(3000):
        session.tick()
        if session.latest().snapshot.mission is MissionState.COMPLETE:
            break
    return session


def test_an_early_end_is_never_called_complete() -> None:
    session = _ended_early_session()
    view = session.latest()
    assert view.snapshot.mission is MissionState.COMPLETE  # the engine's end state ...
    visited, total = len(view.snapshot.visited), len(view.snapshot.targets)
    assert 0 < visited < total
    status = mission_status(view)  # ... told as what it was
    assert status.label == "LANDED"
    assert status.detail.startswith(f"ended early: {visited} of {total} visited")
    assert "operator" in status.detail  # and why
    log = [line.text for line in session.drain()]
    assert any(text.startswith(f"landed: ended early, {visited} of {total}") for text in log)
    assert "landed: mission complete" not in log


def test_marking_after_the_video_ended_is_refused_with_a_message() -> None:
    async def run() -> None:
        session = make_session(playing=True)
        session.feed = SceneFeed(scene("crossing", 0.3))
        app = ConsoleApp(session)
        notes = Notes()
        app.notify = notes  # type: ignore[method-assign]
        async with app.run_test(size=LARGE) as pilot:
            await wait_for(pilot, lambda: app.view is not None and app.view.ended, 20, "the end")
            await pilot.press("m")
            refused = lambda: any("the video has ended" in n for n in notes)  # noqa: E731
            await wait_for(pilot, refused, 5, "the refusal")
            assert app.query_one("#video").selection is None
            assert not app.view.snapshot.targets

    asyncio.run(run())


def _replan(old, new, gain, switched, decision="", band=0.0) -> Replan:
    return Replan(1.0, 30, "prediction drift", old, new, gain, switched, 20.0, decision, band)


def test_the_plan_pane_says_the_last_replan_in_words() -> None:
    # a gain is the forecast's, with its noise once measured: the events pane's words
    assert replan_words(_replan((1, 2), (2, 1), 3.04, True, band=1.46)) == (
        "new order (prediction drift): forecast 3.0 ± 1.5 s quicker"
    )
    assert replan_words(_replan((1, 2), (2, 1), 3.04, True)) == (
        "new order (prediction drift): forecast 3.0 s quicker"
    )
    catch = "about to catch the next target"
    committed = replan_words(_replan((1, 2), (2, 1), 24.06, False, catch, band=2.0))
    assert committed.startswith("stays on target 1 (about to catch the next target)")
    assert committed.endswith("the other order: forecast 24.1 ± 2.0 s quicker")
    assert "+" not in committed
    why = "forecast 0.00 s quicker, not more than 0.20 s"
    assert replan_words(_replan((1, 2), (1, 2), 0.0, False, why)) == f"order kept ({why})"


def test_the_displayed_order_is_steady_while_idle_or_held() -> None:
    pane = PlanPane()
    idle = MissionState.IDLE
    assert pane._steady((1, 2, 3), idle, 0.0) == (1, 2, 3)
    assert pane._steady((2, 1, 3), idle, 0.5) == (1, 2, 3)  # a flip is not shown at once
    assert pane._steady((1, 2, 3), idle, 1.0) == (1, 2, 3)
    assert pane._steady((2, 1, 3), idle, 1.5) == (1, 2, 3)
    assert pane._steady((2, 1, 3), idle, 3.6) == (2, 1, 3)  # held for 2 s: shown
    assert pane._steady((2, 1), idle, 3.7) == (2, 1)  # the targets changed: at once
    assert pane._steady((1, 2), MissionState.ACTIVE, 3.8) == (1, 2)  # in flight: as it is


def test_a_small_terminal_keeps_help_and_quit_in_the_footer_and_switches_panes() -> None:
    async def run() -> None:
        app = ConsoleApp(make_session(), autorun=False)
        app.session.tick()
        async with app.run_test(size=SMALL) as pilot:
            app.poll()
            footer = app.query_one(Footer)
            await wait_for(pilot, lambda: footer.query("FooterKey"), 10, "the footer's keys")
            await pilot.pause()
            shown = {
                key.description: key.region
                for key in footer.query("FooterKey")
                if key.region.width  # laid out on the screen
            }
            for name in ("help", "quit"):
                assert name in shown
                assert shown[name].right <= SMALL[0]
            assert app.query_one("#targets").display
            assert not app.query_one("#map").display
            await pilot.press("w")
            assert app.query_one("#map").display
            assert not app.query_one("#targets").display
            await pilot.press("w")
            assert app.query_one("#log").display
            assert not app.query_one("#plan").display
            await pilot.press("w")
            assert app.query_one("#targets").display
            assert app.query_one("#plan").display

    asyncio.run(run())


def test_the_selection_footer_shows_its_keys() -> None:
    async def run() -> None:
        app = ConsoleApp(make_session(), autorun=False)
        app.session.tick()
        async with app.run_test(size=LARGE) as pilot:
            app.poll()
            await pilot.press("m")
            await pilot.pause()
            keys = {key.description for key in app.query_one(Footer).query("FooterKey")}
            assert {"move", "resize", "scale", "confirm box", "cancel box"} <= keys
            await pilot.press("escape")
            await pilot.pause()
            keys = {key.description for key in app.query_one(Footer).query("FooterKey")}
            assert "move" not in keys

    asyncio.run(run())


# -- snapshots -----------------------------------------------------------------------------------


def _early_app() -> ConsoleApp:
    return ConsoleApp(_ended_early_session(), autorun=False)


@pytest.mark.parametrize("size", [SMALL, LARGE], ids=["80x24", "120x40"])
def test_snapshot_taking_off(snap_compare, size) -> None:
    session, link = _taking_off_session()
    try:
        assert snap_compare(ConsoleApp(session, autorun=False), terminal_size=size,
                            run_before=_settle)  # fmt: skip
    finally:
        link.release.set()


@pytest.mark.parametrize("size", [SMALL, LARGE], ids=["80x24", "120x40"])
def test_snapshot_ended_early(snap_compare, size) -> None:
    assert snap_compare(_early_app(), terminal_size=size, run_before=_settle)
