"""The text panes: targets table, vehicle, plan, status line and event log."""

from __future__ import annotations

import math
from typing import Any

from rich.table import Table
from rich.text import Text
from textual.coordinate import Coordinate
from textual.widgets import DataTable, RichLog, Static

from gcs.console.session import LogLine, SessionView
from gcs.console.status import mission_status
from pipeline.engine import MissionState, TargetState
from pipeline.replan_policy import gain_words
from pipeline.snapshot import Replan
from pipeline.stability import order_words

STATE_STYLE = {
    TargetState.TRACKING: "green",
    TargetState.LOST: "bold dark_orange",
    TargetState.LEFT_FRAME: "dark_orange",
    TargetState.STALE: "red",
    TargetState.UNREACHABLE: "bold red",
    TargetState.VISITED: "dim",
}
LOG_STYLE = {"information": "", "warning": "yellow", "error": "bold red"}


def _count(n: int, noun: str) -> str:
    """A count as the operator reads it: "1 new order", "5 new orders"."""
    return f"{n} {noun}" if n == 1 else f"{n} {noun}s"


def _num(value: float | None, fmt: str, unit: str = "") -> str:
    return "-" if value is None or not math.isfinite(value) else f"{value:{fmt}}{unit}"


class TargetsTable(DataTable):
    """One row per marked target; the cursor row is what `delete` removes."""

    DEFAULT_CSS = "TargetsTable { border: round $primary; height: 1fr; overflow-x: hidden; }"
    COLUMNS = ("id", "state", "conf", "m/s", "eta s", "#")
    WIDTHS = (3, 11, 4, 5, 5, 3)  # fixed: columns never jump, rows never render at stale widths

    def on_mount(self) -> None:
        self.cursor_type = "row"
        for name, width in zip(self.COLUMNS, self.WIDTHS, strict=True):
            self.add_column(name, key=name, width=width)

    def show(self, view: SessionView) -> None:
        snap = view.snapshot
        seen = set()
        for t in sorted(snap.targets, key=lambda t: t.target_id):
            key = str(t.target_id)
            seen.add(key)
            eta = t.eta - snap.time if t.eta is not None else None
            state = Text(t.state.value, style=STATE_STYLE.get(t.state, ""))
            cells = (
                str(t.target_id),
                state,
                _num(t.confidence, ".2f"),
                _num(t.speed, ".1f"),
                _num(eta, ".0f"),
                "-" if t.order_index is None else str(t.order_index + 1),
            )
            if key not in self.rows:
                self.add_row(*cells, key=key)
                continue
            for name, value in zip(self.COLUMNS, cells, strict=True):
                if self.get_cell(key, name) != value:  # each update re-renders the whole table
                    self.update_cell(key, name, value)
        for gone in [k for k in self.rows if k.value not in seen]:
            self.remove_row(gone)

    def selected_target(self) -> int | None:
        if not self.row_count:
            return None
        row = self.coordinate_to_cell_key(Coordinate(self.cursor_row, 0)).row_key
        return int(row.value) if row.value is not None else None


class VehiclePane(Static):
    DEFAULT_CSS = "VehiclePane { border: round $primary; height: auto; }"

    def show(self, view: SessionView) -> None:
        tel = view.snapshot.telemetry
        link = view.link if view.busy is None else f"{view.link} ({view.busy}...)"
        if view.link_name != view.link:
            link = f"{link} · {view.link_name}"  # which vehicle: sim, or the URL
        link_style = "bold white on red" if not tel.link_ok or view.link == "LOST" else ""
        grid = Table.grid(padding=(0, 1))
        grid.add_column(style="dim")
        grid.add_column()
        grid.add_row("link", Text(link, style=link_style))
        grid.add_row("mode", f"{tel.flight_mode}  {'ARMED' if tel.armed else 'disarmed'}")
        grid.add_row("alt", f"{tel.altitude:5.1f} m   {tel.ground_speed:4.1f} m/s")
        battery = _num(100 * tel.battery, ".0f", " %")
        grid.add_row("batt", f"{battery}   home {math.hypot(*tel.position):5.0f} m")
        self.update(grid, layout=False)  # fixed size: no relayout of the screen


