"""The console's layout at 80x24, 120x40 and 160x50: the footer keeps help and quit, every pane
it shows holds its text, notices stay over the picture, and a large terminal shows every pane.

Pilot tests on the real app: regions are read from the laid-out screen.
"""

from __future__ import annotations

import asyncio
import dataclasses

import pytest
from textual.geometry import Region
from textual.widgets import Footer

from gcs.console.app import ConsoleApp
from gcs.console.panels import PlanPane
from pipeline.engine import StartMission
from pipeline.snapshot import Replan
from pipeline.stability import Stability
from tests.test_console_app import make_session, wait_for

SIZES = [(80, 24), (120, 40), (160, 50)]
IDS = ["80x24", "120x40", "160x50"]
PANES = ("#video", "#map", "#targets", "#vehicle", "#plan", "#log")
NEW_ORDER = Replan(30.0, 900, "prediction drift", (3, 1, 2), (1, 3, 2), 12.34, True, 40.0, "")
COMMITTED = Replan(
    30.0, 900, "prediction drift", (3, 1, 2), (1, 3, 2), 24.06, False, 40.0,
    "about to catch the next target",
)  # fmt: skip


def _flying_app() -> ConsoleApp:
    """paper-multi in flight on ground truth, the plan pane with many re-plans behind it."""
    session = make_session("paper-multi", truth=True, playing=True, mark_truth=True)
    session.tick()
    session.act(StartMission())
    for _ in range(40):
        session.tick()
    return ConsoleApp(session, autorun=False)


def _with_plan(app: ConsoleApp, replan: Replan):
    """The app's view with `replan` as the last re-plan and a long mission's counts."""
    snap = dataclasses.replace(
        app.view.snapshot, last_replan=replan, replans=143, stability=Stability(38, 12, 90.0)
    )
    return dataclasses.replace(app.view, snapshot=snap)


def _holds_its_text(pane) -> bool:
    """Whether the pane's content, laid out at its width, fits its height (nothing cut)."""
    inner = pane.content_size
    return pane.get_content_height(inner, inner, inner.width) <= inner.height


@pytest.mark.parametrize("size", SIZES, ids=IDS)
def test_every_size_keeps_help_quit_and_the_plan_readable(size) -> None:
    async def run() -> None:
        app = _flying_app()
        async with app.run_test(size=size) as pilot:
            app.poll()
            footer = app.query_one(Footer)

            def laid_out() -> dict:
                return {
                    k.description: k.region for k in footer.query("FooterKey") if k.region.width
                }

            await wait_for(pilot, lambda: {"help", "quit"} <= set(laid_out()), 10, "help and quit")
            keys = laid_out()
            for name in ("help", "quit"):
                assert keys[name].right <= size[0], name
            plan = app.query_one(PlanPane)
            longest = COMMITTED if size[0] >= 120 else NEW_ORDER  # 80x24: a new order's words
            plan.show(_with_plan(app, longest))
            await pilot.pause()
            assert _holds_its_text(plan), f"the plan pane cuts its text at {size}"
            shown = [p for p in PANES if app.query_one(p).display]
            if size[0] >= 120:
                assert shown == list(PANES)  # a large terminal shows every pane at once
            screen = Region(0, 0, *size)
            regions = [app.query_one(p).region for p in shown]
            for k, region in enumerate(regions):
                assert screen.contains_region(region)
                assert region.width >= 20, shown[k]
                assert not any(region.overlaps(other) for other in regions[k + 1 :])

    asyncio.run(run())


@pytest.mark.parametrize("size", SIZES, ids=IDS)
def test_notices_stay_over_the_picture(size) -> None:
    """Three notices at once cover only the video, never the header or a text pane."""

    async def run() -> None:
        app = _flying_app()
        async with app.run_test(size=size, notifications=True) as pilot:
            app.poll()
            for k in range(3):  # as long as the console's longest (the slowness warning)
                app.notify(f"{k}: the loop is slower than real time: 2 s of video skipped in 10 s")
            await wait_for(pilot, lambda: len(app.screen.query("Toast")) >= 3, 10, "the notices")
            await pilot.pause()
            video = app.query_one("#video").region
            for toast in app.screen.query("Toast"):
                assert video.contains_region(toast.region), (toast.region, video)

    asyncio.run(run())
