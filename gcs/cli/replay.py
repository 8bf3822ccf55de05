"""`uavgcs replay SOURCE`: the whole mission engine over a recording, a video or a stream.

Frames stream from the recording (bounded memory) through the same mission loop as `fly` and the
console, with the kinematic drone, as fast as possible unless `--time-scale` asks for a multiple
of real time. Targets are marked on the first frame from its ground truth, or from `--targets FILE`.
`--out` records the run to MCAP, `--report` writes a Markdown report with PNG plots, `--json` the
summary (the `fly` keys plus frames, skipped frames and, with ground truth, tracking scores).
SIGINT, SIGTERM and SIGHUP stop the run before its next frame: the summary and `--json` are
written with `ended_by: "interrupted"`, the recording is finished whole under its partial name
(`run.partial.mcap`; an earlier `run.mcap` is left as it was), and the exit code is 128 + the
signal's number. `--report` is not written then: its plots take seconds, a stop is to take fewer
(the partial recording replays for one).
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING, Any

from gcs.cli.options import (
    add_config_option,
    add_foxglove_option,
    add_json_option,
    add_observer_option,
    add_time_scale_option,
    check_time_scale,
    live_view,
)
from gcs.cli.record_sequence import add_georef_options, add_video_option, georef_from_args
from gcs.interrupt import exit_code, stop_requested
from pipeline.engine_config import EngineConfig
from pipeline.errors import ConfigError
from replay.output_files import check_outputs
from replay.source_spec import SPEC_HELP, is_stream_url

if TYPE_CHECKING:
    from rich.console import Console

    from gcs.replay_run import ReplayOutcome
    from pipeline.stop_request import StopRequest

HELP = "run the mission engine over a recording, a video file or a live stream"


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("replay", help=HELP)
    parser.add_argument("file", metavar="SOURCE", help=SPEC_HELP)
    parser.add_argument("--topic", help="image topic (default: the recording's only one)")
    parser.add_argument("--start", type=float, default=0.0, metavar="S", help="seek to S seconds")
    parser.add_argument("--max-frames", type=int, metavar="N", help="stop after N frames")
    add_time_scale_option(
        parser, None, "recording seconds per wall-clock second (default: as fast as possible)"
    )
    add_config_option(parser)
    parser.add_argument(
        "--targets", type=Path, help="JSON or TOML boxes to mark on the first frame"
    )
    add_observer_option(parser)
    add_georef_options(parser)
    parser.add_argument("--out", type=Path, metavar="RESULT.mcap", help="record the run to MCAP")
    add_video_option(parser, "the --out recording's frames")
    add_foxglove_option(parser)
    parser.add_argument("--report", type=Path, metavar="DIR", help="write report.md and PNG plots")
    add_json_option(parser, "the summary")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    check_outputs(
        {"--out": args.out, "--json": args.json, "--report": args.report},
        [None if is_stream_url(args.file) else Path(args.file), args.config, args.targets],
        folders=["--report"],
    )
    with stop_requested("uavgcs replay") as stop:
        return _replay(args, stop)


def _replay(args: argparse.Namespace, stop: StopRequest) -> int:
    from rich.console import Console

    from replay.open_source import open_source

    check_time_scale(args.time_scale)
    if args.max_frames is not None and args.max_frames <= 0:
        raise ConfigError(f"--max-frames must be positive, got {args.max_frames}")
    config = EngineConfig.from_toml(args.config) if args.config else EngineConfig()
    console = Console(stderr=True, highlight=False)
    source = open_source(
        args.file,
        topic=args.topic,
        georef=georef_from_args(args, config.altitude),
        start=args.start,
        notice=lambda text: console.print(f"note: {text}"),
    )
    from gcs.kernels import prepare_kernels  # the engine's stack, once the inputs are known good

    prepare_kernels(tracker=args.observer == "tracker")
    from gcs.bench.report import write_json
    from gcs.replay_run import load_targets, run_replay

    targets = load_targets(args.targets) if args.targets else None
    with live_view(args) as live:
        outcome = run_replay(
            source,
            config,
            targets=targets,
            observer=args.observer,
            out=args.out,
            video=args.video,
            live=live,
            time_scale=args.time_scale,
            max_frames=args.max_frames,
            progress=None if args.no_progress else console,
            stop=stop,
        )
    interrupted = outcome.result.ended_by == "interrupted"
    summary = outcome.summary
    if interrupted:
        summary["stopped_by"] = stop.reason
    # the summary first: a file that then fails to write loses nothing
    _print_summary(outcome, summary, console)
    if interrupted and args.out is not None:
        console.print(
            f"{stop.reason}: stopped; the recording so far is in {outcome.out} "
            f"({args.out} is left as it was)",
            soft_wrap=True,
        )
    if args.report and interrupted:
        note = f"note: --report {args.report} not written: the run was interrupted"
        console.print(note, soft_wrap=True)
    elif args.report:
        from gcs.replay_report import write_report  # matplotlib only when a report is asked for

        write_report(args.report, outcome)
    write_json(args.json, summary)
    if stop.requested:
        return exit_code(stop)
    if outcome.damaged or outcome.recording_error:
        return 2
    return 0 if outcome.result.completed else 1  # a summary that did not happen is no success


def _print_summary(outcome: ReplayOutcome, s: dict[str, Any], console: Console) -> None:
    mission = f"{s['mission_time_s']:.1f} s" if s["mission_time_s"] is not None else "not finished"
    line = (
        f"replay: {s['frames']} frames ({s['frames_skipped']} skipped), "
        f"{s['targets_visited']}/{s['targets_total']} targets visited, mission {mission}, "
        f"{s['distance_m']:.0f} m flown, {s['replans']} re-plans, ended: {s['ended_by']}"
    )
    if outcome.precision20 is not None:
        line += f"; tracking precision@20 {outcome.precision20:.3f}, AUC {outcome.success_auc:.3f}"
    print(line)
    if not s["completed"]:
        why = [f"target {k} not visited: {reason}" for k, reason in s["not_visited"].items()]
        if s.get("stopped_by"):
            why.insert(0, f"stopped by {s['stopped_by']}")
        if not s["targets_total"]:
            why.append("no target was marked")
        elif not s["returned_home"]:
            why.append("not home again")
        elif not s["landed"]:
            why.append("not landed")
        console.print(f"[bold]mission NOT COMPLETE:[/] {'; '.join(why)}")
    for note in s["notes"]:
        console.print(f"note: {note}")
    if s["damage"]:
        console.print(f"[bold red]damaged recording:[/] {s['damage']}")
    if s["recording_error"]:
        console.print(f"[bold red]error:[/] {s['recording_error']}", soft_wrap=True)
