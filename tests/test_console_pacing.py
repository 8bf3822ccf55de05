"""The console's screen pacing: the moving panes slow down when the mission loop needs the CPU."""

from __future__ import annotations

import asyncio
import threading

import pytest

from gcs.console.app import UI_HZ, ConsoleApp
from gcs.console.pacing import BACK_OFF, LATE_S, ScreenPacer
from tests.test_console_app import SIZE, make_session, wait_for


class Windows:
    """Feeds a pacer whole windows as the app's poll would: UI CPU, loop lag, video skipped."""

    def __init__(self, pacer: ScreenPacer) -> None:
        self.pacer = pacer
        self.t = self.cpu = self.skipped = 0.0
        pacer.observe(0.0, 0.0, 0.0, 0.0)

    def run(self, n: int, share: float, lag_s: float = 0.0, skip_s: float = 0.0) -> None:
        """`n` windows: the UI used `share` of a core, the loop `lag_s` late, `skip_s` skipped."""
        for _ in range(n):
            self.t += self.pacer.window_s
            self.cpu += share * self.pacer.window_s
            self.skipped += skip_s
            self.pacer.observe(self.t, self.cpu, lag_s, self.skipped)


def test_a_cheap_screen_on_a_loop_that_keeps_up_runs_at_the_full_rate() -> None:
    pacer = ScreenPacer(15.0)
    Windows(pacer).run(10, share=0.05, lag_s=0.01)
    assert pacer.hz == pytest.approx(15.0)
    assert pacer.due(1.0)
    pacer.drawn(1.0)
    assert not pacer.due(1.0 + 0.5 / 15.0)
    assert pacer.due(1.0 + 1.0 / 15.0)


def test_an_expensive_screen_slows_down_to_its_share_of_a_core_and_no_lower_than_min() -> None:
    pacer = ScreenPacer(15.0, min_hz=2.0, share=0.35)
    feed = Windows(pacer)
    feed.run(1, share=0.9)
    assert pacer.hz == pytest.approx(15.0 / BACK_OFF)
    feed.run(20, share=0.9)
    assert pacer.hz == pytest.approx(2.0)


def test_a_late_or_skipping_loop_slows_the_screen_even_when_the_screen_is_cheap() -> None:
    late = ScreenPacer(15.0)
    Windows(late).run(2, share=0.05, lag_s=LATE_S * 2)
    assert late.hz == pytest.approx(15.0 / BACK_OFF**2)
    skipping = ScreenPacer(15.0)
    Windows(skipping).run(1, share=0.05, lag_s=0.0, skip_s=0.5)
    assert skipping.hz == pytest.approx(15.0 / BACK_OFF)


def test_the_rate_comes_back_when_there_is_room_and_holds_in_between() -> None:
    pacer = ScreenPacer(15.0, share=0.35)
    feed = Windows(pacer)
    feed.run(20, share=0.9)
    slow = pacer.hz
    feed.run(5, share=0.3, lag_s=0.01)  # under budget, but not by much: hold
    assert pacer.hz == pytest.approx(slow)
    feed.run(5, share=0.1, lag_s=LATE_S * 0.8)  # the loop close to late: hold
    assert pacer.hz == pytest.approx(slow)
    feed.run(40, share=0.1, lag_s=0.01)
    assert pacer.hz == pytest.approx(15.0)


def test_the_console_slows_its_screen_while_the_mission_loop_is_held_up_then_recovers() -> None:
    async def run() -> None:
        session = make_session(playing=True)  # paced at x1 on the wall clock
        app = ConsoleApp(session)
        async with app.run_test(size=SIZE) as pilot:
            await wait_for(pilot, lambda: app.view is not None, 30, "the first frame")
            await wait_for(pilot, lambda: app.pacer.hz == pytest.approx(UI_HZ), 60, "full rate")
            held = threading.Event()
            session.submit(held.wait)  # the loop is held up, as by a slow vehicle call
            try:
                await wait_for(
                    pilot, lambda: app.pacer.hz < UI_HZ / BACK_OFF, 10, "the screen to slow"
                )
            finally:
                held.set()
            await wait_for(pilot, lambda: app.pacer.hz == pytest.approx(UI_HZ), 60, "full rate")

    asyncio.run(run())
