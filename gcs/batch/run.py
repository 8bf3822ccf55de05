"""One batch run as the commands start it: a backend, a journal, a progress bar, the loop."""

from __future__ import annotations

import contextlib
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from rich.console import Console

from gcs.batch.cluster import open_backend
from gcs.batch.journal import Journal
from gcs.batch.progress import BatchProgress
from gcs.batch.runner import BatchReport, Unit, run_batch
from gcs.interrupt import stop_on_signals


def run_units(
    units: Sequence[Unit],
    header: dict[str, Any],
    *,
    title: str,
    workers: int | None = None,
    scheduler: str | None = None,
    journal: Path | None = None,
    resume: bool = False,
    progress: bool = True,
) -> BatchReport:
    """Run the units where asked (`workers`: a local cluster; `scheduler`: an existing one;
    neither: here), journalling each to `journal` (continuing it when `resume`). SIGINT,
    SIGTERM and SIGHUP stop it alike, with what has finished (`BatchReport.interrupted`)."""
    console = Console(stderr=True, highlight=False)
    with contextlib.ExitStack() as stack:
        book = stack.enter_context(Journal(journal, header, resume=resume)) if journal else None
        if book is not None and book.dropped:
            console.print(f"{journal}: {book.dropped} unreadable lines (a run killed mid-write)")
        if book is not None and book.done:
            console.print(f"{journal}: {len(book.done)} of {len(units)} units already done")
        backend = stack.enter_context(open_backend(workers, scheduler, console))
        bar = BatchProgress(title, console) if progress else None
        with stop_on_signals():
            report = run_batch(units, backend, journal=book, progress=bar)
    if journal is not None:
        note = f"results journalled to {journal} (continue with --resume {journal})"
        console.print(note, soft_wrap=True)
    return report
