"""The operator console end to end: Pilot-driven missions, refusals, snapshots, the CLI."""

from __future__ import annotations

import asyncio
import functools
import math
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from gcs.cli import main
from gcs.console.app import ConsoleApp
from gcs.console.feed import SceneFeed
from gcs.console.refusals import NotNow, Unavailable
from gcs.console.session import MissionSession
from gcs.console.vehicles import KinematicLink, VehicleLink, open_link
from gcs.console.video import VideoPane
from pipeline.actions import Refusal
from pipeline.clock import MissionClock
from pipeline.engine import AddTarget, MissionEngine, MissionState, StartMission, TargetState
from pipeline.engine_config import EngineConfig
from pipeline.errors import ConfigError
from pipeline.observe import TruthObserver
from pipeline.types import Box, Telemetry
from pipeline.vehicle import KinematicLimits
from replay.scenario import load_scenario
from replay.synthetic import SyntheticScene

SIZE = (120, 40)


@functools.cache
def scene(scenario: str, duration_s: float | None) -> SyntheticScene:
    """Scenes are read-only and slow to set up: one per scenario for the whole module."""
    spec = load_scenario(scenario)
    return SyntheticScene(spec.replace(duration_s=duration_s) if duration_s else spec, seed=0)


def make_session(
    scenario: str = "crossing",
    *,
    link: VehicleLink | None = None,
    truth: bool = False,
    playing: bool = False,
    duration_s: float | None = 40.0,
    mark_truth: bool = False,
    drone_speed: float = 15.0,
) -> MissionSession:
    """A scene, an engine (exact planner: deterministic) and a link, low altitude to be quick."""
    config = EngineConfig(planner="exact", altitude=6.0, drone_speed=drone_speed)
    if link is None:
        link = KinematicLink(KinematicLimits(max_speed=drone_speed))
    engine = MissionEngine(config, observer=TruthObserver() if truth else None)
    feed = SceneFeed(scene(scenario, duration_s))
    return MissionSession(feed, engine, link, playing=playing, mark_truth=mark_truth)


