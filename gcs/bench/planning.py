"""`uavgcs bench planning`: tour quality and speed of the improved ant colony, beside its peers.

TSPLIB: per instance and seed, the gap to the proven optimum and the time, for the improved ACO,
plain Ant System, plain MAX-MIN, the improved ACO with each improvement switched off in turn, and
OR-Tools (guided local search) and LKH-3 (elkai) when they are importable in this venv.

Moving targets: seeded random scenes; the mission time of the planner's tour against exact
Held-Karp (n <= 12), the order planned on current positions (the paper's comparison drone, which
ignores motion when choosing the order) and greedy nearest-intercept. Re-planning: time to a new
tour after one target moved, warm (previous tour and pheromone) against cold.
"""

from __future__ import annotations

import argparse
import importlib.util
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from gcs.bench.reference import present
from gcs.bench.report import print_table, write_json
from pipeline.aco import FEATURES, ACOParams, solve_tsp
from pipeline.aco_problem import MovingTargets, tour_length
from pipeline.errors import ConfigError
from pipeline.heldkarp import held_karp, held_karp_moving
from pipeline.intercept import chain_intercepts, greedy_intercept_order
from pipeline.planner import MovingTargetPlanner
from replay.tsplib import TspInstance, read_optima, read_tsp

# (distance matrix, seed, time limit, known optimum) -> (tour, length)
Solver = Callable[[np.ndarray, int, float, float], tuple[list[int], float]]


def aco_variants() -> dict[str, ACOParams]:
    """The improved colony, the plain algorithms and each improvement switched off."""
    improved = ACOParams()
    variants = {
        "aco": improved,
        "ant-system": ACOParams.ant_system(),
        "max-min": ACOParams.max_min(),
    }
    for feature in FEATURES:
        variants[f"aco-no-{feature}"] = improved.without(feature)
    return variants


def _aco_solver(params: ACOParams) -> Solver:
    def solve(d: np.ndarray, seed: int, limit: float, optimum: float) -> tuple[list[int], float]:
        # stopping at the optimum makes the time column "time to optimum" (or the limit)
        tour = solve_tsp(d, seed=seed, time_limit=limit, params=params, target_length=optimum)
        return list(tour.order), tour.length

    return solve


def _ortools_solver(
    d: np.ndarray, seed: int, limit: float, optimum: float
) -> tuple[list[int], float]:
    """OR-Tools routing with guided local search for the same wall time (seed has no effect)."""
    from ortools.constraint_solver import pywrapcp, routing_enums_pb2

    del seed, optimum
    n = len(d)
    manager = pywrapcp.RoutingIndexManager(n, 1, 0)
    routing = pywrapcp.RoutingModel(manager)
    di = d.astype(np.int64)

    def cost(i: int, j: int) -> int:
        return int(di[manager.IndexToNode(i), manager.IndexToNode(j)])

    routing.SetArcCostEvaluatorOfAllVehicles(routing.RegisterTransitCallback(cost))
    search = pywrapcp.DefaultRoutingSearchParameters()
    search.first_solution_strategy = routing_enums_pb2.FirstSolutionStrategy.PATH_CHEAPEST_ARC
    search.local_search_metaheuristic = (
        routing_enums_pb2.LocalSearchMetaheuristic.GUIDED_LOCAL_SEARCH
    )
    search.time_limit.FromMilliseconds(int(limit * 1000))
    sol = routing.SolveWithParameters(search)
    order, idx = [], routing.Start(0)
    while not routing.IsEnd(idx):
        order.append(manager.IndexToNode(idx))
        idx = sol.Value(routing.NextVar(idx))
    return order, tour_length(d, np.array(order))


def _elkai_solver(
    d: np.ndarray, seed: int, limit: float, optimum: float
) -> tuple[list[int], float]:
    """LKH-3 through elkai with its default effort (it has no time limit; its time is reported)."""
    import elkai

    del seed, limit, optimum
    order = elkai.DistanceMatrix(d.astype(np.int64).tolist()).solve_tsp()[:-1]
    return order, tour_length(d, np.array(order))


def peers() -> tuple[dict[str, Solver], list[str]]:
    """Peer solvers importable here, and a note for each one that is absent."""
    found: dict[str, Solver] = {}
    notes = []
    for name, module, solver in (
        ("ortools-gls", "ortools", _ortools_solver),
        ("lkh3-elkai", "elkai", _elkai_solver),
    ):
        if importlib.util.find_spec(module) is None:
            notes.append(f"{name}: {module} is not installed in this venv (see pyproject [bench])")
        else:
            found[name] = solver
    return found, notes


