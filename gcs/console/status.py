"""What the header says the mission is doing: the engine's state, told as the operator sees it.

The engine's `MissionState` does not cover what the console's vehicle operations do around it
(the engine is IDLE while the drone climbs after `s`), nor how a mission ended: COMPLETE is also
where an early return lands. The header reads the state from here, so it says TAKING OFF while
the drone climbs, LANDING while it comes down, and "ended early: 3 of 7 visited" with why,
never "complete" for a mission that was not.
"""

from __future__ import annotations

from dataclasses import dataclass

from gcs.console.session import SessionView
from pipeline.snapshot import MissionState

STYLE = {
    MissionState.IDLE: "cyan",
    MissionState.ACTIVE: "bold green",
    MissionState.HELD: "bold yellow",
    MissionState.PAUSED: "bold white on red",
    MissionState.RETURNING: "bold magenta",
    MissionState.LANDING: "magenta",
    MissionState.COMPLETE: "bold cyan",
}
EARLY = "bold black on yellow"


@dataclass(frozen=True)
class MissionStatus:
    label: str  # the header's badge, upper case
    style: str
    detail: str = ""  # after the badge: how far it got and why


def mission_status(view: SessionView) -> MissionStatus:
    snap = view.snapshot
    mission, tel = snap.mission, snap.telemetry
    visited, total = len(snap.visited), len(snap.targets)
    early = f"ended early: {visited} of {total} visited"
    why = f" ({view.end_reason})" if view.end_reason else ""
    if view.busy == "take-off":
        return MissionStatus("TAKING OFF", "bold yellow", f"climbing, {tel.altitude:.1f} m")
    if mission is MissionState.LANDING or view.busy == "land" or (view.landing and tel.in_air):
        return MissionStatus("LANDING", STYLE[MissionState.LANDING], f"{tel.altitude:.1f} m")
    if view.landing and mission is not MissionState.COMPLETE and mission is not MissionState.IDLE:
        return MissionStatus("LANDED", EARLY, f"{early} (landed by the operator)")
    if mission is MissionState.COMPLETE:
        if visited < total:
            return MissionStatus("LANDED", EARLY, early + why)
        return MissionStatus("COMPLETE", STYLE[mission], f"all {total} visited, landed")
    if mission is MissionState.IDLE and tel.in_air:  # a take-off without a start (or it failed)
        return MissionStatus("IDLE", STYLE[mission], f"in the air, {tel.altitude:.1f} m: s starts")
    if mission is MissionState.RETURNING and visited < total:
        return MissionStatus("RETURNING", STYLE[mission], f"early: {visited} of {total}{why}")
    return MissionStatus(mission.value.upper(), STYLE.get(mission, ""))
