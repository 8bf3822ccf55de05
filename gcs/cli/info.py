"""`uavgcs info FILE.mcap`: what a recording holds, and which channel can be replayed as video."""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path
from typing import TYPE_CHECKING

from gcs.cli.options import add_json_option
from replay.output_files import check_outputs

if TYPE_CHECKING:
    from rich.console import Console

    from replay.mcap_info import RecordingInfo

HELP = "profile an MCAP recording: duration, channels, video"


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("info", help=HELP)
    parser.add_argument("file", type=Path, help="the .mcap recording")
    parser.add_argument(
        "--validate",
        action="store_true",
        help="read every record and check every CRC, even when the file is indexed",
    )
    add_json_option(parser, "the profile")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    check_outputs({"--json": args.json}, [args.file])
    from rich.console import Console

    from gcs.bench.report import write_json
    from replay.mcap_info import inspect_mcap

    info = inspect_mcap(args.file, validate=args.validate)
    show(info, Console(highlight=False, soft_wrap=True, width=140))
    if args.json:
        body = dataclasses.asdict(info)
        body.update(path=str(info.path), duration_s=info.duration_s, video_topics=info.video_topics)
        write_json(args.json, body)
    return 2 if info.damaged else 0  # a damaged file is a failure, after showing what it has


def show(info: RecordingInfo, console: Console) -> None:
    from rich.table import Table

    layout = "indexed" if info.indexed else "not indexed (read front to back)"
    if not info.message_count and not info.damaged:
        layout = "no messages"
    if info.damaged:
        layout = f"DAMAGED, {layout}"
    chunks = ""
    if info.chunk_count:
        chunks = f", {info.chunk_count} chunk(s): {'/'.join(info.compression)}"
    console.print(f"[bold]{info.path}[/]  {info.size:,} bytes, {layout}{chunks}")
    console.print(f"profile: {info.profile or '(none)'}   library: {info.library or '(none)'}")
    console.print(f"messages: {info.message_count:,}   duration: {info.duration_s:.3f} s")
    for name, record in info.metadata.items():
        pairs = ", ".join(f"{k}={_short(v)}" for k, v in record.items())
        console.print(f"metadata {name}: {pairs}")
    if info.attachments:
        console.print(f"attachments: {', '.join(info.attachments)}")
    table = Table(title_justify="left")
    for col in ("id", "topic", "schema", "encoding", "messages", "video"):
        table.add_column(col, justify="right" if col in ("id", "messages") else "left")
    for c in info.channels:
        schema = f"{c.schema_name} ({c.schema_encoding})" if c.schema_name else "(none)"
        table.add_row(
            str(c.id), c.topic, schema, c.message_encoding, f"{c.message_count:,}",
            (f"yes ({c.codec})" if c.codec else "yes") if c.video else "",
        )  # fmt: skip
    if info.channels:
        console.print(table)
    else:
        console.print("no channels")
    for note in info.notes:
        console.print(f"note: {note}")
    origin = info.start_ns
    for chunk in info.corrupt_chunks:
        console.print(
            f"[bold red]damaged:[/] {chunk.describe(origin)}; its messages are not counted"
        )
    if info.damage:
        console.print(f"[bold red]damaged:[/] {info.damage}; the counts cover what precedes it")


def _short(value: str, limit: int = 60) -> str:
    """One line of at most `limit` characters: metadata values can be whole YAML documents."""
    value = " ".join(value.split())
    return value if len(value) <= limit else value[: limit - 3] + "..."
