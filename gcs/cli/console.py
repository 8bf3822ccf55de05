"""`uavgcs console`: the Textual operator console on a source and a vehicle."""

from __future__ import annotations

import argparse
import contextlib
import logging
import os
import sys
from collections.abc import Iterator
from typing import TYPE_CHECKING, Any

from gcs.cli.options import (
    add_config_option,
    add_foxglove_option,
    add_observer_option,
    add_time_scale_option,
    add_vehicle_option,
    live_view,
)
from gcs.cli.record_sequence import add_georef_options, georef_from_args
from gcs.console.graphics import CHOICES
from gcs.vehicle_spec import check_vehicle_spec
from pipeline.engine_config import EngineConfig
from replay.source_spec import SPEC_HELP

if TYPE_CHECKING:
    from gcs.console.app import ConsoleApp
    from gcs.console.launch import Launch
    from gcs.console.session import MissionSession
    from gcs.live_view import LiveView

HELP = "the operator console: video, map, targets, plan; mark targets and fly the mission"


def add_console_options(p: argparse.ArgumentParser, vehicle_default: str) -> None:
    """Options `console` and `demo` share."""
    add_vehicle_option(p, vehicle_default)
    add_config_option(p)
    add_observer_option(p)
    add_time_scale_option(
        p,
        1.0,
        "video seconds per wall-clock second; with --vehicle sim the simulator's clock too (a "
        "vehicle at a URL runs on the wall clock: its replay runs at 1)",
    )
    add_foxglove_option(p)
    p.add_argument(
        "--graphics",
        choices=CHOICES,
        default="auto",
        help="the video: auto takes the Kitty graphics or Sixel protocol when the terminal has "
        "one, kitty or sixel ask for one, cells always draws half-block cells "
        "(default: %(default)s)",
    )


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "console",
        help=HELP,
        description="A terminal ground station. Drag a box on the video (or press m) to mark a "
        "target, s to start the mission, ? for every key.",
    )
    p.add_argument(
        "--source",
        required=True,
        metavar="SPEC",
        help="synthetic:SCENARIO[:SEED], " + SPEC_HELP,
    )
    p.add_argument("--topic", help="image topic of an .mcap source (default: the only one)")
    add_console_options(p, "kinematic")
    add_georef_options(p)
    p.add_argument("--paused", action="store_true", help="start with the video paused")
    p.add_argument(
        "--mark-truth",
        action="store_true",
        help="mark every ground-truth target of the first frame (synthetic and recorded truth)",
    )
    p.set_defaults(func=run)


def config_from(args: argparse.Namespace) -> EngineConfig:
    return EngineConfig.from_toml(args.config) if args.config else EngineConfig()


def _finished(app: ConsoleApp) -> int:
    """The exit code; what a stop signal did is said once the screen is gone."""
    stopper = app.stopper
    if stopper is not None and stopper.signal_name:
        what = stopper.outcome or "stopping"
        print(f"uavgcs: {stopper.signal_name}: {what}", file=sys.stderr, flush=True)
        sys.stdout.flush()
        # Stopped by a signal, with the link and the simulator closed: end now, not after
        # Python's own teardown (MAVSDK's instances take seconds to destroy at exit).
        os._exit(app.return_code or 1)
    return app.return_code or 0


def console_app(args: argparse.Namespace, started: Launch, **kwargs: Any) -> ConsoleApp:
    """The app on `started`'s session, its video drawn as --graphics asks.

    The terminal is asked what it supports here, before the app owns it."""
    from gcs.console.app import ConsoleApp
    from gcs.console.graphics import choose

    shown = choose(args.graphics)
    notices = [*started.notices, *([shown.notice] if shown.notice else [])]
    return ConsoleApp(started.session, notices=notices, graphics=shown.mode, **kwargs)


def run(args: argparse.Namespace) -> int:
    check_vehicle_spec(args.vehicle)  # before the kernels load: a typo is said at once
    from gcs.kernels import prepare_kernels

    prepare_kernels(tracker=args.observer == "tracker")
    return run_app(args, start(args))


def start(args: argparse.Namespace) -> Launch:
    """The session `console`'s options ask for (source, vehicle, engine), not yet running."""
    from gcs.console.launch import launch

    config = config_from(args)
    started = launch(
        args.source,
        args.vehicle,
        topic=args.topic,
        config=config,
        georef=georef_from_args(args, config.altitude),
        observer=args.observer,
        time_scale=args.time_scale,
        playing=not args.paused,  # paused: the first frame on the screen, waiting
    )
    started.session.mark_truth = args.mark_truth
    return started


class _ToEvents(logging.Handler):
    """The log's lines as lines of the console's event log."""

    def __init__(self, session: MissionSession) -> None:
        super().__init__(logging.DEBUG)
        self.session = session
        self.setFormatter(logging.Formatter("%(name)s %(levelname)s: %(message)s"))

    def emit(self, record: logging.LogRecord) -> None:
        self.session.say("log", self.format(record))


@contextlib.contextmanager
def _log_in_events(debug: bool, session: MissionSession) -> Iterator[None]:
    """--debug while the screen is up: the log (MAVSDK's own lines) in the events pane, as the
    screen owns the terminal then (Textual captures stderr)."""
    if not debug:
        yield
        return
    log = logging.getLogger("uavgcs")
    handler = _ToEvents(session)
    log.addHandler(handler)
    try:
        yield
    finally:
        log.removeHandler(handler)


@contextlib.contextmanager
def live_session(args: argparse.Namespace, started: Launch) -> Iterator[LiveView | None]:
    """With --foxglove, the session's steps stream to a live view while this is open (its URL
    is one of the console's notices); without, nothing."""
    with live_view(args) as live:
        if live is not None:
            from replay.mcap_steps import live_steps

            steps = live_steps(live)
            if steps is not None:
                started.session.on_step = steps.record
            started.notices.append(live.describe())
        yield live


def run_app(args: argparse.Namespace, started: Launch, **kwargs: Any) -> int:
    """Run the console app, with its live view when asked. The exit code: 128 + the signal's
    number when a stop signal ended it."""
    debug = getattr(args, "debug", False)  # the root parser's --debug
    with live_session(args, started), _log_in_events(debug, started.session):
        app = console_app(args, started, **kwargs)
        app.run()
    return _finished(app)
