"""The operator console: a Textual app over a `MissionSession`.

The app only draws and forwards: the session's thread runs the mission loop, the app polls its
latest view on a timer (`UI_HZ`) and queues the operator's requests. Impossible requests are
answered with a notice (the session's `refusal`), never an exception.
"""

from __future__ import annotations

import asyncio
import math
import threading
import time
from collections.abc import Sequence
from typing import ClassVar, Protocol

from textual.app import App, ComposeResult
from textual.binding import Binding, BindingType
from textual.containers import Horizontal, Vertical
from textual.widgets import Footer

from gcs.console.actions import ACTIONS
from gcs.console.commands import OperatorCommands
from gcs.console.help import HelpScreen
from gcs.console.mapview import MapPane
from gcs.console.pacing import ScreenPacer
from gcs.console.panels import EventLog, PlanPane, StatusLine, TargetsTable, VehiclePane
from gcs.console.refusals import Unavailable
from gcs.console.session import SPEEDS, MissionSession, SessionView
from gcs.console.stopping import ConsoleStopper
from gcs.console.video import VideoPane
from pipeline.engine import (
    AddTarget,
    HoldMission,
    MissionState,
    RemoveTarget,
    ReplanNow,
    ResumeMission,
    ReturnHome,
    StartMission,
)

UI_HZ = 15.0  # video, map and status line at most (`ScreenPacer` lowers it for the mission)
TEXT_HZ = 2.0  # the text panes: a table update re-renders it whole (a third of a refresh at 4 Hz)
NARROW = 100  # below this many columns the map shares its place with the targets (w switches)
SHORT = 30  # below this many rows the event log shares its place with the plan (w switches)
WIDE = 120  # from this many columns the plan pane gets the width its sentences need
TALL = 36  # from this many rows the bottom panes get two more lines
LARGE = (160, 50)  # from this many columns and rows the panes grow
PANES = ("", "pane-map", "pane-log")  # what w cycles through on a small terminal
FOOTER_FIRST = ("help", "quit")  # a narrow footer is cut from the right: these stay in view


class _Shows(Protocol):
    """A pane that draws the session's view."""

    def show(self, view: SessionView) -> None: ...


