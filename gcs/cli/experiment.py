"""`uavgcs experiment`: the paper's two experiments and a Monte Carlo comparison, measured."""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import sys
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

from gcs.cli.batch_options import add_batch_options, batch_figures, print_batch_notes, run_from_args
from gcs.cli.options import add_config_option, add_json_option, add_observer_option
from pipeline.engine_config import EngineConfig
from pipeline.errors import ConfigError
from replay.output_files import check_outputs
from replay.scenario import load_scenario

if TYPE_CHECKING:
    import numpy as np

    from gcs.batch.runner import BatchReport
    from gcs.experiments import MethodStats, WindowResult
    from pipeline.mission import MissionResult
    from replay.synthetic import SyntheticScene

LABELS = {
    "predictive": "experimental (predicted intercept)",
    "current_position": "comparison (current position)",
}

HELP = "reproduce the paper's experiments and measure them"


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("experiment", help=HELP)
    kinds = parser.add_subparsers(dest="experiment", metavar="NAME", required=True)
    for name, text in (
        ("paper-single", "one moving target: predicted intercept against current position"),
        ("paper-multi", "several targets: ACO on predictions against current positions"),
        ("monte-carlo", "many seeded scenes: predictive, current position, greedy and oracle"),
    ):
        p = kinds.add_parser(name, help=text)
        p.add_argument("--seed", type=int, default=0, help="scene seed (monte-carlo: first seed)")
        add_observer_option(p)
        add_json_option(p)
        if name == "monte-carlo":
            p.add_argument("--seeds", type=int, default=20, help="number of scenes (default 20)")
            p.add_argument("--targets", type=int, default=6, help="targets per scene (default 6)")
            p.add_argument("--scenario", default="paper-multi", help="base scenario")
            add_config_option(p, "mission settings for every drone (a TOML file's [mission] table)")
            p.add_argument(
                "--methods",
                default="predictive,current_position,greedy,oracle",
                help="drones to fly, comma separated (default: all four)",
            )
            add_batch_options(p)
        else:
            p.add_argument("--png", type=Path, help="draw both drones' paths to this PNG")
        p.set_defaults(func=run)
    _register_tracks(kinds)


