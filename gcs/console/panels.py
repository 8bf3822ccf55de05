"""The text panes: targets table, vehicle, plan, status line and event log."""

from __future__ import annotations

import math

from rich.table import Table
from rich.text import Text
from textual.widgets import DataTable, RichLog, Static

from gcs.console.session import LogLine, SessionView
from pipeline.engine import MissionState, TargetState

STATE_STYLE = {
    TargetState.TRACKING: "green",
    TargetState.LOST: "bold dark_orange",
    TargetState.LEFT_FRAME: "dark_orange",
    TargetState.STALE: "red",
    TargetState.UNREACHABLE: "bold red",
    TargetState.VISITED: "dim",
}
MISSION_STYLE = {
    MissionState.IDLE: "cyan",
    MissionState.ACTIVE: "bold green",
    MissionState.HELD: "bold yellow",
    MissionState.PAUSED: "bold white on red",
    MissionState.RETURNING: "bold magenta",
    MissionState.LANDING: "magenta",
    MissionState.COMPLETE: "bold cyan",
}
LOG_STYLE = {"information": "", "warning": "yellow", "error": "bold red"}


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
        for key in [k for k in self.rows if k.value not in seen]:
            self.remove_row(key)

    def selected_target(self) -> int | None:
        if not self.row_count:
            return None
        row = self.coordinate_to_cell_key((self.cursor_row, 0)).row_key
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
    DEFAULT_CSS = "PlanPane { border: round $primary; height: auto; }"

    def show(self, view: SessionView) -> None:
        snap = view.snapshot
        plan = snap.plan
        grid = Table.grid(padding=(0, 1))
        grid.add_column(style="dim")
        grid.add_column()
        order = " → ".join(str(i) for i in plan.order) if plan and plan.order else "-"
        grid.add_row("order", order)
        if plan is not None:
            left = plan.mission_time - snap.time
            grid.add_row("home in", f"{_num(left, '.1f', ' s')}   tour {plan.tour_length_m:.0f} m")
            if plan.unreachable:
                grid.add_row("out", ", ".join(map(str, plan.unreachable)))
        replan = snap.last_replan
        last = "-"
        if replan is not None:
            gain = "" if replan.gain_s is None else f", {replan.gain_s:+.2f} s"
            last = f"{replan.reason}{gain}" + ("" if replan.switched else " (kept)")
        grid.add_row("replans", f"{snap.replans}  last: {last}")
        self.update(grid, layout=False)  # fixed size: no relayout of the screen


class StatusLine(Static):
    """Mission state, replay position and speed in one line."""

    DEFAULT_CSS = "StatusLine { height: 1; background: $panel; padding: 0 1; }"

    def show(self, view: SessionView) -> None:
        snap = view.snapshot
        text = Text()
        text.append(f" {snap.mission.value.upper()} ", MISSION_STYLE.get(snap.mission, ""))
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
