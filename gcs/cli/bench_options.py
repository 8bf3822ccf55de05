"""Every benchmark's options, without its measuring stack.

`uavgcs bench --help`, `uavgcs bench KIND --help` and a mistyped option need only these; the
benchmark's module (OpenCV, numba, filterpy, MAVSDK ...) is imported when it runs
(`gcs.cli.bench`). Each function adds one KIND's parser and returns it.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from gcs.bench import reference
from gcs.cli.options import add_json_option, outage_window
from gcs.cli.synth import add_scene_options

# bench prediction's Kalman filter in pixels and frames (gcs.bench.prediction.PIXEL_CONFIG)
PIXEL_ACCEL_STD, PIXEL_MEAS_STD = 0.4, 1.0


def _synth(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    parser = sub.add_parser("synth", help="frames per second of the synthetic scene generator")
    add_scene_options(parser)
    parser.set_defaults(targets=10, frames=600)
    add_json_option(parser)
    return parser


def _prediction(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    parser = sub.add_parser(
        "prediction", help="Kalman prediction error vs last-seen and two-point baselines (MOT gt)"
    )
    parser.add_argument(
        "--mot", nargs="+", type=Path, metavar="FILE",
        help=f"MOT ground truth files (default: the .txt files in {reference.MOT})",
    )  # fmt: skip
    parser.add_argument("--accel-std", type=float, default=PIXEL_ACCEL_STD,
                        help="Kalman white-noise acceleration, px/frame^2")  # fmt: skip
    parser.add_argument("--meas-std", type=float, default=PIXEL_MEAS_STD,
                        help="Kalman measurement noise, px")  # fmt: skip
    add_json_option(parser)
    return parser


def _planning(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    parser = sub.add_parser(
        "planning", help="TSPLIB gaps, moving-target mission times and re-planning speed"
    )
    parser.add_argument(
        "--tsplib",
        type=Path,
        default=reference.TSPLIB,
        help=f"folder of .tsp files and optima.csv (default {reference.TSPLIB})",
    )
    parser.add_argument("--seeds", type=int, default=1, help="seeds per instance (default 1)")
    parser.add_argument(
        "--time-limit", type=float, default=2.0, help="seconds per instance and solver (default 2)"
    )
    parser.add_argument(
        "--variants",
        default="all",
        help="comma list of solvers to run, or 'all' (see the table's names)",
    )
    parser.add_argument(
        "--scenes", type=int, default=5, help="random moving-target scenes per size (default 5)"
    )
    parser.add_argument(
        "--sizes", default="5,10,12,20,30", help="moving-target scene sizes (default 5,10,12,20,30)"
    )
    parser.add_argument("--skip-tsplib", action="store_true", help="only the moving-target part")
    add_json_option(parser)
    return parser


def _tracking(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    parser = sub.add_parser(
        "tracking",
        help="tracker precision, success AUC, loss figures and speed vs OpenCV KCF and CSRT",
    )
    parser.add_argument(
        "--data",
        "--sequences",
        type=Path,
        action="append",
        dest="data",
        help="folder of OTB/UAV123 sequences, or one sequence (repeatable; default "
        + ", ".join(str(p) for p in reference.SEQUENCES)
        + ", those present)",
    )
    parser.add_argument(
        "--half-res", action="store_true", help="frames and boxes at half size (a 640x360 downlink)"
    )
    parser.add_argument(
        "--scenario",
        action="append",
        dest="scenarios",
        help="synthetic scenario to score per target (repeatable; default paper-single, crossing;"
        " 'none' for none)",
    )
    parser.add_argument("--frames", type=int, default=300, help="frames per synthetic scenario")
    parser.add_argument("--targets", type=int, default=10, help="targets of the multi-target row")
    parser.add_argument(
        "--multi-frames", type=int, default=150, help="frames of that row (0: no such row)"
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--peer-cache",
        type=Path,
        help="keep the peers' runs in this folder and reuse them (for tuning; report runs "
        "without it)",
    )
    add_tracker_workers_option(parser, 1)
    add_json_option(parser)
    return parser


def add_tracker_workers_option(parser: argparse.ArgumentParser, default: int) -> None:
    chosen = " (0: as replay chooses, 2 on 3+ cores)" if default == 0 else ""
    parser.add_argument(
        "--workers",
        type=int,
        default=default,
        help="threads of the project's tracker (KCFParams.workers; the same boxes with any "
        f"number, 2 pays only where a core is free){chosen}",
    )


def _replay(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    parser = sub.add_parser(
        "replay", help="replay speed (x real time) and peak memory when streamed"
    )
    parser.add_argument("--scenario", default="paper-multi", help="scenario of the recording")
    parser.add_argument("--targets", type=int, default=5, help="targets (default 5)")
    parser.add_argument("--frames", type=int, default=300, help="frames replayed (default 300)")
    parser.add_argument("--seed", type=int, default=0, help="scene seed")
    parser.add_argument(
        "--big-mb", type=int, default=2048, help="size of the streamed recording, MB (0: skip)"
    )
    add_json_option(parser)
    parser.add_argument(
        "--video",
        action="store_true",
        help="H.264 1280x720: decode speed (ours, OpenCV, MCAP video), replay, live latency",
    )
    parser.add_argument(
        "--live-frames", type=int, default=300, help="frames of the live latency run (0: skip)"
    )
    parser.add_argument("--live-port", type=int, default=5610, help="loopback UDP port to use")
    parser.add_argument(
        "--rounds",
        type=int,
        default=3,
        help="--video: runs of each decode and replay figure, alternated; the median is shown",
    )
    add_tracker_workers_option(parser, 0)
    return parser


def _vehicle(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = sub.add_parser("vehicle", help="MAVLink command-to-telemetry latency and setpoint rate")
    p.add_argument("--trials", type=int, default=40, help="latency samples (default 40)")
    p.add_argument("--speed", type=float, default=1.5, help="velocity step size, m/s")
    p.add_argument("--threshold", type=float, default=0.05, help="m/s of response that counts")
    p.add_argument("--track-seconds", type=float, default=8.0, help="length of the rate test")
    p.add_argument("--targets", type=int, default=20, help="targets tracked during the rate test")
    p.add_argument(
        "--vehicle",
        default="sim",
        metavar="sim|URL",
        help="sim: start the simulated vehicle on a free loopback port; or measure this MAVSDK "
        "URL, e.g. udpin://0.0.0.0:14540 for PX4 SITL (default: %(default)s)",
    )
    add_json_option(p)
    return p


def _soak(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = sub.add_parser("soak", help="missions back to back against the simulator under faults")
    p.add_argument("--minutes", type=float, default=5.0, help="how long to run (default 5)")
    # the simulator's own fault options (sim-vehicle), same names, same forms
    p.add_argument(
        "--packet-loss", type=float, default=10.0, metavar="PCT", help="drop PCT%% of datagrams"
    )
    p.add_argument(
        "--outage-every",
        type=outage_window,
        default=(60.0, 4.0),
        metavar="P:D",
        help="link silent for the last D s of every P s (default 60:4)",
    )
    p.add_argument(
        "--time-scale", type=float, default=2.0, help="simulator clock x real time (default 2)"
    )
    p.add_argument("--scenario", default="paper-multi", help="synthetic scene (%(default)s)")
    p.add_argument("--targets", type=int, default=4, help="targets per mission (default 4)")
    p.add_argument("--seed", type=int, default=0, help="first scene seed; mission k uses seed+k")
    add_json_option(p, "the figures (and every mission)")
    return p


def _pipeline(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    parser = sub.add_parser("pipeline", help="frames/s of the whole headless engine loop")
    add_scene_options(parser)
    parser.set_defaults(frames=600)
    add_json_option(parser)
    return parser


def _console(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = sub.add_parser("console", help="screen updates per second of the operator console")
    p.add_argument("--size", default="120x40", help="terminal COLSxROWS (%(default)s)")
    p.add_argument("--targets", type=int, default=10, help="targets marked (%(default)s)")
    p.add_argument("--seconds", type=float, default=8.0, help="wall-clock seconds measured")
    add_json_option(p)
    return p


# KIND -> (the module whose run(args) measures it, the function adding its options)
BENCHES = {
    "synth": ("gcs.bench.synth", _synth),
    "prediction": ("gcs.bench.prediction", _prediction),
    "planning": ("gcs.bench.planning", _planning),
    "tracking": ("gcs.bench.tracking", _tracking),
    "replay": ("gcs.bench.replay", _replay),
    "vehicle": ("gcs.bench.vehicle", _vehicle),
    "soak": ("gcs.bench.soak", _soak),
    "pipeline": ("gcs.bench.pipeline", _pipeline),
    "console": ("gcs.console.bench", _console),
}
