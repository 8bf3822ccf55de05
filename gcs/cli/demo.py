"""`uavgcs demo`: the console on the built-in scene with the simulated vehicle, in one command.

The targets of the scene are marked from its ground truth and the mission starts by itself after
a few seconds (or at once with s), so a newcomer sees a whole mission: take-off, the tour with
live re-planning, return home and landing. The simulator is started and stopped for the user;
if it cannot start the demo flies the in-process drone and says so.
"""

from __future__ import annotations

import argparse

from gcs.cli.console import add_console_options, config_from, run_app
from gcs.vehicle_spec import check_vehicle_spec

DEMO_SCENARIO = "paper-multi"
DEMO_DURATION_S = 90.0  # long enough for take-off, the whole tour, home and landing

HELP = "watch a whole mission: the console on the built-in scene with the simulated drone"


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "demo",
        help=HELP,
        description="Starts the simulated vehicle, marks the scene's targets and starts the "
        "mission after a short delay. q quits and stops the simulator.",
    )
    p.add_argument("--scenario", default=DEMO_SCENARIO, help="synthetic scenario (%(default)s)")
    p.add_argument("--seed", type=int, default=0, help="scene seed (%(default)s)")
    add_console_options(p, "sim")
    p.add_argument(
        "--start-after",
        type=float,
        default=3.0,
        metavar="S",
        help="start the mission after S seconds (default: %(default)s; s starts it at once)",
    )
    p.add_argument("--no-autostart", action="store_true", help="wait for s to start the mission")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    check_vehicle_spec(args.vehicle)  # before the kernels load: a typo is said at once
    from gcs.kernels import prepare_kernels

    prepare_kernels(tracker=args.observer == "tracker")
    from gcs.console.launch import launch

    started = launch(
        f"synthetic:{args.scenario}:{args.seed}",
        args.vehicle,
        config=config_from(args),
        observer=args.observer,
        time_scale=args.time_scale,
        duration_s=DEMO_DURATION_S,
        fallback=True,
    )
    started.session.mark_truth = True
    autostart = None if args.no_autostart else max(0.0, args.start_after)
    return run_app(args, started, autostart_s=autostart)
