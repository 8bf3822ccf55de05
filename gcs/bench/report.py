"""Shared output of every benchmark and experiment: one rich table and an optional JSON file."""

from __future__ import annotations

import json
import math
import platform
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.table import Table

from gcs import __version__
from replay.output_files import write_text


def print_table(title: str, columns: Sequence[str], rows: Sequence[Sequence[Any]]) -> None:
    """Print rows under a title; floats get 4 significant digits, None prints as a dash."""
    table = Table(title=title, title_justify="left")
    for col in columns:
        table.add_column(col, justify="left" if col == columns[0] else "right")
    for row in rows:
        table.add_row(*(cell(v) for v in row))
    Console(width=max(100, 14 * len(columns))).print(table)


def cell(value: Any) -> str:
    """A table cell: floats to 4 significant digits, None as a dash."""
    if value is None:
        return "-"
    if isinstance(value, float):
        return "nan" if math.isnan(value) else f"{value:.4g}"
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
