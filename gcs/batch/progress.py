"""The bar a person watches during a batch: units done of all, failures so far, time left."""

from __future__ import annotations

from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TaskID,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)

from gcs.batch.runner import Outcome


class BatchProgress:
    """A rich progress bar over a batch's units (on stderr, so stdout keeps only the figures)."""

    def __init__(self, title: str, console: Console | None = None) -> None:
        self.title = title
        self.failures = 0
        self._bar = Progress(
            TextColumn("{task.description}"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn("[red]{task.fields[failures]} failed"),
            TimeElapsedColumn(),
            TextColumn("eta"),
            TimeRemainingColumn(),
            console=console or Console(stderr=True),
            transient=True,
            speed_estimate_period=300.0,  # units take seconds each: average the ETA over minutes
        )
        self._task: TaskID | None = None

    def start(self, total: int, done: int = 0) -> None:
        """Show the bar; `done` units finished in an earlier run (resumed) count from the start."""
        self._task = self._bar.add_task(self.title, total=total, completed=done, failures=0)
        self._bar.start()

    def advance(self, outcome: Outcome) -> None:
        if self._task is None:
            return
        self.failures += not outcome.ok
        self._bar.update(self._task, advance=1, failures=self.failures)
        if not outcome.ok:
            self._bar.console.print(f"[red]failed[/] {outcome.key}: {outcome.error}")

    def stop(self) -> None:
        self._bar.stop()
