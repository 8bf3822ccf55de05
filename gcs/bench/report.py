"""Shared output of every benchmark and experiment: one rich table and an optional JSON file."""

from __future__ import annotations

import json
import math
import platform
import textwrap
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.table import Table

from gcs import __version__
from replay.output_files import write_text


def print_table(
    title: str,
    columns: Sequence[str],
    rows: Sequence[Sequence[Any]],
    explain: Mapping[str, str] | None = None,
) -> None:
    """Print rows under a title, one precision per column, and what each column means.

    A column of floats gets the decimals that give its largest value 4 significant digits
    (at most 3), so 5.3 and 7.733 print as 5.300 and 7.733, never side by side; None prints
    as a dash. `explain` (column -> meaning; "a / b" explains columns a and b at once) is
    printed under the table, one line a key; every named column must have one.
    """
    unexplained = [c for c in columns if c and not _explained(c, explain or {})]
    if unexplained:
        raise ValueError(f"table {title!r}: no meaning given for {', '.join(unexplained)}")
    table = Table(title=title, title_justify="left")
    for col in columns:
        table.add_column(col, justify="left" if col == columns[0] else "right")
    cells = table_cells(len(columns), rows)
    for row in cells:
        table.add_row(*row)
    widths = [max([len(c), *(len(r[k]) for r in cells)]) for k, c in enumerate(columns)]
    console = Console(width=max(100, sum(widths) + 3 * len(columns) + 1))  # rows never wrap
    console.print(table)
    for col, meaning in (explain or {}).items():  # a line a key, wrapped under itself
        text = textwrap.fill(
            f"{col}: {meaning}", 100, initial_indent="  ", subsequent_indent="    "
        )
        console.print(text, highlight=False, soft_wrap=True)


def table_cells(width: int, rows: Sequence[Sequence[Any]]) -> list[list[str]]:
    """Every row's cells as text, each column with its one precision (`_decimals`)."""
    decimals = [_decimals([row[k] for row in rows]) for k in range(width)]
    return [[cell(v, d) for v, d in zip(row, decimals, strict=True)] for row in rows]


def _explained(column: str, explain: Mapping[str, str]) -> bool:
    return any(column in key.split(" / ") for key in explain)


def _decimals(values: Sequence[Any]) -> int:
    """Decimals for a column: 4 significant digits on its largest finite float, 0 to 3."""
    floats = [abs(v) for v in values if isinstance(v, float) and math.isfinite(v)]
    if not floats:
        return 3
    top = max(floats)
    digits = 1 if top < 1 else math.floor(math.log10(top)) + 1
    return max(0, min(3, 4 - digits))


def cell(value: Any, decimals: int | None = None) -> str:
    """A table cell: floats with `decimals` (a column's, see `_decimals`), or to 4 significant
    digits when none is given; None as a dash."""
    if value is None:
        return "-"
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        return f"{value:.4g}" if decimals is None else f"{value:.{decimals}f}"
    return str(value)


def write_json(path: str | Path | None, figures: Mapping[str, Any]) -> None:
    """Write the figures (plus a `_meta` block saying what produced them) when a path was given."""
    if not path:
        return
    body = dict(figures)
    body.setdefault(
        "_meta",
        {"uavgcs": __version__, "python": platform.python_version(), "machine": platform.machine()},
    )
    write_text(path, json.dumps(body, indent=2, default=jsonable) + "\n")


def jsonable(value: Any) -> Any:
    """What `json.dumps` cannot write itself: numpy values and arrays, paths."""
    if hasattr(value, "tolist"):
        return value.tolist()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")
