"""A bar over the frames a long command writes, on a terminal's stderr only.

`synth` and `record-sequence` write hundreds of frames (PNG or JPEG encoding, seconds to
minutes) and said nothing until the end; off a terminal (a pipe, CI) they still print only
their one summary line.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from typing import TYPE_CHECKING, TypeVar

if TYPE_CHECKING:
    from rich.console import Console

T = TypeVar("T")


def with_bar(
    items: Iterable[T], total: int, what: str, console: Console | None = None
) -> Iterator[T]:
    """`items` as they are, with a bar of `total` (done, rate, time left) while they are taken."""
    from rich.console import Console
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeRemainingColumn,
    )

    console = console or Console(stderr=True)
    if not console.is_terminal:
        yield from items
        return
    columns = (TextColumn(what), BarColumn(), MofNCompleteColumn(), TimeRemainingColumn())
    with Progress(*columns, console=console, transient=True) as bar:
        task = bar.add_task(what, total=total or None)
        for item in items:
            yield item
            bar.advance(task)
