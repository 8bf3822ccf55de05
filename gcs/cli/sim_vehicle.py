"""`uavgcs sim-vehicle`: run the simulated MAVLink multicopter until interrupted."""

from __future__ import annotations

import argparse
import errno
import signal
import sys
import threading
from typing import TYPE_CHECKING

from gcs.cli.options import add_time_scale_option, outage_window
from gcs.sim.faults import FaultPlan
from pipeline.errors import ConfigError, VehicleError

if TYPE_CHECKING:
    from gcs.sim.server import SimStatus

HELP = "run a simulated PX4-like multicopter that speaks MAVLink (for fly/console/tests)"


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "sim-vehicle",
        help=HELP,
        description="A MAVLink autopilot built on MAVSDK's server plugins. A ground station on "
        "udpin://0.0.0.0:14540 finds it as it would find PX4 SITL.",
    )
    p.add_argument(
        "--connect",
        default="udpout://127.0.0.1:14540",
        metavar="URL",
        help="MAVSDK connection URL of the simulator (default: %(default)s)",
    )
    add_time_scale_option(p, 1.0, "vehicle seconds per wall-clock second (0.1..20, default 1)")
    p.add_argument("--duration", type=float, default=None, help="exit after this many seconds")
    p.add_argument("--status", action="store_true", help="print a one-line status every second")
    p.add_argument("--no-offboard", action="store_true", help="refuse offboard (goto only)")
    p.add_argument("--rate", type=float, default=25.0, help="telemetry rate in Hz (1..100)")
    f = p.add_argument_group("fault injection (times in wall-clock seconds since the first arming)")
    f.add_argument(
        "--packet-loss", type=float, default=0.0, metavar="PCT", help="drop PCT%% of datagrams"
    )
    f.add_argument("--latency-ms", type=float, default=0.0, help="added one-way latency")
    f.add_argument(
        "--outage",
        type=outage_window,
        default=None,
        metavar="T1:T2",
        help="link silent from T1 to T2",
    )
    f.add_argument(
        "--outage-every",
        type=outage_window,
        default=None,
        metavar="P:D",
        help="link silent for the last D s of every P s",
    )
    f.add_argument(
        "--restart-at", type=float, default=None, metavar="T", help="autopilot reboots at T"
    )
    f.add_argument(
        "--low-battery", action="store_true", help="start near the critical battery level"
    )
    f.add_argument(
        "--battery", type=float, default=100.0, metavar="PCT", help="charge at power-up (1..100)"
    )
    f.add_argument(
        "--swap-battery", action="store_true", help="a full battery after every landing (soaks)"
    )
    f.add_argument("--seed", type=int, default=0, help="seed of the packet-loss dice")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from gcs.sim.autopilot import AutopilotConfig
    from gcs.sim.server import SimConfig, SimVehicle

    if not 1.0 <= args.battery <= 100.0:  # also refuses NaN
        raise ConfigError(f"--battery must be 1..100 per cent, got {args.battery:g}")

    faults = FaultPlan(
        packet_loss=args.packet_loss / 100.0,
        latency_s=args.latency_ms / 1000.0,
        outage=args.outage,
        outage_every=args.outage_every,
        restart_at=args.restart_at,
        low_battery=args.low_battery,
        seed=args.seed,
    )
    config = SimConfig(
        connect=args.connect,
        time_scale=args.time_scale,
        telemetry_hz=args.rate,
        allow_offboard=not args.no_offboard,
        faults=faults,
        autopilot=AutopilotConfig(
            battery_start=args.battery / 100.0, swap_battery=args.swap_battery
        ),
    )
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    from gcs.link.mavsdk_log import route_mavsdk_log

    # MAVSDK's log: warnings and errors once each on stderr, the rest only under --debug
    route_mavsdk_log(lambda line: print(f"sim-vehicle: {line}", file=sys.stderr, flush=True))
    try:
        sim = SimVehicle(config)
    except OSError as exc:
        if exc.errno == errno.EADDRINUSE:
            raise VehicleError(
                f"{config.connect}: the port is in use (another sim-vehicle or autopilot on it?)"
            ) from None
        raise VehicleError(f"{config.connect}: cannot open the link: {exc.strerror}") from None
    scale = f"time scale {config.time_scale:g}"
    print(f"sim-vehicle: autopilot on {config.connect} ({scale})", flush=True)
    try:
        sim.run(stop=stop, duration=args.duration, status=_print_status if args.status else None)
    finally:
        sim.close()
    return 0


def _print_status(status: SimStatus) -> None:
    print(status.line(), file=sys.stdout, flush=True)