def _register_tracks(kinds: argparse._SubParsersAction) -> None:
    p = kinds.add_parser(
        "tracks",
        help="recorded trajectories (MOT, SDD): windows flown by the four drones on ground truth",
        description=(
            "Windows of recorded trajectories flown by the predictive, current-position, greedy "
            "and oracle drones on ground truth. Windows start every --step seconds where --targets "
            "agents (not chosen before, moving at --min-speed or more) are in view throughout "
            "--window seconds; the lowest ids are chosen. The drone flies at --drone-speed-ratio x "
            "the fastest chosen target's mean speed; the mission goes on past the window for at "
            "most --max-mission seconds (past the file's end no target is seen, but a drone can "
            "still fly home). The format is read from the first line, an SDD file's "
            "scale from estimated_scales.yaml and its frame size from the image beside it."
        ),
    )
    p.add_argument("files", nargs="+", type=Path, metavar="FILE", help="track files")
    p.add_argument("--format", choices=("mot", "sdd"), help="default: detected")
    scale = p.add_mutually_exclusive_group()
    scale.add_argument("--metres-per-pixel", type=float, help="ground scale of every file")
    scale.add_argument("--scales", type=Path, help="SDD's estimated_scales.yaml (default: beside)")
    p.add_argument("--fps", type=float, help="frame rate (SDD: 30)")
    p.add_argument("--frame-size", help="WxH in pixels (default: the reference image beside)")
    p.add_argument("--frame-base", type=int, choices=(0, 1), help="MOT first frame (detected)")
    p.add_argument("--targets", type=int, default=4, help="targets per window (default 4)")
    p.add_argument("--window", type=float, default=20.0, help="seconds in view (default 20)")
    p.add_argument("--step", type=float, default=5.0, help="seconds between starts (default 5)")
    p.add_argument("--min-speed", type=float, default=0.5, help="m/s, mean over the window")
    p.add_argument("--drone-speed-ratio", type=float, default=2.0, help="default 2 (the paper's)")
    p.add_argument("--max-mission", type=float, default=120.0, help="seconds (default 120)")
    add_config_option(
        p,
        "mission settings for every drone ([mission], then [recorded] over it; default: "
        "the shipped data/mission.toml)",
    )
    p.add_argument(
        "--edge",
        action="store_true",
        help="fly nothing: measure what targets bound for the edge of the view do, and how each "
        "edge assumption of the forecast does on them",
    )
    p.add_argument(
        "--turns",
        action="store_true",
        help="fly nothing: measure how the forecast's turn rate (as [mission] sets it) does on "
        "the recorded tracks against the velocity held straight",
    )
    add_json_option(p)
    add_batch_options(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """SIGTERM and SIGHUP stop an experiment as Ctrl-C does (a batch keeps what finished)."""
    from gcs.interrupt import stop_on_signals

    with stop_on_signals():
        return _experiment(args)


def _experiment(args: argparse.Namespace) -> int:
    png = getattr(args, "png", None)
    check_outputs(
        {
            "--json": args.json,
            "--png": png,
            "--png (order panels)": _orders_png(png, args),
            "--resume": getattr(args, "resume", None),
        },
        [getattr(args, "config", None), *getattr(args, "files", []), getattr(args, "scales", None)],
    )
    from gcs.kernels import prepare_kernels

    if args.experiment == "monte-carlo":
        if args.seeds < 1:
            raise ConfigError(f"--seeds must be at least 1, got {args.seeds}")
        prepare_kernels(tracker=not _on_truth(args))
        return _monte_carlo(args)
    if args.experiment == "tracks":
        prepare_kernels(tracker=False)
        return _tracks(args)
    prepare_kernels(tracker=not _on_truth(args))
    from gcs.bench.report import print_table, write_json
    from gcs.experiments import compare, paper_config, reach
    from replay.synthetic import SyntheticScene

    spec = load_scenario(args.experiment)
    scene = SyntheticScene(spec, args.seed)
    with _drones_progress(len(scene)) as on_frame:
        results = compare(
            lambda: SyntheticScene(spec, args.seed), paper_config(spec), _on_truth(args),
            on_frame=on_frame,
        )  # fmt: skip
    single = args.experiment == "paper-single"
    rows: list[list[object]] = []
    figures: dict[str, Any] = {}  # JSON: a row per method, then the saving
    for method, result in results.items():
        r = reach(result)
        s = result.summary
        changes = _order_changes(result)
        row = {
            "reach_time_s": r.time_s,
            "reach_path_m": r.path_m,
            "mission_time_s": s.mission_time_s,
            "distance_m": result.distance_m,
            "targets_visited": s.targets_visited,
            "targets_total": s.targets_total,
            "completed": result.completed,  # every target visited, home and landed
            "ended_by": result.ended_by,
            "replans": s.replans,
            "order_changes": [{"frame": f, "order": list(o)} for f, o in changes],
            "final_order": [tid for tid, _ in s.visits],
        }
        figures[method] = row
        rows.append(
            [
                LABELS[method],
                r.time_s,
                r.path_m,
                s.mission_time_s,
                result.distance_m,
                f"{s.targets_visited}/{s.targets_total}",
                max(0, len(changes) - 1),
            ]
        )
    cols = ["drone", "reach s", "reach path m", "mission s", "distance m", "visited", "reorders"]
    print_table(
        f"{args.experiment} seed {args.seed} ({'ground truth' if _on_truth(args) else 'tracker'})",
        cols,
        rows,
        explain=PAPER_COLUMNS,
    )
    for method, row in figures.items():
        orders = ", ".join(
            f"frame {c['frame']}: {' -> '.join(map(str, c['order']))}" for c in row["order_changes"]
        )
        print(f"{LABELS[method]} visiting order (target ids): {orders}")
    a, b = figures["predictive"], figures["current_position"]
    key = "reach_time_s" if single else "mission_time_s"
    if a[key] and b[key]:
        saved = 100.0 * (b[key] - a[key]) / b[key]
        print(f"prediction saves {saved:.1f} % of the {'time to reach' if single else 'mission'}")
        figures["saving_percent"] = saved
    if png:
        for path in _draw(png, _orders_png(png, args), scene, results, args.experiment):
            print(f"figure: {path}")
    write_json(args.json, {"experiment": args.experiment, "seed": args.seed, **figures})
    return 0


PAPER_COLUMNS = {
    "drone": "experimental: flies to each target's predicted intercept; comparison: to where "
    "the target is now (the paper's two drones, same scene, same planner)",
    "reach s": "mission time when the drone caught its first target (the paper's Fig. 4 figure)",
    "reach path m": "distance flown until then",
    "mission s": "take-off to home again, every target visited (- : it did not get home)",
    "distance m": "the whole flight's length",
    "visited": "targets caught of those marked",
    "reorders": "times the planned visiting order changed in flight (visits taken out; Fig. 5)",
}


MONTE_CARLO_COLUMNS = {
    "method": "predictive: the paper's drone (predicted intercepts); current_position: its "
    "comparison drone; greedy: nearest intercept next; oracle: plans on the true future "
    "(an upper bound, not a drone that could fly)",
    "mean s / median s / p95 s": "mission time (take-off to home) over the completed scenes",
    "visited share": "targets visited of all marked, over every scene",
    "completed": "scenes where every target was visited and the drone got home",
    "flip-flops": "per mission: the order changed and then changed back",
    "changes/min": "adopted changes of the visiting order per minute of flight",
}


def _orders_png(png: Path | None, args: argparse.Namespace) -> Path | None:
    """paper-multi's second figure (Fig. 5, the order panels) beside --png: NAME-orders.png."""
    if png is None or args.experiment != "paper-multi":
        return None
    return png.with_name(f"{png.stem}-orders{png.suffix}")


@contextlib.contextmanager
def _drones_progress(frames: int) -> Iterator[Callable[[str, int], None]]:
    """A progress bar per drone on a terminal (stderr); a line per drone otherwise."""
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn

    console = Console(stderr=True)
    if not console.is_terminal:
        seen: set[str] = set()

        def say(method: str, _index: int) -> None:
            if method not in seen:
                seen.add(method)
                print(f"experiment: flying the {LABELS[method]} drone", file=sys.stderr)

        yield say
        return
    bar = Progress(
        TextColumn("{task.description:<36}"), BarColumn(), MofNCompleteColumn(),
        TextColumn("frames"), console=console, transient=True,
    )  # fmt: skip
    tasks = {m: bar.add_task(LABELS[m], total=frames) for m in LABELS}
    with bar:
        yield lambda method, index: bar.update(tasks[method], completed=index + 1)


def _order_changes(result: MissionResult) -> list[tuple[int, tuple[int, ...]]]:
    """Frames where the planned visiting order changed, visits taken out (the paper's Fig. 5)."""
    out: list[tuple[int, tuple[int, ...]]] = []
    for frame, order in result.order_changes:
        if order and (not out or _pending(out[-1][1], order)):
            out.append((frame, order))
    return out


def _pending(previous: tuple[int, ...], order: tuple[int, ...]) -> bool:
    """True when `order` is a real change, not `previous` with visited targets dropped."""
    return tuple(t for t in previous if t in order) != order


def _draw(
    png: Path,
    orders_png: Path | None,
    scene: SyntheticScene,
    results: dict[str, MissionResult],
    title: str,
) -> list[Path]:
    """Fig. 4's layout to `png`; for paper-multi also Fig. 5's (order panels) to `orders_png`."""
    import numpy as np

    from replay.plots import Flight, plot_mission, plot_order_panels

    last = min(len(scene) - 1, max(r.frames for r in results.values()))
    times = np.asarray(scene.times)
    tracks = {}
    if scene.spec.target_count:
        pos = scene.trajectories()[: last + 1]
        tracks = {
            k + 1: np.column_stack([times[: last + 1], pos[:, k]]) for k in range(pos.shape[1])
        }  # truth ids start at 1, as the engine's marks in truth order
    flights = []
    for method, result in results.items():
        t = result.summary.mission_time_s
        note = f"mission {t:.1f} s" if t is not None else "did not get home"
        flights.append(Flight.of(LABELS[method], result, times, note))
    plot_mission(png, tracks, flights, f"{title}: drone paths and target tracks", scene.frame(0))
    if orders_png is None:
        return [png]
    moments = _moments(results, times)
    plot_order_panels(orders_png, tracks, flights, moments, f"{title}: visiting order over time")
    return [png, orders_png]


def _moments(results: dict[str, MissionResult], times: np.ndarray, panels: int = 4) -> list[float]:
    """The panels' times: the first plan, then moments the experimental drone changed its order
    (the paper's frames 50, 70 and 90 were such), spread over the flight, at most `panels`."""
    changes = [f for f, _ in _order_changes(results["predictive"])]
    if not changes:
        return [float(times[0])]
    rest = changes[1:]
    if len(rest) > panels - 1:
        step = (len(rest) - 1) / (panels - 2)
        rest = [rest[round(j * step)] for j in range(panels - 1)]
    return [float(times[f]) for f in (changes[0], *rest)]


def _monte_carlo(args: argparse.Namespace) -> int:
    from gcs.bench.report import write_json
    from gcs.experiments import (
        monte_carlo_figures,
        monte_carlo_runs,
        monte_carlo_units,
        oracle_gap,
        paper_config,
    )

    spec = load_scenario(args.scenario).with_target_count(args.targets)
    spec = spec.replace(duration_s=max(spec.duration_s, 60.0))  # long enough to get home
    seeds = range(args.seed, args.seed + args.seeds)
    methods = [m.strip() for m in args.methods.split(",") if m.strip()]
    settings = EngineConfig.from_toml(args.config) if args.config else None
    units = monte_carlo_units(spec, seeds, _on_truth(args), methods, settings)
    header = {
        "batch": "monte-carlo",
        "unit": "a scene, every drone",  # earlier journals had a unit per scene and drone
        "scenario": dataclasses.asdict(spec),
        "observer": args.observer,
        "settings": paper_config(spec, settings).as_dict(),
    }
    report = run_from_args(args, units, header, f"{args.seeds} scenes x {len(methods)} drones")
    runs = monte_carlo_runs(report.results.values())
    stats, win_rate = monte_carlo_figures(runs, methods)
    _print_stats(
        f"monte-carlo: {args.seeds} scenes of {args.targets} targets "
        f"({'ground truth' if _on_truth(args) else 'tracker'})",
        stats,
        win_rate,
    )
    print_batch_notes(report)
    write_json(
        args.json,
        {
            **{m: dataclasses.asdict(s) for m, s in stats.items()},
            "predictive_win_rate": win_rate,
            "oracle_gap": gap.gap if (gap := oracle_gap(stats)) is not None else None,
            "seeds": list(seeds),
            "targets": args.targets,
            "observer": args.observer,
            **batch_figures(report),
            "runs": runs,
        },
    )
    return _batch_exit(report)


def _on_truth(args: argparse.Namespace) -> bool:
    """--observer truth: the experiments feed ground truth instead of running the tracker."""
    return bool(args.observer == "truth")


def _print_stats(title: str, stats: dict[str, MethodStats], win_rate: float) -> None:
    from gcs.bench.report import print_table
    from gcs.experiments import oracle_gap

    rows = [
        [
            m,
            s.mean_s,
            s.median_s,
            s.p95_s,
            s.visited_share,
            f"{s.completed}/{s.scenes}",
            s.flip_flops_per_mission,
            s.order_changes_per_min,
        ]
        for m, s in stats.items()
    ]
    cols = ["method", "mean s", "median s", "p95 s", "visited share", "completed"]
    print_table(title, [*cols, "flip-flops", "changes/min"], rows, explain=MONTE_CARLO_COLUMNS)
    if "predictive" in stats and "current_position" in stats:
        print(f"predictive beats current-position planning on {100 * win_rate:.1f} % of scenes")
    if (gap := oracle_gap(stats)) is not None:
        print(gap.text())


def _frame_size(text: str | None) -> tuple[int, int] | None:
    if text is None:
        return None
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise ConfigError(f"--frame-size must be WxH in pixels, got {text!r}") from None
    if w <= 0 or h <= 0:
        raise ConfigError(f"--frame-size must be positive, got {text!r}")
    return w, h


def _tracks(args: argparse.Namespace) -> int:
    from gcs.bench.report import print_table, write_json
    from gcs.experiments import (
        METHODS,
        TrackSource,
        WindowResult,
        WindowSpec,
        oracle_gap,
        tracks_stats,
        tracks_units,
    )
    from replay.tracks import find_windows

    if args.targets < 1 or not args.window > 0 or not args.drone_speed_ratio > 0:
        raise ConfigError("--targets, --window and --drone-speed-ratio must be positive")
    # recorded motion: the [recorded] table over [mission] (data/mission.toml says why)
    settings = (
        EngineConfig.from_toml(args.config, "recorded")
        if args.config
        else EngineConfig.shipped("recorded")
    )
    sources = [
        TrackSource(
            str(path),
            fmt=args.format,
            metres_per_pixel=args.metres_per_pixel,
            scales=str(args.scales) if args.scales else None,
            fps=args.fps,
            frame_size=_frame_size(args.frame_size),
            frame_base=args.frame_base,
        )
        for path in args.files
    ]
    if args.edge:
        return _edge(sources, settings, args.json)
    if args.turns:
        # the turn model as [mission] sets it (the synthetic scenes'), measured on recorded motion
        mission = EngineConfig.from_toml(args.config) if args.config else EngineConfig.shipped()
        return _turns(sources, mission, args.json)
    specs, windows_per_file = [], {}
    for path, source in zip(args.files, sources, strict=True):
        found = find_windows(
            source.read(), args.targets, args.window, step_s=args.step, min_speed=args.min_speed
        )
        windows_per_file[path.name] = len(found)
        ratio, cap = args.drone_speed_ratio, args.max_mission
        specs += [WindowSpec(source, w, settings, ratio, cap) for w in found]
    header = {
        "batch": "tracks",
        "sources": [dataclasses.asdict(source) for source in sources],
        "settings": settings.as_dict(),
        **{k: getattr(args, k) for k in TRACKS_WINDOW_OPTIONS},
    }
    title = f"{len(specs)} windows x {len(METHODS)} drones"
    report = run_from_args(args, tracks_units(specs), header, title)
    results = [WindowResult.of(r) for r in report.results.values()]
    methods = list(METHODS)
    rows = [
        [
            r.file,
            r.start_s,
            " ".join(f"{a}:{lab[:4]}" for a, lab in zip(r.agents, r.labels, strict=True)),
            r.drone_speed_m_s,
            *[_time_or_why(r, m) for m in methods],
        ]
        for r in results
    ]
    title = f"tracks: windows of {args.targets} targets in view for {args.window:g} s"
    print_table(
        title,
        ["file", "start s", "targets", "drone m/s", *methods],
        rows,
        explain={
            "file / start s": "the recording, and where in it the window starts",
            "targets": "the agents chosen, id:label (the recording's ids and classes)",
            "drone m/s": f"the drones' speed: {args.drone_speed_ratio:g} x the fastest chosen "
            "target's mean speed",
            " / ".join(methods): "mission time of each drone, s, or - (visited/marked) when it "
            "did not complete (see monte-carlo's table for the drones)",
        },
    )
    empty = [name for name, n in windows_per_file.items() if n == 0]
    if empty:
        print(f"no such window in: {', '.join(empty)}")
    print_batch_notes(report)
    if not results:
        print("no window to fly" if not specs else "no window flown")
        write_json(
            args.json, {"scenes": [], "windows_per_file": windows_per_file, **batch_figures(report)}
        )
        return _batch_exit(report)
    stats, win_rate = tracks_stats(results)
    _print_stats(f"tracks: {len(results)} windows (ground truth)", stats, win_rate)
    write_json(
        args.json,
        {
            **{m: dataclasses.asdict(s) for m, s in stats.items()},
            "predictive_win_rate": win_rate,
            "oracle_gap": gap.gap if (gap := oracle_gap(stats)) is not None else None,
            "scenes": list(report.results.values()),
            "windows_per_file": windows_per_file,
            "targets": args.targets,
            "window_s": args.window,
            "drone_speed_ratio": args.drone_speed_ratio,
            **batch_figures(report),
        },
    )
    return _batch_exit(report)


# What chooses and flies the windows, besides the files and the settings: a journal of other
# values is refused on --resume
TRACKS_WINDOW_OPTIONS = (
    "targets",
    "window",
    "step",
    "min_speed",
    "drone_speed_ratio",
    "max_mission",
)


def _batch_exit(report: BatchReport) -> int:
    """128 + the signal that stopped the run (130 for Ctrl-C), 1 when a unit failed, else 0."""
    return report.exit_code or (1 if report.failures else 0)


def _edge(sources: list, settings: EngineConfig, json_path: Path | None) -> int:
    from gcs.bench.report import print_table, write_json
    from gcs.experiments import edge_study

    studies = [edge_study(source.read(), settings=settings) for source in sources]
    horizons = list(studies[0].left) if studies else []
    forecasts = list(studies[0].errors) if studies else []
    rows = [
        [
            st.file,
            st.moments,
            *[f"{100 * st.left[hz] / max(st.moments, 1):.0f} %" for hz in horizons],
            *[st.errors[k][hz] for hz in horizons for k in forecasts],
        ]
        for st in studies
    ]
    cols = [f"left by {hz:g} s" for hz in horizons]
    cols += [f"{k} {hz:g} s m" for hz in horizons for k in forecasts]
    print_table(
        "targets bound for the edge zone within 2 s: how many leave, and the median forecast "
        "error of those still in view",
        ["file", "moments", *cols],
        rows,
        explain={
            "file": "the recording",
            "moments": "times (once a second along each track) a target moving 0.5 m/s or more "
            "was bound for the edge zone within 2 s",
            " / ".join(c for c in cols if c.startswith("left")): "of those, the share that had "
            "left the view by then",
            " / ".join(c for c in cols if not c.startswith("left")): "median error, m, of each "
            "edge assumption's forecast for those still in view (held: the velocity held; "
            "slide: along the edge; turn back: steering back in)",
        },
    )
    write_json(json_path, {"edge": [dataclasses.asdict(st) for st in studies]})
    return 0


def _turns(sources: list, settings: EngineConfig, json_path: Path | None) -> int:
    from gcs.bench.report import print_table, write_json
    from gcs.experiments import TurnStudy, turn_study

    studies = [turn_study(source.read(), settings=settings) for source in sources]
    every = [*studies, TurnStudy.pooled("all files", studies)] if studies else []
    horizons = list(every[0].errors["held"]) if every else []
    rows = [
        [
            st.file,
            st.moments,
            f"{100 * st.turning / max(st.moments, 1):.0f} %",
            *[st.median(k, h) for h in horizons for k in ("held", "turning")],
        ]
        for st in every
    ]
    cols = [f"{k} {h:g} s m" for h in horizons for k in ("held", "turning")]
    print_table(
        f"the forecast's turn rate (window {settings.turn_window_s:g} s, cap "
        f"{settings.max_turn_rate_deg_s:g} deg/s) against the velocity held straight",
        ["file", "moments", "turning", *cols],
        rows,
        explain={
            "file": "the recording (all files: every moment of them as one)",
            "moments": "times (once a second along each track) a target moving 0.5 m/s or more "
            "was forecast",
            "turning": "of those, the share with a turn rate not 0",
            " / ".join(cols): "median error, m, of the forecast at that horizon (while the "
            "target is still in view): the velocity held straight, or turning at its rate",
        },
    )
    write_json(
        json_path,
        {"turns": [{**dataclasses.asdict(st), "errors": st.medians()} for st in every]},
    )
    return 0


def _time_or_why(result: WindowResult, method: str) -> str:
    s = result.runs[method]
    if s.completed and s.mission_time_s is not None:
        return f"{s.mission_time_s:.1f}"
    return f"- ({s.targets_visited}/{s.targets_total})"