def load_tsplib(folder: Path) -> tuple[list[TspInstance], dict[str, float]]:
    optima_file = folder / "optima.csv"
    if not optima_file.is_file():
        return [], {}
    optima = read_optima(optima_file)
    instances = [read_tsp(p) for p in sorted(folder.glob("*.tsp"))]
    instances = [i for i in instances if i.name in optima]
    return sorted(instances, key=lambda i: i.n), optima


def bench_tsplib(
    instances: list[TspInstance],
    optima: dict[str, float],
    solvers: dict[str, Solver],
    seeds: int,
    limit: float,
) -> dict[str, dict[str, dict[str, float]]]:
    """{solver: {instance: {"gap_pct", "time_s", "length"}}} (means over seeds)."""
    out: dict[str, dict[str, dict[str, float]]] = {}
    for name, solver in solvers.items():
        out[name] = {}
        for inst in instances:
            d = inst.distance_matrix()
            gaps, times, lengths = [], [], []
            for seed in range(seeds):
                t0 = time.perf_counter()
                order, length = solver(d, seed, limit, optima[inst.name])
                times.append(time.perf_counter() - t0)
                if sorted(order) != list(range(inst.n)):
                    raise ConfigError(f"{name} returned an invalid tour on {inst.name}")
                lengths.append(length)
                gaps.append(100.0 * (length / optima[inst.name] - 1.0))
            out[name][inst.name] = {
                "gap_pct": float(np.mean(gaps)), "gap_max_pct": float(np.max(gaps)),
                "time_s": float(np.mean(times)), "length": float(np.mean(lengths)),
            }  # fmt: skip
        gaps_all = [v["gap_pct"] for v in out[name].values()]
        out[name]["mean"] = {"gap_pct": float(np.mean(gaps_all)) if gaps_all else float("nan")}
    return out


SPEED = 12.0  # drone m/s
TARGET_SPEED = 5.0  # targets up to this, m/s
AREA = 1000.0  # square side, m, centred on the start
HK_MAX = 12


def random_scene(n: int, seed: int) -> list[tuple[int, np.ndarray, np.ndarray]]:
    """n targets uniform in the area, headings uniform, speeds uniform in 0..TARGET_SPEED."""
    rng = np.random.default_rng(seed)
    pos = rng.uniform(-AREA / 2, AREA / 2, (n, 2))
    heading = rng.uniform(0, 2 * np.pi, n)
    vel = np.c_[np.cos(heading), np.sin(heading)] * rng.uniform(0, TARGET_SPEED, n)[:, None]
    return [(100 + k, pos[k], vel[k]) for k in range(n)]


def _fly_order(targets: list, order: list[int]) -> float:
    pos = np.array([t[1] for t in targets])
    vel = np.array([t[2] for t in targets])
    return chain_intercepts(np.zeros(2), 0.0, SPEED, pos, vel, order).home_time


def bench_moving(
    sizes: list[int], scenes: int, time_limit: float = 2.0
) -> dict[str, dict[str, float]]:
    """Mission times (mean s), how often each method matched the exact optimum, and the
    planner's wall-clock and CPU ms per plan against its `time_limit` budget."""
    out: dict[str, dict[str, float]] = {}
    for n in sizes:
        planner = MovingTargetPlanner(seed=0)
        colony = MovingTargetPlanner(seed=0, exact_max=0)  # the ACO even where exact is cheap
        times: dict[str, list[float]] = {}
        plan_ms: list[float] = []
        plan_cpu_ms: list[float] = []
        matches = {"planner": 0, "aco": 0}
        for seed in range(scenes):
            targets = random_scene(n, 1000 * n + seed)
            pos = np.array([t[1] for t in targets])
            vel = np.array([t[2] for t in targets])
            t0, c0 = time.perf_counter(), time.process_time()
            plan = planner.plan(np.zeros(2), 0.0, SPEED, targets, time_limit=time_limit, warm=False)
            plan_ms.append(1000 * (time.perf_counter() - t0))
            plan_cpu_ms.append(1000 * (time.process_time() - c0))
            aco = colony.plan(np.zeros(2), 0.0, SPEED, targets, time_limit=time_limit, warm=False)
            row = {"planner": plan.home_time, "aco": aco.home_time}
            pts = np.vstack([np.zeros((1, 2)), pos])
            static = np.hypot(*(pts[:, None] - pts[None]).transpose(2, 0, 1))
            naive = held_karp(static) if n <= HK_MAX else solve_tsp(static, seed=seed)
            row["current_positions"] = _fly_order(targets, [k - 1 for k in naive.order[1:]])
            order = greedy_intercept_order(np.zeros(2), SPEED, pos, vel)
            row["greedy_intercept"] = _fly_order(targets, order)
            if n <= HK_MAX:
                hk = held_karp_moving(MovingTargets.build(np.zeros(2), SPEED, pos, vel)).length
                row["held_karp"] = hk
                for k in matches:
                    matches[k] += int(row[k] <= hk * (1 + 1e-9))
            for k, v in row.items():
                times.setdefault(k, []).append(v)
        fig = {f"{k}_s": float(np.mean(v)) for k, v in times.items()}
        fig["planner_ms"] = float(np.median(plan_ms))
        fig["planner_max_ms"] = float(np.max(plan_ms))
        fig["planner_cpu_ms"] = float(np.median(plan_cpu_ms))
        # how far the slowest plan ran past its budget (negative: it kept within it)
        fig["planner_over_ms"] = float(np.max(plan_ms)) - 1000.0 * time_limit
        if n <= HK_MAX:
            fig.update({f"{k}_equal_hk": float(v) / scenes for k, v in matches.items()})
        out[str(n)] = fig
    return out


