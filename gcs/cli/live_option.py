"""`--foxglove [HOST:]PORT` for `console`, `demo`, `fly` and `replay`: parse, start, close."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from gcs.live_view import LiveView


def add_foxglove_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--foxglove",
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

    view = LiveView.start(args.foxglove)
    print(f"uavgcs: {view.describe()}", file=sys.stderr, flush=True)
    try:
        yield view
    finally:
        view.close()
