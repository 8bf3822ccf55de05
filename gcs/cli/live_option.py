"""`--foxglove [HOST:]PORT` for `console`, `demo`, `fly` and `replay`: parse, start, close."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from gcs.live_view import LiveView


DEFAULT_HOST = "127.0.0.1"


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
