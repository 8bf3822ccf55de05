"""Options that mean the same on every subcommand, spelt once: one option per idea.

`--vehicle {kinematic,sim,URL}` is what flies, `--observer {tracker,truth}` what follows the
targets, `--time-scale X` how many seconds of mission time pass per wall-clock second,
`--foxglove [HOST:]PORT` where the live Foxglove view listens (`console`, `demo`, `fly`, `replay`),
`--json FILE` where a command's figures or summary go, `--config TOML` its mission settings.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING

from gcs.sim.faults import parse_outage
from gcs.vehicle_spec import VEHICLE_HELP
from pipeline.errors import ConfigError

if TYPE_CHECKING:
    from gcs.live_view import LiveView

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


def add_json_option(p: argparse.ArgumentParser, what: str = "the figures") -> None:
    """--json FILE: write `what` to FILE as JSON (the same option on every command that has one)."""
    p.add_argument("--json", type=Path, metavar="FILE", help=f"write {what} to FILE as JSON")


def add_config_option(p: argparse.ArgumentParser, text: str = "") -> None:
    """--config TOML: the mission settings file (its [mission] table); `text` its help, where a
    command says more."""
    p.add_argument(
        "--config",
        type=Path,
        metavar="TOML",
        help=text or "mission settings (a TOML file's [mission] table)",
    )


def add_time_scale_option(p: argparse.ArgumentParser, default: float | None, what: str) -> None:
    """--time-scale X: `what` X seconds per wall-clock second."""
    p.add_argument("--time-scale", type=float, default=default, metavar="X", help=what)


def check_time_scale(x: float | None) -> None:
    """A ConfigError unless `x` (None: as fast as possible) is a positive finite number."""
    if x is not None and not (math.isfinite(x) and x > 0):
        raise ConfigError(f"--time-scale must be a positive number, got {x:g}")


DEFAULT_HOST = "127.0.0.1"


def outage_window(text: str) -> tuple[float, float]:
    """argparse type for `--outage T1:T2` and `--outage-every P:D`.

    argparse turns a ValueError (ConfigError is one) into "invalid parse_outage value"; an
    ArgumentTypeError keeps the message that says which form is expected.
    """
    try:
        return parse_outage(text)
    except ConfigError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def parse_address(text: str) -> tuple[str, int]:
    """`PORT` or `HOST:PORT` (`[::1]:PORT` for IPv6) -> (host, port); port 0 picks a free one."""
    host, sep, port = text.rpartition(":")
    if not sep:
        host, port = DEFAULT_HOST, text
    host = host.strip("[]") or DEFAULT_HOST
    try:
        number = int(port)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected [HOST:]PORT, e.g. 8765") from None
    if not 0 <= number <= 65535:
        raise argparse.ArgumentTypeError(f"{text!r}: the port must be 0..65535")
    return host, number


def add_foxglove_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--foxglove",
        type=parse_address,
        metavar="[HOST:]PORT",
        help="stream the mission live to Foxglove over WebSocket on PORT (127.0.0.1 unless a "
        "HOST is given; open the URL it prints in the Foxglove app)",
    )


@contextmanager
def live_view(args: argparse.Namespace) -> Iterator[LiveView | None]:
    """The live view `--foxglove` asks for (its URL said on stderr), closed on exit; or None."""
    if not getattr(args, "foxglove", None):
        yield None
        return
    from gcs.live_view import LiveView

    view = LiveView(*args.foxglove)
    print(f"uavgcs: {view.describe()}", file=sys.stderr, flush=True)
    try:
        yield view
    finally:
        view.close()