async def wait_for(pilot, predicate, timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            pytest.fail(f"timed out after {timeout:g} s waiting for {what}")
        await pilot.pause(0.05)


def mission(app: ConsoleApp) -> MissionState | None:
    return app.view.snapshot.mission if app.view else None


class Notes(list):
    """Collects the app's notices (in place of the toasts)."""

    def __call__(self, message: str, **_: object) -> None:
        self.append(str(message))


def noted_app(session: MissionSession | None = None) -> tuple[ConsoleApp, Notes]:
    """An app on `session` (default: a fresh one) whose notices are collected, not shown."""
    app = ConsoleApp(session or make_session())
    notes = Notes()
    app.notify = notes  # type: ignore[method-assign]
    return app, notes


async def mark_with_keyboard(pilot, app: ConsoleApp, box) -> None:
    """m, arrows to the target's centre, shift+arrows to its size, enter."""
    video = app.query_one(VideoPane)
    await pilot.press("m")
    sel, step = video.selection, video._step_px()
    dx = round((box.center[0] - sel.center[0]) / step)
    dy = round((box.center[1] - sel.center[1]) / step)
    keys = ["right" if dx > 0 else "left"] * abs(dx) + ["down" if dy > 0 else "up"] * abs(dy)
    dw, dh = round((box.w - sel.w) / step), round((box.h - sel.h) / step)
    keys += ["shift+right" if dw > 0 else "shift+left"] * abs(dw)
    keys += ["shift+down" if dh > 0 else "shift+up"] * abs(dh)
    await pilot.press(*keys)
    chosen = video.selection
    assert chosen is not None
    assert chosen.iou(box) > 0.4, (chosen, box)
    await pilot.press("enter")
    assert video.selection is None


async def mark_with_mouse(pilot, app: ConsoleApp, box) -> None:
    """Drag from the box's top-left cell to its bottom-right cell on the video."""
    video = app.query_one(VideoPane)
    place = video.placement
    x0, y0, w, h, iw, ih = place.x0, place.y0, place.w, place.h, place.iw, place.ih

    def cell(x: float, y: float, up: bool) -> tuple[int, int]:
        col = x * w / iw + x0
        row = (y * h / ih + y0) / 2
        rnd = math.ceil if up else math.floor
        return (rnd(col) + video.gutter.left, rnd(row) + video.gutter.top)

    start, end = cell(box.x, box.y, False), cell(box.x + box.w, box.y + box.h, True)
    await pilot.mouse_down(video, offset=start)
    await pilot.hover(video, offset=end)
    await pilot.mouse_up(video, offset=end)


def truth_boxes_shown(app: ConsoleApp):
    return [t.box for t in app.view.frame.truth if t.in_frame]


def test_pilot_flies_a_whole_mission_marked_by_keyboard_and_mouse() -> None:
    async def run() -> None:
        session = make_session(drone_speed=30.0)  # a quick drone: half the frames to fly
        app = ConsoleApp(session)
        async with app.run_test(size=SIZE) as pilot:
            await wait_for(pilot, lambda: app.view is not None, 20, "the first frame")
            assert not app.view.playing
            assert app.view.frame.index == 0
            first, second = truth_boxes_shown(app)[:2]
            await mark_with_keyboard(pilot, app, first)
            await wait_for(pilot, lambda: len(app.view.snapshot.targets) == 1, 10, "target 1")
            await mark_with_mouse(pilot, app, second)
            await wait_for(pilot, lambda: len(app.view.snapshot.targets) == 2, 10, "target 2")
            marked = [t.box for t in app.view.snapshot.targets]
            truth = truth_boxes_shown(app)
            assert sorted(max(range(2), key=lambda k: m.iou(truth[k])) for m in marked) == [0, 1]
            session.speed = math.inf  # as fast as the CPU allows: the test's only shortcut
            await pilot.press("s", "space")
            await wait_for(
                pilot, lambda: mission(app) is MissionState.COMPLETE, 120, "the mission to end"
            )
            snap = app.view.snapshot
            assert len(snap.visited) == 2
            assert all(t.state is TargetState.VISITED for t in snap.targets)
            assert math.hypot(*snap.telemetry.position) <= session.engine.config.home_radius
            assert not snap.telemetry.in_air
            log = "\n".join(str(line) for line in app.query_one("#log").lines)
            assert "mission started" in log
            assert "landed: mission complete" in log
        assert session._stop.is_set()

    asyncio.run(run())


def test_impossible_actions_are_answered_with_a_notice() -> None:
    async def run() -> None:
        app, notes = noted_app()
        async with app.run_test(size=SIZE) as pilot:
            await wait_for(pilot, lambda: app.view is not None, 20, "the first frame")
            await pilot.press("s", "h", "r", "l", "c", "p")
            expected = (
                "mark a target first",
                "the mission is not flying",
                "the mission is not held",
                "the drone is on the ground",
                "the in-process drone needs no connection",
                "no targets to plan for",
            )
            await wait_for(
                pilot, lambda: all(e in "\n".join(notes) for e in expected), 5, "six notices"
            )
            assert mission(app) is MissionState.IDLE  # each was answered, none reached the engine

    asyncio.run(run())


class _SilentLink(KinematicLink):
    """A live-looking link that never connects and whose telemetry says the link is down."""

    name = "udpin://127.0.0.1:9"
    live = True
    fixed_speed = 1.0

    def status(self) -> str:
        return "LOST"

    def connect(self) -> None:
        """Never answers; the session keeps waiting."""


class _DroppingLink(KinematicLink):
    """The in-process drone whose link goes down after `lose_after` seconds of mission time."""

    def __init__(self, lose_after: float) -> None:
        super().__init__()
        inner, self.lose_after, self.down = self.vehicle, lose_after, False
        link = self

        class Vehicle:
            def __getattr__(self, name: str):
                return getattr(inner, name)

            def advance(self, t: float) -> Telemetry:
                link.down = t >= link.lose_after
                return replace(inner.advance(t), link_ok=not link.down)

        self.vehicle = Vehicle()  # type: ignore[assignment]

    def status(self) -> str:
        return "LOST" if self.down else "in-process"


def test_take_off_and_start_without_a_link_are_refused() -> None:
    session = make_session(link=_SilentLink())
    session.tick()
    assert session.refusal("take_off") == NotNow(
        Unavailable.NO_LINK, "no vehicle link: connect first (c)"
    )
    assert session.refusal("start") == NotNow(
        Unavailable.NO_TARGETS, "mark a target first: drag a box on the video, or press m"
    )
    assert session.refusal("speed") == NotNow(
        Unavailable.FIXED_SPEED, "the replay runs at x1 with a live vehicle"
    )
    marked = make_session(link=_SilentLink(), mark_truth=True)
    marked.tick()
    assert marked.latest().snapshot.targets
    assert marked.refusal("start") == NotNow(
        Unavailable.NO_LINK, "no vehicle link: connect first (c)"
    )


def test_a_refused_action_is_reported_and_the_frame_is_observed_once() -> None:
    # The console used to step a frame again when an action in it failed: the tracker learnt the
    # frame twice and every Kalman filter took its fix twice. Beside a session that never saw the
    # bad box, each filter must hold exactly the same belief, and the refusal must be told.
    refusing, reference = (make_session(playing=True, mark_truth=True) for _ in range(2))
    for _ in range(10):
        refusing.tick()
        reference.tick()
    refusing.act(AddTarget(Box(10.0, 10.0, 0.0, 5.0)))
    refusing.tick()
    reference.tick()
    got, want = refusing.latest().snapshot, reference.latest().snapshot
    assert got.time == want.time
    assert len(got.targets) == len(want.targets) == 2
    for a, b in zip(got.targets, want.targets, strict=True):
        assert (a.target_id, a.box) == (b.target_id, b.box)
        assert a.position == b.position
        assert a.velocity == b.velocity
        np.testing.assert_array_equal(a.position_cov, b.position_cov)
    assert [r.reason for r in got.refused] == [Refusal.BAD_BOX]
    warnings = [line for line in refusing.drain() if line.severity == "warning"]
    assert [line.kind for line in warnings] == ["action-refused"]
    assert "positive size" in warnings[0].text


def test_seeking_moves_the_video_but_never_the_clock_backwards() -> None:
    session = make_session(playing=True, truth=True, mark_truth=True)
    for _ in range(30):
        session.tick()
    before = session.latest()
    session.seek(-5.0)
    session.tick()
    after = session.latest()
    assert after.video_s == pytest.approx(0.0)
    assert after.frame.index == 0
    assert after.snapshot.time == pytest.approx(before.snapshot.time + 1 / 30)
    session.seek(+3.0)
    session.tick()
    assert session.latest().video_s == pytest.approx(3.0)
    assert session.latest().snapshot.time == pytest.approx(before.snapshot.time + 2 / 30)


def test_when_the_video_ends_mid_mission_the_drone_comes_home() -> None:
    session = make_session("paper-multi", playing=True, truth=True, mark_truth=True)
    session.feed = SceneFeed(scene("paper-multi", 2.0))
    session.tick()
    session.act(StartMission())
    for _ in range(3000):
        session.tick()
        if session.latest().snapshot.mission is MissionState.COMPLETE:
            break
    view = session.latest()
    assert view.ended
    assert view.snapshot.mission is MissionState.COMPLETE
    assert len(view.snapshot.visited) < 6  # two seconds were not enough for all six
    assert math.hypot(*view.snapshot.telemetry.position) <= 3.0
    log = [line.text for line in session.drain()]
    assert "the video ended: returning home" in log


def test_console_drives_the_simulated_vehicle_through_a_mission(tmp_path) -> None:
    link = open_link("sim", time_scale=4.0)
    # Ground truth observes: on a loaded machine the loop skips video to keep pace with the live
    # vehicle, and a tracker can lose a target it jumped past. This test is about the link.
    session = make_session("paper-single", link=link, truth=True)
    session.speed = link.fixed_speed

    async def run() -> None:
        app = ConsoleApp(session)
        async with app.run_test(size=SIZE) as pilot:
            await wait_for(
                pilot, lambda: app.view is not None and app.view.link == "connected", 30, "link"
            )
            await mark_with_keyboard(pilot, app, truth_boxes_shown(app)[0])
            await wait_for(pilot, lambda: app.view.snapshot.targets, 10, "the marked target")
            await pilot.press("s", "space")
            await wait_for(
                pilot, lambda: mission(app) is MissionState.COMPLETE, 60, "the mission to end"
            )
            snap = app.view.snapshot
            assert len(snap.visited) == 1
            assert snap.telemetry.flight_mode != "UNKNOWN"
            assert not snap.telemetry.in_air
            # home within the engine's radius when it ordered the landing; the drift while the
            # autopilot lands (at 4x clock) is the vehicle's
            assert math.hypot(*snap.telemetry.position) <= 10.0
            log = "\n".join(str(line) for line in app.query_one("#log").lines)
            assert "back at home" in log
            assert "landed: mission complete" in log

    try:
        asyncio.run(run())
    finally:
        link.close()
    assert link.sim is not None
    assert link.sim.exited()


# -- snapshots (fixed size, fixed frames, no clocks) ---------------------------------------------


def scripted_app(link: VehicleLink | None = None, frames: int = 60) -> ConsoleApp:
    """paper-multi on ground truth with the exact planner, stepped by hand: always the same."""
    session = make_session("paper-multi", link=link, truth=True, playing=True, mark_truth=True)
    session.tick()
    session.act(StartMission())
    for _ in range(frames):
        session.tick()
    return ConsoleApp(session, autorun=False)


async def _settle(pilot) -> None:
    await pilot.pause()
    pilot.app.poll()
    pilot.app.clear_notifications()
    await pilot.pause()


def test_snapshot_main_screen(snap_compare) -> None:
    assert snap_compare(scripted_app(), terminal_size=SIZE, run_before=_settle)


def test_snapshot_main_screen_small_terminal(snap_compare) -> None:
    assert snap_compare(scripted_app(), terminal_size=(80, 24), run_before=_settle)


def test_snapshot_help_screen(snap_compare) -> None:
    assert snap_compare(
        scripted_app(frames=1), terminal_size=SIZE, press=["question_mark"], run_before=_settle
    )


def test_snapshot_lost_link(snap_compare) -> None:
    app = scripted_app(link=_DroppingLink(lose_after=1.5))
    assert app.session.latest().snapshot.mission is MissionState.PAUSED
    assert snap_compare(app, terminal_size=SIZE, run_before=_settle)


# -- the command line ----------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["console", "--source", "synthetic:nope"], "unknown scenario 'nope'"),
        (["console", "--source", "clip.xyz"], "expected synthetic:SCENARIO[:SEED], FILE.mcap"),
        (["console", "--source", "synthetic:crossing", "--vehicle", "bogus"], "expected kinematic"),
        (["console", "--source", "missing.mcap"], "missing.mcap"),
        (["console", "--source", "synthetic:crossing", "--time-scale", "0"], "--time-scale"),
    ],
)
def test_cli_reports_bad_choices_in_one_line(argv, message, capsys) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err
    assert "Traceback" not in err