def bench_replan(n: int, scenes: int, time_limit: float = 2.0) -> dict[str, float]:
    """After one target moved 25 m: warm and cold re-plan time (median ms) and mission time.

    Wall time and this process's CPU time: on a shared machine the CPU time is the fair figure.
    """
    warm_ms, cold_ms, warm_cpu, warm_t, cold_t = [], [], [], [], []
    for seed in range(scenes):
        planner = MovingTargetPlanner(seed=seed)
        targets = random_scene(n, 7000 + seed)
        planner.plan(np.zeros(2), 0.0, SPEED, targets, time_limit=time_limit, warm=False)
        tid, p, v = targets[seed % n]
        moved = list(targets)
        moved[seed % n] = (tid, p + np.array([20.0, -15.0]), v)
        t0, c0 = time.perf_counter(), time.process_time()
        warm = planner.plan(np.zeros(2), 0.0, SPEED, moved, time_limit=time_limit, warm=True)
        warm_ms.append(1000 * (time.perf_counter() - t0))
        warm_cpu.append(1000 * (time.process_time() - c0))
        t0 = time.perf_counter()
        cold = planner.plan(np.zeros(2), 0.0, SPEED, moved, time_limit=time_limit, warm=False)
        cold_ms.append(1000 * (time.perf_counter() - t0))
        warm_t.append(warm.duration)
        cold_t.append(cold.duration)
    return {
        "targets": n, "warm_ms": float(np.median(warm_ms)), "warm_max_ms": float(np.max(warm_ms)),
        "warm_cpu_ms": float(np.median(warm_cpu)),
        "cold_ms": float(np.median(cold_ms)), "warm_mission_s": float(np.mean(warm_t)),
        "cold_mission_s": float(np.mean(cold_t)),
    }  # fmt: skip


def _warm_up() -> None:
    """Compile (or load from numba's cache) every kernel before anything is timed."""
    pts = np.random.default_rng(0).random((12, 2))
    d = np.hypot(*(pts[:, None] - pts[None]).transpose(2, 0, 1))
    for params in aco_variants().values():
        solve_tsp(d, iterations=2, params=params)
    planner = MovingTargetPlanner(exact_max=0)
    for warm in (False, True):
        planner.plan(np.zeros(2), 0.0, SPEED, random_scene(12, 0), time_limit=0.2, warm=warm)


def _sizes(text: str) -> list[int]:
    try:
        sizes = [int(v) for v in text.split(",") if v.strip()]
    except ValueError as exc:
        raise ConfigError(f"--sizes wants comma-separated integers, got {text!r}") from exc
    if not sizes or min(sizes) < 1:
        raise ConfigError("--sizes needs at least one size, each >= 1")
    return sizes


