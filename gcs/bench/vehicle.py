"""`uavgcs bench vehicle`: command-to-telemetry latency and setpoint rate over loopback MAVLink.

Latency: the vehicle flies east at +v, the link is told -v, and the clock runs from `command()`
until the first telemetry sample whose velocity has moved towards the new command by more than
`--threshold` m/s. That is the whole chain: the link's wake-up, MAVSDK's offboard setpoint, UDP,
the simulator's receive and physics step, its next position publication, UDP back, MAVSDK's
decoding and the link's telemetry update. Setpoint rate: the link keeps streaming while the main
thread runs the project's KCF tracker on 20 targets (swarm-20), the load of a real mission; the
rate is counted where it is sent and, from the simulator's status lines, where it arrives.
"""

from __future__ import annotations

import argparse
import re
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from gcs.bench.report import print_table, write_json
from gcs.link.core import LinkConfig
from gcs.link.mavsdk_vehicle import MavsdkVehicle
from gcs.sim.process import sim_process
from gcs.vehicle_spec import KINEMATIC, SIM, check_vehicle_spec
from pipeline.errors import ConfigError, VehicleError
from pipeline.tracking import MultiTargetTracker
from pipeline.types import Command, CommandKind, Telemetry
from replay.scenario import load_scenario
from replay.synthetic import SyntheticScene


def run(args: argparse.Namespace) -> int:
    if args.trials < 5 or args.targets < 1:
        raise ConfigError("need at least 5 trials and 1 target")
    check_vehicle_spec(args.vehicle)
    if args.vehicle == KINEMATIC:
        raise ConfigError("bench vehicle measures a MAVLink link: --vehicle sim or a URL")
    if args.vehicle != SIM:
        return _measure(args, args.vehicle, None)
    with tempfile.TemporaryDirectory() as tmp, sim_process(Path(tmp) / "sim.log") as sim:
        return _measure(args, sim.gcs_url, sim.log)


def _measure(args: argparse.Namespace, url: str, sim_log: Path | None) -> int:
    with MavsdkVehicle(LinkConfig(url=url)) as v:
        v.start(10.0)
        latencies = _latencies(v, args.trials, args.speed, args.threshold)
        v.command(Command(CommandKind.HOLD))
        log_from = len(sim_log.read_text()) if sim_log else 0
        t_track = time.monotonic()
        frames = _track(args.targets, args.track_seconds)
        window = time.monotonic() - t_track
        gaps = v.setpoint_intervals(since=t_track)
        # the simulator's status lines printed during the tracking window
        received = _received_rates(sim_log.read_text()[log_from:]) if sim_log else []
        v.command(Command(CommandKind.LAND))
    lat_ms = np.array(latencies) * 1000.0
    sent_hz = 1.0 / statistics.mean(gaps) if gaps else float("nan")
    figures = {
        "url": url,
        "trials": len(latencies),
        "latency_median_ms": float(np.median(lat_ms)),
        "latency_p99_ms": float(np.percentile(lat_ms, 99)),
        "latency_max_ms": float(lat_ms.max()),
        "targets_tracked": args.targets,
        "tracker_frames_per_s": frames / window,
        "setpoint_rate_sent_hz": sent_hz,
        "setpoint_gap_median_ms": float(np.median(gaps) * 1000) if gaps else None,
        "setpoint_gap_p99_ms": float(np.percentile(gaps, 99) * 1000) if gaps else None,
        "setpoint_gap_max_ms": float(max(gaps) * 1000) if gaps else None,
        "setpoint_rate_received_hz": statistics.median(received) if received else None,
    }
    print_table(
        "Vehicle link over loopback MAVLink (MAVSDK client <-> simulator process)",
        ["measure", "median", "p99", "max", "unit"],
        [
            ["command -> telemetry latency", figures["latency_median_ms"],
             figures["latency_p99_ms"], figures["latency_max_ms"], "ms"],
            [f"setpoint gap, tracking {args.targets} targets", figures["setpoint_gap_median_ms"],
             figures["setpoint_gap_p99_ms"], figures["setpoint_gap_max_ms"], "ms"],
            ["setpoint rate sent (link)", sent_hz, None, None, "Hz"],
            ["setpoint rate received (simulator, 1 s bins)",
             figures["setpoint_rate_received_hz"], None, None, "Hz"],
            ["tracker frames per second", figures["tracker_frames_per_s"], None, None, "fps"],
        ],
        explain={
            "measure": "latency: a velocity step sent until the first telemetry sample that "
            "moves; gap: time between setpoints the link streamed; rates: setpoints a second",
            "median / p99 / max": "over every sample (- : one figure only)",
            "unit": "of the three figures on the row",
        },
    )  # fmt: skip
    write_json(args.json, figures)
    return 0


def _latencies(v: MavsdkVehicle, trials: int, speed: float, threshold: float) -> list[float]:
    """Alternate east/west velocity steps; time each from command to first responding sample."""
    out: list[float] = []
    sign = 1.0
    v.command(Command(CommandKind.VELOCITY, velocity=(-speed, 0.0)))
    v.wait_for(lambda t: t.velocity[0] < -0.9 * speed, 10.0)
    for _ in range(trials):
        before = v.telemetry().velocity[0]
        t0 = time.monotonic()
        v.command(Command(CommandKind.VELOCITY, velocity=(sign * speed, 0.0)))
        moved = v.wait_for(_faster(before, sign, threshold), 5.0)
        if moved is not None:
            out.append(time.monotonic() - t0)
        v.wait_for(_faster(0.0, sign, 0.9 * speed), 5.0)
        sign = -sign
    if len(out) < trials // 2:
        raise VehicleError(f"the vehicle answered only {len(out)} of {trials} velocity steps")
    return out


def _faster(before: float, sign: float, by: float) -> Callable[[Telemetry], bool]:
    """Telemetry whose east velocity has moved more than `by` m/s from `before` towards `sign`."""
    return lambda t: sign * (t.velocity[0] - before) > by


def _track(targets: int, seconds: float) -> int:
    """Run the KCF tracker on `targets` moving targets for `seconds`; frames processed."""
    if targets > 20:
        raise ConfigError(f"swarm-20 has 20 targets, asked to track {targets}")
    scene = SyntheticScene(load_scenario("swarm-20"), seed=0)
    first = scene.frame(0)
    tracker = MultiTargetTracker()
    for truth in (first.truth or ())[:targets]:
        tracker.add(first.image, truth.box)
    tracker.update(scene.frame(1).image)  # compiles the JIT kernels outside the window
    deadline, i = time.monotonic() + seconds, 2
    while time.monotonic() < deadline:
        tracker.update(scene.frame(i % len(scene)).image)
        i += 1
    return i - 2


def _received_rates(log: str) -> list[float]:
    """The simulator's `sp=..Hz` status readings taken while setpoints were streaming."""
    return [float(m) for m in re.findall(r"sp=\s*([0-9.]+)Hz", log) if float(m) > 1.0]