def test_demo_falls_back_to_the_in_process_drone_when_the_sim_cannot_start(monkeypatch) -> None:
    from gcs.console import launch as launch_module
    from pipeline.errors import VehicleError

    def broken(spec: str, time_scale: float = 1.0) -> VehicleLink:
        raise VehicleError("cannot start the simulated vehicle: no python")

    monkeypatch.setattr(launch_module, "open_link", broken)
    started = launch_module.launch("synthetic:crossing", "sim", fallback=True)
    assert isinstance(started.session.link, KinematicLink)
    assert "flying the in-process drone instead" in started.notices[0]
    started.session.close()
    with pytest.raises(VehicleError):
        launch_module.launch("synthetic:crossing", "sim")


def test_video_cells_map_back_to_image_pixels() -> None:
    async def run() -> None:
        app = ConsoleApp(make_session(), autorun=False)
        app.session.tick()
        async with app.run_test(size=SIZE) as pilot:
            await _settle(pilot)
            video = app.query_one(VideoPane)
            place = video.placement
            x0, y0, w, h, iw, ih = place.x0, place.y0, place.w, place.h, place.iw, place.ih
            # the cell at the picture's middle maps to the middle of the image, within a cell
            col, row = x0 + w // 2, (y0 + h // 2) // 2
            x, y = video.image_point(col, row)
            assert abs(x - iw / 2) <= iw / w
            assert abs(y - ih / 2) <= 2 * ih / h
            assert video.image_point(-50, -50) == (0.0, 0.0)  # clamped onto the picture
            assert np.isfinite(video.image_point(10**4, 10**4)).all()

    asyncio.run(run())


