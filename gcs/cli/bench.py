"""`uavgcs bench KIND`: measured speed and quality, side by side with peer tools."""

from __future__ import annotations

import argparse
import contextlib
import functools
import importlib
from collections.abc import Iterator

from gcs.cli.bench_options import BENCHES
from replay.output_files import check_outputs

HELP = "run a benchmark and print a table (--json to save it)"


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("bench", help=HELP)
    kinds = parser.add_subparsers(dest="bench", metavar="KIND", title="benchmarks", required=True)
    for module, add_options in BENCHES.values():
        add_options(kinds).set_defaults(func=functools.partial(_measure, module))


def _measure(module: str, args: argparse.Namespace) -> int:
    """Check `--json` is writable, then import the benchmark's module (its stack) and run it."""
    check_outputs({"--json": getattr(args, "json", None)})
    run = importlib.import_module(module).run
    with _working(f"bench {args.bench}: measuring"):
        return run(args)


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
