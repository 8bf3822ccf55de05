"""Options that mean the same on every subcommand, spelt once: one option per idea.

`--vehicle {kinematic,sim,URL}` is what flies, `--observer {tracker,truth}` what follows the
targets, `--time-scale X` how many seconds of mission time pass per wall-clock second.
"""

from __future__ import annotations

import argparse
import math

from gcs.vehicle_spec import VEHICLE_HELP
from pipeline.errors import ConfigError

OBSERVERS = ("tracker", "truth")


def add_vehicle_option(p: argparse.ArgumentParser, default: str) -> None:
    p.add_argument(
        "--vehicle",
        default=default,
        metavar="kinematic|sim|URL",
        help=VEHICLE_HELP + " (default: %(default)s)",
    )


def add_observer_option(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--observer",
        choices=OBSERVERS,
        default="tracker",
        help="follow the targets with the KCF tracker, or with the source's ground truth "
        "(to separate tracking error from planning error; default: %(default)s)",
    )


def add_time_scale_option(p: argparse.ArgumentParser, default: float | None, what: str) -> None:
    """--time-scale X: `what` X seconds per wall-clock second."""
    p.add_argument("--time-scale", type=float, default=default, metavar="X", help=what)


def check_time_scale(x: float | None) -> None:
    """A ConfigError unless `x` (None: as fast as possible) is a positive finite number."""
    if x is not None and not (math.isfinite(x) and x > 0):
        raise ConfigError(f"--time-scale must be a positive number, got {x:g}")
