"""`uavgcs bench KIND`: measured speed and quality, side by side with peer tools."""

from __future__ import annotations

import argparse
import contextlib
import functools
import importlib
from collections.abc import Callable, Iterator

from replay.output_files import check_outputs

BENCHES = (
    "gcs.bench.synth",
    "gcs.bench.prediction",
    "gcs.bench.planning",
    "gcs.bench.tracking",
    "gcs.bench.replay",
    "gcs.bench.vehicle",
    "gcs.bench.soak",
    "gcs.bench.pipeline",
    "gcs.console.bench",
)

HELP = "run a benchmark and print a table (--json to save it)"


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("bench", help=HELP)
    kinds = parser.add_subparsers(dest="bench", metavar="KIND", title="benchmarks", required=True)
    for name in BENCHES:
        importlib.import_module(name).register(kinds)
    for parser in kinds.choices.values():
        parser.set_defaults(func=_json_checked_first(parser.get_default("func")))


def _json_checked_first(run: Callable[[argparse.Namespace], int]) -> Callable:
    """A benchmark that finds its `--json` unwritable before measuring, not after."""

    @functools.wraps(run)
    def checked(args: argparse.Namespace) -> int:
        check_outputs({"--json": getattr(args, "json", None)})
        with _working(f"bench {args.bench}: measuring"):
            return run(args)

    return checked


@contextlib.contextmanager
def _working(what: str) -> Iterator[None]:
    """A spinner with the time taken on a terminal's stderr while a benchmark runs (minutes,
    with nothing printed until its table); lines the benchmark prints show above it. Off a
    terminal, nothing."""
    from rich.console import Console

    console = Console(stderr=True)
    if not console.is_terminal:
        yield
        return
    from rich.progress import Progress, SpinnerColumn, TextColumn, TimeElapsedColumn

    columns = (SpinnerColumn(), TextColumn(what), TimeElapsedColumn())
    with Progress(*columns, console=console, transient=True) as bar:
        bar.add_task(what, total=None)
        yield