def test_land_brings_the_drone_down_and_holds_the_mission() -> None:
    session = make_session(playing=True, truth=True, mark_truth=True)
    session.tick()
    session.act(StartMission())  # takes off first
    for _ in range(30):
        session.tick()
    assert session.latest().snapshot.mission is MissionState.ACTIVE
    assert session.latest().snapshot.telemetry.in_air
    session.land()
    for _ in range(150):
        session.tick()
    snap = session.latest().snapshot
    assert snap.mission is MissionState.HELD
    assert not snap.telemetry.in_air
    assert session.refusal("land").message == "the drone is on the ground"
    assert "landing where it is" in [line.text for line in session.drain()]


def test_an_mcap_recording_plays_and_seeks() -> None:
    from gcs.console.feed import open_feed

    recording = Path(__file__).resolve().parents[1] / "data" / "sample.mcap"
    if not recording.exists():
        pytest.skip("data/sample.mcap is not in this checkout")
    feed = open_feed(str(recording))
    first = feed.next_frame()
    assert first is not None
    assert first.image.ndim == 3
    feed.seek(1.0)
    later = feed.next_frame()
    assert later is not None
    assert later.timestamp == pytest.approx(1.0, abs=0.1)
    with pytest.raises(ConfigError, match=r"--topic applies to an \.mcap source only"):
        open_feed("synthetic:crossing", topic="/camera")


