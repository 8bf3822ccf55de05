"""One engine step -> the MCAP messages that show it in Foxglove.

Every face that runs the engine (replay, `fly`, the console) records the same way: the source
frame; the track boxes, predicted intercept points and planned tour drawn in the image; the
drone, targets and tour in the local 3D scene and on the map; telemetry; the plan whenever it
changes; the engine's events; and the mission state. Image overlays map ground metres to pixels
through the frame's own georeference, so they stay right under a moving camera.
"""

from __future__ import annotations

import math
import time

import numpy as np

from pipeline.engine import Snapshot, TargetState
from pipeline.geodesy import LocalFrame
from pipeline.types import Frame
from replay.mcap_channels import ChannelSink
from replay.mcap_writer import MissionRecorder

_DRAWN = (TargetState.TRACKING, TargetState.LOST)  # boxes worth drawing: the tracker holds them


class StepRecorder:
    """Records engine steps into a MissionRecorder; remembers what it wrote to skip repeats."""

    def __init__(self, recorder: MissionRecorder) -> None:
        self.recorder = recorder
        self._plan_key: tuple | None = None

    def record(self, frame: Frame, snap: Snapshot) -> None:
        rec, t, geo = self.recorder, frame.timestamp, frame.georef
        if not rec.active:
            return  # a live view nobody watches: build nothing
        rec.write_frame(frame)
        drone = np.array(snap.telemetry.position, dtype=np.float64)
        tour = self._tour(snap, drone)
        boxes = {s.target_id: s.box for s in snap.targets if s.state in _DRAWN}
        live = {s.target_id: s.position for s in snap.targets if s.state != TargetState.VISITED}
        intercepts = [s.intercept_point for s in snap.targets if s.intercept_point is not None]
        rec.write_annotations(
            t,
            boxes=boxes,
            points=[tuple(p) for p in geo.to_pixel(np.array(intercepts))] if intercepts else [],
            polylines=[[tuple(p) for p in geo.to_pixel(tour)]] if len(tour) >= 2 else [],
        )
        rec.write_scene(
            t,
            drone=(float(drone[0]), float(drone[1]), snap.telemetry.altitude),
            targets={
                s.target_id: s.position for s in snap.targets if s.state != TargetState.VISITED
            },
            path=[tuple(p) for p in tour],
        )
        rec.write_telemetry(snap.telemetry)
        around = LocalFrame(geo.home)
        if not math.isfinite(snap.telemetry.lat_deg):  # a simulated drone: place it from home
            lat, lon, _ = around.to_geodetic(*snap.telemetry.position)
            rec.write_location(t, "drone", lat, lon)
        for target_id, position in live.items():
            lat, lon, _ = around.to_geodetic(*position)
            rec.write_location(t, f"target-{target_id}", lat, lon)
        self._write_plan(t, snap)
        for event in snap.events:
            rec.write_json(
                "events",
                event.time,
                {"kind": event.kind, "message": event.message, "frame": event.frame, **event.data},
            )
        rec.write_json(
            "mission",
            t,
            {
                "state": snap.mission.value,
                "visited": list(snap.visited),
                "replans": snap.replans,
                "command": snap.command.kind.value,
                "targets": {str(s.target_id): s.state.value for s in snap.targets},
            },
        )

    @staticmethod
    def _tour(snap: Snapshot, drone: np.ndarray) -> np.ndarray:
        """Drone -> the planned intercept points in order -> home, in ground metres."""
        if snap.plan is None or not snap.plan.order:
            return np.empty((0, 2))
        points = [drone, *(np.asarray(p, dtype=np.float64) for p in snap.plan.intercept_points)]
        return np.vstack([*points, np.zeros(2)])

    def _write_plan(self, t: float, snap: Snapshot) -> None:
        plan = snap.plan
        if plan is None:
            return
        key = (plan.order, snap.replans)  # a new plan, not the same one re-costed
        if key == self._plan_key:
            return
        self._plan_key = key
        self.recorder.write_json(
            "plan",
            t,
            {
                "order": list(plan.order),
                "waypoints": [list(map(float, p)) for p in plan.intercept_points],
                "intercept_times": list(plan.intercept_times),
                "length_m": plan.tour_length_m,
                "mission_time_s": plan.duration,
                "unreachable": list(plan.unreachable),
                "solver": plan.solver,
            },
        )


def live_steps(live: ChannelSink | None) -> StepRecorder | None:
    """A step recorder that streams to a live view only (no file); None without one. Its log
    times are the wall clock from now on, so Foxglove's timeline shows the time of day."""
    if live is None:
        return None
    return StepRecorder(MissionRecorder(None, live=live, start_ns=time.time_ns()))