class ConsoleApp(App[None]):
    """Video, map, targets, vehicle, plan and log around one mission session.

    Notices (toasts) stack at the top left, over the picture and never over a text pane, so no
    state the operator reads is hidden; each is also a line of the event log.
    """

    TITLE = "uavgcs console"
    COMMANDS = App.COMMANDS | {OperatorCommands}
    CSS = """
    Screen { layout: vertical; }
    #main { height: 1fr; }
    #video { width: 3fr; }
    #side { width: 2fr; }
    #map { height: 1fr; }
    #targets { height: 12; }
    #bottom { height: 8; }
    #vehicle { width: 1fr; height: 100%; }
    #plan { width: 1fr; height: 100%; }
    #log { width: 2fr; height: 100%; }
    Screen.narrow #map { display: none; }
    Screen.narrow #side { width: 42; }
    Screen.narrow #targets { height: 1fr; }
    Screen.narrow.pane-map #map { display: block; }
    Screen.narrow.pane-map #targets { display: none; }
    Screen.short #log { display: none; }
    Screen.short #bottom { height: 8; }
    Screen.short.pane-log #log { display: block; }
    Screen.short.pane-log #plan { display: none; }
    Screen.wide #vehicle { width: 30; }
    Screen.wide #plan { width: 1fr; }
    Screen.wide #log { width: 1fr; }
    Screen.tall #bottom { height: 10; }
    Screen.large #targets { height: 1fr; }
    Screen.large #map { height: 2fr; }
    Screen.large #bottom { height: 12; }
    ToastRack { dock: top; align: left top; margin-top: 2; margin-bottom: 0; max-height: 50%; }
    ToastHolder { align-horizontal: left; }
    Toast { max-width: 44; padding: 0 1; }
    Screen.narrow Toast { max-width: 34; }
    """
    BINDINGS: ClassVar[list[BindingType]] = [
        Binding(a.keys, a.action, a.label, show=a.footer, priority=a.action == "quit")
        for a in sorted(ACTIONS, key=lambda a: a.action not in FOOTER_FIRST)
    ]

    def __init__(
        self,
        session: MissionSession,
        *,
        autorun: bool = True,
        autostart_s: float | None = None,
        notices: Sequence[str] = (),
        graphics: str = "cells",
    ) -> None:
        """`graphics`: how the video is drawn, "cells", "kitty" or "sixel" (`graphics.choose`)."""
        super().__init__()
        self.session = session
        self._autorun = autorun
        self._autostart_s = autostart_s
        self._notices = tuple(notices)
        self.graphics = graphics
        self._thread: threading.Thread | None = None
        self.stopper: ConsoleStopper | None = None
        self._shown = -1
        self.pacer = ScreenPacer(UI_HZ)
        self._text_shown = -math.inf
        self.view: SessionView | None = None
        self._pane = 0  # index into PANES

    def compose(self) -> ComposeResult:
        yield StatusLine(id="status")
        with Horizontal(id="main"):
            yield VideoPane(self.graphics, UI_HZ, id="video")
            with Vertical(id="side"):
                yield MapPane(id="map")
                yield TargetsTable(id="targets")
        with Horizontal(id="bottom"):
            yield VehiclePane(id="vehicle")
            yield PlanPane(id="plan")
            yield EventLog(id="log", wrap=True, max_lines=500, min_width=20)
        yield Footer()

    def on_mount(self) -> None:
        titles = {
            "video": "video" if self.graphics == "cells" else f"video ({self.graphics})",
            "map": "map, metres",
            "targets": "targets",
            "vehicle": "vehicle",
        }
        titles |= {"plan": "plan", "log": "events"}
        for wid, title in titles.items():
            self.query_one(f"#{wid}").border_title = title
        self._fold(self.size.width, self.size.height)
        self._events = self.query_one(EventLog)
        q = self.query_one
        self._panes: list[_Shows] = [q(VideoPane), q(MapPane), q(StatusLine)]
        self._text_panes: list[_Shows] = [q(TargetsTable), q(VehiclePane), q(PlanPane)]
        for text in self._notices:
            self.notify(text, severity="warning", timeout=8)
        if self._autostart_s is not None:
            self.set_timer(max(self._autostart_s, 0.05), self._autostart)
        self.set_interval(1.0 / UI_HZ, self.poll)
        loop = asyncio.get_running_loop()
        # SIGINT, SIGTERM, SIGHUP (terminal closed): the vehicle left safe, gone within 5 s.

        def exit_with(code: int) -> None:  # from the signal's thread
            loop.call_soon_threadsafe(lambda: self.exit(return_code=code))

        self.stopper = ConsoleStopper(self.session, exit_with, self._loop_closed)
        if self._autorun:
            self._thread = threading.Thread(target=self.session.run, name="mission-loop")
            self._thread.start()

    def _loop_closed(self, timeout: float) -> bool:
        """Wait up to `timeout` s for the mission loop to end (it closes the link last)."""
        if self._thread is None:
            return False
        self._thread.join(timeout)
        return not self._thread.is_alive()

    def on_unmount(self) -> None:
        if self.stopper is not None:
            self.stopper.restore()
        self.session.stop()
        if self._thread is not None:
            self._thread.join(timeout=15.0)
        else:
            self.session.close()

    def on_resize(self) -> None:
        self._fold(self.size.width, self.size.height)

    def _fold(self, width: int, height: int) -> None:
        self.screen.set_class(width < NARROW, "narrow")
        self.screen.set_class(height < SHORT, "short")
        self.screen.set_class(width >= WIDE, "wide")
        self.screen.set_class(height >= TALL, "tall")
        self.screen.set_class(width >= LARGE[0] and height >= LARGE[1], "large")

    def action_cycle_panes(self) -> None:
        """On a small terminal: targets -> map (narrow) -> events (short) -> targets."""
        small = [p for p in PANES if self._pane_fits(p)]
        if len(small) == 1:
            self.notify("every pane is on the screen already", timeout=2)
            return
        current = PANES[self._pane] if PANES[self._pane] in small else ""
        nxt = small[(small.index(current) + 1) % len(small)]
        for name in PANES[1:]:
            self.screen.set_class(name == nxt, name)
        self._pane = PANES.index(nxt)

    def _pane_fits(self, pane: str) -> bool:
        """Whether `pane` is one w switches to at this size (it only swaps what is folded)."""
        if pane == "pane-map":
            return self.size.width < NARROW
        if pane == "pane-log":
            return self.size.height < SHORT
        return True

    # -- the view --------------------------------------------------------------------------------

    def poll(self) -> None:
        """Pull the session's latest view and log lines; redraw what changed."""
        for line in self.session.drain():
            self._events.add(line)
            if line.severity != "information":
                self.notify(line.text, severity=line.severity)
        now = time.monotonic()
        self.pacer.observe(now, time.thread_time(), self.session.lag_s(), self.session.skipped_s)
        view = self.session.latest()
        if view is None or view.seq == self._shown:
            return
        old = self.view.snapshot if self.view else None
        changed = (  # show at once what the operator just did
            old is None
            or old.mission != view.snapshot.mission
            or len(old.targets) != len(view.snapshot.targets)
        )
        if not (changed or self.pacer.due(now)):
            return
        self.pacer.drawn(now)
        self._shown, self.view = view.seq, view
        for pane in self._panes:
            pane.show(view)
        if changed or now - self._text_shown >= 1.0 / TEXT_HZ:
            self._text_shown = now
            for pane in self._text_panes:
                pane.show(view)

    def _autostart(self) -> None:
        """Start once the targets are on the screen and the vehicle is connected."""
        not_now = self.session.refusal("start")
        waiting = not_now is not None and not_now.reason is Unavailable.BUSY  # connecting, say
        if self.view is None or not self.view.snapshot.targets or waiting:
            self.set_timer(0.25, self._autostart)
        elif self.view.snapshot.mission is MissionState.IDLE:
            self.notify("starting the mission")
            self.action_start()

    def _refused(self, check: str) -> bool:
        not_now = self.session.refusal(check)
        if not_now is not None:
            self.notify(not_now.message, severity="warning")
        return not_now is not None

    # -- operator actions ------------------------------------------------------------------------

    def on_video_pane_marked(self, message: VideoPane.Marked) -> None:
        if self._refused("mark"):
            return
        self.session.act(AddTarget(message.box))
        self.notify(f"target marked at ({message.box.x:.0f}, {message.box.y:.0f})", timeout=2)

    def action_mark(self) -> None:
        if self.view is None:
            self.notify("no picture yet", severity="warning")
            return
        if self._refused("mark"):
            return
        self.query_one(VideoPane).begin_selection()

    def action_delete(self) -> None:
        if self._refused("delete"):
            return
        target = self.query_one(TargetsTable).selected_target()
        if target is not None:
            self.session.act(RemoveTarget(target))

    def action_start(self) -> None:
        if not self._refused("start"):
            self.session.act(StartMission())

    def action_hold(self) -> None:
        if not self._refused("hold"):
            self.session.act(HoldMission())

    def action_resume(self) -> None:
        if not self._refused("resume"):
            self.session.act(ResumeMission())

    def action_home(self) -> None:
        if not self._refused("return"):
            self.session.act(ReturnHome())

    def action_replan(self) -> None:
        if not self._refused("replan"):
            self.session.act(ReplanNow())

    def action_connect(self) -> None:
        if not self._refused("connect"):
            self.session.connect()

    def action_take_off(self) -> None:
        if not self._refused("take_off"):
            self.session.take_off()

    def action_land(self) -> None:
        if not self._refused("land"):
            self.session.land()

    def action_toggle_play(self) -> None:
        if self.view is not None and self.view.playing:
            self.session.pause()
        else:
            self.session.play()

    def action_step(self) -> None:
        if self.view is not None and self.view.playing:
            self.notify("pause first (space) to step frame by frame", severity="warning")
            return
        self.session.step()

    def action_seek(self, delta_s: float) -> None:
        self.session.seek(delta_s)

    def action_speed(self, direction: int) -> None:
        if self._refused("speed"):
            return
        now = self.session.speed
        known = min(range(len(SPEEDS)), key=lambda i: abs(SPEEDS[i] - now))
        if not math.isfinite(now):
            known = len(SPEEDS) - 1
        speed = SPEEDS[min(max(known + direction, 0), len(SPEEDS) - 1)]
        self.session.set_speed(speed)
        self.notify(f"replay speed x{speed:g}", timeout=1.5)

    def action_help(self) -> None:
        if not isinstance(self.screen, HelpScreen):
            self.push_screen(HelpScreen())
