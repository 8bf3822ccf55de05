"""The `uavgcs` command: one parser, a subcommand per module in `SUBCOMMANDS`.

Each subcommand module has `HELP` (its one line in `uavgcs --help`) and `register(subparsers)`,
which adds its parser and sets `func` to a handler taking the parsed arguments and returning an
exit code. Handlers only translate options into calls of the library; no mission logic lives here.
The modules import only the standard library and light project modules at the top; the numba
kernels, OpenCV, MAVSDK, matplotlib and filterpy are imported inside the handlers, so `--help`,
a mistyped option and a one-line error come back at once (`time uavgcs --help`).
"""

from __future__ import annotations

import argparse
import gc
import importlib
import logging
import sys
from collections.abc import Sequence

from gcs import __version__
from pipeline.errors import GcsError

SUBCOMMANDS = (
    "gcs.cli.synth",
    "gcs.cli.bench",
    "gcs.cli.info",
    "gcs.cli.record_sequence",
    "gcs.cli.replay",
    "gcs.cli.replay_batch",
    "gcs.cli.sim_vehicle",
    "gcs.cli.fly",
    "gcs.cli.experiment",
    "gcs.cli.console",
    "gcs.cli.demo",
)


def build_parser(argv: Sequence[str] | None = None) -> argparse.ArgumentParser:
    """The parser; when `argv` names a subcommand, only that one is registered.

    Without one (`--help`, an unknown command) every subcommand is listed by its `HELP` line
    alone: registering `bench` would import every benchmark.
    """
    parser = argparse.ArgumentParser(
        prog="uavgcs",
        description="Ground station for multi-target tracking, prediction and tour planning.",
    )
    parser.add_argument("--version", action="version", version=f"uavgcs {__version__}")
    parser.add_argument(
        "--debug",
        action="store_true",
        help="show the log (MAVSDK's own lines among it; the console shows them in its events) "
        "and full tracebacks for unexpected errors",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", title="commands")
    wanted = _named_module(argv)
    if wanted:
        importlib.import_module(wanted).register(sub)
        return parser
    for name in SUBCOMMANDS:
        command = name.rsplit(".", 1)[1].replace("_", "-")
        sub.add_parser(command, help=importlib.import_module(name).HELP)
    return parser


def _named_module(argv: Sequence[str] | None) -> str | None:
    args = list(sys.argv[1:] if argv is None else argv)
    first = next((a for a in args if not a.startswith("-")), None)
    if first is None or "-h" in args[: args.index(first)] or "--help" in args[: args.index(first)]:
        return None
    module = f"gcs.cli.{first.replace('-', '_')}"
    return module if module in SUBCOMMANDS else None


class _Stderr(logging.StreamHandler):
    """A handler on whatever `sys.stderr` is when a line comes (the console swaps it)."""

    def emit(self, record: logging.LogRecord) -> None:
        self.stream = sys.stderr  # under the handler's lock: handle() holds it
        super().emit(record)


def show_debug_log() -> None:
    """--debug: every line of the `uavgcs` log (MAVSDK's own among them) on stderr, plain text:
    "12:07:48 uavgcs.mavsdk INFO: MAVSDK version: v4.1.0". Without it the log is quiet."""
    handler = _Stderr()
    handler.setFormatter(
        logging.Formatter("%(asctime)s %(name)s %(levelname)s: %(message)s", "%H:%M:%S")
    )
    log = logging.getLogger("uavgcs")
    log.setLevel(logging.DEBUG)
    log.addHandler(handler)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command in `argv` (None: the process's own arguments) and return its exit code."""
    code = _run(argv)
    if argv is None:  # the process's entry: all that is left is exiting, files are closed
        # Python's exit garbage-collects every module's objects: about 2 s with numba, OpenCV
        # and the engine loaded, more than half of a stop signal's 5 s. Frozen objects are left
        # to the OS (nothing of ours is only closed by the collector: files close in with-blocks)
        gc.freeze()
    return code


def _run(argv: Sequence[str] | None) -> int:
    parser = build_parser(argv)
    args = parser.parse_args(argv)
    if args.debug:
        show_debug_log()
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except GcsError as exc:
        print(f"uavgcs {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:  # Ctrl-C, or a stop signal (gcs.interrupt) not handled
        print(f"uavgcs {args.command}: interrupted", file=sys.stderr)
        return int(getattr(exc, "exit_code", 130))
    except Exception as exc:  # a bug: one clear line unless --debug asks for the traceback
        if args.debug:
            raise
        print(
            f"uavgcs {args.command}: internal error: {type(exc).__name__}: {exc} "
            "(run with --debug for the traceback)",
            file=sys.stderr,
        )
        return 1
