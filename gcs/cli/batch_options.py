"""The options every batch command shares (`--workers`, `--scheduler`, `--resume`), and the
summary lines it prints about the units themselves (failures, an interrupted run)."""

from __future__ import annotations

import argparse
import signal
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from gcs.batch.runner import BatchReport, Unit


def add_batch_options(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group(
        "batch", "run the units on a Dask cluster; results are journalled beside --json"
    )
    group.add_argument(
        "--workers",
        type=int,
        metavar="N",
        help="a local Dask cluster of N worker processes (default: one after the other, here)",
    )
    group.add_argument(
        "--scheduler", metavar="ADDRESS", help="an existing Dask cluster, e.g. tcp://HOST:8786"
    )
    group.add_argument(
        "--resume",
        type=Path,
        metavar="FILE",
        help="continue the run journalled in FILE (JSON lines), skipping the units it finished",
    )
    group.add_argument("--no-progress", action="store_true", help="no progress bar")


def run_from_args(
    args: argparse.Namespace, units: Sequence[Unit], header: dict[str, Any], title: str
) -> BatchReport:
    """Run the units as the options say: the journal is --resume FILE, else beside --json."""
    from gcs.batch.journal import journal_path
    from gcs.batch.run import run_units

    journal = args.resume or (journal_path(args.json) if args.json else None)
    return run_units(
        units,
        header,
        title=title,
        workers=args.workers,
        scheduler=args.scheduler,
        journal=journal,
        resume=args.resume is not None,
        progress=not args.no_progress,
    )


def print_batch_notes(report: BatchReport) -> None:
    """Failed units with their errors, and what an interrupted run got through."""
    for failure in report.failures:
        print(f"failed: {failure.key} after {failure.attempts} attempts: {failure.error}")
    if report.interrupted:
        print(
            f"interrupted by {signal.Signals(report.stopped_by).name}: {len(report.outcomes)} of "
            f"{report.total} units finished "
            f"({len(report.failures)} failed); the figures are over those"
        )


def batch_figures(report: BatchReport) -> dict[str, Any]:
    """The batch's own keys in a --json summary."""
    return {
        "units": report.total,
        "units_done": len(report.outcomes) - len(report.failures),
        "units_resumed": report.resumed,
        "interrupted": report.interrupted,
        "stopped_by": signal.Signals(report.stopped_by).name if report.interrupted else None,
        "failures": [{"unit": f.key, "error": f.error} for f in report.failures],
    }
