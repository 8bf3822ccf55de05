"""The console's vehicle operations: connect, take off and land, one at a time, off the loop.

A live link's calls block for seconds (a take-off waits for the altitude), so they run on a side
thread while the mission loop goes on; the in-process drone's run at once. While one is in
flight, or before a live vehicle was ever connected, the engine's commands do not reach the
vehicle (`send`); after the operator's land the engine's commands wait until it is lifted. The
mission loop calls `poll` between steps and takes the actions a finished take-off released.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Literal

from gcs.console.vehicles import VehicleLink
from pipeline.actions import Action
from pipeline.errors import GcsError
from pipeline.snapshot import MissionState, Snapshot
from pipeline.types import Command, CommandKind

# How loud a log line is: Textual's toast severities (a warning or an error is also a toast).
Severity = Literal["information", "warning", "error"]
Say = Callable[[str, str, Severity], None]  # (kind, text, severity) into the session's log


class VehicleOps:
    """One vehicle operation at a time over `link`, and what of the engine reaches it."""

    def __init__(self, link: VehicleLink, say: Say) -> None:
        self.link = link
        self._say = say
        self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="vehicle-op")
        self._busy: tuple[str, Future[None]] | None = None
        self.connected_once = not link.live  # the in-process drone needs no connection
        self._landing = False  # the operator's land is in force
        self._after_takeoff: list[Action] = []
        self._released: list[Action] = []

    @property
    def busy(self) -> str | None:
        """The operation in flight ("connect", "take-off", "land"), if any."""
        return self._busy[0] if self._busy else None

    # -- the operations ---------------------------------------------------------------------------

    def connect(self) -> None:
        self._start("connect", self.link.connect)

    def take_off(self, altitude: float, then: Sequence[Action] = ()) -> None:
        """Arm and climb to `altitude`; `then` are released to the engine once airborne."""
        self._after_takeoff += then

        def take_off() -> None:
            self._landing = False
            self.link.take_off(altitude)

        self._start("take-off", take_off)

    def land(self) -> None:
        """Land where the drone is; the engine's commands wait until `lift_landing`."""
        self._landing = True
        self._start("land", self.link.land)

    @property
    def landing(self) -> bool:
        """The operator's land is in force: the engine's commands wait until it is lifted."""
        return self._landing

    def lift_landing(self) -> None:
        """The operator gave the mission back (removed a target, sent it home)."""
        self._landing = False

    def hold(self) -> None:
        self.link.vehicle.command(Command(CommandKind.HOLD))

    # -- the loop's side --------------------------------------------------------------------------

    def poll(self) -> bool:
        """Finish the operation in flight if it is done; True if one finished."""
        if self._busy is None or not self._busy[1].done():
            return False
        name, fut = self._busy
        self._busy = None
        exc = fut.exception()
        if exc is not None:
            self._failed(name, exc)
        else:
            self._done(name)
        return True

    def released(self) -> list[Action]:
        """The engine actions a finished take-off let go (the operator's start), once."""
        out, self._released = self._released, []
        return out

    def send(self, command: Command, snap: Snapshot) -> None:
        """Send the engine's command on, unless the vehicle is not the engine's to fly now."""
        if self._busy is not None or not self.connected_once:
            return  # the vehicle is taking off or connecting: it is not ours to command yet
        if self._landing:
            if self.link.live:
                return  # the autopilot lands on its own and ignores the engine meanwhile
            command = Command(CommandKind.LAND)
        elif snap.mission is MissionState.COMPLETE:
            return  # landed: the last command (land) stands
        try:
            self.link.vehicle.command(command)
        except GcsError as exc:
            self._say("vehicle", f"command refused: {exc}", "warning")

    def close(self) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)
        self.link.close()

    # -- internals ------------------------------------------------------------------------------

    def _start(self, name: str, fn: Callable[[], None]) -> None:
        if self._busy is not None:
            self._say("vehicle", f"wait: {self._busy[0]} in progress", "warning")
            return
        if not self.link.live:
            try:
                fn()
            except GcsError as exc:
                self._failed(name, exc)
            else:
                self._done(name)
            return
        self._busy = (name, self._pool.submit(fn))
        self._say("vehicle", f"{name}...", "information")

    def _failed(self, name: str, exc: BaseException) -> None:
        self._say("vehicle", f"{name} failed: {exc}", "error")
        self._after_takeoff = []
        if name == "land":
            self._landing = False

    def _done(self, name: str) -> None:
        if name == "connect":
            self.connected_once = True
            self._say("vehicle", f"connected to {self.link.name}", "information")
        elif name == "take-off":
            self._released += self._after_takeoff
            self._after_takeoff = []
            self._say("vehicle", "airborne", "information")
        elif name == "land":
            self._say("vehicle", "landing where it is", "information")