class _LiveLink(KinematicLink):
    """The in-process drone dressed as a live link: wall-clock paced, connected at once."""

    live = True
    fixed_speed = 1.0

    def status(self) -> str:
        return "connected"


def test_a_live_vehicle_loop_that_falls_behind_skips_video_to_keep_up() -> None:
    wall = [0.0]  # the wall clock, moved by hand

    def clock() -> MissionClock:
        return MissionClock(1.0, now=lambda: wall[0])

    session = make_session(link=_LiveLink(), playing=True, truth=True)
    session.ops.connected_once = True
    session.clock = clock()
    for _ in range(5):
        session.tick()
    before = session.latest()
    session.clock.anchor(before.snapshot.time)
    wall[0] += 3.0  # 3 s behind the clock
    session.tick()
    after = session.latest()
    assert after.video_s == pytest.approx(before.video_s + 3.0, abs=0.1)
    assert after.snapshot.time == pytest.approx(before.snapshot.time + 3.0, abs=0.1)
    assert any("slower than real time" in line.text for line in session.drain())
    replay = make_session(playing=True, truth=True)  # the in-process drone waits for the loop
    replay.clock = clock()
    replay.tick()
    replay.clock.anchor(replay.latest().snapshot.time)
    wall[0] += 3.0
    replay.tick()
    assert replay.latest().video_s == pytest.approx(1 / 30)


def offered(app: ConsoleApp, title: str) -> bool:
    """Whether the command palette has searched and highlights the command called `title`."""
    from textual.command import CommandList
    from textual.css.query import NoMatches

    try:
        hits = app.screen.query_one(CommandList)
    except NoMatches:
        return False
    at = hits.highlighted
    return at is not None and title in str(hits.get_option_at_index(at).prompt)


def test_the_command_palette_offers_every_action_and_runs_it() -> None:
    from gcs.console.actions import ACTIONS

    async def run() -> None:
        app, notes = noted_app()
        async with app.run_test(size=SIZE) as pilot:
            await wait_for(pilot, lambda: app.view is not None, 20, "the first frame")
            await pilot.press("ctrl+p")
            await pilot.press(*"start mission")
            await wait_for(pilot, lambda: offered(app, "Start mission"), 5, "the palette's hit")
            await pilot.press("enter")
            await wait_for(pilot, lambda: any("mark a target" in n for n in notes), 5, "notice")
        titles = {a.title for a in ACTIONS}
        assert {"Start mission", "Mark a target", "Return home", "Re-plan now", "Land"} <= titles
        assert len({a.action for a in ACTIONS}) == len(ACTIONS)  # one entry per action
        assert all(callable(getattr(app, f"action_{a.action.split('(')[0]}")) for a in ACTIONS)

    asyncio.run(run())


def test_delete_removes_the_target_under_the_table_cursor() -> None:
    async def run() -> None:
        app, notes = noted_app(make_session(mark_truth=True, truth=True))
        async with app.run_test(size=SIZE) as pilot:
            await wait_for(pilot, lambda: app.view and app.view.snapshot.targets, 20, "targets")
            ids = sorted(t.target_id for t in app.view.snapshot.targets)
            await pilot.press("d")
            await wait_for(
                pilot, lambda: len(app.view.snapshot.targets) == len(ids) - 1, 5, "the delete"
            )
            assert sorted(t.target_id for t in app.view.snapshot.targets) == ids[1:]
            for left in range(len(ids) - 2, -1, -1):
                await pilot.press("d")
                await wait_for(
                    pilot, lambda n=left: len(app.view.snapshot.targets) == n, 5, "a delete"
                )
            await pilot.press("d")
            await wait_for(pilot, lambda: "no target to delete" in notes, 5, "the notice")

    asyncio.run(run())
