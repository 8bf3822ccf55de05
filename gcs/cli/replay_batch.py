"""`uavgcs replay-batch FILE... --out DIR`: replay many recordings, a report for each and one
summary table (`DIR/summary.md`, `DIR/summary.json`), in this process or on a Dask cluster."""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

from gcs.cli.batch_options import add_batch_options, batch_figures, print_batch_notes, run_from_args
from gcs.cli.options import add_config_option, add_observer_option
from gcs.cli.record_sequence import add_georef_options, home_from_args
from pipeline.engine_config import EngineConfig
from pipeline.errors import ConfigError
from replay.output_files import check_outputs

HELP = "replay many MCAP recordings: a report for each and one summary table"


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("replay-batch", help=HELP)
    parser.add_argument("files", type=Path, nargs="+", metavar="FILE", help=".mcap recordings")
    parser.add_argument(
        "--out",
        type=Path,
        required=True,
        metavar="DIR",
        help="a folder per recording (report.md, plots, summary.json), summary.md and .json",
    )
    parser.add_argument("--topic", help="image topic (default: each recording's only one)")
    parser.add_argument("--max-frames", type=int, metavar="N", help="stop each after N frames")
    add_config_option(parser)
    add_observer_option(parser)
    add_georef_options(parser)
    add_batch_options(parser)
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    check_outputs({"--out": args.out, "--resume": args.resume}, [*args.files, args.config],
                  folders=["--out"])  # fmt: skip
    if args.max_frames is not None and args.max_frames <= 0:
        raise ConfigError(f"--max-frames must be positive, got {args.max_frames}")
    if len(set(args.files)) != len(args.files):
        raise ConfigError("a recording is named twice")
    missing = [str(f) for f in args.files if not _is_file(f)]
    if missing:  # found now, not as a unit that fails twice after the others ran
        raise ConfigError(f"no such recording (or no permission to reach it): {', '.join(missing)}")
    from gcs.bench.report import print_table, write_json
    from gcs.replay_batch import (
        SUMMARY_COLUMNS,
        SUMMARY_MEANINGS,
        ReplaySettings,
        replay_units,
        report_folders,
        summary_markdown,
        summary_rows,
    )
    from replay.output_files import write_text

    settings = ReplaySettings(
        config=EngineConfig.from_toml(args.config) if args.config else EngineConfig(),
        observer=args.observer,
        topic=args.topic,
        max_frames=args.max_frames,
        metres_per_pixel=args.metres_per_pixel,
        home=home_from_args(args),
    )
    args.out.mkdir(parents=True, exist_ok=True)
    units = replay_units(args.files, args.out, settings)
    header = {
        "batch": "replay",
        "recordings": [str(f) for f in args.files],
        "settings": dataclasses.asdict(settings),
    }
    args.json = args.out / "summary.json"  # the journal goes beside it
    report = run_from_args(args, units, header, f"{len(units)} recordings")
    folders = report_folders(args.files, args.out)
    rows = summary_rows(report, {u.key: f.name for u, f in zip(units, folders, strict=True)})
    observer = "ground truth" if args.observer == "truth" else "tracker"
    title = f"replay-batch: {len(units)} recordings ({observer})"
    print_table(title, SUMMARY_COLUMNS, rows, explain=SUMMARY_MEANINGS)
    write_text(args.out / "summary.md", summary_markdown(title, rows))
    write_json(
        args.json,
        {"recordings": [o.result for o in report.outcomes if o.ok], **batch_figures(report)},
    )
    print_batch_notes(report)
    print(f"reports in {args.out}/ (summary.md, one folder per recording)")
    damaged = any(o.result and o.result.get("damaged") for o in report.outcomes if o.ok)
    return report.exit_code or (1 if report.failures or damaged else 0)


def _is_file(path: Path) -> bool:
    try:
        return path.is_file()
    except OSError:  # a folder on the way that cannot be entered
        return False