def run(args: argparse.Namespace) -> int:
    if args.seeds < 1 or args.scenes < 1:
        raise ConfigError("--seeds and --scenes must be at least 1")
    if not 0 < args.time_limit <= 3600:
        raise ConfigError(f"--time-limit must be above 0 up to 3600 s, got {args.time_limit:g}")
    _warm_up()
    solvers: dict[str, Solver] = {k: _aco_solver(p) for k, p in aco_variants().items()}
    found, notes = peers()
    solvers.update(found)
    if args.variants != "all":
        wanted = [v.strip() for v in args.variants.split(",") if v.strip()]
        unknown = [v for v in wanted if v not in solvers]
        if unknown:
            raise ConfigError(f"unknown solver(s) {unknown}; known: {', '.join(solvers)}")
        solvers = {k: solvers[k] for k in wanted}
    for note in notes:
        print(f"note: {note}")
    figures: dict[str, object] = {"time_limit_s": args.time_limit, "seeds": args.seeds}
    instances: list[TspInstance] = []
    optima: dict[str, float] = {}
    if not args.skip_tsplib and present([args.tsplib], "the TSPLIB part", "--tsplib DIR"):
        instances, optima = load_tsplib(args.tsplib)
        if not instances:
            print(f"note: the TSPLIB part skipped: no .tsp files with optima in {args.tsplib}")
    if instances:
        tsp = bench_tsplib(instances, optima, solvers, args.seeds, args.time_limit)
        names = [i.name for i in instances]
        rows = [
            [s] + [tsp[s][n]["gap_pct"] for n in names] + [tsp[s]["mean"]["gap_pct"]]
            + [float(np.mean([tsp[s][n]["time_s"] for n in names]))]
            for s in tsp
        ]  # fmt: skip
        print_table(
            f"TSPLIB gap to optimum, % (mean of {args.seeds} seed(s), {args.time_limit:g} s limit;"
            " ACO time = time to optimum or the limit)",
            ["solver", *names, "mean gap", "mean time s"],
            rows,
            explain={
                "solver": "ours (improved ACO, its ablations), textbook colonies and peers",
                " / ".join(names): "gap to the instance's known optimum, % (0: optimal)",
                "mean gap": "over the instances",
                "mean time s": "wall clock a solve (ACO: until the optimum or the limit)",
            },
        )
        figures["tsplib"] = tsp
    sizes = _sizes(args.sizes)
    moving = bench_moving(sizes, args.scenes, args.time_limit)
    cols = ["held_karp", "planner", "aco", "current_positions", "greedy_intercept"]
    print_table(
        f"Moving targets: mean mission time, s ({args.scenes} scenes per size, drone {SPEED} m/s, "
        f"plan budget {args.time_limit:g} s)",
        ["targets", *cols, "planner = HK", "aco = HK", "planner ms", "max ms", "over ms",
         "CPU ms"],
        [
            [n] + [m.get(f"{c}_s") for c in cols]
            + [m.get("planner_equal_hk"), m.get("aco_equal_hk"), m["planner_ms"],
               m["planner_max_ms"], m["planner_over_ms"], m["planner_cpu_ms"]]
            for n, m in moving.items()
        ],
        explain={
            "targets": "moving targets in each random scene",
            " / ".join(cols): "mean mission time of the tour each plans, s: Held-Karp (exact, "
            f"up to {HK_MAX}), the mission planner, the colony alone, a tour on the targets' "
            "current positions, nearest intercept next",
            "planner = HK / aco = HK": "share of scenes where it found Held-Karp's tour",
            "planner ms / max ms / CPU ms": "the planner's wall-clock time a plan (median, worst) "
            "and its CPU time (the fair figure on a busy machine)",
            "over ms": "how far the slowest plan ran past its budget (negative: within it)",
        },
    )  # fmt: skip
    replan = bench_replan(20, max(args.scenes, 5), args.time_limit)
    print_table(
        "Re-planning after one target moved (20 targets)",
        ["targets", "warm ms (median)", "warm CPU ms", "warm ms (max)", "cold ms (median)",
         "warm mission s", "cold mission s"],
        [[replan["targets"], replan["warm_ms"], replan["warm_cpu_ms"], replan["warm_max_ms"],
          replan["cold_ms"], replan["warm_mission_s"], replan["cold_mission_s"]]],
        explain={
            "targets": "in the scene re-planned",
            "warm ms (median) / warm CPU ms / warm ms (max)": "a re-plan that starts from the "
            "previous tour and pheromones: wall clock (median, worst), CPU time",
            "cold ms (median)": "planning the same scene from nothing",
            "warm mission s / cold mission s": "mission time of the tour each found",
        },
    )  # fmt: skip
    figures["moving"] = moving
    figures["replan"] = replan
    write_json(args.json, figures)
    return 0
