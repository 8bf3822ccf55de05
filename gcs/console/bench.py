"""`uavgcs bench console`: does the console keep up? Screen and mission rates, headless.

Runs the real app (Textual's headless driver) at a terminal size on the built-in scene with N
targets marked from ground truth and the mission flying on the in-process drone, for a few
seconds of wall clock, and counts: screen refreshes per second (what the operator sees), views
drawn per second, mission frames per second (the worker thread), and the cost of one video and
one map drawing on their own. The goal is >= 10 screen updates per second at 120x40 with 10
targets.
"""

from __future__ import annotations

import argparse
import asyncio
import time

from gcs.bench.report import print_table, write_json
from pipeline.errors import ConfigError


def _size(text: str) -> tuple[int, int]:
    try:
        cols, rows = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise ConfigError(f"--size must be COLSxROWS, got {text!r}") from None
    if cols < 40 or rows < 12:
        raise ConfigError(f"--size {text}: the console needs at least 40x12")
    return cols, rows


def run(args: argparse.Namespace) -> int:
    cols, rows = _size(args.size)
    if not 1 <= args.targets <= 50 or not args.seconds > 0:
        raise ConfigError("--targets must be 1..50 and --seconds positive")
    figures = asyncio.run(_measure(cols, rows, args.targets, args.seconds))
    print_table(
        f"Operator console at {cols}x{rows}, {args.targets} targets (headless, in-process drone)",
        list(figures),
        [list(figures.values())],
        explain={
            "screen refreshes/s": "times a second the terminal was redrawn (the goal: 10 or more)",
            "views drawn/s": "mission views the panes showed a second",
            "mission frames/s": "video frames the mission loop went through a second",
            "video draw ms / map draw ms": "wall-clock time to draw the video or the map pane once",
        },
    )
    write_json(args.json, {"size": args.size, "targets": args.targets, **figures})
    return 0


async def _measure(cols: int, rows: int, targets: int, seconds: float) -> dict[str, float]:
    from gcs.console.app import ConsoleApp
    from gcs.console.feed import SceneFeed
    from gcs.console.mapview import draw_map
    from gcs.console.session import MissionSession
    from gcs.console.vehicles import KinematicLink
    from gcs.console.video import draw_video
    from pipeline.engine import MissionEngine
    from replay.scenario import load_scenario
    from replay.synthetic import SyntheticScene

    spec = load_scenario("paper-multi").with_target_count(targets).replace(duration_s=60.0)
    feed = SceneFeed(SyntheticScene(spec, seed=0))
    feed.scene.frame(0)  # the scene's one-off set-up is not the console's cost
    session = MissionSession(feed, MissionEngine(), KinematicLink(), mark_truth=True)
    app = ConsoleApp(session, autostart_s=0.0)
    async with app.run_test(size=(cols, rows)) as pilot:
        refreshes = 0
        screen = app.screen
        inner = screen._compositor_refresh

        def counted() -> None:
            nonlocal refreshes
            refreshes += 1
            inner()

        screen._compositor_refresh = counted  # type: ignore[method-assign]
        while app.view is None or app.view.snapshot.order == ():
            await pilot.pause(0.1)
        r0, v0, f0, t0 = refreshes, app._shown, app.view.frame.index, time.perf_counter()
        await pilot.pause(seconds)
        dt = time.perf_counter() - t0
        view = app.view
        shown = (refreshes - r0) / dt, (app._shown - v0) / dt, (view.frame.index - f0) / dt
        video, mapv = app.query_one("#video").content_size, app.query_one("#map").content_size
    t = time.perf_counter()
    for _ in range(10):
        draw_video(view, video.width, video.height)[0].strips()
    video_ms = (time.perf_counter() - t) * 100
    t = time.perf_counter()
    for _ in range(10):
        draw_map(view, max(mapv.width, 1), max(mapv.height, 1))[0].strips()
    map_ms = (time.perf_counter() - t) * 100
    return {
        "screen refreshes/s": shown[0],
        "views drawn/s": shown[1],
        "mission frames/s": shown[2],
        "video draw ms": video_ms,
        "map draw ms": map_ms,
    }