class PlanPane(Static):
    """The tour in target ids, time home, and what re-planning did, in words.

    While the mission is idle or held the engine keeps re-planning on predictions that wobble,
    and its order can flip every second; the pane shows a new order only once it has held for
    `STEADY_S` (or the targets changed), so what the operator reads stays put. In flight it
    shows the engine's order as it is.
    """

    DEFAULT_CSS = "PlanPane { border: round $primary; height: auto; }"
    STEADY_S = 2.0

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self._shown: tuple[int, ...] = ()
        self._next: tuple[tuple[int, ...], float] = ((), 0.0)

    def show(self, view: SessionView) -> None:
        snap = view.snapshot
        plan = snap.plan
        order = self._steady(plan.order if plan else (), snap.mission, snap.time)
        grid = Table.grid(padding=(0, 1))
        grid.add_column(style="dim")
        grid.add_column()
        grid.add_row("order", order_words(order) if order else "-")
        if plan is not None:
            left = plan.home_time - snap.time
            grid.add_row("home in", f"{_num(left, '.1f', ' s')}   tour {plan.tour_length_m:.0f} m")
            if plan.unreachable:
                grid.add_row("out", ", ".join(map(str, plan.unreachable)))
        moves = snap.stability  # the engine's count of order changes and flip-flops (back)
        grid.add_row(
            "changes",
            f"{_count(moves.changes, 'new order')}, {moves.flip_flops} back and forth, "
            f"in {_count(snap.replans, 're-plan')}",
        )
        grid.add_row("last", replan_words(snap.last_replan))
        self.update(grid, layout=False)  # fixed size: no relayout of the screen

    def _steady(self, order: tuple[int, ...], mission: MissionState, now: float) -> tuple[int, ...]:
        if mission not in (MissionState.IDLE, MissionState.HELD) or set(order) != set(self._shown):
            self._shown, self._next = order, (order, now)
        elif order != self._shown:
            if order != self._next[0]:
                self._next = (order, now)
            elif now - self._next[1] >= self.STEADY_S:
                self._shown = order
        return self._shown


def replan_words(replan: Replan | None) -> str:
    """The last re-plan as a sentence: its gain as the events pane says it (`gain_words`), a kept
    order said why."""
    if replan is None:
        return "-"
    gain = replan.gain_s
    if replan.switched:
        if replan.new_order == replan.old_order:
            return f"same order ({replan.reason})"
        quicker = f": {gain_words(gain, replan.band_s)}" if gain is not None else ""
        return f"new order ({replan.reason}){quicker}"
    first = replan.old_order[0] if replan.old_order else None
    if first is not None and replan.new_order[:1] != (first,) and gain is not None and gain > 0:
        # the policy's commitment: the drone stays on the target it is about to catch
        other = gain_words(gain, replan.band_s)
        return f"stays on target {first} ({replan.decision}); the other order: {other}"
    return f"order kept ({replan.decision})"


class StatusLine(Static):
    """Mission state (`status.mission_status`), replay position and speed in one line."""

    DEFAULT_CSS = "StatusLine { height: 1; background: $panel; padding: 0 1; }"

    def show(self, view: SessionView) -> None:
        snap = view.snapshot
        status = mission_status(view)
        text = Text(no_wrap=True, overflow="ellipsis")
        text.append(f" {status.label} ", status.style)
        if status.detail:
            text.append(f" {status.detail}", "bold")
        play = "▶" if view.playing else "⏸"
        text.append(f"  {play} x{view.speed:g}  ")
        total = f"/{view.duration_s:.1f}" if view.duration_s else ""
        text.append(f"video {view.video_s:.1f}{total} s  t {snap.time:.1f} s  ")
        text.append(f"visited {len(snap.visited)}/{len(snap.targets)}  ", "bold")
        text.append(view.source, "dim")
        if view.ended:
            text.append("  (video ended)", "yellow")
        self.update(text, layout=False)


class EventLog(RichLog):
    DEFAULT_CSS = "EventLog { border: round $primary; height: 1fr; }"

    def add(self, line: LogLine) -> None:
        text = Text(f"{line.time:7.1f} ", style="dim")
        text.append(line.text, style=LOG_STYLE.get(line.severity, ""))
        self.write(text)
