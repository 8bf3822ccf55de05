"""`uavgcs experiment`: the paper's two experiments and a Monte Carlo comparison, measured."""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path
from typing import TYPE_CHECKING

from gcs.cli.options import add_observer_option
from pipeline.engine_config import EngineConfig
from pipeline.errors import ConfigError
from replay.output_files import check_outputs
from replay.scenario import load_scenario

if TYPE_CHECKING:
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
        p.add_argument("--json", type=Path, help="write the figures to this file")
        if name == "monte-carlo":
            p.add_argument("--seeds", type=int, default=20, help="number of scenes (default 20)")
            p.add_argument("--targets", type=int, default=6, help="targets per scene (default 6)")
            p.add_argument("--scenario", default="paper-multi", help="base scenario")
            p.add_argument(
                "--config", type=Path, help="mission settings for every drone ([mission] table)"
            )
        else:
            p.add_argument("--png", type=Path, help="draw both drones' paths to this PNG")
        p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    check_outputs(
        {"--json": args.json, "--png": getattr(args, "png", None)}, [getattr(args, "config", None)]
    )
    from gcs.kernels import prepare_kernels

    if args.experiment == "monte-carlo":
        if args.seeds < 1:
            raise ConfigError(f"--seeds must be at least 1, got {args.seeds}")
        prepare_kernels(tracker=not _on_truth(args))
        return _monte_carlo(args)
    prepare_kernels(tracker=not _on_truth(args))
    from gcs.bench.report import print_table, write_json
    from gcs.experiments import compare, paper_config, reach
    from replay.synthetic import SyntheticScene

    spec = load_scenario(args.experiment)
    results = compare(lambda: SyntheticScene(spec, args.seed), paper_config(spec), _on_truth(args))
    scene = SyntheticScene(spec, args.seed)
    single = args.experiment == "paper-single"
    rows, figures = [], {}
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
                len(changes) - 1,
            ]
        )
    cols = ["drone", "reach s", "reach path m", "mission s", "distance m", "visited", "reorders"]
    print_table(
        f"{args.experiment} seed {args.seed} ({'ground truth' if _on_truth(args) else 'tracker'})",
        cols,
        rows,
    )
    for method, row in figures.items():
        changes = ", ".join(f"frame {c['frame']}: {c['order']}" for c in row["order_changes"])
        print(f"{LABELS[method]} visiting order: {changes}")
    a, b = figures["predictive"], figures["current_position"]
    key = "reach_time_s" if single else "mission_time_s"
    if a[key] and b[key]:
        saved = 100.0 * (b[key] - a[key]) / b[key]
        print(f"prediction saves {saved:.1f} % of the {'time to reach' if single else 'mission'}")
        figures["saving_percent"] = saved
    if args.png:
        _draw(args.png, scene, results, args.experiment)
        print(f"paths drawn to {args.png}")
    write_json(args.json, {"experiment": args.experiment, "seed": args.seed, **figures})
    return 0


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


def _draw(png: Path, scene: SyntheticScene, results: dict[str, MissionResult], title: str) -> None:
    import numpy as np

    from replay.plots import plot_paths

    last = min(len(scene) - 1, max(r.frames for r in results.values()))
    tracks = {}
    if scene.spec.target_count:
        pos = np.array([[t.position_m for t in scene.truth(i)] for i in range(last + 1)])
        tracks = {k: pos[:, k] for k in range(pos.shape[1])}
    paths = {LABELS[m]: r.path for m, r in results.items()}
    notes = {
        LABELS[m]: f"{r.summary.mission_time_s or float('nan'):.1f} s" for m, r in results.items()
    }
    plot_paths(png, scene.frame(0), paths, tracks, f"{title}: drone paths and target tracks", notes)


def _monte_carlo(args: argparse.Namespace) -> int:
    from rich.progress import Progress

    from gcs.bench.report import print_table, write_json
    from gcs.experiments import METHODS, monte_carlo

    spec = load_scenario(args.scenario).with_target_count(args.targets)
    spec = spec.replace(duration_s=max(spec.duration_s, 60.0))  # long enough to get home
    seeds = range(args.seed, args.seed + args.seeds)
    with Progress(transient=True) as bar:
        task = bar.add_task(f"{args.seeds} scenes x {len(METHODS)} drones", total=args.seeds)
        stats, win_rate, _ = monte_carlo(
            spec,
            seeds,
            _on_truth(args),
            progress=lambda k: bar.update(task, completed=k),
            settings=EngineConfig.from_toml(args.config) if args.config else None,
        )
    rows = [
        [m, s.mean_s, s.median_s, s.p95_s, s.visited_share, f"{s.completed}/{s.scenes}"]
        for m, s in stats.items()
    ]
    print_table(
        f"monte-carlo: {args.seeds} scenes of {args.targets} targets "
        f"({'ground truth' if _on_truth(args) else 'tracker'})",
        ["method", "mean s", "median s", "p95 s", "visited share", "completed"],
        rows,
    )
    oracle = stats["oracle"].mean_s
    predictive = stats["predictive"].mean_s
    print(
        f"predictive beats current-position planning on {100 * win_rate:.1f} % of scenes; "
        f"its mean mission time is {100 * (predictive / oracle - 1):+.1f} % from the oracle's"
    )
    write_json(
        args.json,
        {
            **{m: dataclasses.asdict(s) for m, s in stats.items()},
            "predictive_win_rate": win_rate,
            "seeds": list(seeds),
            "targets": args.targets,
            "observer": args.observer,
        },
    )
    return 0


def _on_truth(args: argparse.Namespace) -> bool:
    """--observer truth: the experiments feed ground truth instead of running the tracker."""
    return bool(args.observer == "truth")
