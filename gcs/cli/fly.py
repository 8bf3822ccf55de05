"""`uavgcs fly`: a scripted mission on a synthetic scene against a MAVLink vehicle, headless.

The targets are marked on the first frame from its ground truth, the engine tracks, predicts and
plans as in the console, and the vehicle at `--vehicle` (the simulator, PX4 SITL or a drone) flies
it. Progress and vehicle messages print as they happen; a summary prints at the end and `--json`
saves it. The exit code is 0 only when every target was visited, the vehicle got home and landed.
SIGINT, SIGTERM and SIGHUP stop the run safely: a flying vehicle is sent home (or down, per the
mission's `safe_stop`), the summary says `ended_by: "interrupted"`, and the exit code is 128 + the
signal's number.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Callable
from typing import TYPE_CHECKING

from gcs.cli.options import (
    add_config_option,
    add_foxglove_option,
    add_json_option,
    add_observer_option,
    add_time_scale_option,
    add_vehicle_option,
    live_view,
)
from gcs.cli.synth import add_scene_options, scene_from_args
from gcs.interrupt import Interrupted, stop_on_signals
from gcs.sim.process import SimProcess
from gcs.vehicle_spec import KINEMATIC, SIM, check_vehicle_spec
from pipeline.engine_config import EngineConfig
from pipeline.errors import ConfigError, VehicleError
from replay.output_files import check_outputs, write_text
from replay.scenario import load_scenario

if TYPE_CHECKING:
    from pipeline.engine import MissionEngine, Snapshot
    from pipeline.types import Frame
    from pipeline.vehicle import Vehicle

HELP = "fly a scripted mission on a synthetic scene against a MAVLink vehicle"


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "fly",
        help=HELP,
        description="Run the mission engine headless on a synthetic scene and fly the tour with "
        "the vehicle at --vehicle (PX4 SITL listens on udpin://0.0.0.0:14540).",
    )
    add_scene_options(p)
    p.set_defaults(fps=10.0)
    add_vehicle_option(p, "udpin://0.0.0.0:14540")
    add_time_scale_option(
        p,
        1.0,
        "scene seconds per wall-clock second: a separate simulator's --time-scale, and the "
        "clock of the one --vehicle sim starts (the kinematic drone runs as fast as it can)",
    )
    p.add_argument("--max-time", type=float, default=180.0, help="scene length, s (default 180)")
    add_observer_option(p)
    add_config_option(p)
    p.add_argument("--altitude", type=float, help="flight altitude above home, m")
    p.add_argument("--connect-timeout", type=float, default=10.0, help="seconds to find it")
    p.add_argument(
        "--link-lost",
        type=float,
        default=30.0,
        metavar="S",
        help="end the mission with an error once the link has been lost this long (default 30)",
    )
    add_json_option(p, "the summary")
    p.add_argument("--quiet", action="store_true", help="print only the summary")
    add_foxglove_option(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    check_outputs({"--json": args.json}, [args.config])
    check_vehicle_spec(args.vehicle)
    if not 0.1 <= args.time_scale <= 20.0:
        raise ConfigError(f"--time-scale must be 0.1..20, got {args.time_scale:g}")
    if not 2.0 <= args.link_lost <= 3600.0:
        raise ConfigError(f"--link-lost must be 2..3600 s, got {args.link_lost:g}")
    if args.frames is None:
        if not (args.max_time > 0 and math.isfinite(args.max_time)):
            raise ConfigError(f"--max-time must be a positive number of s, got {args.max_time:g}")
        args.frames = round(args.max_time * (args.fps or load_scenario(args.scenario).fps))
    scene = scene_from_args(args)
    config = EngineConfig.from_toml(args.config) if args.config else EngineConfig()
    if args.altitude is not None:
        config = config.replace(altitude=args.altitude)
    from gcs.kernels import prepare_kernels  # the engine's stack, once the inputs are known good

    prepare_kernels(tracker=args.observer == "tracker")
    from gcs.link.mavsdk_vehicle import MavsdkVehicle
    from pipeline.engine import MissionEngine
    from pipeline.mission import run_mission
    from pipeline.observe import TrackerObserver, TruthObserver
    from pipeline.vehicle import KinematicVehicle
    from replay.mcap_steps import live_steps

    observer = TruthObserver() if args.observer == "truth" else TrackerObserver()
    engine = MissionEngine(config, observer=observer)
    sim = SimProcess(time_scale=args.time_scale) if args.vehicle == SIM else None
    vehicle = _vehicle(args, sim)
    say = (lambda _text: None) if args.quiet else (lambda text: print(text, flush=True))
    progress = _Progress(say, vehicle)
    error: str | None = None
    stop: Interrupted | None = None
    with stop_on_signals():
        try:
            if isinstance(vehicle, MavsdkVehicle):
                vehicle.connect()  # no vehicle at all is a plain error (exit 2), not a mission
            try:
                with live_view(args) as live:
                    steps = live_steps(live)

                    def on_step(frame: Frame, snap: Snapshot) -> None:
                        progress.step(frame, snap)
                        if steps is not None:
                            steps.record(frame, snap)

                    live_vehicle = not isinstance(vehicle, KinematicVehicle)
                    result = run_mission(
                        scene,
                        engine,
                        vehicle,
                        time_scale=args.time_scale if live_vehicle else None,
                        on_step=on_step,
                    )
                summary = result.as_dict()
            except VehicleError as exc:
                error = str(exc)
                say(f"vehicle error: {error}")
                summary = _aborted(engine, vehicle, error)
        except Interrupted as exc:
            stop = exc
            say(f"{exc.name}: stopping")
            summary = _partial(engine, vehicle, "interrupted", None)
            summary["stopped_by"] = exc.name
            summary["safe_stop"] = _safe_stop(vehicle, config.safe_stop)
        finally:
            vehicle.close()
            progress.flush()
            if sim is not None:
                sim.stop()
    summary["scenario"] = scene.spec.name
    summary["vehicle"] = args.vehicle
    summary["vehicle_events"] = progress.vehicle_events
    _print_summary(summary)
    if args.json:
        write_text(args.json, json.dumps(summary, indent=2, default=str) + "\n")
    if stop is not None:
        return stop.exit_code
    ok = summary["completed"] and summary["landed"] and error is None
    return 0 if ok else 1


def _vehicle(args: argparse.Namespace, sim: SimProcess | None) -> Vehicle:
    """The --vehicle: the in-process model, or MAVSDK to the URL (or to the simulator `sim`)."""
    from gcs.link.core import LinkConfig
    from gcs.link.mavsdk_vehicle import MavsdkVehicle
    from pipeline.vehicle import KinematicVehicle

    if args.vehicle == KINEMATIC:
        return KinematicVehicle()
    url = sim.gcs_url if sim is not None else args.vehicle
    return MavsdkVehicle(
        LinkConfig(
            url=url, connect_timeout_s=args.connect_timeout, link_lost_abort_s=args.link_lost
        )
    )


class _Progress:
    """Prints engine events, vehicle messages and a progress line every 5 s of scene time."""

    def __init__(self, say: Callable[[str], None], vehicle: Vehicle) -> None:
        self._say = say
        self._vehicle = vehicle
        self._next = 0.0
        self.vehicle_events: list[str] = []

    def step(self, frame: Frame, snap: Snapshot) -> None:
        self.flush()
        for event in snap.events:
            self._say(f"[{snap.time:6.1f}s] {event.message}")
        if snap.time >= self._next:
            self._next = snap.time + 5.0
            tel = snap.telemetry
            self._say(
                f"[{snap.time:6.1f}s] {snap.mission.value:<9} visited {len(snap.visited)}/"
                f"{len(snap.targets)} at ({tel.position[0]:6.1f}, {tel.position[1]:6.1f}) m "
                f"alt {tel.altitude:4.1f} m {tel.flight_mode} "
                f"{'link ok' if tel.link_ok else 'LINK LOST'}"
            )

    def flush(self) -> None:
        events = getattr(self._vehicle, "events", None)
        for text in events() if events else ():
            self.vehicle_events.append(text)
            self._say(f"  vehicle: {text}")


def _safe_stop(vehicle: Vehicle, how: str) -> str:
    """Command a flying MAVLink vehicle home (or down); what happened, for the summary."""
    from gcs.link.mavsdk_vehicle import MavsdkVehicle

    if not isinstance(vehicle, MavsdkVehicle):
        return "in-process vehicle: nothing to command"
    return vehicle.safe_stop(how, budget_s=2.5)  # the whole stop is to take under 5 s


def _aborted(engine: MissionEngine, vehicle: Vehicle, error: str) -> dict:
    """The summary of a mission the vehicle broke off; the vehicle is told to land if it can,
    unless it ended the mission itself (a failsafe return or landing is left alone)."""
    from gcs.link.mavsdk_vehicle import MavsdkVehicle

    ended_by = "vehicle error"
    if isinstance(vehicle, MavsdkVehicle) and vehicle.ended_by_vehicle:
        ended_by = "vehicle"
    elif isinstance(vehicle, MavsdkVehicle):
        try:
            vehicle.abort()
        except VehicleError as exc:
            error += f"; landing it failed too: {exc}"
    return _partial(engine, vehicle, ended_by, error)


def _partial(engine: MissionEngine, vehicle: Vehicle, ended_by: str, error: str | None) -> dict:
    """The summary of a mission that did not run to its end."""
    s = engine.summary()
    return {
        "targets_total": s.targets_total,
        "targets_visited": s.targets_visited,
        "mission_time_s": s.mission_time_s,
        "distance_m": getattr(vehicle, "distance_flown", None),
        "replans": s.replans,
        "returned_home": s.returned_home,
        "landed": False,
        "completed": False,
        "ended_by": ended_by,
        "error": error,
        "visits": [{"target_id": i, "time_s": t} for i, t in s.visits],
        "not_visited": {str(k): v for k, v in s.not_visited.items()},
    }


def _print_summary(s: dict) -> None:
    t = s["mission_time_s"]
    lines = [
        f"mission {'COMPLETE' if s['completed'] and s['landed'] else 'NOT COMPLETE'}"
        f" ({s['ended_by']})",
        f"  targets visited  {s['targets_visited']}/{s['targets_total']}",
        f"  mission time     {'-' if t is None else f'{t:.1f} s'}",
        f"  distance flown   {s['distance_m'] or 0.0:.0f} m",
        f"  re-plans         {s['replans']}",
        f"  returned home    {'yes' if s['returned_home'] else 'no'}",
        f"  landed           {'yes' if s['landed'] else 'no'}",
    ]
    lines += [f"  not visited {k}: {why}" for k, why in s["not_visited"].items()]
    if s.get("stopped_by"):
        lines.append(f"  stopped by {s['stopped_by']}: {s['safe_stop']}")
    if s.get("error"):
        lines.append(f"  error: {s['error']}")
    print("\n".join(lines), file=sys.stdout, flush=True)
